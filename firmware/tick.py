"""The control tick's bookkeeping: no re-entry, honest overrun and worst-time accounting, failures contained."""
from compat import const, ticks_ms, ticks_us, ticks_add, ticks_diff

# The stm32 soft timer queues the periods it missed and then runs them back to back.
LATE_US = const(2000)   # a tick that starts more than this after its slot is late (1 ms timer + scheduler)
BURST_US = const(1000)  # a callback this soon after the previous one ended was queued behind it...
SOON_NUM = const(3)     # ...and is a catch-up when it also starts less than 3/4 of a period
SOON_DEN = const(4)     # after the last tick played: counted, not played (the motion never jumps)


class Ticker:
    """Base of the controller: tick() runs self._step() once per timer period and never
    raises, re-enters or stays stuck. An exception in it (MemoryError included) counts in
    `errors` and goes to self._hold(exception class), which must not allocate and sets
    self.failed when a notice is due; the notice is built later, from the main loop, by
    report_failure() (a full heap cannot build it inside the tick).

    `overruns` counts every period whose tick did not run on time: a tick that starts late,
    or ends past its period (counted once), each period passed without a tick, and each queued
    catch-up skipped beyond those. `worst_tick_us` is the longest tick, bus write and health
    read included, on clock_us (the board's ticks_us: one clock for the whole schedule)."""

    def __init__(self, clock_ms, clock_us=ticks_us):
        self.clock_ms = clock_ms
        # A fake millisecond clock without its microsecond one (tests that tick by hand): time it
        # on that clock x 1000, which cannot tell a queued catch-up from the next tick.
        self._burst_us = BURST_US
        if clock_us is ticks_us and clock_ms is not ticks_ms:
            clock_us = self._fake_us
            self._burst_us = 0
        self.clock_us = clock_us
        self.ticks = 0
        self.overruns = 0
        self.errors = 0
        self.worst_tick_us = 0
        self.failed = None  # exception class of a failed tick whose notice is still to be sent
        self._in_tick = False
        self._hz = 0           # rate of the schedule below (a new rate re-arms the timer)
        self._due_us = 0       # when the next tick is due
        self._played_us = 0    # start of the last tick played
        self._end_us = 0       # end of the last callback
        self._owed = 0         # periods counted as missed whose queued callbacks may still come
        self._last_tick_ms = None  # clock_ms at the start of the last tick's period (the planner's)

    def _fake_us(self):
        return self.clock_ms() * 1000

    def tick(self):
        """Timer callback body."""
        if self._in_tick:
            self.overruns += 1
            return
        self._in_tick = True
        try:
            t0 = self.clock_us()
            late = self._schedule(t0)
            if late < 0:
                self._end_us = self.clock_us()
                return
            # when this tick's period began, for the planner's lead (its slot, unless it was late)
            self._last_tick_ms = ticks_add(self.clock_ms(), 0 if late > LATE_US else -(late // 1000))
            try:
                self._step()
            except Exception as e:  # noqa: BLE001 - the tick must survive anything
                self.errors += 1
                self._hold(type(e))  # a class: naming it allocates nothing
            self.ticks += 1
            end = self.clock_us()
            self._end_us = end
            dt = ticks_diff(end, t0)
            if dt > self.worst_tick_us:
                self.worst_tick_us = dt
            if late > LATE_US or late + dt > 1000 * (1000 // self._hz):
                self.overruns += 1  # started late, or ran past its period
        except Exception:  # noqa: BLE001 - the bookkeeping or the hold failed too: still alive
            self.errors += 1
            self.ticks += 1
        finally:
            self._in_tick = False  # whatever happened, the next tick runs

    def _schedule(self, t0):
        """Place the callback starting at t0 on the timer's periods -> -1 for a queued catch-up
        (counted, not played), else how late it starts after its period's slot (us)."""
        hz = self.cfg.tick_hz
        period = 1000 * (1000 // hz)  # the soft timer's period is whole milliseconds
        if hz != self._hz:  # first tick, or the timer was re-armed at a new rate
            self._hz = hz
            self._due_us = t0
            self._owed = 0
        elif ticks_diff(t0, self._end_us) < self._burst_us and \
                ticks_diff(t0, self._played_us) * SOON_DEN < period * SOON_NUM:
            if self._owed:
                self._owed -= 1
            else:
                self.overruns += 1
            return -1
        late = ticks_diff(t0, self._due_us)
        if late < 0:  # early: the last tick was late, or the schedule lags the timer's
            late = 0
            self._due_us = t0
        missed = late // period  # whole periods that passed without a tick
        self.overruns += missed
        self._owed = missed
        late -= missed * period
        # Past a late tick the timer's phase is unknown: the next is due a period after this one.
        due = t0 if late > LATE_US else ticks_add(self._due_us, missed * period)
        self._due_us = ticks_add(due, period)
        self._played_us = t0
        return late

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
