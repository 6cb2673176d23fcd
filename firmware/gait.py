"""Walk geometry and the phase gaits: front/rear foot points, walk validation, dualpod and crawl."""
from math import cos, sin, pi, sqrt
from reach import height, mask, plane
from replay import PhaseReplay
from trajectory import ticks_for

_RAD = pi / 180

# Where a foot is headed in a phase: its default (home), front or rear point.
HOME = 0
FRONT = 1
REAR = 2
DOWN = 0
LIFT = 1
HOLD = None


def walk_points(default_feet, x, y, w_deg, front=None, rear=None):
    """Front and rear foot points (thesis 3.3.5.1), new lists or written into front/rear.

    Each default foot is rotated about the body centre by +w and translated by +(x, y)
    for the front point, by -w and -(x, y) for the rear point. x forward, y left,
    w > 0 turns left (counter-clockwise)."""
    w = w_deg * _RAD
    c, s = cos(w), sin(w)
    if front is None:
        front = [[0.0] * 3 for _ in default_feet]
        rear = [[0.0] * 3 for _ in default_feet]
    for i in range(len(default_feet)):
        p, f, r = default_feet[i], front[i], rear[i]
        f[0], f[1], f[2] = c * p[0] - s * p[1] + x, s * p[0] + c * p[1] + y, p[2]
        r[0], r[1], r[2] = c * p[0] + s * p[1] - x, -s * p[0] + c * p[1] - y, p[2]
    return front, rear


def distance(p, q):
    """Euclidean distance of two points."""
    d0, d1, d2 = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    return sqrt(d0 * d0 + d1 * d1 + d2 * d2)


def check_segment(kin, leg, a, b, samples=8):
    """Reason code of the first unreachable point on the segment a -> b (ends included)."""
    g = kin.region[leg] if kin.region is not None else None
    if g is not None and mask(g, a[0], a[1], a[2]) & mask(g, b[0], b[1], b[2]):
        return 0  # both ends in one of the leg's reach regions: so is every point between
    return sampled(kin, leg, a, b, samples)


def sampled(kin, leg, a, b, samples=8):
    """check_segment by samples only: samples + 1 points, a + (b - a) i / samples."""
    a0, a1, a2 = a[0], a[1], a[2]
    d0, d1, d2 = b[0] - a0, b[1] - a1, b[2] - a2
    for i in range(samples + 1):
        f = i / samples  # each point as a + (b - a) f, no list: every float is a heap object
        code = kin.check_point(leg, a0 + d0 * f, a1 + d1 * f, a2 + d2 * f)
        if code:
            return code
    return 0


def _lifted(p, lift):
    return [p[0], p[1], p[2] + lift]


# The segments any gait may drive a foot along, between its points (home, front, rear, home
# lifted, front lifted): start, stance, swing, put-down and the closing half-step.
_SEGMENTS = ((0, 2), (0, 4), (1, 2), (2, 4), (4, 1), (2, 3), (1, 3), (3, 0), (1, 0))


def check_walk(kin, home, front, rear, lift):
    """(leg, reason code) of the first unreachable foot path of a walk, or None.

    Every segment any gait may drive a foot along is checked (sampled unless its ends share a
    reach region: the same answer, found without the samples)."""
    regions = kin.region
    for leg in range(len(home)):
        h, f, r = home[leg], front[leg], rear[leg]
        g = regions[leg] if regions is not None else None
        if g is not None:
            hz, fz = h[2] + lift, f[2] + lift  # the lifted points
            if (plane(g, h[0], h[1]) & plane(g, f[0], f[1]) & mask(g, r[0], r[1], r[2]) & height(g, h[2])
                    & height(g, f[2]) & height(g, hz) & height(g, fz)):
                continue  # the leg's five points in one region: so is each segment between them
        pts = (h, f, r, _lifted(h, lift), _lifted(f, lift))
        m = [mask(g, p[0], p[1], p[2]) for p in pts] if g is not None else _NONE
        for i, j in _SEGMENTS:
            if not m[i] & m[j]:
                code = sampled(kin, leg, pts[i], pts[j])
                if code:
                    return leg, code
    return None


_NONE = (0,) * 5


