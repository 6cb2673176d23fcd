"""rx28 frames byte for byte against ROBOTIS's DynamixelSDK (Protocol 1.0), over random inputs
(and the test side's REG_WRITE/ACTION/RESET frames, dxl_extra)."""
import dynamixel_sdk as sdk
from hypothesis import given, settings, strategies as st

import dxl_extra
import machine
import rx28
import rx28_bus

MANY = settings(max_examples=300, deadline=None)
MODEL = 28


class CapturePort:
    """Duck-typed PortHandler: records what the SDK writes, answers from an optional responder."""

    def __init__(self, responder=None):
        self.is_using = False
        self.written = []
        self.rx = bytearray()
        self.responder = responder

    def clearPort(self):
        self.rx.clear()

    def writePort(self, packet):
        data = bytes(packet)
        self.written.append(data)
        if self.responder is not None:
            self.rx.extend(self.responder(data) or b"")
        return len(data)

    def readPort(self, length):
        out = bytes(self.rx[:length])
        del self.rx[:length]
        return out

    def getBytesAvailable(self):
        return len(self.rx)

    def setPacketTimeout(self, packet_length):
        pass

    def setPacketTimeoutMillis(self, msec):
        pass

    def isPacketTimeout(self):
        return True  # replies arrive at once: once rx is empty nothing more will come


def status(sid, params=b"", err=0):
    body = bytes([sid, len(params) + 2, err]) + bytes(params)
    return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])


def servo(data):
    """Answers PING and READ of the model number, as one RX-28 would."""
    sid, inst = data[2], data[4]
    if inst == rx28.PING:
        return status(sid)
    if inst == rx28.READ and data[5] == 0 and data[6] == 2:
        return status(sid, bytes([MODEL & 0xFF, MODEL >> 8]))
    return None


def ours(builder, *args):
    buf = bytearray(rx28.MAX_PACKET)
    n = builder(buf, *args)
    assert n > 0
    return bytes(buf[:n])


PH = sdk.PacketHandler(1.0)
ids = st.integers(0, rx28.MAX_ID)
addrs = st.integers(0, 255)
byte = st.integers(0, 255)


@st.composite
def sync_writes(draw):
    n = draw(st.integers(1, 27))
    data_len = draw(st.integers(1, (rx28.MAX_PACKET - 8) // n - 1))
    sids = draw(st.lists(ids, min_size=n, max_size=n, unique=True))
    data = draw(st.lists(byte, min_size=n * data_len, max_size=n * data_len))
    return draw(addrs), data_len, sids, data


@MANY
@given(sync_writes())
def test_sync_write_matches_group_sync_write(case):
    addr, data_len, sids, data = case
    port = CapturePort()
    group = sdk.GroupSyncWrite(port, PH, addr, data_len)
    for k, sid in enumerate(sids):
        assert group.addParam(sid, data[k * data_len:(k + 1) * data_len])
    assert group.txPacket() == sdk.COMM_SUCCESS
    assert port.written == [ours(rx28.build_sync_write, addr, data_len, sids, data)]


@MANY
@given(st.lists(ids, min_size=1, max_size=27, unique=True), st.data())
def test_sync_position_frame_matches_group_sync_write(sids, data):
    pos = data.draw(st.lists(st.integers(0, 1023), min_size=len(sids), max_size=len(sids)))
    spd = data.draw(st.lists(st.integers(0, 1023), min_size=len(sids), max_size=len(sids)))
    port = CapturePort()
    group = sdk.GroupSyncWrite(port, PH, rx28.GOAL_POSITION, 4)
    frame = rx28.SyncPositionFrame(sids)
    for k, sid in enumerate(sids):
        group.addParam(sid, [pos[k] & 0xFF, pos[k] >> 8, spd[k] & 0xFF, spd[k] >> 8])
        assert frame.set(k, pos[k], spd[k])
    group.txPacket()
    assert port.written == [bytes(frame.seal())]


@MANY
@given(ids, addrs, st.integers(1, rx28.MAX_PACKET - 6))
def test_read_matches_read_tx(sid, addr, count):
    port = CapturePort()
    assert PH.readTx(port, sid, addr, count) == sdk.COMM_SUCCESS
    assert port.written == [ours(rx28.build_read, sid, addr, count)]


@MANY
@given(st.integers(0, rx28.BROADCAST_ID), addrs, st.lists(byte, min_size=1, max_size=136))
def test_write_matches_write_tx_only(sid, addr, data):
    port = CapturePort()
    assert PH.writeTxOnly(port, sid, addr, len(data), data) == sdk.COMM_SUCCESS
    assert port.written == [ours(rx28.build_write, sid, addr, data)]


@MANY
@given(st.integers(0, rx28.BROADCAST_ID), addrs, byte, st.integers(0, 0xFFFF))
def test_write_1_and_2_bytes_match(sid, addr, value8, value16):
    port = CapturePort()
    PH.write1ByteTxOnly(port, sid, addr, value8)
    PH.write2ByteTxOnly(port, sid, addr, value16)
    assert port.written == [ours(rx28.build_write, sid, addr, [value8]),
                            ours(rx28.build_write, sid, addr, [value16 & 0xFF, value16 >> 8])]


@MANY
@given(st.integers(0, rx28.BROADCAST_ID), addrs, st.lists(byte, min_size=1, max_size=136))
def test_reg_write_matches(sid, addr, data):
    port = CapturePort()
    PH.regWriteTxOnly(port, sid, addr, len(data), data)
    assert port.written == [ours(dxl_extra.build_reg_write, sid, addr, data)]


@MANY
@given(ids)
def test_ping_matches_sdk_ping_and_bus_ping(sid):
    port = CapturePort(servo)
    model, result, error = PH.ping(port, sid)
    assert (model, result, error) == (MODEL, sdk.COMM_SUCCESS, 0)
    expected = [ours(rx28.build_ping, sid), ours(rx28.build_read, sid, rx28.MODEL_NUMBER, 2)]
    assert port.written == expected

    machine.reset_stub()
    uart = machine.UART(6, 57600)
    uart.peer = servo
    bus = rx28_bus.Bus(uart, machine.Pin("PC8", machine.Pin.OUT))
    assert bus.ping(sid) == (rx28.OK, MODEL)
    assert [e[2] for e in machine.EVENTS if e[0] == "uart_write"] == expected


@MANY
@given(st.integers(0, rx28.BROADCAST_ID), ids)
def test_action_and_reset_match(action_id, reset_id):
    port = CapturePort()
    PH.action(port, action_id)
    PH.factoryReset(port, reset_id)
    assert port.written == [ours(dxl_extra.build_action, action_id), ours(dxl_extra.build_reset, reset_id)]


@MANY
@given(st.lists(ids, min_size=1, max_size=27, unique=True), st.data())
def test_position_only_frame_matches_group_sync_write(sids, data):
    """Goal position only (address 30, 2 bytes per servo): 44 bytes for the robot's 12 servos."""
    pos = data.draw(st.lists(st.integers(0, 1023), min_size=len(sids), max_size=len(sids)))
    port = CapturePort()
    group = sdk.GroupSyncWrite(port, PH, rx28.GOAL_POSITION, 2)
    frame = rx28.SyncPositionFrame(sids, speed=False)
    for k, sid in enumerate(sids):
        group.addParam(sid, [pos[k] & 0xFF, pos[k] >> 8])
        assert frame.set(k, pos[k], 1023)  # no speed field: the speed is not written
    group.txPacket()
    assert port.written == [bytes(frame.seal())]
    assert len(port.written[0]) == 8 + 3 * len(sids)
    assert [frame.position(k) for k in range(len(sids))] == pos
