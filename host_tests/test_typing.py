"""Terminals that send one character at a time (screen, minicom, PuTTY, "send on each key" apps):
every command of the help table typed at 20 and 150 ms a character, and RC-app bytes around them."""
import pytest

import bt_cmd
from bt_cmd import parse
from bt_reader import CommandReader

from test_bt_cmd import drain
from tools.sim.runner import Simulation, parse_script


def _value(spec):
    """A typical argument for one spec of the command table (several digits, signs, words)."""
    if len(spec) == 2:
        allowed = spec[1]
        return "walk" if allowed is None else str(allowed[-1])
    if len(spec) == 4:  # words or a number: battery 3s|4s|VOLTS
        return "%g" % (spec[3] - 0.5)
    _, lo, hi, _, whole = spec
    if whole:
        return str(max(lo, min(hi, 12 if hi >= 12 else hi)))
    return "%g" % (lo + (hi - lo) * 0.75 if lo < 0 else hi - 0.5)


def _lines():
    out = []
    for name, nmin, specs in bt_cmd.TABLE:
        out.append(" ".join([name] + [_value(s) for s in specs]))
        if nmin < len(specs):
            out.append(" ".join([name] + [_value(s) for s in specs[:nmin]]))
    return out + ["walk 1 0 0 3 30 1", "walk -2.5 1 -10", "heading free", "gait crawl",
                  "torque off", "turn -90 20", "help status", "help relax", "speed 30"]


LINES = sorted(set(_lines()))


def typed(text, ms_per_char, reader=None, t0=1000, poll_ms=2):
    """Feed text one byte at a time, ms_per_char apart, polling like the main loop; -> events."""
    r = reader or CommandReader()
    out, t = [], t0
    for ch in text.encode():
        r.feed(bytes([ch]), t)
        out += drain(r)
        for _ in range(ms_per_char // poll_ms):
            t += poll_ms
            r.poll(t)
            out += drain(r)
    r.poll(t + 5000)
    return out + drain(r)


def test_the_typed_lines_cover_the_help_table():
    assert {line.split()[0] for line in LINES} == {c[0] for c in bt_cmd.TABLE}


@pytest.mark.parametrize("ms", [20, 150])
@pytest.mark.parametrize("line", LINES)
def test_every_command_typed_one_character_at_a_time(line, ms):
    want = parse(line)
    assert want[0] == "cmd", want
    assert typed(line + "\r", ms) == [want]         # screen, minicom: CR on Enter
    assert typed(line + "\r\n", ms) == [want]       # PuTTY / apps: CR LF


@pytest.mark.parametrize("ms", [20, 150, 250])
def test_the_issue_lines(ms):
    assert typed("walk 1 0 0 3 30 1\r", ms) == [("cmd", "walk", (1.0, 0.0, 0.0, 3.0, 30.0, 1))]
    assert typed("status\r", ms) == [("cmd", "status", ())]
    assert typed("relax\r", ms) == [("cmd", "relax", ())]


def test_typing_then_rc_keys_and_accessory_bytes():
    """The RC app's bytes after a typed line: keys act, lights and horn do nothing."""
    r = CommandReader()
    got = typed("walk 1 0 0\r", 150, reader=r, t0=0)
    t = 20000
    for b in b"FwFWxS5":
        r.feed(bytes([b]), t)
        t += 100
        r.poll(t)
        got += drain(r)
    got += typed("stop\r", 150, reader=r, t0=t)
    assert got == [("cmd", "walk", (1.0, 0.0, 0.0)), ("key", "F"), ("key", "F"), ("key", "S"),
                   ("key", "5"), ("cmd", "stop", ())]


@pytest.mark.parametrize("ch", list(b"WwUuVvXx*"))
def test_a_lone_accessory_byte_then_a_line_or_keys(ch):
    """An RC app's lone accessory byte never glues onto what follows it."""
    r = CommandReader()
    r.feed(bytes([ch]), 0)
    r.poll(200)
    r.feed(b"status\r\n", 200)
    r.feed(bytes([ch]), 400)
    r.poll(500)
    r.feed(b"F", 500)
    r.poll(600)
    assert drain(r) == [("cmd", "status", ()), ("key", "F")]


@pytest.mark.parametrize("ch", list(b"WwUuVvXx*"))
def test_a_lone_accessory_byte_then_a_line_starting_with_one(ch):
    r = CommandReader()
    r.feed(bytes([ch]), 0)
    r.poll(60)
    r.feed(b"walk 1 0 0\r", 100)  # "w" of a whole line, a burst after the lone byte
    r.feed(bytes([ch]), 200)
    r.poll(260)
    r.feed(b"WALK 1 0 0\r", 300)
    assert drain(r) == [("cmd", "walk", (1.0, 0.0, 0.0))] * 2


def test_accessory_bytes_as_a_line_are_a_line():
    assert typed("x" * 300 + "\r", 0) == [("err", "line too long (max 80)")]
    r = CommandReader()
    r.feed(b"x" * 300 + b"\r\n", 0)
    assert drain(r) == [("err", "line too long (max 80)")]
    r.feed(b"x" * 300, 100)  # no terminator: RC noise, nothing
    r.poll(10000)
    assert drain(r) == []


def test_a_typed_line_waits_for_its_terminator_longer_than_an_app_line():
    r = CommandReader()
    for t, ch in ((0, b"s"), (150, b"t"), (300, b"a"), (450, b"t"), (1300, b"u"), (1700, b"s")):
        r.feed(ch, t)
        r.poll(t + 100)
    r.poll(3000)
    assert drain(r) == []  # 1.3 s after its last character: still pending (a slow typist)
    r.feed(b"\r", 3100)
    assert drain(r) == [("cmd", "status", ())]
    r.feed(b"walk 1 0 0", 4000)  # an app's line without terminator: 0.3 s
    r.poll(4300)
    assert drain(r) == [("cmd", "walk", (1.0, 0.0, 0.0))]


def test_typed_line_in_the_twin():
    """The same through firmware/main.py: the walk runs, the key speed is not changed."""
    text = "".join("@raw %02x\n@wait 0.1\n" % b for b in b"walk 1 0 0 3 30 1\r")
    text += "@wait done\n" + "".join("@raw %02x\n@wait 0.1\n" % b for b in b"status\r")
    sim = Simulation(parse_script(text))
    m = sim.run()
    assert len(m["replies"]) == 2, m["replies"]
    assert m["replies"][0] == "ok walk x=1 y=0 w=0 z=3 speed=30 cycles=1"
    assert m["replies"][1].startswith("ok mode=idle")
    assert "! walk done: 1 cycle" in m["notices"]
