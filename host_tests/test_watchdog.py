"""main.py, unmodified, on the MicroPython VM: the watchdog is fed only while ticks advance."""
import pytest

from tools import mpvm, ram_runs

HOOKS = """
import ramboard, ik
R = ramboard.R
def goals():
    r, s = ramboard.SERVOS.regs, 0
    for sid in range(1, 13):
        s = s * 31 + r[sid * 64 + 30] + 256 * r[sid * 64 + 31]
    return s & 0xFFFFFF
def mark(i):
    def f():
        R[i] = ramboard.WDT.feeds
        R[i + 1] = ramboard.SERVOS.syncs
        R[i + 2] = goals()
    return f
def kill():
    ramboard.TIMER.callback = None  # the control timer stops: nothing else changes
_solve = ik.LegKinematics.solve
def bad(*a):
    raise RuntimeError("injected")
def brk():
    ik.LegKinematics.solve = bad
def fix():
    ik.LegKinematics.solve = _solve
H = ramboard.HOOKS
for k in range(8):
    H['m%d' % k] = mark(3 * k)
H['kill'] = kill
H['brk'] = brk
H['fix'] = fix
"""


def _session(events, stop_ms):
    """Run main.py with `events` [(t_ms, 'send', line) | (t_ms, 'hook', name)] -> R, fault notices."""
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    ev = [(t, 0, (d + "\r\n").encode()) if k == "send" else (t, 3, d) for t, k, d in events]
    ev += [(2000, 1, 0), (stop_ms, 2, 0)]
    script = tuple(sorted(ev, key=lambda e: (e[0], -e[1])))
    files, binfiles = ram_runs.deployment("mpy", ram_runs.modules())
    chunks = [ram_runs.setup_chunk([script]), HOOKS,
              "ramboard.select(0)\nramboard.go('/fw/main.py')",
              "import json\nprint(json.dumps({'r': list(ramboard.R), 'faults': ramboard.SEG_ERRS[0]}))"]
    out = ram_runs.last_json(ram_runs.run(chunks, files, binfiles, timeout=300))
    return out["r"], out["faults"]


def test_watchdog_starves_when_the_timer_stops():
    r, _ = _session([(3000, "hook", "m0"), (3500, "hook", "kill"), (3510, "hook", "m1"),
                     (6000, "hook", "m2")], 6000)
    fed, fed_at_kill, fed_after = r[0], r[3], r[6]
    assert fed > 50  # fed about once a tick until then
    assert fed_after - fed_at_kill <= 1  # 2.5 s without a tick: starved (the board resets at 5 s)


def test_failing_ticks_keep_the_watchdog_fed_hold_and_stand_resumes():
    r, faults = _session([(2950, "send", "timeout 0"), (3000, "send", "walk 2.5 0 0 3 30"),
                          (3500, "hook", "brk"), (4000, "hook", "m0"), (5000, "hook", "m1"),
                          (5050, "hook", "fix"), (5100, "send", "stand"), (5600, "hook", "m2"),
                          (6200, "hook", "m3"), (9000, "hook", "m4")], 9000)
    assert r[3] - r[0] >= 20  # every failing tick still counts: the watchdog stays fed
    assert r[4] - r[1] >= 20 and r[5] == r[2]  # holding: the same frame every tick
    assert faults == 1  # one "! fault: tick failed" notice
    assert len({r[5], r[8], r[11], r[14]}) >= 3  # after stand the goals move again
    assert r[12] - r[6] >= 80  # fed all along
