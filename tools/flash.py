"""Deploy the robot firmware to a board running stock MicroPython: compile with mpy-cross, copy with mpremote.

    python -m tools.flash                      # first board mpremote finds, compile, copy what changed, reset
    python -m tools.flash --port /dev/ttyACM0 --dry-run

What lands at the board's filesystem root (/flash on the STM32F4 Discovery):
  * firmware/main.py (and boot.py, if there is one) as source: MicroPython only starts these as .py;
  * every other firmware/*.py and the pin map boards/<BOARD>/board.py, compiled to .mpy (or as .py with --no-compile).

"Copy only what changed": the board itself is the record. A short script (HASH_QUERY) runs on the board and
prints the SHA-256 of each .py/.mpy at its root; only files whose hash differs from the fresh local build are
copied. No local state can go stale (another laptop deployed, someone edited a file on the board: still right).
A board without hashlib gets every file copied: comparing sizes would miss same-size edits such as 0.5 -> 0.7.
The board also keeps /.deploy.json, just the names this tool installed, so --clean deletes only those once they
leave firmware/ (never boot.py or files you put there yourself). Installing foo.mpy always deletes a leftover
foo.py (and the other way round), because MicroPython imports foo.py in preference to foo.mpy.
Note: any mpremote contact, even a --dry-run query, interrupts the program running on the board (press RESET).
Every contact goes through `resume`: without it mpremote soft-resets the board on entering the raw REPL, which
deletes the timer that feeds the armed watchdog (it cannot be stopped), and the board resets 3.4-9.4 s later,
mid-copy. With `resume`, main.py's Ctrl-C handler relaxes the robot and keeps feeding it. --soft is not offered
any more for the same reason: the final restart is always a hard reset.
After the reset the tool waits for main.py to stand the robot up, reads its `status` (heap_free=, heap_low=)
from the REPL, warns with the fix when the heap is below budget, and resets the board again.
"""
import argparse
import hashlib
import json
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SOURCE_ONLY = {"main.py", "boot.py"}  # MicroPython runs these at start-up only as .py files
MANIFEST = ".deploy.json"
VERSION_QUERY = "import sys; print(getattr(sys.implementation, '_mpy', 0))"
HASH_QUERY = """\
import os, json
try:
    import hashlib, binascii
except ImportError:
    hashlib = None
def digest(name):
    if hashlib is None:
        return None
    h = hashlib.sha256()
    with open(name, 'rb') as f:
        while True:
            b = f.read(512)
            if not b:
                break
            h.update(b)
    return binascii.hexlify(h.digest()).decode()
r = {'files': {}, 'deployed': []}
for n in os.listdir():
    if (n[-3:] == '.py' or n[-4:] == '.mpy') and not os.stat(n)[0] & 0x4000:
        r['files'][n] = digest(n)
try:
    with open('.deploy.json') as f:
        r['deployed'] = json.load(f)
except Exception:
    pass
print(json.dumps(r))
"""
# .mpy version -> MicroPython releases that load it, and the mpy-cross release on PyPI that emits it.
RELEASES = {2: ("1.9-1.9.2", "1.9.2"), 3: ("1.9.3-1.10", "1.10"), 4: ("1.11", "1.11"), 5: ("1.12-1.18", "1.18")}
# After the reset: let main.py boot and stand up, then read the status it keeps for the REPL
# (`resume`: no soft reset, so main.py's globals are still there after mpremote's Ctrl-C).
STATUS_QUERY = "print(globals().get('last_status'))"
HEAP = 103744                      # bytes the STM32F4 Discovery's collector can use
HEAP_FREE_MIN = HEAP - 60 * 1024   # free after a collection: the 60 KB kept-heap budget
HEAP_LOW_MIN = 8 * 1024            # lowest free seen: room left for a second's garbage
HEAP_FIX = ("fix, one of:\n"
            "  - run the frozen build (README, Flashing: frozen build): bytecode in flash frees about 50 KB\n"
            "  - find what grew with `make bench-ram` (heap per scenario and per tick) and trim it\n"
            "  - make sure no leftover .py files or extra modules sit on the board (--clean)\n")
HINT = ("hint: is the board plugged in? (On the STM32F4 Discovery MicroPython talks over the micro-USB port CN5;\n"
        "the mini-USB port is only the ST-LINK.) Is another program holding the port (Thonny, screen, minicom,\n"
        "another mpremote)? Try --port /dev/ttyACM0 (or COM5 on Windows); `mpremote connect list` shows the ports.")


class BoardError(Exception):
    """mpremote exited non-zero; the message is its stderr."""


# ---------------------------------------------------------------- pure functions (unit-tested)

