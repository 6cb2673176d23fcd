"""Simulated RX-28 bus: servos decode only frames sent at the bit rate of their baud register."""
import rx28
from robot_config import RobotConfig
from tools.sim.servos import ServoBus, baud_register, hears

CFG = RobotConfig()


def bus():
    return ServoBus(CFG.servo_ids, CFG.centres)


def ping(sid):
    buf = bytearray(6)
    return bytes(buf[:rx28.build_ping(buf, sid)])


def write_u8(sid, addr, value):
    buf = bytearray(8)
    return bytes(buf[:rx28.build_write(buf, sid, addr, bytes([value]))])


def goal_frame(units):
    f = rx28.SyncPositionFrame(CFG.servo_ids)
    for n, u in enumerate(units):
        f.set(n, u, 0)
    return bytes(f.seal())


def test_factory_register_is_57600_and_1_is_1mbps():
    assert baud_register(57600) == 34 and baud_register(1000000) == 1
    assert hears(34, 57600) and hears(34, 57142) and not hears(34, 1000000)
    assert hears(1, 1000000) and not hears(1, 57600)
    assert hears(16, 115200) and not hears(16, 125000)  # -2.1 % is within a UART's tolerance


def test_frames_at_the_servos_rate_are_executed_at_another_rate_they_are_garbage():
    b = bus()
    assert b.receive(ping(1), 57600) == b"\xff\xff\x01\x02\x00\xfc"
    assert b.receive(ping(1), 1000000) == b""
    units = [500 + n for n in range(12)]
    rejected = b.frames_rejected
    b.receive(goal_frame(units), 1000000)
    assert b.goals() == [None] * 12 and b.frames_rejected == rejected + 1
    b.receive(goal_frame(units), 57600)
    assert b.goals() == units
    assert b.receive(ping(1)) != b""  # no rate given: not modelled, every servo hears


def test_a_baud_write_answers_at_the_old_rate_then_the_servo_listens_at_the_new_one():
    b = bus()
    reply = b.receive(write_u8(5, rx28.BAUD, 1), 57600)
    assert reply == b"\xff\xff\x05\x02\x00\xf8"
    assert b.bps(5) == 1000000 and b.bps(4) == 2000000 / 35
    assert b.receive(ping(5), 57600) == b"" and b.receive(ping(5), 1000000) != b""
    assert b.receive(ping(4), 1000000) == b"" and b.receive(ping(4), 57600) != b""
    # a SYNC WRITE at one rate moves only the servos listening at that rate
    b.receive(goal_frame([600] * 12), 1000000)
    moved = [sid for sid, g in zip(b.ids, b.goals()) if g == 600]
    assert moved == [5]


def test_a_servo_that_misses_the_change_stays_at_its_rate():
    b = bus()
    b.servos[7].keep_baud = True
    for sid in b.ids:
        b.receive(write_u8(sid, rx28.BAUD, 1), 57600)
    assert [sid for sid in b.ids if b.bps(sid) != 1000000] == [7]
    b.set_baud(57600)
    assert all(b.bps(sid) == 2000000 / 35 for sid in b.ids)
