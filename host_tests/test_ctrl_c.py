"""Ctrl-C at the board (main.py's handler): the robot stops with its feet down and stands with
torque on (relax only on `relax`/`torque off`), says what it did; the runner says "interrupted"."""
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from tools.sim.runner import ROOT, Simulation, parse_script

WALK = "walk 2.5 0 0 3 30\n@wait 1.5\n"


def run(script, **kw):
    sim = Simulation(parse_script(script), **kw)
    return sim, sim.run()


def stopped_units(physics):
    """The servo goals `stop` leaves at the same moment of the same walk (feet down)."""
    sim, _ = run(WALK + "stop\n@wait done\n", physics=physics)
    return sim.samples[-1]["units"]


def last_goal_change(sim):
    s = sim.samples
    return next(s[i]["t"] for i in range(len(s) - 1, 0, -1) if s[i]["units"] != s[i - 1]["units"])


@pytest.mark.parametrize("physics", ["none", "mujoco"])
def test_ctrl_c_mid_walk_stops_feet_down_and_keeps_standing(physics):
    sim, m = run(WALK + "@interrupt\n", physics=physics)
    assert sim.repl_lines == ["Ctrl-C: walk stopped, feet down; standing with torque on; REPL free"]
    assert m["mode"] == "idle"
    assert all(s.t[24] == 1 for s in sim.bus.servos.values())  # torque stays on
    assert sim.samples[-1]["units"] == stopped_units(physics)  # where `stop` sets the feet
    assert last_goal_change(sim) - sim.interrupted_ms / 1000 <= 0.6
    if physics == "mujoco":
        assert m["body_height_m"] > 0.09 and not m["fell"]


def test_ctrl_c_while_relaxed_changes_nothing():
    sim, m = run("relax\n@wait 1\n@interrupt\n")
    assert sim.repl_lines == ["Ctrl-C: torque off (as it was); REPL free"]
    assert m["mode"] == "relaxed"


def test_a_second_ctrl_c_holds_where_it_is_with_torque_on():
    sim = Simulation(parse_script(WALK))
    pressed = []

    def twice(s):
        if s.samples[-1]["t"] > 3.0 and not pressed:
            pressed.append(1)
            s.interrupt()
            s.interrupt()

    sim.sync_hooks.append(twice)
    m = sim.run()
    assert sim.repl_lines == ["Ctrl-C: walk stopped where it was (not finished), holding with "
                              "torque on; REPL free"]
    assert m["mode"] == "hold" and all(s.t[24] == 1 for s in sim.bus.servos.values())


def test_the_runner_says_interrupted_on_ctrl_c():
    proc = subprocess.Popen([sys.executable, "-m", "tools.sim", "--tcp", "0", "--seconds", "60"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(proc.stdout.readline().split(":")[-1].split()[0])
        client = socket.create_connection(("127.0.0.1", port), timeout=10)
        client.settimeout(10)
        buf = b""
        while b"! standing" not in buf:
            buf += client.recv(4096)
        client.sendall(b"walk 2.5 0 0 3 30\r\n")
        while b"ok walk" not in buf:
            buf += client.recv(4096)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        client.close()
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted (Ctrl-C) at" in out and "walk stopped, feet down" in out, out
    assert "Traceback" not in err
    if os.name == "posix":
        assert "sim " in out  # the summary still comes
