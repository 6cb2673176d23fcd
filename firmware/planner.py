"""The planner half of the motion controller: from the main loop, between ticks, the next tick's servo values and a walk's end."""
import ik
from compat import ticks_diff
from modes import IDLE, WALK
from robot_config import LEG_NAMES

PLAN_LEAD_MS = 8  # the main loop plans the next tick this long before it is due (or later)


class Planner:
    """The planner half of controller.Controller (a mixin: it shares the controller's state).
    The tick (controller._step) plays what it planned: self._next, the legs in self._moved."""

    def plan(self, now=None):
        """From the main loop, between ticks: finish a walk that ended (heading trims, notice,
        the walk queued behind it or behind the hold's start), and once the next tick is at
        most PLAN_LEAD_MS away (now=None: it is due), its servo values: the IMU's reading and
        the hold's correction, the gait, the trajectory, the IK (or the phase's replay).
        Never raises: a failure counts in `errors` and holds the robot, as a failed tick does."""
        try:
            self._finish()
            if not self._planned and (now is None or self._last_tick_ms is None or ticks_diff(
                    now, self._last_tick_ms) >= 1000 // self.cfg.tick_hz - PLAN_LEAD_MS):
                self._plan_tick()
        except Exception as e:  # noqa: BLE001 - the main loop must survive anything
            self.errors += 1
            self._hold(type(e))

    def _plan_tick(self):
        """The next tick's servo values into self._next (the legs that move: self._moved).
        _planned is set last: a tick that interrupts this (the soft timer runs at any bytecode
        boundary) finds no plan, holds the servo values and counts it (late)."""
        self._moved = 0
        self._skip = self.bus_paused
        if not self.bus_paused:  # (else the baud switch owns the servo bus)
            self._move()
        self._planned = True

    def _move(self):
        if self.steer is not None:
            self.steer.tick()  # the IMU's reading (falls, failures); the hold corrects the walk
        if not self.torque:
            return
        moved = 0
        for _ in range(self._hurry):  # a quick stop of the trot runs its clock faster
            motion = self.motion
            if motion is not None and not motion.update():
                self._motion_finished()
            moved |= self.traj.advance()
        if moved:
            pos, units, kin = self.traj.pos, self._next, self.kin
            rp = self.gait.replay if self.motion is self.gait else None
            if rp is not None and self._hurry > 1:
                rp.off()  # several gait steps in one tick: not the recorded ticks
            if rp is None or not rp.restore(units, moved):
                for leg in range(4):
                    if moved & (1 << leg):
                        code = kin.solve(leg, pos[leg][0], pos[leg][1], pos[leg][2], units)
                        if code:
                            self._freeze("leg %d (%s): %s" % (leg, LEG_NAMES[leg], ik.REASONS[code]))
                            self._skip = True  # that tick sends nothing
                            return
                if rp is not None:
                    rp.store(units, moved)
        self._moved = moved

    def _finish(self):
        """A walk that ended in a tick: its heading trims or its notice, then the queued walk."""
        if self.pending_walk is not None and self.mode == IDLE and self.motion is None:
            self._start_pending()
        if self._ended:
            self._ended = False
            self.mode = IDLE
            normal = not self._stopped
            self._stopped = False
            if not self._trimming():
                self.last_cycles = self.gait.cycles_done
            if self.steer is not None and self.steer.walk_done(normal):
                self.mode = WALK if self.motion is self.gait else IDLE
                return  # a heading trim goes on, or it sent the notice
            self.walk_done(self.gait.cycles_done)
            self._start_pending()

    def _trimming(self):
        st = self.steer
        return st is not None and st.turn is not None and st.trims > 0

    def walk_cycles(self):
        """`status cycles=`: the cycles of the walk under way, or of the last one (a heading
        trim's own cycles are not the walk's)."""
        if self.motion is self.gait and not self._trimming():
            return self.gait.cycles_done
        return self.last_cycles