def parse_mpy_version(text):
    """The board's printed sys.implementation._mpy -> (mpy version, sub-version, native arch)."""
    numbers = re.findall(r"-?\d+", text)
    if not numbers:
        raise ValueError(f"unexpected answer to the version query: {text!r}")
    value = int(numbers[-1])
    return value & 0xFF, (value >> 8) & 3, value >> 10


def parse_mpy_cross_version(text):
    """`mpy-cross --version` output ("...; mpy-cross emitting mpy v6.3") -> (6, 3)."""
    m = re.search(r"mpy v(\d+)(?:\.(\d+))?", text)
    if not m:
        raise ValueError(f"cannot read the .mpy version from mpy-cross --version: {text!r}")
    return int(m.group(1)), int(m.group(2) or 0)


def check_mpy(board, cross):
    """None if .mpy files from mpy-cross version `cross` load on a board of .mpy version `board`, else the fix.

    Only the major version matters: the sub-version (the .3 in v6.3) only concerns @native/@viper code."""
    if board == cross[0]:
        return None
    if board == 0:
        what = "does not report its .mpy version (MicroPython older than 1.12?)"
    else:
        what = f"runs mpy v{board}" + (f" (MicroPython {RELEASES[board][0]})" if board in RELEASES else "")
    if board < cross[0]:
        release = "1.19 or newer" if cross[0] == 6 else "as new as this mpy-cross"
        fixes = [f"update the board firmware to MicroPython {release} (recommended)"]
        if board in RELEASES:
            fixes.append(f"use a matching compiler: pip install mpy-cross=={RELEASES[board][1]} (in a separate venv),"
                         " then pass --mpy-cross PATH/TO/THAT/mpy-cross")
    else:
        fixes = ["update mpy-cross: pip install -U mpy-cross (and its pin in requirements-dev.txt)"]
    fixes.append("copy plain source instead: add --no-compile")
    return (f"refusing to deploy: the board {what}, but mpy-cross emits mpy v{cross[0]}.{cross[1]}, so the board"
            " could not import the compiled files.\nFix, one of:\n" + "".join(f"  - {f}\n" for f in fixes))


def parse_heap(text):
    """`status` reply -> (heap_free, heap_low) in bytes, or None when it has no heap figures."""
    m = re.search(r"heap_free=(\d+) heap_low=(\d+)", text or "")
    return (int(m.group(1)), int(m.group(2))) if m else None


def heap_warning(free, low):
    """None when the board's heap is within budget, else the warning with the fix."""
    problems = []
    if free < HEAP_FREE_MIN:
        problems.append(f"only {free} bytes free after a collection (the budget keeps at least {HEAP_FREE_MIN}:"
                        f" at most 60 KB kept of {HEAP})")
    if low < HEAP_LOW_MIN:
        problems.append(f"the free heap fell to {low} bytes between collections (keep at least {HEAP_LOW_MIN}:"
                        " below that the collector runs inside control ticks)")
    if not problems:
        return None
    return "warning: the firmware is short of heap on this board: " + "; ".join(problems) + ".\n" + HEAP_FIX


# -O3: no line-number tables (tracebacks on the board name the file and function, not the line):
# about 7 % less bytecode, and on the board bytecode loaded from .mpy lives in the heap.
MPY_FLAGS = ("-O3",)


def counterpart(name):
    """The other form of the same module (foo.py <-> foo.mpy); None for main.py/boot.py."""
    if name in SOURCE_ONLY:
        return None
    stem, ext = name.rsplit(".", 1)
    return f"{stem}.{'py' if ext == 'mpy' else 'mpy'}"


def build_plan(sources, build_dir, mpy_cross, march, compile=True):
    """[(mpy-cross argv or None, local file to copy, name on the board)], one per source file."""
    jobs = []
    for src in sources:
        if not compile or src.name in SOURCE_ONLY:
            jobs.append((None, src, src.name))
        else:
            out = Path(build_dir) / f"{src.stem}.mpy"
            # -s: embed only the file name, so tracebacks read "gait.py" and the output is path-independent
            cmd = [mpy_cross, f"-march={march}", *MPY_FLAGS, "-s", src.name, "-o", str(out), str(src)]
            jobs.append((cmd, out, out.name))
    return jobs


