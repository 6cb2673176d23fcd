"""Help and replies a new user reads: every command's help says what it does, with units; the
key speed in status; a corrupt calib.json says what now; a silent servo's readings are marked."""
import pytest

import bt_cmd
import cmd_help
from tools.sim.runner import Simulation, parse_script


@pytest.mark.parametrize("name", [c[0] for c in bt_cmd.TABLE])
def test_every_command_has_real_help(name):
    text = cmd_help.reply((name,), "1", "10")
    usage, _, what = text.partition(" | ")
    assert usage.split()[0] == name
    assert len(what.split()) >= 4, text  # a sentence, not just the name again


def test_help_shows_units():
    assert cmd_help.reply(("speed",), "1", "10").startswith("speed speed:1..80cm/s | ")
    assert "x,y:-6..6cm w:-30..30deg [z:0..6cm] [speed:1..80cm/s]" in cmd_help.reply(("walk",), "1", "10")
    assert "timeout:0..60s" in cmd_help.reply(("timeout",), "1", "10")


def test_heading_alone_names_its_choices():
    assert bt_cmd.parse("heading") == ("err", "heading takes 1 argument: hold|free")


def session(script, **kw):
    sim = Simulation(parse_script(script), **kw)
    return sim, sim.run()


def test_status_shows_the_key_speed():
    _, m = session("status\n@key 5\nstatus\n@key q\nstatus\n")
    speeds = [r.split("key_speed=")[1].split()[0] for r in m["replies"]]
    assert speeds == ["30", "32.5", "60"]  # default 30 cm/s; keys 0-9 q: 5..60 cm/s


def test_help_teach_in_the_firmware():
    _, m = session("help teach\nhelp capture\nhelp estop\nhelp calib\n")
    assert [r.split(" | ")[0] for r in m["replies"]] == ["ok teach", "ok capture", "ok estop", "ok calib"]
    assert all(len(r.split(" | ")[1].split()) >= 4 for r in m["replies"])


def test_a_corrupt_calib_file_says_the_built_in_values_are_used(tmp_path):
    (tmp_path / "calib.json").write_text("{not json at all, but long enough}\n")
    _, m = session("status\n", flash_dir=str(tmp_path))
    w = [n for n in m["notices"] if "calib.json" in n]
    assert len(w) == 1 and w[0].startswith("! warning: ")
    assert "the built-in calibration is used now: calibrate again (teach, capture, save)" in w[0]


def test_health_marks_a_silent_servos_readings_as_old():
    _, m = session("@wait 1\n@servo 5 silent\n@wait 2\nhealth\n")
    rows = m["replies"][-1][3:].split("; ")
    row = next(r for r in rows if r.startswith("id 5:"))
    assert row.startswith("id 5: not answering (") and ", last answer " in row, row
    assert all(r.endswith(" ok") for r in rows if not r.startswith("id 5:"))
