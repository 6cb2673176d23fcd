"""Issue 23 on the board-faithful stub: main.py, unmodified, where the stm32 port differs from a kind stub.

Each test names its point; each failed on the code before the fix (see the commit messages)."""
import pytest

from host_tests.board_rig import BoardRig
from tools.sim.mpu6050 import MPU6050Model

STOOD = 4000  # ms: booted and standing by then


def sync_writes(events, uart):
    return [e for e in events if e[0] == "uart_write" and e[1] == uart and e[2][4:5] == b"\x83"]


# ---- 1. the IMU answers on the pins board.py tells the student to wire ----------------------

def test_1_imu_on_the_header_pins_board_py_names():
    with BoardRig() as rig:
        b = rig.board
        assert rig.machine.I2C(b.IMU_I2C).pins == (b.IMU_SCL, b.IMU_SDA)
        rig.machine.I2C.wire(b.IMU_SCL, b.IMU_SDA, b.IMU_ADDR, MPU6050Model(0))
        rig.send(STOOD, "imu")
        rig.boot(STOOD + 500)
    assert not rig.replies("! warning: no IMU")
    assert rig.replies("ok imu")[0] != "ok imu none"


def test_1_imu_wired_to_other_pins_is_not_reached():
    with BoardRig() as rig:
        rig.machine.I2C.wire("PB6", "PB9", 0x68, MPU6050Model(0))  # the old README's wiring
        rig.boot(1000)
    assert rig.replies("! warning: no IMU (no answer at 0x68)")


# ---- 3. safe mode is the boot menu: main.py does not read the button at boot ----------------

def test_3_the_button_is_a_stop_button_only_main_py_never_reads_it_at_boot():
    with BoardRig() as rig:
        rig.boot(STOOD)
        ev = rig.machine.EVENTS
    reads = [i for i, e in enumerate(ev) if e == ("pin_read", rig.board.BUTTON)]
    first_ping = next(i for i, e in enumerate(ev) if e[0] == "uart_write" and e[1] == rig.board.SERVO_UART)
    assert reads and reads[0] > first_ping  # read in the main loop only (the stop button)
    assert not any("safe mode" in line for line in rig.stdout)


def test_3_button_pressed_while_walking_stops():
    with BoardRig() as rig:
        rig.send(STOOD, "walk 2.5 0 0 3 30")
        rig.at(STOOD + 600, lambda: rig.machine.Pin.instances[rig.board.BUTTON].set_input(1))
        rig.boot(STOOD + 700)
    assert "ok stopping: finishing the step, feet down" in rig.replies("ok stop")


# ---- 5. Bluetooth output never blocks a tick ------------------------------------------------

def test_5_a_long_reply_at_9600_baud_does_not_delay_the_ticks():
    with BoardRig(board={"BT_BAUD": 9600}) as rig:
        rig.send(STOOD, "health")
        rig.send(STOOD + 100, "status")
        rig.boot(STOOD + 2500)
        late = rig.timer_late_us
    assert rig.replies("ok id ") and rig.replies("ok mode=")  # both replies came out...
    assert max(late) < 3000  # ...and no tick started more than 3 ms late (it was 400 ms)


def test_5_a_notice_from_the_tick_is_queued_not_written():
    with BoardRig(board={"BT_BAUD": 9600}) as rig:
        rig.send(STOOD, "walk 2.5 0 0 3 30 1")
        rig.boot(STOOD + 3000)
        ctl = rig.controller
    assert rig.replies("! walk done: 1 cycle")
    # the tick's own bus time (at most a goal+speed SYNC WRITE and a READ: 13.2 ms at 57600), no
    # 23 ms notice write on top
    assert ctl.worst_tick_us < 13200 + 1500


# ---- 6. reads never wait --------------------------------------------------------------------

def test_6_no_read_waits_for_more_bytes():
    with BoardRig(board={"BT_BAUD": 115200}) as rig:
        for k in range(5):
            rig.send(STOOD + 100 * k, "status")
        rig.boot(STOOD + 600)
        waited = {u.id: u.waited_us for u in rig.machine.UART.instances.values()}
    assert len(rig.replies("ok mode=")) == 5
    assert waited == {rig.board.SERVO_UART: 0, rig.board.BT_UART: 0}


# ---- 7. save: refused while moving; the watchdog survives the flash stalls ------------------

def test_7_save_refused_while_walking():
    with BoardRig() as rig:
        rig.send(STOOD, "walk 2.5 0 0 3 30")
        rig.send(STOOD + 300, "save")
        rig.boot(STOOD + 400)
    assert rig.replies("err save refused while moving (walk)")


def test_7_save_feeds_the_watchdog_through_the_longest_erases():
    m = None
    with BoardRig(wdt_factor=0.68, flash_stalls=True) as rig:  # the fastest IWDG: 5 s is 3.4 s
        m = rig.machine
        assert m.flashfs.ERASE_US[0] == m.flashfs.ERASE_US_MAX  # the slowest erase: 1.1 s
        rig.send(STOOD, "save")
        rig.boot(STOOD + 6000)
        erases = m.flashfs.ERASES[0]
    assert rig.wdt_reset_ms is None
    assert rig.replies("ok saved to calib.json") and erases >= 3
    # the watchdog's fastest period leaves room for one flash step (2 erases) between feeds
    assert rig.board.WDT_MS * m.wdt.FACTOR_MIN * 1000 > 2 * m.flashfs.ERASE_US_MAX + 500000


# ---- 8. after a watchdog reset the robot stays relaxed --------------------------------------

def test_8_after_a_watchdog_reset_no_stand_up_until_asked():
    with BoardRig(cause=3) as rig:  # machine.WDT_RESET
        assert rig.machine.WDT_RESET == 3
        rig.at(STOOD, lambda: rig.snapshot.append(rig.servo_torque()))
        rig.send(STOOD + 100, "torque on")
        rig.at(STOOD + 3400, lambda: rig.snapshot.append(rig.servo_torque()))
        rig.boot(STOOD + 3500)
    assert rig.replies("! watchdog reset: robot relaxed; send 'torque on' or 'stand'")
    assert not rig.replies("! torque on")
    assert rig.snapshot == [[0] * 12, [1] * 12]  # limp until asked, then standing
    assert rig.replies("ok torque on, standing up") and rig.replies("! standing")


def test_8_after_power_on_it_stands_up():
    with BoardRig() as rig:
        rig.boot(STOOD)
    assert rig.replies("! torque on, standing up") and rig.replies("! standing")
