"""The runner reports what happened: script ends, @wait done, live counters, silent servos, the trot's body."""
import pytest

from tools.sim.runner import Simulation, parse_script

BURST = b"".join(b"walk 9 0 0 3 30 1 " + b"x" * 40 + b"\r\n" for _ in range(100))


def run(text, **kw):
    sim = Simulation(parse_script(text), **kw)
    return sim, sim.run()


def test_a_script_ends_when_its_last_motion_is_done():
    """No @wait: the run still lasts until the 4-cycle walk is done (it used to stop mid-walk)."""
    sim, m = run("walk 2.5 0 0 3 30 4\n")
    assert m["cycles"] == 4 and "! walk done: 4 cycles" in m["notices"]
    assert m["distance_m"] == pytest.approx(0.40, rel=0.01)
    assert m["warnings"] == [] and m["mode"] == "idle"


def test_seconds_cuts_a_walk_with_a_warning_that_says_what_was_moving():
    sim, m = run("walk 2.5 0 0 3 30 4\n", seconds=5)
    assert m["sim_seconds"] == pytest.approx(5.0, abs=0.01)
    assert not any(n.startswith("! walk done") for n in m["notices"])
    assert len(m["warnings"]) == 1
    w = m["warnings"][0]
    assert "--seconds 5 reached while the robot was still moving: mode walk" in w
    assert "'walk 2.5 0 0 3 30 4'" in w
    assert 0 < m["cycles"] < 4  # the cycles it did walk, from the firmware's own count


def test_wait_done_is_not_ended_by_late_errs_to_earlier_lines():
    """100 bad lines in one burst are still being answered when `@wait done` starts."""
    script = "@raw %s\nwalk 2.5 0 0 3 30 1\n@wait done\nstatus\n" % BURST.hex()
    sim, m = run(script)
    assert sum(r.startswith("err") for r in m["replies"]) == 100
    assert m["replies"][-2].startswith("ok walk")
    assert m["replies"][-1].startswith("ok mode=idle ")  # asked after the walk was done
    assert sim.reply_times[-1] > next(t for t, n in sim.notices if n.startswith("! walk done"))


def test_wait_done_returns_at_once_when_the_line_was_refused_or_nothing_moves():
    sim, m = run("walk 9 0 0\n@wait done\nstand\n@wait done\nstatus\n")
    assert m["replies"][0] == "err x must be -6..6 cm"
    assert m["warnings"] == [] and m["sim_seconds"] < 5


def test_wait_for_a_named_notice():
    sim, m = run("pose 0 0 0 10 0 0\n@wait ! pose reached\nstatus\n")
    reached = next(t for t, n in sim.notices if n == "! pose reached")
    assert m["replies"][-1].startswith("ok mode=idle ") and sim.reply_times[-1] > reached


def test_summary_counters_are_the_firmwares_live_ones():
    """Not the script's last `status`: that one was asked before the walk."""
    sim, m = run("status\nwalk 2.5 0 0 3 30 2\n@wait done\n")
    asked = int(sim.status["ticks"])
    assert m["ticks"] > asked + 2 * 25
    assert abs(m["ticks"] - m["frames_sent"]) <= 1 and m["overruns"] == 0
    assert m["bus_us"] == int(sim.status["bus_us"])
    assert not any(r.startswith("ok mode=") for r in m["replies"][2:])  # the runner asks nothing


def test_a_servo_falls_silent_and_answers_again():
    script = ("@wait 0.5\n@servo 7 silent\n@wait 1\nwalk 2.5 0 0 3 30 1\n@servo 7 answer\n@wait 1\n"
              "walk 2.5 0 0 3 30 1\n@wait done\n")
    sim, m = run(script)
    assert any(n.startswith("! fault: servo 7 not answering") for n in m["notices"])
    assert any(r.startswith("err servo 7 not answering") for r in m["replies"])
    assert "! servo 7 fault cleared" in m["notices"]
    assert m["replies"][-1].startswith("ok walk") and m["notices"][-1] == "! walk done: 1 cycle"


def test_bad_servo_directive_is_refused():
    for bad in ("@servo 7 sleepy", "@servo x silent", "@servo 7 voltage", "@servo 7 silent 1"):
        with pytest.raises(ValueError, match="@servo ID"):
            parse_script(bad)


@pytest.mark.parametrize("walk, heading, distance", [("walk 0 0 5 3 30 4", 80.0, 0.0),
                                                      ("walk 2.5 0 0 3 30 4", 0.0, 0.40)])
def test_kinematic_body_follows_the_trot(walk, heading, distance):
    """Stance pairs overlap at every touchdown: the body turns and walks as commanded."""
    sim, m = run("gait trot\n%s\n@wait done\n" % walk)
    assert m["cycles"] == 4
    assert m["heading_deg"] == pytest.approx(heading, abs=0.8)
    assert m["distance_m"] == pytest.approx(distance, abs=0.005)


def test_after_a_trot_the_body_stands_on_all_four_feet():
    """It used to freeze 1.4 cm too high with a foot drawn 5.8 cm up."""
    sim, m = run("gait trot\nwalk 2 0 4 3 30 3\n@wait done\n@wait 1\n")
    end = sim.samples[-1]
    stance = -sim.cfg.default_feet[0][2]
    assert end["pos_cm"][2] == pytest.approx(stance, abs=0.05)
    assert all(abs(f[2]) < 0.0005 for f in end["feet_m"])
    assert m["heading_deg"] == pytest.approx(48.0, abs=1.0)
