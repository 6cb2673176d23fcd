"""The motion core again with every float in single precision (numpy float32), like the board."""
import numpy as np
import pytest

import gait
import poses
import ik
import trajectory
import trot
import trot_clock
from robot_config import RobotConfig
from test_gait import run as run_gait
from trajectory import FootTrajectories

F = np.float32


def f32(fn):
    return lambda *a: fn(*[F(v) for v in a])


@pytest.fixture
def single(monkeypatch):
    """Math of the motion modules in float32; a config whose numbers are float32."""
    for mod, names in ((ik, ("sqrt", "atan2", "acos", "cos", "sin")), (gait, ("cos", "sin", "sqrt")),
                       (trajectory, ("sqrt",)), (trot_clock, ("cos", "sin"))):
        for name in names:
            monkeypatch.setattr(mod, name, f32(getattr(np, {"atan2": "arctan2", "acos": "arccos"}.get(name, name))))
    cfg = RobotConfig()
    cfg.l1, cfg.l2, cfg.l3 = F(cfg.l1), F(cfg.l2), F(cfg.l3)
    cfg.hips = [[F(v) for v in h] for h in cfg.hips]
    cfg.hip_yaw_deg = [F(v) for v in cfg.hip_yaw_deg]
    cfg.default_feet = [[F(v) for v in p] for p in cfg.default_feet]
    with np.errstate(all="raise"):  # an invalid acos or a division by zero fails the test
        yield cfg


def make(cfg, cls):
    traj = FootTrajectories(4, F(0.04))
    for leg in range(4):
        traj.place(leg, *cfg.default_feet[leg])
    return traj, cls(traj, cfg.default_feet)


@pytest.mark.parametrize("cls", [gait.Dualpod, gait.Crawl, trot.Trot])
@pytest.mark.parametrize("x,y,w", [(2.5, 0, 0), (0, 2, 0), (0, 0, 8), (2, 0, 6)])
def test_walks_in_single_precision(single, cls, x, y, w):
    cfg = single
    kin = ik.LegKinematics(cfg)
    front, rear = gait.walk_points(cfg.default_feet, F(x), F(y), F(w))
    assert gait.check_walk(kin, cfg.default_feet, front, rear, F(3.0)) is None
    traj, g = make(cfg, cls)
    g.start(front, rear, F(3.0), F(30.0), 3)
    out = [0] * 12
    ticks = 0
    while g.update():
        traj.advance()
        ticks += 1
        for leg in range(4):
            assert all(type(v) is np.float32 for v in traj.pos[leg]), traj.pos[leg]
            assert kin.solve(leg, *traj.pos[leg], out) == ik.OK
        assert ticks < 5000
    for leg in range(4):  # home again, to float32 rounding
        assert np.allclose(traj.pos[leg], cfg.default_feet[leg], atol=1e-4)
    if cls is gait.Dualpod and w == 0:
        # the body still travels exactly 4 steps per cycle, to float32 rounding
        traj, g = make(cfg, gait.Dualpod)
        g.start(front, rear, F(3.0), F(30.0), 3)
        body, _ = run_gait(cfg, traj, g)
        assert abs(body[0, 3] - 12 * x) < 1e-3 and abs(body[1, 3] - 12 * y) < 1e-3


@pytest.mark.parametrize("goal", [(0, 0, 0, 20, 0, 0), (0, 0, 0, 0, 8, -8), (1, -1, 1, 10, 5, -5)])
def test_poses_in_single_precision(single, goal):
    cfg = single
    kin = ik.LegKinematics(cfg)
    traj, _ = make(cfg, gait.Dualpod)
    move = poses.PoseMove(traj, cfg.default_feet)
    goal = [F(v) for v in goal]
    assert poses.check_pose(kin, cfg.default_feet, [F(0)] * 6, goal, move.waypoints([F(0)] * 6, goal)) is None
    move.start(goal, F(20.0))
    out = [0] * 12
    while move.update():
        traj.advance()
        for leg in range(4):
            assert kin.solve(leg, *traj.pos[leg], out) == ik.OK
    feet = poses.pose_points(cfg.default_feet, goal)
    for leg in range(4):
        assert np.allclose(traj.pos[leg], feet[leg], atol=1e-4)
