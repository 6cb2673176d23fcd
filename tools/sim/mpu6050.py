"""Register-level MPU-6050 for the stub machine.I2C, fed with the twin's body rates and specific force.

What the firmware's driver sees is what a chip would send: the register file of RM-MPU-6000A
(WHO_AM_I, PWR_MGMT_1 sleep/reset, SMPLRT_DIV, CONFIG DLPF, GYRO/ACCEL_CONFIG full scale,
FIFO_EN, USER_CTRL, INT_STATUS, FIFO_COUNT, FIFO_R_W, the data registers), big-endian signed
16-bit samples, a 1024-byte FIFO that drops its oldest bytes on overflow. The sensor errors
are drawn from the seed within the product specification (PS-MPU-6000A, 25 C): gyro zero-rate
offset up to +-20 deg/s per axis plus a slow drift, sensitivity +-3 %, cross-axis +-2 %, rate
noise 0.005 deg/s/sqrt(Hz), accelerometer offsets +-50 mg (x, y) and +-80 mg (z), sensitivity
+-3 %, noise 400 ug/sqrt(Hz). The internal rate is the physics step (1 kHz, the gyro output
rate with the DLPF on; with the DLPF off the chip samples at 8 kHz, modelled at 1 kHz too).
"""
import math
import random

WHO_AM_I_VALUE = 0x68
SMPLRT_DIV, CONFIG, GYRO_CONFIG, ACCEL_CONFIG, FIFO_EN = 0x19, 0x1A, 0x1B, 0x1C, 0x23
INT_STATUS, DATA, USER_CTRL, PWR_MGMT_1 = 0x3A, 0x3B, 0x6A, 0x6B
FIFO_COUNTH, FIFO_R_W, WHO_AM_I = 0x72, 0x74, 0x75
FIFO_SIZE = 1024
DLPF_HZ = (256, 188, 98, 42, 20, 10, 5, 256)   # gyro bandwidth per DLPF_CFG
GYRO_LSB = (131.0, 65.5, 32.8, 16.4)            # LSB per deg/s per FS_SEL
ACCEL_LSB = (16384, 8192, 4096, 2048)           # LSB per g per AFS_SEL
G = 9.80665
DRIFT_DPS_PER_S = 0.001   # bias drift trend up to +-0.06 deg/s per minute (warming board)
WALK_DPS_PER_RTS = 0.0005  # plus a random walk, deg/s per sqrt(s)
NOISE_DPS_RTHZ = 0.005
ACCEL_NOISE_G_RTHZ = 400e-6


def _s16(v):
    v = int(round(v))
    return max(-32768, min(32767, v)) & 0xFFFF


