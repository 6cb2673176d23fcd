"""Velocity trajectory: straight lines, arrival tick counts, snapping, synchronised moves."""
import math

import numpy as np
from hypothesis import given, strategies as st

from trajectory import FootTrajectories, ticks_for

pt = st.tuples(*[st.floats(-20, 20, allow_nan=False)] * 3)


@given(pt, pt, st.floats(1.0, 80.0), st.sampled_from([0.04, 0.02, 0.01]))
def test_foot_moves_on_a_straight_line_and_arrives_in_ceil_ticks(a, b, speed, period):
    traj = FootTrajectories(1, period)
    traj.place(0, *a)
    traj.set_target(0, *b, speed)
    dist = math.dist(a, b)
    expect = math.ceil(dist / (speed * period)) if dist > 0 else 0
    a_, d = np.array(a), np.array(b) - np.array(a)
    ticks = 0
    last_s = 0.0
    while not traj.done():
        assert traj.advance() == 1
        ticks += 1
        p = np.array(traj.pos[0])
        if dist > 0:
            s = float(np.dot(p - a_, d) / dist)
            off = np.linalg.norm((p - a_) - s * d / dist)
            assert off < 1e-6
            assert s >= last_s - 1e-9
            assert s - last_s <= speed * period + 1e-9  # never faster than v
            last_s = s
        assert ticks <= expect
    # within one rounding tolerance of the exact ceiling
    assert ticks == expect or (ticks == expect - 1 and dist / (speed * period) % 1 < 1e-5)
    assert traj.pos[0] == list(b)
    assert traj.advance() == 0


def test_thesis_example_step_is_v_times_t():
    traj = FootTrajectories(1, 0.04)
    traj.place(0, 0.0, 0.0, 0.0)
    traj.set_target(0, 5.0, 0.0, 0.0, 30.0)  # 1.2 cm per tick -> 5 ticks
    xs = []
    while not traj.done():
        traj.advance()
        xs.append(traj.pos[0][0])
    assert len(xs) == 5 == ticks_for(5.0, 30.0, 0.04)
    assert all(abs(x - 1.2 * (i + 1)) < 1e-12 for i, x in enumerate(xs[:-1]))
    assert xs[-1] == 5.0


def test_synchronised_feet_arrive_on_the_same_tick():
    traj = FootTrajectories(2, 0.04)
    traj.place(0, 0.0, 0.0, 0.0)
    traj.place(1, 0.0, 0.0, 0.0)
    traj.set_target(0, 1.0, 0.0, 0.0, 30.0, ticks=7)
    traj.set_target(1, 9.0, 0.0, 0.0, 30.0, ticks=7)
    masks = [traj.advance() for _ in range(8)]
    assert masks == [3] * 7 + [0]
    assert traj.pos[0] == [1.0, 0.0, 0.0] and traj.pos[1] == [9.0, 0.0, 0.0]


def test_stop_freezes_every_foot_where_it_is():
    traj = FootTrajectories(1, 0.04)
    traj.place(0, 0.0, 0.0, 0.0)
    traj.set_target(0, 10.0, 0.0, 0.0, 30.0)
    traj.advance()
    traj.stop()
    assert traj.done() and traj.advance() == 0
    assert abs(traj.pos[0][0] - 1.2) < 1e-12


def test_zero_distance_is_done_at_once():
    traj = FootTrajectories(1, 0.04)
    traj.place(0, 1.0, 2.0, 3.0)
    traj.set_target(0, 1.0, 2.0, 3.0, 30.0)
    assert traj.done()
    assert ticks_for(0.0, 30.0, 0.04) == 0
