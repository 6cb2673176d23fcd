"""Motion controller + phone layer on a fake clock and bus: phone errors and keys, pin order, deadman, overruns, tick faults, fuzz."""
import copy
import os
import random
import re
import struct
import tempfile

import pytest
from hypothesis import HealthCheck, given, note, settings, strategies as st

import bt_cmd
import bt_reader
import controller
import safety
import machine
import phone
import rx28
import rx28_bus
from robot_config import RobotConfig

LIMITS_MIN = RobotConfig().limits_min
LIMITS_MAX = RobotConfig().limits_max
SERVO_IDS = RobotConfig().servo_ids
# SYNC WRITE from address 30 to the 12 servos: goal positions only (44 bytes, LEN 0x28, 2 bytes
# each) or goal position + moving speed (68 bytes, LEN 0x40, 4 bytes each), by length.
SYNC_PREFIX = {44: bytes([0xFF, 0xFF, 0xFE, 0x28, 0x83, 0x1E, 0x02]),
               68: bytes([0xFF, 0xFF, 0xFE, 0x40, 0x83, 0x1E, 0x04])}
_FRAME = {44: struct.Struct("<" + "BH" * 12), 68: struct.Struct("<" + "BHH" * 12)}


def frame_fields(buf):
    """Decode one SYNC WRITE -> (positions, speeds or None); asserts it is well formed."""
    assert len(buf) in SYNC_PREFIX and buf[:7] == SYNC_PREFIX[len(buf)]
    assert buf[-1] == (~sum(buf[2:-1])) & 0xFF
    f = _FRAME[len(buf)].unpack_from(buf, 7)
    k = 2 if len(buf) == 44 else 3
    assert list(f[0::k]) == SERVO_IDS
    return f[1::k], (f[2::3] if k == 3 else None)


def frame_positions(buf):
    return frame_fields(buf)[0]


def assert_in_limits(frames):
    for buf in frames:
        pos = frame_positions(buf)
        for n in range(12):
            assert LIMITS_MIN[n] <= pos[n] <= LIMITS_MAX[n], (n, pos[n])


class FakeBus:
    """Records every frame; `on_send` runs inside send (to re-enter the tick or to raise). No
    servo ever answers a transaction (scan, servo setup, jog...): each one times out."""
    baud = 57600
    rx_start = rx_len = 0  # no reply bytes ever arrive

    def __init__(self):
        self.frames = []
        self.torque = []
        self.on_send = None

    def read(self, sid, addr, count):
        return rx28.TIMEOUT

    def ping(self, sid):
        return rx28.TIMEOUT, 0

    def write_u8(self, sid, addr, value):
        return rx28.TIMEOUT, 0

    def send(self, buf, n):
        self.frames.append(bytes(buf[:n]))
        if self.on_send is not None:
            self.on_send()
        return n

    def torque_all(self, on):
        self.torque.append(on)


class Robot:
    """A Controller and its Phone on a fake millisecond clock; everything sent is kept in `out`."""

    def __init__(self, bus=None, stand=True):
        self.now = 1000
        self.cfg = RobotConfig()
        self.bus = bus if bus is not None else FakeBus()
        self.out = []
        self.ctl = controller.Controller(self.cfg, self.bus, self.out.append, lambda: self.now)
        # commands that save (battery, servo delay, save) write here, never into the checkout
        self.phone = phone.Phone(self.ctl, self.out.append,
                                 os.path.join(tempfile.mkdtemp(), "calib.json"))
        if stand:
            assert self.phone.command("torque", ("on",)) == "ok torque on, standing up"
            self.tick(standup_ticks())
            assert self.ctl.mode == "idle"
            assert self.out == ["! standing"]
            del self.out[:]

    def clone(self):
        """An independent copy (controller, config, clock, bus, output): cheaper than a new one."""
        r = copy.copy(self)
        r.bus, r.out = FakeBus(), []
        r.phone = copy.deepcopy(self.phone, {id(self.bus): r.bus})
        r.ctl = r.phone.ctl
        r.ctl.clock_ms = lambda: r.now
        r.ctl.send_line = r.phone.send_line = r.out.append
        r.cfg = r.ctl.cfg
        assert r.ctl.bus is r.bus and r.cfg is not self.cfg and r.ctl.kin.cfg is r.cfg
        return r

    @property
    def period_ms(self):
        return 1000 // self.cfg.tick_hz

    def tick(self, n=1):
        for _ in range(n):
            self.now += self.period_ms
            self.ctl.plan()  # the main loop plans the tick that falls due
            self.ctl.tick()
            self.phone.poll(self.now)

    def seconds(self, s):
        self.tick(int(round(s * self.cfg.tick_hz)))

    def feed(self, data):
        """Phone bytes now; returns what the controller sent back meanwhile."""
        n = len(self.out)
        self.phone.feed(data, self.now)
        return self.out[n:]

    def send(self, line):
        """One typed line (CR LF); returns its replies (lines not starting with '!')."""
        return [t for t in self.feed(line.encode() + b"\r\n") if not t.startswith("!")]

    def reply(self, line):
        r = self.send(line)
        assert len(r) == 1, r
        return r[0]

    def run_until(self, pred, seconds=60):
        for _ in range(int(seconds * self.cfg.tick_hz)):
            if pred():
                return True
            self.tick()
        return pred()

    def settle(self, seconds=60):
        c = self.ctl
        return self.run_until(lambda: c.mode not in ("walk", "pose", "standup") and c.traj.done(),
                              seconds)

    def notices(self):
        return [t for t in self.out if t.startswith("!")]

    def replies(self):
        return [t for t in self.out if not t.startswith("!")]


