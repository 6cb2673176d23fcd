"""Trot gait: diagonal pairs on a phase clock, overlapping stances, shaped swings, ramped stops."""
from gait import HOME, FRONT, REAR
from trot_clock import TrotClock, DUTY

PAIRS = ((0, 2), (1, 3))  # diagonal pairs, half a cycle apart


class Trot(TrotClock):
    """Continuous diagonal trot; implements the gait protocol (see gaits.py).

    `speed` is the stance foot speed in the body frame, so a straight walk moves the body at
    `speed` (slower when the swing's floor stretches the stance; timing in trot_clock.py).
    The body travels stride / duty per cycle: cycle_distance = 2 cycle / stance.

    Every foot sits on its line P = H + a E + u D: H its default point,
    D = (front - rear) / 2, E = (front + rear) / 2 - H (non-zero only when turning),
    u = +1 / -1 at the front / rear point. The amplitude a ramps 0 -> 1 over the first cycle
    and 1 -> 0 over the last (together one cycle's distance); stance feet all move u by
    -2 a / stance per tick, so the planted feet move together. u is exact: an integer in
    units of 1 / (R stance), R = ramp ticks. A swing is planned at lift-off: it lands where
    the next stance is centred on the default point (or ends on it, when the ramp ends in
    that stance), easing horizontally by (1 - cos pi g) / 2 with g = s rescaled from
    [SWING_HOLD, 1 - SWING_EARLY] to [0, 1], lifted by lift sin(pi s).

    Each tick the trot hands its feet to the trajectory as one-tick moves (traj.jump and
    traj.shift: what set_target(..., ticks=1) does without its 7 floats per foot);
    traj.advance() moves them and reports them moved, so the controller's IK path is
    unchanged. A new maneuver, speed, lift or duty is timed at the next cycle start; each
    foot takes its new line at its next lift-off."""

    name = "trot"
    segments = 1  # a new maneuver is timed at the next cycle start
    # Servo speed feed-forward (see servo_out.ServoOut.send): off, because in the twin servos sent
    # exactly "arrive by the next tick" trail their goals by ~3 deg and the trot loses 30 % of
    # its stride; with 0 (full speed) it covers its 4 steps per cycle.
    feed_forward = False

    def __init__(self, traj, home):
        TrotClock.__init__(self, home)
        self.traj = traj
        self.home = home
        self.duty = DUTY
        self.lifted = [False] * 4
        self.where = [HOME] * 4
        self.active = False
        self.cycles = 0
        self.cycles_done = 0
        self.stopping = False
        self.cycle_distance = 2 / DUTY
        self.lift = 0.0
        self.speed = 1.0
        self._hz = [home[i][2] for i in range(4)]
        # the maneuver being set up and the one in force (per leg, horizontal)
        self._new = None
        self._front = list(home)
        self._dx = [0.0] * 4
        self._dy = [0.0] * 4
        self._ex = [0.0] * 4
        self._ey = [0.0] * 4
        self._stride = 0.0
        # each foot's own line (taken at its lift-off) and its swing
        self._odx = [0.0] * 4
        self._ody = [0.0] * 4
        self._oex = [0.0] * 4
        self._oey = [0.0] * 4
        self._of = list(home)     # own front point
        self._turn = [False] * 4  # own E non-zero
        self._bx = [h[0] for h in home]
        self._by = [h[1] for h in home]
        self._lx = [0.0] * 4
        self._ly = [0.0] * 4
        self._sx = [0.0] * 4
        self._sy = [0.0] * 4
        # pair state
        self._u = [0, 0]              # position on the line, units of 1 / _U
        self._swinging = [False, False]
        self._resting = [False, False]
        self._final = [False, False]
        self._exact = [True, True]    # next stance tick computes from u (else adds _vx, _vy)
        self._vx = [0.0] * 4          # stance step per tick at full amplitude
        self._vy = [0.0] * 4
        self._kv = -1.0

    # ---- interface of gait.PhaseGait ---------------------------------------------------

    def start(self, front, rear, lift, speed, cycles):
        """Begin trotting from the default stance; cycles = 0 trots until stopped."""
        self.set_maneuver(front, rear, lift, speed)
        self._install()
        self._retime()
        for i in range(4):
            self._adopt(i)
            self.lifted[i] = False
            self.where[i] = HOME
        self._u[0] = self._u[1] = 0
        for k in range(2):
            self._swinging[k] = self._resting[k] = self._final[k] = False
            self._exact[k] = True
        self._R = self._n_c  # the ramps take the first cycle's length
        self._U = self._R * self._n_st
        self._inv_U = 1 / self._U
        self._tick = self._t = self._cycle_T = self._c = 0
        self._a = 0.0
        self._new_maneuver()
        self._stop_T = -1
        self.cycles = cycles
        self.cycles_done = 0
        self.stopping = False
        self.active = True

    def set_maneuver(self, front, rear, lift, speed):
        """New front/rear points, lift and speed; timed at the next cycle start."""
        self._new = (front, rear)
        self.lift = lift
        self.speed = speed
        self._pending = True

    def update(self):
        """Call once per tick before the trajectory advances. False once all feet are home."""
        if not self.active:
            return False
        if self._t == 0:
            self._new_cycle()
        T = self._tick
        c = self._level(T, self._stop_T, self._stop_c)
        changed = c != self._c
        if changed:
            self._c = c
            self._a = c / self._R
        self._replay(c, changed)
        if (self.stopping and c == 0 and not changed and self._u[0] == 0 and self._u[1] == 0
                and not self._swinging[0] and not self._swinging[1]):
            self.active = False
            for i in range(4):
                self.lifted[i] = False
                self.where[i] = HOME
            return False
        self._drive(0, self._t, c, changed)
        self._drive(1, (self._t - self._half) % self._n_c, c, changed)
        self._tick = T + 1
        self._t += 1
        if self._t == self._n_c:
            self._t = 0
        return True

    # ---- per tick ---------------------------------------------------------------------

    def _drive(self, k, p, c, changed):
        """Move pair k's feet for this tick; p = its phase tick (swing first, then stance)."""
        legs = PAIRS[k]
        traj = self.traj
        n_sw = self._n_sw
        if p < n_sw:
            if p == 0:
                self._lift_off(k)
            if self._resting[k]:
                return
            e = self._ease[p]
            zt = self._zt
            lx = self._lx
            ly = self._ly
            sx = self._sx
            sy = self._sy
            for i in legs:  # an axis the swing does not cross is not summed (a float each)
                traj.jump(i, lx[i] + sx[i] * e if sx[i] else lx[i],
                          ly[i] + sy[i] * e if sy[i] else ly[i], zt[i][p])
            if p == n_sw - 1:
                self._swinging[k] = False
            return
        first = p == n_sw
        if first:
            for i in legs:
                self.lifted[i] = False
                self.where[i] = HOME if self._final[k] else REAR
        if c == 0 and not changed and not first:
            return  # nothing moves
        u = self._u[k] - 2 * c
        exact = changed or first or self._exact[k]
        if u < -self._U:
            u = -self._U  # only after a retime shortened the stance
            exact = True
        self._u[k] = u
        self._exact[k] = u == -self._U
        if not exact:  # steady stride: one float per coordinate
            vx = self._vx
            vy = self._vy
            for i in legs:
                traj.shift(i, vx[i], vy[i])
            return
        uf = u * self._inv_U
        steady = c == self._R
        bx = self._bx
        by = self._by
        dx = self._odx
        dy = self._ody
        for i in legs:
            if changed or first:  # the line's base moves with the amplitude when turning
                h = self.home[i]
                if self._turn[i]:
                    bx[i] = h[0] + self._a * self._oex[i]
                    by[i] = h[1] + self._a * self._oey[i]
                else:
                    bx[i] = h[0]
                    by[i] = h[1]
            traj.jump(i, bx[i] + uf * dx[i] if dx[i] else bx[i],
                      by[i] + uf * dy[i] if dy[i] else by[i], self._hz[i])
            if steady:
                self._vx[i] = self._kv * dx[i]
                self._vy[i] = self._kv * dy[i]

    def _lift_off(self, k):
        """Plan pair k's swing: where its next stance starts, and whether it must move."""
        legs = PAIRS[k]
        T = self._tick
        first = T + self._n_sw  # first stance tick
        last = T + self._n_c - 1
        stop_T, stop_c = self._stop_plan()
        R = self._R
        if stop_T < 0 and first >= R - 1:
            total = R * self._n_st  # steady: a full stride
            final = False
        else:
            total = 0
            for tau in range(first, last + 1):
                total += self._level(tau, stop_T, stop_c)
            final = self._level(last, stop_T, stop_c) == 0
        # centred on the default point, or ending on it when the ramp ends in this stance
        u_td = 2 * total if final else total
        pos, home = self.traj.pos, self.home
        rest = u_td == 0 and self._u[k] == 0
        for i in legs:
            p, h = pos[i], home[i]
            if p[0] != h[0] or p[1] != h[1] or p[2] != h[2]:
                rest = False
        self._final[k] = final
        self._resting[k] = rest
        if rest:  # home already and no stride to come: stay down
            return
        self._u[k] = u_td
        lev = self._level(first - 1, stop_T, stop_c)
        steady = lev == R and u_td == self._U  # lands on the front point
        if not steady:
            a_td = lev / R
            uf = u_td * self._inv_U
        for i in legs:
            self._adopt(i)
            p = pos[i]
            self._lx[i] = p[0]
            self._ly[i] = p[1]
            if steady:
                f = self._of[i]
                self._sx[i] = f[0] - p[0]
                self._sy[i] = f[1] - p[1]
            else:
                h = home[i]
                self._sx[i] = h[0] + a_td * self._oex[i] + uf * self._odx[i] - p[0]
                self._sy[i] = h[1] + a_td * self._oey[i] + uf * self._ody[i] - p[1]
            self.lifted[i] = True
            self.where[i] = HOME if final else FRONT
        self._swinging[k] = True

    # ---- at a cycle start -------------------------------------------------------------

    def _new_cycle(self):
        if self._tick > 0 and not self.stopping:
            self.cycles_done += 1
            if self.cycles and self.cycles_done >= self.cycles:
                self._stop_at(self._tick)
        self._cycle_T = self._tick
        if self.stopping:
            return  # the ramp-down was planned with this timing: keep it
        tm = self._timed
        if (tm[0] != self.speed or tm[1] != self.lift or tm[2] != self.duty
                or tm[3] != self.traj.period):
            self._pending = True
        self._settled += 1
        if self._pending:
            self._new_maneuver()
            self._install()
            old = self._U
            self._retime()
            self._U = self._R * self._n_st
            self._inv_U = 1 / self._U
            for k in range(2):
                self._u[k] = self._u[k] * self._U // old
                self._exact[k] = True

    def _install(self):
        """Take the maneuver set by set_maneuver: per-leg half stride D and mid-line offset E."""
        if self._new is None:
            return
        front, rear = self._new
        self._new = None
        self._front = front
        home = self.home
        stride2 = 0.0
        for i in range(4):
            f, r, h = front[i], rear[i], home[i]
            dx, dy = (f[0] - r[0]) / 2, (f[1] - r[1]) / 2
            self._dx[i], self._dy[i] = dx, dy
            self._ex[i] = (f[0] + r[0]) / 2 - h[0]
            self._ey[i] = (f[1] + r[1]) / 2 - h[1]
            stride2 = max(stride2, 4 * (dx * dx + dy * dy))
        self._stride = stride2 ** 0.5

    def _adopt(self, i):
        """Foot i takes the maneuver in force for its next stance (at lift-off)."""
        self._of[i] = self._front[i]
        self._odx[i], self._ody[i] = self._dx[i], self._dy[i]
        self._oex[i], self._oey[i] = self._ex[i], self._ey[i]
        self._turn[i] = abs(self._ex[i]) + abs(self._ey[i]) > 1e-9

