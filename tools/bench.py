"""`make bench`: the thesis's chapter IV measurements repeated on the MuJoCo twin, beside its numbers."""
import argparse
import contextlib
import hashlib
import importlib
import io
import json
import math
import multiprocessing
import os
import pickle
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "out", "bench")
SETTLE = "@wait 1\n"   # the twin is still rising when the firmware says "! standing"
LIFT = 3.0             # cm, the firmware's default step lift (the thesis gives none)
TRAJ_SPEEDS = list(range(30, 65, 2))                       # table 4.6 / 4.8, cm/s
STEPS = [round(2.0 + 0.2 * k, 1) for k in range(11)]       # table 4.7, cm
MISCAL_SEEDS = list(range(1, 9))
MISCAL_UNITS = 4

# Thesis hardware numbers (chapter IV).
THESIS_LEG = {1: 0.90, 2: 1.80, 3: 2.65, 4: 3.55, 5: 4.50}                 # 4.1 actual cm
THESIS_DIST = {4: 36.2, 6: 57.4, 8: 77.5, 10: 98.3}                        # 4.2-4.5 cm
THESIS_SPEED = dict(zip(TRAJ_SPEEDS, [0.21, 0.23, 0.24, 0.24, 0.26, 0.24, 0.25, 0.27, 0.28,
                                      0.28, 0.28, 0.28, 0.27, 0.33, 0.32, 0.32, 0.33, 0.32]))
THESIS_STEP = dict(zip(STEPS, [0.22, 0.22, 0.23, 0.24, 0.26, 0.26, 0.26, 0.27, 0.26, 0.28, 0.28]))
THESIS_HEADING = dict(zip(TRAJ_SPEEDS, [3, 5, 11, 15, 19, 19, 10, 17, 16, 12, 13, 8, 13, 4, 11,
                                        12, 2, 10]))                        # 4.8, deg left
THESIS_POSE = {
    "yaw": dict(zip(range(-20, 21, 4), [-19.12, -15.00, -11.34, -7.65, -3.75, 0.00, 3.80, 7.72,
                                        11.60, 15.60, 19.37])),
    "pitch": dict(zip(range(-8, 9, 2), [-6.41, -5.20, -3.87, -1.79, 0.00, 1.44, 3.01, 5.17, 6.11])),
    "roll": dict(zip(range(-8, 9, 2), [-7.40, -5.30, -3.20, -1.50, 0.00, 1.33, 3.20, 5.20, 7.20])),
}
THESIS_POSE_MEAN = {"yaw": 0.46, "pitch": 0.78, "roll": 0.63}


@contextlib.contextmanager
def firmware_modules(*names):
    """Firmware modules imported fresh from firmware/ under CPython; sys.path and sys.modules
    are put back afterwards (the runner imports its own copies bound to simulated time)."""
    fw = os.path.join(ROOT, "firmware")
    own = [f[:-3] for f in os.listdir(fw) if f.endswith(".py")]
    saved = {n: sys.modules.pop(n) for n in own if n in sys.modules}
    sys.path.insert(0, fw)
    try:
        yield [importlib.import_module(n) for n in names]
    finally:
        sys.path.remove(fw)
        for n in own:
            sys.modules.pop(n, None)
        sys.modules.update(saved)


# ---- one experiment = one command script on the twin --------------------------------------

def walk_script(x, speed, cycles, w=0.0):
    return SETTLE + "walk %g 0 %g %g %g %d\n@wait done\n" % (x, w, LIFT, speed, cycles)


def pose_script(axis, angle):
    ypr = {"yaw": (angle, 0, 0), "pitch": (0, angle, 0), "roll": (0, 0, angle)}[axis]
    return SETTLE + "pose 0 0 0 %g %g %g\n@wait done\n@wait 0.5\n" % ypr


def _sample_at(samples, t):
    """The last sample taken at or before t (s)."""
    best = samples[0]
    for s in samples:
        if s["t"] > t:
            break
        best = s
    return best


def walk_window(sim):
    """(t0, t1) s: the 'ok walk' / 'ok pose' reply and the first 'walk done' / 'pose reached'."""
    t0 = next(t for t, r in zip(sim.reply_times, sim.replies) if r.startswith("ok walk")
              or r.startswith("ok pose"))
    done = [t for t, n in sim.notices if "walk done" in n or "pose reached" in n]
    return t0, (done[0] if done else sim.samples[-1]["t"])


def measure(sim):
    """Body motion from the moment the command was answered to the end of the run."""
    t0, t1 = walk_window(sim)
    a, b, end = _sample_at(sim.samples, t0), _sample_at(sim.samples, t1), sim.samples[-1]
    dx = (end["pos_cm"][0] - a["pos_cm"][0]) / 100
    dy = (end["pos_cm"][1] - a["pos_cm"][1]) / 100
    walked = math.hypot(b["pos_cm"][0] - a["pos_cm"][0], b["pos_cm"][1] - a["pos_cm"][1]) / 100
    return {"distance_m": math.hypot(dx, dy), "dx_m": dx, "dy_m": dy,
            "seconds": t1 - t0, "speed_mps": walked / (t1 - t0) if t1 > t0 else 0.0,
            "heading_deg": math.degrees(end["rpy"][2] - a["rpy"][2]),
            "roll_deg": math.degrees(end["rpy"][0]), "pitch_deg": math.degrees(end["rpy"][1]),
            "yaw_deg": math.degrees(end["rpy"][2] - a["rpy"][2]),
            "slip_m": end.get("slip_m", 0.0) - a.get("slip_m", 0.0)}  # no slip without physics


def run_script(job):
    """Worker: (key, script, zero_error, seed) -> (key, measurements)."""
    from tools.sim.runner import Simulation, parse_script
    key, script, zero_error, seed = job
    sim = Simulation(parse_script(script), physics="mujoco", zero_error=zero_error, seed=seed)
    with contextlib.redirect_stdout(io.StringIO()):
        m = sim.run()
    out = measure(sim)
    out.update(fell=m["fell"], cycles=m["cycles"], roll_rms_deg=m["roll_rms_deg"],
               pitch_rms_deg=m["pitch_rms_deg"], wall_s=sim.wall_seconds,
               sim_s=m["sim_seconds"], faults=[n for n in m["notices"] if n.startswith("! fault")])
    return key, out


# ---- table 4.1: one leg, driven through the firmware's IK directly ---------------------------