def standup_ticks():
    return int(safety.STANDUP_SECONDS * RobotConfig().tick_hz)


def feet_home(ctl):
    for leg in range(4):
        assert ctl.traj.pos[leg] == pytest.approx(ctl.cfg.default_feet[leg], abs=1e-9)
    return True


# ---------------------------------------------------------------- errors reaching the phone

UNREACHABLE = (r"err unreachable: leg \d \((right|left) (front|rear)\) (out of reach \((too far|too close to the hip)\)|(coxa|femur|tibia) past its limit)"
               r"(; this way it reaches x=\S+ y=\S+ w=\S+ at lift \S+)?")

ERRORS = [
    ("dance", "err unknown command 'dance' (try help)"),
    ("walkk 1 0 0", "err unknown command 'walkk' (try help)"),
    ("walk 1 2", "err walk takes 3 to 6 arguments"),
    ("walk 1 2 3 4 5 6 7", "err walk takes 3 to 6 arguments"),
    ("stop now", "err stop takes no arguments"),
    ("speed", "err speed takes 1 argument"),
    ("pose 0 0 0 0 0", "err pose takes 6 to 7 arguments"),
    ("walk x 0 0", "err 'x' is not a number"),
    ("walk 0x1 0 0", "err '0x1' is not a number"),
    ("pose 0 0 0 10 0 abc", "err 'abc' is not a number"),
    ("walk nan 0 0", "err nan/inf not allowed"),
    ("walk 0 -inf 0", "err nan/inf not allowed"),
    ("walk 0 0 1e999", "err nan/inf not allowed"),
    ("walk 0 0 1e39", "err w must be -30..30 deg"),  # a double on the host (inf on the board)
    ("walk 7 0 0", "err x must be -6..6 cm"),
    ("walk 0 0 31", "err w must be -30..30 deg"),
    ("walk 1 0 0 7", "err z must be 0..6 cm"),
    ("walk 1 0 0 3 0", "err speed must be 1..80 cm/s"),
    ("walk 1 0 0 3 30 2.5", "err '2.5' must be a whole number"),
    ("pose 0 0 0 0 16 0", "err pitch must be -15..15 deg"),
    ("timeout 61", "err timeout must be 0..60 s"),
    ("gait hop", "err gait must be dualpod|crawl|trot"),
    ("torque maybe", "err torque must be on|off"),
    ("rate 30", "err hz must be 25|50|100"),
    ("rate 100", "err rate 100 Hz needs 19842 us per tick at 57600 baud (compute 8036 + bus 11806: "
                 "goal+speed frame 11806) but the period is 10000 us; send 'baud 1000000' first"),
    ("help dance", "err unknown command 'dance' (try help)"),
]


@pytest.mark.parametrize("line,want", ERRORS)
def test_error_reply_reaches_the_phone_and_changes_nothing(line, want):
    r = Robot()
    frames = len(r.bus.frames)
    assert r.send(line) == [want]
    assert r.ctl.mode == "idle" and r.ctl.motion is None
    r.tick(25)
    assert feet_home(r.ctl)
    assert len(r.bus.frames) == frames + 25
    assert r.notices() == []


@pytest.mark.parametrize("line", ["walk 6 6 0", "walk -6 -6 0", "walk 6 0 0 6", "walk 0 6 30",
                                  "walk 6 0 30",
                                  "pose 5 5 5 30 15 15", "pose 0 0 5 0 0 0", "pose 5 5 0 0 0 0",
                                  "pose -5 -5 -5 -30 0 0"])
def test_unreachable_names_the_leg_and_reason(line):
    r = Robot()
    reply = r.reply(line)
    assert re.fullmatch(UNREACHABLE, reply), reply
    r.tick(10)
    assert r.ctl.mode == "idle" and feet_home(r.ctl)


def test_unreachable_walk_6_6_0_text():
    assert Robot().reply("walk 6 6 0") == ("err unreachable: leg 1 (left front) out of reach (too far); "
                                           "this way it reaches x=3.3 y=3.3 w=0 at lift 3")


@pytest.mark.parametrize("line", ["walk 5.9 0 0", "walk 0 6 0", "walk 4 4 20", "walk 4 -4 10 5",
                                  "walk -6 0 -30 6"])
