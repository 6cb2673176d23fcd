"""MPU-6050 driver bytes against the register map, and the twin's register-level chip model."""
import machine
import pytest

import mpu6050
from tools.sim.mpu6050 import MPU6050Model


class FakeChip:
    """A register file that records every transfer; FIFO_R_W pops `fifo`."""

    def __init__(self, who=0x68):
        self.regs = bytearray(128)
        self.regs[0x75] = who
        self.fifo = bytearray()
        self.log = []

    def write(self, reg, data):
        self.log.append(("w", reg, bytes(data)))
        for k, b in enumerate(data):
            self.regs[reg + k] = b

    def read(self, reg, n):
        self.log.append(("r", reg, n))
        if reg == 0x74:
            out, self.fifo = bytes(self.fifo[:n]), self.fifo[n:]
            return out
        if reg == 0x72:
            return bytes((len(self.fifo) >> 8, len(self.fifo) & 0xFF))
        return bytes(self.regs[reg:reg + n])


def _bus(dev, bus_id=1, addr=0x68):
    machine.reset_stub()
    machine.I2C.attach(bus_id, addr, dev)
    return machine.I2C(bus_id, freq=400000)


def _words(*vals):
    """Big-endian signed 16-bit words, as the chip sends them."""
    return bytes(b for v in vals for b in ((v & 0xFFFF) >> 8, v & 0xFF))


def test_start_writes_the_register_map_configuration():
    chip = FakeChip()
    imu = mpu6050.MPU6050(_bus(chip), dlpf=3, rate_hz=200)
    assert imu.start() is None
    writes = [(e[1], e[2]) for e in chip.log if e[0] == "w"]
    assert writes == [
        (0x6B, b"\x01"),   # PWR_MGMT_1: SLEEP clear, clock from the X gyro PLL
        (0x19, b"\x04"),   # SMPLRT_DIV: 1 kHz / (1 + 4) = 200 Hz
        (0x1A, b"\x03"),   # CONFIG: DLPF_CFG 3 (42 Hz)
        (0x1B, b"\x00"),   # GYRO_CONFIG: FS_SEL 0, +-250 deg/s
        (0x1C, b"\x00"),   # ACCEL_CONFIG: AFS_SEL 0, +-2 g
        (0x6A, b"\x00"),   # USER_CTRL: FIFO off while selecting
        (0x23, b"\x10"),   # FIFO_EN: ZG only
        (0x6A, b"\x04"),   # FIFO_RESET
        (0x6A, b"\x40"),   # FIFO_EN on
    ]
    reads = [(e[1], e[2]) for e in chip.log if e[0] == "r"]
    assert reads == [(0x75, 1), (0x19, 4)]  # WHO_AM_I, then the configuration read back
    assert imu.rate_hz == 200
    assert mpu6050.LSB_PER_DPS == 131


def test_fifo_read_sums_big_endian_signed_samples_in_chunks():
    chip = FakeChip()
    imu = mpu6050.MPU6050(_bus(chip))
    vals = [100, -200, 32767, -32768] + list(range(-18, 18))  # 40 samples = 80 bytes
    chip.fifo = bytearray(_words(*vals)) + b"\x12"  # a stray odd byte stays for next time
    del chip.log[:]
    assert imu.read_gyro() == 40
    assert (imu.gz_sum, imu.gz_min, imu.gz_max) == (sum(vals), -32768, 32767)
    sizes = [e[2] for e in chip.log if e[1] == 0x74]
    assert sizes == [32, 32, 16]  # FIFO_CHUNK bytes at a time, into preallocated views
    assert chip.fifo == b"\x12"
    assert [e[1] for e in chip.log][:2] == [0x3A, 0x72]  # INT_STATUS, FIFO_COUNT


def test_fifo_overflow_resets_the_fifo_and_reports_no_samples():
    chip = FakeChip()
    imu = mpu6050.MPU6050(_bus(chip))
    chip.regs[0x3A] = 0x10
    chip.fifo = bytearray(_words(5, 5))
    assert imu.read_gyro() == 0
    assert ("w", 0x6A, b"\x44") in chip.log
    assert imu.overflows == 1


def test_accel_and_register_mode_reads():
    chip = FakeChip()
    imu = mpu6050.MPU6050(_bus(chip), fifo=False)
    chip.regs[0x3B:0x41] = _words(-16384, 1234, 16000)
    chip.regs[0x47:0x49] = _words(-131)
    imu.read_accel()
    assert (imu.ax, imu.ay, imu.az) == (-16384, 1234, 16000)
    assert imu.read_gyro() == 1 and imu.gz_sum == -131


@pytest.mark.parametrize("who, reason", [(0x70, "WHO_AM_I 0x70"), (None, "no answer at 0x68")])
def test_start_refuses_a_wrong_or_missing_chip(who, reason):
    bus = _bus(FakeChip(who) if who is not None else None)
    assert reason in mpu6050.MPU6050(bus).start()


def test_model_follows_the_driver_configuration_and_rate():
    chip = MPU6050Model(seed=5, errors=False)
    imu = mpu6050.MPU6050(_bus(chip), dlpf=3, rate_hz=200)
    assert chip.regs[0x6B] & 0x40  # asleep at power-up
    assert imu.start() is None
    assert chip.regs[0x6B] == 0x01 and chip.regs[0x19] == 4 and chip.regs[0x1A] == 3
    rad = 20.0 / 57.29578
    for _ in range(1000):  # 1 s at 20 deg/s about z, 1 g up
        chip.update((0.0, 0.0, rad), (0.0, 0.0, 9.80665))
    n = imu.read_gyro()
    assert n == 200
    assert abs(imu.gz_sum / 131 / 200 - 20.0 * 0.98) < 20.0 * 0.04  # DLPF settling, noise
    imu.read_accel()
    assert abs(imu.az - 16384) < 100 and abs(imu.ax) < 100


def test_model_errors_stay_within_the_datasheet_and_depend_on_the_seed():
    a, b = MPU6050Model(seed=1), MPU6050Model(seed=2)
    assert a.bias != b.bias
    for m in (a, b):
        assert all(abs(v) <= 20 for v in m.bias)
        assert all(abs(m.m[i][i] - 1) <= 0.03 for i in range(3))
        assert all(abs(v) <= 0.08 for v in m.acc_off)
    assert MPU6050Model(seed=1).bias == a.bias


def test_model_fifo_overflow_and_failure_modes():
    chip = MPU6050Model(seed=0)
    i2c = _bus(chip)
    imu = mpu6050.MPU6050(i2c)
    imu.start()
    for _ in range(3000):  # 600 samples = 1200 bytes > 1024
        chip.update((0, 0, 0), (0, 0, 9.8))
    assert len(chip.fifo) == 1024
    assert imu.read_gyro() == 0 and imu.overflows == 1
    chip.fail = "io"
    with pytest.raises(OSError):
        imu.read_gyro()