class MPU6050Model:
    """The chip: `read`/`write` for the I2C stub, `update(gyro_rad_s, accel_m_s2, dt)` per physics
    step with the true body-frame angular rate and specific force. errors=False: no offsets, gain
    or drift (noise, quantisation, DLPF and sample rate stay). fail: None, or 'nack' (no answer), 'io'
    (transfers fail), 'stuck' (data and FIFO freeze), set at any time by tests and benches."""

    def __init__(self, seed=0, errors=True, rate_hz=1000):
        rng = random.Random(0x6050 + 7919 * seed)  # not the servo zeros' stream
        self.rng = rng
        self.errors = errors
        self.dt_int = 1.0 / rate_hz
        e = 1.0 if errors else 0.0
        self.bias = [e * rng.uniform(-20.0, 20.0) for _ in range(3)]            # deg/s
        self.drift = [e * rng.uniform(-DRIFT_DPS_PER_S, DRIFT_DPS_PER_S) for _ in range(3)]
        gain = [1.0 + e * rng.uniform(-0.03, 0.03) for _ in range(3)]
        # sensitivity on the diagonal, cross-axis coupling off it
        self.m = [[gain[i] if i == j else e * rng.uniform(-0.02, 0.02) for j in range(3)]
                  for i in range(3)]
        self.acc_off = [e * rng.uniform(-0.05, 0.05), e * rng.uniform(-0.05, 0.05),
                        e * rng.uniform(-0.08, 0.08)]                           # g
        self.acc_gain = [1.0 + e * rng.uniform(-0.03, 0.03) for _ in range(3)]
        self.fail = None
        self.reads = 0
        self.writes = 0
        self.power_on()

    # ---- register file --------------------------------------------------------------------
    def power_on(self):
        self.regs = bytearray(128)
        self.regs[WHO_AM_I] = WHO_AM_I_VALUE
        self.regs[PWR_MGMT_1] = 0x40  # asleep
        self.fifo = bytearray()
        self._lp = [[0.0, 0.0] for _ in range(6)]
        self._lp_init = False
        self._since = 0
        self.t = 0.0

    def write(self, reg, data):
        self._check()
        self.writes += 1
        for k, b in enumerate(data):
            r = reg + k
            if r == PWR_MGMT_1 and b & 0x80:
                self.power_on()
                continue
            if r == USER_CTRL and b & 0x04:
                self.fifo = bytearray()
                b &= ~0x04  # self-clearing
            if r == FIFO_R_W or r >= 0x75:
                continue
            self.regs[r] = b

    def read(self, reg, n):
        self._check()
        self.reads += 1
        out = bytearray()
        r = reg
        for _ in range(n):
            if r == FIFO_R_W:
                if self.fifo:
                    out.append(self.fifo[0])
                    del self.fifo[0]
                else:
                    out.append(0xFF)
                continue  # FIFO reads do not advance the address
            if r == FIFO_COUNTH:
                self._count = len(self.fifo)
                out.append(self._count >> 8)
            elif r == FIFO_COUNTH + 1:
                out.append(getattr(self, "_count", len(self.fifo)) & 0xFF)
            else:
                out.append(self.regs[r & 0x7F])
                if r == INT_STATUS:
                    self.regs[INT_STATUS] = 0  # cleared by reading
            r += 1
        return bytes(out)

    def _check(self):
        if self.fail in ("nack", "io"):
            raise OSError(19 if self.fail == "nack" else 110)

    # ---- the sensor -------------------------------------------------------------------------
    def update(self, gyro_rad_s, accel_m_s2, dt=0.001):
        """One physics step of dt seconds with the true body-frame rate and specific force."""
        self.t += dt
        rng, e = self.rng, 1.0 if self.errors else 0.0
        for i in range(3):
            self.bias[i] += self.drift[i] * dt + e * WALK_DPS_PER_RTS * math.sqrt(dt) * rng.gauss(0, 1)
        if self.regs[PWR_MGMT_1] & 0x40 or self.fail == "stuck":
            return
        w = [math.degrees(v) for v in gyro_rad_s]
        gyro = [sum(self.m[i][j] * w[j] for j in range(3)) + self.bias[i] for i in range(3)]
        acc = [self.acc_gain[i] * accel_m_s2[i] / G + self.acc_off[i] for i in range(3)]
        sg = NOISE_DPS_RTHZ * math.sqrt(0.5 / dt)  # noise stays without errors: no chip is silent
        sa = ACCEL_NOISE_G_RTHZ * math.sqrt(0.5 / dt)
        raw = [gyro[i] + sg * rng.gauss(0, 1) for i in range(3)]
        raw += [acc[i] + sa * rng.gauss(0, 1) for i in range(3)]
        cfg = self.regs[CONFIG] & 7
        out = self._filter(raw, DLPF_HZ[cfg], dt) if cfg not in (0, 7) else raw
        self._since += 1
        if self._since < self.regs[SMPLRT_DIV] + 1:
            return
        self._since = 0
        self._latch(out)

    def _filter(self, x, bw, dt):
        """Two one-pole stages, each at bw / 0.644 so that the pair is -3 dB at bw."""
        if not self._lp_init:
            self._lp = [[v, v] for v in x]
            self._lp_init = True
        a = 1.0 - math.exp(-2 * math.pi * (bw / 0.644) * dt)
        out = []
        for k, v in enumerate(x):
            s = self._lp[k]
            s[0] += a * (v - s[0])
            s[1] += a * (s[0] - s[1])
            out.append(s[1])
        return out

    def _latch(self, out):
        """A sample: data registers, DATA_RDY, and the FIFO as FIFO_EN selects (register order)."""
        gl = GYRO_LSB[(self.regs[GYRO_CONFIG] >> 3) & 3]
        al = ACCEL_LSB[(self.regs[ACCEL_CONFIG] >> 3) & 3]
        temp = (25.0 - 36.53) * 340
        words = [_s16(out[3] * al), _s16(out[4] * al), _s16(out[5] * al), _s16(temp),
                 _s16(out[0] * gl), _s16(out[1] * gl), _s16(out[2] * gl)]
        for k, v in enumerate(words):
            self.regs[DATA + 2 * k] = v >> 8
            self.regs[DATA + 2 * k + 1] = v & 0xFF
        self.regs[INT_STATUS] |= 0x01
        if not self.regs[USER_CTRL] & 0x40:
            return
        en = self.regs[FIFO_EN]
        sel = []
        if en & 0x08:
            sel += [0, 1, 2]
        if en & 0x80:
            sel.append(3)
        for bit, k in ((0x40, 4), (0x20, 5), (0x10, 6)):
            if en & bit:
                sel.append(k)
        for k in sel:
            self.fifo += bytes((words[k] >> 8, words[k] & 0xFF))
        if len(self.fifo) > FIFO_SIZE:
            del self.fifo[:len(self.fifo) - FIFO_SIZE]
            self.regs[INT_STATUS] |= 0x10
