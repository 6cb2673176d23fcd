"""`make bench-tick`: heap bytes and VM time per control tick, measured in the MicroPython VM."""
import json
import os
import sys

from tools import fwload, mpvm
from tools.bench_ram import BUDGET_TICK as TARGET  # heap bytes per tick (issue 12)
from tools.fwload import ROOT

fwload.add_to_path()  # tools/scenario.py imports the firmware by bare name, as on the board
from tools import scenario  # noqa: E402
OUT = os.path.join(ROOT, "out", "bench", "tick.json")
RATES = (25, 50, 100)


def measure(name, hz):
    src = open(os.path.join(ROOT, "tools", "scenario.py")).read()
    code = ("import sys, json\nsys.path.append('/scn')\nimport scenario\n"
            "print(json.dumps(scenario.bench_tick(%r, %d)))" % (name, hz))
    out = mpvm.run_or_raise(code, files={"/scn/scenario.py": src}, timeout=300)
    return json.loads(out.strip().splitlines()[-1])


def main():
    results = {}
    for hz in RATES:
        for name in scenario.BENCH:
            results.setdefault(hz, {})[name] = measure(name, hz)
    report = {"vm": "MicroPython %s (WebAssembly, Node %s)" % ("1.27.0", os.popen("node --version").read().strip()),
              "target_heap_bytes_per_tick": TARGET,
              "scenarios": {n: {"heap_bytes_per_tick": r["heap_bytes_per_tick"],
                                "vm_us_per_tick": round(r["vm_us_per_tick"], 1)}
                            for n, r in results[25].items()},
              "rates": {str(hz): {n: {"heap_bytes_per_tick": r["heap_bytes_per_tick"],
                                      "vm_us_per_tick": round(r["vm_us_per_tick"], 1), "mode": r["mode"]}
                                  for n, r in res.items()} for hz, res in results.items()}}
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(report, f, indent=2)
    print("%-10s %6s %18s %16s %s" % ("scenario", "rate", "heap bytes/tick", "VM us/tick", "mode"))
    worst = 0
    for hz, res in results.items():
        for n, r in res.items():
            worst = max(worst, r["heap_bytes_per_tick"])
            print("%-10s %4d Hz %18.1f %16.1f %s" % (n, hz, r["heap_bytes_per_tick"], r["vm_us_per_tick"], r["mode"]))
    print("worst %.1f heap bytes per tick (target %d); written to %s" % (worst, TARGET, os.path.relpath(OUT, ROOT)))
    return 0 if worst <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
