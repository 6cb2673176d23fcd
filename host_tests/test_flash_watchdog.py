"""tools/flash.py never soft-resets a board whose watchdog is armed (issue 23, point 2), on the stub's model.

What tools.flash runs (through the fake mpremote of test_flash) is played against main.py on the
board-mode stub: each mpremote contact interrupts the program (Ctrl-C); one without `resume`
soft-resets the board (timers deleted, the started watchdog still counting) before its commands."""
from host_tests.board_rig import BoardRig
from host_tests.test_flash import rig  # noqa: F401 - the fake mpremote and repo (a fixture)

COPY_MS = 2000  # one file over the raw REPL, at most


def play(calls, tail_ms=0):
    """main.py running, then the contacts in calls until the hard reset, then tail_ms left alone
    -> the BoardRig."""
    with BoardRig(wdt_factor=0.68) as board:  # the fastest IWDG: 5 s is 3.4 s
        board.boot(5000)  # the first contact's Ctrl-C: main.py relaxes and keeps feeding
        assert board.result is not None and board.wdt_reset_ms is None
        for argv in calls:
            cmds = argv[2:] if argv[:1] == ["connect"] else argv
            if cmds[:1] == ["reset"]:
                break  # a hard reset: the watchdog stops, main.py starts afresh
            if cmds[:1] != ["resume"]:
                board.machine.soft_reset()
            if not board.idle(500 + COPY_MS * cmds.count("cp")):
                break
        else:
            board.idle(tail_ms)
    return board


def test_every_contact_before_the_reset_resumes_and_the_watchdog_is_fed(rig):  # noqa: F811
    assert rig.deploy() == 0
    calls = rig.calls()
    assert any("cp" in c for c in calls)  # files were copied
    board = play(calls)
    assert board.wdt_reset_ms is None, "the watchdog reset the board at %d ms, mid-copy" % board.wdt_reset_ms


def test_the_model_a_soft_reset_starves_the_armed_watchdog():
    board = play([["exec", "print(1)"]], tail_ms=10000)  # a contact without resume
    assert board.wdt_reset_ms is not None
    assert 5000 + 3400 - 50 <= board.wdt_reset_ms <= 5000 + 3400 + 1000  # fed last before the Ctrl-C
