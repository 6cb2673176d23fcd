"""Host runner: firmware/main.py, unmodified, on a simulated board, servo bus and floor."""
import argparse
import json
import math
import os
import runpy
import shutil
import socket
import sys
import tempfile
import time as _time

from tools import fwload
from tools.fwload import FIRMWARE, ROOT
from tools.sim.servos import ServoBus

LINE_GAP_MS = 50      # a typed line every 50 ms at most
END_SETTLE_MS = 1000  # after the script: let the robot settle, then ask for status
_TICKS_PERIOD = 1 << 30
_CLOCK_NAMES = ("ticks_ms", "ticks_us", "ticks_diff", "ticks_add", "sleep_ms", "sleep_us")
RX28_SPEED_UNIT = 0.111 * 2 * math.pi / 60  # rad/s per moving/present speed unit (0.111 rpm)
RX28_LOAD_UNIT = 3.7 / 1000                 # N m per present load unit (~0.1 % of 3.7 N m)
VIDEO_FRAME_MS = 40                         # one video frame per control tick (25 fps)
TCP_POLL_MS = 5                             # real-time mode: look at the socket this often


class SimEnd(KeyboardInterrupt):
    """Raised inside the firmware's sleep when simulated time is up (like Ctrl-C)."""


def parse_script(text):
    """Command script -> list of actions; see the README for the directives."""
    actions = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not line.startswith("@"):
            actions.append(("send", line.encode("ascii") + b"\r\n"))
            continue
        word, _, arg = line[1:].partition(" ")
        arg = arg.strip()
        if word == "wait" and arg == "done":
            actions.append(("wait_done", None))
        elif word == "wait":
            actions.append(("wait", float(arg)))
        elif word == "key":
            if len(arg) != 1:
                raise ValueError("line %d: @key takes one character" % n)
            actions.append(("send", arg.encode("ascii")))
        elif word == "raw":
            actions.append(("send", bytes.fromhex(arg)))
        elif word in ("hold-calibration-pose", "release"):
            actions.append((word, None))
        elif word == "servo":
            parts = arg.split()
            if len(parts) != 3 or parts[1] not in SERVO_SETTINGS:
                raise ValueError("line %d: @servo ID temperature C | voltage V | error BITS" % n)
            actions.append(("servo", (int(parts[0]), parts[1], float(parts[2]))))
        else:
            raise ValueError("line %d: unknown directive @%s" % (n, word))
    return actions


SERVO_SETTINGS = ("temperature", "voltage", "error")


