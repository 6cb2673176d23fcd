"""Heading estimate (bias at rest, yaw, failures, falls) and the controller's heading hold, turns and
fallbacks, with the twin's chip model on the stub I2C fed with chosen body rates."""
import math
import sys

import machine
import pytest

import gait
import heading
import mpu6050
import steer
from tools import scenario
from tools.sim.mpu6050 import MPU6050Model

G = 9.80665
UP = (0.0, 0.0, G)


def _chip(seed=3, errors=True, fifo=True):
    machine.reset_stub()
    chip = MPU6050Model(seed=seed, errors=errors)
    machine.I2C.attach(1, 0x68, chip)
    hd = heading.Heading(mpu6050.MPU6050(machine.I2C(1), fifo=fifo), 25)
    return chip, hd


def _ticks(chip, hd, n, rate_dps=0.0, accel=UP, still=True):
    """n ticks of 40 ms with the body turning at rate_dps; the last event (or NOTHING)."""
    w = (0.0, 0.0, math.radians(rate_dps))
    ev = heading.NOTHING
    for _ in range(n):
        for _ in range(40):
            chip.update(w, accel)
        ev = hd.update(still) or ev
    return ev


def _deg(hd):
    return hd.degrees(hd.yaw)


def test_bias_measured_at_rest_then_yaw_follows_the_turn():
    chip, hd = _chip()
    assert hd.start() is None and hd.ok
    _ticks(chip, hd, 5, still=True)
    assert not hd.calibrated  # 0.2 s: not enough samples yet
    _ticks(chip, hd, 20, still=True)
    assert hd.calibrated
    assert abs(hd.bias16 / 16 / 131 - chip.bias[2]) < 0.02  # deg/s, the chip's zero-rate offset
    assert abs(_deg(hd)) < 0.01
    _ticks(chip, hd, 50, rate_dps=30.0, still=False)  # 2 s at 30 deg/s
    assert abs(_deg(hd) - 60.0 * chip.m[2][2]) < 0.3


def test_bias_re_measured_at_rest_and_rest_does_not_turn_the_heading():
    chip, hd = _chip()
    hd.start()
    _ticks(chip, hd, 25)
    _ticks(chip, hd, 25, rate_dps=10.0, still=False)
    _ticks(chip, hd, 2, still=False)  # the DLPF's tail (5 ms of 10 deg/s) is still turning
    before = _deg(hd)
    chip.bias[2] += 0.8  # the board warmed up
    _ticks(chip, hd, 25, still=True)
    assert abs(hd.bias16 / 16 / 131 - chip.bias[2]) < 0.02
    assert abs(_deg(hd) - before) < 0.02


def test_no_bias_while_moving_even_when_told_still():
    chip, hd = _chip()
    hd.start()
    for k in range(30):
        _ticks(chip, hd, 1, rate_dps=5.0 if k % 2 else -5.0, still=True)
    assert not hd.calibrated


def test_wraps_through_a_full_turn():
    chip, hd = _chip(errors=False)
    hd.start()
    _ticks(chip, hd, 25)
    _ticks(chip, hd, 100, rate_dps=100.0, still=False)  # 400 deg
    assert abs(hd.degrees(hd.wrap(hd.yaw)) - 40.0) < 1.0
    assert -180 <= _deg(hd) < 180


@pytest.mark.parametrize("fail, why, ticks", [("io", "I2C errors", 3), ("stuck", "no data", 3)])
def test_failures_mid_run(fail, why, ticks):
    chip, hd = _chip()
    hd.start()
    _ticks(chip, hd, 10)
    chip.fail = fail
    results = [_ticks(chip, hd, 1) for _ in range(ticks)]
    assert results[:-1] == [heading.NOTHING] * (ticks - 1) and results[-1] == heading.FAILED
    assert not hd.ok and hd.failure == why
    assert _ticks(chip, hd, 5) == heading.NOTHING  # once failed it stays quiet


def test_a_frozen_register_counts_as_stuck():
    chip, hd = _chip(fifo=False)
    hd.start()
    _ticks(chip, hd, 10)
    chip.fail = "stuck"
    evs = [_ticks(chip, hd, 1) for _ in range(2 * 25)]
    assert evs[-1] == heading.FAILED and hd.failure == "stuck value"
    assert heading.FAILED not in evs[:-1]


def test_one_failed_read_is_not_a_failure():
    chip, hd = _chip()
    hd.start()
    _ticks(chip, hd, 10)
    chip.fail = "io"
    _ticks(chip, hd, 2)
    chip.fail = None
    assert _ticks(chip, hd, 5) == heading.NOTHING and hd.ok and hd.errors == 2


