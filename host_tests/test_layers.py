"""Layering: the phone's one handler table matches the parser's commands; handlers use only the controller's public API."""
import os
import re

import bt_cmd
import controller
import modes
import phone
from robot_config import RobotConfig

FIRMWARE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "firmware")


def test_every_parsed_command_has_exactly_one_handler():
    names = list(phone.HANDLERS) + list(phone.ON_DEMAND) + list(phone.SETUP)
    assert sorted(names) == sorted(c[0] for c in bt_cmd.TABLE)
    assert all(callable(h) for h in phone.HANDLERS.values())


def test_a_refused_request_is_one_err_reply_and_changes_nothing():
    ctl = controller.Controller(RobotConfig(), None, [].append, lambda: 0)
    p = phone.Phone(ctl, [].append)
    assert p.command("walk", (1.0, 0.0, 0.0)) == "err torque is off: send 'torque on' first"
    assert ctl.mode == modes.RELAXED and ctl.motion is None


def test_handlers_only_use_the_public_api():
    for name in ("phone.py", "calibration.py"):
        with open(os.path.join(FIRMWARE, name)) as f:
            src = f.read()
        assert not re.search(r"\bctl\._", src), name              # no private members
        assert not re.search(r"\bctl\.\w+(\[[^]]*\])?\s*[-+]?=(?!=)", src), name  # no field writes
        assert "getattr" not in src, name


def test_rarely_used_code_is_loaded_for_its_command_and_released():
    # On the board .mpy bytecode lives in the heap: the trot, the help texts and calibration
    # are imported when needed and forgotten after, so a dualpod walk never keeps them.
    import sys
    for name in ("trot", "trot_clock", "cmd_help", "calibration", "calib_store"):
        sys.modules.pop(name, None)
    ctl = controller.Controller(RobotConfig(), None, [].append, lambda: 0)
    p = phone.Phone(ctl, [].append)
    assert "trot" not in sys.modules
    assert p.command("help", ("walk",)).startswith("ok walk x,y:-6..6")
    assert p.command("calib", ()).startswith("ok id:centre")
    assert p.command("gait", ("trot",)) == "ok gait trot"
    assert ctl.gait.name == "trot" and "trot" in sys.modules
    assert p.command("gait", ("crawl",)) == "ok gait crawl"
    assert ctl.gait.name == "crawl"
    for name in ("trot", "trot_clock", "cmd_help", "calibration", "calib_store"):
        assert name not in sys.modules, name
    assert p.command("gait", ("trot",)) == "ok gait trot"  # and back: imported afresh
    assert ctl.gait.name == "trot"


def test_a_gait_that_does_not_fit_the_heap_is_refused_and_the_old_one_stays(monkeypatch):
    import gaits
    real = gaits.gait_class

    def no_heap(name):
        if name == "trot":
            raise MemoryError("memory allocation failed")
        return real(name)
    monkeypatch.setattr(gaits, "gait_class", no_heap)
    ctl = controller.Controller(RobotConfig(), None, [].append, lambda: 0)
    p = phone.Phone(ctl, [].append)
    r = p.command("gait", ("trot",))
    assert r.startswith("err gait trot: not enough memory") and r.endswith("still dualpod"), r
    assert ctl.gait.name == "dualpod" and ctl.gait.traj is ctl.traj
