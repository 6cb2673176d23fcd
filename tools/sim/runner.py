"""Host runner: firmware/main.py, unmodified, on a simulated board, servo bus and floor."""
import argparse
import contextlib
import json
import math
import os
import runpy
import shutil
import sys
import tempfile
import time as _time

from tools import fwload
from tools.fwload import FIRMWARE, ROOT
from tools.sim.links import SerialLink, TcpLink
from tools.sim.script import SERVO_SETTINGS, SERVO_STATES, parse_script, replies_expected
from tools.sim.servos import ServoBus

__all__ = ["ROOT", "Simulation", "SimEnd", "parse_script", "SERVO_SETTINGS", "SERVO_STATES",
           "TcpLink", "SerialLink", "main"]

LINE_GAP_MS = 50        # a typed line every 50 ms at most
REPLY_WAIT_MS = 1000    # after the script: wait this long at most for the replies it is owed
END_SETTLE_MS = 1250    # after the last motion (and 50 ms): the twin comes to rest, then the run ends
NOT_MOVING_MS = 100     # `@wait done` with nothing moving this long after the reply: no wait
WAIT_DONE_MS = 60000    # `@wait done` gives up after this long (with a warning)
SCRIPT_TAIL_MS = 120000  # without --seconds: a script run ends this long after its last line
_TICKS_PERIOD = 1 << 30
_CLOCK_NAMES = ("ticks_ms", "ticks_us", "ticks_diff", "ticks_add", "sleep_ms", "sleep_us")
RX28_SPEED_UNIT = 0.111 * 2 * math.pi / 60  # rad/s per moving/present speed unit (0.111 rpm)
RX28_LOAD_UNIT = 3.7 / 1000                 # N m per present load unit (~0.1 % of 3.7 N m)
VIDEO_FRAME_MS = 40                         # one video frame per control tick (25 fps)
LINK_POLL_MS = 5                            # real-time mode: look at the link this often
MOVING_MODES = ("walk", "pose", "standup")  # the firmware's modes in which the robot moves
DONE_WORDS = ("done", "reached")            # `@wait done`: a notice with one of these ends it
REPL_MESSAGES = ("stopped: torque off, REPL free",)  # main.py's Ctrl-C line: not for the host


class SimEnd(KeyboardInterrupt):
    """Raised inside the firmware's sleep when simulated time is up (like Ctrl-C)."""


class _FirmwareStdout:
    """stdout during a run, passed on line by line without the firmware's REPL message."""

    def __init__(self, out):
        self.out, self.buf = out, ""

    def write(self, text):
        self.buf += text
        while "\n" in self.buf:
            line, _, self.buf = self.buf.partition("\n")
            if line not in REPL_MESSAGES:
                self.out.write(line + "\n")
        return len(text)

    def flush(self):
        self.out.flush()


