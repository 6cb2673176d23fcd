"""make bench-tick's logic: the budget check flags what is over, the sessions' meter on the VM."""
import pytest

from tools import bench_tick, mpvm

WITHIN = {"name": "walk", "hz": 25, "ticks": 100, "mean": 300, "worst_tick": 1000, "worst_tick_s": 1.0,
          "worst_second": 20000, "worst_vm_us": 900, "commands": [["walk 2.5 0 0", 16000], ["stop", 400]],
          "main_loop_worst": 0, "plan_worst": 0, "errors": 0, "refused": [], "mode": "idle", "overruns": 0}


def test_a_session_within_every_budget_has_no_problem():
    assert bench_tick.problems(WITHIN) == []


@pytest.mark.parametrize("field,value,words", [
    ("worst_tick", 1025, "a tick allocates 1025 B"),
    ("worst_second", 20481, "a second of ticks allocates 20481 B"),
    ("commands", [["pose 1 0 0 0 0 0", 16385]], "command 'pose 1 0 0 0 0 0' allocates 16385 B"),
    ("main_loop_worst", 20000, "main loop (the deadman's stop, keys) allocates 20000 B"),
    ("plan_worst", 16385, "planning one tick allocates 16385 B"),
    ("refused", ["err busy: walk"], "did not run as scripted"),
])
def test_each_budget_flags_a_session_over_it(field, value, words):
    r = dict(WITHIN, **{field: value})
    found = bench_tick.problems(r)
    assert len(found) == 1 and words in found[0], found


def test_the_table_names_every_command_and_its_allocation():
    text = "\n".join(bench_tick.table([WITHIN]))
    assert "walk 2.5 0 0 15.6 KB, stop 0.4 KB" in text and "19.5 KB" in text  # the worst second


def test_the_sessions_meter_counts_every_tick_and_the_worst_second_on_the_vm():
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    r = bench_tick.measure("stand", 25)
    assert r["ticks"] == 50 and r["errors"] == 0 and r["refused"] == []
    # a standing tick allocates nothing (it resends its sealed frame); the meter does count the
    # command's heap
    assert r["worst_tick"] == r["mean"] == 0 and r["worst_second"] == 0
    assert [c[0] for c in r["commands"]] == ["status"] and r["commands"][0][1] > 0
    assert bench_tick.problems(r) == []
