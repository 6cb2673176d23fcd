"""Servo bus rate switch: every servo and the UART together, roll-back when a servo misses it, boot search."""
import pytest

import baud
import machine
import rx28
import rx28_bus
from robot_config import RobotConfig
from tools.sim.servos import ServoBus

CFG = RobotConfig()
IDS = CFG.servo_ids


pytestmark = pytest.mark.usefixtures("bus_clock")


def wired(servo_bps=57600, uart_bps=57600):
    """A firmware Bus on a stub UART whose bytes reach simulated servos at the UART's rate."""
    machine.reset_stub()
    servos = ServoBus(IDS, CFG.centres)
    servos.set_baud(servo_bps)
    uart = machine.UART(6, uart_bps)
    uart.peer = lambda data: servos.receive(data, uart.baudrate)
    bus = rx28_bus.Bus(uart, machine.Pin("PC8", machine.Pin.OUT), uart_bps)
    switched = []

    def set_uart(bps):
        uart.init(bps)
        bus.baud = bps
        switched.append(bps)

    return servos, uart, bus, set_uart, switched


def rates(servos):
    return {servos.bps(sid) for sid in IDS}


def test_switch_moves_every_servo_and_the_uart():
    servos, uart, bus, set_uart, switched = wired()
    assert baud.switch(bus, IDS, 1000000, set_uart) is None
    assert rates(servos) == {1000000} and uart.baudrate == bus.baud == 1000000
    assert switched == [1000000]
    # written one by one, never by broadcast: WRITE register 4 = 1 (1 Mbps) to each id in turn
    writes = [e[2] for e in machine.EVENTS if e[0] == "uart_write" and e[2][4] == rx28.WRITE]
    assert [w[2] for w in writes] == IDS and all(w[5:7] == bytes([rx28.BAUD, 1]) for w in writes)
    assert baud.switch(bus, IDS, 57600, set_uart) is None
    assert rates(servos) == {2000000 / 35} and uart.baudrate == 57600


@pytest.mark.parametrize("late", [IDS[0], IDS[5], IDS[-1]])
def test_a_servo_that_misses_the_change_rolls_every_servo_back(late):
    servos, uart, bus, set_uart, switched = wired()
    servos.servos[late].keep_baud = True
    assert baud.switch(bus, IDS, 1000000, set_uart) == (
        "servo %d did not answer at 1000000 baud: every servo rolled back to 57600" % late)
    assert rates(servos) == {2000000 / 35}  # all back at 57600, the late one never left
    assert uart.baudrate == bus.baud == 57600 and switched == [1000000, 57600]
    assert len(baud.scan(bus.ping, IDS)[0]) == 12


def test_a_servo_lost_in_the_roll_back_is_named():
    servos, uart, bus, set_uart, _ = wired()
    servos.servos[IDS[3]].keep_baud = True
    real = servos.receive

    def receive(data, bps=None):  # servo IDS[7] takes 1 Mbps, then misses the way back
        if servos.bps(IDS[7]) == 1000000 and bps == 1000000:
            servos.servos[IDS[7]].keep_baud = True
        return real(data, bps)

    servos.receive = receive
    assert baud.switch(bus, IDS, 1000000, set_uart) == (
        "servo %d did not answer at 1000000 baud: every servo rolled back to 57600; "
        "servo %d answers at neither rate (check the bus)" % (IDS[3], IDS[7]))
    assert servos.bps(IDS[7]) == 1000000 and uart.baudrate == 57600


def test_boot_finds_the_servos_at_the_saved_rate_or_the_other():
    servos, uart, bus, set_uart, _ = wired(servo_bps=1000000)
    assert baud.find(bus, IDS, 1000000, set_uart) == (1000000, 12)
    assert baud.find(bus, IDS, 57600, set_uart) == (1000000, 12) and uart.baudrate == 1000000
    servos.set_baud(57600)
    assert baud.find(bus, IDS, 1000000, set_uart) == (57600, 12) and bus.baud == 57600


def test_boot_with_no_servo_keeps_the_first_rate():
    servos, uart, bus, set_uart, _ = wired()
    servos.set_baud(115200)  # neither rate
    assert baud.find(bus, IDS, 1000000, set_uart) == (1000000, 0) and bus.baud == 1000000


