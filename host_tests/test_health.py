"""health: round-robin polling, each error bit and low voltage, hysteresis, timeouts, torque restore."""
import pytest
from hypothesis import given, strategies as st

import health
import rx28
import rx28_bus
from health import HealthMonitor, bus_reader, scan
from robot_config import RobotConfig
from tools import mpvm

IDS = RobotConfig().servo_ids


class FakeServos:
    """Control tables by servo id; read() answers like rx28 (code, params, error byte)."""

    def __init__(self):
        self.table = {sid: {40: 120, 41: 0, 42: 148, 43: 35, 34: 1023, 35: 0} for sid in IDS}
        self.err = {sid: 0 for sid in IDS}
        self.dead = set()
        self.reads = []
        self.writes = []

    def set(self, sid, load=None, volts=None, temp=None, err=None):
        t = self.table[sid]
        if load is not None:
            raw = -load if load < 0 else load
            raw = raw | 0x400 if load < 0 else raw
            t[40], t[41] = raw & 0xFF, raw >> 8
        if volts is not None:
            t[42] = int(round(volts * 10))
        if temp is not None:
            t[43] = temp
        if err is not None:
            self.err[sid] = err
            if err & 0x24:  # alarm shutdown: torque limit 0
                t[34] = t[35] = 0

    def read(self, sid, addr, count):
        self.reads.append((sid, addr, count))
        if sid in self.dead:
            return rx28.TIMEOUT, None, 0
        data = bytes(self.table[sid][a] for a in range(addr, addr + count))
        e = self.err[sid]
        return (rx28.SERVO_ERROR if e else rx28.OK), data, e

    def write_u16(self, sid, addr, value):
        self.writes.append((sid, addr, value))
        if sid in self.dead:
            return rx28.TIMEOUT, 0
        self.table[sid][addr], self.table[sid][addr + 1] = value & 0xFF, value >> 8
        return rx28.OK, 0


def monitor(**kw):
    fake = FakeServos()
    return HealthMonitor(RobotConfig(), fake.read, **kw), fake


def poll_all(mon, rounds=1):
    for _ in range(12 * rounds):
        mon.poll_one()


def test_round_robin_one_short_read_per_call():
    mon, fake = monitor()
    polled = [mon.poll_one() for _ in range(12)]
    assert sorted(polled) == sorted(IDS) and polled == IDS
    assert fake.reads == [(sid, 40, 4) for sid in IDS]
    assert mon.poll_one() == IDS[0]


def test_all_healthy():
    mon, fake = monitor()
    assert mon.report()[0] == "id %d: not polled yet" % IDS[0]
    poll_all(mon)
    assert mon.fault() is None and mon.cleared() and mon.warnings() == []
    assert mon.needs_torque_restore() == []
    fake.set(3, load=-127)
    poll_all(mon)
    lines = mon.report()
    assert len(lines) == 12
    assert lines[IDS.index(1)] == "id 1: 14.8 V 35 C load +12 % ok"
    assert lines[IDS.index(3)] == "id 3: 14.8 V 35 C load -13 % ok"
    s = mon.status(3)
    assert s["voltage"] == pytest.approx(14.8) and s["temperature"] == 35 and s["load"] == -13
    assert s["answered"] is True and s["misses"] == 0 and s["error"] == 0


STOPPING = [(rx28.ERR_OVERHEAT, "overheating 35 C"), (rx28.ERR_OVERLOAD, "overload"),
            (rx28.ERR_VOLTAGE, "input voltage error")]
WARNING = [(rx28.ERR_ANGLE, "angle limit"), (rx28.ERR_RANGE, "range"),
           (rx28.ERR_CHECKSUM, "checksum"), (rx28.ERR_INSTRUCTION, "instruction")]


@pytest.mark.parametrize("bit,reason", STOPPING)
def test_stopping_bits(bit, reason):
    mon, fake = monitor()
    fake.set(7, err=bit)
    poll_all(mon)
    assert mon.fault() == (7, reason)
    assert not mon.cleared()
    assert reason in mon.report()[IDS.index(7)]


