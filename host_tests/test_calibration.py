"""Calibration from the phone (teach, capture, jog/set, dir, limit, save, revert, factory) and servo health."""
import os

import pytest

import calib_store
import rx28
from bus_rig import Rig
from robot_config import RobotConfig


def test_teach_then_capture_takes_the_held_pose_as_the_new_centres(tmp_path):
    rig = Rig(tmp_path, zero_error=5, seed=3)
    true = rig.servos.true_centres()
    assert true != rig.cfg.centres
    assert rig.say("teach").startswith("ok torque off")
    assert all(s.t[24] == 0 for s in rig.servos.servos.values())  # torque off on the bus
    rig.run(0.5)
    frames = rig.servos.sync_writes
    rig.run(0.5)
    assert rig.servos.sync_writes == frames  # no goal positions while the legs are held
    rig.servos.hold_pose = dict(zip(rig.servos.ids, true))
    old_min = list(rig.cfg.limits_min)
    reply = rig.say("capture")
    assert reply.startswith("ok captured"), reply
    assert rig.cfg.centres == true
    assert [lo - o for lo, o in zip(rig.cfg.limits_min, old_min)] == [t - c for t, c in zip(true, RobotConfig().centres)]
    rig.servos.hold_pose = None
    rig.run(3.0)
    assert rig.ctl.mode == "idle" and rig.ctl.torque
    assert rig.say("walk 2.5 0 0 3 30 1").startswith("ok walk")


def test_capture_refuses_a_wrong_pose_or_a_silent_servo_and_changes_nothing(tmp_path):
    rig = Rig(tmp_path)
    before = calib_store.calibration(rig.cfg)
    rig.say("teach")
    pose = dict(zip(rig.servos.ids, rig.cfg.centres))
    pose[7] += 200
    rig.servos.hold_pose = pose
    reply = rig.say("capture")
    assert reply.startswith("err capture: servo 7 reads") and "nothing changed" in reply
    assert calib_store.calibration(rig.cfg) == before
    pose[7] -= 200
    del rig.servos.servos[4]
    reply = rig.say("capture")
    assert reply.startswith("err capture: servo 4 did not answer (timeout)")
    assert calib_store.calibration(rig.cfg) == before


def test_jog_and_set_move_one_servo_within_its_limits(tmp_path):
    rig = Rig(tmp_path, with_health=False)
    centre = rig.cfg.centres[rig.cfg.servo_index(5)]
    units_before = rig.ctl.units[rig.cfg.servo_index(5)]
    assert rig.say("jog 5 10").startswith("ok servo 5 at %d" % (units_before + 10))
    rig.run(0.2)
    assert rig.servo(5).goal == units_before + 10
    assert rig.say("set 5 2000").startswith("err value must be")
    assert rig.say("set 5 5").startswith("err servo 5: 5 is outside its limits")
    assert rig.say("walk 2 0 0").startswith("err servos moved by hand")
    # the jogged pose is taken as the calibration pose by capture
    assert rig.say("capture").startswith("ok captured")
    assert rig.cfg.centres[rig.cfg.servo_index(5)] != centre
    rig.run(3.0)
    assert rig.say("stand").startswith("ok")


def test_dir_and_limit_are_validated_and_refused_when_the_stance_breaks(tmp_path):
    rig = Rig(tmp_path, with_health=False)
    n = rig.cfg.servo_index(2)
    assert rig.say("limit 2 500 400") == "err limit: min must be below max"
    assert rig.say("limit 2 380 390") == "err servo 2: centre 393 outside its limits 380..390"
    reply = rig.say("limit 2 390 400")  # the default stance needs 404
    assert reply.startswith("err refused: the default stance would be unreachable for leg 0"), reply
    assert rig.cfg.limits_min[n] != 390
    assert rig.say("limit 2 100 700").startswith("ok servo 2")
    assert (rig.cfg.limits_min[n], rig.cfg.limits_max[n]) == (100, 700)
    stance = rig.ctl.units[n]
    assert rig.say("dir 2 1").startswith("ok servo 2 directions 1")
    # the femur now turns the other way: the same stance mirrors around the centre
    assert rig.ctl.units[n] == 2 * rig.cfg.centres[n] - stance