def plan_deploy(artifacts, board, clean=False, soft=False):
    """Steps that make the board match `artifacts` ({name on board: (local path, sha256 hex)}).

    board: the HASH_QUERY answer, {"files": {name: sha256 or None}, "deployed": [names installed earlier]}.
    Returns a list of ("cp", local, name), ("rm", name), ("manifest", names), then ("reset",) or ("soft-reset",)."""
    files, before = board.get("files", {}), set(board.get("deployed", []))
    steps = []
    for name, (local, sha) in sorted(artifacts.items()):
        if files.get(name) != sha:
            steps.append(("cp", local, name))
        twin = counterpart(name)
        if twin in files and twin not in artifacts:
            steps.append(("rm", twin))
    if clean:
        removed = {s[1] for s in steps if s[0] == "rm"}
        steps += [("rm", n) for n in sorted(before - set(artifacts)) if n in files and n not in removed]
    removed = {s[1] for s in steps if s[0] == "rm"}
    names = sorted(n for n in before | set(artifacts) if n not in removed and (n in artifacts or n in files))
    if names != sorted(before):
        steps.append(("manifest", names))
    return steps + [("soft-reset",) if soft else ("reset",)]


def mpremote_commands(steps, base, manifest_file):
    """Turn steps into mpremote command lines: all file operations chained with '+', then the reset."""
    chain = ["resume"]  # no soft reset: the armed watchdog's feeding timer must survive the copy
    for step in steps:
        if step[0] == "cp":
            part = ["fs", "cp", str(step[1]), ":" + step[2]]
        elif step[0] == "rm":
            part = ["fs", "rm", ":" + step[1]]
        elif step[0] == "manifest":
            part = ["fs", "cp", str(manifest_file), ":" + MANIFEST]
        else:
            continue
        chain += ["+"] * (len(chain) > 1) + part
    resets = [[*base, s[0]] for s in steps if s[0] in ("reset", "soft-reset")]
    return ([base + chain] if len(chain) > 1 else []) + resets


def find_sources(firmware_dir, board):
    """(firmware/*.py + the board's pin map if it exists, notes for the user)."""
    sources = sorted(Path(firmware_dir).glob("*.py"))
    pin_map = Path(firmware_dir).resolve().parent / "boards" / board / "board.py"
    if not pin_map.is_file():
        return sources, [f"{pin_map} does not exist yet: deploying without a pin map"]
    if any(s.name == "board.py" for s in sources):
        raise ValueError(f"both {firmware_dir}/board.py and {pin_map} exist; keep only one")
    return sources + [pin_map], []


# ---------------------------------------------------------------- running things

def find_tool(name, override):
    """--mpremote/--mpy-cross if given, else the one next to this Python (the venv), else the one on PATH."""
    if override:
        return shutil.which(override)
    return shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)


def mpy_cross_version(mpy_cross):
    """(major, minor) .mpy version that this mpy-cross writes."""
    p = subprocess.run([mpy_cross, "--version"], capture_output=True, text=True)
    return parse_mpy_cross_version(p.stdout + p.stderr)


def run(cmd, board=True):
    """Run a command, echoing it; raise BoardError (mpremote) or RuntimeError (mpy-cross) if it fails."""
    print("$", shlex.join(cmd).replace(shlex.quote(HASH_QUERY), "'<hash listing script>'"))
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode:
        raise (BoardError if board else RuntimeError)((p.stderr or p.stdout).strip())
    return p.stdout


def query(cmd, dry_run):
    """A read-only board query. In a dry run a board that does not answer is not an error: returns None."""
    try:
        return run(cmd)
    except BoardError as e:
        if not dry_run:
            raise
        print(f"note: the board did not answer ({e}); planning as if it were empty")
        return None


def deploy(a):
    mpremote = find_tool("mpremote", a.mpremote)
    if not mpremote:
        print(f"error: mpremote not found ({a.mpremote or 'not next to ' + sys.executable + ' nor on PATH'}).\n"
              "Install it with `make setup` (or pip install mpremote), or pass --mpremote PATH.", file=sys.stderr)
        return 1
    base = [mpremote] + (["connect", a.port] if a.port else [])
    sources, notes = find_sources(a.firmware_dir, a.board)
    for note in notes:
        print("note:", note)
    if not sources:
        print(f"error: no .py files in {a.firmware_dir}", file=sys.stderr)
        return 1
    mpy_cross = None
    if not a.no_compile:
        mpy_cross = find_tool("mpy-cross", a.mpy_cross)
        if not mpy_cross:
            print("error: mpy-cross not found. Install it with `make setup`, pass --mpy-cross PATH,"
                  " or copy source with --no-compile.", file=sys.stderr)
            return 1
        cross = mpy_cross_version(mpy_cross)
        answer = str(a.assume_mpy) if a.assume_mpy is not None else query([*base, "resume", "exec", VERSION_QUERY],
                                                                          a.dry_run)
        if answer is not None:
            problem = check_mpy(parse_mpy_version(answer)[0], cross)
            if problem:
                print(problem, file=sys.stderr, end="")
                return 2
    build_dir = Path(a.build_dir).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    jobs = build_plan(sources, build_dir, mpy_cross, a.march, compile=not a.no_compile)
    for cmd, _, _ in jobs:
        if cmd:
            run(cmd, board=False)  # local only, also in a dry run: the plan needs the hashes of the .mpy files
    artifacts = {name: (local, hashlib.sha256(Path(local).read_bytes()).hexdigest()) for _, local, name in jobs}
    answer = query([*base, "resume", "exec", HASH_QUERY], a.dry_run) or "{}"
    board = json.loads(next((ln for ln in reversed(answer.splitlines()) if ln.startswith("{")), "{}"))
    if a.soft:
        print("note: --soft ignored: a soft reset leaves an armed watchdog unfed; resetting the board instead")
    steps = plan_deploy(artifacts, board, clean=a.clean)
    copies = sum(s[0] == "cp" for s in steps)
    print(f"{copies} of {len(artifacts)} file(s) changed, {sum(s[0] == 'rm' for s in steps)} to delete")
    manifest_file = build_dir / MANIFEST
    for step in steps:
        if step[0] == "manifest":
            manifest_file.write_text(json.dumps(step[1]))
    for cmd in mpremote_commands(steps, base, manifest_file):
        if a.dry_run:
            print("dry run, would run: $", shlex.join(cmd))
        else:
            run(cmd)
    print("dry run: nothing was changed on the board" if a.dry_run else "deployed")
    if a.heap_check and not a.dry_run:
        check_heap(base, a.settle)
    return 0


