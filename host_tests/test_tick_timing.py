"""Tick accounting on a model of the stm32 soft timer: late ticks and queued catch-up bursts."""
import controller
import phone
from robot_config import RobotConfig
from test_controller import FakeBus


class Clock:
    """The board's clock in microseconds (ticks_ms is derived from it, as on the board)."""

    def __init__(self):
        self.us = 1000000

    def ms(self):
        return self.us // 1000

    def now_us(self):
        return self.us


class SoftTimer:
    """stm32's soft machine.Timer: an expiry every period; a callback is scheduled per expiry,
    at most `depth` wait (more are dropped) and they run back to back once the running one
    returns. `block_us`: the main loop is inside a C call (a flash erase, the collector) at the
    next expiry, so its callback starts that much later."""

    GAP_US = 30  # from the end of one scheduled callback to the start of the next

    def __init__(self, clock, period_ms, callback, depth=8):
        self.clock, self.period, self.cb, self.depth = clock, period_ms * 1000, callback, depth
        self.next = clock.us + self.period
        self.queue = 0
        self.block_us = 0

    def _expire(self):
        while self.next <= self.clock.us:
            self.queue = min(self.queue + 1, self.depth)
            self.next += self.period

    def run(self, seconds, loop=None):
        end = self.clock.us + int(seconds * 1e6)
        while self.clock.us < end:
            self._expire()
            if self.queue:
                self.queue -= 1
                self.clock.us += self.block_us
                self.block_us = 0
                self.cb()
                self.clock.us += self.GAP_US
                continue
            if loop is not None:
                loop(self.clock.ms())
            self.clock.us = max(self.clock.us, min(self.next, end))


class Rig:
    """A controller and phone ticked by the soft timer; the bus write can be made to take time."""

    def __init__(self, hz=25, depth=8):
        self.clock = Clock()
        self.bus = FakeBus()
        self.bus.on_send = self._on_send
        self.write_us = 0   # every bus write takes this long
        self.stall_us = 0   # the next bus write takes this long (once)
        self.sent_at = []   # clock time of every frame
        cfg = RobotConfig()
        cfg.tick_hz = hz
        self.out = []
        self.ctl = controller.Controller(cfg, self.bus, self.out.append, self.clock.ms, self.clock.now_us)
        self.phone = phone.Phone(self.ctl, self.out.append)
        self.timer = SoftTimer(self.clock, 1000 // hz, self.ctl.tick, depth)
        self.phone.command("torque", ("on",))
        self.run(3.0)
        self.phone.feed(b"timeout 0\r\nwalk 2.5 0 0 3 30\r\n", self.clock.ms())
        self.run(1.0)
        assert self.ctl.mode == "walk" and self.ctl.overruns == 0

    def _on_send(self):
        self.sent_at.append(self.clock.us)
        self.clock.us += self.write_us + self.stall_us
        self.stall_us = 0

    def run(self, seconds):
        self.timer.run(seconds, self.phone.poll)


def test_a_late_tick_counts_once_and_the_next_is_on_time():
    r = Rig()
    overruns, ticks = r.ctl.overruns, r.ctl.ticks
    r.timer.block_us = 30000  # the main loop blocks 30 ms: the next tick starts 30 ms late
    r.run(0.04)
    assert r.ctl.overruns == overruns + 1 and r.ctl.ticks == ticks + 1
    r.run(1.0)  # back on the timer's periods: nothing more
    assert r.ctl.overruns == overruns + 1 and r.ctl.ticks == ticks + 26


def test_a_long_tick_and_its_queued_burst_count_every_period_and_play_one_tick():
    r = Rig()
    overruns, ticks, frames = r.ctl.overruns, r.ctl.ticks, len(r.bus.frames)
    r.stall_us = 141000  # one bus write blocks 141 ms: 3 expiries queue behind it
    r.run(0.15)
    # the long tick, then its queued periods: the first plays (late), the others are skipped
    assert r.ctl.ticks == ticks + 2 and len(r.bus.frames) == frames + 2
    # counted: the long tick (past its period), two periods without a tick, the late tick
    assert r.ctl.overruns == overruns + 4
    gaps = [b - a for a, b in zip(r.sent_at, r.sent_at[1:])]
    assert min(gaps[-3:]) > 15000  # no two frames back to back: the motion never jumps
    r.run(1.0)
    assert r.ctl.overruns == overruns + 4 and r.ctl.mode == "walk"


def test_a_stall_past_the_queue_depth_counts_the_dropped_periods():
    r = Rig(hz=100, depth=4)
    overruns, ticks = r.ctl.overruns, r.ctl.ticks
    r.stall_us = 200000  # 20 periods at 100 Hz: 4 callbacks wait, 16 expiries are dropped
    r.run(0.205)
    assert r.ctl.ticks == ticks + 2  # the long tick, one late tick; 3 queued ones skipped
    # the long tick, and the 19 periods before the one the late tick plays (at its slot)
    assert r.ctl.overruns == overruns + 20


def test_worst_tick_us_is_the_whole_tick_bus_write_included():
    r = Rig()
    assert r.ctl.worst_tick_us == 0  # the model's ticks take no time but their bus writes
    r.write_us = 7600  # a 44-byte frame at 57600 baud
    r.run(0.5)
    assert r.ctl.worst_tick_us == 7600 and r.ctl.overruns == 0
    assert "worst_tick_us=7600 " in [t for t in r.phone.command("status", ()).split("\n")][0]


def test_a_tick_that_runs_past_its_period_is_an_overrun():
    r = Rig(hz=100)
    overruns = r.ctl.overruns
    r.write_us = 10500  # every tick takes longer than the 10 ms period
    r.run(0.1)
    assert r.ctl.overruns - overruns >= 9
    assert r.ctl.worst_tick_us == 10500