def test_an_unreachable_walk_says_how_far_that_way_reaches(line):
    r = Robot()
    reply = r.reply(line)
    assert re.fullmatch(UNREACHABLE, reply) and "reaches" in reply, reply
    got = dict(kv.split("=") for kv in reply.split("reaches ")[1].replace(" at lift ", " z=").split())
    asked = [float(v) for v in line.split()[1:]]
    x, y, w = (float(got[k]) for k in "xyw")
    # the same direction, a bit shorter, and it walks
    for a, g in zip(asked, (x, y, w)):
        assert abs(g) <= abs(a) and (g == 0 or (g > 0) == (a > 0))
    assert max(abs(g) / abs(a) for a, g in zip(asked, (x, y, w)) if a) > 0.5
    assert r.reply(line) == reply  # asked again (a held key): the same refusal, remembered
    assert r.reply("walk %g %g %g %s 30 1" % (x, y, w, got["z"])).startswith("ok walk")


def test_busy_while_walking():
    r = Robot()
    assert r.reply("walk 2.5 0 0") == "ok walk x=2.5 y=0 w=0 z=3 speed=30 cycles=continuous"
    r.tick(5)
    assert r.reply("pose 0 0 0 10 0 0") == "err busy: walk; send 'stop' first"
    assert r.reply("gait crawl") == "err busy: walk; send 'stop' first"
    assert r.reply("relax") == "err busy: walk; send 'stop' first"  # limp mid-step would drop it
    assert r.reply("torque off") == "err busy: walk; send 'stop' first"
    assert r.ctl.torque and r.bus.torque == [True]
    assert r.reply("rate 50") == "err busy: walk; send 'stop' first"
    assert r.ctl.mode == "walk" and r.ctl.gait.name == "dualpod" and r.cfg.tick_hz == 25
    assert r.reply("stop") == "ok stopping: finishing the step, feet down"
    assert r.settle()
    assert r.reply("gait crawl") == "ok gait crawl"
    assert r.reply("pose 0 0 0 10 0 0") == "ok pose 0 0 0 10 0 0"
    r.tick(2)
    assert r.reply("walk 1 0 0") == "err busy: posed; send 'stand' first"
    assert r.settle()
    assert r.reply("walk 1 0 0") == "err busy: posed; send 'stand' first"
    assert r.reply("stand") == "ok default stance 0 0 0 0 0 0"
    assert r.settle() and feet_home(r.ctl)
    assert r.reply("walk 1 0 0 3 30 1") == "ok walk x=1 y=0 w=0 z=3 speed=30 cycles=1"


def test_help_walk_states_the_deadman_rule():
    r = Robot()
    assert r.reply("help walk") == (
        "ok walk x,y:-6..6cm w:-30..30deg [z:0..6cm] [speed:1..80cm/s] [cycles:0..1000] | walk: step "
        "x y (cm), turn w (deg) per half-cycle, lift z (cm), foot speed (cm/s) | cycles 0: until stop or "
        "the deadman: 1 s after a drive key, 10 s after a typed walk (timeout s sets it); an "
        "unreachable walk's err says how far that way reaches")
    r.reply("timeout 2")
    assert "2 s after a drive key, 20 s after a typed walk" in r.reply("help walk")


def test_a_hold_fault_is_in_status_until_stand():
    r = Robot()
    r.ctl._freeze("leg 0 (right front): out of reach (too far)")
    status = r.reply("status")
    assert status.startswith("ok mode=hold ") and " faults=1 " in status
    assert status.endswith(" rate=25 | fault: leg 0 (right front): out of reach (too far)")
    r.reply("stand")
    assert r.settle() and "fault" not in r.reply("status").split("faults=1")[1]


def test_motion_needs_torque():
    r = Robot(stand=False)
    assert r.reply("walk 1 0 0") == "err torque is off: send 'torque on' first"
    assert r.reply("pose 0 0 0 5 0 0") == "err torque is off: send 'torque on' first"
    assert r.feed(b"F") == []
    r.tick(10)
    assert r.ctl.mode == "relaxed" and r.bus.frames == [] and r.out[-1].startswith("err")
    assert r.reply("torque on") == "ok torque on, standing up"
    assert r.bus.torque == [True]
    assert r.reply("walk 1 0 0 3 30 1") == "ok walk x=1 y=0 w=0 z=3 speed=30 cycles=1"  # queued
    r.tick(standup_ticks() - 1)
    assert r.ctl.mode == "standup"
    r.tick(1)
    assert r.ctl.mode == "walk"
    assert r.settle() and r.notices()[-1] == "! walk done: 1 cycle"
    assert r.reply("relax") == "ok torque off"
    assert r.bus.torque == [True, False] and r.ctl.mode == "relaxed"
    n = len(r.bus.frames)
    r.tick(10)
    assert len(r.bus.frames) == n  # relaxed: nothing on the bus
    assert r.reply("walk 1 0 0") == "err torque is off: send 'torque on' first"
    assert r.reply("estop") == "ok frozen; send 'stand' to step back home or 'relax'"
    assert r.reply("walk 1 0 0") == "err torque is off: send 'torque on' first"


