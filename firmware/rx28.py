"""Dynamixel Protocol 1.0 for RX-28 servos: frame builders, status parser and a half-duplex Bus."""
from compat import const, ticks_us, ticks_diff

# Instructions
PING = const(0x01)
READ = const(0x02)
WRITE = const(0x03)
REG_WRITE = const(0x04)
ACTION = const(0x05)
RESET = const(0x06)
SYNC_WRITE = const(0x83)

BROADCAST_ID = const(0xFE)
MAX_ID = const(0xFD)  # highest id a servo can have (0xFE is broadcast)
MAX_PACKET = const(143)  # common safe limit for one packet, header and checksum included

# RX-28 control table (EEPROM 0..23, RAM 24..49)
MODEL_NUMBER = const(0)
ID = const(3)
BAUD = const(4)
RETURN_DELAY = const(5)
CW_LIMIT = const(6)
CCW_LIMIT = const(8)
TEMPERATURE_LIMIT = const(11)
MIN_VOLTAGE = const(12)
MAX_VOLTAGE = const(13)
MAX_TORQUE = const(14)
STATUS_RETURN_LEVEL = const(16)
ALARM_LED = const(17)
ALARM_SHUTDOWN = const(18)
TORQUE_ENABLE = const(24)
LED = const(25)
CW_COMPLIANCE_MARGIN = const(26)
CCW_COMPLIANCE_MARGIN = const(27)
CW_COMPLIANCE_SLOPE = const(28)
CCW_COMPLIANCE_SLOPE = const(29)
GOAL_POSITION = const(30)
MOVING_SPEED = const(32)
TORQUE_LIMIT = const(34)
PRESENT_POSITION = const(36)
PRESENT_SPEED = const(38)
PRESENT_LOAD = const(40)
PRESENT_VOLTAGE = const(42)
PRESENT_TEMPERATURE = const(43)
REGISTERED = const(44)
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
_ERROR_BITS = ((ERR_VOLTAGE, "voltage"), (ERR_ANGLE, "angle_limit"), (ERR_OVERHEAT, "overheat"),
               (ERR_RANGE, "range"), (ERR_CHECKSUM, "checksum"), (ERR_OVERLOAD, "overload"),
               (ERR_INSTRUCTION, "instruction"))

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
_NO_REPLY = (OK, 0, 0)
_TIMEOUT_RESULT = (TIMEOUT, 0, 0)
_BAD_ARG_RESULT = (BAD_ARG, 0, 0)


def error_names(err):
    names = []
    for bit, name in _ERROR_BITS:
        if err & bit:
            names.append(name)
    return names


def load_signed(raw):
    """Present load/speed (bit 10 = CW) as a signed value, negative = CW."""
    return -(raw & 0x3FF) if raw & 0x400 else raw & 0x3FF


def baud_bps(value):
    if not _in(value, 0, 254):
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


# ---- frame builders: fill buf in place, return the frame length (0 = refused) ----

def _in(v, lo, hi):
    return isinstance(v, int) and lo <= v <= hi


def _length(seq):
    try:
        return len(seq)
    except TypeError:
        return -1


def _bytes_ok(data, n):
    for i in range(n):
        if not _in(data[i], 0, 255):
            return False
    return True


def _ids_ok(ids, n):
    for i in range(n):
        if not _in(ids[i], 0, MAX_ID):
            return False
        for j in range(i):
            if ids[j] == ids[i]:
                return False
    return True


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
    if not _in(sid, 0, MAX_ID) or len(buf) < 6:
        return 0
    return _finish(buf, sid, PING, 0)


def build_read(buf, sid, addr, count):
    if not (_in(sid, 0, MAX_ID) and _in(addr, 0, 255) and _in(count, 1, MAX_PACKET - 6)):
        return 0
    if len(buf) < 8:
        return 0
    buf[5] = addr
    buf[6] = count
    return _finish(buf, sid, READ, 2)


def _build_write(buf, sid, inst, addr, data):
    n = _length(data)
    if not (_in(sid, 0, BROADCAST_ID) and _in(addr, 0, 255)) or n < 1:
        return 0
    if n + 7 > MAX_PACKET or len(buf) < n + 7 or not _bytes_ok(data, n):
        return 0
    buf[5] = addr
    for i in range(n):
        buf[6 + i] = data[i]
    return _finish(buf, sid, inst, n + 1)


def build_write(buf, sid, addr, data):
    return _build_write(buf, sid, WRITE, addr, data)


def build_reg_write(buf, sid, addr, data):
    return _build_write(buf, sid, REG_WRITE, addr, data)


def build_action(buf, sid=BROADCAST_ID):
    if not _in(sid, 0, BROADCAST_ID) or len(buf) < 6:
        return 0
    return _finish(buf, sid, ACTION, 0)