@pytest.mark.parametrize("bit,reason", WARNING)
def test_warning_bits_do_not_stop(bit, reason):
    mon, fake = monitor()
    fake.set(5, err=bit)
    poll_all(mon)
    assert mon.fault() is None and mon.cleared()
    assert mon.warnings() == [(5, reason)]
    assert mon.report()[IDS.index(5)] == "id 5: 14.8 V 35 C load +12 %% %s" % reason
    fake.set(5, err=0)
    poll_all(mon)
    assert mon.warnings() == []


def test_overheat_by_temperature_and_hysteresis():
    mon, fake = monitor()
    fake.set(10, temp=70)
    poll_all(mon)
    assert mon.fault() is None  # 70 is allowed
    fake.set(10, temp=72)
    poll_all(mon)
    assert mon.fault() == (10, "overheating 72 C")
    for t in (69, 66):
        fake.set(10, temp=t)
        poll_all(mon)
        assert mon.fault() == (10, "overheating %d C" % t) and not mon.cleared()
    fake.set(10, temp=65)
    poll_all(mon)
    assert mon.cleared() and mon.fault() is None


def test_max_temperature_configurable():
    mon, fake = monitor(max_temperature=60)
    fake.set(2, temp=61)
    poll_all(mon)
    assert mon.fault() == (2, "overheating 61 C")


def test_low_battery_and_hysteresis():
    mon, fake = monitor()
    fake.set(4, volts=14.0)  # the default cut-off: a 4S pack at 3.5 V a cell
    poll_all(mon)
    assert mon.fault() is None
    fake.set(4, volts=13.6)
    poll_all(mon)
    assert mon.fault() == (4, "battery low 13.6 V (min 14.0)")
    fake.set(4, volts=14.2)
    poll_all(mon)
    assert mon.fault() == (4, "battery low 14.2 V (min 14.0)")
    fake.set(4, volts=14.3)
    poll_all(mon)
    assert mon.cleared()


def test_min_voltage_configurable_and_bad_limits():
    mon, fake = monitor(min_voltage=12.5)
    fake.set(9, volts=12.4)
    poll_all(mon)
    assert mon.fault() == (9, "battery low 12.4 V (min 12.5)")
    bad = HealthMonitor(RobotConfig(), FakeServos().read, min_voltage="x")
    assert isinstance(bad.config_error, str) and bad.min_dv == 140
    assert mon.set_limits(40, 70) is not None and mon.min_dv == 125


def test_not_answering_after_three_timeouts():
    mon, fake = monitor()
    poll_all(mon)
    fake.dead.add(12)
    for k in (1, 2):
        poll_all(mon)
        assert mon.fault() is None and mon.status(12)["misses"] == k
    assert "missed 2" in mon.report()[IDS.index(12)]
    poll_all(mon)
    assert mon.fault() == (12, "not answering")
    fake.dead.clear()
    poll_all(mon)
    assert mon.cleared()


def test_never_answering_servo_and_garbled_replies():
    fake = FakeServos()
    fake.dead.add(1)
    calls = {"n": 0}

    def read(sid, addr, count):
        if sid == 2:
            calls["n"] += 1
            return [(rx28.CORRUPT, None, 0), (rx28.OK, b"\x01", 0), (rx28.OK, "abcd", 0)][calls["n"] % 3]
        return fake.read(sid, addr, count)

    mon = HealthMonitor(RobotConfig(), read)
    poll_all(mon, 3)
    assert mon.faults() == [(2, "not answering"), (1, "not answering")]
    assert mon.report()[IDS.index(1)] == "id 1: no answer (3 misses)"


def test_raising_bus_is_a_miss():
    def read(sid, addr, count):
        raise OSError(5)
    mon = HealthMonitor(RobotConfig(), read)
    poll_all(mon, 3)
    assert mon.fault() == (IDS[0], "not answering")


def test_priority_and_order():
    mon, fake = monitor()
    fake.set(4, volts=10.0, err=rx28.ERR_OVERLOAD)
    fake.set(1, temp=75)
    poll_all(mon)
    assert mon.faults() == [(1, "overheating 75 C"), (4, "overload")]  # servo order (leg*3+joint)
    assert mon.fault() == (1, "overheating 75 C")


