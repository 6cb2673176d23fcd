"""Run code under real MicroPython (WebAssembly build, via Node) with firmware/ and tools/stubs/ loaded."""
import base64
import json
import os
import shutil
import subprocess
from collections import namedtuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNNER = os.path.join(ROOT, "tools", "mpvm_run.mjs")
PACKAGE = os.path.join(ROOT, "node_modules", "@micropython", "micropython-webassembly-pyscript")
SETUP_HINT = ("MicroPython VM unavailable (needs `node` on PATH and " + PACKAGE + "): run make setup")
DEFAULT_DIRS = {"/fw": os.path.join(ROOT, "firmware"), "/stubs": os.path.join(ROOT, "tools", "stubs")}

MPResult = namedtuple("MPResult", "ok stdout stderr error")


def available():
    """True when node is on PATH and the npm package is installed."""
    return shutil.which("node") is not None and os.path.isfile(os.path.join(PACKAGE, "package.json"))


def _py_files(host_dir, vm_dir):
    """{vm_path: text} for every *.py under host_dir (recursively)."""
    files = {}
    for base, _, names in os.walk(host_dir):
        for name in sorted(names):
            if name.endswith(".py"):
                path = os.path.join(base, name)
                rel = os.path.relpath(path, host_dir).replace(os.sep, "/")
                with open(path, encoding="utf-8") as f:
                    files[vm_dir + "/" + rel] = f.read()
    return files


def run(code, files=None, extra_dirs=None, heapsize=None, timeout=120, binfiles=None):
    """Run `code` in a fresh MicroPython VM.

    firmware/*.py is at /fw and tools/stubs/*.py at /stubs, both on sys.path.
    extra_dirs: {vm_dir: host_dir}, loaded the same way and put on sys.path *before* /fw and /stubs.
    files: {vm_path: text}, written last (so they can replace loaded files); binfiles: {vm_path: bytes}.
    code: a string, or a list of strings run one after another, each from the top level (the
    VM's collector frees only there: a gc.collect() takes effect before the next one starts).
    """
    if not available():
        raise RuntimeError(SETUP_HINT)
    dirs = dict(extra_dirs or {})
    dirs.update((k, v) for k, v in DEFAULT_DIRS.items() if k not in dirs)
    vm_files = {}
    for vm_dir, host_dir in dirs.items():
        vm_files.update(_py_files(host_dir, vm_dir.rstrip("/")))
    vm_files.update(files or {})
    job = {"files": vm_files, "sys_path": list(dirs)}
    job["codes" if isinstance(code, (list, tuple)) else "code"] = list(code) if isinstance(code, (list, tuple)) else code
    if binfiles:
        job["binfiles"] = {k: base64.b64encode(v).decode("ascii") for k, v in binfiles.items()}
    if heapsize:
        job["heapsize"] = heapsize
    try:
        proc = subprocess.run(["node", RUNNER], input=json.dumps(job), capture_output=True,
                              text=True, encoding="utf-8", timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return MPResult(False, "", "", "TimeoutError: MicroPython VM still running after %ss" % timeout)
    if proc.returncode != 0:
        raise RuntimeError("mpvm_run.mjs failed (exit %d): %s" % (proc.returncode, proc.stderr.strip()))
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    return MPResult(res["ok"], res["stdout"], res["stderr"], res["error"])


def run_or_raise(code, **kw):
    """Like run(), but return stdout, raising AssertionError with the MicroPython traceback on error."""
    res = run(code, **kw)
    if not res.ok:
        raise AssertionError("MicroPython raised:\n%s%s" % (res.error, res.stderr and "\nstderr:\n" + res.stderr))
    return res.stdout


def run_json(code, **kw):
    """Run code whose last printed line is JSON (use `import json` in MicroPython); return it parsed."""
    lines = [ln for ln in run_or_raise(code, **kw).splitlines() if ln.strip()]
    if not lines:
        raise AssertionError("MicroPython code printed nothing; expected a JSON line")
    return json.loads(lines[-1])
