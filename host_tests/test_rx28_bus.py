"""rx28_bus.Bus with the stub machine: direction pin timing, broadcasts, helpers against fake servos."""
import pytest

import dxl_extra
import machine
import rx28
import rx28_bus
from health import scan

DE = "PC8"


def status(sid, params=b"", err=0):
    body = bytes([sid, len(params) + 2, err]) + bytes(params)
    return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])


class FakeServos:
    """RX-28s on one bus, each a control table in a bytearray; answers like real servos."""

    def __init__(self, ids, model=28):
        self.tables = {}
        for sid in ids:
            t = bytearray(50)
            t[0], t[1], t[3], t[4], t[5] = model & 0xFF, model >> 8, sid, 34, 250
            t[36], t[37], t[42], t[43] = 0x00, 0x02, 120, 41  # 512, 12.0 V, 41 C
            self.tables[sid] = t
        self.error = 0
        self.reply_from_new_id = False
        self.frames = []

    def __call__(self, data):
        self.frames.append(data)
        if data[:2] != b"\xff\xff" or len(data) != data[3] + 4:
            return None
        if data[-1] != ~sum(data[2:-1]) & 0xFF:
            return status(data[2], err=rx28.ERR_CHECKSUM)
        sid, inst, params = data[2], data[4], data[5:-1]
        if inst == rx28.SYNC_WRITE:
            addr, size = params[0], params[1]
            for k in range(2, len(params), size + 1):
                if params[k] in self.tables:
                    self.tables[params[k]][addr:addr + size] = params[k + 1:k + 1 + size]
            return None
        targets = list(self.tables) if sid == rx28.BROADCAST_ID else [sid]
        reply_id = sid
        known = sid in self.tables
        if inst == rx28.WRITE:
            for t in targets:
                if t in self.tables:
                    self.tables[t][params[0]:params[0] + len(params) - 1] = params[1:]
            if params[0] == rx28.ID and sid in self.tables:
                self.tables[params[1]] = self.tables.pop(sid)
                if self.reply_from_new_id:
                    reply_id = params[1]
        if sid == rx28.BROADCAST_ID or not known:
            return None
        if inst == rx28.READ:
            return status(sid, self.tables[sid][params[0]:params[0] + params[1]], self.error)
        return status(reply_id, b"", self.error)


class CountingUART(machine.UART):
    """Stub UART that also logs every read-side call into machine.EVENTS."""

    def any(self):
        machine.EVENTS.append(("uart_any", self.id))
        return super().any()

    def read(self, n=-1):
        machine.EVENTS.append(("uart_read", self.id))
        return super().read(n)

    def readinto(self, buf, n=-1):
        machine.EVENTS.append(("uart_read", self.id))
        return super().readinto(buf, n)

    def flush(self):
        machine.EVENTS.append(("uart_flush", self.id))


def make_bus(peer=None, uart_cls=CountingUART, **kw):
    machine.reset_stub()
    uart = uart_cls(6, 57600)
    uart.peer = peer
    bus = rx28_bus.Bus(uart, machine.Pin(DE, machine.Pin.OUT, value=0), **kw)
    del machine.EVENTS[:]
    return bus, uart


def reads(events):
    return [e for e in events if e[0] in ("uart_any", "uart_read")]


def check_direction_pin(events):
    """Each write is bracketed by pin 1 / pin 0 and every read happens with the pin low."""
    level = 0
    for k, e in enumerate(events):
        if e[0] == "pin":
            level = e[2]
        elif e[0] == "uart_write":
            after = [x for x in events[k + 1:] if x[0] != "uart_flush"]
            assert events[k - 1] == ("pin", DE, 1) and after[0] == ("pin", DE, 0)
        elif e[0] in ("uart_any", "uart_read"):
            assert level == 0, "read while the driver is enabled"
    assert level == 0


def test_pin_high_exactly_around_each_frame():
    servos = FakeServos([1, 2])
    bus, _ = make_bus(servos)
    bus.read_position(1)
    bus.write_u16(2, rx28.GOAL_POSITION, 300)
    bus.torque_all(True)
    events = machine.EVENTS
    writes = [e for e in events if e[0] == "uart_write"]
    assert len(writes) == 3 and bus.frames_sent == 3
    assert [e for e in events if e[0] != "uart_any" and e[0] != "uart_read"] == [
        ("pin", DE, 1), writes[0], ("pin", DE, 0),
        ("pin", DE, 1), writes[1], ("pin", DE, 0),
        ("pin", DE, 1), writes[2], ("pin", DE, 0)]
    check_direction_pin(events)


