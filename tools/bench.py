"""`make bench`: the thesis's chapter IV measurements repeated on the MuJoCo twin, beside its numbers."""
import argparse
import contextlib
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


def measure(sim):
    """Body motion from the moment the command was answered to the end of the run."""
    t0 = next(t for t, r in zip(sim.reply_times, sim.replies) if r.startswith("ok walk")
              or r.startswith("ok pose"))
    done = [t for t, n in sim.notices if "walk done" in n or "pose reached" in n]
    t1 = done[0] if done else sim.samples[-1]["t"]
    a, b, end = _sample_at(sim.samples, t0), _sample_at(sim.samples, t1), sim.samples[-1]
    dx = (end["pos_cm"][0] - a["pos_cm"][0]) / 100
    dy = (end["pos_cm"][1] - a["pos_cm"][1]) / 100
    walked = math.hypot(b["pos_cm"][0] - a["pos_cm"][0], b["pos_cm"][1] - a["pos_cm"][1]) / 100
    return {"distance_m": math.hypot(dx, dy), "dx_m": dx, "dy_m": dy,
            "seconds": t1 - t0, "speed_mps": walked / (t1 - t0) if t1 > t0 else 0.0,
            "heading_deg": math.degrees(end["rpy"][2] - a["rpy"][2]),
            "roll_deg": math.degrees(end["rpy"][0]), "pitch_deg": math.degrees(end["rpy"][1]),
            "yaw_deg": math.degrees(end["rpy"][2] - a["rpy"][2]),
            "slip_m": end["slip_m"] - a["slip_m"]}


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
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(processes) as pool:
        leg_async = pool.map_async(one_leg, legs)
        results = dict(pool.map(run_script, walks, chunksize=1))
        results.update(dict(leg_async.get()))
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
    return [table_leg(r), table_distance(r), table_speed(r), table_step(r), table_heading(r),
            table_miscal_seeds(r)] + [table_pose(r, ax) for ax in THESIS_POSE]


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
    return lines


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
    raw = {"stats": stats, "wall_seconds": wall,
           "tables": [{"title": t[0], "header": t[1], "rows": t[2], "notes": t[3]} for t in tables],
           "runs": {"/".join(str(p) for p in k): v for k, v in r.items()}}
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
