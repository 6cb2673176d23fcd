"""Robot controller: modes, safety and the control tick (trajectory -> IK -> one SYNC WRITE)."""
import gait
import ik
import rx28
import bt_cmd
from calibration import CalibrationCommands, MANUAL
from robot_config import LEG_NAMES
from trajectory import FootTrajectories
from compat import ticks_us, ticks_diff

# Modes, as reported by `status`.
RELAXED = "relaxed"    # torque off, no frames sent
STANDUP = "standup"    # torque on, servos slewing slowly to the default stance
IDLE = "idle"          # standing (default stance or a held pose)
WALK = "walk"
POSE = "pose"
HOLD = "hold"          # frozen where it stood: estop, a tick fault or an unreachable target

STANDUP_SERVO_SPEED = 100  # RX-28 moving speed units (11 rpm, 1.16 rad/s) while standing up
STANDUP_SECONDS = 2.5     # a limp femur folds ~1.7 rad from the stance: 1.5 s at that speed
KEY_STEP = 2.5             # cm per drive key step
KEY_TURN = 8.0             # deg per drive key step
KEY_MIN_SPEED = 5.0        # cm/s at key speed 0
KEY_MAX_SPEED = 60.0       # cm/s at key speed q
COMPUTE_BUDGET_US = 6000   # worst tick compute time assumed on the STM32F4, for `rate`
HEALTH_RETURN_DELAY_US = 500  # RX-28 factory return delay (register 5 = 250 x 2 us)
RATES = (25, 50, 100)
FEED_SLICE = 15            # phone bytes handed to the reader at a time (its queue holds 16)


def _fmt(v):
    """Short number for replies: 2.5, -3, 0.125."""
    if v == int(v):
        return str(int(v))
    return ("%.3f" % v).rstrip("0")


