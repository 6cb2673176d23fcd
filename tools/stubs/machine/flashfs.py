"""The internal flash filesystem (FAT, 112 KB, on 16/64 KB sectors) as a stall on the virtual clock.

On the board each sync of the FAT erases and rewrites a whole sector (flashbdev.c): the CPU stalls
0.25-1.1 s per erase, no tick runs, the watchdog keeps counting. stalls() makes the host's file
calls in the current folder (the board's /flash) cost that, in board mode:
  closing a file written to: 2 erases (its data sector, then the FAT/directory sector);
  os.rename, os.remove, os.fsync/os.sync: 1 erase each.
Reads cost nothing. Each erase is logged ("flash_erase", us) and counted in ERASES."""
import builtins
import contextlib
import os

from .clock import CLOCK
from .events import EVENTS

ERASE_US_MIN = 250000
ERASE_US_MAX = 1100000
ERASE_US = [ERASE_US_MAX]  # what one erase costs here (tests pick an extreme)
ERASES = [0]


def erase(n=1):
    for _ in range(n):
        ERASES[0] += 1
        EVENTS.append(("flash_erase", ERASE_US[0]))
        CLOCK.spend(ERASE_US[0])
    CLOCK.boundary()


def _on_flash(path):
    try:
        return os.path.dirname(os.path.abspath(path)) == os.getcwd()
    except (TypeError, ValueError):
        return False


class _File:
    """A file opened for writing on the flash: closing it syncs (2 erases)."""

    def __init__(self, f):
        self._f = f

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if not self._f.closed:
            self._f.close()
            erase(2)


@contextlib.contextmanager
def stalls():
    """Board mode's flash: file writes in the current folder stall the clock (see above)."""
    real_open, real = builtins.open, {n: getattr(os, n) for n in ("rename", "remove", "fsync")}

    def open_(path, mode="r", *a, **kw):
        f = real_open(path, mode, *a, **kw)
        return _File(f) if _on_flash(path) and any(c in mode for c in "wax+") else f

    def one(name):
        def call(*a, **kw):
            r = real[name](*a, **kw)
            erase(1)
            return r
        return call

    builtins.open = open_
    for n in real:
        setattr(os, n, one(n))
    ERASES[0] = 0
    try:
        yield ERASES
    finally:
        builtins.open = real_open
        for n, f in real.items():
            setattr(os, n, f)