def test_holding_needs_stand():
    r = Robot()
    r.reply("walk 2.5 0 0")
    r.tick(7)
    assert r.reply("estop") == "ok frozen; send 'stand' to step back home or 'relax'"
    assert r.ctl.mode == "hold"
    assert r.reply("walk 1 0 0") == "err holding after a stop or fault: send 'stand' first"
    assert r.reply("pose 0 0 0 5 0 0") == "err holding after a stop or fault: send 'stand' first"
    assert r.reply("stand") == "ok stepping back to the default stance"
    assert r.settle() and r.notices()[-1] == "! stance reached" and feet_home(r.ctl)
    assert_in_limits(r.bus.frames)


def test_long_and_non_ascii_lines_are_discarded_with_one_err():
    r = Robot()
    line = b"walk 2.5 0 0" + b" " * 68 + b"1"  # 81 bytes
    assert r.feed(line + b"\r\n") == ["err line too long (max 80)"]
    assert r.feed(b"walk 2.5 0 0" + b" " * 200 + b"\n") == ["err line too long (max 80)"]
    assert r.feed("walk 2.5 0 0 é\r\n".encode()) == ["err non-text input ignored (send text lines or drive keys)"]
    assert r.feed(b"walk 2.5\x00 0 0\r\n") == ["err non-text input ignored (send text lines or drive keys)"]
    r.tick(10)  # typed apart: a line of nothing but garbage gets its own err
    assert r.feed(b"\xff\xfe\r\n") == ["err non-text input ignored (send text lines or drive keys)"]
    r.tick(10)
    assert r.ctl.mode == "idle" and feet_home(r.ctl)
    # 80 bytes exactly is a line; the reader is back in step after the discarded ones
    assert r.feed(b"walk 2.5 0 0" + b" " * 68 + b"\r\n") == [
        "ok walk x=2.5 y=0 w=0 z=3 speed=30 cycles=continuous"]


def test_one_reply_per_line_in_one_burst():
    r = Robot()
    lines = [b"status", b"dance", b"walk 1 2", b"speed 20", b"", b"  ", b"help walk", b"x",
             b"Status", b"timeout 2", b"walk nan 0 0"] * 4
    got = r.feed(b"\r\n".join(lines) + b"\r\n")
    assert len(got) == 36  # 44 lines, 8 blank
    assert all(t.startswith("ok") or t.startswith("err ") for t in got)
    assert got[:4] == [got[0], "err unknown command 'dance' (try help)",
                       "err walk takes 3 to 6 arguments", "ok speed 20 cm/s"]


def test_many_short_lines_in_one_read_each_get_a_reply():
    # main.py hands the controller up to 64 bytes a read: 32 two-byte lines
    r = Robot()
    got = r.feed(b"x\n" * 32)
    assert got == ["err unknown command 'x' (try help)"] * 32


def test_status_is_case_insensitive():
    r = Robot()
    for word in ("Status", "STATUS", "status"):
        reply = r.reply(word)
        n = standup_ticks()
        assert reply.startswith("ok mode=idle gait=dualpod ticks=%d " % n)
        assert " errors=0 faults=0 frames=%d " % n in reply


# ---------------------------------------------------------------- drive keys

def test_drive_keys_walk_and_stop_without_replies():
    r = Robot()
    assert r.feed(b"F") == []
    r.tick(1)
    assert r.ctl.mode == "idle"  # held back for key_wait_ms: it could begin a typed line
    r.tick(2)
    assert r.ctl.mode == "walk" and r.ctl.continuous
    front = r.ctl.gait.points[1]
    home = r.cfg.default_feet
    assert front[0][0] - home[0][0] == pytest.approx(phone.KEY_STEP)
    assert front[0][1] == pytest.approx(home[0][1])
    r.tick(20)
    assert r.feed(b"S") == []
    r.tick(3)
    assert r.ctl.gait.stopping
    assert r.settle() and r.ctl.mode == "idle" and feet_home(r.ctl)
    assert r.replies() == []
    n = r.ctl.gait.cycles_done
    assert r.notices() == ["! walk done: %d cycle%s" % (n, "" if n == 1 else "s")]


