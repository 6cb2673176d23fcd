"""Heading hold and gyro turns: a target heading, a bounded turn correction per gait segment, falls.

The hold's per-tick work is integer arithmetic on preallocated state: the heading error (centi-
degrees) is summed every tick and averaged over the last cycle (the dualpod's rocking swings the
heading back and forth within a cycle); the correction moves in steps of QUANT, so the gait is
re-aimed (new foot points, float work) only when it changes by a step."""
import gait
import heading
from compat import const
from math import sqrt
from modes import IDLE, RELAXED, needs_imu
from walking import remember

BOUND = 4.0       # deg per step: the most the hold adds to (or takes from) a walk's turn
KP = 0.8          # share of the heading error the correction turns away over one cycle
KI = 0.05         # integral gain per segment (servo zero errors make a steady turn)
KD = 1.0          # cycles ahead the error is predicted from its rate (damps the hold)
SHORT_CYCLE_MS = 320  # a shorter cycle (a fast trot: 200 ms) corrects less per cycle, as much per
                      # second: the body and the servos lag the same time (else it oscillates)
QUANT = 0.5       # deg per step: the correction's resolution (1.7 units of a coxa servo)
TURN_W = 8.0      # deg per step at most while turning in place (the L/R keys' turn)
TRIM_DEG = 0.25   # a turn ends within this (gyro), else one more short turn ...
MAX_TRIMS = 3     # ... at most this many
_GAIN = const(10000)   # integer gains in 1/_GAIN
_Q = const(50)         # QUANT in centidegrees
_RING = const(8)       # segments per cycle at most (the crawl has 9 phases: its ring is the last 8)


def _clamp(v, b):
    return b if v > b else (-b if v < -b else v)


