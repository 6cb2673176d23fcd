"""The bench's PNG plots, twin beside thesis: one leg, distance, speed, step, heading, poses (tables 4.1-4.11)."""
import os

from tools.bench.experiments import MISCAL_SEEDS, MISCAL_UNITS
from tools.bench.tables import table_speed
from tools.bench.thesis import (STEPS, THESIS_DIST, THESIS_HEADING, THESIS_LEG, THESIS_POSE,
                                THESIS_SPEED, THESIS_STEP, TRAJ_SPEEDS)


def plots(r, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    v = TRAJ_SPEEDS
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(v, [THESIS_SPEED[x] for x in v], "o-", label="thesis (hardware)")
    ax.plot(v, [r[("speed", x)]["speed_mps"] for x in v], "s-", label="twin")
    ax.plot(v, [table_speed(r)[2][i][3] for i in range(len(v))], "--", label="no-slip (tick counts)")
    _finish(fig, ax, "trajectory speed (cm/s)", "robot speed (m/s)",
            "Robot speed vs trajectory speed, step 2.8 cm (thesis table 4.6)", out, "speed.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(STEPS, [THESIS_STEP[s] for s in STEPS], "o-", label="thesis")
    ax.plot(STEPS, [r[("step", s)]["speed_mps"] for s in STEPS], "s-", label="twin")
    _finish(fig, ax, "step (cm)", "robot speed (m/s)",
            "Robot speed vs step length at 40 cm/s (thesis table 4.7)", out, "step.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    n = list(THESIS_DIST)
    ax.plot(n, [10 * c for c in n], "k:", label="target")
    ax.plot(n, [THESIS_DIST[c] for c in n], "o-", label="thesis")
    ax.plot(n, [100 * r[("distance", c)]["distance_m"] for c in n], "s-", label="twin")
    _finish(fig, ax, "cycles", "distance (cm)",
            "Distance walked vs cycles, step 2.5 cm (thesis tables 4.2-4.5)", out, "distance.png")
    fig, ax = plt.subplots(figsize=(10, 4.6))
    ax.plot(v, [THESIS_HEADING[x] for x in v], "o-", label="thesis (left)")
    ax.plot(v, [r[("heading", x)]["heading_deg"] for x in v], "s-", label="twin, calibrated")
    for s in MISCAL_SEEDS:
        ax.plot(v, [r[("miscal_heading", s, x)]["heading_deg"] for x in v], "-", lw=0.7,
                alpha=0.6, label="twin, zeros +-%d, seed %d" % (MISCAL_UNITS, s))
    ax.axhline(0, color="k", lw=0.5)
    _finish(fig, ax, "trajectory speed (cm/s)", "heading change (deg, + left)",
            "Heading change over a 1.5 m walk vs speed (thesis table 4.8)", out, "heading.png",
            outside=True)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, axis in zip(axes, THESIS_POSE):
        a = list(THESIS_POSE[axis])
        ax.plot(a, [THESIS_POSE[axis][x] - x for x in a], "o-", label="thesis")
        ax.plot(a, [r[("pose", axis, x)][axis + "_deg"] - x for x in a], "s-", label="twin")
        ax.set_title("%s error vs commanded %s" % (axis, axis))
        ax.set_xlabel("commanded %s (deg)" % axis)
        ax.axhline(0, color="k", lw=0.5)
        ax.legend()
    axes[0].set_ylabel("measured - commanded (deg)")
    fig.suptitle("Body pose accuracy (thesis tables 4.9-4.11)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "pose.png"), dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    rows = r[("leg", 0)]["rows"]
    x = [row["set_cm"] for row in rows]
    ax.plot(x, x, "k:", label="set point")
    ax.plot(x, [THESIS_LEG[k] for k in x], "o-", label="thesis")
    ax.plot(x, [row["actual_cm"] for row in rows], "s-", label="twin (body frame)")
    ax.plot(x, [row["world_cm"] for row in rows], "^-",
            label="twin: the foot's travel over the floor")
    ax.annotate("the planted foot moves about 1 cm over the floor:\nit drags, the body is "
                "pushed back instead", (x[-1], rows[-1]["world_cm"]), xytext=(0, 16),
                textcoords="offset points", ha="right", fontsize=8, color="tab:green")
    _finish(fig, ax, "set point (cm)", "foot travel (cm)",
            "One leg: foot travel vs set point (thesis table 4.1)", out, "leg.png")


def _finish(fig, ax, xlabel, ylabel, title, out, name, outside=False):
    """Labels, grid, legend (outside=True: beside the plot, clear of the data); written to out/name."""
    import matplotlib.pyplot as plt
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if outside:
        ax.legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    else:
        ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, name), dpi=100)
    plt.close(fig)