def _tilted(roll_deg=0.0, pitch_deg=0.0):
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    return (-G * math.sin(p), G * math.cos(p) * math.sin(r), G * math.cos(p) * math.cos(r))


@pytest.mark.parametrize("roll, pitch, falls", [(50, 0, True), (-50, 0, True), (0, 50, True),
                                                (0, -50, True), (40, 0, False), (30, 30, False),
                                                (170, 0, True)])
def test_fall_past_45_degrees(roll, pitch, falls):
    chip, hd = _chip(errors=False)
    hd.start()
    _ticks(chip, hd, 10)
    evs = [_ticks(chip, hd, 1, accel=_tilted(roll, pitch)) for _ in range(20)]
    assert (heading.FELL in evs) == falls
    if falls:
        assert evs.index(heading.FELL) == 4  # after 0.2 s, reported once
        assert evs.count(heading.FELL) == 1


def test_a_short_jolt_is_not_a_fall():
    chip, hd = _chip(errors=False)
    hd.start()
    evs = [_ticks(chip, hd, 1, accel=_tilted(60 if k % 4 == 0 else 0)) for k in range(40)]
    assert heading.FELL not in evs


def test_tilt_degrees_from_the_accelerometer():
    chip, hd = _chip(errors=False)
    hd.start()
    _ticks(chip, hd, 3, accel=_tilted(10, -5))
    roll, pitch = heading.tilt_degrees(hd.imu)
    assert abs(roll - 10) < 0.5 and abs(pitch + 5) < 0.5


# ---- the controller ----------------------------------------------------------------------

class Robot:
    """Controller + phone layer on a fake clock with the chip model on the stub I2C."""

    def __init__(self, seed=3, present=True):
        self.ctl, self.phone, self.clock, _, self.replies = scenario.make()
        self.chip, hd = _chip(seed)
        if not present:
            machine.I2C.attach(1, 0x68, None)
        self.why = hd.start()
        self.ctl.steer = steer.Steer(self.ctl, hd)

    def run(self, seconds, rate_dps=0.0, accel=UP):
        _run(self.ctl, self.phone, self.clock, self.chip, seconds, rate_dps, accel)

    def send(self, line):
        self.phone.feed(line.encode() + b"\r\n", self.clock.ms)

    def cmd(self, name, *args):
        return self.phone.command(name, args)


def _run(ctl, phone, clock, chip, seconds, rate_dps=0.0, accel=UP):
    w = (0.0, 0.0, math.radians(rate_dps))
    period = 1000 // ctl.cfg.tick_hz
    for _ in range(int(seconds * 100)):
        for _ in range(10):
            chip.update(w, accel)
        clock.ms += 10
        if clock.ms % period == 0:
            ctl.plan()
            ctl.tick()
        phone.poll(clock.ms)


def test_hold_steers_against_a_measured_drift_within_its_bound():
    r = Robot()
    r.run(3.5)  # stand up, then the bias at rest
    assert r.ctl.steer.holding()
    r.send("walk 2.5 0 0 3 30 4")
    r.run(1.5, rate_dps=3.0)  # the body turns left on its own
    assert -steer.BOUND <= r.ctl.steer.c < -0.5  # steering right
    assert " heading=" in r.cmd("status") and r.cmd("status").endswith("hold=on")


@pytest.mark.parametrize("gait_name", ["dualpod", "crawl", "trot"])
def test_target_moves_by_exactly_4w_per_cycle(gait_name):
    # the trot's ramp-down after its last cycle is not a segment of its own (it was: +w per
    # extra cycle, and a held 4-cycle trot turn of 80 deg ended at 98 in the twin)
    r = Robot()
    r.run(3.5)
    assert r.cmd("gait", gait_name) == "ok gait " + gait_name
    r.send("walk 0 0 5 3 30 2")
    r.run(0.2)
    hd = r.ctl.steer.hd
    t0 = hd.degrees(r.ctl.steer.target)
    r.run(6.0 if gait_name != "crawl" else 14.0)  # the crawl lifts one foot at a time
    assert "! walk done: 2 cycles" in r.replies
    # 4w per cycle for the dualpod and the trot; the crawl's body travels 2 steps a cycle
    assert abs(hd.degrees(hd.wrap(r.ctl.steer.target)) - t0 - 2 * 5.0 * r.ctl.gait.cycle_distance) < 0.01


