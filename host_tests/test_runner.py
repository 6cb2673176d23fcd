"""Host runner (firmware/main.py on simulated time): replies, SYNC WRITE stream, odometry, CLI, determinism."""
import json
import os
import re
import struct
import subprocess
import sys

import pytest

from controller import STANDUP_SERVO_SPEED
from robot_config import RobotConfig
from tools.sim.runner import Simulation, parse_script, ROOT

CFG = RobotConfig()
TICK_HZ = 25
SYNC_PREFIX = {44: bytes([0xFF, 0xFF, 0xFE, 0x28, 0x83, 0x1E, 0x02]),  # goal positions
               68: bytes([0xFF, 0xFF, 0xFE, 0x40, 0x83, 0x1E, 0x04])}  # + moving speeds
TORQUE_ON = bytes([0xFF, 0xFF, 0xFE, 0x04, 0x03, 0x18, 0x01, (~(0xFE + 4 + 3 + 0x18 + 1)) & 0xFF])
TORQUE_OFF = bytes([0xFF, 0xFF, 0xFE, 0x04, 0x03, 0x18, 0x00, (~(0xFE + 4 + 3 + 0x18)) & 0xFF])

SESSION = """# walk, turn, rotate in place, pose, stop; bad lines in between
status
walk 2.5 0 0 3 30 4
@wait done
dance
walk 2 0 6 3 30 2
@wait done
walk 1 2
walk 0 0 5 3 30 4
@wait done
walk 9 0 0
pose 0 0 0 10 0 0
@wait done
pose 0 0 0 10 0 abc
walk 1 0 0
stand
@wait done
walk 2.5 0 0
@wait 0.5
stop
@wait done
walk nan 0 0
"""

STATUS_RE = r"ok mode=idle gait=dualpod ticks=\d+ overruns=0 late=0 worst_tick_us=\d+ bus_us=11265 errors=0 faults=0 frames=\d+ cycles=\d+ speed=30 timeout=1 rate=25 battery_v=14\.8 cutoff_v=14\.0"
SESSION_REPLIES = [
    STATUS_RE,
    "ok walk x=2.5 y=0 w=0 z=3 speed=30 cycles=4",
    "err unknown command 'dance' (try help)",
    "ok walk x=2 y=0 w=6 z=3 speed=30 cycles=2",
    "err walk takes 3 to 6 arguments",
    "ok walk x=0 y=0 w=5 z=3 speed=30 cycles=4",
    "err x must be -6..6 cm",
    "ok pose 0 0 0 10 0 0",
    "err 'abc' is not a number",
    "err busy: posed; send 'stand' first",
    "ok default stance 0 0 0 0 0 0",
    "ok walk x=2.5 y=0 w=0 z=3 speed=30 cycles=continuous",
    "ok stopping: finishing the step, feet down",
    "err nan/inf not allowed",
]


def motion_notices(m):
    """Notices without the boot's (no calibration file in the simulator, where the servos are)."""
    return [t for t in m["notices"] if not t.startswith(("! warning:", "! servos at"))]


def run(text, **kw):
    sim = Simulation(parse_script(text), **kw)
    return sim, sim.run()


@pytest.fixture(scope="module")
def session():
    return run(SESSION)


def packets(log):
    """Split a raw bus log into Dynamixel packets; every byte must belong to a valid one."""
    out, i = [], 0
    while i < len(log):
        assert log[i:i + 2] == b"\xff\xff", "garbage on the bus at byte %d" % i
        assert i + 4 <= len(log), "truncated header at byte %d" % i
        end = i + 4 + log[i + 3]
        assert end <= len(log), "truncated packet at byte %d" % i
        pkt = bytes(log[i:end])
        assert pkt[-1] == (~sum(pkt[2:-1])) & 0xFF, "bad checksum at byte %d" % i
        out.append(pkt)
        i = end
    return out


