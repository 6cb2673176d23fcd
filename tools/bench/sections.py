"""The issue 7 (calibration from the phone) and issue 8 (trot vs dualpod) sections' tables."""
import math

from tools.bench.experiments import (CAL_SEEDS, CAL_TARGET_DEG, CAL_UNITS, CAL_WAITS, CAL_WALK,
                                     FAST_LABELS, GAIT_DISTANCE, GAIT_SPEEDS, GAIT_STEPS,
                                     GAIT_WAITS, gait_configs, mean, sd)
from tools.bench.plan import plan_distance_cm, rate_note, trot_floor


def calib_summary(r, seeds=CAL_SEEDS, waits=CAL_WAITS):
    """Per seed: heading before / after the phone calibration vs the exact robot (deg)."""
    ref = [r[("cal_ref", w)]["heading_deg"] for w in waits]
    out = {"ref_mean_deg": mean(ref), "ref_sd_deg": sd(ref), "ref_runs_deg": ref,
           "target_deg": CAL_TARGET_DEG, "seeds": {}}
    for s in seeds:
        before = [r[("cal_before", s, w)]["heading_deg"] for w in waits]
        runs = [r[("cal_after", s, w)] for w in waits]
        after = [m["heading_deg"] for m in runs]
        diff = abs(mean(after) - mean(ref))
        se = math.sqrt((sd(after) ** 2 + sd(ref) ** 2) / len(waits))
        out["seeds"][s] = {
            "before_deg": mean(before), "before_sd": sd(before),
            "after_deg": mean(after), "after_sd": sd(after), "after_vs_ref_deg": diff,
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
    rows.append(["mean |.|", mean(abs(d["before_deg"]) for d in ds), "",
                 mean(abs(d["after_deg"]) for d in ds), "", mean(d["after_vs_ref_deg"] for d in ds),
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
        "below half its height or tilted over 45 deg): %d of %d runs (the limp body lying on the "
        "floor during `teach` until capture is not a fall)." % (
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
                mean(r[("cal_ref", w)]["slip_m"] for w in waits), len(waits),
                mean(d["se_deg"] for d in ds), mean(abs(d["before_deg"]) for d in ds))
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
            "heading_mean_deg": mean(m["heading_deg"] for m in head),
            "heading_abs_mean_deg": mean(abs(m["heading_deg"]) for m in head),
            "heading_sd_deg": sd(m["heading_deg"] for m in head),
            "roll_rms_deg": mean(m["roll_rms_deg"] for m in head),
            "pitch_rms_deg": mean(m["pitch_rms_deg"] for m in head),
            "walk_roll_rms_deg": mean(m["walk_roll_rms_deg"] for m in head),
            "walk_pitch_rms_deg": mean(m["walk_pitch_rms_deg"] for m in head),
            "foot_slip_m": dist["foot_slip_m"],
            "joint_lag_rms_deg": dist["joint_lag_rms_deg"], "feet_down_mean": dist["feet_down_mean"],
            "slip_per_m": mean(m["foot_slip_m"] / max(m["distance_m"], 1e-6) for m in head),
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
