"""Dynamixel Protocol 1.0 for RX-28 servos, pure: frame builders into given buffers, the status parser.

The transport (UART + MAX485 direction pin) is rx28_bus.Bus."""
from compat import const

# Instructions
PING = const(0x01)
READ = const(0x02)
WRITE = const(0x03)
SYNC_WRITE = const(0x83)

BROADCAST_ID = const(0xFE)
MAX_ID = const(0xFD)  # highest id a servo can have (0xFE is broadcast)
MAX_PACKET = const(143)  # common safe limit for one packet, header and checksum included

# RX-28 control table addresses in use (EEPROM 0..23, RAM 24..49; the rest: the RX-28 manual)
MODEL_NUMBER = const(0)
ID = const(3)
BAUD = const(4)
RETURN_DELAY = const(5)
MIN_VOLTAGE = const(12)
TORQUE_ENABLE = const(24)
LED = const(25)
GOAL_POSITION = const(30)
MOVING_SPEED = const(32)
TORQUE_LIMIT = const(34)
PRESENT_POSITION = const(36)
PRESENT_SPEED = const(38)
PRESENT_LOAD = const(40)
PRESENT_VOLTAGE = const(42)
PRESENT_TEMPERATURE = const(43)
MOVING = const(46)
LOCK = const(47)
PUNCH = const(48)

POSITION_MAX = const(1023)
SPEED_MAX = const(1023)

# Status error bits
ERR_VOLTAGE = const(1)
ERR_ANGLE = const(2)
ERR_OVERHEAT = const(4)
ERR_RANGE = const(8)
ERR_CHECKSUM = const(16)
ERR_OVERLOAD = const(32)
ERR_INSTRUCTION = const(64)

# Result codes of parse_status, Bus.transact and the Bus helpers
OK = const(0)
TIMEOUT = const(1)
TRUNCATED = const(2)
CORRUPT = const(3)
WRONG_ID = const(4)
SERVO_ERROR = const(5)  # a valid reply whose error byte is non-zero (params still parsed)
BAD_ARG = const(6)  # refused before anything was sent
RESULT_NAMES = ("ok", "timeout", "truncated", "corrupt", "wrong_id", "servo_error", "bad_arg")

REPLY_MARGIN_US = const(2000)  # servo processing and UART/scheduling slack on top of wire time

_TRUNC = const(1)
_BAD = const(2)
_OTHER = const(4)
_TIMEOUT_RESULT = (TIMEOUT, 0, 0)
_OK_RESULTS = tuple((OK, 0, n) for n in range(9))  # parse_status of an error-free reply of n params


def load_signed(raw):
    """Present load/speed (bit 10 = CW) as a signed value, negative = CW."""
    return -(raw & 0x3FF) if raw & 0x400 else raw & 0x3FF


def baud_bps(value):
    if not in_range(value, 0, 254):
        return 0
    return 2000000 / (value + 1)


def baud_register(bps):
    """Register value whose bit rate is nearest to bps (-1 for bps <= 0)."""
    if bps <= 0:
        return -1
    best = 0
    v = int(2000000 / bps) - 1
    for c in (v, v + 1):
        c = 0 if c < 0 else (254 if c > 254 else c)
        if abs(baud_bps(c) - bps) < abs(baud_bps(best) - bps):
            best = c
    return best


def sync_write_len(n_servos, data_len):
    return 4 + 4 + (data_len + 1) * n_servos