def check_sync_frame(pkt):
    """A SYNC WRITE for the 12 servos, positions within limits: goal positions only (44 bytes),
    or goal position + moving speed (68 bytes) when the speeds change (dualpod: the slow
    stand-up, then full speed)."""
    assert len(pkt) in SYNC_PREFIX and pkt[:7] == SYNC_PREFIX[len(pkt)]
    k = 3 if len(pkt) == 68 else 2
    fields = struct.unpack_from("<" + ("BHH" if k == 3 else "BH") * 12, pkt, 7)
    ids = list(fields[0::k])
    assert ids == CFG.servo_ids
    for n, pos in enumerate(fields[1::k]):
        assert CFG.limits_min[n] <= pos <= CFG.limits_max[n], (n, pos)
    if k == 3:
        assert len(set(fields[2::3])) == 1 and fields[2] in (0, STANDUP_SERVO_SPEED)
    return fields[1::k]


def test_session_replies_one_per_line(session):
    sim, m = session
    sent_lines = sum(1 for a in parse_script(SESSION) if a[0] == "send")
    assert len(m["replies"]) == sent_lines  # one per line (the runner asks nothing itself)
    assert len(m["replies"]) == len(SESSION_REPLIES)
    for got, want in zip(m["replies"], SESSION_REPLIES):
        if want is STATUS_RE:
            assert re.fullmatch(STATUS_RE, got), got
        else:
            assert got == want
    assert motion_notices(m) == [
        "! torque on, standing up", "! standing", "! walk done: 4 cycles", "! walk done: 2 cycles", "! walk done: 4 cycles",
        "! pose reached", "! pose reached", "! walk done: 1 cycle"]
    assert m["cycles"] == 11


def test_session_bus_stream(session):
    sim, m = session
    pkts = packets(sim.bus_log)
    syncs = [p for p in pkts if p[4] == 0x83]
    # besides the frames: torque on at boot before any frame, torque off at the end (the
    # runner stops main.py like Ctrl-C, which relaxes the robot), and the health monitor's
    # READs of one servo after a frame
    # Before torque on, the boot's baud search: PING + READ of the model number, servo by servo.
    boot = pkts[:24]
    assert [(p[2], p[4]) for p in boot] == [(sid, i) for sid in CFG.servo_ids for i in (1, 2)]
    assert all(p[5:7] == b"\x00\x02" for p in boot[1::2])
    pkts = pkts[24:]
    writes = [p for p in pkts if p[4] == 0x03]
    reads = [p for p in pkts if p[4] == 0x02]
    assert len(syncs) + len(writes) + len(reads) == len(pkts)
    assert writes == [TORQUE_ON, TORQUE_OFF]
    assert pkts[0] == TORQUE_ON and pkts[-1] == TORQUE_OFF
    assert all(len(p) == 8 and p[2] in CFG.servo_ids for p in reads)
    # Speeds go out only when they change: slow for the stand-up, then full speed; every other
    # frame carries goal positions only.
    assert [len(p) for p in syncs].count(68) == 2 and len(syncs[0]) == 68
    assert set(len(p) for p in syncs) == {44, 68}
    assert len(reads) <= len(syncs)
    assert len(syncs) == m["frames_sent"] == len(sim.samples)
    positions = [check_sync_frame(p) for p in syncs]
    assert len(set(positions)) > 50  # the robot really moved
    assert m["frames_rejected"] == 0
    assert m["de_violations"] == 0


def test_session_frames_at_tick_rate(session):
    sim, m = session
    assert abs(m["frames_sent"] - m["sim_seconds"] * TICK_HZ) <= 2
    t = [s["t"] for s in sim.samples]
    gaps = [b - a for a, b in zip(t, t[1:])]
    assert min(gaps) > 0.039 and max(gaps) < 0.041
    assert m["overruns"] == 0
    assert abs(m["ticks"] - m["frames_sent"]) <= 1  # the firmware's own tick counter, at the end


