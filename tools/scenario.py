"""Scripted controller sessions on a fake clock; runs unchanged on CPython and MicroPython.

Used by the differential tests (CPython vs the MicroPython VM must give byte-identical servo
frames and reply lines) and by the tick benchmark's sessions (tools/bench_sessions.py)."""
import health
import heading
import mpu6050
import steer
import rx28
import rx28_bus
from controller import Controller
from phone import Phone
from robot_config import RobotConfig

# Each step: (seconds to run before it, bytes to send or None). Lines end in CR LF as typed.
SCENARIOS = {
    "walk": ((0.2, b"walk 2.5 0 0 3 30 2\r\n"), (6.0, None)),
    "turn": ((0.2, b"walk 2 0 6 3 30 2\r\n"), (6.0, None)),
    "rotate": ((0.2, b"walk 0 0 5 3 30 2\r\n"), (6.0, None)),
    "pose": ((0.2, b"pose 1 -1 0.5 12 5 -4 20\r\n"), (3.0, b"stand\r\n"), (3.0, None)),
    "stop": ((0.2, b"walk 2.5 0 0\r\n"), (0.7, b"x\r\n"), (0.2, b"stop\r\n"), (3.0, b"status\r\n"),
             (0.1, None)),
    "bad_input": ((0.1, b"walk 9 0 0\r\n"), (0.1, b"dance\r\n"), (0.1, b"walk 1 nan 0\r\n"),
                  (0.1, b"pose 0 0 0 0 0\r\n"), (0.1, b"walk 6 6 0\r\n"),
                  (0.1, b"\xff\xfe walk\r\n"), (0.1, b"W" * 90 + b"\r\n"), (0.1, b"gait trot\r\n"),
                  (0.1, b"Speed 20\r\n"), (0.1, b"timeout 0.5\r\n"), (0.2, None)),
    "deadman": ((0.2, b"F"), (0.5, b"F"), (3.0, None)),
    "trot": ((0.2, b"gait trot\r\n"), (0.1, b"walk 2.5 0 4 3 30 3\r\n"), (6.0, None)),
    "keys": ((0.2, b"5"), (0.1, b"G"), (1.5, b"S"), (2.0, b"L"), (1.0, b"S"), (2.0, None)),
}
# Sessions with the heading hold on: an IMU (DriftIMU) whose gyro reads 1 deg/s more once the
# first command is sent than at rest, so the hold steers against it; "turn" measures with it.
HELD = {
    "held_walk": ((0.8, b"walk 2.5 0 0 3 30 2\r\n"), (6.0, None)),
    "held_keys": ((0.8, b"5"), (0.1, b"G"), (1.5, b"S"), (2.0, b"L"), (1.0, b"S"), (2.0, None)),
    "held_trot": ((0.8, b"gait trot\r\n"), (0.1, b"walk 2.5 0 4 3 30 2\r\n"), (6.0, None)),
    "held_turn": ((0.8, b"turn 30\r\n"), (6.0, b"status\r\n"), (0.1, None)),
    # 50 Hz: the trot's cycle (10 ticks) is short, so the hold's gains are cut (steer.SHORT_CYCLE_MS)
    "held_fast_trot": ((0.8, b"timeout 0\r\n"), (0.1, b"rate 50\r\n"), (0.1, b"gait trot\r\n"),
                       (0.1, b"walk 2.5 0 0 3 60 16\r\n"), (5.0, None)),
}
SCENARIOS.update(HELD)

class RecordingUART:
    """Servo or Bluetooth UART that keeps what was written (or only counts it)."""

    def __init__(self, keep):
        self.keep = keep
        self.out = []
        self.count = 0

    def write(self, buf):
        self.count += 1
        if self.keep:
            self.out.append(bytes(buf))
        return len(buf)

    def any(self):
        return 0

    def readinto(self, buf, n=-1):
        return None


