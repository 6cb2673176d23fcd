"""Firmware under the real MicroPython VM (WebAssembly via Node): imports, VM sanity, tick wrapping."""
import glob
import os

import pytest

from tools import mpvm

FW = os.path.join(mpvm.ROOT, "firmware")
MODULES = sorted(os.path.basename(p)[:-3] for p in glob.glob(os.path.join(FW, "*.py"))
                 if os.path.basename(p) != "main.py")  # main.py needs the board


@pytest.fixture(autouse=True)
def _vm_required():
    if not mpvm.available():  # CI must run these: fail, never skip
        pytest.fail(mpvm.SETUP_HINT)


@pytest.mark.parametrize("name", MODULES)
def test_module_imports(name):
    mpvm.run_or_raise("import %s" % name)


def test_vm_is_micropython_and_floats_use_heap():
    res = mpvm.run_json(
        "import sys, gc, json\n"
        "def grow(n):\n"
        "    gc.collect(); gc.disable()\n"
        "    x = 0.5; a = gc.mem_alloc()\n"
        "    for i in range(n):\n"
        "        x = x + 1.25\n"
        "    b = gc.mem_alloc(); gc.enable()\n"
        "    return b - a\n"
        "print(json.dumps({'name': sys.implementation.name, 'grown': grow(100)}))\n")
    assert res["name"] == "micropython"
    assert res["grown"] >= 100 * 16, res  # one 16-byte heap block per float, as on the STM32


def test_harness_reports_exceptions():
    res = mpvm.run("print('before')\nraise ValueError('boom')")
    assert not res.ok and res.stdout == "before\n"
    assert "ValueError: boom" in res.error


TICK_CASES = "[(0, 1), (1, 0), (0, (1 << 30) - 1), ((1 << 30) - 1, 0), (1 << 29, 0), (0, 1 << 29), (5, (1 << 30) - 5)]"


def test_ticks_diff_wraps_like_board():
    code = ("import json, compat\n"
            "print(json.dumps({'diff': [compat.ticks_diff(a, b) for a, b in %s],\n"
            "                  'add': [compat.ticks_add((1 << 30) - 1, 1), compat.ticks_add(0, -1)]}))\n"
            % TICK_CASES)
    res = mpvm.run_json(code)
    assert res["diff"] == [-1, 1, 1, -1, -(1 << 29), -(1 << 29), 10]
    assert res["add"] == [0, (1 << 30) - 1]
    import compat  # the CPython emulation must agree with the VM
    assert [compat.ticks_diff(a, b) for a, b in eval(TICK_CASES)] == res["diff"]
