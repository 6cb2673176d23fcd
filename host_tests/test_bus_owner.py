"""One owner of the servo bus (issue 23, point 4): the tick forced at every bus call of every main-loop
operation, on the board-mode stub (replies arrive on the wire after the return delay; a write
meeting them collides). Each operation starts right after a tick whose health READ is pending."""
import importlib

import pytest

from tools import fwload
from tools.sim.servos import ServoBus

OPS = (  # (setup commands, the operation, its reply or reply prefix)
    ((), "scan", "ok scan at 57600 baud (id model volts angle-limits delay): 1 28 14.8V"),
    (("jog 3 0", "@pose"), "capture", "ok captured "),  # jogged into the calibration pose
    ((), "jog 3 5", "ok servo 3 at "),
    (("torque on",), "relax", "ok torque off"),
    (("torque on",), "teach", "ok torque off: hold every leg"),
    (("relax",), "torque on", "ok torque on, standing up"),
    (("baud 57600",), "baud 1000000", "ok baud 1000000: 12 servos answer; saved"),
)


class Robot:
    """Controller + Phone + Bus on a stub servo UART (board mode), no main.py; a timer runs the tick."""

    def __init__(self, m):
        self.m = m
        m.reset_stub()
        mods = [importlib.import_module(n) for n in
                ("robot_config", "rx28_bus", "health", "controller", "phone")]
        robot_config, rx28_bus, health, controller, phone = mods
        cfg = robot_config.RobotConfig()
        self.servos = servos = ServoBus(cfg.servo_ids, cfg.centres)
        servos.set_baud(57600)
        self.uart = uart = m.UART(6, 57600)
        uart.peer = lambda data: servos.receive(data, uart.baudrate)
        self.bus = bus = rx28_bus.Bus(uart, m.Pin("PC8", m.Pin.OUT), 57600)
        mon = health.HealthMonitor(cfg, bus)
        self.lines = []
        self.ctl = ctl = controller.Controller(cfg, bus, self.lines.append, m.clock.CLOCK.ticks_ms,
                                               health=mon)
        ctl.on_baud = self.set_baud
        self.phone = phone.Phone(ctl, self.lines.append)
        self.timer = m.Timer(-1, period=100000, callback=lambda t: ctl.tick())  # fires when forced
        assert self.phone.command("torque", ("on",)).startswith("ok")
        ctl.mode, ctl.slow = "idle", False  # stood up
        self.tick()

    def set_baud(self, bps):
        self.uart.init(bps)
        self.bus.baud = bps

    def tick(self):
        """One control period passes, then a tick: its SYNC WRITE, and a health READ pending."""
        self.m.clock.CLOCK.spend(40000)
        self.ctl.tick()

    def run(self, line, force_at=None):
        import bt_cmd
        self.tick()  # a health READ is pending, its reply on the way
        self.collisions = self.uart.collisions
        self.m.timer.force_at(6 if force_at is not None else None, force_at)
        self.m.timer.Timer.bus_calls.clear()
        ev = bt_cmd.parse(line)
        reply = self.phone.command(ev[1], ev[2])
        forced = self.m.timer.Timer.forced is None and force_at is not None
        self.collisions = self.uart.collisions - self.collisions
        return reply, forced, self.m.timer.Timer.bus_calls.get(6, 0)


@pytest.fixture
def board(tmp_path, monkeypatch):
    """The stub machine in board mode, the firmware imported fresh on its clock."""
    monkeypatch.chdir(tmp_path)
    names = [n for n in fwload.own_names()]
    with fwload.isolated("machine") as (m,):
        with m.clock.install():
            # each look at the clock costs 100 us: a reply byte (174 us at 57600) every other
            # bus call, so forcing the tick at every call still reaches every byte of a reply
            m.clock.POLL_US = 100
            try:
                yield m
            finally:
                m.clock.POLL_US = 1
    assert names


def attempt(r, setup, line, force_at=None):
    """The setup lines, then the operation (with the tick forced at its bus call force_at)
    -> (reply, whether the tick was forced, its bus calls, frames the servos rejected)."""
    for s in setup:
        if s == "@pose":  # the legs stand in the calibration pose (present positions = centres)
            r.servos.hold_pose = dict(zip(r.servos.ids, r.servos.true_centres()))
        else:
            assert r.run(s)[0].startswith("ok"), s
    rejected = r.servos.frames_rejected
    reply, forced, calls = r.run(line, force_at)
    return reply, forced, calls, r.servos.frames_rejected - rejected


@pytest.mark.parametrize("setup,line,want", OPS, ids=[o[1] for o in OPS])
def test_tick_forced_at_every_bus_call(board, setup, line, want):
    r = Robot(board)
    reply, _, calls, rejected = attempt(r, setup, line)
    assert reply.startswith(want), reply
    assert r.collisions == 0 and rejected == 0  # the pending READ's reply was waited out first
    assert calls > 0 or line.startswith("jog")  # jog only moves the tick's servo values
    for k in range(calls):
        reply, forced, _, rejected = attempt(r, setup, line, force_at=k)
        assert forced, (line, k)
        assert reply.startswith(want), (line, k, reply)
        assert r.collisions == 0 and rejected == 0, (line, k)


def test_a_torque_off_from_a_tick_inside_a_transaction_goes_out_when_it_ends(board):
    r = Robot(board)
    for k in (0, 3, 10):  # the tick (a fall: torque off) at the request, in the reply wait
        r.run("torque on")
        r.ctl.mode, r.ctl.slow = "idle", False  # stood up: scan is refused during the stand-up
        r.timer.callback = lambda t: r.bus.torque_all(False)
        reply, forced, _ = r.run("scan", force_at=k)
        r.timer.callback = lambda t: r.ctl.tick()
        assert forced and reply.startswith(OPS[0][2])
        assert [s.t[24] for s in r.servos.servos.values()] == [0] * 12, k
        assert r.collisions == 0
        r.ctl.torque = False
