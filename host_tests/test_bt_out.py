"""bt_out.BtOut: the bounded Bluetooth output queue, on the board-mode stub UART (writes block their wire time)."""
import importlib

import pytest

from tools import fwload


@pytest.fixture
def board():
    with fwload.isolated("machine") as (m,):
        with m.clock.install() as clock:
            m.reset_stub()
            yield m, clock, importlib.import_module("bt_out")


def test_lines_come_out_whole_in_order_across_the_ring_end(board):
    m, clock, bt_out = board
    uart = m.UART(2, 115200)
    out = bt_out.BtOut(uart, 115200, size=64)
    sent = []
    for i in range(40):
        assert out.put("line %d" % i)
        while out.count:
            out.drain(2000)
        sent.append(uart.take_tx())
    assert b"".join(sent) == b"".join(b"line %d\r\n" % i for i in range(40))
    assert out.dropped_total == 0


def test_drain_writes_only_what_fits_its_budget(board):
    m, clock, bt_out = board
    uart = m.UART(2, 9600)  # 1042 us a byte
    out = bt_out.BtOut(uart, 9600)
    out.put("x" * 398)  # a health reply's length
    t0 = clock.now_us
    n = out.drain(2000)
    spent = clock.now_us - t0
    assert n == 1 and spent <= 2000 + 100  # one byte fits in 2 ms at 9600
    passes = 1
    while out.count:
        out.drain(2000)
        passes += 1
    assert uart.take_tx() == b"x" * 398 + b"\r\n" and passes == 400


def test_overflow_drops_whole_lines_counts_them_and_says_so(board):
    m, clock, bt_out = board
    uart = m.UART(2, 115200)
    out = bt_out.BtOut(uart, 115200, size=64)
    assert out.put("a" * 50)
    assert not out.put("b" * 20) and not out.put("c" * 11)  # no room: dropped, nothing waits
    assert out.dropped == 2 and clock.now_us == 0  # put never writes
    while out.count or out.dropped:
        out.drain(5000)
    text = uart.take_tx()
    assert text == b"a" * 50 + b"\r\n! bt output full: 2 lines dropped\r\n"
    assert out.dropped_total == 2


def test_put_from_the_tick_never_writes(board):
    m, clock, bt_out = board
    uart = m.UART(2, 9600)
    out = bt_out.BtOut(uart, 9600)
    out.put("! walk done: 2 cycles")  # what a tick sends
    assert uart.take_tx() == b"" and clock.now_us == 0