def one_leg(job):
    """Worker: leg 0's foot moved +dx cm from its default, the others planted (or the robot held
    up on a stand); the twin's foot travel in the body frame vs the set point."""
    import numpy as np
    from tools.sim.servos import ServoBus
    from tools.sim.twin import Twin, DEFAULT_GEOM
    key, zero_error, seed, stand = job
    with firmware_modules("robot_config", "ik", "trajectory") as (cfg_mod, ik, traj_mod):
        pass
    cfg = cfg_mod.RobotConfig()
    true = cfg_mod.RobotConfig()
    true.centres = ServoBus(cfg.servo_ids, cfg.centres, zero_error, seed).true_centres()
    true.limits_min, true.limits_max = [0] * 12, [1023] * 12
    kin, true_kin = ik.LegKinematics(cfg), ik.LegKinematics(true)
    feet = [list(p) for p in cfg.default_feet]
    units = [0] * 12

    def angles():
        for leg in range(4):
            kin.solve(leg, feet[leg][0], feet[leg][1], feet[leg][2], units)
        return [true_kin.unit_to_angle(n, units[n]) for n in range(12)]

    twin = Twin(dict(DEFAULT_GEOM), quantize=False, fixed_base=stand)
    twin.reset(angles())
    twin.step(1.0)
    home = _foot_in_body(twin, 0, np)
    home_world = np.array(twin.foot_positions()[0])
    traj = traj_mod.FootTrajectories(4, cfg.period)
    for leg in range(4):
        traj.place(leg, *feet[leg])
    rows = []
    for dx in range(1, 6):
        p = cfg.default_feet[0]
        traj.set_target(0, p[0] + dx, p[1], p[2], 5.0)   # slowly, 5 cm/s, at 25 Hz
        while traj.advance():
            feet[0] = list(traj.pos[0])
            twin.set_goals(angles())
            twin.step(cfg.period)
        twin.step(1.0)
        got = _foot_in_body(twin, 0, np) - home
        world = np.array(twin.foot_positions()[0]) - home_world
        rows.append({"set_cm": dx, "actual_cm": float(got[0]) * 100,
                     "off_axis_cm": float(math.hypot(got[1], got[2])) * 100,
                     "world_cm": float(world[0]) * 100})
        traj.set_target(0, p[0], p[1], p[2], 5.0)         # back home between the trials
        while traj.advance():
            feet[0] = list(traj.pos[0])
            twin.set_goals(angles())
            twin.step(cfg.period)
        twin.step(1.0)
    return key, {"rows": rows, "fell": twin.metrics()["fell"]}


def _foot_in_body(twin, leg, np):
    """Foot centre (m) in the body frame of the twin."""
    d = twin.data
    rot = d.xmat[twin._torso].reshape(3, 3)
    return rot.T @ (np.array(twin.foot_positions()[leg]) - d.xpos[twin._torso])


# ---- issue 7 (calibration from the phone) and issue 8 (trot vs dualpod) -------------------

CAL_SEEDS = list(range(1, 7))
CAL_UNITS = 4
CAL_WAITS = [1 + 0.25 * k for k in range(8)]  # s before the walk: samples the twin's scatter
CAL_TARGET_DEG = 1.5
CAL_WALK = (2.8, 40, 14)                       # table 4.8's 1.5 m walk at 40 cm/s
CAPTURE = ("teach\n@wait 0.5\n@hold-calibration-pose\n@wait 0.5\ncapture\n@release\n"
           "@wait done\n")                     # @wait done: until '! standing' after capture
GAIT_STEPS = (2.5, 2.8)
GAIT_SPEEDS = TRAJ_SPEEDS
GAIT_WAITS = CAL_WAITS
GAIT_RATES = (50, 100)
GAIT_DISTANCE = (2.5, 30, 10)                  # 10 cycles = 4 x 10 x 2.5 cm = 100 cm


def walk_line(x, speed, cycles):
    """A straight walk of `cycles` cycles of step x cm at speed cm/s, then wait for its end."""
    return "walk %g 0 0 %g %g %d\n@wait done\n" % (x, LIFT, speed, cycles)


def calib_script(wait, calibrate):
    """Table 4.8's walk `wait` s after standing; calibrate: teach + capture from the phone first."""
    return (SETTLE + CAPTURE if calibrate else "") + "@wait %g\n" % wait + walk_line(*CAL_WALK)


def gait_script(gait_name, hz, walk, wait=1.0):
    """`gait NAME`, `rate HZ` unless 25, then the walk, `wait` s after standing."""
    rate = "rate %d\n" % hz if hz != 25 else ""
    return "@wait %g\ngait %s\n%s%s" % (wait, gait_name, rate, walk)


def simulate(script, zero_error, seed, physics="mujoco", board=None):
    """One scripted run -> (Simulation, metrics), the firmware's prints dropped. With the twin,
    sim.tracked gets (t, twin joint angles, goal angles, feet touching) at every SYNC WRITE."""
    from tools.sim.runner import Simulation, parse_script
    sim = Simulation(parse_script(script), physics=physics, zero_error=zero_error, seed=seed,
                     board=board)
    sim.tracked = []
    sample = sim.on_sync

    def on_sync():
        sample()
        if sim.twin is not None:
            sim.tracked.append((sim.samples[-1]["t"], sim.twin.joint_angles(), sim.joint_angles(),
                                sum(sim.twin.foot_contacts())))

    sim.on_sync = on_sync
    with contextlib.redirect_stdout(io.StringIO()):
        m = sim.run()
    return sim, m


def tracking(sim, t0, t1):
    """(RMS deg of each joint minus the goal sent one tick before, mean feet down) in [t0, t1]."""
    w = [x for x in sim.tracked if t0 <= x[0] <= t1]
    if len(w) < 2:
        return 0.0, 0.0
    lag = [a - g for prev, cur in zip(w, w[1:]) for a, g in zip(cur[1], prev[2])]
    return math.degrees(_rms(lag)), _mean(x[3] for x in w)


def run_extra(job):
    """Worker: (key, script, zero_error, seed, physics) -> (key, measurements + replies checked)."""
    key, script, zero_error, seed, physics = job
    board = FAST_BUS if key[0] == "gait" and key[1] in FAST_LABELS else None
    sim, m = simulate(script, zero_error, seed, physics, board)
    out = measure(sim)
    t0, t1 = walk_window(sim)
    walk = [s for s in sim.samples if t0 <= s["t"] <= t1]
    true = sim.bus.true_centres()
    goals = [tuple(u - c for u, c in zip(s["units"], true)) for s in walk]
    lag, feet = tracking(sim, t0, t1)
    captured = [r for r in sim.replies if r.startswith("ok captured")]
    read = [int(p.split(":")[1]) for p in captured[0].split()[2:14]] if captured else None
    # The twin flags a fall whenever the body touches the floor: `teach` (torque off) always
    # does that, so for calibration runs only the walk counts (body down or tilted from t0 on).
    limp = "teach" in script
    out.update(fell=_fell_from(sim, t0) if limp else m.get("fell", False),
               twin_fell_flag=m.get("fell", False), cycles=m["cycles"], overruns=m["overruns"],
               roll_rms_deg=m.get("roll_rms_deg", 0.0), pitch_rms_deg=m.get("pitch_rms_deg", 0.0),
               foot_slip_m=m.get("foot_slip_m", 0.0),
               walk_roll_rms_deg=_rms(math.degrees(s["rpy"][0]) for s in walk),
               walk_pitch_rms_deg=_rms(math.degrees(s["rpy"][1]) for s in walk),
               joint_lag_rms_deg=lag, feet_down_mean=feet,
               goals_sha=hashlib.sha1(repr(goals).encode()).hexdigest()[:16],
               captured_ok=bool(captured) if "capture" in script else None,
               captured_true=read == true if "capture" in script else None,
               rate_reply=next((r for r in sim.replies if _rate_reply(r)), None),
               errors=[r for r in sim.replies if r.startswith("err") and not _rate_reply(r)],
               wall_s=sim.wall_seconds, sim_s=m["sim_seconds"],
               faults=[n for n in m["notices"] if n.startswith("! fault")])
    return key, out


def _fell_from(sim, t0, tilt=math.radians(45)):
    """Body below half its height at t0, or tilted over 45 deg, at any sample from t0 on."""
    z0 = _sample_at(sim.samples, t0)["pos_cm"][2]
    return any(s["pos_cm"][2] < z0 / 2 or abs(s["rpy"][0]) > tilt or abs(s["rpy"][1]) > tilt
               for s in sim.samples if s["t"] >= t0)