def build_reset(buf, sid):
    # a broadcast factory reset would give all twelve servos id 1: refused
    if not _in(sid, 0, MAX_ID) or len(buf) < 6:
        return 0
    return _finish(buf, sid, RESET, 0)


def build_sync_write(buf, addr, data_len, ids, data):
    count = _length(ids)
    if not (_in(addr, 0, 255) and _in(data_len, 1, 255)) or count < 1:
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
    """Preallocated SYNC WRITE of goal position + moving speed (address 30, 4 bytes per servo)."""

    def __init__(self, ids):
        n = _length(ids)
        if n < 1 or sync_write_len(n, 4) > MAX_PACKET or not _ids_ok(ids, n):
            raise ValueError("bad servo id list")
        self.ids = tuple(ids)
        self.count = n
        self.length = sync_write_len(n, 4)
        self.buf = bytearray(self.length)
        build_sync_write(self.buf, GOAL_POSITION, 4, self.ids, bytearray(4 * n))
        self._unset = (1 << n) - 1  # servos never set: their zeros must not reach the bus

    def set(self, index, position, speed):
        if not (_in(index, 0, self.count - 1) and _in(position, 0, POSITION_MAX)
                and _in(speed, 0, SPEED_MAX)):
            return False
        b = self.buf
        o = 8 + 5 * index
        b[o] = position & 0xFF
        b[o + 1] = position >> 8
        b[o + 2] = speed & 0xFF
        b[o + 3] = speed >> 8
        self._unset &= ~(1 << index)
        return True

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
        if not _in(index, 0, self.count - 1):
            return -1
        o = 8 + 5 * index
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
        return (SERVO_ERROR if err else OK, err, np)
    if seen & _TRUNC:
        return (TRUNCATED, 0, 0)
    if seen & _OTHER and not seen & _BAD:
        return (WRONG_ID, 0, 0)
    return (CORRUPT, 0, 0)


# ---- the bus: UART + MAX485 direction pin ----