# Phase tables: per leg (where, lift) or HOLD. Dualpod: thesis 3.3.4, pairs {0, 2}, {1, 3}.
DUALPOD_PHASES = (
    ((FRONT, LIFT), (REAR, DOWN), (FRONT, LIFT), (REAR, DOWN)),   # 0: 0,2 swing; 1,3 stance
    ((FRONT, DOWN), (REAR, DOWN), (FRONT, DOWN), (REAR, DOWN)),   # 1: 0,2 put down
    ((REAR, DOWN), (FRONT, LIFT), (REAR, DOWN), (FRONT, LIFT)),   # 2: 0,2 stance; 1,3 swing
    ((REAR, DOWN), (FRONT, DOWN), (REAR, DOWN), (FRONT, DOWN)),   # 3: 1,3 put down
)

CRAWL_ORDER = (0, 2, 1, 3)  # right front, left rear, left front, right rear


def _crawl_phases():
    phases = []
    for leg in CRAWL_ORDER:
        for lift in (LIFT, DOWN):
            phases.append(tuple((FRONT, lift) if i == leg else HOLD for i in range(4)))
    phases.append(((REAR, DOWN),) * 4)
    return tuple(phases)


CRAWL_PHASES = _crawl_phases()


def spread(front, rear):
    """The longest front-to-rear foot line, squared (it times the gait's phases)."""
    m = 0.0
    for i in range(len(front)):
        f, r = front[i], rear[i]
        dx, dy = f[0] - r[0], f[1] - r[1]  # (each difference once: every float is a heap object)
        d = dx * dx + dy * dy
        if d > m:
            m = d
    return m


def turn_envelope(kin, home, x, y, w, z, bound):
    """The largest turn correction (deg, bound halved until it fits, else 0) that keeps walk
    x y w at lift z reachable both ways."""
    b = bound
    while b >= 0.5:
        ok = True
        for s in (b, -b):
            if not -30 <= w + s <= 30:
                ok = False
                break
            front, rear = walk_points(home, x, y, w + s)
            if check_walk(kin, home, front, rear, z):
                ok = False
                break
        if ok:
            return b
        b *= 0.5
    return 0.0