def _rate_reply(line):
    """True for the reply to a `rate` command ('ok rate ...' or 'err rate ...')."""
    return line.split(" ", 2)[1:2] == ["rate"]


def _rms(xs):
    xs = list(xs)
    return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else 0.0


def probe_rates(rates=GAIT_RATES):
    """{hz: the firmware's reply to `rate HZ`} while standing idle (kinematic run, no physics)."""
    out = {}
    for hz in rates:
        sim, _ = simulate(SETTLE + "rate %d\n" % hz, 0, 0, "none")
        out[hz] = next(r for r in sim.replies if _rate_reply(r))
    return out


# Runs on a board whose servos were set to 1 Mbps (board.SERVO_BAUD), where 100 Hz fits.
FAST_BUS = {"SERVO_BAUD": 1000000}
FAST_LABELS = ("dualpod_1mbps_100hz", "trot_1mbps_100hz")


def gait_configs(rates):
    """(label, gait, Hz) compared in issue 8: dualpod and trot at 25 Hz, trot at accepted rates,
    and both at 100 Hz with the servo bus at 1 Mbps."""
    return [("dualpod", "dualpod", 25), ("trot", "trot", 25)] + [
        ("trot_%dhz" % hz, "trot", hz) for hz, reply in sorted(rates.items()) if reply.startswith("ok")] + [
        ("dualpod_1mbps_100hz", "dualpod", 100), ("trot_1mbps_100hz", "trot", 100)]


def calib_jobs(seeds=CAL_SEEDS, waits=CAL_WAITS, physics="mujoco"):
    """Issue 7 runs: per seed the walk before and after a phone calibration; the exact robot."""
    out = [(("cal_ref", w), calib_script(w, True), 0, 0, physics) for w in waits]
    for s in seeds:
        for w in waits:
            out.append((("cal_before", s, w), calib_script(w, False), CAL_UNITS, s, physics))
            out.append((("cal_after", s, w), calib_script(w, True), CAL_UNITS, s, physics))
    return out


def gait_jobs(rates, steps=GAIT_STEPS, speeds=GAIT_SPEEDS, waits=GAIT_WAITS, physics="mujoco"):
    """Issue 8 runs per gait: a ~2 m speed sweep per step, 10 cycles, the 1.5 m heading walk."""
    out = []
    for label, name, hz in gait_configs(rates):
        for s in steps:
            for v in speeds:
                walk = walk_line(s, v, math.ceil(200 / (4 * s)))
                out.append((("gait", label, "speed", s, v), gait_script(name, hz, walk), 0, 0, physics))
        out.append((("gait", label, "distance"), gait_script(name, hz, walk_line(*GAIT_DISTANCE)),
                    0, 0, physics))
        for w in waits:
            out.append((("gait", label, "heading", w), gait_script(name, hz, walk_line(*CAL_WALK), w),
                        0, 0, physics))
    return out


def calib_summary(r, seeds=CAL_SEEDS, waits=CAL_WAITS):
    """Per seed: heading before / after the phone calibration vs the exact robot (deg)."""
    ref = [r[("cal_ref", w)]["heading_deg"] for w in waits]
    out = {"ref_mean_deg": _mean(ref), "ref_sd_deg": _sd(ref), "ref_runs_deg": ref,
           "target_deg": CAL_TARGET_DEG, "seeds": {}}
    for s in seeds:
        before = [r[("cal_before", s, w)]["heading_deg"] for w in waits]
        runs = [r[("cal_after", s, w)] for w in waits]
        after = [m["heading_deg"] for m in runs]
        diff = abs(_mean(after) - _mean(ref))
        se = math.sqrt((_sd(after) ** 2 + _sd(ref) ** 2) / len(waits))
        out["seeds"][s] = {
            "before_deg": _mean(before), "before_sd": _sd(before),
            "after_deg": _mean(after), "after_sd": _sd(after), "after_vs_ref_deg": diff,
            "se_deg": se, "holds": diff <= CAL_TARGET_DEG,
            "paired_within": sum(1 for a, b in zip(after, ref) if abs(a - b) <= CAL_TARGET_DEG),
            "captured_ok": all(m["captured_ok"] for m in runs),
            "captured_true": all(m["captured_true"] for m in runs),
            "goals_as_ref": all(m["goals_sha"] == r[("cal_ref", w)]["goals_sha"]
                                for m, w in zip(runs, waits)),
            "falls": sum(1 for m in runs if m["fell"])}
    return out


def table_calibration(r, seeds=CAL_SEEDS, waits=CAL_WAITS):
    """Issue 7's table: per seed, before / after calibration and the distance to the exact robot."""
    c = calib_summary(r, seeds, waits)
    rows = []
    for s, d in c["seeds"].items():
        rows.append([s, d["before_deg"], d["before_sd"], d["after_deg"], d["after_sd"],
                     d["after_vs_ref_deg"], d["se_deg"], "yes" if d["holds"] else "no",
                     "%d/%d" % (d["paired_within"], len(waits)),
                     "yes" if d["captured_ok"] and d["captured_true"] else
                     ("ok captured, values off" if d["captured_ok"] else "NO"),
                     "yes" if d["goals_as_ref"] else "no"])
    rows.append(["exact zeros (ref)", "", "", c["ref_mean_deg"], c["ref_sd_deg"], "", "", "", "",
                 "yes" if all(r[("cal_ref", w)]["captured_ok"] for w in waits) else "NO", ""])
    ds = list(c["seeds"].values())
    rows.append(["mean |.|", _mean(abs(d["before_deg"]) for d in ds), "",
                 _mean(abs(d["after_deg"]) for d in ds), "", _mean(d["after_vs_ref_deg"] for d in ds),
                 "", "%d/%d" % (sum(d["holds"] for d in ds), len(ds)),
                 "%d/%d" % (sum(d["paired_within"] for d in ds), len(ds) * len(waits)), "", ""])
    held = sum(d["holds"] for d in ds)
    notes = [
        "Each seed is one robot with true servo zeros off by up to +-%d units. 'before': table "
        "4.8's walk (step %g cm, speed %g cm/s, %d cycles, 1.57 m) as it is; 'after': `teach`, "
        "`@hold-calibration-pose`, `capture`, `@release`, `@wait done` (until '! standing'), "
        "then the same walk; 'ref': the exact robot (zero_error=0) with the after-script. Every "
        "heading is the mean of %d runs that start the walk %s s after standing (sd = their "
        "spread); '+-' is one standard error of after - ref." % (
            CAL_UNITS, CAL_WALK[0], CAL_WALK[1], CAL_WALK[2], len(waits),
            ", ".join("%g" % w for w in waits)),
        "'ok captured = true zeros': capture replied 'ok captured' in every run and the 12 values "
        "it read are the true zeros. 'walk goals = ref's': every servo goal of the walk, relative "
        "to that servo's true zero, equals the exact robot's on every tick (the calibration is "
        "complete: the firmware commands the same joint angles). Falls during the walks (body "
        "below half its height or tilted over 45 deg): %d of %d runs; the twin's own fall flag is "
        "set in every run with `teach`, where the limp body lies on the floor until capture." % (
            sum(d["falls"] for d in ds) + sum(1 for w in waits if r[("cal_ref", w)]["fell"])
            + sum(1 for s in seeds for w in waits if r[("cal_before", s, w)]["fell"]),
            len(waits) * (2 * len(seeds) + 1)),
        "Target: after calibration the heading is within %.1f deg of the exact robot's: holds for "
        "%d of %d seeds. %s" % (
            CAL_TARGET_DEG, held, len(ds),
            "The twin cannot resolve it: the exact robot itself ends its 1.5 m walk anywhere "
            "between %.1f and %.1f deg (sd %.1f) depending only on when the walk starts (the state "
            "differs by micrometres; with ~%.1f m of foot slip per walk the heading is chaotic), so "
            "single runs scatter by several degrees and %d-run means still carry +-%.1f deg. "
            "Before calibration the error is systematic (mean |.| %.1f deg); after it, what is "
            "left is that scatter." % (
                min(c["ref_runs_deg"]), max(c["ref_runs_deg"]), c["ref_sd_deg"],
                _mean(r[("cal_ref", w)]["slip_m"] for w in waits), len(waits),
                _mean(d["se_deg"] for d in ds), _mean(abs(d["before_deg"]) for d in ds))
            if held < len(ds) else "")]
    return ("Calibration from the phone (issue 7): heading over 1.5 m before / after `capture`",
            ["seed", "before deg", "before sd", "after deg", "after sd", "|after - ref| deg",
             "+- (1 se)", "within %.1f deg" % CAL_TARGET_DEG, "paired runs within",
             "ok captured = true zeros", "walk goals = ref's"], rows, notes)