def test_diagonal_and_turn_keys():
    r = Robot()
    r.feed(b"G")
    r.tick(3)
    front, home = r.ctl.gait.points[1], r.cfg.default_feet
    k = phone.KEY_STEP * 0.7071
    assert front[1][0] - home[1][0] == pytest.approx(k) and front[1][1] - home[1][1] == pytest.approx(k)
    r.feed(b"L")  # re-aims the walk: a left turn in place
    r.tick(3)
    assert r.ctl.gait.points[1] != front
    r.feed(b"9")  # key speed 90 %
    r.tick(3)
    assert r.ctl.gait.speed == pytest.approx(phone.KEY_MIN_SPEED + 0.9 * (phone.KEY_MAX_SPEED - phone.KEY_MIN_SPEED))
    r.feed(b"S")
    assert r.settle() and feet_home(r.ctl)
    assert r.replies() == []


def test_keys_as_one_letter_lines_and_repeats():
    r = Robot()
    assert r.feed(b"f\r\n") == []
    assert r.ctl.mode == "walk"
    assert r.feed(b"FFFF") == []  # a held button repeats: harmless
    r.tick(3)
    assert r.feed(b"s\n") == []
    assert r.settle() and feet_home(r.ctl)
    assert r.feed(b"W") == [] and r.feed(b"w") == []  # accessory buttons: ignored
    r.tick(5)
    assert r.ctl.mode == "idle" and r.replies() == []


# ---------------------------------------------------------------- the direction pin

def test_direction_pin_high_around_every_uart_write():
    machine.reset_stub()
    uart = machine.UART(6, 57600)
    de = machine.Pin("PC8", machine.Pin.OUT)
    bus = rx28_bus.Bus(uart, de, 57600)
    r = Robot(bus=bus)
    r.reply("walk 2.5 0 0 3 30 1")
    assert r.settle()
    ev = [e for e in machine.EVENTS if e[0] in ("pin", "uart_write")]
    assert ev[0] == ("pin", "PC8", 0)  # Bus() starts with the driver off
    rest = ev[1:]
    assert len(rest) % 3 == 0
    writes = 0
    for i in range(0, len(rest), 3):
        assert rest[i] == ("pin", "PC8", 1)
        assert rest[i + 1][0] == "uart_write" and rest[i + 1][1] == 6
        assert rest[i + 2] == ("pin", "PC8", 0)
        writes += 1
    frames = [e[2] for e in rest[1::3] if e[2][4] == 0x83]
    assert len(frames) == r.ctl.out.frames == writes - 1  # + the torque-on WRITE
    assert_in_limits(frames)
    machine.reset_stub()


# ---------------------------------------------------------------- deadman

def _deadman_walk(r, start, limit_s=30):
    assert r.feed(start) in ([], ["ok walk x=2.5 y=0 w=0 z=3 speed=30 cycles=continuous"])
    t0 = r.now
    r.run_until(lambda: r.ctl.gait.stopping, limit_s)
    return r.now - t0


DEADMAN = "! deadman: no command or drive key for %s s, stopping"


@pytest.mark.parametrize("start,gait,window", [
    (b"walk 2.5 0 0\r\n", "dualpod", 10), (b"F", "dualpod", 1), (b"walk 2.5 0 0\r\n", "crawl", 10),
    (b"F", "crawl", 1), (b"F", "trot", 1)])
def test_deadman_stops_a_continuous_walk_gracefully(start, gait, window):
    r = Robot()
    assert r.reply("gait " + gait) == "ok gait " + gait
    dt = _deadman_walk(r, start)
    # keys 1 s, a typed walk 10 s (a key letter that could start a command acts 50 ms late)
    assert window * 1000 < dt <= window * 1000 + 50 + 2 * r.period_ms
    assert r.notices() == [DEADMAN % window]
    assert r.ctl.mode == "walk"  # finishing the phase, not frozen
    assert r.settle(5)
    assert r.ctl.mode == "idle" and r.ctl.motion is None
    assert feet_home(r.ctl)
    assert r.notices()[-1].startswith("! walk done: ")
    assert_in_limits(r.bus.frames)


def test_deadman_timeout_setting():
    r = Robot()
    assert r.reply("timeout 2.5") == "ok timeout 2.5 s"
    dt = _deadman_walk(r, b"F")
    assert 2500 < dt <= 2500 + 50 + 2 * r.period_ms
    assert r.notices() == [DEADMAN % 2.5]
    assert r.settle(5) and r.reply("timeout 0.5") == "ok timeout 0.5 s"
    dt = _deadman_walk(r, b"walk 2.5 0 0\r\n")
    assert 5000 < dt <= 5000 + 2 * r.period_ms
    assert r.notices()[-1] == DEADMAN % 5


def test_deadman_off_with_timeout_0():
    r = Robot()
    assert r.reply("timeout 0") == "ok timeout 0 s (deadman off)"
    r.reply("walk 2.5 0 0")
    r.seconds(15)
    assert r.ctl.mode == "walk" and not r.ctl.gait.stopping and r.ctl.gait.cycles_done >= 5
    assert r.notices() == []


