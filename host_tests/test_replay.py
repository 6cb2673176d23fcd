"""Phase replay: a repeated gait phase sends the servo values it solved the first time, byte for byte."""
import pytest
from hypothesis import given, settings, strategies as st

import ik
import replay
from tools import scenario


def _session(script, replay_on, imu_rate_dps=None):
    """SYNC WRITE frames and replies of a scripted session [(t_ms, line)], with or without replay
    (for every gait the session builds), and the ticks the heading hold walked corrected."""
    ctl, phone, clock, uart, replies = scenario.make()
    # the heading hold on (its bias measured standing, by 3.5 s), the body turning slowly from 4
    # to 10 s: it re-aims the walk
    chip = scenario.attach_imu(ctl) if imu_rate_dps is not None else None
    corrected = 0
    restore = replay.PhaseReplay.restore
    if not replay_on:
        replay.PhaseReplay.restore = lambda self, units, moved: False
    try:
        phone.timeout_ms = 0
        script = sorted(script)
        for t in range(0, 16000, 10):
            while script and script[0][0] <= t:
                phone.feed(script.pop(0)[1].encode() + b"\r\n", clock.ms)
            if chip is not None:
                chip.rate = int(imu_rate_dps * 131) if 4000 < t < 10000 else 0
                corrected += ctl.steer.c != 0.0
            clock.ms += 10
            if clock.ms % 40 == 0:
                ctl.plan()
                ctl.tick()
            phone.poll(clock.ms)
    finally:
        replay.PhaseReplay.restore = restore
    return uart.out, replies, corrected


_num = st.floats(-2.5, 2.5).map(lambda v: round(v, 1))
_walk = st.tuples(_num, _num, st.floats(-12, 12).map(lambda v: round(v, 1)),
                  st.sampled_from([2, 3]), st.sampled_from([15, 30, 47]), st.sampled_from([0, 2, 5]))
_line = st.one_of(
    _walk.map(lambda w: "walk %s %s %s %d %d %d" % w),
    st.sampled_from(["stop", "speed 20", "speed 41", "gait crawl", "gait dualpod", "gait trot", "gait trot",
                     "stand", "estop"]))


@settings(max_examples=40)
@given(st.lists(st.tuples(st.integers(3800, 14000), _line), min_size=1, max_size=6),
       st.sampled_from([None, 3.0]))
def test_replayed_sessions_send_the_solved_frames(script, imu_rate):
    script = [(3600, "walk 2 0 0 3 30")] + script
    on, on_replies, _ = _session(script, True, imu_rate)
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


@pytest.mark.parametrize("gait", ["dualpod", "trot"])
def test_open_loop_and_held_walks_send_the_solved_frames(gait):
    script = [(3600, "gait " + gait), (3700, "walk 2.5 0 4 3 30"), (7000, "speed 20"),
              (10000, "walk 2 1 0 3 30"), (13000, "stop")]
    for rate in (None, 3.0):
        on, on_replies, corrected = _session(script, True, rate)
        off, off_replies, _ = _session(script, False, rate)
        assert on == off and on_replies == off_replies
        assert on_replies[1:3] == ["ok gait " + gait, "ok walk x=2.5 y=0 w=4 z=3 speed=30 cycles=continuous"]
        assert (corrected > 0) == (rate is not None)  # held: the hold did re-aim the walk


def test_a_trot_replays_its_steady_cycles(monkeypatch):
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