def test_imu_failing_mid_walk_drops_to_open_loop_and_the_walk_goes_on():
    r = Robot()
    r.run(3.5)
    r.send("walk 2.5 0 0 3 30 3")
    r.run(1.0, rate_dps=2.0)
    assert r.ctl.steer.c != 0.0
    r.chip.fail = "io"
    r.run(5.0)
    warn = [x for x in r.replies if x.startswith("! warning: imu")]
    assert warn == ["! warning: imu I2C errors: heading hold off, open loop (the walk goes on)"]
    assert "! walk done: 3 cycles" in r.replies
    assert r.ctl.steer.c == 0.0 and not r.ctl.steer.active
    asked = gait.walk_points(r.ctl.home, 2.5, 0, 0)[0]  # back to the walk as asked
    assert all(abs(a - b) < 1e-9 for p, q in zip(r.ctl.gait.points[1], asked) for a, b in zip(p, q))
    assert r.cmd("imu").startswith("ok imu off: I2C errors")
    assert r.cmd("heading", "hold").startswith("err heading hold needs the IMU (I2C errors)")
    assert "heading=" not in r.cmd("status")


def test_no_imu_keeps_open_loop_and_refuses_turns():
    r = Robot(present=False)
    assert r.why == "no answer at 0x68"
    r.run(3.0)
    assert r.cmd("turn", 90.0).startswith("err turn needs the IMU (no answer at 0x68)")
    assert r.cmd("heading", "hold").startswith("err heading hold needs the IMU")
    assert r.cmd("heading", "free") == "ok heading free (open loop)"
    assert r.cmd("imu") == "ok imu off: no answer at 0x68; errors=0; open loop"
    assert "heading=" not in r.cmd("status")


def test_an_imu_absent_at_boot_is_released_and_answers_as_a_failed_one():
    # main.py forgets the heading hold's modules when the chip does not answer at boot (their
    # .mpy code is about 9 KB of heap); the replies are the ones a failed IMU gives (above).
    from tools.sim.runner import Simulation, parse_script
    sim = Simulation(parse_script("@wait 3\nimu\nheading hold\nturn 90\nheading free\n"))
    loaded = set()
    sim.sync_hooks.append(lambda *a: loaded.update({"heading", "mpu6050", "steer"} & set(sys.modules)))
    m = sim.run()
    assert "! warning: no IMU (no answer at 0x68): heading hold off, open loop" in m["notices"]
    assert m["replies"] == ["ok imu off: no answer at 0x68; errors=0; open loop",
                            "err heading hold needs the IMU (no answer at 0x68)",
                            "err turn needs the IMU (no answer at 0x68)",
                            "ok heading free (open loop)"]
    assert sim.ctl.steer is None and sim.ctl.ticks > 0
    assert loaded == set()  # while the robot ran


def test_heading_free_walks_open_loop():
    r = Robot()
    r.run(3.5)
    assert r.cmd("heading", "free") == "ok heading free (open loop)"
    r.send("walk 2.5 0 0 3 30 2")
    r.run(1.0, rate_dps=3.0)
    assert not r.ctl.steer.active and r.ctl.steer.c == 0.0
    assert r.cmd("status").endswith("hold=off")
    assert r.cmd("heading", "hold") == "ok heading hold"


def test_fall_stops_and_turns_torque_off():
    r = Robot()
    r.run(3.5)
    r.send("walk 2.5 0 0 3 30")
    r.run(0.5)
    r.run(0.5, accel=_tilted(70, 0))
    assert "! fault: fell over (torque off)" in r.replies
    assert not r.ctl.torque and r.ctl.mode == "relaxed" and r.ctl.motion is None


def test_turn_measures_and_trims_until_the_gyro_agrees():
    from tools.sim.body import KinematicBody
    r = Robot()
    r.run(3.5)
    assert r.cmd("turn", -45.0) == "ok turn -45 deg"
    assert r.cmd("turn", 10.0).startswith("err busy")
    # the body follows the feet kinematically but slips: it turns 85 % of what they turn
    body = KinematicBody([list(p) for p in r.ctl.traj.pos])
    yaw = body.yaw_unwrapped
    for _ in range(600):
        body.update([list(p) for p in r.ctl.traj.pos])
        rate = 0.85 * math.degrees(body.yaw_unwrapped - yaw) / 0.04
        yaw = body.yaw_unwrapped
        r.run(0.04, rate_dps=rate)
        if any(x.startswith("! turn done") for x in r.replies):
            break
    done = [x for x in r.replies if x.startswith("! turn done")]
    assert len(done) == 1 and not any(x.startswith("! walk done") for x in r.replies)
    got = r.ctl.steer.hd.degrees(r.ctl.steer.hd.yaw)
    assert abs(got + 45.0) <= steer.TRIM_DEG + 0.05
    assert done[0] == "! turn done: %.1f of -45.0 deg (gyro)" % got
    assert r.ctl.steer.trims >= 1  # the first pass fell short by the slip
    assert r.ctl.mode == "idle"


