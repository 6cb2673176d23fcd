"""Physics mode of the runner (MuJoCo twin): stand-up, walk, turn, pose, bus frames, present state, TCP, determinism."""
import math
import os
import socket
import subprocess
import sys
import time

import pytest

from tools.sim.runner import ROOT, Simulation, parse_script, _signed_units

# The firmware says "! standing" after 2 s at moving speed 60, about 0.4 s before the limp
# twin is fully up (its legs fold further than that brings back): let it settle first.
SETTLE = "@wait 1\n"
WALK = SETTLE + "walk 2.5 0 0 3 30 4\n@wait done\n"
TURN = SETTLE + "walk 0 0 5 3 30 4\n@wait done\n"
POSE = SETTLE + "pose 0 0 0 10 0 0\n@wait done\n"


def simulate(script, **kw):
    sim = Simulation(parse_script(script), physics="mujoco", **kw)
    return sim, sim.run()


@pytest.fixture(scope="module")
def walk():
    return simulate(WALK)


def test_boots_lying_then_stands(walk):
    sim, m = walk
    assert sim.samples[0]["pos_cm"][2] < 3.0          # powered up limp, on its belly
    assert "! standing" in m["notices"]
    idle = simulate(SETTLE)[1]
    assert abs(idle["body_height_m"] - 0.100) < 0.003  # stance: feet 9.3 cm below the hips
    assert not idle["fell"] and max(abs(a) for a in idle["final_rpy_deg"][:2]) < 0.5


def test_walk_forward_distance(walk):
    m = walk[1]
    assert m["cycles"] == 4 and not m["fell"]
    assert abs(m["distance_m"] - 0.40) < 0.2 * 0.40
    assert abs(m["lateral_m"]) < 0.05
    for key in ("roll_rms_deg", "pitch_rms_deg", "foot_slip_m"):
        assert m[key] >= 0


def test_rotate_in_place():
    m = simulate(TURN)[1]
    assert not m["fell"]
    assert abs(m["heading_deg"] - 80.0) < 0.2 * 80.0
    assert m["distance_m"] < 0.02


def test_pose_yaw():
    m = simulate(POSE)[1]
    assert "! pose reached" in m["notices"]
    assert abs(m["final_rpy_deg"][2] - 10.0) < 0.5
    assert max(abs(a) for a in m["final_rpy_deg"][:2]) < 0.5


def frames(log):
    """Split a bus log into Protocol 1.0 packets; raises on anything that is not one."""
    out, i = [], 0
    while i < len(log):
        assert log[i:i + 2] == b"\xff\xff", "no header at byte %d" % i
        n = log[i + 3] + 4
        pkt = log[i:i + n]
        assert len(pkt) == n, "truncated packet at byte %d" % i
        assert (~sum(pkt[2:-1])) & 0xFF == pkt[-1], "bad checksum at byte %d" % i
        out.append(bytes(pkt))
        i += n
    return out


def test_bus_frames_valid(walk):
    sim, m = walk
    pkts = frames(bytes(sim.bus_log))
    syncs = [p for p in pkts if p[4] == 0x83]
    assert len(syncs) == m["frames_sent"] > 100
    # goal positions only (44 bytes), but for the two speed changes of the stand-up (68 bytes)
    assert [len(p) for p in syncs].count(68) == 2 and all(len(p) in (44, 68) for p in syncs)
    assert m["frames_rejected"] == 0 and m["de_violations"] == 0


def test_present_state_comes_from_the_physics():
    sim = simulate(SETTLE)[0]
    bus, twin = sim.bus, sim.twin
    tau = twin.joint_torques()
    for n, sid in enumerate(bus.ids):
        s = bus.servos[sid]
        bus._refresh(s)
        pos, speed, load = s.u16(36), s.u16(38), s.u16(40)
        assert pos == sim.true_kin.angle_to_unit(n, twin.joint_angles()[n])
        assert abs(pos - s.goal) <= 6              # a loaded servo sags a few units
        assert speed & 1023 < 10 and s.t[46] == 0  # standing still
        servo_tau = sim.cfg.directions[n] * tau[n]  # N m, + = CCW (servo value up)
        assert load & 1023 == min(1023, round(abs(servo_tau) / 0.0037))
        assert bool(load & 1024) == (servo_tau < 0 and load & 1023 > 0)
    # the legs hold the body up: femur and tibia servos are loaded
    assert sum(bus.servos[sid].u16(40) & 1023 for n, sid in enumerate(bus.ids) if n % 3) > 100