class Simulation:
    """One run: the clock, the script, the servo bus and the body (kinematic or MuJoCo).

    Hooks for tools built on top: `sync_hooks` (callables run after every SYNC WRITE, once the
    sample is recorded) and `link` (a real-time client link, see tools/sim/links.py)."""

    def __init__(self, actions, seconds=None, physics="none", zero_error=0, seed=0,
                 tcp=None, video=False, flash_dir=None, board=None, servo_baud=None,
                 imu="none", view=None, link=None):
        self.actions = list(actions)
        self.board_overrides = dict(board or {})  # board.py values changed for this run
        self.servo_baud = servo_baud  # bit rate the servos were set to (None: board.SERVO_BAUD)
        self.flash_dir = flash_dir  # the board's /flash (calib.json); None: a fresh empty one
        self.link = link or tcp  # a real-time link (TcpLink, SerialLink): bytes to and from its client
        self.video = video       # record frames of the twin (offscreen GL)
        self.view = view         # a tools.sim.view.View: real time, drawn in MuJoCo's viewer
        self.recorder = None
        self.sync_hooks = []     # called after every SYNC WRITE sample (e.g. a live view)
        self.wall0 = None
        self.seconds = seconds
        self.cap_ms = None if seconds is None else int(seconds * 1000)
        self.physics = physics
        self.zero_error = zero_error
        self.seed = seed
        self.now_us = 0
        self.end_ms = None
        self.next_action_ms = 10000  # the script starts once the robot stands (or after 10 s)
        self.started = False         # the script's first action was taken
        self.script_done_ms = None   # when the script's last action was taken
        self.wait = None             # an `@wait done` in progress (see _start_wait)
        self.timer_due = {}
        self.bt_out = bytearray()
        self.notices = []
        self.replies = []
        self.reply_times = []  # simulated time (s) of each reply line
        self.owed = 0          # reply lines the firmware owes for what the script sent
        self.commands = []     # (simulated s, text) of every line and key the script sent
        self.warnings = []
        self.samples = []
        self.de_violations = 0
        self.bus_log = bytearray()
        self.ctl = None        # the firmware's motion controller (live counters and mode)
        self.stopped = False
        self.final_mode = None
        self.cycles_cut = 0
        self.status = {}       # the last `status` reply the script asked for, as key=value
        # imu="mpu6050": the twin carries an MPU-6050 on the board's I2C (errors drawn from the
        # seed; the command line's default). "none" (the default here, so that the benches'
        # open-loop figures stay what they were): no chip answers. The kinematic body never has
        # one (the firmware runs open loop).
        self.imu = imu
        self.imu_model = None

    @property
    def last_reply(self):
        """The latest reply line (None before the first)."""
        return self.replies[-1] if self.replies else None

    # ---- the simulated clock, installed into `time` for the firmware's compat module ----

    def ticks_ms(self):
        return (self.now_us // 1000) % _TICKS_PERIOD

    def ticks_us(self):
        self.now_us += 5  # whoever polls the clock in a loop makes time pass
        return self.now_us % _TICKS_PERIOD

    @staticmethod
    def ticks_diff(a, b):
        half = _TICKS_PERIOD >> 1
        return ((a - b + half) % _TICKS_PERIOD) - half

    @staticmethod
    def ticks_add(t, d):
        return (t + d) % _TICKS_PERIOD

    def sleep_ms(self, ms):
        self._advance(int(ms) * 1000)

    def sleep_us(self, us):
        self._advance(int(us))

    def _advance(self, us):
        end = self.now_us + us
        while True:
            nxt = (self.now_us // 1000 + 1) * 1000
            if nxt > end:
                self.now_us = end
                return
            self.now_us = nxt
            self._on_ms(nxt // 1000)

    # ---- what happens every simulated millisecond ------------------------------------

    def _on_ms(self, now_ms):
        machine = self.machine
        for t in list(machine.Timer.instances.values()):
            if not t.running or t.callback is None:
                continue
            period = t.period or (1000 // t.freq if t.freq else 0)
            key = id(t)
            due = self.timer_due.get(key)
            if due is None or due[1] != period:
                self.timer_due[key] = [now_ms + period, period]
            elif now_ms >= due[0]:
                due[0] += period
                t.fire()
        self._check_events()
        if self.twin is not None:
            self.twin_step(now_ms)
        if self.link is not None and now_ms % LINK_POLL_MS == 0:
            self._serve_link(now_ms)
        if self.view is not None and not self.view.frame(self, now_ms) and not self.stopped:
            self._stop()  # the window was closed
        self._collect_bt(now_ms)
        self._run_script(now_ms)
        if self.stopped:
            return
        if self.end_ms is not None and now_ms >= self.end_ms:
            self._stop()
        if self.cap_ms is not None and now_ms >= self.cap_ms:
            if self.link is None and self.end_ms is None:
                self._warn_still_moving("--seconds %g reached" % self.seconds)
            self._stop()

    def _stop(self):
        self.stopped = True
        self.final_mode = getattr(self.ctl, "mode", None)  # before main.py relaxes the robot
        if self.final_mode == "walk":  # cycles of the walk cut short (no '! walk done' for them)
            self.cycles_cut = getattr(getattr(self.ctl, "gait", None), "cycles_done", 0)
        raise SimEnd()

    def _check_events(self):
        """The MAX485 direction pin must be high for every byte written to the servo UART."""
        events = self.machine.EVENTS
        for ev in events:
            if ev[0] == "pin" and ev[1] == self.board.SERVO_DIR_PIN:
                self.de_level = ev[2]
            elif ev[0] == "uart_write" and ev[1] == self.board.SERVO_UART:
                if not self.de_level:
                    self.de_violations += 1
                self.bus_log.extend(ev[2])
        del events[:]

    def _serve_link(self, now_ms):
        """Real-time mode: keep simulated time on the wall clock, pass the client's bytes on."""
        ahead = self.wall0 + now_ms / 1000 - _time.perf_counter()
        if ahead > 0:
            _time.sleep(ahead)
        uart = self.machine.UART.instances.get(self.board.BT_UART)
        data = self.link.poll() if uart is not None else b""
        if data:
            uart.feed(data)
        if self.link.closed:
            self._stop()

    def _collect_bt(self, now_ms):
        uart = self.machine.UART.instances.get(self.board.BT_UART)
        if uart is None:
            return
        data = uart.take_tx()
        if self.link is not None:
            self.link.send(data)
        self.bt_out.extend(data)
        while b"\r\n" in self.bt_out:
            line, _, rest = bytes(self.bt_out).partition(b"\r\n")
            self.bt_out = bytearray(rest)
            text = line.decode("ascii", "replace")
            if text.startswith("!"):
                self.notices.append((now_ms / 1000, text))
                if text == "! standing" and not self.started:
                    self.next_action_ms = min(self.next_action_ms, now_ms + 100)  # stood up: start
                    if self.twin is not None:
                        self.twin.reset_metrics()  # slip and tilt count from standing on
                if self.wait is not None and self._ends_wait(text):
                    self._end_wait(now_ms)
            else:
                self.replies.append(text)
                self.reply_times.append(now_ms / 1000)
                if text.startswith("ok mode="):
                    self.status = dict(kv.split("=", 1) for kv in text[3:].split() if "=" in kv)
                if self.wait is not None and len(self.replies) == self.wait["reply"]:
                    self.wait["answered_ms"] = now_ms
                    if text.startswith("err"):
                        self._end_wait(now_ms)  # the command was refused: nothing to wait for

    # ---- the script ---------------------------------------------------------------------

    def _moving(self):  # a walk queued (behind the heading hold's start) moves soon
        c = self.ctl
        return c is not None and (c.mode in MOVING_MODES or c.pending_walk is not None)

    def _start_wait(self, name, now_ms):
        """`@wait done` / `@wait ! TEXT`: until that notice comes for the line before it."""
        self.wait = {"name": name, "reply": self.owed, "deadline": now_ms + WAIT_DONE_MS,
                     "answered_ms": None}
        if len(self.replies) >= self.owed:  # the line before was answered already
            last = self.replies[self.owed - 1] if self.owed else ""
            if last.startswith("err"):
                self.wait = None
            else:
                self.wait["answered_ms"] = now_ms

    def _ends_wait(self, notice):
        if self.wait["answered_ms"] is None:
            return False  # a notice from before the line's reply is not that line's
        if notice.startswith("! fault"):
            return True
        name = self.wait["name"]
        if name is not None:
            return notice.startswith(name)
        return any(w in notice for w in DONE_WORDS) or notice == "! standing"

    def _end_wait(self, now_ms):
        self.wait = None
        self.next_action_ms = now_ms + LINE_GAP_MS

    def _poll_wait(self, now_ms):
        w = self.wait
        if now_ms > w["deadline"]:
            self.warnings.append("@wait %s gave up after %d s at %.2f s" % (
                w["name"] or "done", WAIT_DONE_MS // 1000, now_ms / 1000))
            self._end_wait(now_ms)
        elif (w["answered_ms"] is not None and now_ms - w["answered_ms"] >= NOT_MOVING_MS
              and not self._moving()):
            self._end_wait(now_ms)  # answered and nothing moves: nothing to wait for

    def _run_script(self, now_ms):
        if self.wait is not None:
            self._poll_wait(now_ms)
        if self.wait is not None or now_ms < self.next_action_ms or self.end_ms is not None:
            return
        if self.link is not None and not self.actions:
            return  # real-time mode: the client decides when the run ends
        uart = self.machine.UART.instances.get(self.board.BT_UART)
        if uart is None:
            return
        if not self.actions:
            self._script_over(now_ms)
            return
        kind, arg = self.actions.pop(0)
        if not self.started:
            self.started = True
            self.owed = len(self.replies)  # main.py's own reply to its boot `torque on`
        self.next_action_ms = now_ms + LINE_GAP_MS
        if kind in ("send", "key", "raw"):
            # replies already in (e.g. an err to raw bytes) are owed to no later line
            self.owed = max(self.owed, len(self.replies)) + replies_expected(kind, arg)
            if kind != "raw":
                self.commands.append((now_ms / 1000, arg.decode("ascii").strip()))
            uart.feed(arg)
        elif kind == "wait":
            self.next_action_ms = now_ms + int(arg * 1000)
        elif kind == "wait_done":
            self._start_wait(arg, now_ms)
        elif kind == "hold-calibration-pose":
            self.bus.hold_pose = dict(zip(self.bus.ids, self.bus.true_centres()))
            for s in self.bus.servos.values():
                s.t[24] = 0
            if self.twin is not None:
                self._push_goals()  # the twin goes limp (nobody holds it up in there)
        elif kind == "release":
            self.bus.hold_pose = None
        elif kind == "servo":
            self._set_servo(*arg)

    def _set_servo(self, sid, what, value):
        s = self.bus.servos.get(sid)
        if s is None:
            return
        if what == "temperature":
            s.t[43] = int(value)
        elif what == "voltage":
            s.t[42] = int(round(value * 10))
        elif what == "error":
            s.forced_error = int(value)
        elif what == "keep-baud":
            s.keep_baud = bool(value)  # it misses writes to its baud register
        else:
            s.silent = what == "silent"

    def _script_over(self, now_ms):
        """After the last action: the replies it is owed, then the end of the last motion."""
        if self.script_done_ms is None:
            self.script_done_ms = now_ms
        since = now_ms - self.script_done_ms
        if len(self.replies) < self.owed and since < REPLY_WAIT_MS:
            return
        if self._moving():
            if self.cap_ms is None and since >= SCRIPT_TAIL_MS:
                self._warn_still_moving("%d s after the script's last line" % (SCRIPT_TAIL_MS // 1000))
                self.end_ms = now_ms
            return
        self.end_ms = now_ms + END_SETTLE_MS

    def _warn_still_moving(self, why):
        """The run ends early: say what was still going on."""
        if self._moving():
            ctl = self.ctl
            gait = getattr(ctl, "gait", None)
            text = "%s while the robot was still moving: mode %s" % (why, ctl.mode)
            if ctl.mode == "walk" and gait is not None:
                text += " (gait %s, %s cycles done)" % (getattr(gait, "name", "?"),
                                                       getattr(gait, "cycles_done", "?"))
            last = next((c for _, c in reversed(self.commands)
                         if c.split(" ")[0].lower() in ("walk", "pose", "stand", "torque")
                         or len(c) == 1), None)
            if last is not None:
                text += ", last motion command %r" % last
            self.warnings.append(text)
        elif self.actions or self.wait is not None:
            self.warnings.append("%s before the script's end (%d actions left)" % (
                why, len(self.actions) + (self.wait is not None)))

    # ---- the body ---------------------------------------------------------------------

    def _goal_units(self):
        goals = self.bus.goals()
        centres = self.bus.true_centres()
        return [centres[i] if g is None else g for i, g in enumerate(goals)]

    def foot_points(self):
        """Body-frame feet (cm) of the true robot for the goals the servos received."""
        u = self._goal_units()
        return [self.true_kin.fk_units(leg, u[3 * leg], u[3 * leg + 1], u[3 * leg + 2])
                for leg in range(4)]

    def joint_angles(self):
        u = self._goal_units()
        return [self.true_kin.unit_to_angle(n, u[n]) for n in range(12)]

    def on_sync(self):
        """After every SYNC WRITE: move the kinematic body, record a sample."""
        t = self.now_us / 1e6
        if self.twin is not None:
            x, y, z, roll, pitch, yaw = self.twin.body_pose()
            feet = [tuple(p) for p in self.twin.foot_positions()]
            pos, rpy = (x * 100, y * 100, z * 100), (roll, pitch, yaw)
            extra = {"slip_m": self.twin.metrics()["foot_slip_m"]}
        else:
            self.body.update(self.foot_points())
            p, rpy = self.body.pose()
            pos = tuple(float(v) for v in p)
            feet = [tuple(float(v) / 100 for v in w) for w in self.body.world]
            extra = {}
        self.samples.append({"t": t, "pos_cm": pos, "rpy": rpy, "feet_m": feet,
                             "units": self._goal_units(), **extra})
        for hook in self.sync_hooks:
            hook(self)

    # ---- the MuJoCo twin ---------------------------------------------------------------

    def _setup_twin(self):
        """Boot lying limp (servos power up with torque off), hook the twin to the servo bus."""
        from tools.sim.twin import Twin, DEFAULT_GEOM, Recorder
        # Goals arrive in whole servo units of the true calibration: no second quantization.
        self.twin = Twin(dict(DEFAULT_GEOM), quantize=False)
        self.twin.reset(self.joint_angles(), standing=False)
        self.bus.power_up([self._servo_units(n, a) for n, a in enumerate(self.twin.joint_angles())])
        self.bus.physics = self._servo_state
        self.bus.on_write = self._push_goals
        self._state_at = None
        if self.video:
            self.recorder = Recorder(self.twin)

    def _servo_units(self, n, angle):
        return min(1023, max(0, self.true_kin.angle_to_unit(n, angle)))

    def _push_goals(self):
        """After any servo write: goals (true calibration), moving speeds and torque flags."""
        servos = [self.bus.servos[sid] for sid in self.bus.ids]
        speeds = [(s.u16(32) & 1023) * RX28_SPEED_UNIT for s in servos]  # 0 = full speed
        self.twin.set_goals(self.joint_angles(), speeds)
        self.twin.set_torque([bool(s.t[24]) for s in servos])

    def _servo_state(self, sid):
        """(position, speed, load, moving) in RX-28 units for one servo, from the physics."""
        tw = self.twin
        if self._state_at != tw.time:
            self._state_at = tw.time
            self._state = (tw.joint_angles(), tw.joint_velocities(), tw.joint_torques(),
                           tw.ramping())
        n = self.bus.ids.index(sid)
        ang, vel, tau, ramp = (v[n] for v in self._state)
        d = self.cfg.directions[n]  # joint angle -> servo rotation (value up = CCW)
        return (self._servo_units(n, ang), _signed_units(d * vel / RX28_SPEED_UNIT),
                _signed_units(d * tau / RX28_LOAD_UNIT), int(ramp or abs(vel) > 0.05))

    def twin_step(self, now_ms=None):
        self.twin.step(0.001)
        if self.imu_model is not None:
            gyro, accel = self.twin.imu()
            self.imu_model.update(gyro, accel, 0.001)
        if self.recorder is not None and now_ms is not None and now_ms % VIDEO_FRAME_MS == 0:
            self.recorder.capture()

    # ---- a whole run ------------------------------------------------------------------

    def run(self):
        saved_time = {n: getattr(_time, n) for n in _CLOCK_NAMES if hasattr(_time, n)}
        for n in _CLOCK_NAMES:
            setattr(_time, n, getattr(self, n))
        try:
            # The firmware's own modules are imported fresh (bound to the simulated clock) and
            # whatever the caller had imported under those names is put back afterwards.
            names = ("machine", "board", "ik", "robot_config", "controller")
            with fwload.isolated(*names, board=True) as mods:
                with contextlib.redirect_stdout(_FirmwareStdout(sys.stdout)):
                    self._run_main(*mods)
        finally:
            for n in _CLOCK_NAMES:
                if n in saved_time:
                    setattr(_time, n, saved_time[n])
                elif hasattr(_time, n):
                    delattr(_time, n)
        return self.metrics()

    def _run_main(self, machine, board, ik, robot_config, controller):
        """Wire the simulated bus and body to the stub machine, then run firmware/main.py."""
        for name, value in self.board_overrides.items():
            if not hasattr(board, name):
                raise ValueError("board.py has no %s" % name)
            setattr(board, name, value)
        machine.reset_stub()
        self.machine, self.board = machine, board
        self.de_level = 0
        self._watch_controller(controller.Controller)
        cfg = robot_config.RobotConfig()
        self.bus = bus = ServoBus(cfg.servo_ids, cfg.centres, self.zero_error, self.seed)
        bus.set_baud(self.servo_baud or board.SERVO_BAUD)
        true_cfg = robot_config.RobotConfig()
        true_cfg.centres = bus.true_centres()
        true_cfg.limits_min = [0] * 12
        true_cfg.limits_max = [1023] * 12
        self.true_kin = ik.LegKinematics(true_cfg)
        self.cfg = cfg
        self.twin = None
        if self.physics == "mujoco":
            self._setup_twin()
            if self.imu != "none" and getattr(board, "IMU_I2C", None) is not None:
                from tools.sim.mpu6050 import MPU6050Model
                self.imu_model = MPU6050Model(self.seed)
                machine.I2C.attach(board.IMU_I2C, board.IMU_ADDR, self.imu_model)
        else:
            from tools.sim.body import KinematicBody
            self.body = KinematicBody(self.foot_points())
        bus.on_sync = self.on_sync
        # The servo UART exists once main.py opened it: hook the bus up then.
        orig_uart = machine.UART

        class WiredUART(orig_uart):
            def __init__(s, id, *a, **kw):
                orig_uart.__init__(s, id, *a, **kw)
                if id == board.SERVO_UART:
                    s.peer = lambda data: bus.receive(data, s.baudrate)

        machine.UART = WiredUART
        self.wall0 = wall0 = _time.perf_counter()
        cwd = os.getcwd()
        flash = self.flash_dir or tempfile.mkdtemp(prefix="sim-flash-")
        os.makedirs(flash, exist_ok=True)
        os.chdir(flash)  # the board runs main.py in /flash
        try:
            runpy.run_path(os.path.join(FIRMWARE, "main.py"), run_name="__main__")
        except SimEnd:
            pass
        finally:
            os.chdir(cwd)
            if not self.flash_dir:
                shutil.rmtree(flash, ignore_errors=True)
        machine.UART = orig_uart
        self._check_events()
        self._collect_bt(self.now_us // 1000)
        if not self.samples:  # stopped before the first SYNC WRITE (a client left early)
            self.on_sync()
        self.wall_seconds = _time.perf_counter() - wall0

    def _watch_controller(self, cls):
        """Keep the controller main.py makes: its live counters and mode are the run's truth.
        (The class is this run's fresh import, so patching it touches nothing else.)"""
        init = cls.__init__

        def watched_init(ctl, *a, **kw):
            init(ctl, *a, **kw)
            self.ctl = ctl

        cls.__init__ = watched_init

    def metrics(self):
        s0, s1 = self.samples[0], self.samples[-1]
        # start = when the robot first stood (the end of the boot stand-up)
        stood = next((t for t, text in self.notices if text == "! standing"), 0.0)
        start = next((s for s in self.samples if s["t"] >= stood), s0)
        dx = (s1["pos_cm"][0] - start["pos_cm"][0]) / 100
        dy = (s1["pos_cm"][1] - start["pos_cm"][1]) / 100
        yaw0 = start["rpy"][2]
        lateral = -math.sin(yaw0) * dx + math.cos(yaw0) * dy
        ctl = self.ctl
        m = {
            "physics": self.physics,
            "sim_seconds": round(self.now_us / 1e6, 6),
            "ticks": getattr(ctl, "ticks", 0),
            "overruns": getattr(ctl, "overruns", 0),
            "mode": self.final_mode if self.stopped else getattr(ctl, "mode", None),
            "bus_us": getattr(getattr(ctl, "out", None), "bus_us", None),
            "frames_sent": self.bus.sync_writes,
            "frames_rejected": self.bus.frames_rejected,
            "de_violations": self.de_violations,
            "distance_m": math.hypot(dx, dy),
            "heading_deg": math.degrees(s1["rpy"][2] - yaw0),
            "lateral_m": lateral,
            "final_rpy_deg": [math.degrees(v) for v in (s1["rpy"][0], s1["rpy"][1], s1["rpy"][2] - yaw0)],
            "cycles": self.cycles_cut + sum(int(t.split("done: ")[1].split()[0])
                                            for _, t in self.notices if "walk done: " in t),
            "replies": list(self.replies),
            "notices": [t for _, t in self.notices],
            "commands": [[round(t, 3), c] for t, c in self.commands],
            "warnings": list(self.warnings),
            "servo_zero_error": self.zero_error,
            "seed": self.seed,
        }
        if self.twin is not None:
            m.update(self.twin.metrics())
            m["body_height_m"] = s1["pos_cm"][2] / 100
        return m


def _signed_units(v):
    """RX-28 speed/load word: magnitude 0..1023, bit 10 set for the CW direction (v < 0)."""
    mag = min(1023, int(round(abs(v))))
    return mag | 1024 if v < 0 and mag else mag


def write_outputs(sim, metrics, args):
    if args.metrics:
        _mkdir_for(args.metrics)
        with open(args.metrics, "w") as f:
            json.dump(metrics, f, indent=2)
    if args.bus_log:
        _mkdir_for(args.bus_log)
        with open(args.bus_log, "wb") as f:
            f.write(sim.bus_log)
    if args.bt_log:
        _mkdir_for(args.bt_log)
        with open(args.bt_log, "w") as f:
            f.write("\n".join(metrics["replies"] + metrics["notices"]) + "\n")
    if args.out:
        from tools.sim.plots import plot_run
        plot_run(sim, args.out)


def _mkdir_for(path):
    d = os.path.dirname(path)
    if d:
        os.makedirs(d, exist_ok=True)


def summary(m):
    text = ("sim %.1f s: distance %.3f m, heading %+.2f deg, lateral %+.3f m, %d cycles, "
            "%d frames (%d rejected, %d direction-pin errors), %d ticks, %d overruns%s" % (
                m["sim_seconds"], m["distance_m"], m["heading_deg"], m["lateral_m"], m["cycles"],
                m["frames_sent"], m["frames_rejected"], m["de_violations"], m["ticks"], m["overruns"],
                (", fell" if m.get("fell") else ", no fall") if "fell" in m else ""))
    if "foot_slip_m" in m:
        text += ("\nphysics: %s, body height %.1f cm, foot slip %.3f m, roll/pitch rms %.2f/%.2f deg"
                 % ("FELL" if m["fell"] else "no fall", m["body_height_m"] * 100, m["foot_slip_m"],
                    m["roll_rms_deg"], m["pitch_rms_deg"]))
    for w in m.get("warnings", ()):
        text += "\nwarning: " + w
    return text


def gl_problem():
    """None if MuJoCo can render offscreen here, else what went wrong (MUJOCO_GL defaults to egl)."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # must be set before mujoco is imported
    try:
        import mujoco
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        mujoco.Renderer(model, 8, 8).close()
    except Exception as e:  # noqa: BLE001 - any GL failure means: no video here
        return "%s: %s" % (type(e).__name__, e)
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.sim", description=__doc__)
    ap.add_argument("--commands", help="command script, or - for stdin (optional with --tcp/--serial)")
    ap.add_argument("--seconds", type=float, help="cap on simulated time")
    ap.add_argument("--physics", choices=("none", "mujoco"), default="none")
    ap.add_argument("--servo-zero-error", type=int, default=0, metavar="UNITS",
                    help="perturb each servo's true zero by up to +-UNITS (seeded)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--imu", choices=("mpu6050", "none"), default="mpu6050",
                    help="the twin's MPU-6050 (errors drawn from --seed), or none; "
                         "--physics none never has one")
    ap.add_argument("--board-set", action="append", default=[], metavar="NAME=VALUE",
                    help="change a board.py value for this run, e.g. SERVO_BAUD=1000000 TICK_HZ=100")
    ap.add_argument("--servo-baud", type=int, metavar="BPS",
                    help="bit rate the simulated servos are set to (default: board SERVO_BAUD)")
    ap.add_argument("--flash", metavar="DIR",
                    help="folder standing for the board's flash (calib.json); default: empty")
    ap.add_argument("--metrics", help="write the metrics JSON here")
    ap.add_argument("--bus-log", help="write the raw servo bus bytes here")
    ap.add_argument("--bt-log", help="write what the firmware sent back here")
    ap.add_argument("--out", help="write plots (PNG) into this folder")
    live = ap.add_mutually_exclusive_group()
    live.add_argument("--tcp", type=int, metavar="PORT",
                      help="real time: serve the Bluetooth UART on 127.0.0.1:PORT (0 = any free port) "
                           "until the client disconnects or --seconds")
    live.add_argument("--serial", metavar="PORT",
                      help="real time: serve the Bluetooth UART on a serial port (e.g. /dev/rfcomm0, "
                           "COM5) until the port goes away, Ctrl-C or --seconds")
    ap.add_argument("--serial-baud", type=int, default=9600, metavar="BAUD",
                    help="with --serial: the port's baud rate (default 9600, as the HC-05)")
    ap.add_argument("--view", action="store_true",
                    help="watch the MuJoCo twin live in MuJoCo's viewer, in real time (needs a display)")
    ap.add_argument("--video", metavar="FILE.gif",
                    help="record the MuJoCo twin (offscreen EGL/OSMesa) as an animated GIF")
    args = ap.parse_args(argv)
    if args.commands is None and args.tcp is None and args.serial is None:
        ap.error("--commands is required (unless --tcp or --serial)")
    if args.video and (args.physics != "mujoco" or not args.video.lower().endswith(".gif")):
        ap.error("--video needs --physics mujoco and a .gif file name")
    view = None
    if args.view:
        from tools.sim.view import View, display_problem
        if args.physics != "mujoco":
            ap.error("--view needs --physics mujoco")
        problem = display_problem()
        if problem:
            print("error: --view needs a window: %s" % problem, file=sys.stderr)
            return 2
        view = View()
    if args.video:
        problem = gl_problem()
        if problem:
            print("error: --video needs offscreen OpenGL (%s); set MUJOCO_GL=egl or osmesa and "
                  "install its library, or run without --video" % problem, file=sys.stderr)
            return 2
    actions = []
    if args.commands is not None:
        text = sys.stdin.read() if args.commands == "-" else open(args.commands).read()
        try:
            actions = parse_script(text)
        except ValueError as e:
            ap.error(str(e))
    board = {}
    for item in args.board_set:
        name, _, value = item.partition("=")
        try:
            board[name] = int(value)
        except ValueError:
            ap.error("--board-set takes NAME=INTEGER, got %r" % item)
    link = None
    if args.tcp is not None:
        link = TcpLink(args.tcp)
        print("listening on %s (real time)" % link.where, flush=True)
    elif args.serial is not None:
        try:
            link = SerialLink(args.serial, args.serial_baud)
        except Exception as e:  # noqa: BLE001 - pyserial raises its own and OS errors
            print("error: cannot open serial port %s: %s" % (args.serial, e), file=sys.stderr)
            return 2
        print("serving %s (real time)" % link.where, flush=True)
    sim = Simulation(actions, args.seconds, args.physics, args.servo_zero_error, args.seed,
                     video=bool(args.video), flash_dir=args.flash, board=board,
                     servo_baud=args.servo_baud, imu=args.imu, view=view, link=link)
    try:
        metrics = sim.run()
    finally:
        if link is not None:
            link.close()
        if view is not None:
            view.close()
    write_outputs(sim, metrics, args)
    if args.video:
        sim.recorder.save_gif(args.video)
        sim.recorder.close()
    print(summary(metrics))
    return 0
