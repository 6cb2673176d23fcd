"""Chapter IV's tables 4.1-4.11 from the results, and markdown: (title, header, rows, notes)."""
import math

from tools.bench.experiments import MISCAL_SEEDS, MISCAL_UNITS, mean, sd
from tools.bench.plan import phase_ticks
from tools.bench.sections import table_calibration, table_gait_sweep, table_gaits
from tools.bench.thesis import (STEPS, THESIS_DIST, THESIS_HEADING, THESIS_LEG, THESIS_POSE,
                                THESIS_POSE_MEAN, THESIS_SPEED, THESIS_STEP, TRAJ_SPEEDS)


def table_leg(r):
    cal, stand = r[("leg", 0)]["rows"], r[("leg_stand", 0)]["rows"]
    mis = [r[("miscal_leg", s)]["rows"] for s in MISCAL_SEEDS]
    rows = []
    for k, row in enumerate(cal):
        dx = row["set_cm"]
        m_act = mean(m[k]["actual_cm"] for m in mis)
        rows.append([dx, THESIS_LEG[dx], 100 * (dx - THESIS_LEG[dx]) / dx, row["actual_cm"],
                     100 * abs(row["actual_cm"] - dx) / dx, row["world_cm"],
                     stand[k]["actual_cm"], 100 * abs(stand[k]["actual_cm"] - dx) / dx, m_act,
                     mean(100 * abs(m[k]["actual_cm"] - dx) / dx for m in mis)])
    rows.append(["mean", "", 11.0, "", mean(x[4] for x in rows), "", "", mean(x[7] for x in rows),
                 "", mean(x[9] for x in rows)])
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
                     r[("heading", v)]["distance_m"], mean(mis), sd(mis), min(mis), max(mis)])
    cal = [x[2] for x in rows]
    rows.append(["mean", mean(THESIS_HEADING.values()), mean(cal), "", mean(x[4] for x in rows),
                 "", "", ""])
    rows.append(["mean |.|", "", mean(abs(c) for c in cal), "",
                 mean(abs(r[("miscal_heading", s, v)]["heading_deg"])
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
        rows.append([s, mean(h), sd(h), mean(pe)])
    return ("Miscalibrated robots (servo zeros +-%d units): heading over the 1.5 m walk" % MISCAL_UNITS,
            ["seed", "mean heading deg", "sd over speeds", "pose err deg (at +-max)"], rows,
            ["Calibrated twin for comparison: see table 4.8's 'twin deg' column."])


def table_pose(r, axis):
    rows = []
    for a, thesis in THESIS_POSE[axis].items():
        got = r[("pose", axis, a)][axis + "_deg"]
        rows.append([a, thesis, abs(thesis - a), got, abs(got - a)])
    rows.append(["mean", "", mean(x[2] for x in rows), "", mean(x[4] for x in rows)])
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