class PhaseGait:
    """Steps through a cyclic phase table; a phase starts when every foot has arrived.
    Implements the gait protocol (see gaits.py).

    Stance feet of a phase are synchronised (same tick count) so the planted feet move
    together; swing feet move at the commanded speed."""

    name = "?"
    feed_forward = False  # servo moving speed from the motion (see servo_out.ServoOut.send)
    phases = ()
    cycle_distance = 4  # body travel per cycle in units of the step (x, y, w)

    def __init__(self, traj, home):
        self.traj = traj
        self.home = home
        self.where = [HOME] * len(home)
        self.lifted = [False] * len(home)
        self.active = False
        self.phase = -1
        self.cycles = 0
        self.cycles_done = 0
        self.stopping = False
        self.closing = ()
        self.close_index = 0
        self.segments = len(self.phases)  # maneuver changes take effect per phase
        self.replay = PhaseReplay()  # the servo values of each phase, for its repeats

    def segment_due(self):
        """True when this tick's update() begins a phase (reading the maneuver)."""
        return self.active and not self.closing and not self.stopping and self.traj.done()

    def start(self, front, rear, lift, speed, cycles):
        """Begin walking from the default stance; cycles = 0 walks until stopped."""
        self.set_maneuver(front, rear, lift, speed)
        self.where = [HOME] * len(self.home)
        self.lifted = [False] * len(self.home)
        self.cycles = cycles
        self.cycles_done = 0
        self.phase = -1
        self.closing = ()
        self.stopping = False
        self.active = True

    def set_maneuver(self, front, rear, lift, speed):
        """New front/rear points; they take effect at the next phase."""
        self.points = (self.home, front, rear)
        self.lift = lift
        self.speed = speed
        self._plan = {}
        self.replay.clear()

    def set_speed(self, speed):
        """New foot speed from the next phase on."""
        self.speed = speed
        self._plan = {}
        self.replay.clear()

    def set_cycles(self, cycles):
        """End after `cycles` more cycles from now (0: walk until stopped)."""
        self.cycles = self.cycles_done + cycles if cycles else 0

    def stop(self):
        """Finish the phase, put the feet down, close the step onto the default points."""
        self.stopping = True

    def hurry(self, speed):
        """A quick stop: the step under way and the closing at `speed` at least -> the gait
        steps to run per tick (1: each is a trajectory tick)."""
        if speed > self.speed:
            self.traj.hurry(speed / self.speed)
            self.set_speed(speed)
        return 1

    def _all_down(self):
        for v in self.lifted:
            if v:
                return False
        return True

    def _begin_cyclic(self, phase):
        """Start a phase of the cycle. Its foot moves are the same every cycle of a maneuver,
        so they are computed once and replayed: no float work at the phase change."""
        traj, plan = self.traj, self._plan.get(phase)
        if plan is not None:
            for leg in range(len(plan)):
                if not traj.starts_at(leg, plan[leg]):
                    plan = None
                    break
        row = self.phases[phase]
        if plan is None:
            self._begin(row)
            self._plan[phase] = [traj.snapshot(leg) for leg in range(len(row))]
        else:
            for leg in range(len(row)):
                move = row[leg]
                if move is not HOLD:
                    traj.resume(leg, plan[leg])
                    self.where[leg] = move[0]
                    self.lifted[leg] = move[1] == LIFT
        self.replay.begin(phase, max(traj.left), plan is not None)

    def _begin(self, table_row):
        traj = self.traj
        stance_ticks = 0
        for leg in range(len(table_row)):
            move = table_row[leg]
            if move is not HOLD and move[1] == DOWN and not self.lifted[leg]:
                d = distance(self.points[move[0]][leg], traj.pos[leg])
                stance_ticks = max(stance_ticks, ticks_for(d, self.speed, traj.period))
        for leg in range(len(table_row)):
            move = table_row[leg]
            if move is HOLD:
                continue
            p = self.points[move[0]][leg]
            lift = self.lift if move[1] == LIFT else 0.0
            planted = move[1] == DOWN and not self.lifted[leg]
            traj.set_target(leg, p[0], p[1], p[2] + lift, self.speed,
                            stance_ticks if planted else 0)
            self.where[leg] = move[0]
            self.lifted[leg] = move[1] == LIFT

    def closing_phases(self):
        """Phases that bring every foot home from the current (all down) state."""
        return ()

    def update(self):
        """Call once per tick before the trajectory advances. False once the walk ended."""
        if not self.active or not self.traj.done():
            return self.active
        if self.closing:
            if self.close_index >= len(self.closing):
                self.active = False
                return False
            self._begin(self.closing[self.close_index])
            self.replay.off()
            self.close_index += 1
            return True
        if self.phase == len(self.phases) - 1:
            self.cycles_done += 1
            if self.cycles and self.cycles_done >= self.cycles:
                self.stopping = True
        if self.stopping and self._all_down():
            self.closing = self.closing_phases()
            self.close_index = 0
            if not self.closing:  # stopped before the first step: nothing to close
                self.active = False
                return False
            return self.update()
        self.phase = (self.phase + 1) % len(self.phases)
        self._begin_cyclic(self.phase)
        return True


class Dualpod(PhaseGait):
    """The thesis's gait: diagonal pairs swing in turn, four phases per cycle (4 steps)."""

    name = "dualpod"
    phases = DUALPOD_PHASES
    cycle_distance = 4

    def closing_phases(self):
        # Feet at their front points take the last stance half-step home while the
        # others swing home: this is what makes N cycles cover exactly 4 N steps.
        down = tuple((HOME, DOWN) for _ in self.where)
        if REAR not in self.where:
            return (down,) if FRONT in self.where else ()
        swing = tuple((HOME, LIFT) if w == REAR else (HOME, DOWN) for w in self.where)
        return (swing, down)


class Crawl(PhaseGait):
    """One leg at a time: each leg swings to its front point, then all four push back."""

    name = "crawl"
    phases = CRAWL_PHASES
    cycle_distance = 2

    def closing_phases(self):
        out = []
        for leg in CRAWL_ORDER:
            if self.where[leg] != HOME:
                out.append(tuple((HOME, LIFT) if i == leg else HOLD for i in range(4)))
                out.append(tuple((HOME, DOWN) if i == leg else HOLD for i in range(4)))
        return tuple(out)
