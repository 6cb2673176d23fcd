"""`make bench-ram`: the board's heap under firmware/main.py, unmodified, in the MicroPython VM.

Prints the heap kept after bring-up and at every point of the scenarios (walking, trotting, posing,
calibrating, health/scan) for the default deployment (.mpy files, as tools/flash.py copies them)
and, modelled, for the frozen build; the heap allocated per tick in each scenario (health read on)
at 25 and 100 Hz; and the headroom projected on the STM32F4 Discovery's 103,744-byte heap.

How: tools/ramboard.py stands in for `machine` and `time` (objects made before the baseline,
methods that allocate nothing), so every byte counted is the firmware's. The VM is 32-bit like
the board: object and bytecode sizes match it byte for byte. Its collector frees only between
top-level chunks, so a run is stopped at each point, collected from a fresh chunk, and measured.
Frozen (bytecode and its strings in flash) is modelled: the .mpy figure minus each imported
module's code that stays in the heap (what loading its .mpy allocates, less what loading its
module-level code alone allocates: that code is garbage once imported)."""
import ast
import glob
import json
import os
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

from tools import flash, fwload, mpvm
from tools.fwload import ROOT

fwload.add_to_path()  # robot_config by bare name, for the servo centres

FIRMWARE = os.path.join(ROOT, "firmware")
BOARD_PY = os.path.join(ROOT, "boards", "STM32F4DISC", "board.py")
MPY_CROSS = os.path.join(ROOT, ".venv", "bin", "mpy-cross")
OUT = os.path.join(ROOT, "out", "bench", "ram.json")
HEAP = 103744            # bytes the collector can use on the STM32F4 Discovery
BUDGET_BRINGUP = 56 * 1024
BUDGET_ANY = 60 * 1024
BUDGET_FROZEN = 30 * 1024
BUDGET_TICK = 600        # heap bytes allocated per tick, every scenario, 25 and 100 Hz
# main.py collects right after a tick when less than this is free
GC_RESERVE = int(re.search(r"^GC_RESERVE = (\d+)", open(os.path.join(FIRMWARE, "main.py")).read(), re.M).group(1))
RAMBOARD = ("ramboard.py", "ramboard_devices.py", "rx28_model.py")  # the VM's board model
BOOT_MS = 3000           # torque on + the 2.5 s stand-up, then the scenario starts

# Kept-heap points: (name, commands [(t_ms, line)], stop_ms). Times from boot.
_CALM = [(BOOT_MS - 50, "timeout 0")]  # no deadman: the script sends nothing while walking
POINTS = (
    ("bring-up", [], BOOT_MS),
    ("walking", _CALM + [(BOOT_MS, "walk 2.5 0 0 3 30")], BOOT_MS + 2700),
    ("trotting", _CALM + [(BOOT_MS, "gait trot"), (BOOT_MS + 50, "walk 2.5 0 4 3 30")], BOOT_MS + 2900),
    ("posing", [(BOOT_MS, "pose 1 -1 0.5 12 5 -4 10")], BOOT_MS + 1100),
    ("teach", [(BOOT_MS, "teach")], BOOT_MS + 200),
    ("capture", [(BOOT_MS, "teach"), (BOOT_MS + 200, "capture")], BOOT_MS + 400),
    ("save", [(BOOT_MS, "teach"), (BOOT_MS + 200, "capture"), (BOOT_MS + 400, "save")], BOOT_MS + 600),
    ("health", [(BOOT_MS, "health")], BOOT_MS + 200),
    ("scan", [(BOOT_MS, "scan")], BOOT_MS + 200),
)
# Per-tick garbage: one session through every scenario, a segment each: (name, [(t_ms, line)], end_ms).
SEGMENTS = (
    ("standing", [(3000, "timeout 0")], 5000),
    ("walking", [(5000, "walk 2.5 0 0 3 30"), (9000, "stop")], 10500),
    ("trotting", [(10500, "gait trot"), (10550, "walk 2.5 0 4 3 30"), (14500, "stop")], 16000),
    ("posing", [(16000, "gait dualpod"), (16050, "pose 1 -1 0.5 12 5 -4 10"),
                (18000, "pose -1 1 -0.5 -12 -5 4 10"), (20500, "stand")], 22500),
    ("calibrating", [(22500, "teach"), (23000, "capture"), (23200, "save")], 26500),
    ("health/scan", [(26500, "health"), (27000, "scan"), (27500, "status")], 28500),
)
RATES = ((25, {}), (100, {"TICK_HZ": 100, "SERVO_BAUD": 1000000}))