@pytest.mark.parametrize("bit", [rx28.ERR_OVERLOAD, rx28.ERR_OVERHEAT])
def test_torque_restore_after_shutdown(bit):
    mon, fake = monitor()
    fake.set(8, err=bit, temp=80 if bit == rx28.ERR_OVERHEAT else None)
    poll_all(mon)
    assert mon.needs_torque_restore() == [8]
    assert fake.table[8][34] == 0
    assert mon.restore_torque(fake.write_u16) == [8] and fake.writes == []  # still faulty
    assert "torque off" in mon.report()[IDS.index(8)]
    fake.set(8, err=0, temp=40)
    poll_all(mon)
    assert mon.cleared() and mon.needs_torque_restore() == [8]
    assert mon.restore_torque(fake.write_u16) == []
    assert fake.writes == [(8, 34, 1023)]
    assert fake.table[8][34] | (fake.table[8][35] << 8) == 1023
    assert mon.needs_torque_restore() == []


def test_torque_restore_retries_failed_write():
    mon, fake = monitor()
    fake.set(6, err=rx28.ERR_OVERLOAD)
    poll_all(mon)
    fake.set(6, err=0)
    poll_all(mon)
    fake.dead.add(6)
    assert mon.restore_torque(fake.write_u16) == [6]
    fake.dead.clear()
    assert mon.restore_torque(fake.write_u16) == []
    mon2, fake2 = monitor()
    fake2.set(6, err=rx28.ERR_VOLTAGE)  # not an alarm-shutdown bit by default
    poll_all(mon2)
    assert mon2.needs_torque_restore() == []


@given(st.lists(st.tuples(st.sampled_from(IDS), st.integers(0, 7), st.integers(-1023, 1023),
                          st.integers(0, 255), st.integers(0, 255), st.integers(0, 127)), max_size=40))
def test_fuzz_never_raises(events):
    mon, fake = monitor()
    for sid, kind, load, volts, temp, err in events:
        if kind == 0:
            fake.dead.symmetric_difference_update({sid})
        else:
            fake.set(sid, load=load, volts=volts / 10, temp=temp, err=err)
        mon.poll_one()
        f = mon.fault()
        assert f is None or (f[0] in IDS and isinstance(f[1], str))
        assert mon.cleared() == (f is None)
        assert len(mon.report()) == 12


def test_scan():
    fake = FakeServos()
    fake.dead.update({4, 11})

    def ping(sid):
        if sid in fake.dead or sid not in fake.table:
            return rx28.TIMEOUT, -1
        return (rx28.SERVO_ERROR if sid == 3 else rx28.OK), 28

    found, missing = scan(ping)
    assert missing == [4, 11]
    assert found == [(s, 28) for s in range(1, 13) if s not in (4, 11)]
    assert scan(ping, [13, 1]) == ([(1, 28)], [13])


class _Uart:
    """Replies to a READ of 4 bytes at 40 from servo 3 with load 12 %, 14.8 V, 35 C, error 0x20."""

    def __init__(self):
        self.rx = b""

    def write(self, frame):
        frame = bytes(frame)
        if frame[2] == 3 and frame[4] == rx28.READ:
            body = bytes([3, 6, 0x20, 120, 0, 148, 35])
            self.rx = frame + b"\xff\xff" + body + bytes([~sum(body) & 0xFF])
        return len(frame)

    def any(self):
        return len(self.rx)

    def readinto(self, buf, n=-1):
        n = min(len(buf), len(self.rx), n if n >= 0 else len(buf))
        buf[:n] = self.rx[:n]
        self.rx = self.rx[n:]
        return n


class _Pin:
    def value(self, v=None):
        return 0


