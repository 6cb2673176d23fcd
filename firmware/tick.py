"""The control tick's bookkeeping: no re-entry, overrun and worst-time accounting, failures contained."""
from compat import ticks_us, ticks_diff


class Ticker:
    """Base of the controller: tick() runs self._step() once per timer period and never
    raises, re-enters or stays stuck. An exception in it (MemoryError included) counts in
    `errors` and goes to self._hold(exception class), which must not allocate and sets
    self.failed when a notice is due; the notice is built later, from the main loop, by
    report_failure() (a full heap cannot build it inside the tick)."""

    def __init__(self, clock_ms, clock_us=ticks_us):
        self.clock_ms = clock_ms
        self.clock_us = clock_us  # only times the tick (worst_tick_us)
        self.ticks = 0
        self.overruns = 0
        self.errors = 0
        self.worst_tick_us = 0
        self.failed = None  # exception class of a failed tick whose notice is still to be sent
        self._in_tick = False
        self._last_tick_ms = None

    def tick(self):
        """Timer callback body."""
        if self._in_tick:
            self.overruns += 1
            return
        self._in_tick = True
        try:
            t0 = self.clock_us()
            now = self.clock_ms()
            if self._last_tick_ms is not None:
                # A soft timer drops ticks silently when the schedule queue is full.
                gap = ticks_diff(now, self._last_tick_ms) * self.cfg.tick_hz // 1000
                if gap > 1:
                    self.overruns += gap - 1
            self._last_tick_ms = now
            try:
                self._step()
            except Exception as e:  # noqa: BLE001 - the tick must survive anything
                self.errors += 1
                self._hold(type(e))  # a class: naming it allocates nothing
            self.ticks += 1
            dt = ticks_diff(self.clock_us(), t0)
            if dt > self.worst_tick_us:
                self.worst_tick_us = dt
        except Exception:  # noqa: BLE001 - the bookkeeping or the hold failed too: still alive
            self.errors += 1
            self.ticks += 1
        finally:
            self._in_tick = False  # whatever happened, the next tick runs

    def report_failure(self):
        """From the main loop: send the notice of a failed tick, if one is due; on failure
        (no heap yet) it stays due for the next call."""
        kind = self.failed
        if kind is None:
            return
        self.failed = None
        try:
            self._failure_notice(kind.__name__)
        except Exception:  # noqa: BLE001
            self.failed = kind