class Simulation:
    """One run: the clock, the script, the servo bus and the body (kinematic or MuJoCo)."""

    def __init__(self, actions, seconds=None, physics="none", zero_error=0, seed=0,
                 tcp=None, video=False, flash_dir=None, board=None, servo_baud=None,
                 imu="mpu6050", view=None):
        self.actions = list(actions)
        self.board_overrides = dict(board or {})  # board.py values changed for this run
        self.servo_baud = servo_baud  # bit rate the servos were set to (None: board.SERVO_BAUD)
        self.flash_dir = flash_dir  # the board's /flash (calib.json); None: a fresh empty one
        self.link = tcp          # a TcpLink: run in real time, bytes to and from its client
        self.video = video       # record frames of the twin (offscreen GL)
        self.view = view         # a tools.sim.view.View: real time, drawn in MuJoCo's viewer
        self.recorder = None
        self.wall0 = None
        self.cap_ms = None if seconds is None else int(seconds * 1000)
        self.physics = physics
        self.zero_error = zero_error
        self.seed = seed
        self.now_us = 0
        self.end_ms = None
        self.next_action_ms = 10000  # the script starts once the robot stands (or after 10 s)
        self.last_reply = None
        self.status_asked = False  # the closing `status` was sent
        self.waiting_done = False
        self.timer_due = {}
        self.bt_out = bytearray()
        self.notices = []
        self.replies = []
        self.reply_times = []  # simulated time (s) of each reply line
        self.samples = []
        self.de_violations = 0
        self.bus_log = bytearray()
        self.status = {}
        self.stopped = False
        # The twin carries an MPU-6050 on the board's I2C (errors drawn from the seed); the
        # kinematic body has no IMU (the firmware runs open loop, as with --imu none).
        self.imu = imu
        self.imu_model = None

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
        if self.link is not None and now_ms % TCP_POLL_MS == 0:
            self._serve_link(now_ms)
        if self.view is not None and not self.view.frame(self, now_ms) and not self.stopped:
            self.stopped = True  # the window was closed
            raise SimEnd()
        self._collect_bt(now_ms)
        self._run_script(now_ms)
        if self.end_ms is not None and now_ms >= self.end_ms and not self.stopped:
            self.stopped = True
            raise SimEnd()
        if self.cap_ms is not None and now_ms >= self.cap_ms and not self.stopped:
            self.stopped = True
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
        if self.link.closed and not self.stopped:
            self.stopped = True
            raise SimEnd()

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
                if text == "! standing" and self.next_action_ms > now_ms + 100:
                    self.next_action_ms = now_ms + 100
                    if self.twin is not None:
                        self.twin.reset_metrics()  # slip and tilt count from standing on
                if self.waiting_done and ("done" in text or "reached" in text or text == "! standing"
                                          or text.startswith("! fault")):
                    self.waiting_done = False
                    self.next_action_ms = now_ms + LINE_GAP_MS
            else:
                self.replies.append(text)
                self.reply_times.append(now_ms / 1000)
                self.last_reply = text
                if self.waiting_done and text.startswith("err"):
                    self.waiting_done = False  # the command was refused: nothing to wait for
                    self.next_action_ms = now_ms + LINE_GAP_MS
                if text.startswith("ok mode="):
                    self.status = dict(kv.split("=", 1) for kv in text[3:].split() if "=" in kv)

    def _run_script(self, now_ms):
        if self.waiting_done and now_ms > self.done_deadline:
            self.waiting_done = False
        if self.waiting_done or now_ms < self.next_action_ms or self.end_ms is not None:
            return
        if self.link is not None and not self.actions:
            return  # real-time mode: the client decides when the run ends
        uart = self.machine.UART.instances.get(self.board.BT_UART)
        if uart is None:
            return
        if not self.actions:
            if not self.status_asked:
                self.status_asked = True
                self.next_action_ms = now_ms + END_SETTLE_MS
                self.actions.append(("send", b"status\r\n"))
                return
            self.end_ms = now_ms + 200
            return
        kind, arg = self.actions.pop(0)
        self.next_action_ms = now_ms + LINE_GAP_MS
        if kind == "send":
            self.last_reply = None
            uart.feed(arg)
        elif kind == "wait":
            self.next_action_ms = now_ms + int(arg * 1000)
        elif kind == "wait_done":
            # nothing to wait for when the command was refused
            self.waiting_done = not (self.last_reply or "").startswith("err")
            self.done_deadline = now_ms + 60000
        elif kind == "hold-calibration-pose":
            self.bus.hold_pose = dict(zip(self.bus.ids, self.bus.true_centres()))
            for s in self.bus.servos.values():
                s.t[24] = 0
            if self.twin is not None:
                self._push_goals()  # the twin goes limp (nobody holds it up in there)
        elif kind == "release":
            self.bus.hold_pose = None
        elif kind == "servo":
            sid, what, value = arg
            s = self.bus.servos.get(sid)
            if s is not None:
                if what == "temperature":
                    s.t[43] = int(value)
                elif what == "voltage":
                    s.t[42] = int(round(value * 10))
                else:
                    s.forced_error = int(value)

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
            with fwload.isolated("machine", "board", "ik", "robot_config", board=True) as mods:
                self._run_main(*mods)
        finally:
            for n in _CLOCK_NAMES:
                if n in saved_time:
                    setattr(_time, n, saved_time[n])
                elif hasattr(_time, n):
                    delattr(_time, n)
        return self.metrics()

    def _run_main(self, machine, board, ik, robot_config):
        """Wire the simulated bus and body to the stub machine, then run firmware/main.py."""
        for name, value in self.board_overrides.items():
            if not hasattr(board, name):
                raise ValueError("board.py has no %s" % name)
            setattr(board, name, value)
        machine.reset_stub()
        self.machine, self.board = machine, board
        self.de_level = 0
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
        if not self.samples:  # stopped before the first SYNC WRITE (a TCP client left early)
            self.on_sync()
        self.wall_seconds = _time.perf_counter() - wall0

    def metrics(self):
        s0, s1 = self.samples[0], self.samples[-1]
        # start = when the robot first stood (the end of the boot stand-up)
        stood = next((t for t, text in self.notices if text == "! standing"), 0.0)
        start = next((s for s in self.samples if s["t"] >= stood), s0)
        dx = (s1["pos_cm"][0] - start["pos_cm"][0]) / 100
        dy = (s1["pos_cm"][1] - start["pos_cm"][1]) / 100
        yaw0 = start["rpy"][2]
        lateral = -math.sin(yaw0) * dx + math.cos(yaw0) * dy
        m = {
            "physics": self.physics,
            "sim_seconds": round(self.now_us / 1e6, 6),
            "ticks": int(self.status.get("ticks", 0)),
            "overruns": int(self.status.get("overruns", 0)),
            "frames_sent": self.bus.sync_writes,
            "frames_rejected": self.bus.frames_rejected,
            "de_violations": self.de_violations,
            "distance_m": math.hypot(dx, dy),
            "heading_deg": math.degrees(s1["rpy"][2] - yaw0),
            "lateral_m": lateral,
            "final_rpy_deg": [math.degrees(v) for v in (s1["rpy"][0], s1["rpy"][1], s1["rpy"][2] - yaw0)],
            "cycles": sum(int(t.split("done: ")[1].split()[0]) for _, t in self.notices if "walk done: " in t),
            "replies": list(self.replies),
            "notices": [t for _, t in self.notices],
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


class TcpLink:
    """A TCP socket on 127.0.0.1 standing in for the Bluetooth link: one client, then done."""

    def __init__(self, port):
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(("127.0.0.1", port))
        self.server.listen(1)
        self.server.setblocking(False)
        self.port = self.server.getsockname()[1]
        self.client = None
        self.closed = False  # the client came and went

    def poll(self):
        """Bytes the client sent since the last call (b'' if none); accepts the client first."""
        if self.client is None:
            if self.closed:
                return b""
            try:
                self.client, _ = self.server.accept()
            except BlockingIOError:
                return b""
            self.client.setblocking(False)
        try:
            data = self.client.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:
            self.close()
        return data

    def send(self, data):
        if self.client is not None and data:
            try:
                self.client.sendall(data)
            except OSError:
                self.close()

    def close(self):
        if self.client is not None:
            self.client.close()
            self.client = None
        self.closed = True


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
    ap.add_argument("--commands", help="command script, or - for stdin (optional with --tcp)")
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
    ap.add_argument("--tcp", type=int, metavar="PORT",
                    help="real time: serve the Bluetooth UART on 127.0.0.1:PORT (0 = any free port) "
                         "until the client disconnects or --seconds")
    ap.add_argument("--view", action="store_true",
                    help="watch the MuJoCo twin live in MuJoCo's viewer, in real time (needs a display)")
    ap.add_argument("--video", metavar="FILE.gif",
                    help="record the MuJoCo twin (offscreen EGL/OSMesa) as an animated GIF")
    args = ap.parse_args(argv)
    if args.commands is None and args.tcp is None:
        ap.error("--commands is required (unless --tcp)")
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
    link = None
    if args.tcp is not None:
        link = TcpLink(args.tcp)
        print("listening on 127.0.0.1:%d (real time)" % link.port, flush=True)
    board = {}
    for item in args.board_set:
        name, _, value = item.partition("=")
        try:
            board[name] = int(value)
        except ValueError:
            ap.error("--board-set takes NAME=INTEGER, got %r" % item)
    sim = Simulation(actions, args.seconds, args.physics, args.servo_zero_error, args.seed,
                     tcp=link, video=bool(args.video), flash_dir=args.flash, board=board,
                     servo_baud=args.servo_baud, imu=args.imu, view=view)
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
