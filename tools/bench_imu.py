"""Heading bench (issue 14): table 4.8 with the heading hold on and off, gyro turns, the F key at
full speed (dualpod 25 Hz; the trot at 50 and 100 Hz), the 1.5 m walk's distance from 10 start
times, and FIFO vs sampled gyro on the rocking dualpod; the twin's MPU-6050 with its errors.

    nice .venv/bin/python -m tools.bench_imu [--quick] [--sections heading,turn,fkey,trot,distance,alias]

Writes out/bench/imu.md (and imu.pickle); prints the tables."""
import argparse
import multiprocessing
import os
import pickle
import sys
import time

from tools.bench.imu_plan import START_TIMES, jobs  # noqa: F401 - START_TIMES: public as before
from tools.bench.imu_runs import run
from tools.bench.imu_tables import table_distance, tables  # noqa: F401 - public as before
from tools.bench.tables import markdown
from tools.fwload import ROOT

OUT = os.path.join(ROOT, "out", "bench")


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