def wire_us(nbytes, baud):
    """Time on the wire, rounded up: 10 bits (start, 8 data, stop) per byte."""
    return int((nbytes * 10000000 + baud - 1) // baud)


def reply_timeout_us(nparams, baud, return_delay_us):
    return wire_us(6 + nparams, baud) + return_delay_us + REPLY_MARGIN_US


def in_range(v, lo, hi):
    """v is an int within lo..hi."""
    return isinstance(v, int) and lo <= v <= hi


def _length(seq):
    try:
        return len(seq)
    except TypeError:
        return -1


def _bytes_ok(data, n):
    for i in range(n):
        if not in_range(data[i], 0, 255):
            return False
    return True


def _ids_ok(ids, n):
    for i in range(n):
        if not in_range(ids[i], 0, MAX_ID):
            return False
        for j in range(i):
            if ids[j] == ids[i]:
                return False
    return True


# ---- frame builders: fill buf in place, return the frame length (0 = refused) ----

def checksum(buf, start, end):
    s = 0
    for i in range(start, end):
        s += buf[i]
    return ~s & 0xFF


def _finish(buf, sid, inst, nparams):
    # the nparams parameters are already at buf[5:]
    total = nparams + 6
    buf[0] = 0xFF
    buf[1] = 0xFF
    buf[2] = sid
    buf[3] = nparams + 2
    buf[4] = inst
    buf[total - 1] = checksum(buf, 2, total - 1)
    return total


def build_ping(buf, sid):
    # never broadcast a PING: every servo answers at once and the replies collide
    if not in_range(sid, 0, MAX_ID) or len(buf) < 6:
        return 0
    return _finish(buf, sid, PING, 0)


def build_read(buf, sid, addr, count):
    if not (in_range(sid, 0, MAX_ID) and in_range(addr, 0, 255) and in_range(count, 1, MAX_PACKET - 6)):
        return 0
    if len(buf) < 8:
        return 0
    buf[5] = addr
    buf[6] = count
    return _finish(buf, sid, READ, 2)


def build_write(buf, sid, addr, data):
    n = _length(data)
    if not (in_range(sid, 0, BROADCAST_ID) and in_range(addr, 0, 255)) or n < 1:
        return 0
    if n + 7 > MAX_PACKET or len(buf) < n + 7 or not _bytes_ok(data, n):
        return 0
    buf[5] = addr
    for i in range(n):
        buf[6 + i] = data[i]
    return _finish(buf, sid, WRITE, n + 1)


def build_sync_write(buf, addr, data_len, ids, data):
    count = _length(ids)
    if not (in_range(addr, 0, 255) and in_range(data_len, 1, 255)) or count < 1:
        return 0
    total = sync_write_len(count, data_len)
    if total > MAX_PACKET or len(buf) < total or _length(data) != count * data_len:
        return 0
    if not (_ids_ok(ids, count) and _bytes_ok(data, count * data_len)):
        return 0
    buf[5] = addr
    buf[6] = data_len
    o = 7
    for k in range(count):
        buf[o] = ids[k]
        for j in range(data_len):
            buf[o + 1 + j] = data[k * data_len + j]
        o += data_len + 1
    return _finish(buf, BROADCAST_ID, SYNC_WRITE, total - 6)


class SyncPositionFrame:
    """Preallocated SYNC WRITE from address 30: goal position + moving speed (4 bytes per servo,
    68 bytes for 12) or, with speed=False, goal position only (2 bytes per servo, 44 bytes)."""

    def __init__(self, ids, speed=True):
        n = _length(ids)
        self.width = 4 if speed else 2
        if n < 1 or sync_write_len(n, self.width) > MAX_PACKET or not _ids_ok(ids, n):
            raise ValueError("bad servo id list")
        self.ids = tuple(ids)
        self.count = n
        self.length = sync_write_len(n, self.width)
        self.buf = bytearray(self.length)
        build_sync_write(self.buf, GOAL_POSITION, self.width, self.ids, bytearray(self.width * n))
        self._unset = (1 << n) - 1  # servos never set: their zeros must not reach the bus
        self._fixed = ~checksum(self.buf, 2, self.length - 1) & 0xFF  # sum of the non-data bytes (mod 256)

    def set(self, index, position, speed=0):
        """Servo index's goal (and moving speed, in a frame that carries it) -> False if refused."""
        if not (in_range(index, 0, self.count - 1) and in_range(position, 0, POSITION_MAX)
                and in_range(speed, 0, SPEED_MAX)):
            return False
        b = self.buf
        o = 8 + (self.width + 1) * index
        b[o] = position & 0xFF
        b[o + 1] = position >> 8
        if self.width == 4:
            b[o + 2] = speed & 0xFF
            b[o + 3] = speed >> 8
        self._unset &= ~(1 << index)
        return True

    def fill(self, positions, speeds):
        """set(n, positions[n], speeds[n]) for every servo, then seal() -> the frame or None.
        (The tick's way: no call per servo, the checksum summed from the values written.)"""
        b, step, total = self.buf, self.width + 1, self._fixed  # (4 names at once: a tuple)
        o = 8
        refused = False
        for n in range(self.count):
            p = positions[n]
            v = speeds[n]
            if isinstance(p, int) and 0 <= p <= POSITION_MAX and isinstance(v, int) and 0 <= v <= SPEED_MAX:
                b[o] = p & 0xFF
                b[o + 1] = p >> 8
                total += (p & 0xFF) + (p >> 8)
                if step == 5:
                    b[o + 2] = v & 0xFF
                    b[o + 3] = v >> 8
                    total += (v & 0xFF) + (v >> 8)
                self._unset &= ~(1 << n)
            else:
                refused = True  # its old bytes stay: seal() sums the buffer
            o += step
        if refused or self._unset:
            return self.seal()
        b[self.length - 1] = ~total & 0xFF
        return b

    def complete(self):
        return self._unset == 0

    def seal(self):
        """The frame with its checksum, or None while some servo was never set."""
        if self._unset:
            return None
        end = self.length - 1
        self.buf[end] = checksum(self.buf, 2, end)
        return self.buf

    def position(self, index):
        if not in_range(index, 0, self.count - 1):
            return -1
        o = 8 + (self.width + 1) * index
        return self.buf[o] | (self.buf[o + 1] << 8)


# ---- status parsing ----

def parse_status(data, n, expected_id, params_out, start=0):
    """First valid status packet from expected_id in data[start:n] -> (code, error, nparams).

    Params are copied into params_out (as many as fit). Never raises on any bytes.
    """
    if n > len(data):
        n = len(data)
    i = start if start > 0 else 0
    if i >= n:
        return _TIMEOUT_RESULT
    seen = 0
    while i < n:
        if data[i] != 0xFF:
            i += 1
            continue
        if i + 1 < n and data[i + 1] != 0xFF:
            i += 1
            continue
        if i + 3 >= n:  # a header may be starting at the very end
            seen |= _TRUNC
            i += 1
            continue
        sid = data[i + 2]
        ln = data[i + 3]
        if sid == 0xFF:  # FF FF FF: the header starts one byte later
            i += 1
            continue
        if sid > MAX_ID or ln < 2 or ln + 4 > MAX_PACKET:
            seen |= _BAD
            i += 1
            continue
        end = i + ln + 4
        if end > n:
            seen |= _TRUNC
            i += 1  # keep looking: a fake header in noise can hide a complete packet
            continue
        err = data[i + 4]
        if err & 0x80 or checksum(data, i + 2, end - 1) != data[end - 1]:
            seen |= _BAD
            i += 1
            continue
        if sid != expected_id:
            seen |= _OTHER
            i = end
            continue
        np = ln - 2
        if params_out is not None:
            m = np if np < len(params_out) else len(params_out)
            for k in range(m):
                params_out[k] = data[i + 5 + k]
        if not err and np < len(_OK_RESULTS):
            return _OK_RESULTS[np]  # (no tuple built: the tick's health read parses one a period)
        return (SERVO_ERROR if err else OK, err, np)
    if seen & _TRUNC:
        return (TRUNCATED, 0, 0)
    if seen & _OTHER and not seen & _BAD:
        return (WRONG_ID, 0, 0)
    return (CORRUPT, 0, 0)