def gait_summary(r, label, steps=GAIT_STEPS, speeds=GAIT_SPEEDS, waits=GAIT_WAITS):
    """One gait configuration's issue 8 numbers (speeds m/s, distance cm, angles deg, slip m)."""
    runs = [m for k, m in r.items() if k[:2] == ("gait", label)]
    sweep = {s: {v: r[("gait", label, "speed", s, v)]["speed_mps"] for v in speeds} for s in steps}
    top = {s: max(sweep[s].items(), key=lambda kv: kv[1]) for s in steps}
    dist = r[("gait", label, "distance")]
    head = [r[("gait", label, "heading", w)] for w in waits]
    nominal = 4 * GAIT_DISTANCE[0] * GAIT_DISTANCE[2]
    return {"top_speed_mps": max(t[1] for t in top.values()),
            "top_speed_by_step": {s: {"mps": t[1], "at_cmps": t[0]} for s, t in top.items()},
            "sweep_mps": sweep,
            "distance_10_cycles_cm": 100 * dist["distance_m"],
            "distance_10_cycles_plan_cm": plan_distance_cm(*_gait_of(label, r)),
            "distance_err_pct": 100 * (100 * dist["distance_m"] - nominal) / nominal,
            "heading_mean_deg": _mean(m["heading_deg"] for m in head),
            "heading_abs_mean_deg": _mean(abs(m["heading_deg"]) for m in head),
            "heading_sd_deg": _sd(m["heading_deg"] for m in head),
            "roll_rms_deg": _mean(m["roll_rms_deg"] for m in head),
            "pitch_rms_deg": _mean(m["pitch_rms_deg"] for m in head),
            "walk_roll_rms_deg": _mean(m["walk_roll_rms_deg"] for m in head),
            "walk_pitch_rms_deg": _mean(m["walk_pitch_rms_deg"] for m in head),
            "foot_slip_m": dist["foot_slip_m"],
            "joint_lag_rms_deg": dist["joint_lag_rms_deg"], "feet_down_mean": dist["feet_down_mean"],
            "slip_per_m": _mean(m["foot_slip_m"] / max(m["distance_m"], 1e-6) for m in head),
            "falls": sum(1 for m in runs if m["fell"]), "runs": len(runs),
            "overruns": max(m["overruns"] for m in runs),
            "errors": sorted({e for m in runs for e in m["errors"]}),
            "faults": sorted({f for m in runs for f in m["faults"]})}


def _gait_of(label, r):
    """(gait name, Hz) of a configuration label."""
    return next((name, hz) for lb, name, hz in gait_configs(r[("rates",)]) if lb == label)


def gaits_json(r, **kw):
    """bench.json's "gaits": {"dualpod": {...}, "trot": {..., "rates", "rate_50": {...}}}."""
    rates = r[("rates",)]
    out = {}
    for label, name, hz in gait_configs(rates):
        g = dict(gait_summary(r, label, **kw), gait=name, rate_hz=hz)
        if label == name:
            out[name] = g
        elif label in FAST_LABELS:
            out[name]["1mbps_%dhz" % hz] = g
        else:
            out["trot"]["rate_%d" % hz] = g
    out["trot"]["rates"] = {str(hz): reply for hz, reply in rates.items()}
    return out


def _verdict(ok):
    return "holds" if ok else "does NOT hold"