def test_flush_before_release():
    bus, _ = make_bus(FakeServos([1]), flush_before_release=True)
    bus.ping(1)
    core = [e[0] for e in machine.EVENTS if e[0] in ("pin", "uart_write", "uart_flush")]
    assert core[:4] == ["pin", "uart_write", "uart_flush", "pin"]
    check_direction_pin(machine.EVENTS)


def test_pin_released_even_if_write_raises():
    class BrokenUART(CountingUART):
        def write(self, buf):
            raise OSError(110)

    bus, _ = make_bus(uart_cls=BrokenUART)
    with pytest.raises(OSError):
        bus.ping(1)
    assert machine.Pin.instances[DE].value() == 0


def test_broadcast_frames_never_wait():
    servos = FakeServos([1, 2, 3])
    bus, uart = make_bus(servos)
    uart.echo = True  # even with bytes waiting on rx, nothing is read
    assert bus.torque_all(True) == (rx28.OK, 0)
    assert bus.write_u16(rx28.BROADCAST_ID, rx28.MOVING_SPEED, 100) == (rx28.OK, 0)
    assert all(t[32:34] == b"\x64\x00" for t in servos.tables.values())
    frame = rx28.SyncPositionFrame([1, 2, 3])
    for i in range(3):
        frame.set(i, 500 + i, 0)
    assert bus.send(frame.seal()) == frame.length
    buf = bytearray(8)
    assert bus.transact(buf, dxl_extra.build_action(buf), rx28.BROADCAST_ID, 0) == (rx28.OK, 0, 0)
    assert reads(machine.EVENTS) == []
    assert bus.frames_sent == 4
    assert all(t[24] == 1 for t in servos.tables.values())
    # the broadcast speed 100, then the SYNC WRITE's positions with speed 0
    assert [servos.tables[s][30:34] for s in (1, 2, 3)] == [bytes([244 + s, 1, 0, 0])
                                                           for s in (0, 1, 2)]


def test_sync_write_sends_the_sealed_buffer_itself():
    bus, uart = make_bus()
    frame = rx28.SyncPositionFrame(list(range(1, 13)))
    assert bus.send(frame.seal()) == 0 and uart.take_tx() == b""  # incomplete: nothing sent
    for i in range(12):
        frame.set(i, 512, 0)
    sent = []
    uart.write = lambda buf: sent.append(buf) or len(buf)
    bus.send(frame.seal())
    bus.send(frame.seal())
    assert sent[0] is frame.buf and sent[1] is frame.buf and len(sent[0]) == 68


def test_ping_scan_and_reads():
    servos = FakeServos([1, 3, 5])
    bus, _ = make_bus(servos)
    assert bus.ping(1) == (rx28.OK, 28)
    assert bus.ping(2) == (rx28.TIMEOUT, -1)
    assert scan(bus.ping, range(1, 7)) == ([(1, 28), (3, 28), (5, 28)], [2, 4, 6])
    assert bus.read_position(3) == (rx28.OK, 512)
    assert bus.read_u8(3, rx28.PRESENT_VOLTAGE) == (rx28.OK, 120)
    assert bus.read_u8(5, rx28.PRESENT_TEMPERATURE) == (rx28.OK, 41)
    assert bus.read_u16(5, rx28.PRESENT_LOAD) == (rx28.OK, 0)
    assert bus.read_u8(5, rx28.MOVING) == (rx28.OK, 0)
    assert bus.read_u8(1, rx28.BAUD) == (rx28.OK, 34)
    assert bus.read_u16(1, rx28.MODEL_NUMBER) == (rx28.OK, 28)
    check_direction_pin(machine.EVENTS)


def test_writes_and_read_back():
    servos = FakeServos([1])
    bus, _ = make_bus(servos)
    assert bus.write_u16(1, rx28.GOAL_POSITION, 0x2A5) == (rx28.OK, 0)
    assert servos.tables[1][30:32] == b"\xa5\x02"
    assert bus.read_u16(1, rx28.GOAL_POSITION) == (rx28.OK, 0x2A5)
    assert bus.write_u8(1, rx28.LED, 1) == (rx28.OK, 0)
    assert bus.read_u8(1, rx28.LED) == (rx28.OK, 1)
    assert bus.write_u8(1, rx28.LED, 256) == (rx28.BAD_ARG, 0)
    assert bus.write_u16(1, rx28.GOAL_POSITION, -1) == (rx28.BAD_ARG, 0)
    assert bus.read_u8(rx28.BROADCAST_ID, rx28.LED) == (rx28.BAD_ARG, -1)


