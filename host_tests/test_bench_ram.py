"""make bench-ram's logic: the frozen model, the sessions' script, the board model's meter on the VM."""
import ast

import pytest

from tools import bench_ram, bench_sessions, bench_tick, mpvm, ram_runs


def test_the_frozen_model_subtracts_the_loaded_modules_code_and_compares_with_the_chip():
    mpy = [(90000, ["a", "b"])] * len(bench_ram.POINTS)
    interned = [(70000, ["a", "b"])] + [(72000, ["a"])] * (len(bench_ram.POINTS) - 1)
    rows = bench_ram.kept_rows(mpy, interned, {"a": 20000, "b": 10000})
    assert rows[0]["mpy"] == 90000 and rows[0]["frozen"] == 40000  # b's code only while b is loaded
    assert rows[1]["frozen"] == 52000
    assert rows[0]["diff_kb"] == round(40000 / 1024 - bench_ram.MEASURED["bring-up"], 1)
    assert rows[4]["point"] == "teach" and rows[4]["measured_kb"] is None and rows[4]["diff_kb"] is None


def test_the_class_probe_keeps_class_bodies_and_stubs_every_def():
    src = "X = 1\ndef f():\n    return 2\nclass C:\n    K = 3\n    def m(self):\n        return 4\n"
    top = ast.parse(ram_runs._top_level_only(src))
    cls = ast.parse(ram_runs._top_level_only(src, keep_classes=True))
    assert not any(isinstance(n, (ast.FunctionDef, ast.ClassDef)) for n in ast.walk(top))
    kept = [n for n in cls.body if isinstance(n, ast.ClassDef)]
    assert len(kept) == 1 and not any(isinstance(n, ast.FunctionDef) for n in ast.walk(cls))
    assert [ast.unparse(n) for n in kept[0].body] == ["K = 3", "m = None"]


def test_the_sessions_run_one_after_another_each_a_segment():
    sessions = [("a", ((0.0, b"status\r\n"), (1.0, None))), ("b", ((0.5, b"F"), (0.25, b"S"), (2.0, None)))]
    script, spans = ram_runs.session_script(sessions, 6500)
    assert script == ((6500, 1, 0), (6500, 0, b"status\r\n"), (7500, 1, 1), (8000, 0, b"F"), (8250, 0, b"S"),
                      (10250, 2, 0))
    assert spans == [("a", 6500, 7500, ["status"]), ("b", 7500, 10250, ["F", "S"])]


def test_main_py_on_the_board_model_meters_ticks_seconds_and_commands():
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    sessions = [("stand", bench_sessions.SESSIONS["stand"])]
    r, = ram_runs.garbage(25, {}, sessions, bench_ram.SESSIONS_MS, bench_sessions.BIAS_LSB)
    assert r["ticks"] == 50 and r["refused"] == []
    # a standing tick allocates nothing (it resends its sealed frame); the meter does count the
    # command's heap
    assert r["worst_tick"] == r["mean"] == 0 and r["worst_second"] == 0
    assert [c[0] for c in r["commands"]] == ["status"] and r["commands"][0][1] > 0
    assert bench_tick.problems(r) == []