def table_gaits(r, steps=GAIT_STEPS, speeds=GAIT_SPEEDS, waits=GAIT_WAITS):
    """Issue 8's table: one row per gait configuration, the targets in the notes."""
    rates = r[("rates",)]
    cfgs = gait_configs(rates)
    g = {label: gait_summary(r, label, steps, speeds, waits) for label, _, _ in cfgs}
    d = g["dualpod"]
    rows = []
    for label, name, hz in cfgs:
        x = g[label]
        rows.append([label, hz] + ["%.3f @ %d" % (x["top_speed_by_step"][s]["mps"],
                                                 x["top_speed_by_step"][s]["at_cmps"]) for s in steps]
                    + [x["top_speed_mps"] / d["top_speed_mps"], plan_distance_cm(name, hz),
                       x["distance_10_cycles_cm"],
                       x["distance_err_pct"], x["heading_mean_deg"], x["heading_abs_mean_deg"],
                       x["heading_sd_deg"], x["roll_rms_deg"], x["pitch_rms_deg"],
                       x["foot_slip_m"], x["foot_slip_m"] / d["foot_slip_m"], x["slip_per_m"],
                       x["joint_lag_rms_deg"], x["feet_down_mean"], "%d/%d" % (x["falls"], x["runs"])])
    trots = [(label, hz) for label, name, hz in cfgs if name == "trot"]
    ticks, swing_s = trot_floor()
    floor = max(ticks, math.ceil(swing_s / 0.04 - 1e-9))  # swing ticks at 25 Hz
    speed_ok = ["%s Hz %.2fx: %s" % (hz, g[lb]["top_speed_mps"] / d["top_speed_mps"],
                                     _verdict(g[lb]["top_speed_mps"] >= 1.5 * d["top_speed_mps"]))
                for lb, hz in trots]
    dist_ok = ["%s %s Hz %.1f cm: %s" % (name, hz, g[lb]["distance_10_cycles_cm"],
                                         _verdict(abs(g[lb]["distance_err_pct"]) <= 5))
               for lb, name, hz in cfgs]
    slip_ok = ["%s Hz %.2fx: %s" % (hz, g[lb]["foot_slip_m"] / d["foot_slip_m"],
                                    _verdict(g[lb]["foot_slip_m"] <= 0.5 * d["foot_slip_m"]))
               for lb, hz in trots]
    notes = [
        "Same robot (exact zeros), servo limits and steps. 'top m/s step S @ v': the best body "
        "speed (travel from 'ok walk' to '! walk done' over that time) of a sweep of commanded "
        "speed %d..%d cm/s over about 2 m (%s cycles). Distance: 10 cycles of step %g cm at %g "
        "cm/s (aim 100 cm); 'plan': what the firmware's gait commands (the planted feet's travel "
        "in the body frame, integrated without the twin). 'joint lag': RMS over the 10-cycle walk "
        "of each twin joint minus the goal sent the tick before (where feed-forward means it to "
        "be); 'feet down': mean number of feet touching the floor during that walk. Heading, "
        "roll/pitch RMS (twin metrics, from '! standing' to the end of the run) and slip per m: mean of %d runs of table 4.8's 1.5 m walk (step %g, %g cm/s, "
        "%d cycles) started %s s after standing; 'heading sd' is their spread. Foot slip m: "
        "foot_slip_m of the 10-cycle walk." % (
            speeds[0], speeds[-1], "/".join("%d" % math.ceil(200 / (4 * s)) for s in steps),
            GAIT_DISTANCE[0], GAIT_DISTANCE[1], len(waits), CAL_WALK[0], CAL_WALK[1], CAL_WALK[2],
            ", ".join("%g" % w for w in waits)),
        "Targets: trot top speed >= 1.5x dualpod's: " + "; ".join(speed_ok) + ". Distance within "
        "5 % of 100 cm: " + "; ".join(dist_ok) + ". Trot foot slip <= half of dualpod's: "
        + "; ".join(slip_ok) + ".",
        "Servo tracking at 25 Hz: the firmware plans %.1f cm for the trot's 10 cycles; in the "
        "twin its joints trail the goal sent the tick before by %.1f deg RMS (dualpod %.1f) and "
        "%.2f feet touch the floor on average (dualpod %.2f; a trot means 2)." % (
            plan_distance_cm("trot"), g["trot"]["joint_lag_rms_deg"], d["joint_lag_rms_deg"],
            g["trot"]["feet_down_mean"], d["feet_down_mean"]),
        "Rates: " + "; ".join("`rate %d` -> \"%s\"" % kv for kv in sorted(rates.items())) + ". "
        + rate_note(rates),
        "Trot timing at 25 Hz: a swing takes at least %d ticks (MIN_SWING_TICKS %d, MIN_SWING_S "
        "%g s) and at duty 0.5 the stance as long, so a cycle is at least %d ticks = %.2f s: at "
        "most 4 x step per cycle (%s) however fast the command. Walk-only roll/pitch RMS (samples "
        "between 'ok walk' and '! walk done'): %s." % (
            floor, ticks, swing_s, 2 * floor, 2 * floor * 0.04, ", ".join(
                "%.2f m/s at %g cm" % (4 * s / 100 / (2 * floor * 0.04), s) for s in steps),
            "; ".join("%s %.2f/%.2f deg" % (lb, g[lb]["walk_roll_rms_deg"],
                                             g[lb]["walk_pitch_rms_deg"]) for lb, _, _ in cfgs))]
    errs = sorted({e for x in g.values() for e in x["errors"] + x["faults"]})
    if len(cfgs) == 2:
        notes.append("No faster trot run: the firmware refused every rate above 25 Hz.")
    if errs:
        notes.append("Firmware refusals or faults in these runs: " + "; ".join(errs))
    return ("Trot vs dualpod (issue 8)",
            ["configuration", "rate Hz"] + ["top m/s step %g @ cm/s" % s for s in steps]
            + ["top / dualpod", "10 cycles plan cm", "10 cycles cm", "err %", "heading deg", "heading |.|",
               "heading sd", "roll rms deg", "pitch rms deg", "foot slip m", "slip / dualpod",
               "slip per m", "joint lag deg", "feet down", "falls"], rows, notes)


def table_gait_sweep(r, steps=GAIT_STEPS, speeds=GAIT_SPEEDS):
    """Issue 8's speed sweep: measured body speed per commanded speed, gait and step."""
    cfgs = gait_configs(r[("rates",)])
    cols = [(label, name, hz, s) for s in steps for label, name, hz in cfgs]
    rows = [[v] + [r[("gait", label, "speed", s, v)]["speed_mps"] for label, _, _, s in cols]
            for v in speeds]
    return ("Trot vs dualpod (issue 8): body speed m/s vs commanded speed, about 2 m",
            ["cm/s"] + ["%s %s Hz step %g" % (name, hz, s) for _, name, hz, s in cols], rows,
            ["dualpod: the command is the foot trajectory speed; trot: the stance foot speed "
             "(the body's, without slip), until its tick floor caps it."])


def plan_distance_cm(gait_name, hz=25, step=GAIT_DISTANCE[0], speed=GAIT_DISTANCE[1],
                     cycles=GAIT_DISTANCE[2]):
    """Body travel the firmware's gait commands (planted feet's mean travel, no slip), cm."""
    with firmware_modules("gait", "trajectory", "robot_config") as (gait, trajectory, cfg_mod):
        cfg = cfg_mod.RobotConfig()
        cfg.tick_hz = hz
        home = cfg.default_feet
        traj = trajectory.FootTrajectories(4, cfg.period)
        for leg in range(4):
            traj.place(leg, *home[leg])
        g = gait.GAITS[gait_name](traj, home)
        g.start(*gait.walk_points(home, step, 0, 0), LIFT, speed, cycles)
        dist, alive = 0.0, True
        while alive:
            before = [list(p) for p in traj.pos]
            alive = g.update()
            traj.advance()
            down = [i for i in range(4) if traj.pos[i][2] == before[i][2] == home[i][2]]
            if down:
                dist -= sum(traj.pos[i][0] - before[i][0] for i in down) / len(down)
    return dist


def trot_floor():
    """(MIN_SWING_TICKS, MIN_SWING_S) of firmware/trot.py."""
    with firmware_modules("trot") as (trot,):
        return trot.MIN_SWING_TICKS, trot.MIN_SWING_S