class Bus:
    """Half-duplex RS-485 servo bus; the UART and the direction pin are injected."""

    def __init__(self, uart, de_pin, baud=57600, return_delay_us=500, flush_before_release=False):
        self.uart = uart
        self.de = de_pin
        self.baud = baud
        self.return_delay_us = return_delay_us
        self.flush_before_release = flush_before_release
        self.tx = bytearray(MAX_PACKET)
        self.rx = bytearray(2 * MAX_PACKET)  # room for our own echo plus the longest reply
        self._rxmv = memoryview(self.rx)
        self.params = bytearray(MAX_PACKET)
        self._b1 = bytearray(1)
        self._b2 = bytearray(2)
        self.rx_len = 0  # bytes received by the last transact, the reply starting at rx_start
        self.rx_start = 0
        self.last_error = 0  # error byte of the last reply
        self.frames_sent = 0
        self.timeouts = 0
        self.corrupt = 0
        self.wrong_ids = 0
        self.echoes = 0
        de_pin.value(0)

    def send(self, frame, n=-1):
        """Transmit frame[:n] (all of it by default) with the driver enabled; returns n."""
        if frame is None:
            return 0
        if n < 0:
            n = len(frame)
        if n == 0 or n > len(frame):
            return 0
        self.de.value(1)
        try:
            # a whole frame (the hot path) goes out as is: no slice, no allocation
            self.uart.write(frame if n == len(frame) else memoryview(frame)[:n])
            if self.flush_before_release:
                self.uart.flush()
        finally:
            self.de.value(0)  # a stuck driver would silence the whole bus
        self.frames_sent += 1
        return n

    def write_sync(self, frame):
        """Send a SyncPositionFrame (0 if it is not complete yet)."""
        return self.send(frame.seal())

    def drain(self):
        u = self.uart
        while u.any():
            if not u.readinto(self.rx):
                break

    def transact(self, frame, n, expected_id, nparams):
        """Send, then wait for expected_id's status with nparams params -> (code, error, nparams)."""
        if expected_id == BROADCAST_ID or (n > 2 and frame[2] == BROADCAST_ID):
            return _NO_REPLY if self.send(frame, n) else _BAD_ARG_RESULT
        self.drain()
        if not self.send(frame, n):
            return _BAD_ARG_RESULT
        res = self._receive(frame, n, expected_id, nparams)
        c = res[0]
        if c == OK or c == SERVO_ERROR:
            self.last_error = res[1]
        elif c == TIMEOUT:
            self.timeouts += 1
        elif c == WRONG_ID:
            self.wrong_ids += 1
        else:
            self.corrupt += 1
        return res

    def _receive(self, frame, n, sid, nparams):
        u = self.uart
        rx = self.rx
        got = 0
        skip = 0
        echo = True  # the bytes so far may still be our own frame coming back
        res = _TIMEOUT_RESULT
        limit = reply_timeout_us(nparams, self.baud, self.return_delay_us)
        t0 = ticks_us()
        while ticks_diff(ticks_us(), t0) < limit and got < len(rx):
            k = u.any()
            if not k:
                continue
            if k > len(rx) - got:
                k = len(rx) - got
            r = u.readinto(self._rxmv[got:got + k])
            if not r:
                continue
            got += r
            if echo:
                e = 0  # a glitch byte from the driver switching may precede the echo
                while e < got and rx[e] != 0xFF:
                    e += 1
                m = got - e if got - e < n else n
                i = 0
                while i < m and rx[e + i] == frame[i]:
                    i += 1
                if i < m:
                    echo = False
                elif m == n:
                    echo = False
                    skip = e + n
                    self.echoes += 1
                else:
                    continue
            res = parse_status(rx, got, sid, self.params, skip)
            if res[0] == OK or res[0] == SERVO_ERROR:
                if res[2] != nparams:
                    res = (CORRUPT, res[1], res[2])
                break
        self.rx_len = got
        self.rx_start = skip
        if echo and got:  # only a fragment of our own frame came back
            res = parse_status(rx, got, sid, None)
        return res

    # ---- helpers: (code, value) for reads (value -1 when nothing was read), (code, error) for writes

    def _read(self, sid, addr, count):
        n = build_read(self.tx, sid, addr, count)
        if not n:
            return BAD_ARG
        return self.transact(self.tx, n, sid, count)[0]

    def read_u8(self, sid, addr):
        c = self._read(sid, addr, 1)
        return c, (self.params[0] if c == OK or c == SERVO_ERROR else -1)

    def read_u16(self, sid, addr):
        c = self._read(sid, addr, 2)
        p = self.params
        return c, (p[0] | (p[1] << 8) if c == OK or c == SERVO_ERROR else -1)

    def _write(self, sid, addr, data):
        n = build_write(self.tx, sid, addr, data)
        if not n:
            return BAD_ARG, 0
        r = self.transact(self.tx, n, sid, 0)
        return r[0], r[1]

    def write_u8(self, sid, addr, value):
        if not _in(value, 0, 255):
            return BAD_ARG, 0
        self._b1[0] = value
        return self._write(sid, addr, self._b1)

    def write_u16(self, sid, addr, value):
        if not _in(value, 0, 0xFFFF):
            return BAD_ARG, 0
        self._b2[0] = value & 0xFF
        self._b2[1] = value >> 8
        return self._write(sid, addr, self._b2)

    def torque_all(self, on):
        return self.write_u8(BROADCAST_ID, TORQUE_ENABLE, 1 if on else 0)

    def ping(self, sid):
        """PING, then READ the model number -> (code, model)."""
        n = build_ping(self.tx, sid)
        if not n:
            return BAD_ARG, -1
        c = self.transact(self.tx, n, sid, 0)[0]
        if c != OK and c != SERVO_ERROR:
            return c, -1
        return self.read_u16(sid, MODEL_NUMBER)

    def scan(self, first=1, last=12):
        found = []
        for sid in range(max(first, 0), min(last, MAX_ID) + 1):
            c, model = self.ping(sid)
            if c == OK or c == SERVO_ERROR:
                found.append((sid, model))
        return found

    def read_position(self, sid):
        return self.read_u16(sid, PRESENT_POSITION)

    def read_voltage(self, sid):
        return self.read_u8(sid, PRESENT_VOLTAGE)

    def read_temperature(self, sid):
        return self.read_u8(sid, PRESENT_TEMPERATURE)

    def read_load(self, sid):
        return self.read_u16(sid, PRESENT_LOAD)

    def read_moving(self, sid):
        return self.read_u8(sid, MOVING)

    def set_id(self, sid, new_id):
        # never by broadcast: every servo on the bus would take the same id
        if not (_in(sid, 0, MAX_ID) and _in(new_id, 0, MAX_ID)):
            return BAD_ARG, 0
        c, err = self.write_u8(sid, ID, new_id)
        if c == WRONG_ID:  # the status may already carry the new id
            r = parse_status(self.rx, self.rx_len, new_id, None, self.rx_start)
            if r[0] == OK or r[0] == SERVO_ERROR:
                self.wrong_ids -= 1
                c, err = r[0], r[1]
        return c, err

    def set_baud_register(self, sid, value):
        """Change the servo's baud (register 4); reconfigure the UART and self.baud afterwards."""
        if not _in(value, 0, 254):
            return BAD_ARG, 0
        return self.write_u8(sid, BAUD, value)
