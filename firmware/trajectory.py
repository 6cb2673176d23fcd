"""Velocity-based straight-line foot trajectories (thesis 3.3.6), one step per control tick."""
from math import sqrt, ceil


def ticks_for(distance, speed, period):
    """Ticks to cover distance at speed: ceil(S / (v T)), at least 1 for any motion."""
    if distance <= 0.0:
        return 0
    # The tolerance keeps 5.0000000001 steps from becoming 6 through rounding.
    return max(1, int(ceil(distance / (speed * period) - 1e-6)))


class FootTrajectories:
    """Positions of all feet (body frame, cm) moving toward their targets.

    q(nT) = q((n-1)T) + v T along the line to the target; a foot within one step of
    its target snaps onto it and is done. The step count is fixed when the target is
    set, so a tick only adds three floats per moving foot and compares integers."""

    def __init__(self, n_feet, period):
        self.n = n_feet
        self.period = period
        self.pos = [[0.0, 0.0, 0.0] for _ in range(n_feet)]
        self.target = [[0.0, 0.0, 0.0] for _ in range(n_feet)]
        self.step = [[0.0, 0.0, 0.0] for _ in range(n_feet)]
        self.left = [0] * n_feet  # ticks until arrival; 0 = done

    def place(self, i, x, y, z):
        """Put foot i at a point at once (boot, or holding a pose)."""
        p = self.pos[i]
        p[0], p[1], p[2] = x, y, z
        t = self.target[i]
        t[0], t[1], t[2] = x, y, z
        self.left[i] = 0

    def set_target(self, i, x, y, z, speed, ticks=0):
        """Move foot i toward (x, y, z) at speed cm/s, or in exactly `ticks` ticks if > 0."""
        p, t, st = self.pos[i], self.target[i], self.step[i]
        t[0], t[1], t[2] = x, y, z
        dx, dy, dz = x - p[0], y - p[1], z - p[2]
        if ticks > 0 and (dx or dy or dz):
            n, k = ticks, 1 / ticks
        else:
            s = sqrt(dx * dx + dy * dy + dz * dz)
            if s == 0.0:  # nothing to travel (or too little to measure): snap
                p[0], p[1], p[2] = x, y, z
                self.left[i] = 0
                return
            # Thesis: v T along the line each tick, the last (shorter) step snaps.
            n = ticks_for(s, speed, self.period)
            k = min(1.0, speed * self.period / s)
        st[0], st[1], st[2] = dx * k, dy * k, dz * k
        self.left[i] = n

    def jump(self, i, x, y, z):
        """Foot i reaches (x, y, z) at the next advance (a one-tick move, no step computed)."""
        t = self.target[i]
        t[0] = x
        t[1] = y
        t[2] = z
        self.left[i] = 1

    def shift(self, i, dx, dy):
        """Foot i moves by (dx, dy) from its target at the next advance (a one-tick move)."""
        t = self.target[i]
        if dx:  # each float sum is a heap object: a straight walk keeps y
            t[0] += dx
        if dy:
            t[1] += dy
        self.left[i] = 1

    def snapshot(self, i):
        """Foot i's move as one flat tuple: start x y z, target x y z, step x y z, ticks left."""
        p, t, st = self.pos[i], self.target[i], self.step[i]
        return (p[0], p[1], p[2], t[0], t[1], t[2], st[0], st[1], st[2], self.left[i])

    def starts_at(self, i, move):
        """True when foot i stands where the move recorded by snapshot() started."""
        p = self.pos[i]
        return p[0] == move[0] and p[1] == move[1] and p[2] == move[2]

    def resume(self, i, move):
        """Start a move recorded by snapshot() again, without recomputing it."""
        tt, ss = self.target[i], self.step[i]
        tt[0], tt[1], tt[2] = move[3], move[4], move[5]
        ss[0], ss[1], ss[2] = move[6], move[7], move[8]
        self.left[i] = move[9]

    def hurry(self, k):
        """The moves under way take 1/k of their ticks left (rounded up; feet that shared a
        tick count still do): a quick stop speeds up the step it finishes."""
        for i in range(self.n):
            n = self.left[i]
            m = int(ceil(n / k - 1e-6))
            if m >= n or n < 2:
                continue
            p, t, st = self.pos[i], self.target[i], self.step[i]
            r = 1 / m
            st[0], st[1], st[2] = (t[0] - p[0]) * r, (t[1] - p[1]) * r, (t[2] - p[2]) * r
            self.left[i] = m

    def stop(self):
        """Freeze every foot where it is now."""
        for i in range(self.n):
            p, t = self.pos[i], self.target[i]
            t[0], t[1], t[2] = p[0], p[1], p[2]
            self.left[i] = 0

    def done(self):
        for i in range(self.n):
            if self.left[i]:
                return False
        return True

    def advance(self):
        """One tick. Returns a bit mask of the feet that moved."""
        moved = 0
        for i in range(self.n):
            n = self.left[i]
            if n == 0:
                continue
            p = self.pos[i]
            if n == 1:
                t = self.target[i]
                p[0], p[1], p[2] = t[0], t[1], t[2]
            else:
                st = self.step[i]
                # An axis that does not move is skipped: each float sum is a heap object.
                if st[0]:
                    p[0] += st[0]
                if st[1]:
                    p[1] += st[1]
                if st[2]:
                    p[2] += st[2]
            self.left[i] = n - 1
            moved |= 1 << i
        return moved
