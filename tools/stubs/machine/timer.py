"""machine.Timer as the stm32 soft timer: callbacks scheduled on due periods, run at bytecode boundaries.

Board mode (clock.install()): periods fall due on the virtual clock, even while the CPU is busy
(queued up to the scheduler's depth, then run back to back at the next boundary or wait).
force_at(uart_id, k): the due callback also runs at the k-th call on that UART (0-based), just
before the call: a tick inside a main-loop bus transaction, at a chosen point. Outside board mode
nothing fires by itself: tests and the simulator call fire()."""
from .clock import CLOCK

_PERIODIC = 1
SCHED_DEPTH = 8  # MICROPY_SCHEDULER_DEPTH: more due periods than this are dropped


class Timer:
    ONE_SHOT = 0
    PERIODIC = _PERIODIC
    instances = {}
    forced = None  # (uart id, call index) of force_at
    bus_calls = {}  # uart id -> calls counted since force_at/reset

    def __init__(self, id=-1, mode=_PERIODIC, freq=None, period=None, callback=None, **kw):
        self.id = id
        self.fired = 0
        self.dropped = 0   # due periods lost to a full scheduler queue
        self.late_us = []  # board mode: how late each run started after its period fell due
        Timer.instances[id] = self
        self.init(mode=mode, freq=freq, period=period, callback=callback)  # pending, due times
        if callback is None and freq is None and period is None:
            self.running = False  # made, not started (as machine.Timer() on the board)

    def init(self, mode=_PERIODIC, freq=None, period=None, callback=None, **kw):
        self.mode = mode
        self.freq = freq
        self.period = period
        self.callback = callback
        self.running = True
        self.pending = 0   # due periods not run yet (board mode)
        self._due_at = []
        self.due_us = CLOCK.now_us + self.period_us()

    def period_us(self):
        ms = self.period if self.period else (1000 // self.freq if self.freq else 0)
        return int(ms) * 1000

    def deinit(self):
        self.running = False
        self.pending = 0
        self._due_at = []

    def fire(self):
        """Test hook: one timer expiry; returns whether the callback ran."""
        if not self.running or self.callback is None:
            return False
        if self.mode == Timer.ONE_SHOT:
            self.running = False
        self.fired += 1
        was = CLOCK.in_callback
        CLOCK.in_callback = True
        try:
            self.callback(self)
        finally:
            CLOCK.in_callback = was
        return True

    # ---- board mode ------------------------------------------------------------------

    def _fall_due(self, now_us):
        p = self.period_us()
        if not self.running or self.callback is None or not p:
            return
        while self.due_us <= now_us:
            if self.pending < SCHED_DEPTH:
                self.pending += 1
                self._due_at.append(self.due_us)
            else:
                self.dropped += 1
            self.due_us += p
            if self.mode == Timer.ONE_SHOT:
                self.running = False
                break

    def _run_pending(self):
        while self.pending and self.callback is not None:
            self.pending -= 1
            self.late_us.append(CLOCK.now_us - self._due_at.pop(0))
            if self.mode != Timer.ONE_SHOT:
                self.running = True
            self.fire()


def _busy(now_us):
    for t in list(Timer.instances.values()):
        t._fall_due(now_us)


def _runner():
    for t in list(Timer.instances.values()):
        t._run_pending()


def force_at(uart_id, k):
    """Run every timer's callback once at the k-th call on UART uart_id from now (None: off)."""
    Timer.forced = None if uart_id is None else (uart_id, k)
    Timer.bus_calls.clear()


def bus_call(uart_id):
    """Called by the UART stub at the start of each of its calls: the forced tick, if due."""
    n = Timer.bus_calls.get(uart_id, 0)
    Timer.bus_calls[uart_id] = n + 1
    f = Timer.forced
    if f is not None and f[0] == uart_id and f[1] == n and not CLOCK.in_callback:
        Timer.forced = None
        for t in list(Timer.instances.values()):
            if t.running and t.callback is not None:
                t.fire()


def delete_all():
    """Soft reset: every Python timer is gone."""
    for t in list(Timer.instances.values()):
        t.deinit()
    Timer.instances.clear()


def reset():
    Timer.instances.clear()
    Timer.forced = None
    Timer.bus_calls.clear()


CLOCK.busy.append(_busy)
CLOCK.runners.append(_runner)
