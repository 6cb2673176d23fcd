"""The runner's metrics: what a run did (distance, heading, cycles, replies, the twin's figures) and its summary line."""
import math


def run_metrics(sim):
    """The metrics dict of a finished Simulation."""
    s0, s1 = sim.samples[0], sim.samples[-1]
    # start = when the robot first stood (the end of the boot stand-up)
    stood = next((t for t, text in sim.notices if text == "! standing"), 0.0)
    start = next((s for s in sim.samples if s["t"] >= stood), s0)
    dx = (s1["pos_cm"][0] - start["pos_cm"][0]) / 100
    dy = (s1["pos_cm"][1] - start["pos_cm"][1]) / 100
    yaw0 = start["rpy"][2]
    lateral = -math.sin(yaw0) * dx + math.cos(yaw0) * dy
    ctl = sim.ctl
    m = {
        "physics": sim.physics,
        "sim_seconds": round(sim.now_us / 1e6, 6),
        "ticks": getattr(ctl, "ticks", 0),
        "overruns": getattr(ctl, "overruns", 0),
        "mode": sim.final_mode if sim.stopped else getattr(ctl, "mode", None),
        "bus_us": getattr(getattr(ctl, "out", None), "bus_us", None),
        "frames_sent": sim.bus.sync_writes,
        "frames_rejected": sim.bus.frames_rejected,
        "de_violations": sim.de_violations,
        "distance_m": math.hypot(dx, dy),
        "heading_deg": math.degrees(s1["rpy"][2] - yaw0),
        "lateral_m": lateral,
        "final_rpy_deg": [math.degrees(v) for v in (s1["rpy"][0], s1["rpy"][1], s1["rpy"][2] - yaw0)],
        "cycles": sim.cycles_cut + sum(int(t.split("done: ")[1].split()[0])
                                        for _, t in sim.notices if "walk done: " in t),
        "replies": list(sim.replies),
        "notices": [t for _, t in sim.notices],
        "commands": [[round(t, 3), c] for t, c in sim.commands],
        "warnings": list(sim.warnings),
        "servo_zero_error": sim.zero_error,
        "seed": sim.seed,
    }
    if sim.twin is not None:
        m.update(sim.twin.metrics())
        m["body_height_m"] = s1["pos_cm"][2] / 100
    return m



def summary(m):
    text = ("sim %.1f s: distance %.3f m, heading %+.2f deg, lateral %+.3f m, %d cycles, "
            "%d frames (%d rejected, %d direction-pin errors), %d ticks, %d overruns%s" % (
                m["sim_seconds"], m["distance_m"], m["heading_deg"], m["lateral_m"], m["cycles"],
                m["frames_sent"], m["frames_rejected"], m["de_violations"], m["ticks"], m["overruns"],
                (", fell" if m.get("fell") else ", no fall") if "fell" in m else ""))
    if "foot_slip_m" in m:
        text += ("\nphysics: %s, body height %.1f cm, foot slip %.3f m, roll/pitch rms %.2f/%.2f deg"
                 % ("FELL" if m["fell"] else "no fall (lay limp on its belly for a while)"
                    if m.get("lay_limp") else "no fall", m["body_height_m"] * 100, m["foot_slip_m"],
                    m["roll_rms_deg"], m["pitch_rms_deg"]))
    for w in m.get("warnings", ()):
        text += "\nwarning: " + w
    return text

