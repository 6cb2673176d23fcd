"""out/bench/report.md and bench.json: run statistics, findings, every table, the plots."""
import json
import os

from tools.bench.experiments import MISCAL_SEEDS, MISCAL_UNITS, CAL_TARGET_DEG, mean
from tools.bench.plan import phase_ticks
from tools.bench.plots import plots
from tools.bench.sections import calib_summary, gaits_json
from tools.bench.tables import (all_tables, markdown, table_distance, table_heading, table_leg,
                                table_pose)
from tools.bench.thesis import THESIS_DIST, THESIS_POSE, TRAJ_SPEEDS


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
            len(ds), mean(abs(x["before_deg"]) for x in ds), mean(abs(x["after_deg"]) for x in ds),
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
