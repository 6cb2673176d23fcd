"""tools/console.py: reply tables, live line, key mapping and repeat; the console in a pty against a fake robot and the runner."""
import os
import re
import socket
import subprocess
import sys
import threading
import time

import pytest

from tools.console_text import KEYMAP, KeyRepeat, live_line, parse_status, split_keys, wrap_reply

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STATUS = ("ok mode=idle gait=dualpod ticks=64 overruns=0 worst_tick_us=15 bus_us=11806 errors=0 "
          "faults=0 frames=64 cycles=0 speed=30 timeout=1 rate=25")
HEALTH = "ok " + "; ".join("id %d: 14.8 V 35 C load +0 %% ok" % i for i in (3, 2, 1, 9, 8, 7, 12, 11, 10, 6, 5, 4))
CALIB = "ok id:centre dir [min-max] " + " ".join("%d:427+[171-683]" % i for i in range(1, 13))


# ---- pure parts ------------------------------------------------------------------------------

def test_short_lines_are_left_alone():
    assert wrap_reply("ok walk x=1", 80) == ["ok walk x=1"]
    assert wrap_reply(STATUS, len(STATUS)) == [STATUS]


@pytest.mark.parametrize("width", [40, 60, 80, 132])
def test_status_becomes_a_key_value_table(width):
    out = wrap_reply(STATUS, width)
    assert out[0] == "ok"
    assert all(len(line) <= width for line in out)
    cells = " ".join(out[1:]).split()
    assert cells == STATUS.split()[1:]  # every key=value once, in order
    assert len(out) > 2


def test_health_gets_one_aligned_row_per_servo():
    out = wrap_reply(HEALTH, 80)
    assert out[0] == "ok" and len(out) == 13
    assert [int(re.match(r"\s*id\s+(\d+):", r).group(1)) for r in out[1:]] == [3, 2, 1, 9, 8, 7, 12, 11, 10, 6, 5, 4]
    assert len({r.index("V") for r in out[1:]}) == 1  # the columns line up


def test_calib_keeps_its_title_and_every_servo():
    out = wrap_reply(CALIB, 80)
    assert out[0] == "ok id:centre dir [min-max]"
    assert " ".join(out[1:]).split() == CALIB.split()[4:]
    assert all(len(line) <= 80 for line in out)


def test_plain_text_is_wrapped_with_an_indent():
    text = "ok commands: " + " ".join(["walk", "pose", "speed", "timeout", "gait"] * 8)
    out = wrap_reply(text, 50)
    assert len(out) > 1 and all(len(line) <= 50 for line in out)
    assert all(line.startswith("  ") for line in out[1:])
    assert " ".join(w for line in out for w in line.split()) == text


HELP_WALK = ("ok walk x,y:-6..6cm w:-30..30deg [z:0..6cm] [speed:1..80cm/s] [cycles:0..1000] | "
             "cycles 0: until stop or the deadman: 1 s after a drive key, 10 s after a typed walk "
             "(timeout s sets it); an unreachable walk's err says how far that way reaches")
RATE_ERR = ("err rate 100 Hz needs 17806 us per tick at 57600 baud (compute 6000 + bus 11806: "
            "goal+speed frame 11806) but the period is 10000 us; send 'baud 1000000' first")


@pytest.mark.parametrize("line", [HELP_WALK, RATE_ERR, "err unreachable: leg 0 (right front) tibia "
                                  "past its limit; this way it reaches x=5.8 y=0 w=0 at lift 6"])
@pytest.mark.parametrize("width", [40, 80])
def test_sentences_with_a_semicolon_are_wrapped_not_padded_into_columns(line, width):
    out = wrap_reply(line, width)
    assert len(out) > 1 and all(len(r) <= width for r in out)
    assert all(r.startswith("  ") for r in out[1:])
    assert " ".join(out).split() == line.split()  # every word once, in order
    assert not any("   " in r.strip() for r in out)  # no padding between words


