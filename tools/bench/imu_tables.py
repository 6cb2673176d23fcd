"""Heading bench (issue 14): the tables made from its runs."""
import math

from tools.bench.experiments import mean as _mean
from tools.bench.imu_plan import (ALIAS_CONFIGS, FKEY_SECONDS, TARGET_END_DEG, TARGET_MEAN_DEG,
                                  TARGET_TURN_DEG, TROT_RATES, WALK)
from tools.bench.thesis import THESIS_HEADING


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
