"""MPU-6050 over I2C: probe, configure (DLPF, sample rate, +-250 deg/s), read the gyro Z FIFO and the
accelerometer into preallocated buffers (no allocation per read)."""
from compat import const

ADDR = const(0x68)
_SMPLRT_DIV = const(0x19)
_CONFIG = const(0x1A)
_GYRO_CONFIG = const(0x1B)
_ACCEL_CONFIG = const(0x1C)
_FIFO_EN = const(0x23)
_INT_STATUS = const(0x3A)
_ACCEL_XOUT_H = const(0x3B)
_GYRO_ZOUT_H = const(0x47)
_USER_CTRL = const(0x6A)
_PWR_MGMT_1 = const(0x6B)
_FIFO_COUNTH = const(0x72)
_FIFO_R_W = const(0x74)
_WHO_AM_I = const(0x75)
WHO_AM_I_VALUE = const(0x68)
_ZG_FIFO = const(0x10)
_FIFO_ON = const(0x40)
_FIFO_RESET = const(0x04)
_FIFO_OFLOW = const(0x10)
_CLK_PLL_X = const(0x01)  # awake (SLEEP clear), clocked from the X gyro's PLL
GYRO_OUT_HZ = const(1000)  # gyro output rate with the DLPF on
LSB_PER_DPS = const(131)   # FS_SEL 0: +-250 deg/s
LSB_PER_G = const(16384)   # AFS_SEL 0: +-2 g
FIFO_CHUNK = const(32)     # bytes per FIFO read transfer (16 samples)


def _s16(b, i):
    v = (b[i] << 8) | b[i + 1]
    return v - 65536 if v & 0x8000 else v


class MPU6050:
    """One chip on an I2C bus. fifo=True: every gyro Z sample (at rate_hz) goes through the FIFO and
    read_gyro() sums them; fifo=False: read_gyro() takes the one DLPF-filtered sample in GYRO_ZOUT.
    After read_gyro(): gz_sum, gz_n (samples), gz_min, gz_max. After read_accel(): ax, ay, az (LSB).
    I2C failures raise OSError; the caller decides what they mean."""

    def __init__(self, i2c, addr=ADDR, dlpf=3, rate_hz=200, fifo=True):
        self.i2c = i2c
        self.addr = addr
        self.dlpf = dlpf
        self.div = GYRO_OUT_HZ // rate_hz - 1
        self.rate_hz = GYRO_OUT_HZ // (self.div + 1)
        self.fifo = fifo
        self._b1 = bytearray(1)
        self._b2 = bytearray(2)
        self._b4 = bytearray(4)
        self._b6 = bytearray(6)
        self._chunk = bytearray(FIFO_CHUNK)
        mv = memoryview(self._chunk)
        self._views = [mv[:n] for n in range(0, FIFO_CHUNK + 1, 2)]
        self.gz_sum = self.gz_n = self.gz_min = self.gz_max = 0
        self.ax = self.ay = 0
        self.az = LSB_PER_G
        self.overflows = 0

    def _write(self, reg, value):
        self._b1[0] = value
        self.i2c.writeto_mem(self.addr, reg, self._b1)

    def who_am_i(self):
        self.i2c.readfrom_mem_into(self.addr, _WHO_AM_I, self._b1)
        return self._b1[0]

    def start(self):
        """Probe, wake and configure. Returns None, or why the chip cannot be used."""
        try:
            who = self.who_am_i()
        except OSError:
            return "no answer at 0x%02x" % self.addr
        if who != WHO_AM_I_VALUE:
            return "WHO_AM_I 0x%02x at 0x%02x (want 0x68)" % (who, self.addr)
        try:
            self._write(_PWR_MGMT_1, _CLK_PLL_X)
            self._write(_SMPLRT_DIV, self.div)
            self._write(_CONFIG, self.dlpf)
            self._write(_GYRO_CONFIG, 0)
            self._write(_ACCEL_CONFIG, 0)
            b = self._b4
            self.i2c.readfrom_mem_into(self.addr, _SMPLRT_DIV, b)
            if b[0] != self.div or b[1] != self.dlpf or b[2] or b[3]:
                return "configuration did not stick"
            if self.fifo:
                self._write(_USER_CTRL, 0)
                self._write(_FIFO_EN, _ZG_FIFO)
                self._write(_USER_CTRL, _FIFO_RESET)
                self._write(_USER_CTRL, _FIFO_ON)
        except OSError:
            return "I2C error while configuring"
        return None

    def read_gyro(self):
        """Gyro Z since the last call (FIFO) or now (register). Returns the sample count."""
        i2c, addr = self.i2c, self.addr
        if not self.fifo:
            i2c.readfrom_mem_into(addr, _GYRO_ZOUT_H, self._b2)
            v = _s16(self._b2, 0)
            self.gz_sum = self.gz_min = self.gz_max = v
            self.gz_n = 1
            return 1
        i2c.readfrom_mem_into(addr, _INT_STATUS, self._b1)
        if self._b1[0] & _FIFO_OFLOW:
            # Samples were lost (the reader stalled for over 2.5 s): start afresh.
            self.overflows += 1
            self._write(_USER_CTRL, _FIFO_ON | _FIFO_RESET)
            self.gz_sum = self.gz_n = 0
            return 0
        i2c.readfrom_mem_into(addr, _FIFO_COUNTH, self._b2)
        left = ((self._b2[0] << 8) | self._b2[1]) & ~1
        total = n = 0
        lo, hi = 32767, -32768
        buf = self._chunk
        while left > 0:
            k = FIFO_CHUNK if left > FIFO_CHUNK else left
            i2c.readfrom_mem_into(addr, _FIFO_R_W, self._views[k >> 1])
            for i in range(0, k, 2):
                v = _s16(buf, i)
                total += v
                if v < lo:
                    lo = v
                if v > hi:
                    hi = v
            n += k >> 1
            left -= k
        self.gz_sum = total
        self.gz_n = n
        self.gz_min = lo
        self.gz_max = hi
        return n

    def read_accel(self):
        """Accelerometer X, Y, Z (LSB, 16384 per g) into ax, ay, az."""
        b = self._b6
        self.i2c.readfrom_mem_into(self.addr, _ACCEL_XOUT_H, b)
        self.ax = _s16(b, 0)
        self.ay = _s16(b, 2)
        self.az = _s16(b, 4)