def test_live_line_from_status():
    fields = parse_status(STATUS)
    assert fields["mode"] == "idle" and fields["speed"] == "30"
    assert live_line(fields) == "[live] mode idle  gait dualpod  speed 30 cm/s"
    fields["heading"] = "12.5"
    assert "heading 12.5 deg" in live_line(fields)
    assert parse_status("ok walk x=1") is None and parse_status("! standing") is None


def test_split_keys_handles_arrows_and_partial_sequences():
    assert split_keys("\x1b[Aw \x1bOD") == (["\x1b[A", "w", " ", "\x1bOD"], "")
    assert split_keys("a\x1b[") == (["a"], "\x1b[")  # the rest of the arrow is still coming
    assert split_keys("\x1b") == ([], "\x1b")
    assert split_keys("\x1bx") == (["\x1b", "x"], "")
    assert split_keys("\x1b[1;5C") == (["\x1b[1;5C"], "")
    mapped = [KEYMAP.get(k) for k in split_keys("\x1b[A\x1b[B\x1b[D\x1b[Cwasd 5")[0]]
    assert mapped == ["F", "B", "L", "R", "F", "L", "B", "R", "S", "5"]


def test_key_repeat_while_held_then_stop():
    r = KeyRepeat(repeat=0.08, first_release=0.7, release=0.15)
    sent = r.press("F", 0.0)
    assert sent == ["F"]
    t = 0.0
    while t < 0.6:  # the terminal's auto-repeat has not started yet: still held
        t = round(t + 0.01, 2)
        sent += r.poll(t)
    for t in [0.6 + 0.04 * i for i in range(10)]:  # auto-repeat every 40 ms
        assert r.press("F", t) == []
        sent += r.poll(t)
    assert set(sent) == {"F"} and 8 <= len(sent) <= 14  # every 80 ms, not every 40 ms
    last = 0.6 + 0.04 * 9
    assert r.poll(last + 0.1) in ([], ["F"])
    assert r.poll(last + 0.2) == ["S"]  # let go: stop
    assert r.poll(last + 1.0) == []


def test_tap_walks_briefly_and_other_keys_are_sent_once():
    r = KeyRepeat(repeat=0.08, first_release=0.7, release=0.15)
    assert r.press("L", 0.0) == ["L"]
    assert r.press("R", 0.1) == ["R"]  # another direction at once
    assert r.poll(0.85) == ["S"]
    assert r.press("5", 1.0) == ["5"] and r.poll(2.0) == []
    assert r.press("F", 3.0) == ["F"]
    assert r.press("S", 3.1) == ["S"] and r.poll(4.0) == []  # space stops, nothing left held