class ServoUART(RecordingUART):
    """Counts frames and answers every READ of the health registers like a well RX-28 (14.8 V,
    35 C, no load), from prebuilt replies: it allocates nothing per call."""

    def __init__(self):
        RecordingUART.__init__(self, False)
        self.replies = {}
        for sid in range(1, 13):
            r = bytearray([0xFF, 0xFF, sid, 6, 0, 0, 0, 148, 35, 0])
            r[9] = rx28.checksum(r, 2, 9)
            self.replies[sid] = bytes(r)
        self.reply = b""
        self.pos = 0

    def write(self, buf):
        self.count += 1
        if len(buf) == 8 and buf[4] == rx28.READ and buf[5] == health.HEALTH_ADDR:
            self.reply = self.replies.get(buf[2], b"")
            self.pos = 0
        return len(buf)

    def any(self):
        return len(self.reply) - self.pos

    def readinto(self, buf, n=-1):
        k = len(self.reply) - self.pos
        if k > len(buf):
            k = len(buf)
        if 0 <= n < k:
            k = n
        for i in range(k):
            buf[i] = self.reply[self.pos + i]
        self.pos += k
        return k


class NullPin:
    def value(self, v=None):
        return 0


class FakeClock:
    def __init__(self):
        self.ms = 0

    def now(self):
        return self.ms

    def us(self):
        return self.ms * 1000


class DriftIMU:
    """An I2C bus with an MPU-6050 at 0x68 that allocates nothing: 8 gyro Z FIFO samples per read
    of `rate` LSB (131 per deg/s) with a 1-LSB dither, the accelerometer 1 g up."""

    def __init__(self):
        self.regs = bytearray(128)
        self.regs[0x75] = 0x68
        self.rate = 0
        self.k = 0

    def writeto_mem(self, addr, reg, buf):
        self.regs[reg] = buf[0]

    def readfrom_mem_into(self, addr, reg, buf):
        if reg == 0x72:  # FIFO count: 16 bytes
            buf[0] = 0
            buf[1] = 16
        elif reg == 0x74:
            for i in range(0, len(buf), 2):
                self.k ^= 1
                v = (self.rate + self.k) & 0xFFFF
                buf[i] = v >> 8
                buf[i + 1] = v & 0xFF
        elif reg == 0x3B:
            for i in range(len(buf)):
                buf[i] = 0
            buf[4] = 0x40
        else:
            for i in range(len(buf)):
                buf[i] = self.regs[reg + i]


def attach_imu(ctl):
    """The heading hold on ctl with a DriftIMU, as main.py attaches a real one -> the chip."""
    chip = DriftIMU()
    hd = heading.Heading(mpu6050.MPU6050(chip), ctl.cfg.tick_hz)
    hd.start()
    ctl.steer = steer.Steer(ctl, hd)
    return chip


def make(keep_frames=True, hz=25, with_health=False, uart=None):
    """A controller and its phone layer, standing up, on a fake clock with recording bus and replies.

    with_health: the per-tick health READ on, as main.py builds it, with servos that answer
    (uart: those servos' UART instead of a ServoUART)."""
    cfg = RobotConfig()
    cfg.tick_hz = hz
    clock = FakeClock()
    with_health = with_health or uart is not None
    if uart is None:
        uart = ServoUART() if with_health else RecordingUART(keep_frames)
    bus = rx28_bus.Bus(uart, NullPin(), cfg.servo_baud)
    replies = []
    ctl = Controller(cfg, bus, replies.append, clock.now, clock.us)
    if with_health:
        ctl.health = health.HealthMonitor(cfg, bus)
    phone = Phone(ctl, replies.append)
    phone.command("torque", ("on",))
    return ctl, phone, clock, uart, replies


def advance(ctl, phone, clock, seconds):
    """Run the controller for simulated seconds: the main loop every 10 ms, ticks on period."""
    period = 1000 // ctl.cfg.tick_hz
    end = clock.ms + int(seconds * 1000)
    while clock.ms < end:
        clock.ms += 10 if period >= 10 else period
        if clock.ms % period == 0:
            ctl.plan()  # main.py's loop plans the tick in its last ms before it falls due
            ctl.tick()
        phone.poll(clock.ms)


def run_scenario(name):
    """-> (frames as hex strings, reply lines) of one scripted session."""
    ctl, phone, clock, uart, replies = make()
    chip = attach_imu(ctl) if name in HELD else None
    advance(ctl, phone, clock, 2.7)  # stand up
    del uart.out[:]
    del replies[:]
    for wait, data in SCENARIOS[name]:
        advance(ctl, phone, clock, wait)
        if data is not None:
            phone.feed(data, clock.ms)
            if chip is not None:
                chip.rate = 131
    return [hexlify(f) for f in uart.out], replies


def hexlify(b):
    return "".join("%02x" % x for x in b)
