"""Speed bench (issue 15): top speed, 10-cycle distance and the trot's servo lag per gait x rate x baud."""
import argparse
import contextlib
import io
import json
import math
import multiprocessing
import os

from tools.bench.experiments import sample_at

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "out", "bench")
GAITS = ("dualpod", "crawl", "trot")
CONFIGS = ((25, 57600), (50, 57600), (50, 1000000), (100, 1000000))  # (Hz, servo baud)
TOP_SECONDS = 8.0          # drive key F held this long at full key speed
DISTANCE = (2.5, 30, 10)   # walk step cm, speed cm/s, cycles: 10 cycles = 100 cm (dualpod, trot)
LIFT = 3.0
LAG_JOINTS = ("coxa", "femur", "tibia")


def _setup(gait, hz):
    return "@wait 1\ngait %s\n%s" % (gait, "rate %d\n" % hz if hz != 25 else "")


def top_script(gait, hz):
    return _setup(gait, hz) + "timeout 0\n@key q\n@key F\n@wait %g\n@key S\n@wait 2\n" % TOP_SECONDS


def distance_script(gait, hz):
    step, speed, cycles = DISTANCE
    return _setup(gait, hz) + "walk %g 0 0 %g %g %d\n@wait done\n" % (step, LIFT, speed, cycles)


def _run(script, bps, track=False):
    """One twin run with the servos and the board at bps -> (sim, metrics, joint record)."""
    from tools.sim.runner import Simulation, parse_script
    sim = Simulation(parse_script(script), physics="mujoco", board={"SERVO_BAUD": bps})
    rec = []
    if track:
        step = sim.twin_step

        def twin_step(now_ms=None):
            step(now_ms)
            rec.append((sim.now_us / 1e6, sim.twin.joint_angles(), list(sim.twin._goal)))

        sim.twin_step = twin_step
    with contextlib.redirect_stdout(io.StringIO()):
        m = sim.run()
    return sim, m, rec


def _rate_reply(sim):
    return next((r for r in sim.replies if r.startswith(("ok rate", "err rate"))), "ok rate 25 Hz")


def servo_lag(rec, t0, t1):
    """Per joint kind: (delay ms that best fits the twin's joint to its goal, RMS deg left, RMS
    deg of joint minus goal with no delay) over [t0, t1], all 4 legs pooled."""
    import numpy as np
    times = np.array([r[0] for r in rec])
    i0, i1 = np.searchsorted(times, t0), np.searchsorted(times, t1)
    act = np.array([r[1] for r in rec])
    goal = np.array([r[2] for r in rec])
    out = {}
    for j, name in enumerate(LAG_JOINTS):
        cols = [3 * leg + j for leg in range(4)]
        a = act[i0:i1, cols]
        fits = [(float(np.sqrt(np.mean((a - goal[i0 - d:i1 - d, cols]) ** 2))), d)
                for d in range(0, min(80, i0), 2)]
        best, d = min(fits)
        out[name] = {"delay_ms": d, "residual_deg": math.degrees(best),
                     "lag_rms_deg": math.degrees(fits[0][0])}
    return out


def one(job):
    """Worker: (kind, gait, Hz, baud) -> (job, measurements)."""
    kind, gait, hz, bps = job
    if kind == "top":
        sim, m, _ = _run(top_script(gait, hz), bps)
        times = [t for t, r in zip(sim.reply_times, sim.replies) if r.startswith("ok timeout")]
        t0 = (times[0] if times else 0.0) + 0.1
        a, b = sample_at(sim.samples, t0), sample_at(sim.samples, t0 + TOP_SECONDS)
        d = math.hypot(b["pos_cm"][0] - a["pos_cm"][0], b["pos_cm"][1] - a["pos_cm"][1]) / 100
        res = {"speed_mps": d / TOP_SECONDS, "heading_deg": math.degrees(b["rpy"][2] - a["rpy"][2])}
    else:
        sim, m, rec = _run(distance_script(gait, hz), bps, track=gait == "trot")
        t0 = next((t for t, r in zip(sim.reply_times, sim.replies) if r.startswith("ok walk")), 0.0)
        done = [t for t, n in sim.notices if "walk done" in n]
        t1 = done[0] if done else sim.samples[-1]["t"]
        a, end = sample_at(sim.samples, t0), sim.samples[-1]
        res = {"distance_cm": math.hypot(end["pos_cm"][0] - a["pos_cm"][0],
                                         end["pos_cm"][1] - a["pos_cm"][1]),
               "cycles": m["cycles"]}
        if rec:
            res["lag"] = servo_lag(rec, t0 + 1.0, t1 - 0.5)  # steady trotting, ramps left out
    res.update(fell=bool(m.get("fell")), rate_reply=_rate_reply(sim), overruns=m["overruns"],
               rejected=m["frames_rejected"], bus_us=m["bus_us"])
    return job, res