def check_heap(base, settle):
    """Read the booted firmware's heap figures from the REPL, warn when below budget, then restart it."""
    print(f"waiting {settle:g} s for the firmware to stand up, then reading its heap")
    time.sleep(settle)
    try:
        answer = run([*base, "resume", "exec", STATUS_QUERY])
    except BoardError as e:
        print(f"note: could not read the board's status ({e}); heap not checked")
        return
    heap = parse_heap(answer)
    if heap is None:
        print("note: the firmware reported no heap figures (safe mode, or main.py not started); heap not checked")
    else:
        print(f"heap: {heap[0]} bytes free after a collection, lowest {heap[1]} since boot (of {HEAP})")
        problem = heap_warning(*heap)
        if problem:
            print(problem, file=sys.stderr, end="")
    run([*base, "reset"])  # reading the status stopped the robot (Ctrl-C): start it again


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.flash", description=__doc__.splitlines()[0])
    ap.add_argument("--port", help="serial port of the board, e.g. /dev/ttyACM0 or COM5 "
                                   "(default: mpremote uses the first board it finds)")
    ap.add_argument("--board", default="STM32F4DISC", metavar="NAME",
                    help="install the pin map boards/NAME/board.py (default: %(default)s)")
    ap.add_argument("--firmware-dir", default=str(REPO / "firmware"), metavar="DIR",
                    help="folder with the firmware .py files (default: firmware/); the pin map is looked up"
                         " in the boards/ folder beside it")
    ap.add_argument("--build-dir", default=str(REPO / "out" / "flash"), metavar="DIR",
                    help="where the compiled .mpy files go (default: out/flash/)")
    ap.add_argument("--march", default="armv7emsp", metavar="ARCH",
                    help="CPU for mpy-cross; only matters for @native/@viper code"
                         " (default: %(default)s, the Discovery's Cortex-M4F)")
    ap.add_argument("--no-compile", action="store_true",
                    help="copy the .py source instead of .mpy (no mpy-cross needed; slower import, more RAM)")
    ap.add_argument("--clean", action="store_true",
                    help="also delete files this tool installed earlier that are no longer in the firmware folder")
    ap.add_argument("--dry-run", action="store_true",
                    help="compile locally and print every command, but change nothing on the board")
    ap.add_argument("--soft", action="store_true", help="ignored (a hard reset always): a soft reset leaves the"
                                                        " armed watchdog unfed and the board resets seconds later")
    ap.add_argument("--no-heap-check", dest="heap_check", action="store_false",
                    help="don't read the firmware's heap figures after the reset")
    ap.add_argument("--settle", type=float, default=6.0, metavar="S",
                    help="seconds to let the firmware boot before reading its heap (default: %(default)s)")
    ap.add_argument("--assume-mpy", type=int, metavar="N",
                    help="don't ask the board its .mpy version, assume N (e.g. 6 for MicroPython 1.19+)")
    ap.add_argument("--mpremote", metavar="PATH", help="mpremote to use (default: the venv's, else PATH)")
    ap.add_argument("--mpy-cross", metavar="PATH", help="mpy-cross to use (default: the venv's, else PATH)")
    a = ap.parse_args(argv)
    try:
        return deploy(a)
    except BoardError as e:
        print(f"error: mpremote failed:\n{e}\n{HINT}", file=sys.stderr)
    except (RuntimeError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