def test_diagonal_keys_steer_under_the_hold():
    r = Robot()
    r.run(3.5)
    r.phone.feed(b"G", r.clock.ms)
    r.run(0.3)
    assert r.ctl.mode == "walk" and r.ctl.steer._w == 4.0 and r.ctl.steer._y == 0


def test_a_walk_sent_during_a_turn_takes_over():
    r = Robot()
    r.run(3.5)
    assert r.cmd("turn", 90.0) == "ok turn 90 deg"
    r.run(0.3)
    r.send("walk 2.5 0 0 3 30 1")
    assert r.ctl.steer.turn is None and r.ctl.mode == "walk"
    r.run(4.0)
    assert not any(x.startswith("! turn done") for x in r.replies)
    assert any(x.startswith("! walk done") for x in r.replies)


def test_heading_free_and_a_missing_imu_send_todays_servo_frames():
    """The servo frames of `heading free` (a working chip, the body turning) and of an IMU that
    does not answer are byte for byte those of a controller without any IMU."""
    def frames(kind):
        if kind == "none":
            ctl, phone, clock, uart, _ = scenario.make()
            chip = MPU6050Model(seed=3)  # fed but attached to nothing
        else:
            r = Robot(present=kind != "absent")
            ctl, phone, clock, uart, chip = r.ctl, r.phone, r.clock, r.ctl.bus.uart, r.chip
        _run(ctl, phone, clock, chip, 3.5)
        if kind == "free":
            assert phone.command("heading", ("free",)) == "ok heading free (open loop)"
        for data in (b"walk 2.5 0 2 3 30 2\r\n", b"G", b"L", b"S"):
            phone.feed(data, clock.ms)
            _run(ctl, phone, clock, chip, 2.0, rate_dps=4.0)
        return list(uart.out)

    ref = frames("none")
    assert len(ref) > 100
    assert frames("free") == ref
    assert frames("absent") == ref


def test_a_held_key_keeps_the_correction_of_a_held_walk():
    """Drive-key repeats re-send the same walk: the correction (and the speed it adds to the
    feet) stays; only a new walk or speed restarts it."""
    r = Robot()
    r.run(3.5)
    for _ in range(30):
        r.phone.feed(b"F", r.clock.ms)
        r.run(0.05, rate_dps=3.0)
    st = r.ctl.steer
    assert st.c < 0 and r.ctl.gait.speed > r.phone.key_speed  # steering right, feet sped up
    c, speed = st.c, r.ctl.gait.speed
    r.phone.feed(b"F", r.clock.ms)
    assert st.c == c and r.ctl.gait.speed == speed
    r.phone.feed(b"9", r.clock.ms)  # a new key speed is taken as asked
    assert st.speed_asked() == r.phone.key_speed


def _phase_ticks(free, rates):
    """Ticks each dualpod phase of `walk 2.8 0 0 3 40 6` takes while the body turns at
    rates[k] deg/s in its k-th 12 ticks (the hold's correction follows both ways)."""
    r = Robot()
    r.run(3.5)
    if free:
        r.cmd("heading", "free")
    r.send("walk 2.8 0 0 3 40 6")
    out, last, n, cs = [], None, 0, set()
    for k in range(4 * 25):
        r.run(0.04, rate_dps=rates[min(k // 12, len(rates) - 1)])
        cs.add(r.ctl.steer.c)
        if r.ctl.gait.phase != last:
            out.append(n)
            last, n = r.ctl.gait.phase, 0
        n += 1
    return out, cs


def test_a_held_walk_keeps_the_cadence_of_the_walk_as_asked():
    """A correction moves the feet from the old points to the new ones in its first phase,
    on lines longer than either set's: the feet speed up for that phase too (a 4.0-tick
    swing took 5 when the correction went back to 0, and the twin's held walk came up short)."""
    rates = (10.0, -10.0, 10.0, -10.0)
    held, cs = _phase_ticks(False, rates)
    free, _ = _phase_ticks(True, rates)
    assert 0.0 in cs and min(cs) < 0 < max(cs)  # corrections both ways, and back to none
    assert held[:len(free)] == free  # (then the held walk trims its heading in place)