def test_deadman_listens_to_keys_and_commands_not_to_noise():
    r = Robot()
    r.feed(b"F")
    for _ in range(10):  # the RC app repeats the held key: each repeat counts
        r.seconds(0.5)
        r.feed(b"F")
    assert r.ctl.mode == "walk" and not r.ctl.gait.stopping and r.notices() == []
    t_key = r.now
    # light and horn bytes, gamepad frames and lines that get an err are not intent
    noise = [b"W", b"w", b"V", b"v", b"X", b"*", b"\xff\x01\x01\x01\x02\x00\x04\x00", b"dance\r\n"]
    for i in range(16):
        r.tick(2)
        r.feed(noise[i % len(noise)])
        if r.ctl.gait.stopping:
            break
    assert r.ctl.gait.stopping and r.notices() == [DEADMAN % 1]
    assert 1000 < r.now - t_key <= 1000 + 3 * r.period_ms


def test_typed_commands_keep_a_typed_walk_going_and_silence_stops_it():
    r = Robot()
    assert r.reply("walk 2.5 0 0").endswith("cycles=continuous")
    for _ in range(3):  # anything typed counts, e.g. status every 8 s
        r.seconds(8)
        assert r.reply("status").startswith("ok mode=walk ")
    assert r.notices() == []
    r.seconds(9.9)
    assert not r.ctl.gait.stopping
    r.seconds(0.2)
    assert r.ctl.gait.stopping and r.notices() == [DEADMAN % 10]
    # a drive key takes the walk over: its own 1 s deadman from then on
    assert r.settle(5)
    r.reply("walk 2.5 0 0")
    r.seconds(2)
    r.feed(b"F")
    r.seconds(1.1)
    assert r.ctl.gait.stopping and r.notices()[-1] == DEADMAN % 1


@pytest.mark.parametrize("gait", ["dualpod", "crawl", "trot"])
@pytest.mark.parametrize("speed", [2, 10, 30, 80])
def test_the_stop_after_a_deadman_finishes_within_0_6_s(gait, speed):
    r = Robot()
    assert r.reply("gait " + gait) == "ok gait " + gait
    assert r.reply("timeout 0.1") == "ok timeout 0.1 s"
    for delay in (0, 7, 13):  # the deadman at different points of the phase
        r.feed(b"walk 2.5 0 8 3 %d\r\n" % speed)
        r.tick(delay)
        r.feed(b"status\r\n")
        assert r.run_until(lambda: r.ctl.gait.stopping, 5)
        t0 = r.now
        assert r.settle(5)
        assert r.now - t0 <= 600, (delay, r.now - t0)
        assert feet_home(r.ctl) and r.ctl.mode == "idle"
    assert_in_limits(r.bus.frames)


def test_bounded_walk_and_pose_ignore_silence():
    r = Robot()
    r.reply("walk 2.5 0 0 3 30 4")
    assert r.settle(30)
    assert r.ctl.gait.cycles_done == 4 and r.notices() == ["! walk done: 4 cycles"]
    assert feet_home(r.ctl)
    r.reply("pose 0 0 0 20 0 0 2")  # slow: several seconds of silence
    t0 = r.now
    assert r.settle(30)
    assert r.now - t0 > 3000
    assert r.notices() == ["! walk done: 4 cycles", "! pose reached"]
    assert r.ctl.pose_move.current[3] == pytest.approx(20)


def test_deadman_covers_a_walk_queued_behind_a_stop():
    # F, S, F from an RC app: the second walk starts once the first has stopped, and the
    # phone going silent must still stop it.
    r = Robot()
    r.feed(b"F")
    r.tick(10)
    r.feed(b"S")
    r.tick(3)
    assert r.ctl.gait.stopping
    r.feed(b"F")
    r.tick(3)
    assert r.ctl.pending_walk is not None
    r.seconds(10)
    assert any(t.startswith("! deadman") for t in r.notices())
    assert r.ctl.mode == "idle" and feet_home(r.ctl)


# ---------------------------------------------------------------- overruns

def test_reentered_tick_is_an_overrun_and_skipped():
    bus = FakeBus()
    r = Robot(bus=bus)
    r.reply("walk 2.5 0 0 3 30 1")
    r.tick(3)
    ticks, frames, overruns = r.ctl.ticks, len(bus.frames), r.ctl.overruns
    pos = [list(p) for p in r.ctl.traj.pos]
    bus.on_send = r.ctl.tick  # the next tick falls due while this one is still sending
    r.tick(1)
    bus.on_send = None
    assert r.ctl.overruns == overruns + 1
    assert r.ctl.ticks == ticks + 1
    assert len(bus.frames) == frames + 1
    assert r.ctl.traj.pos != pos
    r.tick(1)
    assert r.ctl.overruns == overruns + 1 and r.ctl.ticks == ticks + 2
    assert "overruns=1 " in r.reply("status")