class Steer:
    """Owned by the controller: tick() every tick before the gait runs, asked() for every walk
    asked, begin() when the gait takes it, walk_done() when it ends, drop() when the robot stops."""

    def __init__(self, ctl, heading):
        self.ctl = ctl
        self.hd = heading
        self.hold = True      # `heading hold` (default) / `heading free`
        self.active = False   # correcting the walk under way
        self.target = 0       # heading units
        self.turn = None      # (target units, degrees asked or None, cycles) while turning in place
        self.trims = 0
        self.turning_walk = False  # this module is starting a turn's walk
        self.bound = BOUND
        self.c = 0.0          # the correction the gait walks with (deg per step)
        self._cq = 0          # the same in QUANT steps
        self._i = 0           # integral term, centidegrees x _GAIN
        self._kp = self._ki = self._kd = self._bnd = 0
        self._ep = self._seen = 0  # the last segment's mean error, segments seen
        self._half = 0        # half a segment's nominal turn (units)
        self._cdu = max(1, self.hd.full // 36000)  # heading units per centidegree
        self._acc = self._n = 0                     # this segment's error sum and ticks
        self._sums = [0] * _RING                    # ... of the last segments
        self._ns = [0] * _RING
        self._k = 0
        self._segs = 1
        self._x = self._y = self._w = 0.0
        self._d2 = 0.0        # gait.spread() of the walk as asked
        self._v = self._vs = self._vnext = 0.0  # speed as asked, as set, after a re-aim's segment
        self._key = None      # the walk whose correction bound was measured
        self._bounds = {}     # walk -> its correction bound (the last CHECKED_WALKS walks)
        self._first = True
        # Gaits keep the points they were given (the trot until each foot's next stance):
        # corrections rotate through three sets instead of overwriting the one in use.
        self._bufs = [([[0.0] * 3 for _ in range(4)], [[0.0] * 3 for _ in range(4)])
                      for _ in range(3)]
        self._buf = 0

    def engaged(self):
        return self.hd.ok and self.hd.calibrated

    def starting(self):
        """The hold is on and the IMU works, but its bias at rest is not measured yet."""
        return self.hold and self.hd.ok and not self.hd.calibrated

    def why_off(self):  # while not engaged()
        return self.hd.failure or "bias not measured yet"

    def holding(self):
        return self.hold and self.engaged()

    def tick(self):
        """From the controller's tick: read the IMU (bias while still, falls, failures), then
        correct the walk at a gait segment's start."""
        hd = self.hd
        if not hd.ok:
            return
        ctl = self.ctl
        m = ctl.mode
        ev = hd.update(ctl.motion is None and (m == IDLE or m == RELAXED))
        if ev:
            self.imu_event(ev)
        if self.active and ctl.torque:
            self.before_update()

    def asked(self, x, y, w, z, front, rear):
        """The controller validated walk x y w at lift z, its points front and rear (a phone walk
        ends a turn)."""
        if self.turn is not None and not self.turning_walk:
            self.turn = None  # the phone's walk takes over from a turn (or a heading trim)
        self._x, self._y, self._w = x, y, w
        if self.holding() and self.turn is None:
            key = (x, y, w, z, self.ctl.kin.version)
            if key != self._key:
                self._key = key
                b = self._bounds.get(key)
                if b is None:  # twice a walk's reach check: kept, as the walk's (walking.py)
                    b = gait.turn_envelope(self.ctl.kin, self.ctl.home, x, y, w, z, BOUND)
                    remember(self._bounds, key, b)
                self.bound = b
                self._d2 = gait.spread(front, rear)

    def speed_asked(self):
        """The walk's speed as asked (a correction speeds the feet up a little)."""
        g = self.ctl.gait
        return self._v if self.active and g.speed == self._vs else g.speed

    def begin(self, renew):
        """The gait took the asked walk (renew: a walk under way; its target is kept)."""
        if not self.holding() or self.turn is not None:
            self.active = False  # a turn walks its planned cycles, measured when they end
            return
        hd = self.hd
        g = self.ctl.gait
        if not (renew and self.active):
            self.target = hd.yaw
            self._i = 0
            self._first = True
            self._acc = self._n = self._k = self._seen = 0
            for k in range(_RING):
                self._sums[k] = self._ns[k] = 0
        self.c = self._vnext = 0.0  # the gait has just taken the walk as asked: correct it afresh
        self._cq = 0
        self._v = self._vs = g.speed
        cd = g.cycle_distance
        self._segs = min(_RING, g.segments)
        self._step = hd.units(self._w * cd / g.segments)
        self._half = self._step // 2
        self._kp = int(KP * _GAIN / cd)
        self._ki = int(KI * _GAIN / cd)
        self._kd = int(KD * self._segs * KP * _GAIN / cd)
        self._short = SHORT_CYCLE_MS * self.ctl.cfg.tick_hz // 1000  # ticks (no float: 7.99 -> 7)
        self._bnd = int(self.bound * 100)
        self.active = True

    def before_update(self):
        """Every tick: sum the heading error. At each gait segment start: advance the target by
        the nominal turn and correct the step from the error's mean over the last cycle."""
        g = self.ctl.gait
        if self.ctl.motion is not g:
            return
        hd = self.hd
        if not self._first:  # the error against mid-segment's nominal heading
            self._acc += hd.wrap(self.target + self._half - hd.yaw) // self._cdu
            self._n += 1
        if not g.segment_due():
            return
        k = self._k
        self._sums[k] = self._acc
        self._ns[k] = self._n
        self._k = (k + 1) % self._segs
        self._acc = self._n = 0
        if not self._first:
            self.target = hd.wrap(self.target + self._step)
        self._first = False
        tot = n = seen = 0
        for k in range(self._segs):
            tot += self._sums[k]
            n += self._ns[k]
            if self._ns[k]:
                seen += 1
        if not n:
            return
        e = tot // n  # centidegrees, the mean over the last cycle
        d = e - self._ep if self._seen > self._segs else 0  # its change since the last segment
        self._ep, self._seen = e, min(self._seen + 1, _RING + 1)
        p, i = e * self._kp + d * self._kd, e * self._ki
        cyc = n * g.segments // seen  # ticks a cycle takes (the ring may hold fewer segments)
        if cyc < self._short:
            p, i = p // self._short * cyc, i // self._short * cyc
        b = self._bnd * _GAIN
        self._i = _clamp(self._i + i, b)
        c = _clamp((p + self._i) // _GAIN, self._bnd)
        q = self._cq
        if c > q * _Q + _Q * 3 // 4 or c < q * _Q - _Q * 3 // 4:  # past a step, with hysteresis
            self._cq = (c + _Q // 2) // _Q
            self._apply(g, self._w + self._cq * QUANT)
        elif self._vnext:  # the segment after a re-aim: back to the speed its points need
            if g.speed == self._vs:
                self._vs = self._vnext
                g.set_speed(self._vs)
            self._vnext = 0.0

    def _apply(self, g, w):
        """The gait walks with turn w from its next segment (foot points into a free buffer).

        The turn lengthens the feet's lines a little; the feet move that much faster so the
        phases keep their ticks (a 4.0-tick swing would take 5: the walk 10 % slower). The first
        segment of a phase gait walks from the old points to the new (longer lines still)."""
        self.c = w - self._w
        self._buf = (self._buf + 1) % 3
        front, rear = self._bufs[self._buf]
        gait.walk_points(self.ctl.home, self._x, self._y, w, front, rear)
        if g.speed != self._vs:
            self._v = g.speed  # `speed` or a key speed changed it meanwhile
        l2 = g.lift * g.lift
        vs = self._speed(gait.spread(front, rear), l2)
        pts = getattr(g, "points", None)
        self._vnext = 0.0
        if pts is not None:  # a phase gait's next segment goes from the old points to these
            vt = self._speed(max(gait.spread(front, pts[2]), gait.spread(pts[1], rear)), l2)
            if vt > vs:
                self._vnext, vs = vs, vt  # ... and the one after at the speed these need
        self._vs = vs
        g.set_maneuver(front, rear, g.lift, vs)

    def _speed(self, d2, l2):
        """The asked speed times a foot line's growth (squared: d2, the lift's l2) over the walk
        as asked's, the swing's or the stance's, so that the phases keep their ticks."""
        d0 = self._d2
        k = max((d2 + l2) / (d0 + l2) if d0 + l2 > 0 else 1.0, d2 / d0 if d0 > 0 else 1.0)
        return self._v * sqrt(k) if k > 1 else self._v

    def remaining(self):
        hd = self.hd
        return hd.degrees(hd.wrap(self.turn[0] - hd.yaw))

    def start_turn(self, deg, speed):
        """`turn DEG`: an error text, or None once the turn started."""
        if not self.engaged():
            return needs_imu("turn", self.why_off())
        hd = self.hd
        self.turn = (hd.wrap(hd.yaw + hd.units(deg)), deg, 0)
        self.trims = 0
        self.turn_speed = speed
        return self._turn_walk(deg)

    def _turn_walk(self, deg):
        """Whole cycles at most TURN_W per step that turn `deg` as planned (the gait closes its
        last step exactly); what slip takes away is measured after and turned again."""
        cd = self.ctl.gait.cycle_distance
        cycles = int(abs(deg) / (cd * TURN_W)) + 1
        self.turning_walk = True
        try:
            self.ctl.walk(0.0, 0.0, deg / (cd * cycles), self.ctl.cfg.step_lift, self.turn_speed,
                          cycles)
        except Exception as e:  # Refused: unreachable, or the robot cannot walk now
            self.turn = None
            return str(e)
        finally:
            self.turning_walk = False
        return None

    def walk_done(self, normal):
        """The gait finished (normal: not stopped), from the controller's plan(), between ticks.
        True when this module goes on (one more trim) or sent the notice: a held walk that ended
        normally off its target and a `turn` short of its own are turned in place until the
        gyro agrees (at most MAX_TRIMS short turns). A stopped walk gets no trim."""
        g = self.ctl.gait
        if not normal:
            self.active = False
            self.turn = None
            return False
        if self.active and not self._first:
            self.target = self.hd.wrap(self.target + self._step)  # the last segment's turn
        if self.active and self.turn is None and self.ctl.pending_walk is None:
            self.turn = (self.target, None, g.cycles_done)
            self.trims = 0
            self.turn_speed = g.speed
        self.active = False
        if self.turn is None:
            return False
        r = self.remaining()
        if abs(r) > TRIM_DEG and self.trims < MAX_TRIMS and self.engaged():
            self.trims += 1
            if self._turn_walk(r) is None:
                return True
        turn = self.turn
        self.turn = None
        if turn[1] is None:
            self.ctl.walk_done(turn[2])
        else:
            self.ctl.notify("turn done: %.1f of %.1f deg (gyro)" % (turn[1] - r, turn[1]))
        return True

    def drop(self):
        """Stop correcting (IMU failed, heading free, the robot stopped): the walk goes on as asked."""
        if self.turn is not None:
            self.turn = None
            if self.ctl.motion is self.ctl.gait:
                self.ctl.gait.stop()
        if self.active and self._cq and self.ctl.motion is self.ctl.gait:
            self._apply(self.ctl.gait, self._w)  # back to the walk as asked
            self.ctl.gait.set_speed(self._v)
        self.active = False
        self.c, self._cq = 0.0, 0

    # ---- the IMU's events and the phone's commands ------------------------------------

    def imu_event(self, ev):
        """From the tick: the IMU just failed (open loop from here) or the robot fell."""
        ctl = self.ctl
        if ev == heading.FELL:
            if ctl.torque:
                ctl.relax()
                ctl.faults_reported += 1
                ctl.notify("fault: fell over (torque off)")
            return
        was = self.active or self.turn is not None
        self.drop()
        ctl.notify("warning: imu %s: heading hold off, open loop%s" % (
            self.hd.failure, " (the walk goes on)" if was else ""))

    def set_hold(self, on):
        """`heading hold|free` -> None, or why the hold cannot be on."""
        if not on:
            self.hold = False
            self.drop()
            return None
        if not self.engaged():
            return needs_imu("heading hold", self.why_off())
        self.hold = True
        return None

    def status_text(self):
        """What `status` adds: the heading and the hold, when the IMU works."""
        hd = self.hd
        if not hd.ok:
            return ""
        return " heading=%.1f hold=%s" % (hd.degrees(hd.yaw), self._hold_word())

    def _hold_word(self):
        return "on" if self.holding() else ("starting" if self.starting() else "off")

    def report(self):
        """`imu`: present, bias, heading, tilt, errors, and the hold."""
        t = self.hd.report()
        return t + (" hold=" + self._hold_word() if self.hd.ok else "")
