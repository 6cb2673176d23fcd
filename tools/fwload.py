"""The one way host tools and tests reach the firmware: its folders, the import path, fresh imports.

The firmware's modules import each other by bare name (`import rx28`), as they do on the board.
On the host that needs firmware/ (and, off the board, the stub `machine`/`micropython` modules in
tools/stubs/) on sys.path. Two ways, both here:

- `add_to_path()`: put them on sys.path for the whole process (pytest's conftest, make bench-tick).
- `isolated(*names)`: import fresh copies for a while (the runner binds its copies to simulated
  time; the benches want modules untouched by the runner); afterwards sys.path and sys.modules
  are exactly as before, so what the caller had imported under those names is back.
"""
import contextlib
import importlib
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIRMWARE = os.path.join(ROOT, "firmware")
STUBS = os.path.join(ROOT, "tools", "stubs")
BOARD_DIR = os.path.join(ROOT, "boards", "STM32F4DISC")


def add_to_path():
    """firmware/ and tools/stubs/ at the front of sys.path (firmware first), once."""
    for path in (STUBS, FIRMWARE):
        if path not in sys.path:
            sys.path.insert(0, path)


def own_names():
    """Module names the firmware, the stubs and the board folder define."""
    names = []
    for folder in (FIRMWARE, STUBS, BOARD_DIR):
        for f in sorted(os.listdir(folder)):
            if f.endswith(".py"):
                names.append(f[:-3])
            elif os.path.isfile(os.path.join(folder, f, "__init__.py")):  # the stub `machine` package
                names.append(f)
    return names


def _own_loaded(own):
    """Loaded modules named in own, with their submodules (machine.uart ...)."""
    return [n for n in sys.modules if n in own or n.split(".")[0] in own]


@contextlib.contextmanager
def isolated(*names, board=False):
    """Fresh imports of firmware modules `names` (board=True: boards/STM32F4DISC/ too, for
    main.py); yields the modules. sys.path and sys.modules are restored on the way out."""
    saved_path = list(sys.path)
    own = own_names()
    saved = {n: sys.modules.pop(n) for n in _own_loaded(own)}
    sys.path[:0] = [FIRMWARE, STUBS] + ([BOARD_DIR] if board else [])
    try:
        yield [importlib.import_module(n) for n in names]
    finally:
        sys.path[:] = saved_path
        for n in _own_loaded(own):
            sys.modules.pop(n, None)
        sys.modules.update(saved)


def load(*names):
    """Fresh copies of pure firmware modules (robot_config, ik, ...) that outlive the import."""
    with isolated(*names) as mods:
        return mods