def plan_cm(gait, hz):
    from tools.bench.plan import plan_distance_cm
    return plan_distance_cm(gait, hz, *DISTANCE)


def jobs(gaits=GAITS, configs=CONFIGS):
    return [(kind, g, hz, bps) for g in gaits for hz, bps in configs for kind in ("top", "distance")]


def table(results, gaits=GAITS, configs=CONFIGS):
    """Markdown: one row per gait x rate x baud."""
    head = ("| gait | rate Hz | servo baud | `rate` reply | top speed m/s (8 s of F) | heading deg "
            "| 10 cycles cm | plan cm | err % | falls |")
    lines = [head, "|---" * 10 + "|"]
    for g in gaits:
        for hz, bps in configs:
            top, dist = results[("top", g, hz, bps)], results[("distance", g, hz, bps)]
            plan = plan_cm(g, hz)
            refused = top["rate_reply"].startswith("err")
            err = 100 * (dist["distance_cm"] - plan) / plan
            lines.append("| %s | %d | %d | %s | %s | %s | %s | %.1f | %s | %s |" % (
                g, hz, bps, "refused" if refused else "ok",
                "-" if refused else "%.3f" % top["speed_mps"],
                "-" if refused else "%+.1f" % top["heading_deg"],
                "-" if refused else "%.1f" % dist["distance_cm"], plan,
                "-" if refused else "%+.1f" % err,
                "yes" if (top["fell"] or dist["fell"]) and not refused else "no"))
    return "\n".join(lines)


def lag_table(results, configs=CONFIGS):
    lines = ["| rate Hz | servo baud | " + " | ".join(
        "%s delay ms / lag rms deg" % j for j in LAG_JOINTS) + " |", "|---" * 5 + "|"]
    for hz, bps in configs:
        lag = results[("distance", "trot", hz, bps)].get("lag")
        if not lag:
            continue
        lines.append("| %d | %d | %s |" % (hz, bps, " | ".join(
            "%d / %.2f" % (lag[j]["delay_ms"], lag[j]["lag_rms_deg"]) for j in LAG_JOINTS)))
    return "\n".join(lines)


def report(results, gaits=GAITS, configs=CONFIGS):
    refusals = sorted({results[("top", g, hz, bps)]["rate_reply"] for g in gaits
                       for hz, bps in configs if results[("top", g, hz, bps)]["rate_reply"].startswith("err")})
    text = ["# Speed bench (issue 15): gait x rate x servo baud, MuJoCo twin", "",
            "Top speed: `gait G`, `rate HZ`, `timeout 0`, key `q` (full key speed, 60 cm/s), then "
            "%g s of `F`; body travel / time. 10 cycles: `walk %g 0 0 %g %g %d`; plan = the "
            "planted feet's travel the firmware commands (no slip)." % ((TOP_SECONDS,) + DISTANCE[:1]
                                                                      + (LIFT,) + DISTANCE[1:]),
            "", table(results, gaits, configs), ""]
    if refusals:
        text += ["Refused: " + "; ".join("`%s`" % r for r in refusals), ""]
    text += ["Trot servo lag in the twin (10-cycle walk, steady part): the delay that best fits "
             "each joint to its goal, and the RMS of joint minus goal (all legs).", "",
             lag_table(results, configs), ""]
    return "\n".join(text)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.bench_speed", description=__doc__)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args(argv)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(args.processes) as pool:
        results = dict(pool.map(one, jobs(), chunksize=1))
    text = report(results)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "speed.md"), "w") as f:
        f.write(text)
    with open(os.path.join(args.out, "speed.json"), "w") as f:
        json.dump({" ".join(map(str, k)): v for k, v in results.items()}, f, indent=1)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
