"""The control tick's bookkeeping: no re-entry, overrun and worst-time accounting, failures contained."""
from compat import ticks_us, ticks_diff


class Ticker:
    """Base of the controller: tick() runs self._step() once per timer period and never
    raises; an exception in it counts in `errors` and goes to self._freeze(reason)."""

    def __init__(self, clock_ms, clock_us=ticks_us):
        self.clock_ms = clock_ms
        self.clock_us = clock_us  # only times the tick (worst_tick_us)
        self.ticks = 0
        self.overruns = 0
        self.errors = 0
        self.worst_tick_us = 0
        self._in_tick = False
        self._last_tick_ms = None

    def tick(self):
        """Timer callback body. Never raises, never re-enters."""
        if self._in_tick:
            self.overruns += 1
            return
        self._in_tick = True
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
            self._freeze("tick failed: %s" % type(e).__name__)
        self.ticks += 1
        dt = ticks_diff(self.clock_us(), t0)
        if dt > self.worst_tick_us:
            self.worst_tick_us = dt
        self._in_tick = False
