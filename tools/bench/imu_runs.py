"""Heading bench (issue 14): one run in the twin (a pool worker) and what it measures."""
import contextlib
import io
import math

from tools.bench.experiments import mean as _mean, measure, sample_at as _sample_at
from tools.bench.imu_plan import ALIAS_CONFIGS, FKEY_SECONDS, TROT_RATES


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