def test_nothing_listening_is_one_clear_line():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nobody listens there
    t0 = time.monotonic()
    got = subprocess.run([sys.executable, "-m", "tools.console", "--tcp", "127.0.0.1:%d" % port,
                          "--send", "status"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert got.returncode == 1
    assert "Traceback" not in got.stderr and len(got.stderr.strip().splitlines()) == 1
    assert "nothing is listening on 127.0.0.1:%d" % port in got.stderr
    assert "python -m tools.sim --tcp %d" % port in got.stderr
    assert time.monotonic() - t0 < 8  # no long retry loop (generous for a loaded machine)


def test_missing_serial_port_is_one_clear_line():
    got = subprocess.run([sys.executable, "-m", "tools.console", "--serial", "/dev/no-such-rfcomm"],
                         cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert got.returncode == 1 and "Traceback" not in got.stderr
    assert got.stderr.startswith("console: cannot open /dev/no-such-rfcomm")


# ---- the console in a pseudo terminal ---------------------------------------------------------

class FakeRobot:
    """A TCP server that answers like the firmware: one reply per line, keys recorded."""

    def __init__(self):
        self.server = socket.socket()
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        self.port = self.server.getsockname()[1]
        self.got = b""
        self.lines = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        conn, _ = self.server.accept()
        with conn:
            buf = b""
            while True:
                data = conn.recv(4096)
                if not data:
                    return
                self.got += data
                buf += data
                while b"\r\n" in buf:
                    line, _, buf = buf.partition(b"\r\n")
                    line = line.lstrip(b"FBLRS0123456789")  # drive keys before a line
                    if not line:
                        continue
                    self.lines.append(line.decode())
                    conn.sendall(self.answer(line.decode()).encode() + b"\r\n")

    def answer(self, line):
        return {"status": STATUS, "health": HEALTH}.get(line, "ok " + line)

    def keys(self):
        return re.sub(rb"[a-z ]+\r\n|\r\n", b"", self.got).decode()


class Pty:
    """A program on a pseudo terminal of a fixed size; collects everything it prints."""

    def __init__(self, args, tmp_path, cols=100, rows=24):
        import fcntl
        import struct
        import termios
        master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        env = dict(os.environ, HOME=str(tmp_path), TERM="xterm", COLUMNS=str(cols), LINES=str(rows))
        self.proc = subprocess.Popen(args, cwd=ROOT, stdin=slave, stdout=slave, stderr=slave,
                                     env=env, start_new_session=True)
        os.close(slave)
        self.fd, self.out = master, b""
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        while True:
            try:
                data = os.read(self.fd, 4096)
            except OSError:
                return
            if not data:
                return
            self.out += data

    def write(self, data):
        os.write(self.fd, data)

    def expect(self, pattern, since=0, timeout=20.0):
        """Wait for `pattern` (bytes regex) in the output after offset `since`; return its end."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = re.search(pattern, self.out[since:])
            if m:
                return since + m.end()
            time.sleep(0.02)
        raise AssertionError("no %r in %r" % (pattern, self.out[since:][-2000:]))

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        os.close(self.fd)


def wait_for(cond, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def test_prompt_tables_and_key_mode_in_a_terminal(tmp_path):
    robot = FakeRobot()
    term = Pty([sys.executable, "-m", "tools.console", "--tcp", "127.0.0.1:%d" % robot.port], tmp_path)
    try:
        at = term.expect(rb"\n> ")
        term.write(b"health\r")
        at = term.expect(rb"ok\r?\n  id  3: 14\.8 V 35 C load \+0 % ok\r?\n  id  2:", at)
        term.expect(rb"\n> ", at)
        term.write(b"status\r")
        at = term.expect(rb"\n  mode=idle +gait=dualpod", at)
        assert b"ok mode=idle" not in term.out  # the long line came as a table
        # history: arrow up brings back the last line
        term.write(b"\x1b[A\r")
        wait_for(lambda: robot.lines[-2:] == ["status", "status"])
        # key mode: a held arrow (the terminal auto-repeats it) walks, letting go stops
        term.write(b":keys\r")
        at = term.expect(rb"keys \(arrows/WASD", at)
        for _ in range(25):
            term.write(b"\x1b[A")
            time.sleep(0.04)
        wait_for(lambda: robot.keys().endswith("S"))
        keys = robot.keys()
        assert re.fullmatch(r"F{3,}S", keys), keys
        at = term.expect(rb"S stop", at)
        term.write(b"d")
        wait_for(lambda: robot.keys().endswith("RS"))
        term.write(b" 7")
        wait_for(lambda: robot.keys().endswith("RSS7"))
        term.write(b"\x1b")  # Esc: back to the prompt
        at = term.expect(rb"\r\x1b\[K> ", at)
        term.write(b"walk 1 0 0\r")
        wait_for(lambda: robot.lines[-1:] == ["walk 1 0 0"])
        assert b"\r\nwalk 1 0 0\r\n" in robot.got  # the line does not stick to the last key
        term.expect(rb"ok walk 1 0 0", at)
        term.write(b":quit\r")
        assert term.proc.wait(timeout=10) == 0
        assert "walk 1 0 0" in (tmp_path / ".quadruped_console_history").read_text()
    finally:
        term.close()


def test_live_line_polls_status(tmp_path):
    robot = FakeRobot()
    term = Pty([sys.executable, "-m", "tools.console", "--tcp", "127.0.0.1:%d" % robot.port, "--live"],
               tmp_path, rows=20)
    try:
        # drawn in the last row (20), outside the scrolling region 1..19
        term.expect(rb"\x1b\[1;19r")
        term.expect(rb"\x1b7\x1b\[20;1H\x1b\[K\[live\] mode idle  gait dualpod  speed 30 cm/s\x1b8")
        wait_for(lambda: len(robot.lines) >= 2)
        assert set(robot.lines) == {"status"}
        assert b"mode=idle" not in term.out  # the polls' replies are not printed
        term.write(b"\x04")  # Ctrl-D leaves; the scrolling region is given back
        assert term.proc.wait(timeout=10) == 0
        term.expect(rb"\x1b\[r")
    finally:
        term.close()


def test_console_drives_the_runner(tmp_path):
    runner = subprocess.Popen([sys.executable, "-m", "tools.sim", "--tcp", "0", "--seconds", "60"],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    term = None
    try:
        port = int(re.search(r"listening on 127.0.0.1:(\d+)", runner.stdout.readline()).group(1))
        term = Pty([sys.executable, "-m", "tools.console", "--tcp", "127.0.0.1:%d" % port, "--live"],
                   tmp_path)
        at = term.expect(rb"! standing")
        term.write(b":keys\r")
        for _ in range(30):
            term.write(b"w")
            time.sleep(0.04)
        at = term.expect(rb"\[live\] mode walk", at)  # the live line saw the robot walk
        term.expect(rb"! walk done: \d+ cycles", at)  # and letting go stopped it
        term.write(b"\x1b")
        at = term.expect(rb"\r\x1b\[K> ", at)
        term.write(b"status\r")
        term.expect(rb"\n  mode=idle", at)
        assert not re.search(rb"\nerr ", term.out)
        term.write(b":quit\r")
        assert term.proc.wait(timeout=10) == 0
        runner.communicate(timeout=30)  # the client left: the run ends
    finally:
        if term is not None:
            term.close()
        runner.kill()


# ---- quitting while the robot still moves ------------------------------------------------------

class WalkingRobot(FakeRobot):
    """Says mode=walk in `status` from a `walk` line on: until `stop`, or for `polls` more
    status replies when the walk has cycles."""

    def __init__(self, polls=2):
        self.mode, self.left, self.polls = "idle", 0, polls
        FakeRobot.__init__(self)

    def answer(self, line):
        if line.startswith("walk"):
            self.mode, self.left = "walk", self.polls if len(line.split()) == 7 else -1
        elif line == "stop":
            self.mode = "idle"
        if line != "status":
            return "ok " + line
        if self.left == 0:
            self.mode = "idle"
        self.left -= 1
        return STATUS.replace("mode=idle", "mode=" + self.mode)


def console(robot, *lines):
    args = [sys.executable, "-m", "tools.console", "--tcp", "127.0.0.1:%d" % robot.port]
    for line in lines:
        args += ["--send", line]
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=60)


def test_quitting_during_an_endless_walk_says_so_and_stops_it():
    robot = WalkingRobot()
    got = console(robot, "walk 2.5 0 0")
    assert got.returncode == 0, got.stderr
    assert "the robot is still moving (mode walk): sending stop" in got.stdout
    assert robot.lines == ["walk 2.5 0 0", "status", "stop"]
    assert got.stdout.rstrip().endswith("ok stop")


def test_quitting_during_a_walk_with_cycles_waits_for_it():
    robot = WalkingRobot(polls=2)
    got = console(robot, "walk 2.5 0 0 3 30 2")
    assert got.returncode == 0, got.stderr
    assert "waiting for it to finish" in got.stdout and "sending stop" not in got.stdout
    assert robot.lines == ["walk 2.5 0 0 3 30 2"] + ["status"] * 3 and robot.mode == "idle"


def test_quitting_while_standing_is_quiet():
    robot = WalkingRobot()
    got = console(robot, "speed 20")
    assert got.stdout.strip() == "ok speed 20" and robot.lines == ["speed 20", "status"]
