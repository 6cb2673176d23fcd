"""Tests for tools/sim/twin.py: joint conventions, standing, RX-28 servo limits, determinism."""
import math
import random

import mujoco
import numpy as np
import pytest

from tools.sim.twin import DEFAULT_GEOM, RX28_MAX_SPEED, Twin, build_mjcf, leg_fk

GEOM = dict(DEFAULT_GEOM)
STANCE_FEET = [(6.4, -6.4, -9.3), (6.4, 6.4, -9.3), (-6.4, 6.4, -9.3), (-6.4, -6.4, -9.3)]


def leg_ik(leg, foot):
    """Elbow-up IK (cm) in the hip frame, written independently of the twin and the firmware."""
    l1, l2, l3 = GEOM["l1"], GEOM["l2"], GEOM["l3"]
    psi = math.radians(GEOM["yaws_deg"][leg])
    qx, qy, qz = foot
    x = qx * math.cos(psi) + qy * math.sin(psi)
    y = -qx * math.sin(psi) + qy * math.cos(psi)
    r = math.hypot(x, y) - l1
    c = math.hypot(r, qz)
    a0 = math.acos((c * c - l2 * l2 - l3 * l3) / (2 * l2 * l3))
    a1 = math.atan2(qz, r) + math.acos((c * c + l2 * l2 - l3 * l3) / (2 * c * l2))
    return [math.atan2(y, x), a1, a0]


STANCE = [a for i, f in enumerate(STANCE_FEET) for a in leg_ik(i, f)]


JOINTS = [f"{j}{i}" for i in range(4) for j in ("theta", "a1_", "a0_")]


def joint_id(twin, name):
    return mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_JOINT, name)


def joint_dof(twin, name):
    return twin.model.jnt_dofadr[joint_id(twin, name)]


def test_mjcf_loads():
    model = mujoco.MjModel.from_xml_string(build_mjcf(GEOM))
    assert model.nu == 12 and model.njnt == 13
    assert 1.9 < mujoco.mj_getTotalmass(model) < 2.1
    assert np.allclose(model.actuator_forcerange, [[-3.7, 3.7]] * 12)


def test_stance_ik_round_trip():
    for i, foot in enumerate(STANCE_FEET):
        hip = np.array(GEOM["hips"][i]) * 0.01
        got = leg_fk(GEOM, i, *STANCE[3 * i:3 * i + 3]) - hip
        assert np.allclose(got, np.array(foot) * 0.01, atol=1e-12)


def test_model_fk_matches_formula():
    twin = Twin(GEOM)
    m, d = twin.model, twin.data
    rng = random.Random(7)
    pos, yaw, roll = np.array([0.3, -0.2, 0.5]), 0.7, 0.2
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.array([roll, 0.0, yaw]), "XYZ")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    rot = rot.reshape(3, 3)
    for _ in range(20):
        q = [rng.uniform(-1.2, 1.2) if k % 3 < 2 else rng.uniform(0.2, 2.8) for k in range(12)]
        d.qpos[:3], d.qpos[3:7] = pos, quat
        d.qpos[[m.jnt_qposadr[joint_id(twin, n)] for n in JOINTS]] = q
        mujoco.mj_forward(m, d)
        assert np.allclose(twin.joint_angles(), q, atol=0)
        for i, got in enumerate(twin.foot_positions()):
            want = pos + rot @ leg_fk(GEOM, i, *q[3 * i:3 * i + 3])
            assert np.abs(np.array(got) - want).max() < 1e-6


def test_calibration_pose_geometry():
    foot = leg_fk(GEOM, 0, 0.0, 0.0, math.pi / 2)   # femur horizontal, tibia straight down
    u = (3.0 + 5.5) * 0.01
    assert np.allclose(foot, [0.06 + u * math.cos(-math.pi / 4), -0.06 + u * math.sin(-math.pi / 4),
                              -0.09], atol=1e-12)


def test_default_stance_stands_still():
    twin = Twin(GEOM)
    twin.reset(STANCE)
    start = np.array(twin.body_pose()[:3])
    assert abs(start[2] - 0.101) < 0.001      # goals are quantized to 0.29 deg
    twin.step(2.0)
    pose = twin.body_pose()
    assert np.linalg.norm(np.array(pose[:3]) - start) < 0.01
    assert max(abs(a) for a in pose[3:]) < math.radians(1.0)
    assert all(twin.foot_contacts())
    met = twin.metrics()
    assert not met["fell"] and met["foot_slip_m"] < 0.01
    assert abs(twin.time - 2.0) < 1e-9


