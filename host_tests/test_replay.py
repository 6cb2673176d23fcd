"""Phase replay: a repeated gait phase sends the servo values it solved the first time, byte for byte."""
import math

import machine
from hypothesis import given, settings, strategies as st

import heading
import ik
import mpu6050
import replay
import steer
from tools import scenario
from tools.sim.mpu6050 import MPU6050Model


def _session(script, replay_on, imu_rate_dps=None):
    """SYNC WRITE frames and replies of a scripted session [(t_ms, line)], with or without replay."""
    ctl, phone, clock, uart, replies = scenario.make()
    chip = None
    if imu_rate_dps is not None:  # the heading hold on, the body turning slowly: it re-aims
        machine.reset_stub()
        chip = MPU6050Model(seed=1, errors=False)
        machine.I2C.attach(1, 0x68, chip)
        hd = heading.Heading(mpu6050.MPU6050(machine.I2C(1)), 25)
        hd.start()
        ctl.steer = steer.Steer(ctl, hd)
    if not replay_on:
        ctl.gait.replay.restore = lambda units, moved: False
    phone.timeout_ms = 0
    script = sorted(script)
    for t in range(0, 16000, 10):
        while script and script[0][0] <= t:
            phone.feed(script.pop(0)[1].encode() + b"\r\n", clock.ms)
        if chip is not None:
            w = (0.0, 0.0, math.radians(imu_rate_dps) if 3000 < t < 9000 else 0.0)
            for _ in range(10):
                chip.update(w, (0.0, 0.0, 9.81))
        clock.ms += 10
        if clock.ms % 40 == 0:
            ctl.tick()
        phone.poll(clock.ms)
    return uart.out, replies, ctl


_num = st.floats(-2.5, 2.5).map(lambda v: round(v, 1))
_walk = st.tuples(_num, _num, st.floats(-12, 12).map(lambda v: round(v, 1)),
                  st.sampled_from([2, 3]), st.sampled_from([15, 30, 47]), st.sampled_from([0, 2, 5]))
_line = st.one_of(
    _walk.map(lambda w: "walk %s %s %s %d %d %d" % w),
    st.sampled_from(["stop", "speed 20", "speed 41", "gait crawl", "gait dualpod", "gait trot", "gait trot",
                     "stand", "estop"]))


@settings(max_examples=40)
@given(st.lists(st.tuples(st.integers(3000, 14000), _line), min_size=1, max_size=6),
       st.sampled_from([None, 3.0]))
def test_replayed_sessions_send_the_solved_frames(script, imu_rate):
    script = [(2800, "walk 2 0 0 3 30")] + script
    on, on_replies, ctl = _session(script, True, imu_rate)
    off, off_replies, _ = _session(script, False, imu_rate)
    assert on == off
    assert on_replies == off_replies


def _standing_robot_counting_solves(monkeypatch):
    """A robot standing, deadman off, and the list that grows by one per IK solve."""
    calls = []
    solve = ik.LegKinematics.solve
    monkeypatch.setattr(ik.LegKinematics, "solve", lambda self, *a: calls.append(1) or solve(self, *a))
    ctl, phone, clock, uart, replies = scenario.make()
    scenario.advance(ctl, phone, clock, 2.7)
    phone.timeout_ms = 0
    return calls, ctl, phone, clock, replies


def test_a_repeating_walk_solves_no_foot_point_after_its_second_cycle(monkeypatch):
    # The first cycle starts from the stance, the second's first phase from the stride: both
    # are solved (and recorded); from the third cycle on every phase repeats.
    calls, ctl, phone, clock, replies = _standing_robot_counting_solves(monkeypatch)
    phone.feed(b"walk 2.5 0 0 3 30 6\r\n", clock.ms)
    per_cycle = []
    done = 0
    while ctl.mode == "walk" or not per_cycle:
        scenario.advance(ctl, phone, clock, 0.04)
        if ctl.gait.cycles_done != done:
            done = ctl.gait.cycles_done
            per_cycle.append(len(calls))
    counts = [b - a for a, b in zip([0] + per_cycle, per_cycle)]
    assert counts[0] > 0 and counts[1] > 0
    assert counts[2:5] == [0, 0, 0], counts
    assert "! walk done: 6 cycles" in replies


def test_a_phase_that_does_not_move_as_recorded_is_solved():
    rp = replay.PhaseReplay()
    units = list(range(12))
    rp.begin(0, 2, False)
    rp.store(units, 0b0101)
    rp.store([u + 100 for u in units], 0b0101)
    rp.begin(0, 2, True)
    assert rp.play
    out = [0] * 12
    assert rp.restore(out, 0b0101)
    assert out == [0, 1, 2, 0, 0, 0, 6, 7, 8, 0, 0, 0]  # only the moving legs' values
    assert not rp.restore(out, 0b0011)  # another leg moves: not the recorded run
    assert not rp.play and not rp.restore(out, 0b0101)


def test_an_unfinished_recording_is_not_replayed():
    rp = replay.PhaseReplay()
    rp.begin(1, 3, False)
    rp.store([5] * 12, 1)  # a freeze ended the phase after one of its three ticks
    rp.begin(1, 3, True)
    assert not rp.play


def test_a_trot_replays_its_steady_cycles_and_sends_the_solved_frames(monkeypatch):
    script = [(2800, "gait trot"), (2900, "walk 2.5 0 4 3 30"), (7000, "speed 20"),
              (10000, "walk 2 1 0 3 30"), (13000, "stop")]
    for rate in (None, 3.0):
        on, on_replies, ctl = _session(script, True, rate)
        off, off_replies, _ = _session(script, False, rate)
        assert on == off and on_replies == off_replies
        assert on_replies[1:3] == ["ok gait trot", "ok walk x=2.5 y=0 w=4 z=3 speed=30 cycles=continuous"]
    calls, ctl, phone, clock, replies = _standing_robot_counting_solves(monkeypatch)
    phone.command("gait", ("trot",))
    phone.feed(b"walk 2.5 0 4 3 30\r\n", clock.ms)
    scenario.advance(ctl, phone, clock, 2.0)  # the ramp and two cycles to settle
    n = len(calls)
    scenario.advance(ctl, phone, clock, 2.0)
    assert ctl.gait.name == "trot" and ctl.mode == "walk" and len(calls) == n


def test_records_stay_within_their_heap_budget():
    rp = replay.PhaseReplay()
    per_tick = 25
    fit = replay.MAX_BYTES // per_tick
    rp.begin(0, fit - 10, False)
    assert rp.units is not None
    rp.begin(1, 20, False)  # would pass the budget: this phase is solved every time
    assert rp.units is None and not rp.restore([0] * 12, 1)
    rp.store([0] * 12, 1)  # nothing recorded, nothing raised
    rp.begin(1, 10, False)
    assert rp.units is not None
    rp.clear()
    rp.begin(2, fit, False)
    assert rp.units is not None


def test_a_slow_walk_at_100_hz_keeps_its_records_small():
    ctl, phone, clock, uart, replies = scenario.make(hz=100)
    scenario.advance(ctl, phone, clock, 2.7)
    phone.timeout_ms = 0
    phone.feed(b"walk 2.5 0 0 3 5\r\n", clock.ms)
    scenario.advance(ctl, phone, clock, 12.0)
    assert ctl.mode == "walk" and 0 < ctl.gait.replay._bytes <= replay.MAX_BYTES
