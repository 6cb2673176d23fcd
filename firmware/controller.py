"""Motion controller: modes, safety and the control tick (gait -> trajectory -> IK -> one SYNC WRITE)."""
import gait
import gaits
import ik
import poses
from robot_config import LEG_NAMES
from servo_out import ServoOut
from trajectory import FootTrajectories
from compat import ticks_us, unload
from math import ceil
from tick import Ticker

# Modes, as `status` reports them; only this module changes the mode.
RELAXED = "relaxed"    # torque off, no frames sent
TEACH = "teach"        # torque off: the user holds the legs in the calibration pose
STANDUP = "standup"    # torque on, servos slewing slowly to the default stance
IDLE = "idle"          # standing (default stance or a held pose)
WALK = "walk"
POSE = "pose"
HOLD = "hold"          # frozen where it stood: estop, a tick fault or an unreachable target
MANUAL = "manual"      # single servos moved by hand commands (set/jog); no IK
MOVING = (WALK, POSE, STANDUP)
TICK_FAILED = "tick failed"  # the fault latched by a failed tick (no heap needed to latch it)

STANDUP_SERVO_SPEED = 100  # RX-28 moving speed units (11 rpm, 1.16 rad/s) while standing up
STANDUP_SECONDS = 2.5     # a limp femur folds ~1.7 rad from the stance: 1.5 s at that speed
QUICK_STOP_SPEED = 120.0   # cm/s: a quick stop (deadman) runs the gait at least this fast...
QUICK_STOP_MAX = 24        # ...but at most this many gait steps per tick
RATES = (25, 50, 100)
_ZERO_POSE = (0.0,) * 6


class Refused(Exception):
    """A request the robot cannot take now; str() is the reason (nothing was changed)."""


def busy(what, cmd="stop"):
    """The one wording of every busy refusal: "busy: walk; send 'stop' first"."""
    return Refused("busy: %s; send '%s' first" % (what, cmd))


def _unreachable(bad, also=""):
    return Refused("unreachable: leg %d (%s) %s%s" % (bad[0], LEG_NAMES[bad[0]], ik.REASONS[bad[1]], also))


def _toward0(v):
    """v rounded toward zero to 0.1 (a reachable fraction stays reachable)."""
    return int(v * 10) / 10


