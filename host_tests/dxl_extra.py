"""Test-side Dynamixel: frames the firmware never sends (REG_WRITE, ACTION, RESET) on rx28's builders; error bit names."""
import rx28

REG_WRITE = 0x04
ACTION = 0x05
RESET = 0x06
_ERROR_BITS = ((rx28.ERR_VOLTAGE, "voltage"), (rx28.ERR_ANGLE, "angle_limit"), (rx28.ERR_OVERHEAT, "overheat"),
               (rx28.ERR_RANGE, "range"), (rx28.ERR_CHECKSUM, "checksum"), (rx28.ERR_OVERLOAD, "overload"),
               (rx28.ERR_INSTRUCTION, "instruction"))


def error_names(err):
    names = []
    for bit, name in _ERROR_BITS:
        if err & bit:
            names.append(name)
    return names


def _bare(buf, sid, inst):
    """A frame without parameters."""
    if len(buf) < 6:
        return 0
    buf[0:5] = bytes((0xFF, 0xFF, sid, 2, inst))
    buf[5] = rx28.checksum(buf, 2, 5)
    return 6


def build_reg_write(buf, sid, addr, data):
    """A WRITE frame with the REG_WRITE instruction (the servo holds it until ACTION)."""
    n = rx28.build_write(buf, sid, addr, data)
    if n:
        buf[4] = REG_WRITE
        buf[n - 1] = rx28.checksum(buf, 2, n - 1)
    return n


def build_action(buf, sid=rx28.BROADCAST_ID):
    return _bare(buf, sid, ACTION) if rx28.in_range(sid, 0, rx28.BROADCAST_ID) else 0


def build_reset(buf, sid):
    # a broadcast factory reset would give all twelve servos id 1: refused
    return _bare(buf, sid, RESET) if rx28.in_range(sid, 0, rx28.MAX_ID) else 0