def test_save_revert_factory_round_trip(tmp_path):
    rig = Rig(tmp_path, with_health=False)
    assert rig.say("limit 2 100 700").startswith("ok")
    assert rig.say("save").startswith("ok saved to")
    assert os.path.exists(tmp_path / "calib.json")
    assert rig.say("factory").startswith("ok built-in")
    assert rig.cfg.limits_min[rig.cfg.servo_index(2)] != 100
    assert rig.say("revert") == "ok reloaded the saved calibration"
    assert rig.cfg.limits_min[rig.cfg.servo_index(2)] == 100
    cfg = RobotConfig()
    assert calib_store.load(cfg, str(tmp_path / "calib.json"))[0] == "saved"
    assert cfg.limits_min == rig.cfg.limits_min
    (tmp_path / "calib.json").write_text("{garbage")
    assert rig.say("revert").startswith("err revert:")


def test_scan_and_health_report_every_servo(tmp_path):
    rig = Rig(tmp_path)
    assert rig.say("scan") == "ok scan at 57600 baud (id model volts angle-limits delay): " + ", ".join(
        "%d 28 14.8V 0-1023 500us" % sid for sid in range(1, 13))
    del rig.servos.servos[9]
    assert rig.say("scan").endswith("missing 9")
    reply = rig.say("health")
    assert reply.startswith("ok id 3: 14.8 V 35 C")


@pytest.mark.parametrize("fault,expect", [
    (lambda s: s.t.__setitem__(43, 75), "overheating 75 C"),
    (lambda s: setattr(s, "forced_error", rx28.ERR_OVERLOAD), "overload"),
    (lambda s: setattr(s, "forced_error", rx28.ERR_VOLTAGE), "input voltage error"),
    (lambda s: s.t.__setitem__(42, 105), "battery low 10.5 V"),
])
def test_a_servo_fault_stops_the_robot_and_refuses_motion_until_cleared(tmp_path, fault, expect):
    rig = Rig(tmp_path)
    assert rig.say("walk 2.5 0 0").startswith("ok walk")
    rig.run(0.3)
    fault(rig.servo(7))
    rig.lines.clear()
    rig.run(1.0)
    notes = [l for l in rig.lines if l.startswith("! fault: servo 7 ")]
    assert len(notes) == 1 and expect in notes[0], rig.lines
    rig.run(2.0)
    assert rig.ctl.mode == "idle"  # stopped gracefully: phase finished, feet down
    assert [list(p) for p in rig.ctl.traj.pos] == [list(p) for p in rig.cfg.default_feet]
    reply = rig.say("walk 2.5 0 0")
    assert reply.startswith("err servo 7 ") and "motion refused until it clears" in reply
    # the cause goes away
    s = rig.servo(7)
    s.t[43], s.t[42], s.forced_error = 40, 148, 0
    rig.lines.clear()
    rig.run(1.0)
    assert "! servo 7 fault cleared" in rig.lines
    if expect in ("overheating 75 C", "overload"):
        assert s.u16(34) == 1023  # the shutdown's zeroed torque limit was restored
    assert rig.say("walk 2.5 0 0 3 30 1").startswith("ok walk")