def test_bus_reader_over_rx28_bus():
    bus = rx28_bus.Bus(_Uart(), _Pin())
    mon = HealthMonitor(RobotConfig(), bus)  # adapted by bus_reader
    code, data, err = bus_reader(bus)(3, 40, 4)
    assert code == rx28.SERVO_ERROR and bytes(data[:4]) == bytes([120, 0, 148, 35]) and err == 0x20
    assert mon.record(3, code, data, err) and mon.fault() == (3, "overload")
    mon.next = IDS.index(3)
    assert mon.poll_one() == 3 and mon.status(3)["temperature"] == 35
    assert bus_reader(bus)(1, 40, 4)[:2] == (rx28.TIMEOUT, None)


class _CountingUart(_Uart):
    """_Uart (echo on, servo 3 answers) that counts how often the bus looks for bytes."""

    def __init__(self):
        _Uart.__init__(self)
        self.looks = 0

    def any(self):
        self.looks += 1
        return _Uart.any(self)


def test_split_read_never_waits_and_records_at_the_next_poll():
    uart = _CountingUart()
    bus = rx28_bus.Bus(uart, _Pin())
    mon = HealthMonitor(RobotConfig(), bus)
    mon.next = IDS.index(3)
    assert mon.poll_one() == 3 and mon.status(3)["answered"] is None  # asked, not waited for
    uart.looks = 0
    nxt = mon.poll_one()  # records servo 3 (its echo skipped), asks the next, silent, servo
    assert mon.status(3)["temperature"] == 35 and mon.status(3)["fault"] == "overload"
    assert uart.looks <= 2  # one look for the reply, one drain: no busy-wait on the clock
    for _ in range(health.MISS_LIMIT):
        uart.looks = 0
        mon.next = IDS.index(nxt)
        mon.poll_one()  # the silent servo's verdict: a miss, for one look at the UART
        assert uart.looks <= 2
    assert mon.status(nxt)["misses"] == health.MISS_LIMIT and mon.status(nxt)["fault"] == "not answering"


def test_a_command_between_polls_costs_no_miss():
    bus = rx28_bus.Bus(_Uart(), _Pin())
    mon = HealthMonitor(RobotConfig(), bus)
    mon.next = IDS.index(3)
    mon.poll_one()
    assert bus.read_u8(3, rx28.PRESENT_TEMPERATURE)[0] != rx28.BAD_ARG  # drains the pending reply
    mon.poll_one()
    assert mon.status(3)["misses"] == 0 and mon.status(3)["answered"] is None


def test_under_micropython():
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    res = mpvm.run_json(
        "import json, rx28\n"
        "from health import HealthMonitor, scan\n"
        "from robot_config import RobotConfig\n"
        "T = {}\n"
        "def read(sid, addr, count):\n"
        "    if sid == 12:\n"
        "        return rx28.TIMEOUT, None, 0\n"
        "    t = T.get(sid, (120, 148, 35, 0))\n"
        "    return (rx28.SERVO_ERROR if t[3] else rx28.OK), bytes([t[0] & 255, t[0] >> 8, t[1], t[2]]), t[3]\n"
        "T[1] = (0x400 | 127, 148, 35, 0); T[7] = (0, 106, 40, 0); T[8] = (0, 148, 72, 0x24)\n"
        "m = HealthMonitor(RobotConfig(), read)\n"
        "order = [m.poll_one() for i in range(12)]\n"
        "for i in range(24): m.poll_one()\n"
        "out = {'order': order, 'faults': m.faults(), 'report': m.report(), 'restore': m.needs_torque_restore()}\n"
        "out['scan'] = scan(lambda s: (rx28.OK, 28) if s != 12 else (rx28.TIMEOUT, -1))\n"
        "print(json.dumps(out))\n")
    assert res["order"] == IDS
    assert [tuple(f) for f in res["faults"]] == [(8, "overheating 72 C"), (7, "battery low 10.6 V (min 14.0)"),
                                                (12, "not answering")]  # in servo order
    assert res["report"][IDS.index(1)] == "id 1: 14.8 V 35 C load -13 % ok"
    assert res["report"][IDS.index(8)] == "id 8: 14.8 V 72 C load +0 % overheating 72 C, torque off"
    assert res["restore"] == [8]
    assert res["scan"][1] == [12] and len(res["scan"][0]) == 11