def rate_note(rates):
    """What the servo bus needs per tick at 57600 baud: SYNC WRITE + one health READ + compute."""
    with firmware_modules("rx28", "controller", "robot_config") as (rx28, controller, cfg_mod):
        baud = cfg_mod.RobotConfig().servo_baud
        sync = rx28.wire_us(rx28.sync_write_len(12, 4), baud)
        read = rx28.wire_us(8, baud) + rx28.wire_us(6 + 4, baud) + 500  # READ 4 bytes, 500 us delay
        budget = controller.COMPUTE_BUDGET_US
    need = sync + read + budget
    accepted = [hz for hz, reply in sorted(rates.items()) if reply.startswith("ok")]
    text = ("At %d baud a tick needs the SYNC WRITE (%d us) + the firmware's compute budget (%d us) "
            "= %d us, and with the health READ each tick (%d us: request, reply, 500 us return "
            "delay) %d us." % (baud, sync, budget, sync + budget, read, need))
    over = [hz for hz in accepted if need > 1000000 // hz]
    if over:
        text += (" The firmware accepts %s Hz although that does not fit the %s us period with the "
                 "health read (its check leaves the read out): firmware issue; the twin's bus is "
                 "instant, so those runs show the gait, not the bus." % (
                     "/".join("%d" % h for h in over), "/".join("%d" % (1000000 // h) for h in over)))
    text += " Faster rates need the servos at 1 Mbps (board.SERVO_BAUD; not changed here)."
    return text


# ---- the experiments, the pool, the report --------------------------------------------------

def jobs():
    walks = []
    for v in TRAJ_SPEEDS:
        walks.append((("speed", v), walk_script(2.8, v, 18), 0, 0))      # 18 x 11.2 cm = 2.02 m
        walks.append((("heading", v), walk_script(2.8, v, 14), 0, 0))    # 14 x 11.2 cm = 1.57 m
    for s in STEPS:
        walks.append((("step", s), walk_script(s, 40, math.ceil(200 / (4 * s))), 0, 0))
    for n in THESIS_DIST:
        walks.append((("distance", n), walk_script(2.5, 30, n), 0, 0))
    for axis, table in THESIS_POSE.items():
        for a in table:
            walks.append((("pose", axis, a), pose_script(axis, a), 0, 0))
    for seed in MISCAL_SEEDS:
        for v in TRAJ_SPEEDS:
            walks.append((("miscal_heading", seed, v), walk_script(2.8, v, 14), MISCAL_UNITS, seed))
        for axis, table in THESIS_POSE.items():
            for a in (min(table), max(table)):
                walks.append((("miscal_pose", seed, axis, a), pose_script(axis, a),
                              MISCAL_UNITS, seed))
    legs = [(("leg", 0), 0, 0, False), (("leg_stand", 0), 0, 0, True)]
    legs += [(("miscal_leg", s), MISCAL_UNITS, s, False) for s in MISCAL_SEEDS]
    return walks, legs


def run_all(processes):
    walks, legs = jobs()
    rates = probe_rates()
    extras = calib_jobs() + gait_jobs(rates)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(processes) as pool:
        leg_async = pool.map_async(one_leg, legs)
        extra_async = pool.map_async(run_extra, extras, chunksize=1)
        results = dict(pool.map(run_script, walks, chunksize=1))
        results.update(dict(leg_async.get()))
        results.update(dict(extra_async.get()))
    results[("rates",)] = rates
    return results


def phase_ticks(step, speed, lift=LIFT, period=0.04):
    """Ticks of the dualpod's two phase kinds at a foot speed: (swing+stance, put-down)."""
    with firmware_modules("trajectory") as (trajectory,):
        ticks_for = trajectory.ticks_for
    swing = ticks_for(math.hypot(2 * step, lift), speed, period)
    stance = ticks_for(2 * step, speed, period)
    down = ticks_for(lift, speed, period)
    return max(swing, stance), down


# ---- tables: (title, header, rows, notes) ---------------------------------------------------

def _mean(xs):
    xs = list(xs)
    return sum(xs) / len(xs) if xs else float("nan")


def _sd(xs):
    xs = list(xs)
    m = _mean(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / max(1, len(xs) - 1))


def table_leg(r):
    cal, stand = r[("leg", 0)]["rows"], r[("leg_stand", 0)]["rows"]
    mis = [r[("miscal_leg", s)]["rows"] for s in MISCAL_SEEDS]
    rows = []
    for k, row in enumerate(cal):
        dx = row["set_cm"]
        m_act = _mean(m[k]["actual_cm"] for m in mis)
        rows.append([dx, THESIS_LEG[dx], 100 * (dx - THESIS_LEG[dx]) / dx, row["actual_cm"],
                     100 * abs(row["actual_cm"] - dx) / dx, row["world_cm"],
                     stand[k]["actual_cm"], 100 * abs(stand[k]["actual_cm"] - dx) / dx, m_act,
                     _mean(100 * abs(m[k]["actual_cm"] - dx) / dx for m in mis)])
    rows.append(["mean", "", 11.0, "", _mean(x[4] for x in rows), "", "", _mean(x[7] for x in rows),
                 "", _mean(x[9] for x in rows)])
    return ("Table 4.1: one leg, foot moved +x from its default (others planted)",
            ["set cm", "thesis cm", "thesis err %", "twin cm", "twin err %",
             "twin foot on floor cm", "on a stand cm", "stand err %", "miscal twin cm",
             "miscal err %"], rows,
            ["Leg 0 (right front) driven through firmware/ik.py and the trajectory at 5 cm/s, "
             "foot kept on the floor. 'twin cm' is the foot's travel in the body frame (what IK "
             "and the servos deliver); 'on floor' is its travel over the ground: the dragged foot "
             "pushes the body back, so that is much less. 'On a stand': the body held up, the "
             "leg in the air (only its own weight loads it). 'miscal': true servo zeros off by up to "
             "+-%d units, mean of %d seeds." % (MISCAL_UNITS, len(MISCAL_SEEDS))])


def table_distance(r):
    rows = []
    for n, thesis in THESIS_DIST.items():
        m = r[("distance", n)]
        d = 100 * m["distance_m"]
        rows.append([n, 10 * n, thesis, 10 * n - thesis, d, 10 * n - d, 100 * m["slip_m"],
                     m["heading_deg"]])
    return ("Tables 4.2-4.5: distance, step 2.5 cm, speed 30 cm/s",
            ["cycles", "target cm", "thesis cm", "thesis err cm", "twin cm", "twin err cm",
             "twin foot slip cm", "twin heading deg"], rows,
            ["Distance = body displacement from the 'ok walk' reply to the end of the run. "
             "The firmware closes the step onto the default stance, so N cycles aim at exactly "
             "4 N steps (the thesis's shortfall of about one step does not apply)."])


def table_speed(r):
    rows = []
    for v in TRAJ_SPEEDS:
        m = r[("speed", v)]
        full, down = phase_ticks(2.8, v)
        ideal = 4 * 2.8 / 100 / (2 * (full + down) * 0.04)
        rows.append([v, "%d+%d" % (full, down), 2 * (full + down), ideal, THESIS_SPEED[v],
                     m["speed_mps"], m["distance_m"], m["slip_m"], m["heading_deg"]])
    return ("Table 4.6: robot speed vs trajectory speed, step 2.8 cm, 18 cycles (2.02 m)",
            ["traj cm/s", "ticks/phase", "ticks/cycle", "no-slip m/s", "thesis m/s", "twin m/s",
             "twin dist m", "twin slip m", "twin heading deg"], rows,
            ["ticks/phase = swing-and-stance phase + put-down phase (each cycle has two of each); "
             "at 25 Hz a segment takes whole ticks, so speeds with the same tick counts give the "
             "same gait (saturation). 'no-slip' = 4 x step / cycle time. Twin speed = body "
             "travel from the 'ok walk' reply to '! walk done' over that time."])


def table_step(r):
    rows = []
    for s in STEPS:
        m = r[("step", s)]
        n = math.ceil(200 / (4 * s))
        full, down = phase_ticks(s, 40)
        ideal = 4 * s / 100 / (2 * (full + down) * 0.04)
        rows.append([s, n, 2 * (full + down), ideal, THESIS_STEP[s], m["speed_mps"],
                     m["distance_m"], m["distance_m"] / (4 * s * n / 100), m["slip_m"]])
    return ("Table 4.7: robot speed vs step, speed 40 cm/s, about 2 m",
            ["step cm", "cycles", "ticks/cycle", "no-slip m/s", "thesis m/s", "twin m/s",
             "twin dist m", "dist / nominal", "twin slip m"], rows, [])


def table_heading(r):
    rows = []
    for v in TRAJ_SPEEDS:
        mis = [r[("miscal_heading", s, v)]["heading_deg"] for s in MISCAL_SEEDS]
        rows.append([v, THESIS_HEADING[v], r[("heading", v)]["heading_deg"],
                     r[("heading", v)]["distance_m"], _mean(mis), _sd(mis), min(mis), max(mis)])
    cal = [x[2] for x in rows]
    rows.append(["mean", _mean(THESIS_HEADING.values()), _mean(cal), "", _mean(x[4] for x in rows),
                 "", "", ""])
    rows.append(["mean |.|", "", _mean(abs(c) for c in cal), "",
                 _mean(abs(r[("miscal_heading", s, v)]["heading_deg"])
                       for s in MISCAL_SEEDS for v in TRAJ_SPEEDS), "", "", ""])
    return ("Table 4.8: heading change over 14 cycles of step 2.8 cm (1.57 m nominal)",
            ["traj cm/s", "thesis deg (left)", "twin deg", "twin dist m",
             "miscal mean deg", "miscal sd", "miscal min", "miscal max"], rows,
            ["Heading + = left (CCW). The thesis lists magnitudes, all to the left. 'miscal': "
             "true servo zeros off by up to +-%d units (seeds %d-%d); each seed is one robot."
             % (MISCAL_UNITS, MISCAL_SEEDS[0], MISCAL_SEEDS[-1])])


def table_miscal_seeds(r):
    rows = []
    for s in MISCAL_SEEDS:
        h = [r[("miscal_heading", s, v)]["heading_deg"] for v in TRAJ_SPEEDS]
        pe = [abs(r[("miscal_pose", s, ax, a)][ax + "_deg"] - a)
              for ax, t in THESIS_POSE.items() for a in (min(t), max(t))]
        rows.append([s, _mean(h), _sd(h), _mean(pe)])
    return ("Miscalibrated robots (servo zeros +-%d units): heading over the 1.5 m walk" % MISCAL_UNITS,
            ["seed", "mean heading deg", "sd over speeds", "pose err deg (at +-max)"], rows,
            ["Calibrated twin for comparison: see table 4.8's 'twin deg' column."])


def table_pose(r, axis):
    rows = []
    for a, thesis in THESIS_POSE[axis].items():
        got = r[("pose", axis, a)][axis + "_deg"]
        rows.append([a, thesis, abs(thesis - a), got, abs(got - a)])
    rows.append(["mean", "", _mean(x[2] for x in rows), "", _mean(x[4] for x in rows)])
    return ("Table 4.%d: %s" % ({"yaw": 9, "pitch": 10, "roll": 11}[axis], axis),
            ["input deg", "thesis deg", "thesis err", "twin deg", "twin err"], rows,
            ["thesis mean error %.2f deg" % THESIS_POSE_MEAN[axis]])


def all_tables(r):
    tables = [table_leg(r), table_distance(r), table_speed(r), table_step(r), table_heading(r),
              table_miscal_seeds(r)] + [table_pose(r, ax) for ax in THESIS_POSE]
    if ("rates",) in r:  # results of a bench from before issues 7 and 8 have no such runs
        tables += [table_calibration(r), table_gaits(r), table_gait_sweep(r)]
    return tables


def _cell(v):
    if isinstance(v, float):
        return "%.3f" % v if abs(v) < 10 else "%.1f" % v
    return str(v)


def markdown(table):
    title, header, rows, notes = table
    out = ["## " + title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return "\n".join(out + [""] + notes + [""])


# ---- plots ------------------------------------------------------------------------------------

def plots(r, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    v = TRAJ_SPEEDS
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(v, [THESIS_SPEED[x] for x in v], "o-", label="thesis (hardware)")
    ax.plot(v, [r[("speed", x)]["speed_mps"] for x in v], "s-", label="twin")
    ax.plot(v, [table_speed(r)[2][i][3] for i in range(len(v))], "--", label="no-slip (tick counts)")
    _finish(fig, ax, "trajectory speed (cm/s)", "robot speed (m/s)", "Table 4.6", out, "speed.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(STEPS, [THESIS_STEP[s] for s in STEPS], "o-", label="thesis")
    ax.plot(STEPS, [r[("step", s)]["speed_mps"] for s in STEPS], "s-", label="twin")
    _finish(fig, ax, "step (cm)", "robot speed (m/s)", "Table 4.7, 40 cm/s", out, "step.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    n = list(THESIS_DIST)
    ax.plot(n, [10 * c for c in n], "k:", label="target")
    ax.plot(n, [THESIS_DIST[c] for c in n], "o-", label="thesis")
    ax.plot(n, [100 * r[("distance", c)]["distance_m"] for c in n], "s-", label="twin")
    _finish(fig, ax, "cycles", "distance (cm)", "Tables 4.2-4.5", out, "distance.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(v, [THESIS_HEADING[x] for x in v], "o-", label="thesis (left)")
    ax.plot(v, [r[("heading", x)]["heading_deg"] for x in v], "s-", label="twin, calibrated")
    for s in MISCAL_SEEDS:
        ax.plot(v, [r[("miscal_heading", s, x)]["heading_deg"] for x in v], "-", lw=0.7,
                alpha=0.6, label="twin, zeros +-%d, seed %d" % (MISCAL_UNITS, s))
    ax.axhline(0, color="k", lw=0.5)
    _finish(fig, ax, "trajectory speed (cm/s)", "heading change (deg, + left)",
            "Table 4.8: heading over 1.5 m", out, "heading.png", legend=6)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, axis in zip(axes, THESIS_POSE):
        a = list(THESIS_POSE[axis])
        ax.plot(a, [THESIS_POSE[axis][x] - x for x in a], "o-", label="thesis")
        ax.plot(a, [r[("pose", axis, x)][axis + "_deg"] - x for x in a], "s-", label="twin")
        ax.set_title(axis)
        ax.set_xlabel("input (deg)")
        ax.axhline(0, color="k", lw=0.5)
        ax.legend()
    axes[0].set_ylabel("actual - input (deg)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "pose.png"), dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    rows = r[("leg", 0)]["rows"]
    x = [row["set_cm"] for row in rows]
    ax.plot(x, x, "k:", label="set point")
    ax.plot(x, [THESIS_LEG[k] for k in x], "o-", label="thesis")
    ax.plot(x, [row["actual_cm"] for row in rows], "s-", label="twin (body frame)")
    ax.plot(x, [row["world_cm"] for row in rows], "^-", label="twin (over the floor)")
    _finish(fig, ax, "set point (cm)", "actual (cm)", "Table 4.1: one leg", out, "leg.png")


def _finish(fig, ax, xlabel, ylabel, title, out, name, legend=None):
    import matplotlib.pyplot as plt
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=legend)
    fig.tight_layout()
    fig.savefig(os.path.join(out, name), dpi=100)
    plt.close(fig)


# ---- the report ---------------------------------------------------------------------------------

def run_stats(r):
    runs = [m for k, m in r.items() if "sim_s" in m]
    sim, wall = sum(m["sim_s"] for m in runs), sum(m["wall_s"] for m in runs)
    return {"runs": len(runs), "sim_seconds": sim, "run_wall_seconds": wall,
            "realtime_factor": sim / wall if wall else 0.0,
            "falls": sum(1 for m in r.values() if m.get("fell")),
            "faults": sorted({f for m in runs for f in m["faults"]})}


def tick_groups(step=2.8):
    """Trajectory speeds that share one gait timing at 25 Hz: [(ticks per cycle, [speeds])]."""
    groups = []
    for v in TRAJ_SPEEDS:
        full, down = phase_ticks(step, v)
        n = 2 * (full + down)
        if groups and groups[-1][0] == n:
            groups[-1][1].append(v)
        else:
            groups.append((n, [v]))
    return groups


def findings(r):
    """The headline numbers, one line each."""
    dist = table_distance(r)[2]
    head = table_heading(r)[2]
    leg = table_leg(r)[2][-1]
    poses = {ax: table_pose(r, ax)[2][-1][4] for ax in THESIS_POSE}
    slip = [r[("distance", n)]["slip_m"] / r[("distance", n)]["distance_m"] for n in THESIS_DIST]
    lines = [
        "- One leg (4.1): mean error %.1f %% with the foot on the floor, %.1f %% on a stand, "
        "%.1f %% miscalibrated (thesis 11 %%)." % (leg[4], leg[7], leg[9]),
        "- Distance (4.2-4.5): " + ", ".join("%d cycles %.1f cm" % (d[0], d[4]) for d in dist)
        + " (thesis 36.2, 57.4, 77.5, 98.3 cm). Summed foot slip is %.0f-%.0f %% of the distance "
        "walked (mostly swing feet scuffing while the body rocks onto them); the distance "
        "actually lost is %.1f-%.1f %%." % (100 * min(slip), 100 * max(slip),
                                            min(100 * (1 - d[4] / d[1]) for d in dist),
                                            max(100 * (1 - d[4] / d[1]) for d in dist)),
        "- Speed (4.6): %.2f m/s at 30 cm/s to %.2f m/s at 64 cm/s (thesis 0.21 to 0.32). At 25 Hz "
        "the speed is set by whole ticks per segment: " % (r[("speed", 30)]["speed_mps"],
                                                          r[("speed", 64)]["speed_mps"])
        + "; ".join("%s cm/s -> %d ticks/cycle" % (
            ("%d" % g[1][0]) if len(g[1]) == 1 else "%d-%d" % (g[1][0], g[1][-1]), g[0])
            for g in tick_groups()) + "; speeds in one group share the cycle time, so from %d "
        "cm/s up the robot gets no faster (saturation)."
        % tick_groups()[-1][1][0],
        "- Heading over 1.5 m (4.8): calibrated twin mean %+.1f deg (mean |.| %.1f), "
        "miscalibrated (zeros +-%d units, %d seeds) mean |.| %.1f deg; thesis %.1f deg left."
        % (head[-2][2], head[-1][2], MISCAL_UNITS, len(MISCAL_SEEDS), head[-1][4], 11.1),
        "- Body poses (4.9-4.11): mean error yaw %.2f, pitch %.2f, roll %.2f deg "
        "(thesis 0.46, 0.78, 0.63)." % (poses["yaw"], poses["pitch"], poses["roll"]),
        "- The 2 m and 1.5 m walks are run in full (18 and 14 cycles of 2.8 cm), not shortened.",
    ]
    if ("rates",) in r:
        lines += findings_issues(r)
    return lines


def findings_issues(r):
    """The headline lines of issues 7 and 8."""
    c = calib_summary(r)
    ds = list(c["seeds"].values())
    g = gaits_json(r)
    d, t = g["dualpod"], g["trot"]
    fast = [t] + [t[k] for k in sorted(t) if k.startswith("rate_") and k[5:].isdigit()]
    return [
        "- Calibration from the phone (issue 7): heading over 1.5 m, mean |.| over %d seeds, "
        "%.1f deg before `capture`, %.1f deg after; exact robot %+.1f deg (sd %.1f over start "
        "times); after within %.1f deg of it for %d/%d seeds; capture said 'ok captured' with the "
        "true zeros in %d/%d seeds and the walk's servo goals then equal the exact robot's in %d/%d." % (
            len(ds), _mean(abs(x["before_deg"]) for x in ds), _mean(abs(x["after_deg"]) for x in ds),
            c["ref_mean_deg"], c["ref_sd_deg"], CAL_TARGET_DEG, sum(x["holds"] for x in ds), len(ds),
            sum(x["captured_ok"] and x["captured_true"] for x in ds), len(ds),
            sum(x["goals_as_ref"] for x in ds), len(ds)),
        "- Trot vs dualpod (issue 8): top speed dualpod %.3f m/s, " % d["top_speed_mps"]
        + ", ".join("trot at %d Hz %.3f m/s (%.2fx)" % (x["rate_hz"], x["top_speed_mps"],
                                                        x["top_speed_mps"] / d["top_speed_mps"])
                    for x in fast)
        + "; 10 cycles dualpod %.1f cm, trot %.1f cm; foot slip trot / dualpod %.2f; falls %d / %d."
        % (d["distance_10_cycles_cm"], t["distance_10_cycles_cm"],
           t["foot_slip_m"] / d["foot_slip_m"], d["falls"], sum(x["falls"] for x in fast))
        + " " + "; ".join("`rate %s`: %s" % (hz, t["rates"][hz])
                          for hz in sorted(t["rates"], key=int)) + "."]


def write_report(r, out, wall, processes):
    os.makedirs(out, exist_ok=True)
    tables = all_tables(r)
    stats = run_stats(r)
    plots(r, out)
    head = ["# Chapter IV on the digital twin", "",
            "Every experiment is a command script run through `Simulation(..., physics=\"mujoco\")`"
            " (firmware/main.py unmodified; table 4.1 drives firmware/ik.py directly). The twin "
            "is not tuned to the thesis: these are the numbers it measures. Each script begins "
            "with `@wait 1`: the firmware reports `! standing` about 0.4 s before the twin is "
            "fully up (a limp leg folds further than 2 s at moving speed 60 can bring back), so "
            "measurements start at the command's reply instead.", "",
            "%d runs, %.0f s simulated, %.0f s of run time (%.1fx real time per process); "
            "bench wall time %.0f s on %d processes; falls: %d; faults: %s." % (
                stats["runs"], stats["sim_seconds"], stats["run_wall_seconds"],
                stats["realtime_factor"], wall, processes, stats["falls"],
                ", ".join(stats["faults"]) or "none"), "", "## Findings", ""] + findings(r) + [""]
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(head) + "\n" + "\n".join(markdown(t) for t in tables))
    extra = {"calibration": calib_summary(r), "gaits": gaits_json(r)} if ("rates",) in r else {}
    raw = {"stats": stats, "wall_seconds": wall,
           "tables": [{"title": t[0], "header": t[1], "rows": t[2], "notes": t[3]} for t in tables],
           "runs": {"/".join(str(p) for p in k): v for k, v in r.items()}, **extra}
    with open(os.path.join(out, "bench.json"), "w") as f:
        json.dump(raw, f, indent=1)
    return os.path.join(out, "report.md")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.bench", description=__doc__)
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--report-only", action="store_true",
                    help="rewrite the report from the last run's results.pickle")
    args = ap.parse_args(argv)
    saved = os.path.join(args.out, "results.pickle")
    if args.report_only:
        with open(saved, "rb") as f:
            results, wall = pickle.load(f)
    else:
        t0 = time.time()
        results = run_all(args.processes)
        wall = time.time() - t0
        os.makedirs(args.out, exist_ok=True)
        with open(saved, "wb") as f:
            pickle.dump((results, wall), f)
    path = write_report(results, args.out, wall, args.processes)
    print("bench: %d experiments in %.0f s wall (%d processes) -> %s" % (
        len(results), wall, args.processes, path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
