"""3-DoF leg inverse/forward kinematics and joint angle <-> RX-28 servo unit conversion."""
from math import sqrt, atan2, acos, cos, sin, pi

# Joint angles (radians): theta = coxa yaw from the hip's mounting yaw (CCW +),
# a1 = femur elevation above horizontal (up +), a0 = knee bend from the femur's
# extension, downwards (90 deg = tibia square to the femur). Elbow-up leg.

OK = 0
TOO_FAR = 1
TOO_CLOSE = 2
COXA_LIMIT = 3
FEMUR_LIMIT = 4
TIBIA_LIMIT = 5
NOT_A_NUMBER = 6
REASONS = ("ok", "out of reach (too far)", "out of reach (too close to the hip)",
           "coxa past its limit", "femur past its limit", "tibia past its limit",
           "not a number")

_TWO_PI = 2 * pi
_RAD = pi / 180


def clamp_unit(v):
    """Clamp an acos/asin argument to [-1, 1]: rounding makes 1.0000001 happen."""
    if v > 1.0:
        return 1.0
    if v < -1.0:
        return -1.0
    return v


class LegKinematics:
    """IK/FK for the four legs of one RobotConfig; constants are precomputed here."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.refresh()

    def refresh(self):
        """Recompute the constants after the config (geometry or calibration) changed."""
        cfg = self.cfg
        l1, l2, l3 = cfg.l1, cfg.l2, cfg.l3
        self.l1, self.l2, self.l3 = l1, l2, l3
        reach = l2 + l3 - cfg.max_reach_margin
        self._far2 = reach * reach
        self._near2 = (l2 - l3) * (l2 - l3)
        self._k_femur = l2 * l2 - l3 * l3
        self._k_femur_den2 = 4 * l2 * l2
        self._k_tibia = l2 * l2 + l3 * l3
        self._inv_tibia_den = 1 / (2 * l2 * l3)
        self.hx = [h[0] for h in cfg.hips]
        self.hy = [h[1] for h in cfg.hips]
        self.hz = [h[2] for h in cfg.hips]
        self.yaw = [d * _RAD for d in cfg.hip_yaw_deg]
        # units = angle * gain + offset (offset includes +0.5 so int() rounds).
        self.gain = []
        self.offset = []
        for n in range(12):
            g = cfg.directions[n] * (180 / pi) * (1023 / 300)
            a0 = cfg.calib_angles_deg[n % 3] * _RAD
            self.gain.append(g)
            self.offset.append(cfg.centres[n] - g * a0 + 0.5)
        self.ang = [0.0, 0.0, 0.0]
        self._units = [0, 0, 0]
        self.lo = list(cfg.limits_min)
        self.hi = list(cfg.limits_max)

    def _joint_angles(self, leg, x, y, z):
        """Joint angles for a body point into self.ang; returns OK or a reach reason."""
        px = x - self.hx[leg]
        py = y - self.hy[leg]
        qz = z - self.hz[leg]
        a = sqrt(px * px + py * py)
        r = a - self.l1
        c2 = r * r + qz * qz
        if not c2 == c2:
            return NOT_A_NUMBER
        if c2 > self._far2:
            return TOO_FAR
        if c2 < self._near2 or a < 1e-3:
            return TOO_CLOSE
        theta = atan2(py, px) - self.yaw[leg]
        if theta > pi:
            theta -= _TWO_PI
        elif theta < -pi:
            theta += _TWO_PI
        ang = self.ang
        ang[0] = theta
        ang[1] = atan2(qz, r) + acos(clamp_unit((c2 + self._k_femur) / sqrt(c2 * self._k_femur_den2)))
        ang[2] = acos(clamp_unit((c2 - self._k_tibia) * self._inv_tibia_den))
        return OK

    def solve(self, leg, x, y, z, out):
        """Servo units for leg's foot at body point (x, y, z), into out[leg*3 .. leg*3+2].

        Returns OK or a reason code; on failure out is left unchanged."""
        code = self._joint_angles(leg, x, y, z)
        if code:
            return code
        ang = self.ang
        units = self._units
        n = leg * 3
        for j in range(3):
            # v is the servo value + 0.5: int() of a non-negative float rounds it.
            v = ang[j] * self.gain[n + j] + self.offset[n + j]
            if v < self.lo[n + j] or v >= self.hi[n + j] + 1:
                return COXA_LIMIT + j
            units[j] = int(v)
        out[n] = units[0]
        out[n + 1] = units[1]
        out[n + 2] = units[2]
        return OK

    def angles(self, leg, x, y, z):
        """Joint angles (theta, a1, a0) in radians for a body point, or None if out of reach.

        Not for the control tick (it allocates a tuple); limits are not checked."""
        if self._joint_angles(leg, x, y, z):
            return None
        return self.ang[0], self.ang[1], self.ang[2]

    def fk(self, leg, theta, a1, a0):
        """Body-frame foot point (x, y, z) of leg for joint angles in radians."""
        u = self.l1 + self.l2 * cos(a1) + self.l3 * cos(a1 - a0)
        z = self.l2 * sin(a1) + self.l3 * sin(a1 - a0)
        yaw = self.yaw[leg] + theta
        return (self.hx[leg] + u * cos(yaw), self.hy[leg] + u * sin(yaw), self.hz[leg] + z)

    def unit_to_angle(self, n, units):
        """Joint angle (radians) a servo value stands for, servo index n (leg * 3 + joint)."""
        return (units - self.offset[n] + 0.5) / self.gain[n]

    def angle_to_unit(self, n, angle):
        """Nearest servo value for a joint angle (radians); may be outside the limits."""
        return int(angle * self.gain[n] + self.offset[n])

    def fk_units(self, leg, u0, u1, u2):
        """Body-frame foot point for three servo values of one leg."""
        n = leg * 3
        return self.fk(leg, self.unit_to_angle(n, u0), self.unit_to_angle(n + 1, u1),
                       self.unit_to_angle(n + 2, u2))

    def check_point(self, leg, x, y, z):
        """Reason code for a foot target without touching any state (command validation)."""
        scratch = [0] * 12
        return self.solve(leg, x, y, z, scratch)
