"""Heading bench (issue 14): which runs it makes (sections, robots, speeds, turns) and its targets."""
from tools.bench.experiments import MISCAL_SEEDS, MISCAL_UNITS, SETTLE, walk_script
from tools.bench.thesis import TRAJ_SPEEDS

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
