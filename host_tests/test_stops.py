"""Every stop puts the feet down within 0.6 s, the heading hold on or off; walk-end notices and the hold's start."""
import pytest

from test_controller import Robot, feet_home, frame_positions
from tools import scenario

STOP_S = 0.6


def held_robot(hold=True):
    """A standing robot; hold: with a drifting gyro (1 deg/s once it walks) and its bias measured."""
    r = Robot()
    if hold:
        r.chip = scenario.attach_imu(r.ctl)
        r.seconds(0.8)  # the bias at rest
        assert r.ctl.steer.holding()
    return r


def last_goal_change_ms(r, since_frame):
    """Time (ms after frame since_frame, the last one before a stop) of the last change of the servo goals."""
    frames = r.bus.frames
    last = since_frame
    for i in range(since_frame + 1, len(frames)):
        if frame_positions(frames[i]) != frame_positions(frames[i - 1]):
            last = i
    return (last - since_frame) * r.period_ms


def _walk_then_stop(r, speed, how, gait):
    if gait != "dualpod":
        assert r.reply("gait " + gait) == "ok gait " + gait
    r.feed(b"walk 2.5 0 4 3 %d\r\n" % speed)
    if getattr(r, "chip", None) is not None:
        r.chip.rate = 131
    r.seconds(2.3)
    if how == "deadman":
        r.reply("timeout 0.1")  # the deadman fires at the next poll
        r.feed(b"F")
        r.tick(1)
        assert not r.ctl.gait.stopping
        r.run_until(lambda: r.ctl.gait.stopping, 2)
        assert any(t.startswith("! deadman") for t in r.notices())
    elif how == "S":
        r.feed(b"F")
        r.tick(2)
        r.feed(b"S")
    else:
        assert r.reply("stop") == "ok stopping: finishing the step, feet down"


@pytest.mark.parametrize("gait", ["dualpod", "crawl", "trot"])
@pytest.mark.parametrize("how", ["stop", "S", "deadman"])
@pytest.mark.parametrize("speed", [10, 30, 60])
@pytest.mark.parametrize("hold", [False, True])
def test_every_stop_puts_the_feet_down_within_0_6_s(gait, how, speed, hold):
    r = held_robot(hold)
    _walk_then_stop(r, speed, how, gait)
    n0 = len(r.bus.frames) - 1
    r.seconds(4)
    assert last_goal_change_ms(r, n0) <= STOP_S * 1000
    assert r.ctl.mode == "idle" and feet_home(r.ctl)
    assert len([t for t in r.notices() if t.startswith("! walk done")]) == 1, r.notices()


@pytest.mark.parametrize("hold", [False, True])
def test_the_deadman_after_a_held_key_stream_stops_the_goals_within_0_6_s(hold):
    # issue 25.1: F every 70 ms for 3 s, then silence (the app killed)
    r = held_robot(hold)
    t = 0
    for _ in range(43):
        r.feed(b"F")
        if hold:
            r.chip.rate = 131
        while t < 70:
            r.tick(1)
            t += r.period_ms
        t -= 70
    assert r.run_until(lambda: r.ctl.gait.stopping, 2)
    n0 = len(r.bus.frames) - 1
    r.seconds(5)
    assert last_goal_change_ms(r, n0) <= STOP_S * 1000
    assert r.ctl.mode == "idle" and "mode=idle" in r.reply("status")


def test_a_key_walk_released_with_S_reports_its_cycles_with_the_hold_on():
    # issue 25.2: `! walk done: 0 cycles` with the IMU on, and status disagreeing with it
    counts = []
    for hold in (False, True):
        r = held_robot(hold)
        for _ in range(60):  # 4.2 s of F
            r.feed(b"F")
            if hold:
                r.chip.rate = 131
            r.tick(2)
        for _ in range(3):  # the app repeats the release too
            r.feed(b"S")
            r.tick(2)
        r.seconds(3)
        done = [t for t in r.notices() if t.startswith("! walk done")]
        assert len(done) == 1, r.notices()
        n = int(done[0].split()[3])
        assert n > 0 and " cycles=%d " % n in r.reply("status")
        counts.append(n)
    assert counts[0] == counts[1]


