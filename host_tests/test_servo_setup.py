"""Servo setup from the phone on the simulated bus: `servo id`, `servo delay`, `scan`, `battery`."""
import json

import pytest

import bus_rig
import calib_store
import machine
import rx28
from robot_config import RobotConfig
from tools.sim.servos import collide, status_packet


pytestmark = pytest.mark.usefixtures("bus_clock")


def Rig(tmp_path, bench=None):  # noqa: N802 - a rig that has not stood up: setup comes first
    return bus_rig.Rig(tmp_path, bench=bench, stand=False)


def test_two_servos_sharing_an_id_garble_their_replies():
    one = status_packet(1, 0)
    assert collide([one]) == one and collide([]) == b""
    both = collide([one, one])
    assert both != one  # identical replies, a few bits apart: not one clean packet
    assert rx28.parse_status(both, len(both), 1, None)[0] not in (rx28.OK, rx28.SERVO_ERROR)
    # the wired AND never drops below either reply: a 0 bit of either is a 0 on the line
    assert collide([one, one], skew=0) == one


def test_servo_id_sets_the_one_servo_on_the_bus(tmp_path):
    rig = Rig(tmp_path, bench={"new": 1})
    assert rig.say("servo id 5") == ("ok servo id: one servo, ID 1 (model 28) at 57600 baud: "
                                     "now ID 5 (kept in the servo)")
    assert rig.ids() == {"new": 5}
    writes = [e[2] for e in machine.EVENTS if e[0] == "uart_write" and e[2][4] == rx28.WRITE]
    assert writes == [bytes([0xFF, 0xFF, 1, 4, 3, 3, 5, 0xEF])]  # WRITE register 3 = 5, to ID 1 only
    assert rig.say("servo id 5").endswith("ID 5 (model 28) at 57600 baud: already ID 5")


def test_servo_id_refuses_two_servos_sharing_id_1_and_changes_nothing(tmp_path):
    rig = Rig(tmp_path, bench={"a": 1, "b": 1})
    reply = rig.say("servo id 5")
    assert reply == ("err servo id: the replies to ID 1 collide at 57600 baud: more than one servo "
                     "answers to it: connect only the servo to set (nothing changed)")
    assert rig.ids() == {"a": 1, "b": 1}
    assert not [e for e in machine.EVENTS if e[0] == "uart_write" and e[2][4] == rx28.WRITE]


def test_servo_id_refuses_two_servos_or_none(tmp_path):
    rig = Rig(tmp_path, bench={"a": 1, "b": 7})
    assert rig.say("servo id 5") == ("err servo id: 2 servos answer at 57600 baud (IDs 1 7): connect only "
                                     "the servo to set (nothing changed)")
    assert rig.ids() == {"a": 1, "b": 7}
    rig = Rig(tmp_path, bench={})
    assert rig.say("servo id 5") == ("err servo id: no servo answers at 57600 baud (IDs 0-253): "
                                     "check its power and cable")


def test_servo_id_bad_input_and_torque_on_change_nothing(tmp_path):
    rig = Rig(tmp_path, bench={"new": 1})
    assert rig.say("servo id 254") == "err servo id must be 0..253"
    assert rig.say("servo id x") == "err 'x' is not a number"
    assert rig.say("servo id 2.5") == "err '2.5' must be a whole number"
    assert rig.say("servo name 2") == "err setting must be id|delay"
    assert rig.say("servo id") == "err servo takes 2 arguments"
    rig.ctl.torque = True
    assert rig.say("servo id 5").startswith("err servo id: torque is on: send 'torque off' first")
    assert rig.ids() == {"new": 1}


def test_setup_commands_are_refused_while_moving(tmp_path):
    rig = Rig(tmp_path)
    rig.say("torque on")
    rig.run(2.7)
    assert rig.say("walk 2.5 0 0") .startswith("ok walk")
    rig.run(0.2)
    for line in ("servo id 5", "servo delay 100", "scan", "battery 3s"):
        assert rig.say(line) == "err busy: walk; send 'stop' first", line
    assert {s.t[5] for s in rig.servos.servos.values()} == {250}
    assert rig.cfg.battery_dv == 140 and not rig.path.exists()


def test_servo_delay_sets_every_servo_and_the_bus_timing_follows(tmp_path):
    rig = Rig(tmp_path)
    before = rig.ctl.out.read_us
    reply = rig.say("servo delay 20")
    assert reply.startswith("ok servo delay 20 us on 12 servos (was 500); health read ")
    assert reply.endswith("; saved")
    assert {s.t[5] for s in rig.servos.servos.values()} == {10}
    assert rig.bus.return_delay_us == 20 and rig.cfg.servo_delay_us == 20
    assert rig.ctl.out.read_us == before - 480
    assert json.loads(rig.path.read_text())["calib"]["servo_delay_us"] == 20
    assert rig.say("servo delay 21") == "err servo delay must be 0..508 us in steps of 2"
    assert rig.say("servo delay 510") == "err value must be 0..508"
    assert {s.t[5] for s in rig.servos.servos.values()} == {10}


