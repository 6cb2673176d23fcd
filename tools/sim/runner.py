"""Host runner: firmware/main.py, unmodified, on a simulated board, servo bus and floor."""
import argparse
import json
import math
import os
import runpy
import sys
import time as _time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIRMWARE = os.path.join(ROOT, "firmware")
STUBS = os.path.join(ROOT, "tools", "stubs")
BOARD_DIR = os.path.join(ROOT, "boards", "STM32F4DISC")
LINE_GAP_MS = 50      # a typed line every 50 ms at most
END_SETTLE_MS = 1000  # after the script: let the robot settle, then ask for status
_TICKS_PERIOD = 1 << 30
_CLOCK_NAMES = ("ticks_ms", "ticks_us", "ticks_diff", "ticks_add", "sleep_ms", "sleep_us")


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
        else:
            raise ValueError("line %d: unknown directive @%s" % (n, word))
    return actions


class Simulation:
    """One run: the clock, the script, the servo bus and the body (kinematic or MuJoCo)."""

    def __init__(self, actions, seconds=None, physics="none", zero_error=0, seed=0):
        self.actions = list(actions)
        self.cap_ms = None if seconds is None else int(seconds * 1000)
        self.physics = physics
        self.zero_error = zero_error
        self.seed = seed
        self.now_us = 0
        self.end_ms = None
        self.next_action_ms = 10000  # the script starts once the robot stands (or after 10 s)
        self.last_reply = None
        self.waiting_done = False
        self.timer_due = {}
        self.bt_out = bytearray()
        self.notices = []
        self.replies = []
        self.samples = []
        self.de_violations = 0
        self.bus_log = bytearray()
        self.status = {}
        self.stopped = False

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
            self.twin_step()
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

    def _collect_bt(self, now_ms):
        uart = self.machine.UART.instances.get(self.board.BT_UART)
        if uart is None:
            return
        self.bt_out.extend(uart.take_tx())
        while b"\r\n" in self.bt_out:
            line, _, rest = bytes(self.bt_out).partition(b"\r\n")
            self.bt_out = bytearray(rest)
            text = line.decode("ascii", "replace")
            if text.startswith("!"):
                self.notices.append((now_ms / 1000, text))
                if text == "! standing" and self.next_action_ms > now_ms + 100:
                    self.next_action_ms = now_ms + 100
                if self.waiting_done and ("done" in text or "reached" in text or "fault" in text):
                    self.waiting_done = False
                    self.next_action_ms = now_ms + LINE_GAP_MS
            else:
                self.replies.append(text)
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
        uart = self.machine.UART.instances.get(self.board.BT_UART)
        if uart is None:
            return
        if not self.actions:
            if not getattr(self, "status_asked", False):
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
        elif kind == "release":
            self.bus.hold_pose = None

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
            speeds = []
            for sid in self.bus.ids:
                s = self.bus.servos[sid]
                v = s.u16(32) & 1023
                speeds.append(v * 0.111 * 2 * math.pi / 60 if v else None)
            self.twin.set_goals(self.joint_angles(), [v or 0 for v in speeds])
            self.twin.set_torque([bool(self.bus.servos[sid].t[24]) for sid in self.bus.ids])
            x, y, z, roll, pitch, yaw = self.twin.body_pose()
            feet = [tuple(p) for p in self.twin.foot_positions()]
            pos, rpy = (x * 100, y * 100, z * 100), (roll, pitch, yaw)
        else:
            self.body.update(self.foot_points())
            p, rpy = self.body.pose()
            pos = tuple(float(v) for v in p)
            feet = [tuple(float(v) / 100 for v in w) for w in self.body.world]
        self.samples.append({"t": t, "pos_cm": pos, "rpy": rpy, "feet_m": feet,
                             "units": self._goal_units()})

    def twin_step(self):
        self.twin.step(0.001)

    # ---- a whole run ------------------------------------------------------------------

    def run(self):
        saved_path = list(sys.path)
        saved_time = {n: getattr(_time, n) for n in _CLOCK_NAMES if hasattr(_time, n)}
        # The firmware's own modules are imported fresh (bound to the simulated clock) and
        # whatever the caller had imported under those names is put back afterwards.
        own = [f[:-3] for f in os.listdir(FIRMWARE) if f.endswith(".py")]
        own += [f[:-3] for f in os.listdir(STUBS) if f.endswith(".py")] + ["board"]
        saved_modules = {n: sys.modules.pop(n) for n in own if n in sys.modules}
        for n in _CLOCK_NAMES:
            setattr(_time, n, getattr(self, n))
        sys.path[:0] = [FIRMWARE, STUBS, BOARD_DIR]
        try:
            import machine
            import board
            import ik
            from robot_config import RobotConfig
            machine.reset_stub()
            self.machine, self.board = machine, board
            self.de_level = 0
            cfg = RobotConfig()
            self.bus = bus = __import__("tools.sim.servos", fromlist=["ServoBus"]).ServoBus(
                cfg.servo_ids, cfg.centres, self.zero_error, self.seed)
            true_cfg = RobotConfig()
            true_cfg.centres = bus.true_centres()
            true_cfg.limits_min = [0] * 12
            true_cfg.limits_max = [1023] * 12
            self.true_kin = ik.LegKinematics(true_cfg)
            self.cfg = cfg
            self.twin = None
            if self.physics == "mujoco":
                from tools.sim.twin import Twin, DEFAULT_GEOM
                self.twin = Twin(dict(DEFAULT_GEOM))
                self.twin.reset(self.joint_angles(), standing=False)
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
                        s.peer = bus.receive

            machine.UART = WiredUART
            wall0 = _time.perf_counter()
            try:
                runpy.run_path(os.path.join(FIRMWARE, "main.py"), run_name="__main__")
            except SimEnd:
                pass
            machine.UART = orig_uart
            self._check_events()
            self._collect_bt(self.now_us // 1000)
            self.wall_seconds = _time.perf_counter() - wall0
        finally:
            sys.path[:] = saved_path
            for n in _CLOCK_NAMES:
                if n in saved_time:
                    setattr(_time, n, saved_time[n])
                elif hasattr(_time, n):
                    delattr(_time, n)
            for name in own:
                sys.modules.pop(name, None)
            sys.modules.update(saved_modules)
        return self.metrics()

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
        return m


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
    return ("sim %.1f s: distance %.3f m, heading %+.2f deg, lateral %+.3f m, %d cycles, "
            "%d frames (%d rejected, %d direction-pin errors), %d ticks, %d overruns%s" % (
                m["sim_seconds"], m["distance_m"], m["heading_deg"], m["lateral_m"], m["cycles"],
                m["frames_sent"], m["frames_rejected"], m["de_violations"], m["ticks"], m["overruns"],
                (", fell" if m.get("fell") else ", no fall") if "fell" in m else ""))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.sim", description=__doc__)
    ap.add_argument("--commands", required=True, help="command script, or - for stdin")
    ap.add_argument("--seconds", type=float, help="cap on simulated time")
    ap.add_argument("--physics", choices=("none", "mujoco"), default="none")
    ap.add_argument("--servo-zero-error", type=int, default=0, metavar="UNITS",
                    help="perturb each servo's true zero by up to +-UNITS (seeded)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--metrics", help="write the metrics JSON here")
    ap.add_argument("--bus-log", help="write the raw servo bus bytes here")
    ap.add_argument("--bt-log", help="write what the firmware sent back here")
    ap.add_argument("--out", help="write plots (PNG) into this folder")
    args = ap.parse_args(argv)
    text = sys.stdin.read() if args.commands == "-" else open(args.commands).read()
    try:
        actions = parse_script(text)
    except ValueError as e:
        ap.error(str(e))
    sim = Simulation(actions, args.seconds, args.physics, args.servo_zero_error, args.seed)
    metrics = sim.run()
    write_outputs(sim, metrics, args)
    print(summary(metrics))
    return 0
