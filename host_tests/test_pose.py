"""Body poses and step-home (firmware/poses.py): feet stay planted, the body reaches the pose, feet step home."""
import math

import numpy as np
import pytest

import ik
import poses
from robot_config import RobotConfig
from tools.rigid import fit_rigid, rpy_from_matrix
from trajectory import FootTrajectories

POSES = [(0, 0, 0, yaw, 0, 0) for yaw in (-20, -10, 10, 20)] + \
        [(0, 0, 0, 0, p, 0) for p in (-8, -4, 4, 8)] + \
        [(0, 0, 0, 0, 0, r) for r in (-8, -4, 4, 8)] + \
        [(2, 0, 0, 0, 0, 0), (0, -2, 0, 0, 0, 0), (0, 0, 1.5, 0, 0, 0), (0, 0, -2, 0, 0, 0),
         (1, 1, 1, 10, 5, -5)]


def run_pose(goal, speed=20.0):
    cfg = RobotConfig()
    kin = ik.LegKinematics(cfg)
    traj = FootTrajectories(4, 0.04)
    for leg in range(4):
        traj.place(leg, *cfg.default_feet[leg])
    move = poses.PoseMove(traj, cfg.default_feet)
    assert poses.check_pose(kin, cfg.default_feet, [0] * 6, goal, move.waypoints([0] * 6, goal)) is None
    move.start(goal, speed)
    worst_residual = 0.0
    while move.update():
        traj.advance()
        # the commanded joints, through FK, give the body-frame feet
        feet = [kin.fk(leg, *kin.angles(leg, *traj.pos[leg])) for leg in range(4)]
        r, t = fit_rigid(feet, cfg.default_feet)
        resid = max(np.linalg.norm(r @ np.array(f) + t - np.array(w)) for f, w in zip(feet, cfg.default_feet))
        worst_residual = max(worst_residual, resid)
    return cfg, kin, traj, worst_residual


@pytest.mark.parametrize("goal", POSES)
def test_pose_keeps_the_feet_planted_and_reaches_the_command(goal):
    cfg, kin, traj, worst = run_pose(goal)
    feet = [kin.fk(leg, *kin.angles(leg, *traj.pos[leg])) for leg in range(4)]
    r, t = fit_rigid(feet, cfg.default_feet)
    # world point of every foot = where it started, to 1e-4 cm
    for f, w in zip(feet, cfg.default_feet):
        assert np.linalg.norm(r @ np.array(f) + t - np.array(w)) < 1e-4
    roll, pitch, yaw = (math.degrees(a) for a in rpy_from_matrix(r))
    assert abs(yaw - goal[3]) < 1e-3 and abs(pitch - goal[4]) < 1e-3 and abs(roll - goal[5]) < 1e-3
    assert np.allclose(t, goal[:3], atol=1e-4)
    # and on the way the feet never slid more than 0.02 cm (one servo unit moves a foot ~0.07 cm)
    assert worst < 0.02, worst


def test_pose_signs_follow_rep103():
    # yaw +: body turns left, so a world-fixed foot ahead appears to the body's right
    cfg = RobotConfig()
    p = poses.pose_points(cfg.default_feet, (0, 0, 0, 10, 0, 0))
    assert p[1][1] < cfg.default_feet[1][1] and p[1][0] > cfg.default_feet[1][0]
    # z +: body rises, feet appear lower
    p = poses.pose_points(cfg.default_feet, (0, 0, 1, 0, 0, 0))
    assert all(abs(p[i][2] - (cfg.default_feet[i][2] - 1)) < 1e-12 for i in range(4))
    # pitch +: nose down (REP-103), front feet appear higher
    p = poses.pose_points(cfg.default_feet, (0, 0, 0, 0, 5, 0))
    assert p[0][2] > cfg.default_feet[0][2] and p[2][2] < cfg.default_feet[2][2]


def test_return_to_default_stance():
    cfg = RobotConfig()
    traj = FootTrajectories(4, 0.04)
    for leg in range(4):
        traj.place(leg, *cfg.default_feet[leg])
    move = poses.PoseMove(traj, cfg.default_feet)
    for goal in ((0, 0, 0, 15, 5, -5), (0.0,) * 6):
        move.start(goal, 20.0)
        while move.update():
            traj.advance()
    for leg in range(4):
        assert np.allclose(traj.pos[leg], cfg.default_feet[leg], atol=1e-9)


def test_unreachable_pose_is_refused():
    cfg = RobotConfig()
    kin = ik.LegKinematics(cfg)
    goal = (0, 0, 6, 0, 0, 0)
    bad = poses.check_pose(kin, cfg.default_feet, [0] * 6, goal, 5)
    assert bad is not None and bad[1] in (ik.TOO_FAR, ik.FEMUR_LIMIT, ik.TIBIA_LIMIT)


def test_step_home_sets_lifted_feet_down_then_carries_each_foot_home_alone():
    cfg = RobotConfig()
    home = cfg.default_feet
    traj = FootTrajectories(4, 0.04)
    ground = [h[2] for h in home]
    # frozen mid-walk: leg 0 lifted ahead, leg 2 planted behind, legs 1 and 3 at home
    traj.place(0, home[0][0] + 2.0, home[0][1], home[0][2] + 2.5)
    traj.place(1, *home[1])
    traj.place(2, home[2][0] - 2.0, home[2][1], home[2][2])
    traj.place(3, *home[3])
    step = poses.StepHome(traj, home)
    step.start(3.0, 20.0, ground)
    lifted_at_once = []
    while step.update():
        traj.advance()
        lifted_at_once.append(sum(traj.pos[leg][2] > ground[leg] + 1e-9 for leg in range(4)))
    assert max(lifted_at_once) == 1  # never more than one foot in the air
    for leg in range(4):
        assert np.allclose(traj.pos[leg], home[leg], atol=1e-9)
