"""rx28 frame builders, SyncPositionFrame, baud and bus-time figures against RX28_NOTES.md."""
import pytest

import dxl_extra
import rx28


def hexbytes(s):
    return bytes(int(x, 16) for x in s.split())


def frame(builder, *args):
    buf = bytearray(rx28.MAX_PACKET)
    n = builder(buf, *args)
    assert n > 0
    return bytes(buf[:n])


ROBOTIS_4_SERVO = hexbytes("FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 "
                           "03 20 02 80 03 12")


def test_robotis_four_servo_sync_write():
    data = [0x10, 0x00, 0x50, 0x01, 0x20, 0x02, 0x60, 0x03,
            0x30, 0x00, 0x70, 0x01, 0x20, 0x02, 0x80, 0x03]
    assert frame(rx28.build_sync_write, 0x1E, 4, [0, 1, 2, 3], data) == ROBOTIS_4_SERVO


def test_robotis_four_servo_via_sync_position_frame():
    f = rx28.SyncPositionFrame([0, 1, 2, 3])
    for i, (pos, spd) in enumerate([(0x010, 0x150), (0x220, 0x360), (0x030, 0x170),
                                    (0x220, 0x380)]):
        assert f.set(i, pos, spd)
    assert bytes(f.seal()) == ROBOTIS_4_SERVO


@pytest.mark.parametrize("builder,args,expected", [
    (rx28.build_ping, (1,), "FF FF 01 02 01 FB"),
    (rx28.build_read, (1, 0x2B, 1), "FF FF 01 04 02 2B 01 CC"),
    (rx28.build_write, (0xFE, 3, [1]), "FF FF FE 04 03 03 01 F6"),
    (dxl_extra.build_reg_write, (1, 0x1E, [0xF4, 0x01]), "FF FF 01 05 04 1E F4 01 E2"),
    (dxl_extra.build_action, (), "FF FF FE 02 05 FA"),
    (dxl_extra.build_reset, (0,), "FF FF 00 02 06 F7"),
])
def test_notes_example_packets(builder, args, expected):
    assert frame(builder, *args) == hexbytes(expected)


def test_notes_example_replies_parse():
    params = bytearray(8)
    assert rx28.parse_status(hexbytes("FF FF 01 02 00 FC"), 6, 1, params) == (rx28.OK, 0, 0)
    r = rx28.parse_status(hexbytes("FF FF 01 03 00 20 DB"), 7, 1, params)
    assert r == (rx28.OK, 0, 1) and params[0] == 0x20


def test_checksum_matches_formula():
    pkt = hexbytes("FF FF 01 04 02 2B 01 CC")
    assert rx28.checksum(pkt, 2, len(pkt) - 1) == 0xCC


def test_twelve_servo_frame_is_68_bytes_len_64():
    f = rx28.SyncPositionFrame(list(range(1, 13)))
    for i in range(12):
        assert f.set(i, 512, 0)
    buf = f.seal()
    assert len(buf) == 68 == f.length == rx28.sync_write_len(12, 4)
    assert buf[:7] == hexbytes("FF FF FE 40 83 1E 04")
    assert buf[3] == 64
    assert buf[67] == rx28.checksum(buf, 2, 67)
    assert [buf[7 + 5 * i] for i in range(12)] == list(range(1, 13))


def test_seal_returns_same_object_and_tracks_changes():
    f = rx28.SyncPositionFrame([1, 2])
    f.set(0, 100, 10)
    f.set(1, 200, 20)
    a = f.seal()
    before = bytes(a)
    f.set(1, 300, 20)
    b = f.seal()
    assert a is b and bytes(b) != before
    assert f.position(1) == 300 and f.position(0) == 100


def test_seal_refuses_until_every_servo_is_set():
    f = rx28.SyncPositionFrame([1, 2, 3])
    f.set(0, 512, 0)
    f.set(2, 512, 0)
    assert not f.complete() and f.seal() is None
    f.set(1, 512, 0)
    assert f.complete() and f.seal() is not None


@pytest.mark.parametrize("index,pos,spd", [
    (0, -1, 0), (0, 1024, 0), (0, 512, -1), (0, 512, 1024), (12, 512, 0), (-1, 512, 0),
    (0, 512.0, 0), (0, None, 0), ("0", 512, 0),
])
def test_sync_position_frame_rejects_out_of_range(index, pos, spd):
    f = rx28.SyncPositionFrame(list(range(1, 13)))
    for i in range(12):
        f.set(i, 400 + i, 7)
    before = bytes(f.seal())
    assert f.set(index, pos, spd) is False
    assert bytes(f.seal()) == before


def test_sync_position_frame_extremes_accepted():
    f = rx28.SyncPositionFrame([1])
    assert f.set(0, 0, 0) and f.set(0, 1023, 1023)
    assert bytes(f.seal())[8:12] == bytes([0xFF, 0x03, 0xFF, 0x03])


@pytest.mark.parametrize("ids", [[], [1, 1], [0xFE], [-1], list(range(1, 29))])
def test_sync_position_frame_bad_ids(ids):
    with pytest.raises(ValueError):
        rx28.SyncPositionFrame(ids)


def test_sync_position_frame_max_servos():
    assert rx28.SyncPositionFrame(list(range(1, 28))).length == 143


