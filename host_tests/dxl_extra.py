"""Test-side Dynamixel frames the firmware never sends (REG_WRITE, ACTION, RESET), on rx28's builders."""
import rx28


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
        buf[4] = rx28.REG_WRITE
        buf[n - 1] = rx28.checksum(buf, 2, n - 1)
    return n


def build_action(buf, sid=rx28.BROADCAST_ID):
    return _bare(buf, sid, rx28.ACTION) if rx28.in_range(sid, 0, rx28.BROADCAST_ID) else 0


def build_reset(buf, sid):
    # a broadcast factory reset would give all twelve servos id 1: refused
    return _bare(buf, sid, rx28.RESET) if rx28.in_range(sid, 0, rx28.MAX_ID) else 0
