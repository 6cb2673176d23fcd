"""Servo values of a repeated gait phase, recorded the first time and replayed after: no IK floats."""
from array import array

# A walk's phase repeats exactly: the gait resumes its recorded foot moves from the same start
# points (gait.PhaseGait._begin_cyclic), so every tick's foot points, and so the IK's servo
# values, are the ones of the phase's first run. Solving them again would cost about 14 heap
# floats per moving leg per tick on the board.
MAX_BYTES = 2048  # heap for the records of one maneuver (25 B a tick): a walk at 30 cm/s needs
                  # about 400 B at 25 Hz and 1.7 KB at 100 Hz; the phases of slower ones that do
                  # not fit are solved every time


class PhaseReplay:
    """Per phase of one maneuver: the 12 servo values and the moving-leg mask of every tick."""

    def __init__(self):
        self.clear()

    def clear(self):
        """Forget every record (a new maneuver or speed: other foot moves)."""
        self._recs = {}
        self._bytes = 0
        self.off()

    def off(self):
        """No recording or replay for the phase under way (closing steps, quick stops)."""
        self.units = None
        self.masks = None
        self.at = 0
        self.play = False
        self._rec = None

    def begin(self, phase, ticks, repeat):
        """A phase of `ticks` ticks starts; repeat: its foot moves are the recorded ones."""
        rec = self._recs.get(phase)
        if rec is None or len(rec[1]) != ticks:
            if rec is not None:
                self._bytes -= 25 * len(rec[1])
                del self._recs[phase]
            if self._bytes + 25 * ticks > MAX_BYTES:
                self.off()
                return
            # servo values, moving-leg masks, ticks recorded, and (begin_from) the start
            rec = [array("H", range(12 * ticks)), bytearray(ticks), 0, None]
            self._recs[phase] = rec
            self._bytes += 25 * ticks
            repeat = False
        self.units, self.masks = rec[0], rec[1]
        self.at = 0
        self.play = repeat and rec[2] == ticks
        if not self.play:
            rec[2] = 0  # ticks recorded in order from the phase's start
        self._rec = rec

    def begin_from(self, key, ticks, pos, state):
        """A segment of `ticks` ticks starts from the feet at pos (traj.pos) with the gait in
        `state` (a list): replayed when both are the ones its record started from."""
        rec = self._recs.get(key)
        n = len(state)
        same = rec is not None and rec[3] is not None and len(rec[3]) == 12 + n
        if same:
            start = rec[3]
            for i in range(12 + n):
                if (pos[i // 3][i % 3] if i < 12 else state[i - 12]) != start[i]:
                    same = False
                    break
        self.begin(key, ticks, same)
        if self.units is not None and not self.play:
            start = self._rec[3]
            if start is None or len(start) != 12 + n:
                start = self._rec[3] = [0] * (12 + n)
            for i in range(12 + n):  # in place: a cycle start allocates nothing
                start[i] = pos[i // 3][i % 3] if i < 12 else state[i - 12]

    def restore(self, units, moved):
        """This tick's servo values into units -> True, or False when they must be solved."""
        if not self.play:
            return False
        at = self.at
        if at >= len(self.masks) or self.masks[at] != moved:
            self.off()  # not the recorded run after all: solve from here on
            return False
        src, base = self.units, at * 12
        for i in range(12):
            if moved & (1 << (i // 3)):
                units[i] = src[base + i]
        self.at = at + 1
        return True

    def store(self, units, moved):
        """The servo values just solved for this tick, recorded for the phase's next runs."""
        rec = self.units
        if rec is None:
            return
        at = self.at
        if at >= len(self.masks) or self._rec[2] != at:
            self.off()
            return
        base = at * 12
        for i in range(12):
            rec[base + i] = units[i]
        self.masks[at] = moved
        self._rec[2] = at + 1
        self.at = at + 1
