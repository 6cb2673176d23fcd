"""Heading from the MPU-6050: gyro bias measured at rest, yaw integrated every tick, falls, failures.

All per-tick arithmetic is on small integers (no float, no allocation). Yaw and the bias are kept
in 1/16 LSB: one gyro Z FIFO sample adds raw * 16 - bias16, so a full turn is
360 * 131 * 16 * rate_hz units (150 912 000 at 200 Hz, well inside a small int)."""
from math import atan2, sqrt
from compat import const
from mpu6050 import LSB_PER_DPS

_SCALE = const(16)
STILL_LSB = const(131)     # samples spreading more than 1 deg/s: the robot is not at rest
BIAS_SAMPLES = const(100)  # 0.5 s at 200 Hz: the first estimate, then refined while still
BIAS_MAX = const(1600)     # 8 s: a long rest restarts the window (the bias drifts)
FAIL_TICKS = const(3)      # ticks in a row of I2C errors or an empty FIFO: the IMU failed
STUCK_S = const(2)         # identical readings for 2 s: stuck (noise moves a live chip)
FALL_MS = const(200)       # roll or pitch past 45 deg this long: fallen

NOTHING = const(0)
FAILED = const(1)
FELL = const(2)


class Heading:
    """Yaw, bias, tilt and health of one IMU. update(still) once per tick; `still` says the robot
    is commanded to stand still (the bias is measured only then)."""

    def __init__(self, imu, tick_hz):
        self.imu = imu
        self.ok = False          # answering and in use
        self.failure = None      # why it is not in use
        self.errors = 0          # failed I2C transfers
        self.calibrated = False  # a bias measured at rest
        self.bias16 = 0
        self.yaw = 0
        self.full = 360 * LSB_PER_DPS * _SCALE * imu.rate_hz
        self._half = self.full // 2
        self._bad = 0
        self._empty = 0
        self._same = 0
        self._lz = self._lx = self._ly = self._lza = 0
        self._tilt = 0
        self.fell = False
        self._reset_window()
        self.set_rate(tick_hz)

    def set_rate(self, hz):
        self.fall_ticks = max(1, FALL_MS * hz // 1000)
        self.stuck_ticks = STUCK_S * hz

    def start(self):
        """Probe and configure; None when in use, else the reason (also kept in failure)."""
        why = self.imu.start()
        if why is None:
            self.ok = True
        self.failure = why
        return why

    def fail(self, why):
        self.ok = False
        self.failure = why
        return FAILED

    def _reset_window(self):
        self._wn = 0
        self._wsum = 0
        self._wmin = 32767
        self._wmax = -32768
        self._wyaw = self.yaw

    def update(self, still):
        """One tick: read, integrate, measure the bias if still, watch the tilt. Returns NOTHING,
        FAILED (just stopped working: see failure) or FELL (just tipped past 45 deg)."""
        if not self.ok:
            return NOTHING
        imu = self.imu
        try:
            n = imu.read_gyro()
            imu.read_accel()
        except OSError:
            self.errors += 1
            self._bad += 1
            return self.fail("I2C errors") if self._bad >= FAIL_TICKS else NOTHING
        self._bad = 0
        if n == 0:
            self._empty += 1
            return self.fail("no data") if self._empty >= FAIL_TICKS else NOTHING
        self._empty = 0
        gz = imu.gz_max
        ax = imu.ax
        ay = imu.ay
        az = imu.az
        if (imu.gz_min == gz and gz == self._lz and ax == self._lx and ay == self._ly
                and az == self._lza):
            self._same += 1
            if self._same >= self.stuck_ticks:
                return self.fail("stuck value")
        else:
            self._same = 0
        self._lz = gz
        self._lx = ax
        self._ly = ay
        self._lza = az
        before = self.yaw
        y = before + imu.gz_sum * _SCALE - n * self.bias16
        if y >= self._half:
            y -= self.full
        elif y < -self._half:
            y += self.full
        self.yaw = y
        if still:
            self._measure_bias(imu, n, before)
        elif self._wn:
            self._reset_window()
        return self._watch_tilt(ax, ay, az)

    def _measure_bias(self, imu, n, before):
        if self._wn == 0:
            self._wyaw = before
        if imu.gz_min < self._wmin:
            self._wmin = imu.gz_min
        if imu.gz_max > self._wmax:
            self._wmax = imu.gz_max
        if self._wmax - self._wmin > STILL_LSB:
            self._reset_window()  # it moved (pushed, or still settling): start again
            return
        self._wsum += imu.gz_sum
        self._wn += n
        if self._wn >= BIAS_SAMPLES:
            wn = self._wn
            self.bias16 = (self._wsum * _SCALE + wn // 2) // wn
            # At rest nothing turned: what the old bias integrated over the window is undone.
            if not self.calibrated:
                self._wyaw = 0  # the heading counts from the first rest
                self.calibrated = True
            self.yaw = self._wyaw
            if wn >= BIAS_MAX:
                self._reset_window()

    def _watch_tilt(self, ax, ay, az):
        # roll past 45 deg: |ay| > az (also upside down); pitch: ax^2 > ay^2 + az^2 (>> 4: small ints)
        over = ay > az or -ay > az
        if not over:
            x = ax >> 4
            y = ay >> 4
            z = az >> 4
            over = x * x > y * y + z * z
        if not over:
            self._tilt = 0
            self.fell = False
            return NOTHING
        self._tilt += 1
        if self._tilt >= self.fall_ticks and not self.fell:
            self.fell = True
            return FELL
        return NOTHING

    def report(self):
        """`imu`'s text: present, bias, heading, tilt, errors."""
        if not self.ok:
            return "imu off: %s; errors=%d; open loop" % (self.failure, self.errors)
        roll, pitch = tilt_degrees(self.imu)
        return "imu mpu6050 heading=%.2f bias=%.3f deg/s calibrated=%s roll=%.1f pitch=%.1f errors=%d" % (
            self.degrees(self.yaw), self.bias16 / (_SCALE * LSB_PER_DPS),
            "yes" if self.calibrated else "no", roll, pitch, self.errors)

    def degrees(self, units):
        """Heading units -> degrees."""
        return units * 360.0 / self.full

    def units(self, deg):
        """Degrees -> heading units."""
        return int(deg * self.full / 360.0)

    def wrap(self, units):
        """Into -half turn .. +half turn."""
        return (units + self._half) % self.full - self._half


def tilt_degrees(imu):
    """(roll, pitch) in degrees from the last accelerometer reading (REP-103 signs)."""
    ax, ay, az = imu.ax, imu.ay, imu.az
    k = 57.29578
    return k * atan2(ay, az), k * atan2(-ax, sqrt(ay * ay + az * az))
