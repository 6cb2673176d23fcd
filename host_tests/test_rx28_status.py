"""rx28.parse_status against canned byte streams, the echo case through Bus, and a fuzz test."""
import pytest
from hypothesis import given, settings, strategies as st

import machine
import rx28
import dxl_extra
import rx28_bus


def hexbytes(s):
    return bytes(int(x, 16) for x in s.split())


def status(sid, params=b"", err=0):
    body = bytes([sid, len(params) + 2, err]) + bytes(params)
    return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])


def parse(data, expected_id=1, size=16, start=0):
    params = bytearray(size)
    code, err, n = rx28.parse_status(data, len(data), expected_id, params, start)
    return code, err, bytes(params[:n])


GOOD = hexbytes("FF FF 01 03 00 20 DB")


def test_good_reply():
    assert parse(GOOD) == (rx28.OK, 0, b"\x20")


def test_two_byte_params():
    assert parse(status(7, b"\x00\x02"), 7) == (rx28.OK, 0, b"\x00\x02")


def test_bad_checksum():
    assert parse(GOOD[:-1] + b"\xdc")[0] == rx28.CORRUPT


@pytest.mark.parametrize("cut", range(1, len(GOOD)))
def test_truncated(cut):
    assert parse(GOOD[:cut])[0] == rx28.TRUNCATED


def test_nothing_at_all_is_timeout():
    assert parse(b"")[0] == rx28.TIMEOUT
    assert rx28.parse_status(GOOD, 0, 1, bytearray(4)) == (rx28.TIMEOUT, 0, 0)
    assert rx28.parse_status(GOOD, len(GOOD), 1, bytearray(4), len(GOOD))[0] == rx28.TIMEOUT


@pytest.mark.parametrize("noise", [b"\x00", b"\x13\x37\xfe", b"\xff", b"\xff\x00\xff",
                                   b"\xff\xff\xff", b"\xff\xff\x05\x7f\x00", b"\xff\xff\x01\x09"])
def test_noise_before_header(noise):
    assert parse(noise + GOOD) == (rx28.OK, 0, b"\x20")


def test_only_noise_is_corrupt():
    assert parse(b"\x01\x02\x03\x04\x05\x06\x07")[0] == rx28.CORRUPT


def test_length_too_small_or_too_large_is_corrupt():
    assert parse(hexbytes("FF FF 01 01 00 FD"))[0] == rx28.CORRUPT
    assert parse(hexbytes("FF FF 01 F0") + bytes(250))[0] == rx28.CORRUPT


def test_error_byte_with_bit7_is_corrupt():
    assert parse(status(1, err=0x80))[0] == rx28.CORRUPT


@pytest.mark.parametrize("bit,name", [(1, "voltage"), (2, "angle_limit"), (4, "overheat"),
                                      (8, "range"), (16, "checksum"), (32, "overload"),
                                      (64, "instruction")])
def test_each_error_bit_alone(bit, name):
    code, err, params = parse(status(1, b"\x05", bit))
    assert (code, err, params) == (rx28.SERVO_ERROR, bit, b"\x05")
    assert dxl_extra.error_names(err) == [name]


def test_combined_error_bits():
    pkt = hexbytes("FF FF 01 02 24 D8")
    assert parse(pkt)[:2] == (rx28.SERVO_ERROR, 0x24)
    assert dxl_extra.error_names(0x24) == ["overheat", "overload"]
    assert parse(status(1, err=0x7F))[:2] == (rx28.SERVO_ERROR, 0x7F)


def test_wrong_id_only():
    assert parse(status(2, b"\x20"), 1)[0] == rx28.WRONG_ID


def test_other_id_skipped_then_ours():
    assert parse(status(2, b"\x99") + status(1, b"\x20"), 1) == (rx28.OK, 0, b"\x20")


def test_corrupt_then_good():
    assert parse(GOOD[:-1] + b"\x00" + GOOD) == (rx28.OK, 0, b"\x20")


def test_params_larger_than_buffer_do_not_overflow():
    params = bytearray(2)
    r = rx28.parse_status(status(1, bytes(range(10))), 16, 1, params)
    assert r == (rx28.OK, 0, 10) and params == b"\x00\x01"
    assert rx28.parse_status(status(1, b"\x01"), 7, 1, None) == (rx28.OK, 0, 1)


def test_n_larger_than_data_is_clamped():
    assert rx28.parse_status(GOOD, 100, 1, bytearray(4))[0] == rx28.OK


def test_start_offset_skips_prefix():
    data = status(1, b"\x11") + status(1, b"\x22")
    assert parse(data, start=7)[2] == b"\x22"


def test_own_echo_then_real_reply_via_bus():
    machine.reset_stub()
    uart = machine.UART(6, 57600)
    uart.echo = True
    uart.peer = lambda data: status(1, b"\x20")
    bus = rx28_bus.Bus(uart, machine.Pin("PC8", machine.Pin.OUT))
    # READ of address 43: the echo FF FF 01 04 02 2B 01 CC is itself a "valid" status
    assert bus.read_u8(1, rx28.PRESENT_TEMPERATURE) == (rx28.OK, 0x20)
    assert bus.echoes == 1 and bus.corrupt == 0


def test_echo_alone_is_timeout_not_reply():
    machine.reset_stub()
    uart = machine.UART(6, 57600)
    uart.echo = True
    bus = rx28_bus.Bus(uart, machine.Pin("PC8", machine.Pin.OUT))
    # the PING echo FF FF 01 02 01 FB parses as id 1 / voltage error: must not count as an answer
    assert bus.ping(1) == (rx28.TIMEOUT, -1)
    assert bus.echoes == 1 and bus.timeouts == 1


@settings(max_examples=2000, deadline=None)
@given(st.binary(max_size=300), st.integers(-5, 320), st.integers(-2, 300),
       st.integers(0, 20), st.integers(-3, 310))
def test_random_bytes_never_raise(data, n, expected_id, size, start):
    params = bytearray(size)
    code, err, np = rx28.parse_status(data, n, expected_id, params, start)
    assert code in (rx28.OK, rx28.TIMEOUT, rx28.TRUNCATED, rx28.CORRUPT, rx28.WRONG_ID,
                    rx28.SERVO_ERROR)
    assert 0 <= err <= 0x7F and np >= 0


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=40), st.binary(max_size=40), st.integers(0, 0x7F),
       st.binary(max_size=8))
def test_good_packet_found_inside_noise(before, after, err, params):
    # noise before may open a fake header that claims our packet's bytes: then it is only
    # guaranteed to be found if the noise is free of 0xFF
    before = before.replace(b"\xff", b"\x00")
    data = before + status(1, params, err) + after
    code, e, got = parse(data, 1, 16)
    assert code == (rx28.SERVO_ERROR if err else rx28.OK) and e == err and got == params