def test_signed_units():
    assert _signed_units(0.4) == 0 and _signed_units(-0.4) == 0
    assert _signed_units(100.2) == 100 and _signed_units(-100.2) == 1024 + 100
    assert _signed_units(5000) == 1023 and _signed_units(-5000) == 2047


def test_deterministic():
    script = SETTLE + "walk 2 0 4 3 40 2\n@wait done\npose 0 0 0 0 5 -5\n@wait done\n"
    a, b = simulate(script, zero_error=4, seed=3)[1], simulate(script, zero_error=4, seed=3)[1]
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float):
            assert abs(a[k] - b[k]) <= 1e-9, k
        elif isinstance(a[k], list) and a[k] and isinstance(a[k][0], float):
            assert all(abs(x - y) <= 1e-9 for x, y in zip(a[k], b[k])), k
        else:
            assert a[k] == b[k], k


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_tcp_runner(port, *extra):
    return subprocess.Popen([sys.executable, "-m", "tools.sim", "--tcp", str(port), "--seconds", "30",
                             *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def connect(port, timeout=20.0):
    deadline = time.monotonic() + timeout
    while True:
        try:
            return socket.create_connection(("127.0.0.1", port), timeout=5)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_tcp_status():
    port = free_port()
    proc = start_tcp_runner(port)
    try:
        with connect(port) as s:
            s.sendall(b"status\r\n")
            buf = b""
            while b"ok mode=" not in buf or not buf.endswith(b"\r\n"):
                chunk = s.recv(4096)
                assert chunk, "runner closed the link"
                buf += chunk
        out, err = proc.communicate(timeout=20)  # the client left: the runner stops
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert b"listening on 127.0.0.1:%d" % port in out


def test_console_talks_to_the_twin():
    port = free_port()
    proc = start_tcp_runner(port, "--physics", "mujoco")
    try:
        got = subprocess.run([sys.executable, "-m", "tools.console", "--tcp", "127.0.0.1:%d" % port,
                              "--connect-wait", "20", "--send", "status", "--send", "help walk"],
                             cwd=ROOT,
                             capture_output=True, text=True, timeout=30)
        proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert got.returncode == 0, got.stderr
    assert "ok mode=" in got.stdout and "ok walk" in got.stdout


def test_video_without_gl_fails_clearly():
    env = dict(os.environ, MUJOCO_GL="no-such-gl-backend")
    got = subprocess.run([sys.executable, "-m", "tools.sim", "--physics", "mujoco", "--commands", "-",
                          "--video", os.devnull + ".gif"], cwd=ROOT, input="", env=env,
                         capture_output=True, text=True, timeout=60)
    assert got.returncode == 2
    assert "--video needs offscreen OpenGL" in got.stderr


def test_trot_turn_in_place_matches_the_kinematic_runner():
    """The twin as the CLI runs it (its MPU-6050 on, the heading hold on) and the kinematic
    body (no IMU) end a 4-cycle trot turn in place within 4 deg of each other."""
    script = SETTLE + "gait trot\nwalk 0 0 5 3 30 4\n@wait done\n"
    twin = simulate(script, imu="mpu6050")[1]
    kinematic = Simulation(parse_script(script), physics="none").run()
    assert twin["cycles"] == kinematic["cycles"] == 4 and not twin["fell"]
    assert abs(kinematic["heading_deg"] - 80.0) < 1.0
    assert abs(twin["heading_deg"] - kinematic["heading_deg"]) < 4.0


def test_a_held_fast_trot_does_not_swing():
    """The trot at 50 Hz cycles in 0.2 s. The hold corrected as much per cycle as on a 0.48 s
    dualpod cycle, so it corrected 2.4 times as much per second while the body and the servos lag
    the same time: the heading swung back and forth and grew (this robot, 6 s: 12.9 deg; now 2.8)."""
    from tools.bench.experiments import MISCAL_UNITS, sample_at
    script = SETTLE + "gait trot\nrate 50\ntimeout 0\n@key q\n" + "@key F\n" * 120 + "@key S\n@wait 1\n"
    sim, m = simulate(script, imu="mpu6050", zero_error=MISCAL_UNITS, seed=1)
    assert "ok rate 50 Hz" in sim.replies and not m["fell"]
    t0 = next(t for t, r in zip(sim.reply_times, sim.replies) if r.startswith("ok timeout"))
    y0 = sample_at(sim.samples, t0)["rpy"][2]
    swing = [abs(math.degrees(sample_at(sim.samples, t0 + 1 + 0.1 * i)["rpy"][2] - y0)) for i in range(51)]
    assert max(swing) < 4.0