def board_source(overrides):
    src = open(BOARD_PY).read()
    for name, value in overrides.items():
        src, n = re.subn(r"(?m)^%s = [^#\n]*" % name, "%s = %r  " % (name, value), src)
        if not n:
            raise ValueError("board.py has no %s" % name)
    return src


def board_values():
    ns = {}
    exec(open(BOARD_PY).read(), ns)
    return ns


def modules():
    """Firmware modules but main, in an order where each one's firmware imports come first."""
    names = sorted(os.path.basename(p)[:-3] for p in glob.glob(os.path.join(FIRMWARE, "*.py")))
    names = [n for n in names if n != "main"] + ["board"]
    deps = {}
    for n in names:
        path = BOARD_PY if n == "board" else os.path.join(FIRMWARE, n + ".py")
        tree = ast.parse(open(path).read())
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module:
                found.add(node.module)
        deps[n] = sorted(found & set(names) - {n})
    order, seen = [], set()

    def visit(n, stack=()):
        if n in seen or n in stack:
            return
        for d in deps[n]:
            visit(d, stack + (n,))
        seen.add(n)
        order.append(n)
    for n in names:
        visit(n)
    return order


def _top_level_only(src):
    """src with each top-level def and class replaced by `name = None`: its module-level code."""
    tree = ast.parse(src)
    tree.body = [ast.parse("%s = None" % n.name).body[0]
                 if isinstance(n, (ast.FunctionDef, ast.ClassDef)) else n for n in tree.body]
    return ast.unparse(tree)


def compile_mpy(names, board_src, probe=None):
    """{vm path: .mpy bytes} as tools/flash.py builds them (mpy-cross MPY_FLAGS -s NAME; bytecode only).

    probe "all": each module starts with `raise SystemExit`, so importing it loads its code and
    runs nothing; probe "top": the same with only the module-level code (no def, no class)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in names:
            src = board_src if n == "board" else open(os.path.join(FIRMWARE, n + ".py")).read()
            if probe == "top":
                src = _top_level_only(src)
            if probe:
                src = "raise SystemExit\n" + src
            path = os.path.join(tmp, n + ".py")
            with open(path, "w") as f:
                f.write(src)
            subprocess.run([MPY_CROSS, *flash.MPY_FLAGS, "-s", n + ".py", "-o", path[:-3] + ".mpy", path],
                           check=True)
            with open(path[:-3] + ".mpy", "rb") as f:
                out["/fw/%s.mpy" % n] = f.read()
    return out


def _script(commands, stop_ms, segments=None):
    """The (t_ms, kind, data) tuple ramboard plays: 0 send, 1 segment, 2 stop."""
    ev = [(t, 0, (line + "\r\n").encode()) for t, line in commands]
    for k, t in enumerate(segments or ()):
        ev.append((t, 1, k))
    ev.append((stop_ms, 2, 0))
    return tuple(sorted(ev, key=lambda e: (e[0], -e[1])))


def _setup_chunk(scripts):
    b = board_values()
    pins = sorted(v for k, v in b.items() if isinstance(v, str) and re.match(r"P[A-K]\d+$", v))
    from robot_config import DEFAULT_CENTRES
    centres = [DEFAULT_CENTRES.get(i, 512) for i in range(13)]
    return ("import gc, ramboard\n"
            "ramboard.setup(%r, %d, %d, %r)\n"
            "ramboard.load(%r)\n"
            "print('check', ramboard.check())\n"
            "gc.collect()\n" % (pins, b["BT_UART"], b["SERVO_UART"], centres, tuple(scripts)))


def _run(chunks, files, binfiles, timeout=600):
    files = dict(files)
    for name in RAMBOARD:
        files["/rb/" + name] = open(os.path.join(ROOT, "tools", name)).read()
    with tempfile.TemporaryDirectory() as empty:  # no firmware sources, no stubs: only what is deployed
        res = mpvm.run(chunks, files=files, binfiles=binfiles, timeout=timeout,
                       extra_dirs={"/rb": empty, "/fw": empty, "/stubs": empty})
    if not res.ok:
        raise RuntimeError("MicroPython VM: %s\n%s" % (res.error, res.stdout[-2000:]))
    if "check 0" not in res.stdout:
        raise RuntimeError("ramboard allocates on its own: " + res.stdout[:200])
    return res.stdout


def _last_json(text):
    return json.loads([ln for ln in text.splitlines() if ln.startswith("{")][-1])


def _deployment(kind, names):
    """kind 'mpy' or 'py' -> (files, binfiles) for /fw: main.py as source, the rest as deployed."""
    files = {"/fw/main.py": open(os.path.join(FIRMWARE, "main.py")).read()}
    if kind == "py":
        for n in names:
            files["/fw/%s.py" % n] = board_source({}) if n == "board" else open(os.path.join(FIRMWARE, n + ".py")).read()
        return files, {}
    return files, compile_mpy(names, board_source({}))


def kept_points(kind, points):
    """Heap kept after each point's stop, and which modules were loaded then."""
    names = modules()
    files, binfiles = _deployment(kind, names)
    scripts = [_script(cmds, stop) for _, cmds, stop in points]
    chunks = [_setup_chunk(scripts), "ramboard.base()"]
    for k in range(len(points)):
        chunks += ["ramboard.select(%d)\nramboard.go('/fw/main.py')\ngc.collect()" % k,
                   "ramboard.measure(%d)\nramboard.loaded(%r, %d)" % (2 * k, names, 2 * k + 1),
                   "ramboard.release()\ngc.collect()"]
    chunks.append("import json\nprint(json.dumps({'r': list(ramboard.R)}))")
    r = _last_json(_run(chunks, files, binfiles))["r"]
    return [(r[2 * k], [names[i] for i in range(len(names)) if r[2 * k + 1] >> i & 1]) for k in range(len(points))]


