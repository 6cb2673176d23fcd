"""`make bench`: the thesis's chapter IV measurements repeated on the MuJoCo twin, beside its numbers."""
import argparse
import os
import pickle
import sys
import time

from tools.bench.experiments import run_all
from tools.bench.report import write_report
from tools.fwload import ROOT

OUT = os.path.join(ROOT, "out", "bench")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.bench", description=__doc__)
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--report-only", action="store_true",
                    help="rewrite the report from the last run's results.pickle")
    args = ap.parse_args(argv)
    saved = os.path.join(args.out, "results.pickle")
    if args.report_only:
        with open(saved, "rb") as f:
            results, wall = pickle.load(f)
    else:
        t0 = time.time()
        results = run_all(args.processes)
        wall = time.time() - t0
        os.makedirs(args.out, exist_ok=True)
        with open(saved, "wb") as f:
            pickle.dump((results, wall), f)
    path = write_report(results, args.out, wall, args.processes)
    print("bench: %d experiments in %.0f s wall (%d processes) -> %s" % (
        len(results), wall, args.processes, path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