def test_sync_write_refuses_oversize_and_bad_args():
    buf = bytearray(300)
    ids = list(range(1, 28))
    assert rx28.build_sync_write(buf, 30, 4, ids, [0] * 108) == 143
    assert rx28.build_sync_write(buf, 30, 4, ids + [28], [0] * 112) == 0  # 148 bytes
    assert rx28.build_sync_write(buf, 30, 4, [1, 2], [0] * 7) == 0  # data length mismatch
    assert rx28.build_sync_write(buf, 30, 4, [1, 2], [0] * 7 + [256]) == 0
    assert rx28.build_sync_write(buf, 30, 4, [1, 0xFE], [0] * 8) == 0
    assert rx28.build_sync_write(buf, 30, 4, [1, 1], [0] * 8) == 0
    assert rx28.build_sync_write(buf, 30, 0, [1], []) == 0
    assert rx28.build_sync_write(bytearray(10), 30, 4, [1, 2], [0] * 8) == 0  # buffer too small
    assert rx28.build_sync_write(buf, 30, 4, None, [0] * 8) == 0


def test_builders_refuse_bad_args():
    buf = bytearray(rx28.MAX_PACKET)
    assert rx28.build_ping(buf, rx28.BROADCAST_ID) == 0
    assert rx28.build_ping(buf, -1) == 0
    assert rx28.build_ping(bytearray(5), 1) == 0
    assert rx28.build_read(buf, 1, 36, 0) == 0
    assert rx28.build_read(buf, 1, 256, 1) == 0
    assert rx28.build_read(buf, rx28.BROADCAST_ID, 36, 2) == 0
    assert rx28.build_write(buf, 1, 30, []) == 0
    assert rx28.build_write(buf, 1, 30, [300]) == 0
    assert rx28.build_write(buf, 1, 30, "ab") == 0
    assert rx28.build_write(buf, 1, 30, 5) == 0
    assert rx28.build_write(buf, 0xFF, 30, [1]) == 0
    assert rx28.build_write(buf, 1, 30, [0] * 137) == 0  # 144 bytes
    assert rx28.build_write(buf, 1, 30, [0] * 136) == 143
    assert dxl_extra.build_reset(buf, rx28.BROADCAST_ID) == 0


def test_error_names():
    assert dxl_extra.error_names(0) == []
    assert dxl_extra.error_names(0x24) == ["overheat", "overload"]
    assert dxl_extra.error_names(0x7F) == ["voltage", "angle_limit", "overheat", "range", "checksum",
                                      "overload", "instruction"]


def test_control_table_constants():
    assert (rx28.MODEL_NUMBER, rx28.ID, rx28.BAUD, rx28.RETURN_DELAY) == (0, 3, 4, 5)
    assert (rx28.TORQUE_ENABLE, rx28.LED, rx28.GOAL_POSITION, rx28.MOVING_SPEED) == (24, 25, 30, 32)
    assert (rx28.PRESENT_POSITION, rx28.PRESENT_VOLTAGE, rx28.PRESENT_TEMPERATURE) == (36, 42, 43)
    assert (rx28.MOVING, rx28.LOCK, rx28.PUNCH, rx28.SYNC_WRITE) == (46, 47, 48, 0x83)


@pytest.mark.parametrize("value,bps", [(1, 1000000), (3, 500000), (7, 250000), (207, 9615.38)])
def test_baud_formula(value, bps):
    assert rx28.baud_bps(value) == pytest.approx(bps, rel=1e-4)


def test_baud_register_nearest():
    assert rx28.baud_register(57600) == 34
    assert rx28.baud_register(1000000) == 1
    assert rx28.baud_register(115200) == 16
    assert rx28.baud_register(9600) == 207
    assert rx28.baud_register(2000000) == 0
    assert rx28.baud_register(3000000) == 0
    assert rx28.baud_register(1) == 254
    assert rx28.baud_register(0) == -1
    assert rx28.baud_bps(34) == pytest.approx(57142.857)
    assert rx28.baud_bps(255) == 0 and rx28.baud_bps(-1) == 0
    for v in range(255):
        assert rx28.baud_register(rx28.baud_bps(v)) == v


def test_wire_time():
    assert rx28.wire_us(68, 57600) == 11806
    assert rx28.wire_us(68, 1000000) == 680
    assert rx28.reply_timeout_us(2, 57600, 500) == rx28.wire_us(8, 57600) + 500 + \
        rx28.REPLY_MARGIN_US


def test_load_signed():
    assert rx28.load_signed(100) == 100
    assert rx28.load_signed(1024 + 100) == -100


@pytest.mark.parametrize("speed", [True, False])
def test_fill_writes_what_set_and_seal_write(speed):
    """fill() (the tick's one call, checksum summed from the values) gives set() + seal()'s bytes,
    refused values (out of range, not int) included: those keep their old bytes."""
    import random
    rnd = random.Random(7)
    ids = list(range(1, 13))
    for _ in range(200):
        a, b = rx28.SyncPositionFrame(ids, speed=speed), rx28.SyncPositionFrame(ids, speed=speed)
        for _ in range(3):
            pos = [rnd.choice((-1, 1024, 3.0, None)) if rnd.random() < 0.1 else rnd.randint(0, 1023)
                   for _ in ids]
            spd = [1024 if rnd.random() < 0.05 else rnd.randint(0, 1023) for _ in ids]
            for n in range(12):
                a.set(n, pos[n], spd[n])
            want, got = a.seal(), b.fill(pos, spd)
            assert (want is None) == (got is None)
            assert got is None or bytes(got) == bytes(want)