def test_walk_distance():
    sim, m = run("walk 2.5 0 0 3 30 4\n@wait done\n")
    assert m["distance_m"] == pytest.approx(0.40, rel=0.01)
    assert abs(m["heading_deg"]) < 0.5
    assert abs(m["lateral_m"]) < 0.004
    assert m["cycles"] == 4


def test_walk_distance_unchanged_by_bad_lines_meanwhile():
    sim, m = run("walk 2.5 0 0 3 30 4\ndance\nwalk 9 0 0\n@raw 80ff0d0a\nwalk 6 6 0\n@wait 8\n")
    assert m["replies"][1:5] == ["err unknown command 'dance' (try help)", "err x must be -6..6 cm",
                                 "err non-text input ignored (send text lines or drive keys)",
                                 "err unreachable: leg 1 (left front) out of reach (too far); "
                                 "this way it reaches x=3.3 y=3.3 w=0 at lift 3"]
    assert m["distance_m"] == pytest.approx(0.40, rel=0.01)
    assert m["cycles"] == 4


def test_rotate_in_place():
    sim, m = run("walk 0 0 5 3 30 4\n@wait done\n")
    assert m["heading_deg"] == pytest.approx(80.0, rel=0.01)
    assert m["distance_m"] < 0.005
    assert m["cycles"] == 4


def test_pose_yaw():
    sim, m = run("pose 0 0 0 10 0 0\n@wait done\n")
    assert abs(m["final_rpy_deg"][2] - 10.0) <= 0.5
    assert abs(m["final_rpy_deg"][0]) < 0.5 and abs(m["final_rpy_deg"][1]) < 0.5
    assert motion_notices(m)[-1] == "! pose reached"


def test_drive_keys_and_deadman_through_main():
    sim, m = run("@key F\n@wait 3\n")
    assert m["replies"] == []  # keys get no reply
    notices = motion_notices(m)
    assert notices[:2] == ["! torque on, standing up", "! standing"]
    assert notices[2] == "! deadman: no command or drive key for 1 s, stopping"
    assert notices[3].startswith("! walk done: ")
    assert m["distance_m"] > 0.05
    assert m["mode"] == "idle"


def test_determinism(session):
    _, m1 = session
    _, m2 = run(SESSION)
    assert m1 == m2
    assert json.dumps(m1, sort_keys=True) == json.dumps(m2, sort_keys=True)


def test_cli_outputs(tmp_path, session):
    script = tmp_path / "session.txt"
    script.write_text(SESSION)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "tools.sim", "--commands", str(script),
           "--metrics", str(out / "metrics.json"), "--bus-log", str(out / "bus.bin"),
           "--bt-log", str(out / "bt.txt"), "--out", str(out / "plots")]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "distance" in p.stdout and "0 direction-pin errors" in p.stdout
    assert "REPL" not in p.stdout + p.stderr  # the firmware's Ctrl-C message means nothing here
    m = json.loads((out / "metrics.json").read_text())
    for key in ("sim_seconds", "ticks", "overruns", "frames_sent", "frames_rejected",
                "distance_m", "heading_deg", "lateral_m", "final_rpy_deg", "cycles", "replies"):
        assert key in m, key
    assert len(m["final_rpy_deg"]) == 3
    # a fresh process gives the same run as the in-process one
    sim, m_in = session
    assert m == json.loads(json.dumps(m_in))
    bus = (out / "bus.bin").read_bytes()
    assert bus == bytes(sim.bus_log)
    assert len([p for p in packets(bus) if p[4] == 0x83]) == m["frames_sent"]
    bt = (out / "bt.txt").read_text().splitlines()
    assert bt[:len(m["replies"])] == m["replies"]
    assert "! walk done: 4 cycles" in bt
    for png in ("paths.png", "heading.png", "joints.png"):
        f = out / "plots" / png
        assert f.exists() and f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
