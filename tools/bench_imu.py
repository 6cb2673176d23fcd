"""Heading bench (issue 14): table 4.8 with the heading hold on and off, gyro turns, the F key at
full speed (dualpod 25 Hz; the trot at 50 and 100 Hz), the 1.5 m walk's distance from 10 start
times, and FIFO vs sampled gyro on the rocking dualpod; the twin's MPU-6050 with its errors.

    nice .venv/bin/python -m tools.bench_imu [--quick] [--sections heading,turn,fkey,trot,distance,alias]

Writes out/bench/imu.md (and imu.pickle); prints the tables."""
import argparse
import contextlib
import io
import math
import multiprocessing
import os
import pickle
import sys
import time

from tools.bench.experiments import (MISCAL_SEEDS, MISCAL_UNITS, SETTLE, mean as _mean, measure,
                                     sample_at as _sample_at, walk_script)
from tools.bench.tables import markdown
from tools.bench.thesis import THESIS_HEADING, TRAJ_SPEEDS
from tools.fwload import ROOT

OUT = os.path.join(ROOT, "out", "bench")

TURNS = (15, 45, 90, 180, -15, -45, -90, -180)
WALK = (2.8, 40, 14)          # the 1.5 m walk: 14 cycles of 2.8 cm at 40 cm/s
FKEY_SECONDS = 8
TROT_RATES = ((50, 57600), (100, 1000000))  # (Hz, servo baud): the trot's fast cycles (0.2 s)
START_TIMES = 10              # the 1.5 m walk's distance: each robot from this many start times
TARGET_END_DEG = 1.5          # issue 14: every 1.5 m walk ends within this of its start heading
TARGET_MEAN_DEG = 1.0         # ... and the mean |heading| at each speed is at most this
TARGET_TURN_DEG = 3.0
ALIAS_SEEDS = (1, 2, 3, 4)
ALIAS_CONFIGS = (("fifo", 3, 200), ("fifo", 4, 200), ("fifo", 2, 500),
                 ("sampled", 6, 1000), ("sampled", 5, 1000), ("sampled", 4, 1000),
                 ("sampled", 3, 1000))


def run(job):
    """Worker: (key, script, zero_error, seed, imu) -> (key, measurements)."""
    from tools.sim.runner import Simulation, parse_script
    key, script, zero_error, seed, imu = job
    board = {"SERVO_BAUD": dict(TROT_RATES)[key[3]]} if key[0] == "trot" else None
    sim = Simulation(parse_script(script), physics="mujoco", zero_error=zero_error, seed=seed,
                     imu=imu, board=board)
    if key[0] == "alias":
        return key, _alias(sim)
    with contextlib.redirect_stdout(io.StringIO()):
        m = sim.run()
    if key[0] in ("heading", "distance"):
        out = measure(sim)
    else:  # from the reply to `turn` or `heading` (the keys get none) to the end
        first = "ok turn" if key[0] == "turn" else "ok heading"
        replied = [t for t, r in zip(sim.reply_times, sim.replies) if r.startswith(first)]
        if not replied:  # refused: a worker must not raise StopIteration into the pool
            return key, {"error": "no '%s' reply: %s" % (first, sim.replies)}
        out = _from(sim, replied[0])
        if key[0] == "trot":
            out.update(_swing(sim, replied[0]))
    out.update(fell=m["fell"], notices=m["notices"],
               errors=[r for r in sim.replies if r.startswith("err")])
    return key, out


def _from(sim, t0):
    a, end = _sample_at(sim.samples, t0), sim.samples[-1]
    dx = (end["pos_cm"][0] - a["pos_cm"][0]) / 100
    dy = (end["pos_cm"][1] - a["pos_cm"][1]) / 100
    return {"distance_m": math.hypot(dx, dy),
            "heading_deg": math.degrees(end["rpy"][2] - a["rpy"][2])}