def test_clock_gaps_count_as_overruns():
    r = Robot()
    assert r.ctl.overruns == 0
    r.now += 40 * 5  # four ticks lost between two that ran
    r.ctl.tick()
    assert r.ctl.overruns == 4
    r.now += 79  # no whole tick lost, but this one starts 39 ms late
    r.ctl.tick()
    assert r.ctl.overruns == 5
    r.tick(10)  # on time again (the timer's phase is taken from the late tick)
    assert r.ctl.overruns == 5
    assert "overruns=5 " in r.reply("status")
    assert r.reply("rate 50") == "ok rate 50 Hz"
    r.tick(5)  # 20 ms apart now: no overrun
    assert r.ctl.overruns == 5
    r.now += 60
    r.ctl.tick()
    assert r.ctl.overruns == 7


# ---------------------------------------------------------------- a fault inside the tick

def test_tick_exception_holds_reports_once_and_stand_recovers():
    bus = FakeBus()
    r = Robot(bus=bus)
    r.reply("walk 2.5 0 0 3 30 2")
    r.tick(12)

    def broken():
        raise RuntimeError("bus gone")

    bus.on_send = broken
    r.tick(1)
    assert r.ctl.mode == "hold" and r.ctl.motion is None
    held = [list(p) for p in r.ctl.traj.pos]
    r.tick(10)  # still failing: counted every time, reported once
    faults = [t for t in r.notices() if t.startswith("! fault")]
    assert faults == ["! fault: tick failed: RuntimeError (holding; send stand)"]
    assert r.ctl.traj.pos == held
    status = r.reply("status")
    assert "mode=hold " in status and " errors=11 faults=1 " in status
    assert r.reply("walk 1 0 0") == "err holding after a stop or fault: send 'stand' first"
    bus.on_send = None
    n = len(bus.frames)
    r.tick(5)
    assert r.ctl.traj.pos == held and r.ctl.mode == "hold"
    assert len(set(bus.frames[n:])) == 1  # holding: the same frame every tick
    assert r.reply("stand") == "ok stepping back to the default stance"
    assert r.settle(30) and r.ctl.mode == "idle" and feet_home(r.ctl)
    assert r.notices()[-1] == "! stance reached"
    assert r.reply("walk 2.5 0 0 3 30 1").startswith("ok walk")
    assert r.settle(30) and r.notices()[-1] == "! walk done: 1 cycle"
    assert_in_limits(bus.frames)
    # a new fault after recovery is reported again
    bus.on_send = broken
    r.tick(1)
    assert len([t for t in r.notices() if t.startswith("! fault")]) == 2


def test_command_exception_is_one_err_reply(monkeypatch):
    r = Robot()

    def boom(_phone, a):
        raise ValueError("x")

    monkeypatch.setitem(phone.HANDLERS, "speed", boom)
    assert r.send("speed 5") == ["err internal error: ValueError"]
    assert r.phone.errors == 1 and r.ctl.errors == 0
    assert " errors=1 " in r.reply("status")
    assert r.reply("status").startswith("ok mode=idle")


# ---------------------------------------------------------------- stop

def test_stop_during_a_pose_halts_where_it_is():
    r = Robot()
    r.reply("pose 0 0 0 30 0 0 5")
    r.tick(40)
    yaw = r.ctl.pose_move.current[3]
    assert 0 < yaw < 30
    assert r.reply("stop") == "ok stopping the pose where it is"
    seen = []
    while r.ctl.mode == "pose":
        r.tick()
        seen.append(r.ctl.pose_move.current[3])
        assert len(seen) < 500
    assert r.notices()[-1] == "! pose reached"
    assert all(v == pytest.approx(yaw) for v in seen), seen  # no swing back and forth
    assert r.reply("stand") == "ok default stance 0 0 0 0 0 0"
    assert r.settle() and feet_home(r.ctl)


@pytest.mark.parametrize("gait", ["dualpod", "crawl", "trot"])
def test_stop_before_the_first_step_ends_the_walk(gait):
    r = Robot()
    assert r.reply("gait " + gait) == "ok gait " + gait
    assert r.feed(b"walk 2.5 0 0\r\nstop\r\n") == [
        "ok walk x=2.5 y=0 w=0 z=3 speed=30 cycles=continuous",
        "ok stopping: finishing the step, feet down"]
    assert r.settle(5)
    assert r.notices() == ["! walk done: 0 cycles"]
    assert r.ctl.mode == "idle" and r.ctl.errors == r.phone.errors == 0 and feet_home(r.ctl)


def test_stop_when_idle():
    r = Robot()
    assert r.reply("stop") == "ok already stopped"


# ---------------------------------------------------------------- fuzz

KEYSTR = "FBLRGIHJSD0123456789q"


