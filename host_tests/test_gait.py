"""Dualpod and crawl gaits: the thesis's phase table, exact distances, stops, validation."""
import math

import numpy as np
import pytest

import gait
import ik
from robot_config import RobotConfig
from tools.rigid import fit_planar, planar_matrix
from trajectory import FootTrajectories

PAIR_A, PAIR_B = (0, 2), (1, 3)


def setup(gait_cls=gait.Dualpod, period=0.04):
    cfg = RobotConfig()
    traj = FootTrajectories(4, period)
    for leg in range(4):
        traj.place(leg, *cfg.default_feet[leg])
    return cfg, traj, gait_cls(traj, cfg.default_feet)


def run(cfg, traj, g, on_phase=None, max_ticks=20000):
    """Run the gait to its end; track the body in the world from the planted feet.

    Between two instants with every foot down, the feet that never lifted were planted:
    their body-frame motion is the inverse of the body's."""
    body = np.eye(4)
    start = [list(p) for p in traj.pos]
    lifted_since = [False] * 4
    ticks = 0
    prev_phase = None
    while g.update():
        if on_phase and (g.phase, g.close_index) != prev_phase:
            on_phase(g)
            prev_phase = (g.phase, g.close_index)
        traj.advance()
        ticks += 1
        for leg in range(4):
            lifted_since[leg] |= g.lifted[leg]
        if traj.done() and not any(g.lifted):
            planted = [leg for leg in range(4) if not lifted_since[leg]]
            now = [list(p) for p in traj.pos]
            if len(planted) >= 2:
                yaw, x, y, _ = fit_planar([now[i] for i in planted], [start[i] for i in planted])
                body = body @ planar_matrix(yaw, x, y)
            start = now
            lifted_since = [False] * 4
        assert ticks < max_ticks
    return body, ticks


def body_yaw_deg(body):
    return math.degrees(math.atan2(body[1, 0], body[0, 0]))


def test_dualpod_phases_match_the_thesis_table():
    cfg, traj, g = setup()
    front, rear = gait.walk_points(cfg.default_feet, 2.5, 0.0, 0.0)
    g.start(front, rear, 3.0, 30.0, 2)
    seen = []

    def on_phase(g):
        if g.closing:
            return
        seen.append(g.phase)
        for leg in range(4):
            t = traj.target[leg]
            swing_pair = PAIR_A if g.phase in (0, 1) else PAIR_B
            pts = front if leg in swing_pair else rear
            lift = 3.0 if (g.phase in (0, 2) and leg in swing_pair) else 0.0
            assert t == [pts[leg][0], pts[leg][1], pts[leg][2] + lift], (g.phase, leg)
            assert g.lifted[leg] == (lift > 0)

    run(cfg, traj, g, on_phase)
    assert seen == [0, 1, 2, 3, 0, 1, 2, 3]
    assert g.cycles_done == 2


def test_a_phase_starts_only_when_every_foot_arrived():
    cfg, traj, g = setup()
    front, rear = gait.walk_points(cfg.default_feet, 2.5, 1.0, 5.0)
    g.start(front, rear, 3.0, 45.0, 3)
    last_targets = None
    while True:
        before = [list(t) for t in traj.target]
        if not g.update():
            break
        if traj.target != before and last_targets is not None:
            assert [list(p) for p in traj.pos] == before  # all arrived at the old targets
        last_targets = before
        traj.advance()


@pytest.mark.parametrize("x,y", [(2.5, 0.0), (-2.5, 0.0), (0.0, 2.0), (0.0, -2.0), (2.0, 1.5)])
@pytest.mark.parametrize("cycles", [1, 4, 10])
def test_n_cycles_move_the_body_exactly_4_n_steps(x, y, cycles):
    cfg, traj, g = setup()
    front, rear = gait.walk_points(cfg.default_feet, x, y, 0.0)
    g.start(front, rear, 3.0, 30.0, cycles)
    body, _ = run(cfg, traj, g)
    assert abs(body[0, 3] - 4 * x * cycles) < 1e-6
    assert abs(body[1, 3] - 4 * y * cycles) < 1e-6
    assert abs(body_yaw_deg(body)) < 1e-6
    assert [list(p) for p in traj.pos] == [list(p) for p in cfg.default_feet]