@pytest.mark.parametrize("from_new_id", [False, True])
def test_set_id(from_new_id):
    servos = FakeServos([1])
    servos.reply_from_new_id = from_new_id
    bus, _ = make_bus(servos)
    assert bus.set_id(1, 9) == (rx28.OK, 0)
    assert bus.wrong_ids == 0
    assert bus.ping(9) == (rx28.OK, 28)
    assert bus.set_id(rx28.BROADCAST_ID, 3) == (rx28.BAD_ARG, 0)
    assert bus.set_id(9, 254) == (rx28.BAD_ARG, 0)


def test_baud_register_write():
    servos = FakeServos([1])
    bus, _ = make_bus(servos)
    assert bus.write_u8(1, rx28.BAUD, rx28.baud_register(1000000)) == (rx28.OK, 0)
    assert servos.tables[1][4] == 1


def test_servo_error_reported_with_value():
    servos = FakeServos([1])
    servos.error = rx28.ERR_OVERHEAT | rx28.ERR_OVERLOAD
    bus, _ = make_bus(servos)
    assert bus.read_u8(1, rx28.PRESENT_TEMPERATURE) == (rx28.SERVO_ERROR, 41)
    assert bus.last_error == 0x24
    assert bus.torque_all(False) == (rx28.OK, 0)
    assert bus.write_u16(1, rx28.TORQUE_LIMIT, 1023) == (rx28.SERVO_ERROR, 0x24)
    assert bus.ping(1) == (rx28.SERVO_ERROR, 28)


def test_silent_peer_times_out_without_raising():
    bus, _ = make_bus(lambda data: None)
    assert bus.read_position(4) == (rx28.TIMEOUT, -1)
    assert bus.ping(4) == (rx28.TIMEOUT, -1)
    assert scan(bus.ping, range(1, 4)) == ([], [1, 2, 3])
    assert bus.timeouts == 5 and bus.corrupt == 0
    check_direction_pin(machine.EVENTS)


def test_corrupt_and_short_replies_are_counted():
    bus, _ = make_bus(lambda data: b"\xff\xff\x01\x03\x00\x20\x00")
    assert bus.read_position(1) == (rx28.CORRUPT, -1)
    bus.uart.peer = lambda data: b"\xff\xff\x01\x03\x00"
    assert bus.read_position(1) == (rx28.TRUNCATED, -1)
    bus.uart.peer = lambda data: status(1, b"\x01")  # one byte for a two-byte read
    assert bus.read_position(1)[0] == rx28.CORRUPT
    bus.uart.peer = lambda data: status(2, b"\x01\x02")
    assert bus.read_position(1) == (rx28.WRONG_ID, -1)
    assert (bus.corrupt, bus.wrong_ids, bus.timeouts) == (3, 1, 0)


def test_stale_bytes_are_drained_before_sending():
    servos = FakeServos([1])
    bus, uart = make_bus(servos)
    uart.feed(status(1, b"\x99\x03"))  # a late reply to some earlier request
    assert bus.read_position(1) == (rx28.OK, 512)


def test_echo_discarded_for_every_helper():
    servos = FakeServos([1, 2])
    bus, uart = make_bus(servos)
    uart.echo = True
    assert scan(bus.ping, range(1, 4)) == ([(1, 28), (2, 28)], [3])
    assert bus.read_u8(2, rx28.PRESENT_VOLTAGE) == (rx28.OK, 120)
    assert bus.write_u8(2, rx28.LED, 1) == (rx28.OK, 0)
    # scan: 3 pings + 2 model reads, then one read and one write
    assert bus.echoes == 7 and bus.timeouts == 1 and bus.corrupt == 0


def test_echo_after_a_glitch_byte_is_still_discarded():
    bus, uart = make_bus()
    sent = []

    def peer(data):
        sent.append(data)
        return b"\x00" + data  # no servo: just our echo behind a switching glitch

    uart.peer = peer
    assert bus.ping(1) == (rx28.TIMEOUT, -1)
    assert bus.echoes == 1


def test_timeout_scales_with_baud():
    slow = rx28.reply_timeout_us(2, 9600, 500)
    fast = rx28.reply_timeout_us(2, 1000000, 0)
    assert slow > 8 * 10 * 1000000 // 9600 + 500
    assert fast == 80 + rx28.REPLY_MARGIN_US
