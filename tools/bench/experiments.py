"""The bench's experiments: command scripts on the MuJoCo twin, the job lists, the worker pool."""
import contextlib
import hashlib
import io
import math
import multiprocessing

from tools import fwload
from tools.bench.thesis import STEPS, THESIS_DIST, THESIS_POSE, TRAJ_SPEEDS

SETTLE = "@wait 1\n"   # the twin is still rising when the firmware says "! standing"
LIFT = 3.0             # cm, the firmware's default step lift (the thesis gives none)
MISCAL_SEEDS = list(range(1, 9))
MISCAL_UNITS = 4

# Issue 7 (calibration from the phone) and issue 8 (trot vs dualpod).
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
# Runs on a board whose servos were set to 1 Mbps (board.SERVO_BAUD), where 100 Hz fits.
FAST_BUS = {"SERVO_BAUD": 1000000}
FAST_LABELS = ("dualpod_1mbps_100hz", "trot_1mbps_100hz")


def walk_script(x, speed, cycles, w=0.0):
    return SETTLE + "walk %g 0 %g %g %g %d\n@wait done\n" % (x, w, LIFT, speed, cycles)


def pose_script(axis, angle):
    ypr = {"yaw": (angle, 0, 0), "pitch": (0, angle, 0), "roll": (0, 0, angle)}[axis]
    return SETTLE + "pose 0 0 0 %g %g %g\n@wait done\n@wait 0.5\n" % ypr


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


def sample_at(samples, t):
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
    a, b, end = sample_at(sim.samples, t0), sample_at(sim.samples, t1), sim.samples[-1]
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


def one_leg(job):
    """Worker: leg 0's foot moved +dx cm from its default, the others planted (or the robot held
    up on a stand); the twin's foot travel in the body frame vs the set point."""
    import numpy as np
    from tools.sim.servos import ServoBus
    from tools.sim.twin import Twin, DEFAULT_GEOM
    key, zero_error, seed, stand = job
    cfg_mod, ik, traj_mod = fwload.load("robot_config", "ik", "trajectory")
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
    return math.degrees(rms(lag)), mean(x[3] for x in w)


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
               walk_roll_rms_deg=rms(math.degrees(s["rpy"][0]) for s in walk),
               walk_pitch_rms_deg=rms(math.degrees(s["rpy"][1]) for s in walk),
               joint_lag_rms_deg=lag, feet_down_mean=feet,
               goals_sha=hashlib.sha1(repr(goals).encode()).hexdigest()[:16],
               captured_ok=bool(captured) if "capture" in script else None,
               captured_true=read == true if "capture" in script else None,
               rate_reply=next((r for r in sim.replies if rate_reply(r)), None),
               errors=[r for r in sim.replies if r.startswith("err") and not rate_reply(r)],
               wall_s=sim.wall_seconds, sim_s=m["sim_seconds"],
               faults=[n for n in m["notices"] if n.startswith("! fault")])
    return key, out


def _fell_from(sim, t0, tilt=math.radians(45)):
    """Body below half its height at t0, or tilted over 45 deg, at any sample from t0 on."""
    z0 = sample_at(sim.samples, t0)["pos_cm"][2]
    return any(s["pos_cm"][2] < z0 / 2 or abs(s["rpy"][0]) > tilt or abs(s["rpy"][1]) > tilt
               for s in sim.samples if s["t"] >= t0)


def rate_reply(line):
    """True for the reply to a `rate` command ('ok rate ...' or 'err rate ...')."""
    return line.split(" ", 2)[1:2] == ["rate"]


def rms(xs):
    xs = list(xs)
    return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else 0.0


def mean(xs):
    xs = list(xs)
    return sum(xs) / len(xs) if xs else float("nan")


def sd(xs):
    xs = list(xs)
    m = mean(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / max(1, len(xs) - 1))


def probe_rates(rates=GAIT_RATES):
    """{hz: the firmware's reply to `rate HZ`} while standing idle (kinematic run, no physics)."""
    out = {}
    for hz in rates:
        sim, _ = simulate(SETTLE + "rate %d\n" % hz, 0, 0, "none")
        out[hz] = next(r for r in sim.replies if rate_reply(r))
    return out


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