def test_an_overheating_servo_is_in_status_and_the_refusal_gives_the_live_temperature(tmp_path):
    rig = Rig(tmp_path)
    s = rig.servo(7)
    s.t[43] = 75
    rig.run(1.0)
    assert "! fault: servo 7 overheating 75 C, clears at 65 C or cooler; stopping, motion refused until it clears" in rig.lines
    status = rig.say("status")
    assert " faults=1 " in status and status.endswith(" rate=25 battery_v=14.8 cutoff_v=14.0 | fault: servo 7 overheating 75 C, clears at 65 C or cooler")
    s.t[43] = 68  # cooler, but not through the 5 C hysteresis yet
    rig.run(1.0)
    assert rig.say("walk 2.5 0 0") == ("err servo 7 overheating 68 C, clears at 65 C or cooler: motion refused"
                                       " until it clears")
    s.t[43] = 65
    rig.run(1.0)
    assert "! servo 7 fault cleared" in rig.lines
    assert "fault:" not in rig.say("status")


def test_teach_capture_save_end_to_end_in_the_simulator(tmp_path):
    """The runner: a miscalibrated robot is calibrated from the phone, the file survives a reboot."""
    from tools.sim.runner import Simulation, parse_script
    script = "teach\n@hold-calibration-pose\ncapture\n@release\n@wait 3\nsave\n"
    sim = Simulation(parse_script(script), zero_error=5, seed=4, flash_dir=str(tmp_path))
    m = sim.run()
    assert any(r.startswith("ok captured") for r in m["replies"]), m["replies"]
    assert "ok saved to calib.json" in m["replies"]
    true = sim.bus.true_centres()
    reboot = Simulation(parse_script("calib\n"), zero_error=5, seed=4, flash_dir=str(tmp_path))
    m2 = reboot.run()
    assert not any(n.startswith("! warning") and "IMU" not in n for n in m2["notices"])
    calib = next(r for r in m2["replies"] if r.startswith("ok id:centre"))
    ids = RobotConfig().servo_ids
    for sid, c in zip(ids, true):
        assert " %d:%d" % (sid, c) in calib


def test_scripted_servo_faults_in_the_simulator():
    from tools.sim.runner import Simulation, parse_script
    script = ("walk 2.5 0 0 3 30 0\n@wait 0.3\n@servo 7 voltage 10.2\n@wait 3\nwalk 2.5 0 0 3 30 1\n"
              "@servo 7 voltage 14.8\n@wait 1\nwalk 2.5 0 0 3 30 1\n@wait done\n")
    m = Simulation(parse_script(script)).run()
    assert ("! fault: servo 7 battery low 10.2 V (min 14.0), clears at 14.3 V; stopping, motion refused"
            " until it clears") in m["notices"]
    assert "err servo 7 battery low 10.2 V (min 14.0), clears at 14.3 V: motion refused until it clears" in m["replies"]
    assert "! servo 7 fault cleared" in m["notices"]
    assert m["replies"][-1].startswith("ok walk") and m["notices"][-1] == "! walk done: 1 cycle"


def test_rate_is_refused_when_the_bus_cannot_carry_it(tmp_path):
    rig = Rig(tmp_path)
    # 57600 baud: goal frame 7.6 ms + health read 3.6 ms, or goal+speed frame 11.8 ms, + 8 ms
    # compute fits 20 ms but not 10 ms
    assert rig.say("rate 100") == (
        "err rate 100 Hz needs 19842 us per tick at 57600 baud (compute 8036 + bus 11806: goal "
        "frame 7639 + health read 3626, or goal+speed frame 11806) but the period is 10000 us; "
        "send 'baud 1000000' first")
    assert rig.ctl.cfg.tick_hz == 25
    assert rig.say("rate 50") == "ok rate 50 Hz" and rig.ctl.out.read_every == 2
    rig.cfg.servo_baud = 1000000  # servos and board moved to 1 Mbps
    rig.ctl.out.retime()
    armed = []
    rig.ctl.on_rate = armed.append
    assert rig.say("rate 100") == "ok rate 100 Hz"
    assert armed == [100] and rig.ctl.traj.period == 0.01
    assert rig.say("walk 2.5 0 0").startswith("ok walk")
    assert rig.say("rate 25").startswith("err busy: walk")