def _load(names, probe):
    """Heap each module's probe allocates when it is loaded (nothing of it runs)."""
    chunks = [_setup_chunk([]), "ramboard.base()"]
    chunks += ["ramboard.imported(%r, %d)" % (n, i) for i, n in enumerate(names)]
    chunks.append("import json\nprint(json.dumps({'r': list(ramboard.R)}))")
    return _last_json(_run(chunks, {}, compile_mpy(names, board_source({}), probe)))["r"]


def code_heap():
    """{module: heap bytes its .mpy code keeps after import}, {module: heap its import keeps}.

    The code kept is what loading the module's .mpy allocates less what loading its module-level
    code alone does (that code, the loader's buffers and the module object are garbage or data
    after the import); what the import keeps besides is data, which a frozen build keeps too."""
    names = modules()
    load = [a - b for a, b in zip(_load(names, "all"), _load(names, "top"))]
    real = compile_mpy(names, board_source({}))
    chunks = [_setup_chunk([]), "ramboard.base()\nramboard.delta(63)"]
    for i, n in enumerate(names):
        chunks += ["ramboard.imported(%r, %d)\ngc.collect()" % (n, i), "ramboard.delta(%d)" % (32 + i)]
    chunks.append("import json\nprint(json.dumps({'r': list(ramboard.R)}))")
    r = _last_json(_run(chunks, {}, real))["r"]
    return {n: load[i] for i, n in enumerate(names)}, {n: r[32 + i] for i, n in enumerate(names)}


def garbage(hz, overrides):
    """Per segment: ticks, heap bytes per tick (mean, worst), everything allocated per second."""
    names = modules()
    files = {"/fw/main.py": open(os.path.join(FIRMWARE, "main.py")).read()}
    binfiles = compile_mpy(names, board_source(overrides))
    commands = [c for _, cmds, _ in SEGMENTS for c in cmds]
    starts = [cmds[0][0] for _, cmds, _ in SEGMENTS]
    script = _script(commands, SEGMENTS[-1][2], starts)
    chunks = [_setup_chunk([script]), "ramboard.base()",
              "ramboard.select(0)\nramboard.go('/fw/main.py')",
              "import json\nprint(json.dumps({'t': list(ramboard.SEG_TICKS), 'b': list(ramboard.SEG_BYTES),"
              " 'm': list(ramboard.SEG_MAX), 'a': list(ramboard.SEG_ALL), 'e': list(ramboard.SEG_ERRS)}))"]
    r = _last_json(_run(chunks, files, binfiles))
    out = {}
    for k, (name, _, end) in enumerate(SEGMENTS):
        secs = (end - starts[k]) / 1000
        ticks = r["t"][k]
        out[name] = {"ticks": ticks, "per_tick": r["b"][k] / ticks if ticks else 0.0,
                     "worst_tick": r["m"][k], "per_second": r["a"][k] / secs, "errors": r["e"][k]}
    return out