@pytest.mark.parametrize("w,cycles", [(5.0, 4), (-5.0, 4), (8.0, 2)])
def test_turning_in_place_turns_exactly_4_w_n(w, cycles):
    cfg, traj, g = setup()
    front, rear = gait.walk_points(cfg.default_feet, 0.0, 0.0, w)
    g.start(front, rear, 3.0, 30.0, cycles)
    body, _ = run(cfg, traj, g)
    assert abs(body_yaw_deg(body) - 4 * w * cycles) < 1e-6
    assert math.hypot(body[0, 3], body[1, 3]) < 1e-6


def test_walking_while_turning_curves_left_for_positive_w():
    cfg, traj, g = setup()
    front, rear = gait.walk_points(cfg.default_feet, 2.0, 0.0, 4.0)
    g.start(front, rear, 3.0, 30.0, 3)
    body, _ = run(cfg, traj, g)
    assert body_yaw_deg(body) > 40 and body[1, 3] > 0 and body[0, 3] > 0


def test_stop_mid_walk_finishes_the_phase_and_sets_all_feet_down_home():
    for stop_tick in range(1, 40, 3):
        cfg, traj, g = setup()
        front, rear = gait.walk_points(cfg.default_feet, 2.5, 0.0, 0.0)
        g.start(front, rear, 3.0, 30.0, 0)
        for _ in range(stop_tick):
            g.update()
            traj.advance()
        g.stop()
        while g.update():
            traj.advance()
        assert [list(p) for p in traj.pos] == [list(p) for p in cfg.default_feet]
        assert not any(g.lifted)


def test_crawl_lifts_one_leg_at_a_time_and_moves_2_steps_per_cycle():
    cfg, traj, g = setup(gait.Crawl)
    front, rear = gait.walk_points(cfg.default_feet, 2.5, 0.0, 0.0)
    g.start(front, rear, 3.0, 30.0, 3)
    max_lifted = []
    body, _ = run(cfg, traj, g, on_phase=lambda g: max_lifted.append(sum(g.lifted)))
    assert max(max_lifted) == 1
    assert abs(body[0, 3] - 2 * 2.5 * 3) < 1e-6
    assert [list(p) for p in traj.pos] == [list(p) for p in cfg.default_feet]


def test_every_tick_of_a_validated_walk_is_reachable():
    cfg, traj, g = setup()
    kin = ik.LegKinematics(cfg)
    for x, y, w in ((2.5, 0, 0), (0, 2.5, 0), (2, 2, 0), (0, 0, 10), (2, 0, 8)):
        front, rear = gait.walk_points(cfg.default_feet, x, y, w)
        assert gait.check_walk(kin, cfg.default_feet, front, rear, 3.0) is None
        for cls in (gait.Dualpod, gait.Crawl):
            cfg, traj, g = setup(cls)
            g.start(front, rear, 3.0, 30.0, 2)
            out = [0] * 12
            while g.update():
                traj.advance()
                for leg in range(4):
                    assert kin.solve(leg, *traj.pos[leg], out) == ik.OK


def test_unreachable_walk_is_refused_with_the_leg_and_reason():
    cfg = RobotConfig()
    kin = ik.LegKinematics(cfg)
    front, rear = gait.walk_points(cfg.default_feet, 6.0, 0.0, 0.0)
    bad = gait.check_walk(kin, cfg.default_feet, front, rear, 3.0)
    assert bad is not None
    leg, code = bad
    assert 0 <= leg < 4 and code != ik.OK
    high = gait.check_walk(kin, cfg.default_feet, *gait.walk_points(cfg.default_feet, 1, 0, 0), 12.0)
    assert high is not None
