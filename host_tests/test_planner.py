"""The tick plays what the main loop's plan() prepared: a missing plan holds the servos and counts, never skips a step."""
from test_controller import Robot, frame_positions


def _walking():
    r = Robot()
    r.reply("walk 2.5 0 0 3 30")
    r.tick(10)
    return r


def test_a_tick_without_a_plan_holds_the_servos_and_counts_late():
    r, ref = _walking(), _walking()
    ctl = r.ctl
    ctl.tick()  # no plan() before it
    assert ctl.late == 1 and "late=1 " in r.reply("status")
    f = r.bus.frames
    assert frame_positions(f[-1]) == frame_positions(f[-2])  # held
    r.tick(30)
    ref.tick(30)
    # the motion resumes where it was: one tick later, no step lost
    assert r.bus.frames[-30:] == ref.bus.frames[-30:]
    assert ref.ctl.late == 0


def test_a_tick_that_interrupts_the_plan_finds_none_and_the_plan_plays_next():
    # the soft timer runs the tick at any bytecode boundary of the main loop, inside plan() too
    r, ref = _walking(), _walking()
    ctl = r.ctl
    solve = ctl.kin.solve
    fired = []

    def solve_and_tick(*a):
        if not fired:
            fired.append(1)
            ctl.tick()
        return solve(*a)

    ctl.kin.solve = solve_and_tick
    n = len(r.bus.frames)
    ctl.plan()
    assert ctl.late == 1 and len(r.bus.frames) == n + 1  # the tick held the servos
    ctl.kin.solve = solve
    ctl.tick()  # plays the plan it interrupted
    r.tick(20)
    ref.tick(21)
    assert r.bus.frames[n + 1:] == ref.bus.frames[n:]


def test_plan_is_made_in_the_last_ms_before_the_tick_and_once():
    r = _walking()
    ctl = r.ctl
    last = ctl._last_tick_ms
    ctl.plan(last + 10)  # 30 ms before the next tick at 25 Hz: not yet
    assert not ctl._planned
    ctl.plan(last + 33)
    assert ctl._planned
    pos = [list(p) for p in ctl.traj.pos]
    ctl.plan(last + 36)  # planned already: nothing moves on
    assert [list(p) for p in ctl.traj.pos] == pos


def test_a_walk_coming_back_is_not_checked_again(monkeypatch):
    # the drive keys' directions repeat: each walk's reach check (and the hold's correction
    # bound, two more) runs once, not at every change of key
    import gait
    from test_stops import held_robot
    calls = []
    check = gait.check_walk
    monkeypatch.setattr(gait, "check_walk", lambda *a: calls.append(1) or check(*a))
    r = held_robot()
    for keys in ("FLFL", "RFLR"):
        n = len(calls)
        for k in keys:
            r.feed(k.encode())
            r.tick(3)
        if keys == "FLFL":
            assert len(calls) - n >= 2 * 3  # F and L checked: each walk and its bound's two
            first = len(calls) - n
        else:
            assert len(calls) - n == first // 2  # only R is new
    assert r.ctl.mode == "walk" and r.ctl.steer.active