def _pool(rng):
    def num(lo, hi, whole=False):
        return str(rng.randint(lo, hi)) if whole else "%g" % round(rng.uniform(lo, hi), 2)

    out = []
    for _ in range(600):
        k = rng.random()
        if k < 0.35:
            args = [num(-3, 3), num(-3, 3), num(-12, 12), num(0, 4), num(5, 80), num(0, 2, True)]
            line = "walk " + " ".join(args[:rng.randint(3, 6)])
        elif k < 0.55:
            args = [num(-3, 3), num(-3, 3), num(-3, 3), num(-20, 20), num(-10, 10), num(-10, 10), num(5, 80)]
            line = "pose " + " ".join(args[:rng.randint(6, 7)])
        else:
            line = rng.choice([
                "stop", "stand", "estop", "relax", "torque on", "torque off", "status", "help",
                "help walk", "gait crawl", "gait dualpod", "gait trot", "speed %s" % num(5, 80),
                "timeout %s" % num(0, 3), "rate 25", "rate 50", "rate 100", "Stop",
                "STAND", "walk 6 6 0", "pose 5 5 5 30 15 15"])
        out.append(line.encode())
    return out


POOL = _pool(random.Random(1))
TOKENS = ["0", "1", "-1", "2.5", "6", "-6", "30", "1e2", "nan", "inf", "x", "+3", "1e39", "0.001",
          "80", "1000", "on", "off", "crawl", ",", "walk", "pose", "stop", "F", "S", "\t"]
TERMS = (b"\r\n", b"\n", b"\r")


def item(n, raw):
    """One stream item from a number and some bytes (cheap to draw, shrinks towards a valid line):
    (kind, data, terminator), kind "line" (a typed line), "keys" (bare drive keys) or "gap"."""
    k, term, m = n % 16, TERMS[(n >> 4) % 3], n >> 6
    if k < 5:
        return "line", POOL[m % len(POOL)], term
    if k < 7:
        return "line", raw, term
    if k < 8:  # a burst of one-byte lines (a flood of events in one read)
        return "line", b"\n".join(raw[i:i + 1] for i in range(len(raw))), term
    if k < 10:
        return "line", " ".join(TOKENS[b % len(TOKENS)] for b in raw[:8]).encode(), term
    if k < 13:
        keys = KEYSTR[m % 21] + KEYSTR[(m // 21) % 21] * ((m // 441) % 2)
        return "keys", keys.encode(), b"\r\n" if m % 3 == 0 else b""
    return "gap", m % 701, b""


ITEM = st.builds(item, st.integers(0, 1 << 24), st.binary(max_size=32))


FUZZ_STOOD = Robot()
FUZZ_RISING = Robot(stand=False)
assert FUZZ_RISING.phone.command("torque", ("on",)) == "ok torque on, standing up"


@settings(max_examples=10000, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.booleans(), st.lists(ITEM, max_size=8), st.integers(1, 64))
def test_fuzz_streams_through_the_controller(stand_first, items, chunk):
    note(items)
    r = (FUZZ_STOOD if stand_first else FUZZ_RISING).clone()  # torque on; stood up or not yet
    ctl, ph = r.ctl, r.phone
    # The reader's own rules are tested in test_bt_cmd; here every line event it makes (a
    # command or an err) must get exactly one reply, whatever the controller is doing.
    shadow = bt_reader.CommandReader()
    expected = [0]
    burst = b""

    def count():
        while True:
            ev = shadow.next_event()
            if ev is None:
                return
            expected[0] += ev[0] != "key"

    def flush():
        for i in range(len(burst)):
            shadow.feed(burst[i:i + 1], r.now)
            count()
        for i in range(0, len(burst), chunk):
            ph.feed(burst[i:i + chunk], r.now)
        ph.poll(r.now)

    def gap(ms):
        end = r.now + ms
        while r.now < end:
            r.tick()
            shadow.poll(r.now)
            count()

    for kind, data, term in items:
        if kind != "gap":
            burst += data + term
        if kind == "gap" or (kind == "keys" and not term):
            flush()
            burst = b""
            gap(data if kind == "gap" else 80)  # a bare key is taken after key_wait_ms
    flush()
    # Whatever happened, "stop" is answered and every motion comes to an end.
    assert ph.feed(b"\r\nstop\r\n", r.now) is None
    shadow.feed(b"\r\n", r.now)
    count()
    assert r.settle(120), (ctl.mode, ctl.motion)
    replies = r.replies()
    assert len(replies) == expected[0] + 1, replies
    for t in replies:
        assert t == "ok" or t.startswith("ok ") or t.startswith("err "), t
    if ctl.torque:
        # and it can always get back onto its default stance
        before = len(r.replies())
        ph.feed(b"stand\r\n", r.now)
        assert len(r.replies()) == before + 1
        assert r.settle(120), (ctl.mode, ctl.motion)
        if r.replies()[-1].startswith("ok"):
            assert ctl.mode == "idle"
    for leg in range(4):
        p = ctl.traj.pos[leg]
        assert ctl.kin.check_point(leg, p[0], p[1], p[2]) == 0
    faults = [t for t in r.notices() if t.startswith("! fault")]
    assert faults == [], faults
    assert ctl.errors == ph.errors == 0
    assert_in_limits(r.bus.frames)
