"""A tick can never wedge: exceptions and MemoryError injected at every stage, then `stand`."""
import pytest

from test_controller import FakeBus, Robot, feet_home

EXCEPTIONS = (RuntimeError, MemoryError)


class Switch:
    """A stand-in that raises `exc` while armed and calls through to `real` otherwise."""

    def __init__(self, exc, real=None, only=None):
        self.exc, self.real, self.only, self.armed, self.raised = exc, real, only, True, 0

    def __call__(self, *a):
        if self.armed and (self.only is None or self.only(*a)):
            self.raised += 1
            raise self.exc()
        return self.real(*a) if self.real is not None else None


class Monitor:
    """A health monitor that is always fine (the tick reads it once per tick)."""
    warn_due = -1  # no battery warning due (phone.poll asks)

    def battery_text(self):
        return ""

    def poll_one(self):
        return 1

    def fault(self):
        return None


def _inject(r, bus, stage, exc):
    """Arm a failure at one stage of the tick (or around it) -> the Switch."""
    ctl = r.ctl
    if stage == "ik":
        sw = Switch(exc, ctl.kin.solve)
        ctl.kin.solve = sw
    elif stage == "frame":
        sw = Switch(exc, ctl.out.pos_frame.fill)  # goal positions (built every tick until one is sealed)
        ctl.out.pos_frame.fill = sw
    elif stage == "bus write":
        sw = Switch(exc)
        bus.on_send = sw
    elif stage == "health read":
        ctl.health = Monitor()
        sw = Switch(exc, ctl.health.poll_one)
        ctl.health.poll_one = sw
    elif stage == "hold":  # the step fails and so does the hold that follows it
        sw = Switch(exc)
        bus.on_send = sw
        ctl.traj.stop = Switch(exc, ctl.traj.stop)
        sw.also = ctl.traj.stop
    elif stage == "fault report":  # the tick fails and its notice cannot be sent either
        sw = Switch(exc)
        bus.on_send = sw
        sw.also = Switch(exc, ctl.send_line, only=lambda t: t.startswith("! fault"))
        ctl.send_line = sw.also
    else:  # "send_line": every line to the phone fails, replies and notices
        sw = Switch(exc, r.phone.send_line)
        r.phone.send_line = ctl.send_line = sw
    return sw


STAGES = ("ik", "frame", "bus write", "health read", "hold", "fault report", "send_line")


@pytest.mark.parametrize("exc", EXCEPTIONS, ids=lambda e: e.__name__)
@pytest.mark.parametrize("stage", STAGES)
def test_tick_survives_a_failing_stage_and_stand_resumes_frames(stage, exc):
    bus = FakeBus()
    r = Robot(bus=bus)
    r.reply("walk 2.5 0 0 3 30")
    r.tick(12)
    sw = _inject(r, bus, stage, exc)
    ticks, sent = r.ctl.ticks, len(bus.frames)
    if stage == "send_line":
        r.feed(b"status\r\nstand\r\n")  # the replies are lost, the loop is not
    r.tick(20)  # tick() and poll() never raise
    assert r.ctl.ticks == ticks + 20 and not r.ctl._in_tick
    assert sw.raised
    sw.armed = False
    if hasattr(sw, "also"):
        sw.also.armed = False
    r.tick(2)
    faults = [t for t in r.notices() if t.startswith("! fault")]
    notice = "! fault: tick failed: %s (holding; send stand)" % exc.__name__
    if stage == "send_line":  # replies lost; a notice due inside the tick fails that tick
        assert r.phone.errors == 2 and len(bus.frames) >= sent + 20  # the ticks went on
        assert faults == ([notice] if r.ctl.errors else []), faults
    else:
        # counted every time it failed: the IK no longer runs once the feet are held; a failed
        # hold counts twice (the step, then the hold)
        assert r.ctl.mode == "hold" and r.ctl.errors == {"ik": 1, "hold": 40}.get(stage, 20)
        assert faults == [notice], faults
        assert r.reply("walk 1 0 0") == "err holding after a stop or fault: send 'stand' first"
    n = len(bus.frames)
    assert r.send("stand")[0].startswith("ok")
    assert r.settle(30) and r.ctl.mode == "idle" and feet_home(r.ctl)
    if stage != "send_line":  # held mid-step: frames resumed, moving (send_line: already home)
        assert len(bus.frames) > n + 5 and len(set(bus.frames[n:])) > 2
    assert r.reply("walk 2.5 0 0 3 30 1").startswith("ok walk")
    assert r.settle(30) and r.notices()[-1].startswith("! walk done: 1 cycle")


def test_hold_and_latch_allocate_nothing_on_micropython():
    """The path a failed tick takes (exception class, hold, latch) allocates no heap on the VM."""
    from tools import mpvm
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    res = mpvm.run_json(
        "import gc, json, sys\n"
        "sys.path.append('/scn')\n"
        "import scenario\n"
        "ctl, phone, clock, uart, replies = scenario.make()\n"
        "scenario.advance(ctl, phone, clock, 2.7)\n"
        "phone.command('walk', (2.5, 0.0, 0.0))\n"
        "scenario.advance(ctl, phone, clock, 0.5)\n"
        "e = MemoryError()\n"
        "gc.collect(); gc.disable()\n"
        "a = gc.mem_alloc()\n"
        "ctl._hold(type(e))\n"
        "d = gc.mem_alloc() - a\n"
        "gc.enable()\n"
        "n = len(replies)\n"
        "phone.poll(clock.ms)\n"
        "print(json.dumps({'alloc': d, 'mode': ctl.mode, 'notice': replies[n:]}))\n",
        files={"/scn/scenario.py": open(mpvm.os.path.join(mpvm.ROOT, "tools", "scenario.py")).read()})
    assert res["alloc"] == 0
    assert res["mode"] == "hold"
    assert res["notice"] == ["! fault: tick failed: MemoryError (holding; send stand)"]


def test_status_reports_the_heap_once_main_has_collected():
    r = Robot()
    assert "heap_free" not in r.reply("status")  # no collection seen yet (CPython, tests)
    r.phone.heap_seen(50000, 30000)
    r.phone.heap_seen(52000, 41000)
    assert r.reply("status").endswith(" rate=25 heap_free=52000 heap_low=30000")
