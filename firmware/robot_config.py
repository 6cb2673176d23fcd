"""Robot configuration: leg geometry, servo map, calibration and limits (calib_store checks and applies overrides)."""

# Body frame everywhere: x forward, y left, z up, origin at the body centre; cm and degrees.
# Legs are numbered as in the thesis: 0 right front, 1 left front, 2 left rear, 3 right rear.
# Diagonal pairs are {0, 2} and {1, 3}. Each leg lists its joints as coxa, femur, tibia.

LEG_NAMES = ("right front", "left front", "left rear", "right rear")
JOINT_NAMES = ("coxa", "femur", "tibia")
N_LEGS = 4
N_SERVOS = 12

UNITS_PER_DEG = 1023 / 300  # RX-28: 0..1023 over 0..300 degrees, 512 = centre
POSITION_MAX = 1023
SERVO_RATES = (57600, 1000000)  # servo bus bit rates: the RX-28 as sold, and its fastest

# Servo IDs per leg (coxa, femur, tibia), thesis table 3.1.
DEFAULT_IDS = ((3, 2, 1), (9, 8, 7), (12, 11, 10), (6, 5, 4))
# Servo value at the calibration pose, thesis table 3.2, by servo ID.
DEFAULT_CENTRES = {1: 650, 2: 393, 3: 427, 4: 700, 5: 415, 6: 670,
                   7: 700, 8: 420, 9: 350, 10: 720, 11: 470, 12: 650}
# Joint angles (deg) the calibration pose stands for: coxa along its mounting yaw,
# femur horizontal, tibia square to the femur (pointing down).
CALIB_ANGLES_DEG = (0.0, 0.0, 90.0)
# Servo rotation sign per joint: +1 when a growing servo value raises the joint angle.
# The right legs are mirror images of the left ones. Check on your robot (`dir ID 1|-1`).
DEFAULT_DIRECTIONS = ((1, -1, -1), (1, 1, 1), (1, 1, 1), (1, -1, -1))
# Joint travel allowed around the calibration pose, degrees (low, high) per joint.
JOINT_RANGE_DEG = ((-75.0, 75.0), (-75.0, 90.0), (-70.0, 70.0))


def _default_limits(centre, direction, joint):
    lo, hi = JOINT_RANGE_DEG[joint]
    a = centre + direction * lo * UNITS_PER_DEG
    b = centre + direction * hi * UNITS_PER_DEG
    if a > b:
        a, b = b, a
    return max(0, int(a + 0.5)), min(POSITION_MAX, int(b + 0.5))


class RobotConfig:
    """All tunable numbers of the robot. Servo arrays are indexed leg * 3 + joint."""

    def __init__(self):
        self.l1 = 3.0  # coxa, cm (the thesis gives no lengths: a fit to its reach)
        self.l2 = 5.5  # femur
        self.l3 = 9.0  # tibia
        self.hips = [[6.0, -6.0, 0.0], [6.0, 6.0, 0.0], [-6.0, 6.0, 0.0], [-6.0, -6.0, 0.0]]
        self.hip_yaw_deg = [-45.0, 45.0, 135.0, -135.0]
        # Thesis table 3.3 gives the default feet relative to each hip: (+-6.4, +-6.4, -9.3).
        rel = ((6.4, -6.4, -9.3), (6.4, 6.4, -9.3), (-6.4, 6.4, -9.3), (-6.4, -6.4, -9.3))
        self.default_feet = [[self.hips[i][k] + rel[i][k] for k in range(3)] for i in range(N_LEGS)]
        self.servo_ids = [DEFAULT_IDS[i][j] for i in range(N_LEGS) for j in range(3)]
        self.centres = [DEFAULT_CENTRES[s] for s in self.servo_ids]
        self.directions = [DEFAULT_DIRECTIONS[i][j] for i in range(N_LEGS) for j in range(3)]
        self.calib_angles_deg = list(CALIB_ANGLES_DEG)
        self.limits_min = []
        self.limits_max = []
        for n in range(N_SERVOS):
            lo, hi = _default_limits(self.centres[n], self.directions[n], n % 3)
            self.limits_min.append(lo)
            self.limits_max.append(hi)
        self.tick_hz = 25
        self.servo_baud = 57600
        self.saved_baud = None  # the rate calib.json holds (calib_store.load), tried first at boot
        self.servo_delay_us = 500  # us: the servos' return delay (register 5 x 2 us; `servo delay`)
        self.battery_dv = 140   # low-battery cut-off, 0.1 V: a 4S LiPo at 3.5 V a cell under load
        self.walk_speed = 30.0  # cm/s, foot speed of the trajectory
        self.step_lift = 3.0    # cm, default swing height z
        self.max_reach_margin = 0.0  # cm kept off full leg extension

    @property
    def period(self):
        return 1.0 / self.tick_hz

    def servo_index(self, servo_id):
        """Index 0..11 of a servo ID, or -1."""
        for n in range(N_SERVOS):
            if self.servo_ids[n] == servo_id:
                return n
        return -1