def test_servo_delay_rolls_back_when_a_servo_is_missing(tmp_path):
    rig = Rig(tmp_path)
    rig.servos.servos[9].silent = True
    assert rig.say("servo delay 20") == "err servo delay: servo 9 did not answer: every servo kept 500 us"
    assert {s.t[5] for s in rig.servos.servos.values()} == {250}
    assert rig.bus.return_delay_us == 500 and not rig.path.exists()


def test_scan_shows_model_voltage_limits_and_delay(tmp_path):
    rig = Rig(tmp_path)
    rig.servos.servos[4].t[42] = 139
    rig.servos.servos[4].set_u16(8, 900)
    del rig.servos.servos[9]
    reply = rig.say("scan")
    assert reply.startswith("ok scan at 57600 baud (id model volts angle-limits delay): "
                            "1 28 14.8V 0-1023 500us, 2 28 14.8V 0-1023 500us, 3 ")
    assert "4 28 13.9V 0-900 500us" in reply and reply.endswith("; missing 9")
    rig.servos.add("twin", 3)
    assert rig.say("scan").endswith("; garbled 3 (servos sharing an ID?); missing 9")


def test_battery_sets_the_cut_off_and_warning_and_keeps_it(tmp_path):
    rig = Rig(tmp_path)
    assert rig.mon.min_dv == 140 and rig.mon.warn_dv == 148  # the 4S default: 3.5 / 3.7 V a cell
    assert rig.say("battery 3s") == "ok battery cut-off 10.5 V (3S at 3.5 V a cell), warning below 11.1 V; saved"
    assert (rig.mon.min_dv, rig.mon.warn_dv) == (105, 111)
    assert rig.say("battery 12.6") == "ok battery cut-off 12.6 V (set), warning below 13.3 V; saved"
    cfg = RobotConfig()
    assert calib_store.load(cfg, str(rig.path))[0] == "saved" and cfg.battery_dv == 126
    for bad, why in (("battery 8", "cut-off must be 3s|4s or 9..18 V"), ("battery 5s", "cut-off must be 3s|4s or 9..18 V"),
                     ("battery nan", "cut-off must be 3s|4s or 9..18 V")):
        assert rig.say(bad) == "err " + why
    assert rig.mon.min_dv == 126 and rig.say("battery 4s").startswith("ok battery cut-off 14.0 V (4S")


def test_status_shows_the_pack_voltage_and_the_cut_off(tmp_path):
    rig = Rig(tmp_path)
    assert " battery_v=? cutoff_v=14.0" in rig.say("status")
    rig.say("torque on")
    rig.run(1)
    assert " battery_v=14.8 cutoff_v=14.0" in rig.say("status")
    rig.servos.servos[6].t[42] = 145
    rig.run(1)
    assert " battery_v=14.5 cutoff_v=14.0" in rig.say("status")


def test_the_warning_comes_once_before_the_cut_off(tmp_path):
    rig = Rig(tmp_path)
    rig.say("torque on")
    rig.run(2.7)
    for s in rig.servos.servos.values():
        s.t[42] = 146
    rig.lines.clear()
    rig.run(1)
    warn = "! warning: battery 14.6 V, below 14.8 V: the robot stops at 14.0 V; charge soon"
    assert rig.lines == [warn]
    rig.run(1)
    assert rig.lines == [warn] and rig.ctl.health_fault is None  # once, and no stop yet
    for s in rig.servos.servos.values():
        s.t[42] = 138
    rig.run(1)
    assert rig.ctl.health_fault[1] == "battery low 13.8 V (min 14.0)"


@pytest.mark.parametrize("field,value", [("battery_dv", 200), ("battery_dv", 14.0), ("servo_delay_us", 3),
                                         ("servo_delay_us", -2)])
def test_bad_settings_in_calib_json_are_rejected_and_the_defaults_used(tmp_path, field, value):
    cfg = RobotConfig()
    path = str(tmp_path / "calib.json")
    calib = calib_store.calibration(cfg)
    calib[field] = value
    with open(path, "w") as f:
        f.write(calib_store._file_text(calib))
    status, message = calib_store.load(cfg, path)
    assert status == ("corrupt" if isinstance(value, float) else "out of range")
    assert field in message
    assert (cfg.battery_dv, cfg.servo_delay_us) == (140, 500)


def test_the_setup_module_is_loaded_on_demand(tmp_path):
    import sys
    rig = Rig(tmp_path)
    for line in ("scan", "battery 4s", "servo delay 500"):
        assert rig.say(line).startswith("ok")
        assert "servo_setup" not in sys.modules and "calib_store" not in sys.modules, line
