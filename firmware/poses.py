"""Body poses with the feet planted (rigid waypoints, reach check) and the step-home recovery."""
from gait import CRAWL_ORDER, check_segment, distance
from math import cos, sin, pi
from trajectory import ticks_for

_RAD = pi / 180


def rotation(yaw_deg, pitch_deg, roll_deg):
    """R = Rz(yaw) Ry(pitch) Rx(roll) as rows (REP-103: roll about x, pitch about y)."""
    cy, sy = cos(yaw_deg * _RAD), sin(yaw_deg * _RAD)
    cp, sp = cos(pitch_deg * _RAD), sin(pitch_deg * _RAD)
    cr, sr = cos(roll_deg * _RAD), sin(roll_deg * _RAD)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


def pose_points(default_feet, pose):
    """Foot points in the body frame after the body moved by pose = (x, y, z, yaw, pitch, roll).

    The feet stay planted at their default world points p; in the moved body frame they
    appear at R^T (p - t)."""
    r = rotation(pose[3], pose[4], pose[5])
    out = []
    for p in default_feet:
        d0, d1, d2 = p[0] - pose[0], p[1] - pose[1], p[2] - pose[2]
        out.append([r[0][k] * d0 + r[1][k] * d1 + r[2][k] * d2 for k in range(3)])
    return out


class PoseMove:
    """Moves the body to a pose with the feet planted, through rigid waypoints.

    Straight foot lines between two rigid poses are not rigid in between, so the move is
    cut into waypoints at most max_step_deg of rotation apart: the feet then slide less than
    0.02 cm, a quarter of what one servo unit moves a foot. All feet of a segment arrive on
    the same tick, and every segment takes the first one's tick count."""

    def __init__(self, traj, home, max_step_deg=5.0, max_step_cm=2.0):
        self.traj = traj
        self.home = home
        self.max_step_deg = max_step_deg
        self.max_step_cm = max_step_cm
        self.current = [0.0] * 6
        self.goal = [0.0] * 6
        self.start_pose = [0.0] * 6
        self.segments = 0
        self.segment = 0
        self.active = False

    def waypoints(self, start, goal):
        """Number of segments between two poses."""
        n = 1
        for k in range(6):
            limit = self.max_step_cm if k < 3 else self.max_step_deg
            m = abs(goal[k] - start[k]) / limit
            if m > n:
                n = int(m) + 1
        return n

    def check(self, kin, goal):
        """(leg, reason code) of the first unreachable foot on the way to goal, or None."""
        return check_pose(kin, self.home, self.current, goal, self.waypoints(self.current, goal))

    def hold(self):
        """Finish the segment under way, then hold the pose reached there."""
        self.goal = list(self.current)
        self.segments = self.segment

    def start(self, goal, speed):
        self.start_pose = list(self.current)
        self.goal = list(goal)
        self.speed = speed
        self.segments = self.waypoints(self.start_pose, self.goal)
        self.segment = 0
        self.active = True

    def update(self):
        """Call once per tick before the trajectory advances. False once the pose is held."""
        if not self.active or not self.traj.done():
            return self.active
        if self.segment >= self.segments:
            self.active = False
            return False
        self.segment += 1
        pose = _lerp6(self.start_pose, self.goal, self.segment / self.segments)
        feet = pose_points(self.home, pose)
        traj = self.traj
        if self.segment == 1:
            ticks = 0
            for leg in range(len(feet)):
                ticks = max(ticks, ticks_for(distance(feet[leg], traj.pos[leg]), self.speed, traj.period))
            self.segment_ticks = ticks
        for leg in range(len(feet)):
            p = feet[leg]
            traj.set_target(leg, p[0], p[1], p[2], self.speed, self.segment_ticks)
        self.current = pose
        return True


def _lerp6(a, b, f):
    return [a[k] + (b[k] - a[k]) * f for k in range(6)]


def check_pose(kin, home, start, goal, waypoints):
    """(leg, reason code) of the first unreachable foot on the way to a pose, or None."""
    prev = pose_points(home, start)
    for i in range(1, waypoints + 1):
        feet = pose_points(home, _lerp6(start, goal, i / waypoints))
        for leg in range(len(feet)):
            code = check_segment(kin, leg, prev[leg], feet[leg], 4)
            if code:
                return leg, code
        prev = feet
    return None


class StepHome:
    """Recovery from a frozen stance: lifted feet go straight down, then each foot that is
    off its default point is lifted, carried home and set down, one leg at a time."""

    def __init__(self, traj, home):
        self.traj = traj
        self.home = home
        self.moves = []
        self.active = False

    def start(self, lift, speed, ground_z):
        pos, home = self.traj.pos, self.home
        moves = []
        down = [(leg, pos[leg][0], pos[leg][1], ground_z[leg]) for leg in range(len(home))
                if pos[leg][2] > ground_z[leg] + 1e-6]
        if down:
            moves.append(down)
        for leg in CRAWL_ORDER:
            h = home[leg]
            if max(abs(pos[leg][k] - h[k]) for k in range(3)) > 1e-6:
                moves.append([(leg, pos[leg][0], pos[leg][1], ground_z[leg] + lift)])
                moves.append([(leg, h[0], h[1], h[2] + lift)])
                moves.append([(leg, h[0], h[1], h[2])])
        self.moves = moves
        self.speed = speed
        self.active = True

    def update(self):
        if not self.active or not self.traj.done():
            return self.active
        if not self.moves:
            self.active = False
            return False
        for leg, x, y, z in self.moves.pop(0):
            self.traj.set_target(leg, x, y, z, self.speed)
        return True
