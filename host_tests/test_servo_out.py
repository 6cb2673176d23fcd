"""Servo output: goal-only frames, speeds only when they change, the health read spread over ticks."""
import pytest

import baud
import controller
import phone
import rx28
import servo_out
from robot_config import RobotConfig


class Bus:
    """Records the frame lengths of each tick."""

    def __init__(self):
        self.sent = []

    def send(self, buf, n):
        self.sent.append(n)
        return n

    def torque_all(self, on):
        pass


class Monitor:
    """Stands in for health.HealthMonitor: counts the reads, never a fault."""

    def __init__(self, bus):
        self.bus = bus
        self.reads = []  # (tick, frames sent before it)

    def poll_one(self):
        self.reads.append(len(self.bus.sent))

    def fault(self):
        return None


def robot(hz, baud, feed_forward):
    cfg = RobotConfig()
    cfg.servo_baud = baud
    bus = Bus()
    mon = Monitor(bus)
    now = [1000]
    ctl = controller.Controller(cfg, bus, lambda line: None, lambda: now[0], health=mon)
    ph = phone.Phone(ctl, lambda line: None)
    assert ph.command("rate", (hz,)) == "ok rate %d Hz" % hz
    assert ph.command("gait", ("trot",)) == "ok gait trot"
    ctl.gait.feed_forward = feed_forward
    ph.command("torque", ("on",))

    def tick(n):
        for _ in range(n):
            now[0] += 1000 // hz
            ctl.plan()
            ctl.tick()

    tick(int(3 * hz))  # stand up
    assert ctl.mode == "idle"
    return cfg, ctl, ph, bus, mon, tick


def per_tick(bus, mon):
    """[(frame bytes, read after it)] for every tick."""
    read = set(mon.reads)
    return [(n, k + 1 in read) for k, n in enumerate(bus.sent)]


@pytest.mark.parametrize("hz,baud", [(25, 57600), (50, 57600), (100, 1000000)])
def test_feed_forward_trot_reads_every_servo_twice_a_second_within_the_period(hz, baud):
    cfg, ctl, ph, bus, mon, tick = robot(hz, baud, True)
    start = len(bus.sent)
    ph.command("walk", (2.5, 0.0, 0.0, 3.0, 30.0))
    tick(5 * hz)
    ticks = per_tick(bus, mon)[start:]
    speed_ticks = [t for t in ticks if t[0] == 68]
    assert len(speed_ticks) > len(ticks) // 3  # feed-forward speeds change on most ticks
    # every tick fits the period: compute budget + frame + (health read if any)
    period = 1000000 // hz
    for n, read in ticks:
        bus_us = rx28.wire_us(n, baud) + (servo_out.health_us(baud) if read else 0)
        assert bus_us + servo_out.COMPUTE_BUDGET_US <= period, (n, read)
    # reads round-robin over 12 servos: at most read_every ticks apart, so each servo is read
    # at least every 12 * read_every ticks <= 0.5 s
    reads = [k for k, t in enumerate(ticks) if t[1]]
    gaps = [b - a for a, b in zip(reads, reads[1:])]
    assert max(gaps) <= ctl.out.read_every and 12 * ctl.out.read_every <= hz / 2
    if ctl.out.speed_and_read:  # room for both: every tick reads
        assert len(reads) == len(ticks)
    else:  # 50 Hz at 57600: a speed frame leaves no room for the read
        assert not any(t == (68, True) for t in ticks) and hz == 50 and baud == 57600


def test_speeds_are_written_only_when_they_change():
    cfg, ctl, ph, bus, mon, tick = robot(50, 57600, False)
    # stand-up: the first frame carries the slow speed, the frame after it full speed; since
    # then goal positions only
    assert bus.sent[0] == 68 and bus.sent.count(68) == 2 and set(bus.sent) == {44, 68}
    n = len(bus.sent)
    ph.command("walk", (2.5, 0.0, 0.0, 3.0, 30.0, 2))
    tick(5 * 50)
    assert set(bus.sent[n:]) == {44} and ctl.out.speed_frames == 2
    # 50 Hz at 57600: a goal-only tick has room for the read, a speed tick has not
    assert all(read == (n == 44) for n, read in per_tick(bus, mon))


def test_budget_figures():
    assert baud.budget(50, 57600, True) is None
    assert baud.budget(100, 1000000, True) is None
    assert baud.budget(100, 57600, True).startswith("rate 100 Hz needs 19842 us per tick")


def test_the_compute_budget_allows_25_and_50_hz_at_57600_and_100_hz_at_1_mbps():
    """The rates the measured worst tick (COMPUTE_BUDGET_US) leaves room for, health read on or off."""
    for health in (True, False):
        assert [hz for hz in (25, 50, 100) if baud.budget(hz, 57600, health) is None] == [25, 50]
        assert [hz for hz in (25, 50, 100) if baud.budget(hz, 1000000, health) is None] == [25, 50, 100]
    # (50 Hz at 57600 is tight: the goal+speed frame and the budget leave 158 us of the 20 ms)
    assert rx28.wire_us(rx28.sync_write_len(12, 2), 57600) == 7639  # 44 bytes
    assert rx28.wire_us(rx28.sync_write_len(12, 4), 57600) == 11806  # 68 bytes