def main():
    with ThreadPoolExecutor(max_workers=2) as pool:
        f_mpy = pool.submit(kept_points, "mpy", POINTS)
        f_py = pool.submit(kept_points, "py", POINTS[:1]) if "--py" in sys.argv else None
        f_code = pool.submit(code_heap)
        f_g = {hz: pool.submit(garbage, hz, ov) for hz, ov in RATES}
        mpy, (code, imported) = f_mpy.result(), f_code.result()
    gar = {hz: f.result() for hz, f in f_g.items()}
    py = f_py.result() if f_py else None
    rows = []
    for (name, _, stop), (kept, mods) in zip(POINTS, mpy):
        frozen = kept - sum(code[m] for m in mods)
        rows.append({"point": name, "t_s": stop / 1000, "mpy": kept, "frozen": frozen, "modules": len(mods)})
    report = {"heap": HEAP, "points": rows, "py_bringup": py[0][0] if py else None, "code_heap": code,
              "import_kept": imported, "garbage": {str(hz): g for hz, g in gar.items()}}
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(report, f, indent=2)
    kb = lambda b: "%.1f KB" % (b / 1024)  # noqa: E731
    print("heap kept (bytes reachable after a collection), on the board's %d-byte heap:" % HEAP)
    print("%-10s %6s %11s %15s" % ("point", "t (s)", ".mpy", "frozen (model)"))
    for r in rows:
        print("%-10s %6.1f %11s %15s" % (r["point"], r["t_s"], kb(r["mpy"]), kb(r["frozen"])))
    boot, worst = rows[0]["mpy"], max(r["mpy"] for r in rows)
    worst_frozen = max(r["frozen"] for r in rows)
    if py:
        print(".py (source copied, compiled on the board) after bring-up: %s" % kb(py[0][0]))
    print("\nheap allocated per tick, health read on (mean / worst tick), and all allocation per second:")
    print("%-12s %24s %24s" % ("scenario", "25 Hz", "100 Hz (1 Mbps bus)"))
    worst_tick = 0
    for name, _, _ in SEGMENTS:
        cells = []
        for hz, _ in RATES:
            g = gar[hz][name]
            worst_tick = max(worst_tick, g["per_tick"])
            cells.append("%5.0f / %5d B, %5.1f KB/s" % (g["per_tick"], g["worst_tick"], g["per_second"] / 1024))
            if g["errors"]:
                cells[-1] += " (%d err)" % g["errors"]
        print("%-12s %24s %24s" % (name, cells[0], cells[1]))
    free = HEAP - worst
    tick_bps = max(gar[hz][n]["per_tick"] * hz for hz, _ in RATES for n, _, _ in SEGMENTS)
    worst_single = max(gar[hz][n]["worst_tick"] for hz, _ in RATES for n, _, _ in SEGMENTS)
    headroom = free - GC_RESERVE - worst_single
    every = (free - GC_RESERVE) / tick_bps if tick_bps else float("inf")
    print("budgets: after bring-up %s (<= %s) %s; any point %s (<= %s) %s; frozen %s (<= %s) %s;"
          " per tick %.0f B (<= %d) %s" % (
              kb(boot), kb(BUDGET_BRINGUP), _ok(boot <= BUDGET_BRINGUP), kb(worst), kb(BUDGET_ANY),
              _ok(worst <= BUDGET_ANY), kb(worst_frozen), kb(BUDGET_FROZEN), _ok(worst_frozen <= BUDGET_FROZEN),
              worst_tick, BUDGET_TICK, _ok(worst_tick <= BUDGET_TICK)))
    print("headroom (.mpy): %d B free after a collection at the worst point; ticks allocate up to"
          " %.1f KB/s, so main.py collects at least every %.2f s (below %d B free, right after a tick);"
          " the worst single tick allocates %d B, so %d B stay spare: %s" % (
              free, tick_bps / 1024, every, GC_RESERVE, worst_single, headroom,
              "no collection inside a tick" if headroom > 0 else "the collector would run inside ticks"))
    print("commands (between ticks, in the main loop) allocate up to %.1f KB/s while calibrating" % (
        max(gar[hz]["calibrating"]["per_second"] for hz, _ in RATES) / 1024))
    print("written to %s" % os.path.relpath(OUT, ROOT))
    ok = (boot <= BUDGET_BRINGUP and worst <= BUDGET_ANY and worst_frozen <= BUDGET_FROZEN
          and worst_tick <= BUDGET_TICK and headroom > 0)
    return 0 if ok else 1


def _ok(b):
    return "ok" if b else "OVER"


if __name__ == "__main__":
    sys.exit(main())
