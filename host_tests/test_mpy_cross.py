"""Every firmware/ file compiles with the board's mpy-cross (bytecode v6, armv7emsp)."""
import glob
import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MPY_CROSS = os.path.join(ROOT, ".venv", "bin", "mpy-cross")
SOURCES = sorted(glob.glob(os.path.join(ROOT, "firmware", "**", "*.py"), recursive=True))


def _mpy_cross(*args):
    if not os.path.exists(MPY_CROSS):
        pytest.fail("%s missing: run make setup" % MPY_CROSS)
    return subprocess.run([MPY_CROSS, *args], capture_output=True, text=True, timeout=60)


def test_mpy_cross_emits_bytecode_v6():
    proc = _mpy_cross("--version")
    assert re.search(r"mpy v6\.\d+", proc.stdout), proc.stdout + proc.stderr


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: os.path.relpath(p, os.path.join(ROOT, "firmware")))
def test_compiles(src, tmp_path):
    out = tmp_path / "out.mpy"
    proc = _mpy_cross("-march=armv7emsp", "-o", str(out), src)
    assert proc.returncode == 0, "mpy-cross failed on %s:\n%s" % (src, proc.stderr + proc.stdout)
    header = out.read_bytes()[:2]
    assert header == b"M\x06", "unexpected .mpy header %r" % header
