"""Kinematic body tracker: where the body is, from the planted feet and the received joint goals."""
import math
from itertools import combinations

import numpy as np

from tools.rigid import fit_rigid, fit_planar, rpy_from_matrix

CONTACT_CM = 0.05  # a foot this close to the floor carries load
FIT_CM = 0.2      # planted feet agree with one rigid pose to this (servo units are coarse)


def _rz(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class KinematicBody:
    """Feet touching the floor stay where they touched it; the body pose is the rigid motion
    that best maps the feet's body-frame points (FK of the goals) onto those world points."""

    def __init__(self, feet_body_cm):
        feet = np.asarray(feet_body_cm, dtype=float)
        self.r = np.eye(3)
        self.t = np.array([0.0, 0.0, -feet[:, 2].min()])  # lowest foot on the floor (z = 0)
        self.anchor = [None] * len(feet)
        self.world = [self.r @ f + self.t for f in feet]
        self.yaw_unwrapped = 0.0
        self.update(feet)
        self.start_t = self.t.copy()
        self.start_yaw = self.yaw_unwrapped

    def _fit(self, feet, subset):
        anchors = [self.anchor[i] for i in subset]
        if len(subset) >= 3:
            return fit_rigid(feet[subset], anchors)
        # Two feet fix yaw and position; roll and pitch stay as they were.
        tilt = _rz(rpy_from_matrix(self.r)[2]).T @ self.r
        yaw, x, y, z = fit_planar([tilt @ feet[i] for i in subset], anchors)
        return _rz(yaw) @ tilt, np.array([x, y, z])

    def update(self, feet_body_cm):
        feet = np.asarray(feet_body_cm, dtype=float)
        anchored = [i for i in range(len(feet)) if self.anchor[i] is not None]
        # The planted feet are the largest set of anchored feet that one rigid body pose
        # keeps on their anchors, with every other foot above the floor.
        for size in range(len(anchored), 1, -1):
            best = None
            for subset in combinations(anchored, size):
                r, t = self._fit(feet, list(subset))
                resid = max(np.linalg.norm(r @ feet[i] + t - self.anchor[i]) for i in subset)
                others_up = all((r @ feet[i] + t)[2] > CONTACT_CM for i in anchored if i not in subset)
                if resid <= FIT_CM and others_up and (best is None or resid < best[0]):
                    best = (resid, r, t)
            if best is not None:
                self.r, self.t = best[1], best[2]
                break
        else:
            best = None
        world = [self.r @ f + self.t for f in feet]
        low = min(w[2] for w in world)
        if low < -CONTACT_CM:  # the floor pushes the body up
            self.t = self.t + np.array([0.0, 0.0, -low])
        if best is None:
            # No rigid pose keeps the feet on their anchors: they slid. Plant them anew.
            self.anchor = [None] * len(feet)
        prev_yaw = self.yaw_unwrapped
        yaw = rpy_from_matrix(self.r)[2]
        self.yaw_unwrapped = prev_yaw + math.remainder(yaw - prev_yaw, 2 * math.pi)
        for i in range(len(feet)):
            w = self.r @ feet[i] + self.t
            self.world[i] = w
            if w[2] <= CONTACT_CM:
                if self.anchor[i] is None:
                    self.anchor[i] = np.array([w[0], w[1], 0.0])
            else:
                self.anchor[i] = None

    def pose(self):
        """(x, y, z) cm and (roll, pitch, yaw) radians, yaw unwrapped."""
        roll, pitch, _ = rpy_from_matrix(self.r)
        return self.t.copy(), (roll, pitch, self.yaw_unwrapped)