def _swing(sim, t0):
    """RMS and largest |heading| from the start, and the speed, over the drive's last
    FKEY_SECONDS - 1 s (the first second speeds up)."""
    y0 = _sample_at(sim.samples, t0)["rpy"][2]
    s = [_sample_at(sim.samples, t0 + 1 + 0.1 * i) for i in range(10 * (FKEY_SECONDS - 1) + 1)]
    ys = [math.degrees(x["rpy"][2] - y0) for x in s]
    d = math.hypot(s[-1]["pos_cm"][0] - s[0]["pos_cm"][0], s[-1]["pos_cm"][1] - s[0]["pos_cm"][1])
    return {"rms_deg": math.sqrt(_mean(y * y for y in ys)), "max_deg": max(abs(y) for y in ys),
            "speed_mps": d / 100 / (FKEY_SECONDS - 1)}


def _alias(sim):
    """Record the twin's true body rates while the dualpod walks 1.5 m, then integrate them
    through the chip model read both ways (FIFO at the sample rate, or one DLPF sample per tick)."""
    from tools.sim.mpu6050 import MPU6050Model
    rec = []
    step = sim.twin_step

    def twin_step(now_ms=None):
        step(now_ms)
        g, a = sim.twin.imu()
        rec.append((list(g), list(a), sim.twin.body_pose()[5]))

    sim.twin_step = twin_step
    with contextlib.redirect_stdout(io.StringIO()):
        sim.run()
    t_walk = next(t for t, r in zip(sim.reply_times, sim.replies) if r.startswith("ok walk"))
    i0 = max(0, int(t_walk * 1000) - 300)  # 0.3 s before the walk: standing still
    true = math.degrees(rec[-1][2] - rec[i0][2])
    out = {"true_deg": true,
           "body_z_deg": math.degrees(sum(r[0][2] for r in rec[i0:]) * 0.001) - true}
    for mode, dlpf, rate in ALIAS_CONFIGS:
        chip = MPU6050Model(sim.seed, errors=False)
        chip.write(0x6B, b"\x01")
        chip.write(0x19, bytes([1000 // rate - 1]))
        chip.write(0x1A, bytes([dlpf]))
        if mode == "fifo":
            chip.write(0x23, b"\x10")
            chip.write(0x6A, b"\x44")
        est = 0.0
        for k, (g, a, _) in enumerate(rec):
            chip.update(g, a)
            if k % 40 != 39:
                continue
            if mode == "fifo":
                d = chip.read(0x74, len(chip.fifo) & ~1)
                if k >= i0:
                    est += sum(_s16(d, j) for j in range(0, len(d), 2)) / 131 / rate
            elif k >= i0:
                est += _s16(chip.read(0x47, 2), 0) / 131 * 0.04
        out[(mode, dlpf, rate)] = est - true
    return out


def _s16(b, i):
    v = (b[i] << 8) | b[i + 1]
    return v - 65536 if v & 0x8000 else v


def jobs(sections, quick):
    """Every run, in the order the targets need them: the 1.5 m walk at 40 cm/s (hold on and open
    loop) and turn 90 / -45 first, then a first half of every other section, then the rest (a
    stopped bench goes on with --resume)."""
    speeds = (30, 40, 52, 64) if quick else TRAJ_SPEEDS
    seeds = MISCAL_SEEDS
    first, half, rest = [], [], []
    if "heading" in sections:
        for seed in (0,) + tuple(seeds):
            err = MISCAL_UNITS if seed else 0
            for v in speeds:
                job = (("heading", "on", seed, v), walk_script(WALK[0], v, WALK[2]), err, seed,
                       "mpu6050")
                (first if v == WALK[1] else rest).append(job)
            # Open loop = `make bench`'s own runs (same script, no IMU: the same servo bytes);
            # here only the 1.5 m walk at 40 cm/s, for the distances and a check against it.
            first.append((("heading", "off", seed, WALK[1]), walk_script(*WALK[:2], WALK[2]),
                          err, seed, "none"))
    if "turn" in sections:
        for seed in seeds:
            for deg in ((90, -45) if quick else TURNS):
                job = (("turn", seed, deg), SETTLE + "turn %g\n@wait done\n@wait 0.5\n" % deg,
                       MISCAL_UNITS, seed, "mpu6050")
                (first if deg in (90, -45) else half if seed <= 4 else rest).append(job)
    keys = "@key q\n" + "@key F\n" * (FKEY_SECONDS * 20) + "@key S\n@wait 2\n"
    if "fkey" in sections:
        for hold in ("on", "off"):
            for seed in seeds:
                mode = "hold" if hold == "on" else "free"
                (half if seed <= 4 else rest).append(
                    (("fkey", hold, seed), SETTLE + "heading %s\n" % mode + keys, MISCAL_UNITS,
                     seed, "mpu6050"))
    if "trot" in sections:
        for hz, _ in TROT_RATES:
            for hold in ("on", "off"):
                for seed in seeds:
                    script = SETTLE + "gait trot\nrate %d\nheading %s\n" % (
                        hz, "hold" if hold == "on" else "free") + keys
                    (half if seed <= 4 else rest).append(
                        (("trot", hold, seed, hz), script, MISCAL_UNITS, seed, "mpu6050"))
    if "distance" in sections:
        # Distance in the twin depends on when the walk starts (its chaos): many start times,
        # held and open loop from the same ones (a paired comparison).
        for k in range(2 if quick else START_TIMES):
            for seed in (0,) + tuple(seeds):
                for hold, imu in (("on", "mpu6050"), ("off", "none")):
                    script = "@wait %.3f\n" % (1 + k * 0.113) + walk_script(*WALK)[len(SETTLE):]
                    rest.append((("distance", hold, seed, k), script, MISCAL_UNITS if seed else 0,
                                 seed, imu))
    if "alias" in sections:
        for seed in ALIAS_SEEDS:
            (half if seed <= 2 else rest).append(
                (("alias", seed), walk_script(*WALK[:2], WALK[2]), MISCAL_UNITS, seed, "none"))
    return first + [j for j in half if j[0][0] == "alias"] + [j for j in half if j[0][0] != "alias"] + rest


# ---- tables ---------------------------------------------------------------------------------

def _keys(r, kind):
    return [k for k in r if k[0] == kind]


def table_heading(r):
    speeds = sorted({k[3] for k in _keys(r, "heading") if k[1] == "on"})
    rows = []
    for v in speeds:
        cal = r.get(("heading", "on", 0, v))
        mis = [r[k] for k in sorted(_keys(r, "heading")) if k[1] == "on" and k[3] == v and k[2]]
        if cal is None or not mis:
            continue
        rows.append([v, THESIS_HEADING.get(v, ""), cal["heading_deg"], cal["distance_m"], len(mis),
                     _mean(abs(m["heading_deg"]) for m in mis),
                     max(abs(m["heading_deg"]) for m in mis), _mean(m["distance_m"] for m in mis)])
    worst = max(max(abs(x[2]), x[6]) for x in rows)
    worst_mean = max(x[5] for x in rows)
    rows.append(["mean", _mean(x[1] for x in rows), _mean(abs(x[2]) for x in rows),
                 _mean(x[3] for x in rows), "", _mean(x[5] for x in rows), worst,
                 _mean(x[7] for x in rows)])
    return ("Table 4.8 with the heading hold on: heading over the 1.5 m walk",
            ["traj cm/s", "thesis deg", "calibrated deg", "calibrated dist m", "seeds",
             "zeros +-4: mean |deg|", "max |deg|", "mean dist m"], rows,
            ["Twin with its MPU-6050 (errors drawn from each seed), 14 cycles of 2.8 cm (1.57 m "
             "nominal), `make bench`'s script; true heading from the physics, from the `walk` reply "
             "to 1 s after `! walk done`. 'zeros +-4': servo zeros off by up to 4 units (seeds "
             "1-8, one robot and one chip each); 'calibrated' is seed 0's chip on exact zeros; "
             "the mean row averages |deg|.",
             "Worst |heading| %.2f deg (target %.1f: %s); mean |heading| per speed at most %.2f deg "
             "(target %.1f: %s). Open loop: `make bench` table 4.8 (docs/bench/report.md)." % (
                 worst, TARGET_END_DEG, "met" if worst <= TARGET_END_DEG else "NOT met",
                 worst_mean, TARGET_MEAN_DEG, "met" if worst_mean <= TARGET_MEAN_DEG else "NOT met")])


def table_open_loop(r):
    seeds = sorted(k[2] for k in _keys(r, "heading") if k[1] == "off")
    v = WALK[1]
    rows = []
    for s in seeds:
        on, off = r.get(("heading", "on", s, v)), r[("heading", "off", s, v)]
        if on is None:
            continue
        rows.append([s or "calibrated", off["heading_deg"], on["heading_deg"], off["distance_m"],
                     on["distance_m"]])
    rows.append(["mean |.|", _mean(abs(x[1]) for x in rows), _mean(abs(x[2]) for x in rows),
                 _mean(x[3] for x in rows), _mean(x[4] for x in rows)])
    return ("Hold on vs open loop, the 1.5 m walk at %d cm/s" % v,
            ["robot", "open loop deg", "hold deg", "open loop dist m", "hold dist m"], rows,
            ["Open loop runs without the IMU (the servo bytes of today's firmware)."])


def table_turn(r):
    degs = sorted({k[2] for k in _keys(r, "turn")}, key=lambda d: (abs(d), d))
    seeds = sorted({k[1] for k in _keys(r, "turn")})
    rows = []
    for d in degs:
        got = [r[("turn", s, d)]["heading_deg"] for s in seeds if ("turn", s, d) in r]
        err = [g - d for g in got]
        rows.append([d, len(got), _mean(got), _mean(abs(e) for e in err),
                     max(abs(e) for e in err), sum(abs(e) <= TARGET_TURN_DEG for e in err)])
    return ("Gyro turns in place (`turn DEG`), servo zeros +-4, %d seeds" % len(seeds),
            ["turn deg", "seeds", "mean true deg", "mean |error|", "max |error|",
             "within %g deg" % TARGET_TURN_DEG], rows,
            ["True heading change from the `turn` reply to 0.5 s after `! turn done`. The gyro's "
             "sensitivity error (up to +-3 %) is not measurable at rest: it scales every turn."])


def table_fkey(r):
    seeds = sorted({k[2] for k in _keys(r, "fkey")})
    rows = []
    for h in ("on", "off"):
        hd = [r[("fkey", h, s)]["heading_deg"] for s in seeds if ("fkey", h, s) in r]
        d = [r[("fkey", h, s)]["distance_m"] for s in seeds if ("fkey", h, s) in r]
        if not hd:
            continue
        rows.append([h, _mean(hd), _mean(abs(x) for x in hd), max(abs(x) for x in hd), _mean(d)])
    return ("Drive key F at full speed (q) for %d s, servo zeros +-4, %d seeds" % (FKEY_SECONDS, len(seeds)),
            ["hold", "mean deg", "mean |deg|", "max |deg|", "mean distance m"], rows, [])


def table_trot(r):
    seeds = sorted({k[2] for k in _keys(r, "trot")})
    rows = []
    for hz, bps in TROT_RATES:
        for h in ("on", "off"):
            got = [r[("trot", h, s, hz)] for s in seeds if ("trot", h, s, hz) in r]
            if got:
                rows.append([hz, bps, h, _mean(g["rms_deg"] for g in got),
                             max(g["max_deg"] for g in got), max(abs(g["heading_deg"]) for g in got),
                             _mean(g["speed_mps"] for g in got)])
    return ("The trot at full key speed (F, q) for %d s, servo zeros +-4, %d seeds" % (FKEY_SECONDS, len(seeds)),
            ["Hz", "servo baud", "hold", "mean RMS heading deg", "max |heading| deg",
             "max |end heading| deg", "mean speed m/s"], rows,
            ["Heading from the drive's start, sampled every 0.1 s from 1 s in to the end of the "
             "drive (RMS, max; speed over the same span), and after the stop (end). A trot cycle "
             "takes 0.2 s here: the hold corrects as much per second as on cycles of 0.32 s "
             "(steer.SHORT_CYCLE_MS)."])


def table_distance(r):
    held = [k for k in sorted(_keys(r, "distance"))
            if k[1] == "on" and ("distance", "off") + k[2:] in r]  # with their open-loop pair
    if not held:
        return None
    pairs = [(r[k], r[("distance", "off") + k[2:]]) for k in held]
    diff = [a["distance_m"] - b["distance_m"] for a, b in pairs]
    times = len({k[3] for k in held})
    n = len(diff)
    m = _mean(diff)
    se = math.sqrt(sum((x - m) ** 2 for x in diff) / (n - 1) / n) if n > 1 else 0.0
    rows = []
    for h, i in (("on", 0), ("off", 1)):
        rows.append([h, n, _mean(p[i]["distance_m"] for p in pairs),
                     min(p[i]["distance_m"] for p in pairs), max(p[i]["distance_m"] for p in pairs),
                     _mean(abs(p[i]["heading_deg"]) for p in pairs),
                     max(abs(p[i]["heading_deg"]) for p in pairs)])
    return ("The 1.5 m walk at %d cm/s from %d start times, 9 robots: distance, hold on vs open loop"
            % (WALK[1], times),
            ["hold", "runs", "mean dist m", "min m", "max m", "mean |heading| deg", "max |heading| deg"],
            rows,
            ["Start times 1.000 s after boot and then every 0.113 s; the calibrated robot and seeds "
             "1-8 (servo zeros +-4). Held minus open loop, paired by robot and start time: %+.4f m (%+.2f %%), "
             "standard error %.4f m; held at least as far in %d of %d." % (
                 m, 100 * m / _mean(p[1]["distance_m"] for p in pairs),
                 se, sum(x >= 0 for x in diff), n)])


def table_alias(r):
    seeds = sorted(k[1] for k in _keys(r, "alias"))
    rows = [["body gyro Z integrated at 1 kHz (no chip)",
             _mean(abs(r[("alias", s)]["body_z_deg"]) for s in seeds),
             max(abs(r[("alias", s)]["body_z_deg"]) for s in seeds)]]
    for c in ALIAS_CONFIGS:
        e = [abs(r[("alias", s)][c]) for s in seeds]
        label = ("FIFO, every sample at %d Hz, DLPF_CFG %d" % (c[2], c[1]) if c[0] == "fifo" else
                 "one GYRO_ZOUT sample per 25 Hz tick, DLPF_CFG %d" % c[1])
        rows.append([label, _mean(e), max(e)])
    return ("Gyro read-out while the dualpod rocks (1.5 m at 40 cm/s, %d seeds)" % len(seeds),
            ["read-out", "mean |yaw error| deg", "max |yaw error| deg"], rows,
            ["The chip model without offset/gain errors (noise and quantisation kept) fed with the "
             "twin's true body rates; error = integrated yaw - true yaw over the walk. The first "
             "row is what ignoring the tilt costs (body Z is not the world vertical)."])


def tables(r):
    out = []
    for kind, fn in (("heading", table_heading), ("turn", table_turn), ("fkey", table_fkey),
                     ("trot", table_trot), ("distance", table_distance),
                     ("alias", table_alias)):
        t = fn(r) if _keys(r, kind) else None
        if t is not None:
            out.append(t)
    if any(k[1] == "off" for k in _keys(r, "heading")):
        out.insert(1, table_open_loop(r))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.bench_imu", description=__doc__)
    ap.add_argument("--sections", default="heading,turn,fkey,trot,distance,alias")
    ap.add_argument("--quick", action="store_true", help="fewer speeds and turns, hold on only")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--resume", action="store_true", help="keep the runs in imu.pickle, do the rest")
    ap.add_argument("--report-only", action="store_true", help="tables from imu.pickle only")
    args = ap.parse_args(argv)
    saved = os.path.join(args.out, "imu.pickle")
    os.makedirs(args.out, exist_ok=True)
    results, wall = {}, 0.0
    if args.report_only or args.resume:
        with open(saved, "rb") as f:
            results, wall = pickle.load(f)
    todo = [] if args.report_only else [j for j in jobs(args.sections.split(","), args.quick)
                                        if j[0] not in results]
    t0 = time.time()
    if todo:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(args.processes) as pool:
            for n, (key, out) in enumerate(pool.imap_unordered(run, todo, chunksize=1), 1):
                if "error" in out:
                    print("%s: %s" % (key, out["error"]), file=sys.stderr, flush=True)
                    continue
                results[key] = out
                with open(saved, "wb") as f:  # kept after every run: --resume goes on from here
                    pickle.dump((results, wall + time.time() - t0), f)
                print("%d/%d %s %s" % (n, len(todo), key, " ".join(
                    "%s=%.2f" % (k, out[k]) for k in ("heading_deg", "distance_m") if k in out)),
                    file=sys.stderr, flush=True)
    wall += time.time() - t0
    text = "\n".join(markdown(t) for t in tables(results))
    text += "\n%d runs in %.0f s wall (%d processes)\n" % (len(results), wall, args.processes)
    with open(os.path.join(args.out, "imu.md"), "w") as f:
        f.write("# Heading bench (issue 14)\n\n" + text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
