"""MicroPython/CPython compatibility: `const`, the `time.ticks_*` family, the free heap, unload()."""
import sys
try:
    from micropython import const
except ImportError:  # CPython without the stub
    def const(x):
        return x

try:
    from time import ticks_ms, ticks_us, ticks_diff, ticks_add, sleep_ms, sleep_us
except ImportError:  # CPython: emulate the board's wrapping 30-bit tick counters
    import time as _time

    _PERIOD = 1 << 30
    _HALF = _PERIOD >> 1

    def ticks_ms():
        return (_time.monotonic_ns() // 1000000) % _PERIOD

    def ticks_us():
        return (_time.monotonic_ns() // 1000) % _PERIOD

    def ticks_add(t, delta):
        return (t + delta) % _PERIOD

    def ticks_diff(a, b):
        return ((a - b + _HALF) % _PERIOD) - _HALF

    def sleep_ms(ms):
        _time.sleep(ms / 1000)

    def sleep_us(us):
        _time.sleep(us / 1000000)

try:
    from gc import mem_free
except ImportError:  # CPython: no fixed heap to report
    mem_free = None


def unload(*names):
    """Forget modules loaded on demand: once nothing else refers to them, their code and
    tables are garbage (on the board, .mpy bytecode lives in the heap)."""
    for n in names:
        if n in sys.modules:
            del sys.modules[n]
