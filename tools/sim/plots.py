"""PNG plots of a simulated run: body path, heading, foot paths, joint angles against limits."""
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_run(sim, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    s = sim.samples
    t = [p["t"] for p in s]
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot([p["pos_cm"][0] / 100 for p in s], [p["pos_cm"][1] / 100 for p in s], label="body")
    for leg in range(4):
        ax.plot([p["feet_m"][leg][0] for p in s], [p["feet_m"][leg][1] for p in s], lw=0.6,
                label="foot %d" % leg)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m, left)")
    ax.set_title("Body and foot paths (top view)")
    ax.legend(fontsize=7)
    fig.savefig(os.path.join(out_dir, "paths.png"), dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(t, [math.degrees(p["rpy"][2]) for p in s], label="yaw")
    ax.plot(t, [math.degrees(p["rpy"][0]) for p in s], label="roll")
    ax.plot(t, [math.degrees(p["rpy"][1]) for p in s], label="pitch")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("deg")
    ax.set_title("Body orientation")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "heading.png"), dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(4, 3, figsize=(10, 8), sharex=True)
    cfg = sim.cfg
    for n in range(12):
        ax = axes[n // 3][n % 3]
        ax.plot(t, [p["units"][n] for p in s], lw=0.8)
        ax.axhline(cfg.limits_min[n], color="r", lw=0.6)
        ax.axhline(cfg.limits_max[n], color="r", lw=0.6)
        ax.set_title("servo %d" % cfg.servo_ids[n], fontsize=8)
    fig.suptitle("Goal positions (units) and their limits")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "joints.png"), dpi=100)
    plt.close(fig)
