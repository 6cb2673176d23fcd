"""Real-time links: boot notices kept for a late TCP client, the firmware served on a serial port (pty)."""
import os
import select
import socket
import subprocess
import sys
import threading
import time

import pytest

from tools.sim.links import TcpLink
from tools.sim.runner import ROOT, Simulation, parse_script

WALK = "walk 2.5 0 0 3 30 1"
BOOT = sorted([b"! torque on, standing up", b"! standing", b"! servos at 57600 baud (12 answer)",
               b"! warning: no calibration file calib.json: defaults kept",
               b"! warning: no IMU (no answer at 0x68): heading hold off, open loop"])


def read_lines(read, until, limit_s=30):
    """Lines (bytes, no CR LF) from read() until one starts with `until`; wall limit as a guard."""
    buf, lines, t_end = b"", [], time.monotonic() + limit_s
    while time.monotonic() < t_end:
        chunk = read()
        if chunk is None:
            continue
        if not chunk:
            break
        buf += chunk
        while b"\r\n" in buf:
            line, _, buf = buf.partition(b"\r\n")
            lines.append(line)
            if line.startswith(until):
                return lines
    raise AssertionError("no line starting with %r in %r" % (until, lines))


def standing_on_tcp(seconds):
    """A run served on TCP in a thread, once its robot stands (nobody connected yet)."""
    link = TcpLink(0)
    sim = Simulation([], seconds=seconds, link=link)
    runner = threading.Thread(target=sim.run, daemon=True)
    runner.start()
    t_end = time.monotonic() + 30
    while "! standing" not in [n for _, n in sim.notices] and time.monotonic() < t_end:
        time.sleep(0.05)
    assert "! standing" in [n for _, n in sim.notices]
    return sim, link, runner


def test_boot_notices_reach_a_late_tcp_client():
    sim, link, runner = standing_on_tcp(20)
    with socket.create_connection(("127.0.0.1", link.port), timeout=10) as s:
        s.settimeout(10)
        s.sendall(b"status\r\n")
        lines = read_lines(lambda: s.recv(4096), b"ok mode=")
    runner.join(30)
    assert not runner.is_alive()
    assert sorted(lines[:5]) == BOOT and len(lines) == 6


def test_serial_port_served_in_real_time():
    """The runner on one end of a pty; this test types on the other end, as a phone would."""
    pytest.importorskip("serial")
    # The 1-cycle walk's length in simulated time (the run is deterministic).
    ref = Simulation(parse_script(WALK + "\n@wait done\n"))
    ref.run()
    t_ok = next(t for t, r in zip(ref.reply_times, ref.replies) if r.startswith("ok walk"))
    walk_s = next(t for t, n in ref.notices if n.startswith("! walk done")) - t_ok
    master, slave = os.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "tools.sim", "--serial", os.ttyname(slave),
                             "--seconds", "60"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("serving %s at 9600 baud" % os.ttyname(slave))

        def read():
            ready, _, _ = select.select([master], [], [], 0.5)
            return os.read(master, 4096) if ready else None

        time.sleep(2)  # the robot boots meanwhile; nothing has been typed yet
        sent = time.monotonic()
        os.write(master, b"status\r\n")
        lines = read_lines(read, b"ok mode=")
        answered = time.monotonic() - sent
        # kept until the port's first byte arrived (`! standing` may still be to come)
        assert set(lines[:-1]) <= set(BOOT) and len(lines) >= 3, lines
        if b"! standing" not in lines:
            read_lines(read, b"! standing")
        os.write(master, WALK.encode() + b"\r\n")
        lines = read_lines(read, b"ok walk")
        t0 = time.monotonic()
        lines = read_lines(read, b"! walk done")
        walked = time.monotonic() - t0
        os.close(master)  # the phone goes away: the runner stops
        master = None
        out, err = proc.communicate(timeout=30)
    finally:
        if master is not None:
            os.close(master)
        os.close(slave)
        proc.kill()
    assert proc.returncode == 0, err
    assert answered < 1.0, "status answered after %.2f s" % answered
    assert lines[-1] == b"! walk done: 1 cycle"
    assert walk_s * 0.9 <= walked <= walk_s + 1.0, (walked, walk_s)  # on the wall clock
    assert "REPL" not in out and "sim " in out


def _twin(*args):
    return subprocess.run([sys.executable, "-m", "tools.sim", "--seconds", "5", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


def test_a_second_twin_on_a_busy_tcp_port_is_refused_clearly():
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    port = holder.getsockname()[1]
    try:
        res = _twin("--tcp", str(port))
    finally:
        holder.close()
    assert res.returncode == 3, res.stderr
    assert res.stderr.strip() == "error: port %d in use by another program (another twin?)" % port
    assert "Traceback" not in res.stderr and "listening" not in res.stdout


def test_a_second_twin_on_a_served_serial_port_is_refused_clearly():
    pytest.importorskip("serial")
    from tools.sim.links import PortBusy, SerialLink
    master, slave = os.openpty()
    path = os.ttyname(slave)
    first = SerialLink(path)
    try:
        with pytest.raises(PortBusy, match="in use by another program"):
            SerialLink(path)
        res = _twin("--serial", path)
        assert res.returncode == 3, res.stderr
        assert res.stderr.strip() == ("error: serial port %s in use by another program "
                                      "(another twin?)" % path)
        assert "serving" not in res.stdout
        first.close()  # once the first twin is gone the port is free again
        SerialLink(path).close()
    finally:
        first.close()
        os.close(master)
        os.close(slave)