def test_speed_limit_and_tracking():
    twin = Twin(GEOM, fixed_base=True)          # hung in the air: no load on the legs
    twin.reset(STANCE)
    goal = list(STANCE)
    goal[0] += 1.0
    twin.set_goals(goal)
    reached = None
    while twin.time < 0.4:
        twin.step(0.001)
        if reached is None and abs(twin.joint_angles()[0] - goal[0]) < 0.01:
            reached = twin.time
    assert reached is not None and reached >= 0.99 / RX28_MAX_SPEED
    assert max(abs(v) for v in twin.joint_velocities()) < 0.05  # settled
    goal[0] -= 1.0
    twin.set_goals(goal, speeds=[2.0] * 12)
    twin.step(0.25)
    assert abs(twin.joint_angles()[0] - (goal[0] + 0.5)) < 0.05


def test_torque_saturates():
    twin = Twin(GEOM, fixed_base=True)
    twin.reset(STANCE)
    dof = joint_dof(twin, "theta0")
    twin.data.qfrc_applied[dof] = 2.0              # within the servo's strength: it holds
    twin.step(0.5)
    assert abs(twin.joint_torques()[0] + 2.0) < 0.05
    assert abs(twin.joint_angles()[0] - STANCE[0] - 2.0 / GEOM["kp"]) < 0.01
    twin.data.qfrc_applied[dof] = 10.0             # too strong: the servo saturates and yields
    twin.step(0.2)
    assert twin.joint_torques()[0] == pytest.approx(-3.7, abs=1e-9)
    assert twin.joint_angles()[0] - STANCE[0] > 0.3


def run_wiggle():
    twin = Twin(GEOM)
    twin.reset(STANCE)
    goal = list(STANCE)
    for k in range(40):
        goal[1] = STANCE[1] + 0.3 * math.sin(0.3 * k)
        goal[7] = STANCE[7] + 0.3 * math.cos(0.3 * k)
        twin.set_goals(goal)
        twin.step(0.04)
    return twin.body_pose(), twin.joint_angles(), twin.joint_torques(), twin.metrics()


def test_deterministic():
    assert run_wiggle() == run_wiggle()


def test_torque_off_sinks_on_its_belly_which_is_no_fall():
    twin = Twin(GEOM)
    twin.reset(STANCE)
    twin.step(0.2)
    twin.set_torque(False)
    twin.step(2.0)
    assert twin.body_pose()[2] < 0.025 + 0.005    # box half-height 2.5 cm: on its belly
    assert not twin.metrics()["fell"] and twin.metrics()["lay_limp"]  # limp: sank, not fell
    assert twin.joint_torques() == [0.0] * 12
    twin.set_torque(True)                          # torque back: it stands up again
    twin.step(2.0)
    assert twin.body_pose()[2] > 0.095 and not twin.metrics()["fell"]


def test_a_topple_is_a_fall():
    twin = Twin(GEOM)
    twin.reset(STANCE)
    twin.step(0.2)
    twin.data.qvel[2], twin.data.qvel[3] = 2.0, 60.0  # a hard knock up and about the x axis
    twin.step(2.0)
    assert abs(twin.body_pose()[3]) > math.radians(90)  # it ends on its back
    assert twin.metrics()["fell"]


def test_a_collapse_with_torque_on_is_a_fall():
    twin = Twin({**GEOM, "torque_nm": 0.05})      # servos far too weak to hold the body up
    twin.reset(STANCE)
    twin.step(2.0)
    assert twin.body_pose()[2] < 0.03
    assert twin.metrics()["fell"] and not twin.metrics()["lay_limp"]


def test_limp_boot_then_stand_up():
    twin = Twin(GEOM)
    twin.reset(STANCE, standing=False)
    assert twin.body_pose()[2] < 0.03 and twin.time == 0.0
    twin.set_torque(True)
    twin.set_goals(STANCE)
    twin.step(2.0)
    assert twin.body_pose()[2] > 0.095
    assert not twin.metrics()["fell"]              # lying there at boot is not a fall


def test_yaw_is_unwrapped():
    twin = Twin(GEOM)
    twin.reset(STANCE)
    twin.model.opt.gravity[:] = 0
    twin.data.qpos[2] += 1.0                       # float free, spin about z
    twin.data.qvel[5] = 4.0
    twin.step(2.0)
    assert twin.body_pose()[5] > 2 * math.pi


def test_twin_geometry_is_the_firmware_config():
    """The twin is built from RobotConfig: for random joint angles its FK is the firmware's."""
    import ik
    from robot_config import RobotConfig
    kin = ik.LegKinematics(RobotConfig())
    rng = random.Random(7)
    for _ in range(200):
        leg = rng.randrange(4)
        q = [rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.5), rng.uniform(0.3, 2.5)]
        want = np.array(kin.fk(leg, *q)) * 0.01
        assert np.allclose(leg_fk(GEOM, leg, *q), want, atol=1e-9), (leg, q)