class Controller:
    """Everything the robot does, free of hardware: the board, the tests and the simulator
    drive it through tick(), feed() and poll(). Replies go out through send_line(str)."""

    def __init__(self, cfg, bus, send_line, clock_ms, clock_us=ticks_us):
        self.cfg = cfg
        self.bus = bus
        self.send_line = send_line
        self.clock_ms = clock_ms
        self.clock_us = clock_us  # only times the tick (worst_tick_us)
        self.kin = ik.LegKinematics(cfg)
        self.home = cfg.default_feet
        self.traj = FootTrajectories(4, cfg.period)
        for leg in range(4):
            self.traj.place(leg, *self.home[leg])
        self.gaits = {}
        for name in gait.GAITS:
            self.gaits[name] = gait.GAITS[name](self.traj, self.home)
        self.gait = self.gaits["dualpod"]
        self.pose_move = gait.PoseMove(self.traj, self.home)
        self.step_home = gait.StepHome(self.traj, self.home)
        self.motion = None       # the sequencer driving the feet, or None
        self.pending_walk = None  # walk queued behind a stop in progress
        self._walk_key = None     # the last validated walk and its foot points
        self._walk_points = None
        self.frame = rx28.SyncPositionFrame(cfg.servo_ids)
        self.units = [0] * 12
        self._sent = [0] * 12  # servo values of the last frame
        self.reader = bt_cmd.CommandReader(max_events=FEED_SLICE + 1)
        self.speed = cfg.walk_speed
        self.key_speed = 30.0
        self.timeout_ms = 1000
        self.continuous = False
        self.last_rx_ms = clock_ms()
        self.mode = RELAXED
        self.torque = False
        self.standup_ticks = 0
        self.slow = False  # servo moving speed limited (stand-up)
        self.fault = None  # latched reason of the last fault, cleared by stand
        self.on_rate = None  # main.py re-arms the timer through this
        # counters
        self.ticks = 0
        self.overruns = 0
        self.errors = 0
        self.faults_reported = 0
        self.worst_tick_us = 0
        self.frames = 0
        self._in_tick = False
        self._last_tick_ms = None
        self.bus_us = rx28.wire_us(rx28.sync_write_len(12, 4), cfg.servo_baud)
        self._set_ff_gain()
        self.health = None        # a health.HealthMonitor, read one servo per tick
        self.health_fault = None  # latched (servo id, reason) until the cause is gone
        self.extensions = [CalibrationCommands(self)]
        self._solve_all()

    # ---- the control tick -------------------------------------------------------------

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

    def _step(self):
        if not self.torque:
            return
        motion = self.motion
        if motion is not None and not motion.update():
            self._motion_finished()
        moved = self.traj.advance()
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
        frame, units, prev = self.frame, self.units, self._sent
        # Feed-forward (per gait): a moving speed that makes each servo arrive at its goal
        # just as the next tick starts, instead of 0 = as fast as it can.
        ff = self.mode == WALK and self.gait.feed_forward
        for n in range(12):
            u = units[n]
            if ff:
                d = u - prev[n] if u > prev[n] else prev[n] - u
                speed = (d * self._ff_gain) >> 8
                speed = 1 if speed < 1 else (rx28.SPEED_MAX if speed > rx28.SPEED_MAX else speed)
            frame.set(n, u, speed)
            prev[n] = u
        buf = frame.seal()  # None only if a servo value was refused (never set)
        if buf is not None and self.bus is not None:
            self.bus.send(buf, len(buf))
            self.frames += 1
        if self.health is not None:
            self._check_health()

    def _check_health(self):
        """Read one servo in the gap after the SYNC WRITE; stop on a fault, recover after."""
        mon = self.health
        mon.poll_one()
        if self.health_fault is None:
            f = mon.fault()
            if f is not None:
                self.health_fault = f
                self.stop_motion()
                self.notify("fault: servo %d %s; stopping, motion refused until it clears" % f)
        elif mon.cleared() and not mon.restore_torque(self.bus.write_u16):
            self.notify("servo %d fault cleared" % self.health_fault[0])
            self.health_fault = None

    def _set_ff_gain(self):
        """Moving speed per servo unit moved in one tick, x 256: 0.2933 deg per unit, 0.666 deg/s
        per moving-speed unit (0.111 rpm)."""
        self._ff_gain = int(256 * 0.2933 / (0.666 * self.cfg.period) + 0.5)

    def _solve_all(self):
        """Servo values for the current foot points (boot, after calibration changes)."""
        for leg in range(4):
            p = self.traj.pos[leg]
            code = self.kin.solve(leg, p[0], p[1], p[2], self.units)
            if code:
                return leg, code
        return None

    def _halt(self):
        """Every foot stops where it is; no motion is running or queued."""
        self.traj.stop()
        self.motion = None
        self.pending_walk = None
        self.continuous = False

    def _freeze(self, why):
        """Hold the last valid pose, stop all motion, report once until 'stand' clears it."""
        self._halt()
        self.mode = HOLD
        if self.fault is None:
            self.fault = why
            self.faults_reported += 1
            self.notify("fault: " + why + " (holding; send stand)")

    def _motion_finished(self):
        m = self.motion
        self.motion = None
        self.continuous = False
        self.mode = IDLE
        if m is self.gait:
            self.notify("walk done: %d cycles" % m.cycles_done)
            self._start_pending()
        elif m is self.step_home:
            self.pose_move.current = [0.0] * 6
            self.notify("stance reached")
        else:
            self.notify("pose reached")

    def notify(self, text):
        """An unsolicited line: starts with '!' so it is never taken for a reply."""
        self.send_line("! " + text)

    # ---- Bluetooth input --------------------------------------------------------------

    def feed(self, data, now_ms):
        """Bytes from the Bluetooth UART."""
        if data:
            self.last_rx_ms = now_ms
            # A byte makes at most one event: slices shorter than the reader's event queue
            # never overflow it, so a burst of short lines still gets one reply per line.
            for i in range(0, len(data), FEED_SLICE):
                self.reader.feed(data[i:i + FEED_SLICE], now_ms)
                self._drain_events()

    def poll(self, now_ms):
        """Main-loop housekeeping: pending drive keys and the deadman."""
        self.reader.poll(now_ms)
        self._drain_events()
        if (self.continuous and self.timeout_ms and self.motion is self.gait
                and not self.gait.stopping
                and ticks_diff(now_ms, self.last_rx_ms) > self.timeout_ms):
            self.gait.request_stop()
            self.continuous = False
            self.notify("deadman: nothing received for %s s, stopping" % _fmt(self.timeout_ms / 1000))

    def _drain_events(self):
        while True:
            ev = self.reader.next_event()
            if ev is None:
                return
            try:
                if ev[0] == "cmd":
                    self.send_line(self.command(ev[1], ev[2]))
                elif ev[0] == "key":
                    self.key(ev[1])
                else:
                    self.send_line(bt_cmd.err(ev[1]))
            except Exception as e:  # noqa: BLE001 - a command must never kill the firmware
                self.errors += 1
                self.send_line(bt_cmd.err("internal error: %s" % type(e).__name__))

    # ---- commands ---------------------------------------------------------------------

    def command(self, name, args):
        """Run one parsed command; returns its single reply line."""
        handler = getattr(self, "cmd_" + name, None)
        for ext in self.extensions:
            if handler is None:
                handler = getattr(ext, "cmd_" + name, None)
        if handler is None:
            return bt_cmd.err("'%s' is not available in this firmware" % name)
        return handler(args)

    def _moving(self):
        return self.mode in (WALK, POSE, STANDUP)

    def _needs_stance(self):
        """An error reply when the robot cannot take a motion command now, else None."""
        if not self.torque:
            return bt_cmd.err("torque is off: send 'torque on' first")
        if self.mode == HOLD:
            return bt_cmd.err("holding after a stop or fault: send 'stand' first")
        if self.mode == MANUAL:
            return bt_cmd.err("servos moved by hand: send 'stand' first")
        if self.health_fault is not None:
            return bt_cmd.err("servo %d %s: motion refused until it clears" % self.health_fault)
        return None

    def start_walk(self, x, y, w, z, speed, cycles, continuous):
        """Validate and start (or re-aim) a walk. Returns an error reply or None."""
        bad = self._needs_stance()
        if bad:
            return bad
        if self.mode == POSE or (self.mode == IDLE and self.pose_move.current != [0.0] * 6):
            return bt_cmd.err("busy: the body is posed; send 'stand' first")
        # A drive key repeats every 50 ms: the same walk is validated once, not 300 IK solves
        # per key (the key includes the kinematics' version, which calibration changes).
        key = (x, y, w, z, self.kin.version)
        same = key == self._walk_key
        if same:
            front, rear = self._walk_points
        else:
            front, rear = gait.walk_points(self.home, x, y, w)
            bad = gait.check_walk(self.kin, self.home, front, rear, z)
            if bad:
                return bt_cmd.err("unreachable: leg %d (%s) %s" % (bad[0], LEG_NAMES[bad[0]], ik.REASONS[bad[1]]))
            self._walk_key, self._walk_points = key, (front, rear)
        if self.mode == WALK and not self.gait.stopping:
            if not (same and speed == self.gait.speed):
                self.gait.set_maneuver(front, rear, z, speed)
            self.gait.cycles = self.gait.cycles_done + cycles if cycles else 0
        elif self.mode in (WALK, STANDUP):
            self.pending_walk = (front, rear, z, speed, cycles, continuous)
        else:
            self.gait.start(front, rear, z, speed, cycles)
            self.motion = self.gait
            self.mode = WALK
        self.continuous = continuous
        return None

    def _start_pending(self):
        if self.pending_walk is not None:
            front, rear, z, speed, cycles, continuous = self.pending_walk
            self.pending_walk = None
            self.continuous = continuous  # _motion_finished cleared it: the deadman must cover this walk
            self.gait.start(front, rear, z, speed, cycles)
            self.motion = self.gait
            self.mode = WALK

    def cmd_walk(self, a):
        x, y, w = a[0], a[1], a[2]
        z = a[3] if len(a) > 3 else self.cfg.step_lift
        speed = a[4] if len(a) > 4 else self.speed
        cycles = int(a[5]) if len(a) > 5 else 0
        bad = self.start_walk(x, y, w, z, speed, cycles, cycles == 0)
        if bad:
            return bad
        return bt_cmd.ok("walk x=%s y=%s w=%s z=%s speed=%s cycles=%s" % (
            _fmt(x), _fmt(y), _fmt(w), _fmt(z), _fmt(speed), cycles if cycles else "continuous"))

    def stop_motion(self):
        self.pending_walk = None
        self.continuous = False
        if self.mode == WALK:
            self.gait.request_stop()
            return "stopping: finishing the step, feet down"
        if self.mode == POSE:
            move = self.pose_move
            move.goal = list(move.current)
            move.segments = move.segment  # finish the segment under way, then hold
            return "stopping the pose where it is"
        return "already stopped"

    def cmd_stop(self, a):
        return bt_cmd.ok(self.stop_motion())

    def cmd_stand(self, a):
        if not self.torque:
            return self.cmd_torque(("on",))
        if self.mode == WALK:
            return bt_cmd.ok(self.stop_motion())
        if self.mode == HOLD:
            self.fault = None
            ground = [h[2] for h in self.home]
            self.step_home.start(self.cfg.step_lift, self.speed, ground)
            self.motion = self.step_home
            self.mode = POSE
            return bt_cmd.ok("stepping back to the default stance")
        if self.mode == STANDUP:
            return bt_cmd.ok("standing up")
        if self.mode == MANUAL:
            self._solve_all()
            self.begin_standup()
            return bt_cmd.ok("back to the default stance")
        return self._pose((0.0,) * 6, self.speed, "default stance")

    def cmd_pose(self, a):
        bad = self._needs_stance()
        if bad:
            return bad
        if self.mode in (WALK, STANDUP):
            return bt_cmd.err("busy: %s; send 'stop' first" % self.mode)
        speed = a[6] if len(a) > 6 else self.speed
        return self._pose(a[:6], speed, "pose")

    def _pose(self, goal, speed, what):
        move = self.pose_move
        start = move.current
        n = move.waypoints(start, goal)
        bad = gait.check_pose(self.kin, self.home, start, goal, n)
        if bad:
            return bt_cmd.err("unreachable: leg %d (%s) %s" % (bad[0], LEG_NAMES[bad[0]], ik.REASONS[bad[1]]))
        move.start(goal, speed)
        self.motion = move
        self.mode = POSE
        return bt_cmd.ok("%s %s" % (what, " ".join(_fmt(v) for v in goal)))

    def cmd_speed(self, a):
        self.speed = a[0]
        if self.mode == WALK:
            self.gait.set_speed(a[0])
        return bt_cmd.ok("speed %s cm/s" % _fmt(a[0]))

    def cmd_gait(self, a):
        name = a[0]
        if name not in self.gaits:
            return bt_cmd.err("gait '%s' is not available (have: %s)" % (name, " ".join(sorted(self.gaits))))
        if self.mode == WALK:
            return bt_cmd.err("busy: walking; send 'stop' first")
        self.gait = self.gaits[name]
        return bt_cmd.ok("gait " + name)

    def cmd_timeout(self, a):
        self.timeout_ms = int(a[0] * 1000)
        return bt_cmd.ok("timeout %s s%s" % (_fmt(a[0]), " (deadman off)" if not self.timeout_ms else ""))

    def cmd_rate(self, a):
        hz = int(a[0])
        if hz not in RATES or hz != a[0]:
            return bt_cmd.err("rate must be 25, 50 or 100 Hz")
        bus = self.bus_us + (self.health_us() if self.health is not None else 0)
        need = bus + COMPUTE_BUDGET_US
        period = 1000000 // hz
        if need > period:
            return bt_cmd.err("rate %d Hz needs %d us per tick (bus %d + compute %d) but the period is %d us; raise the servo baud" % (
                hz, need, bus, COMPUTE_BUDGET_US, period))
        if self._moving():
            return bt_cmd.err("busy: %s; send 'stop' first" % self.mode)
        self.cfg.tick_hz = hz
        self.traj.period = self.cfg.period
        self._set_ff_gain()
        if self.on_rate is not None:
            self.on_rate(hz)
        return bt_cmd.ok("rate %d Hz" % hz)

    def health_us(self):
        """Bus time of the per-tick health READ: request, the servo's return delay, reply."""
        baud = self.cfg.servo_baud
        return rx28.wire_us(8, baud) + HEALTH_RETURN_DELAY_US + rx28.wire_us(10, baud)

    def cmd_status(self, a):
        return bt_cmd.ok("mode=%s gait=%s ticks=%d overruns=%d worst_tick_us=%d bus_us=%d errors=%d faults=%d frames=%d cycles=%d speed=%s timeout=%s rate=%d" % (
            self.mode, self.gait.name, self.ticks, self.overruns, self.worst_tick_us, self.bus_us,
            self.errors, self.faults_reported, self.frames, self.gait.cycles_done,
            _fmt(self.speed), _fmt(self.timeout_ms / 1000), self.cfg.tick_hz))

    def cmd_estop(self, a):
        self._halt()
        if self.torque:
            self.mode = HOLD
        return bt_cmd.ok("frozen; send 'stand' to step back home or 'relax'")

    def cmd_relax(self, a):
        self._halt()
        self.torque = False
        self.mode = RELAXED
        if self.bus is not None:
            self.bus.torque_all(False)
        return bt_cmd.ok("torque off")

    def cmd_torque(self, a):
        if a[0] == "off":
            return self.cmd_relax(a)
        if self.torque:
            return bt_cmd.ok("torque already on")
        # RX-28s take a goal position as "torque on": stand up slowly into the default stance.
        for leg in range(4):
            self.traj.place(leg, *self.home[leg])
        self.pose_move.current = [0.0] * 6
        bad = self._solve_all()
        if bad:
            return bt_cmd.err("default stance unreachable: leg %d %s (check the calibration)" % (bad[0], ik.REASONS[bad[1]]))
        if self.bus is not None:
            self.bus.torque_all(True)
        self.torque = True
        self.begin_standup()
        return bt_cmd.ok("torque on, standing up")

    def begin_standup(self):
        """Slew every servo slowly to the current servo values (the default stance)."""
        self.motion = None
        self.mode = STANDUP
        self.slow = True
        self.standup_ticks = int(STANDUP_SECONDS * self.cfg.tick_hz)

    def cmd_help(self, a):
        if a:
            return bt_cmd.ok(" | ".join(bt_cmd.help_text(a[0])))
        return bt_cmd.ok("commands: " + " ".join(c[0] for c in bt_cmd.TABLE) + " (help NAME for details)")

    # ---- drive keys -------------------------------------------------------------------

    def key(self, ch):
        frac = bt_cmd.key_speed_fraction(ch)
        if frac is not None:
            self.key_speed = KEY_MIN_SPEED + frac * (KEY_MAX_SPEED - KEY_MIN_SPEED)
            if self.mode == WALK and self.continuous:
                self.gait.set_speed(self.key_speed)
            return
        if ch == "S":
            self.stop_motion()
            return
        act = bt_cmd.KEY_ACTIONS.get(ch)
        if act is None:
            return
        sx, sy, sw = act
        # Diagonal keys keep the step length: each component is step / sqrt(2).
        k = 0.7071 if sx and sy else 1.0
        self.start_walk(sx * KEY_STEP * k, sy * KEY_STEP * k, sw * KEY_TURN,
                        self.cfg.step_lift, self.key_speed, 0, True)