def test_a_normal_end_of_a_held_walk_still_trims_its_heading():
    r = held_robot()
    r.reply("walk 2.5 0 0 3 30 2")
    r.chip.rate = 131
    r.seconds(3.5)
    r.chip.rate = 0
    r.seconds(3)
    assert r.notices() == ["! walk done: 2 cycles"]
    assert r.ctl.steer.trims > 0  # it turned in place back onto its heading
    assert " cycles=2 " in r.reply("status")


def _fresh_held_robot():
    """Torque on with a drifting gyro attached before the stand-up: the bias is not measured yet."""
    r = Robot(stand=False)
    r.chip = scenario.attach_imu(r.ctl)
    assert r.phone.command("torque", ("on",)).startswith("ok")
    r.run_until(lambda: r.ctl.mode == "idle", 5)
    return r


@pytest.mark.parametrize("early", [b"walk 2.5 0 0 3 30 2\r\n", b"F"])
def test_a_walk_sent_before_the_hold_is_ready_waits_for_it(early):
    # issue 25.3: a walk right after `! standing` walked with the hold silently off
    r = _fresh_held_robot()
    assert "hold=starting" in r.reply("status") and "calibrated=no" in r.reply("imu")
    r.feed(early)
    r.tick(2)  # a key letter acts 50 ms late (it could start a typed word)
    assert r.ctl.mode == "idle" and r.ctl.pending_walk is not None
    assert r.notices()[-1] == "! walk waits for the heading hold (the IMU measures its bias at rest)"
    r.run_until(lambda: r.ctl.mode == "walk", 2)
    assert r.notices()[-1] == "! heading hold on"
    assert r.ctl.steer.active and "hold=on" in r.reply("status")


def test_a_walk_waits_for_the_hold_at_most_2_s():
    r = _fresh_held_robot()
    r.ctl.steer.hd.calibrated = False
    r.ctl.steer.hd.update = lambda still: 0  # a bias that never settles
    r.reply("walk 2.5 0 0 3 30 1")
    r.seconds(1.9)
    assert r.ctl.mode == "idle"
    r.seconds(0.2)
    assert r.ctl.mode == "walk" and not r.ctl.steer.active
    assert r.notices()[-1] == ("! warning: heading hold not ready (bias not measured yet): this walk "
                               "is open loop")


def test_stop_cancels_a_walk_waiting_for_the_hold():
    r = _fresh_held_robot()
    r.reply("walk 2.5 0 0")
    assert r.reply("stop") == "ok already stopped"
    r.seconds(2)
    assert r.ctl.mode == "idle" and r.ctl.motion is None


def _twin_stop_s(script, imu):
    """The MuJoCo twin with its MPU-6050 (or none) runs script -> (seconds from the deadman
    notice to the last change of the servo goals, the notices after it)."""
    from tools.sim.runner import Simulation, parse_script
    sim = Simulation(parse_script(script), physics="mujoco", imu="mpu6050" if imu else "none", seed=1)
    sim.run()
    t0 = next(t for t, text in sim.notices if text.startswith("! deadman"))
    last = t0
    for a, b in zip(sim.samples, sim.samples[1:]):
        if b["units"] != a["units"]:
            last = b["t"]
    return last - t0, [text for t, text in sim.notices if t >= t0]


@pytest.mark.parametrize("speed_key,imu", [("1", True), ("5", True), ("q", True), ("5", False)])
def test_in_the_twin_the_deadman_after_a_key_stream_stops_the_goals_within_0_6_s(speed_key, imu):
    # issue 25.1's repro as the phone sends it: F every 70 ms for 3 s, then silence (the app
    # killed), at key speed 10.5, 32.5 and 60 cm/s; with the hold on the goals kept changing
    # 0.8-3.7 s after the deadman (its walk-end trims)
    script = "@wait 1\n@key %s\n" % speed_key + "@key F\n@wait 0.07\n" * 43 + "@wait 4\n"
    dt, notices = _twin_stop_s(script, imu)
    assert dt <= STOP_S, (dt, notices)
    assert len(notices) == 2 and notices[1].startswith("! walk done: "), notices
    assert notices[1] != "! walk done: 0 cycles"