class Controller(Ticker):
    """The robot's motion, free of hardware and of the phone: main.py's timer calls tick();
    commands come through the public methods below, which raise Refused or return a short
    description of what they did. Notices ("! ...") go out through send_line(str)."""

    def __init__(self, cfg, bus, send_line, clock_ms, clock_us=ticks_us, health=None):
        self.cfg = cfg
        self.bus = bus
        self.send_line = send_line
        Ticker.__init__(self, clock_ms, clock_us)
        self.health = health      # a health.HealthMonitor, read one servo per tick, or None
        self.kin = ik.LegKinematics(cfg)
        self.home = cfg.default_feet
        self.traj = FootTrajectories(4, cfg.period)
        for leg in range(4):
            self.traj.place(leg, *self.home[leg])
        self.gait = gaits.build(gaits.DEFAULT, self.traj, self.home)
        self.pose_move = poses.PoseMove(self.traj, self.home)
        self.step_home = poses.StepHome(self.traj, self.home)
        self.motion = None       # the sequencer driving the feet, or None
        self._hurry = 1          # gait steps per tick (more during a quick stop)
        self.pending_walk = None  # walk queued behind a stop in progress
        self._walk_key = None     # the last validated walk and its foot points
        self._walk_points = None
        self._bad_walk = (None, "")  # the last unreachable walk and why (keys repeat it)
        self.out = ServoOut(cfg, bus)
        self.units = self.out.units  # servo values, written by the IK (and by move_servo)
        self.speed = cfg.walk_speed
        self.continuous = False  # the walk runs until stopped (the phone's deadman covers it)
        self.mode = RELAXED
        self.torque = False
        self.standup_ticks = 0
        self.slow = False  # servo moving speed limited (stand-up)
        self.fault = None  # latched reason of the last fault, cleared by stand
        self.on_rate = None  # main.py re-arms the timer through this
        self.on_baud = None  # main.py switches the servo UART's bit rate through this (baud.change)
        self.bus_paused = False  # the baud switch owns the bus: ticks send nothing
        self._since_read = 0  # ticks since the last health read
        self.faults_reported = 0
        self.health_fault = None  # latched (servo id, reason) until the cause is gone
        self.steer = None  # steer.Steer (heading, hold, turns, falls) once main.py probed the IMU
        self.solve_all()

    # ---- the control tick -------------------------------------------------------------

    def _step(self):
        if self.bus_paused:  # the baud switch owns the servo bus
            return
        if self.steer is not None:
            self.steer.tick()  # the IMU's reading (falls, failures); the hold corrects the walk
        if not self.torque:
            return
        moved = 0
        for _ in range(self._hurry):  # a quick stop runs several gait steps per tick
            motion = self.motion
            if motion is not None and not motion.update():
                self._motion_finished()
            moved |= self.traj.advance()
        if moved:
            pos, units, kin = self.traj.pos, self.units, self.kin
            for leg in range(4):
                if moved & (1 << leg):
                    code = kin.solve(leg, pos[leg][0], pos[leg][1], pos[leg][2], units)
                    if code:
                        self._freeze("leg %d (%s): %s" % (leg, LEG_NAMES[leg], ik.REASONS[code]))
                        return
        # Slow servos while standing up, and while frozen in the middle of it.
        speed = STANDUP_SERVO_SPEED if self.slow else 0
        if self.mode == STANDUP:
            self.standup_ticks -= 1
            if self.standup_ticks <= 0:
                self.mode = IDLE
                self.slow = False
                self.notify("standing")
                self._start_pending()
        # Feed-forward is per gait: a moving speed from the motion instead of full speed.
        out = self.out
        room = out.send(speed, self.mode == WALK and self.gait.feed_forward,
                        self._since_read + 1 >= out.read_every)
        if self.health is not None:
            if room:
                self._since_read = 0
                out.bus_us += out.read_us
                self._check_health()
            else:
                self._since_read += 1

    def _check_health(self):
        """Read one servo in the gap after the SYNC WRITE; stop on a fault, recover after."""
        mon = self.health
        mon.poll_one()
        if self.health_fault is None:
            f = mon.fault()
            if f is not None:
                self.health_fault = f
                self.faults_reported += 1
                self.stop()
                self.notify("fault: %s; stopping, motion refused until it clears" % self.fault_text())
        elif mon.cleared() and not mon.restore_torque(self.bus.write_u16):
            self.notify("servo %d fault cleared" % self.health_fault[0])
            self.health_fault = None

    def solve_all(self):
        """Servo values for the current foot points (boot, after calibration changes)
        -> None, or (leg, reason code) of the first unreachable foot."""
        for leg in range(4):
            p = self.traj.pos[leg]
            code = self.kin.solve(leg, p[0], p[1], p[2], self.units)
            if code:
                return leg, code
        return None

    def fault_text(self):
        """The active fault as words ("servo 3 overheating 72 C, clears at 65 C or cooler"), or None."""
        f = self.health_fault
        if f is not None:
            live = self.health.fault() if self.health is not None else None
            sid, why = live if live is not None and live[0] == f[0] else f
            hint = self.health.clears(why) if self.health is not None else ""
            return "servo %d %s%s" % (sid, why, ", " + hint if hint else "")
        return self.fault if self.mode == HOLD else None

    def _to_stance(self):
        """Feet onto the default stance at once (no pose), servo values solved -> solve_all()."""
        for leg in range(4):
            self.traj.place(leg, *self.home[leg])
        self.pose_move.current = [0.0] * 6
        return self.solve_all()

    def _halt(self):
        """Every foot stops where it is; no motion is running or queued."""
        self.motion = None
        self._hurry = 1
        self.pending_walk = None
        self.continuous = False
        self.traj.stop()
        if self.steer is not None:
            self.steer.drop()

    def _freeze(self, why):
        """Hold the last valid pose, stop all motion, report once until 'stand' clears it."""
        self._halt()
        self.mode = HOLD
        if self.fault is None:
            self.fault = why
            self.faults_reported += 1
            self.notify("fault: " + why + " (holding; send stand)")

    def _hold(self, kind):
        """After a tick failed with exception class `kind`: hold where it stands, allocating
        nothing; the first such fault is latched and its notice made due (report_failure)."""
        self.mode = HOLD
        if self.fault is None:
            self.fault = TICK_FAILED
            self.faults_reported += 1
            self.failed = kind
        self._halt()

    def _failure_notice(self, name):
        if self.fault is TICK_FAILED:  # not cleared by 'stand' meanwhile
            self.notify("fault: tick failed: " + name + " (holding; send stand)")

    def _motion_finished(self):
        m = self.motion
        self.motion = None
        self._hurry = 1
        self.continuous = False
        self.mode = IDLE
        if m is self.gait:
            if self.steer is not None and self.steer.walk_done():
                return  # a heading trim goes on, or it sent the notice
            self.walk_done(m.cycles_done)
            self._start_pending()
        elif m is self.step_home:
            self.pose_move.current = [0.0] * 6
            self.notify("stance reached")
        else:
            self.notify("pose reached")

    def walk_done(self, n):
        """The walk-done notice for n cycles."""
        self.notify("walk done: %d cycle%s" % (n, "" if n == 1 else "s"))

    def notify(self, text):
        """An unsolicited line: starts with '!' so it is never taken for a reply."""
        self.send_line("! " + text)

    # ---- motion requests --------------------------------------------------------------

    def _needs_stance(self):
        """Refuse a motion request the robot cannot take now."""
        if not self.torque:
            raise Refused("torque is off: send 'torque on' first")
        if self.mode == HOLD:
            raise Refused("holding after a stop or fault: send 'stand' first")
        if self.mode == MANUAL:
            raise Refused("servos moved by hand: send 'stand' first")
        if self.health_fault is not None:
            raise Refused("%s: motion refused until it clears" % self.fault_text())

    def walk(self, x, y, w, z, speed, cycles):
        """Validate and start (or re-aim) a walk; cycles 0 walks until stopped."""
        self._needs_stance()
        if self.mode == POSE or (self.mode == IDLE and self.pose_move.current != [0.0] * 6):
            raise busy("posed", "stand")
        # A drive key repeats every 50 ms: the same walk is validated once, not 300 IK solves
        # per key (the key includes the kinematics' version, which calibration changes).
        key = (x, y, w, z, self.kin.version)
        same = key == self._walk_key
        if same:
            front, rear = self._walk_points
        elif key == self._bad_walk[0]:
            raise Refused(self._bad_walk[1])  # a new instance: a re-raised one grows its traceback
        else:
            front, rear = gait.walk_points(self.home, x, y, w)
            bad = gait.check_walk(self.kin, self.home, front, rear, z)
            if bad:
                s = self._reach(x, y, w, z)
                e = _unreachable(bad, "; this way it reaches x=%g y=%g w=%g at lift %g" % (
                    _toward0(s * x), _toward0(s * y), _toward0(s * w), z))
                self._bad_walk = (key, str(e))
                raise e
            self._walk_key, self._walk_points = key, (front, rear)
        st = self.steer
        if st is not None:
            st.asked(x, y, w, z)
        if self.mode == WALK and not self.gait.stopping:
            asked = self.gait.speed if st is None else st.speed_asked()  # the hold may speed the feet
            if not (same and speed == asked):
                self.gait.set_maneuver(front, rear, z, speed)
                if st is not None:
                    st.begin(True)  # the gait took the walk as asked: the hold corrects it afresh
            self.gait.set_cycles(cycles)
        elif self.mode in (WALK, STANDUP):
            self.pending_walk = (front, rear, z, speed, cycles)
        else:
            self.gait.start(front, rear, z, speed, cycles)
            self.motion = self.gait
            self.mode = WALK
            if st is not None:
                st.begin(False)
        self.continuous = cycles == 0

    def _reach(self, x, y, w, z, steps=6):
        """Largest fraction s (to 1/2^steps) for which walk s*x, s*y, s*w at lift z is reachable."""
        lo, hi = 0.0, 1.0
        for _ in range(steps):
            s = (lo + hi) / 2
            front, rear = gait.walk_points(self.home, s * x, s * y, s * w)
            if gait.check_walk(self.kin, self.home, front, rear, z):
                hi = s
            else:
                lo = s
        return lo

    def turn(self, deg, speed):
        """Turn in place by deg (+ left) as the gyro measures it."""
        self._needs_stance()
        if self.mode != IDLE:
            raise busy(self.mode)
        if self.pose_move.current != [0.0] * 6:
            raise busy("posed", "stand")
        why = self.steer.start_turn(deg, speed) if self.steer else "turn needs the IMU (none)"
        if why:
            raise Refused(why)

    def _start_pending(self):
        if self.pending_walk is not None:
            front, rear, z, speed, cycles = self.pending_walk
            self.pending_walk = None
            self.continuous = cycles == 0  # _motion_finished cleared it: the deadman must cover this walk
            self.gait.start(front, rear, z, speed, cycles)
            self.motion = self.gait
            self.mode = WALK
            if self.steer is not None:
                self.steer.begin(False)

    def walking_on(self):
        """True while a walk without a cycle count runs and is not stopping (deadman territory)."""
        return self.continuous and self.motion is self.gait and not self.gait.stopping

    def stop(self, quick=False):
        """Finish the step and set the feet down, or hold a pose where it is -> what it does.

        quick (the deadman): the gait runs at QUICK_STOP_SPEED or faster until the feet are down."""
        if self.steer is not None and self.steer.turn is not None:
            self.steer.drop()  # a turn stops where it is
        self.pending_walk = None
        self.continuous = False
        if self.mode == WALK:
            self.gait.stop()
            if quick:
                self._hurry = max(1, min(QUICK_STOP_MAX, int(ceil(QUICK_STOP_SPEED / self.gait.speed))))
            return "stopping: finishing the step, feet down"
        if self.mode == POSE:
            self.pose_move.hold()
            return "stopping the pose where it is"
        return "already stopped"

    def stand(self):
        """Back to the default stance from wherever the robot is -> what it does."""
        if not self.torque:
            return self.torque_on()
        if self.mode == WALK:
            return self.stop()
        if self.mode == HOLD:
            self.fault = None
            ground = [h[2] for h in self.home]
            self.step_home.start(self.cfg.step_lift, self.speed, ground)
            self.motion = self.step_home
            self.mode = POSE
            return "stepping back to the default stance"
        if self.mode == STANDUP:
            return "standing up"
        if self.mode == MANUAL:
            self.solve_all()
            self._begin_standup()
            return "back to the default stance"
        self._pose(_ZERO_POSE, self.speed)
        return "default stance 0 0 0 0 0 0"

    def pose(self, goal, speed):
        """Move the body to goal = (x, y, z, yaw, pitch, roll) with the feet planted."""
        self._needs_stance()
        if self.mode in (WALK, STANDUP):
            raise busy(self.mode)
        self._pose(goal, speed)

    def _pose(self, goal, speed):
        bad = self.pose_move.check(self.kin, goal)
        if bad:
            raise _unreachable(bad)
        self.pose_move.start(goal, speed)
        self.motion = self.pose_move
        self.mode = POSE

    def set_speed(self, v):
        """Default foot speed for the next walks and poses, and for the walk under way."""
        self.speed = v
        if self.mode == WALK:
            self.gait.set_speed(v)

    def retime(self, v):
        """New foot speed for a walk without a cycle count under way (drive keys)."""
        if self.mode == WALK and self.continuous:
            self.gait.set_speed(v)

    def set_gait(self, name):
        if name not in gaits.GAITS:
            raise Refused("gait '%s' is not available (have: %s)" % (name, " ".join(sorted(gaits.GAITS))))
        if self.mode == WALK:
            raise busy(self.mode)
        if name != self.gait.name:
            old = self.gait.name
            if self.motion is self.gait:  # a finished walk: nothing drives the feet any more
                self.motion = None
            self.gait = None  # the old gait is garbage before the new one is built
            self.gait = gaits.build(name, self.traj, self.home, old)

    def set_rate(self, hz):
        """Control rate 25, 50 or 100 Hz, when the servo bus can carry it."""
        if hz not in RATES:
            raise Refused("rate must be 25, 50 or 100 Hz")
        import baud  # the bus budget, loaded for the check and released after it
        try:
            bad = baud.rate_problem(self, hz)
        finally:
            unload("baud")
        if bad:
            raise Refused(bad)
        if self.mode in MOVING:
            raise busy(self.mode)
        self.cfg.tick_hz = hz
        self.traj.period = self.cfg.period
        self.out.retime()
        if self.steer is not None:
            self.steer.hd.set_rate(hz)
        if self.on_rate is not None:
            self.on_rate(hz)

    def estop(self):
        """Freeze where it stands (torque stays on)."""
        self._halt()
        if self.torque:
            self.mode = HOLD

    def relax(self, mode=RELAXED):
        """Torque off: the robot goes limp (mode TEACH while calibration holds the legs)."""
        self._halt()
        self.torque = False
        self.mode = mode
        if self.bus is not None:
            self.bus.torque_all(False)

    def torque_on(self):
        """Torque on, stand up slowly into the default stance -> what it does."""
        if self.torque:
            return "torque already on"
        # RX-28s take a goal position as "torque on": stand up slowly into the default stance.
        bad = self._to_stance()
        if bad:
            raise Refused("default stance unreachable: leg %d %s (check the calibration)" % (bad[0], ik.REASONS[bad[1]]))
        if self.bus is not None:
            self.bus.torque_all(True)
        self.torque = True
        self._begin_standup()
        return "torque on, standing up"

    def _begin_standup(self):
        """Slew every servo slowly to the current servo values (the default stance)."""
        self.motion = None
        self.mode = STANDUP
        self.slow = True
        self.standup_ticks = int(STANDUP_SECONDS * self.cfg.tick_hz)

    # ---- calibration ------------------------------------------------------------------

    def move_servo(self, n, value):
        """Manual mode: servo index n goes to value (within its limits); no IK until stand."""
        lo, hi = self.cfg.limits_min[n], self.cfg.limits_max[n]
        if not lo <= value <= hi:
            raise Refused("servo %d: %d is outside its limits %d..%d" % (self.cfg.servo_ids[n], value, lo, hi))
        self.motion = None
        self.mode = MANUAL
        self.units[n] = value

    def recalibrated(self, before, torque_on=False):
        """Re-derive everything from the edited cfg (torque first switched on when asked);
        restore the calibration `before` and refuse if the default stance became unreachable."""
        if torque_on:
            self.bus.torque_all(True)
            self.torque = True
            self.mode = IDLE
        self.kin.refresh()
        bad = self._to_stance()
        if bad:
            self.cfg.apply_calibration(before)
            self.kin.refresh()
            self.solve_all()
            raise Refused("refused: the default stance would be unreachable for leg %d (%s)" % (
                bad[0], ik.REASONS[bad[1]]))
        if self.torque and self.mode != MANUAL:
            self._begin_standup()