# ---- from the phone, on the simulated board -------------------------------------------------

def session(script, flash=None, servo_baud=None):
    import contextlib
    import io
    from tools.sim.runner import Simulation, parse_script
    sim = Simulation(parse_script("@wait 0.5\n" + script), flash_dir=flash, servo_baud=servo_baud)
    with contextlib.redirect_stdout(io.StringIO()):
        m = sim.run()
    return sim, m


def test_baud_from_the_phone_switches_saves_and_the_next_boot_finds_it(tmp_path):
    flash = str(tmp_path)
    sim, m = session("baud 1000000\nrate 100\nwalk 2.5 0 0 3 30 1\n@wait done\nbaud 57600\n"
                     "rate 25\nbaud 57600\n", flash)
    r = sim.replies
    assert "ok baud 1000000: 12 servos answer; saved" in r and "ok rate 100 Hz" in r
    assert any(x.startswith("err rate 100 Hz needs") and x.endswith("set a lower rate first")
               for x in r)  # back to 57600 at 100 Hz does not fit
    assert r[-1] == "ok baud 57600: 12 servos answer; saved"
    assert "! walk done: 1 cycle" in m["notices"]
    assert m["frames_rejected"] == 0 and {sim.bus.bps(s) for s in sim.bus.ids} == {2000000 / 35}
    sim, m = session("baud 1000000\n", flash)
    assert "ok baud 1000000: 12 servos answer; saved" in sim.replies
    with open(tmp_path / "calib.json") as f:
        assert '"servo_baud": 1000000' in f.read()
    # next boot: the saved rate first (the servos are still at 1 Mbps), then walking works
    sim, m = session("walk 2.5 0 0 3 30 1\n@wait done\n", flash, servo_baud=1000000)
    assert "! servos at 1000000 baud (12 answer)" in m["notices"]
    assert "! walk done: 1 cycle" in m["notices"] and m["frames_rejected"] == 0


def test_boot_finds_the_servos_at_the_other_rate_and_says_so():
    sim, m = session("walk 2.5 0 0 3 30 1\n@wait done\nstatus\n", servo_baud=1000000)
    assert "! warning: servos at 1000000 baud (12 answer), none at 57600" in m["notices"]
    assert "! walk done: 1 cycle" in m["notices"]
    assert sim.status["bus_us"] == "1120"  # goal frame 440 + health read 680 at 1 Mbps


def test_baud_command_code_is_released_after_it(tmp_path):
    import sys
    import controller
    import phone
    cfg = RobotConfig()
    servos, uart, bus, set_uart, _ = wired()
    ctl = controller.Controller(cfg, bus, lambda line: None, lambda: 0)
    ctl.on_baud = set_uart
    ph = phone.Phone(ctl, lambda line: None, str(tmp_path / "calib.json"))
    assert ph.command("baud", (57600,)) == "ok baud 57600 already"
    assert not (tmp_path / "calib.json").exists()  # nothing changed, nothing saved
    assert ph.command("baud", (1000000,)) == "ok baud 1000000: 12 servos answer; saved"
    assert "baud" not in sys.modules and "calib_store" not in sys.modules
    assert rates(servos) == {1000000} and cfg.servo_baud == 1000000


def test_a_servo_that_misses_the_baud_change_rolls_back_and_the_robot_walks_on(tmp_path):
    sim, m = session("@servo 8 keep-baud 1\nbaud 1000000\nwalk 2.5 0 0 3 30 1\n@wait done\nstatus\n",
                     str(tmp_path))
    assert ("err servo 8 did not answer at 1000000 baud: every servo rolled back to 57600"
            in sim.replies)
    assert {sim.bus.bps(s) for s in sim.bus.ids} == {2000000 / 35}
    assert "! walk done: 1 cycle" in m["notices"] and not any(n.startswith("! fault") for n in m["notices"])
    assert not (tmp_path / "calib.json").exists()  # nothing saved
    assert sim.status["rate"] == "25" and sim.status["bus_us"] == "11265"
