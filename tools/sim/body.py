"""Kinematic body tracker: where the body is, from the planted feet and the received joint goals."""
import math
from itertools import combinations

import numpy as np

from tools.rigid import fit_rigid, fit_planar, rpy_from_matrix

CONTACT_CM = 0.05  # a foot this close to the floor carries load
FIT_CM = 0.2       # planted feet agree with one rigid pose to this (servo units are coarse)
STABLE_CM = 2.0    # the body centre may be this far outside its feet's support polygon
TURN_CM = 10.0     # a pose change of 1 rad weighs like 10 cm of travel (choosing the support)


def _rz(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _segment_distance(p, a, b):
    ab = b - a
    k = min(1.0, max(0.0, float(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12))))
    return float(np.linalg.norm(p - (a + k * ab)))


def support_distance(p, points):
    """How far the point p (x, y) lies outside the convex polygon of points (0 inside), cm."""
    pts = [np.asarray(q[:2], dtype=float) for q in points]
    if len(pts) == 2:
        return _segment_distance(p, pts[0], pts[1])
    c = sum(pts) / len(pts)
    pts.sort(key=lambda q: math.atan2(q[1] - c[1], q[0] - c[0]))
    edges = list(zip(pts, pts[1:] + pts[:1]))
    inside = all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0 for a, b in edges)
    return 0.0 if inside else min(_segment_distance(p, a, b) for a, b in edges)


class KinematicBody:
    """Feet touching the floor stay where they touched it; the body pose is the rigid motion
    that maps a stable set of those feet's body-frame points (FK of the goals) onto where they
    touched. When several sets fit (a trot's diagonal pair, or that pair plus a foot lifting
    off), the body moves the least: it does not tip about a diagonal by itself. When none fits
    (feet touching down between two ticks), it keeps the last tick's motion; a body with no
    foot on the floor drops onto its lowest foot."""

    def __init__(self, feet_body_cm):
        feet = np.asarray(feet_body_cm, dtype=float)
        self.r = np.eye(3)
        self.t = np.array([0.0, 0.0, -feet[:, 2].min()])  # lowest foot on the floor (z = 0)
        self.anchor = [None] * len(feet)
        self.world = [self.r @ f + self.t for f in feet]
        self.yaw_unwrapped = 0.0
        self.delta = None  # the last fitted tick's motion (rotation, translation), body frame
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

    def _change(self, r, t):
        angle = math.acos(max(-1.0, min(1.0, (np.trace(self.r.T @ r) - 1) / 2)))
        return TURN_CM * angle + float(np.linalg.norm(t - self.t))

    def _support(self, feet):
        """(rotation, translation) of the stable support set that moves the body least, or None."""
        anchored = [i for i in range(len(feet)) if self.anchor[i] is not None]
        best = None
        for size in range(len(anchored), 1, -1):
            for subset in combinations(anchored, size):
                subset = list(subset)
                r, t = self._fit(feet, subset)
                world = [r @ f + t for f in feet]
                if max(np.linalg.norm(world[i] - self.anchor[i]) for i in subset) > FIT_CM:
                    continue
                if any(world[i][2] <= CONTACT_CM for i in anchored if i not in subset):
                    continue  # a planted foot would have to float: not this set
                if any(world[i][2] < -FIT_CM for i in range(len(feet)) if i not in subset):
                    continue  # a foot would sink into the floor
                if support_distance(t[:2], [self.anchor[i] for i in subset]) > STABLE_CM:
                    continue  # the body would tip off this set
                change = self._change(r, t)
                if best is None or change < best[0]:
                    best = (change, r, t)
            if best is not None and size == len(anchored):
                break  # every planted foot agrees: nothing is ambiguous
        return None if best is None else best[1:]

    def update(self, feet_body_cm):
        feet = np.asarray(feet_body_cm, dtype=float)
        fit = self._support(feet)
        if fit is not None:
            r, t = fit
            self.delta = (self.r.T @ r, self.r.T @ (t - self.t))
            self.r, self.t = r, t
        else:
            # No planted set explains this tick (feet set down between ticks): keep moving as in
            # the last fitted tick, once; then plant the feet anew where they are.
            if self.delta is not None:
                dr, dt = self.delta
                self.r, self.t = self.r @ dr, self.t + self.r @ dt
                self.delta = None
            self.anchor = [None] * len(feet)
        world = [self.r @ f + self.t for f in feet]
        low = min(w[2] for w in world)
        if low < -CONTACT_CM or low > CONTACT_CM:
            # The floor pushes the body up; with no foot on the floor it drops onto the lowest.
            self.t = self.t + np.array([0.0, 0.0, -low])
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
