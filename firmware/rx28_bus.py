"""RX-28 servo bus transport: a half-duplex UART with the MAX485 direction pin, over the rx28 protocol.

The one owner of the bus. The soft timer may run the tick at any bytecode boundary of main-loop
code, inside a transaction too: while one runs (`held`) the tick's frame and health READ are
skipped and a broadcast it sends (torque off after a fall) goes out when the transaction ends.
Every transaction first waits out the reply to the tick's pending READ, which would collide."""
from compat import ticks_us, ticks_diff
from rx28 import (BAD_ARG, BROADCAST_ID, CORRUPT, ID, MAX_ID, MAX_PACKET, MODEL_NUMBER, OK,
                  PRESENT_POSITION, SERVO_ERROR, TIMEOUT, TORQUE_ENABLE, WRONG_ID, build_ping,
                  build_read, build_write, in_range, parse_status, reply_timeout_us)

_NO_REPLY = (OK, 0, 0)
_TIMEOUT_RESULT = (TIMEOUT, 0, 0)
_BAD_ARG_RESULT = (BAD_ARG, 0, 0)


def _echo_end(rx, got, frame, n):
    """Index just past our own frame[:n] coming back at the start of rx[:got] (after glitch
    bytes from the driver switching), else 0."""
    e = 0
    while e < got and rx[e] != 0xFF:
        e += 1
    if got - e < n:
        return 0
    for i in range(n):
        if rx[e + i] != frame[i]:
            return 0
    return e + n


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
        self._head = self._rxmv  # rx[:_head_n], kept: a health reply of the same length reuses it
        self._head_n = len(self.rx)
        self.params = bytearray(MAX_PACKET)
        self._req = bytearray(8)  # the READ of request(): kept to tell its echo from a reply
        self._pending = -1        # id whose reply collect() picks up, -1: none
        self._pending_n = 0
        self.held = 0             # 1 while a transaction owns the bus
        self._later = bytearray(16)  # a broadcast the tick built meanwhile (not in tx: in use), sent at the end
        self._later_n = 0
        self.skipped = 0          # tick frames and reads skipped while a transaction held the bus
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
        """Transmit frame[:n] (all of it by default) with the driver enabled; returns n (0 and
        nothing sent while a transaction holds the bus: the tick sends again next period)."""
        if self.held:
            self.skipped += 1
            return 0
        return self._send(frame, n)

    def _send(self, frame, n=-1):
        if frame is None:
            return 0
        if n < 0:
            n = len(frame)
        if n == 0 or n > len(frame):
            return 0
        # a whole frame (the hot path) goes out as is: no slice, no allocation
        self._drive(frame if n == len(frame) else memoryview(frame)[:n])
        self.frames_sent += 1
        return n

    def _drive(self, data):
        # (its own small frame: with the try in _send, the tick's calls had heap-allocated frames)
        self.de.value(1)
        try:
            self.uart.write(data)
            if self.flush_before_release:
                self.uart.flush()
        finally:
            self.de.value(0)  # a stuck driver would silence the whole bus

    def drain(self):
        # readinto without the count waits timeout_char (2 ms) after the last byte: always pass it
        u, rx = self.uart, self.rx
        k = u.any()
        while k:
            if k > len(rx):
                k = len(rx)
            if not u.readinto(self._rxmv[:k], k):
                break
            k = u.any()

    def transact(self, frame, n, expected_id, nparams):
        """Send, then wait for expected_id's status with nparams params -> (code, error, nparams)."""
        broadcast = expected_id == BROADCAST_ID or (n > 2 and frame[2] == BROADCAST_ID)
        if self.held:  # the tick, inside a main-loop transaction
            if broadcast and frame is self._later:
                self._later_n = n
                return _NO_REPLY
            self.skipped += 1
            return _BAD_ARG_RESULT
        self.held = 1
        try:
            self._settle()
            if broadcast:
                return _NO_REPLY if self._send(frame, n) else _BAD_ARG_RESULT
            self.drain()
            if not self._send(frame, n):
                return _BAD_ARG_RESULT
            res = self._receive(frame, n, expected_id, nparams)
            self._count(res[0], res[1])
            return res
        finally:
            if self._later_n:  # still held: a tick now cannot slip its READ in before it
                n, self._later_n = self._later_n, 0
                self._send(self._later, n)
            self.held = 0

    def _settle(self):
        """Wait out the reply to the pending request() (it is drained away: collect() says None)."""
        if self._pending < 0:
            return
        self._pending = -1
        u, rx = self.uart, self.rx
        want = 6 + self._pending_n
        limit = reply_timeout_us(self._pending_n, self.baud, self.return_delay_us)
        got = 0
        t0 = ticks_us()  # the reply is due within limit of the request: of now, at the latest
        while ticks_diff(ticks_us(), t0) < limit and got < len(rx):
            k = u.any()
            if k:
                if k > len(rx) - got:
                    k = len(rx) - got
                got += u.readinto(self._rxmv[got:got + k], k) or 0
                if got - _echo_end(rx, got, self._req, 8) >= want:
                    return

    def _count(self, c, err):
        if c == OK or c == SERVO_ERROR:
            self.last_error = err
        elif c == TIMEOUT:
            self.timeouts += 1
        elif c == WRONG_ID:
            self.wrong_ids += 1
        else:
            self.corrupt += 1

    def request(self, sid, addr, count):
        """Send a READ and return at once (no waiting on the bus) -> False if refused.

        The servo answers within its return delay plus the reply's wire time (about 2 ms at
        57600 baud); collect() picks the reply up later, at the next control tick."""
        if self.held:
            self.skipped += 1
            return False
        n = build_read(self._req, sid, addr, count)
        if not n:
            return False
        self.drain()
        self._send(self._req, n)
        self._pending = sid
        self._pending_n = count
        return True

    def collect(self):
        """Result code of the last request() from the bytes already received, params in
        self.params; TIMEOUT when nothing came (a silent servo costs one look); None when no
        request is pending (none made, or another transaction drained its reply)."""
        sid = self._pending
        if sid < 0 or self.held:
            return None
        self._pending = -1
        u, rx = self.uart, self.rx
        k = u.any()
        got = 0
        if k:
            if k > len(rx):
                k = len(rx)
            if k != self._head_n:  # (a new slice allocates: the tick's replies are all one length)
                self._head = self._rxmv[:k]
                self._head_n = k
            got = u.readinto(self._head, k) or 0
        skip = _echo_end(rx, got, self._req, 8)
        res = parse_status(rx, got, sid, self.params, skip)
        c = res[0]
        if (c == OK or c == SERVO_ERROR) and res[2] != self._pending_n:
            c = CORRUPT
        self._count(c, res[1])
        return c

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
            r = u.readinto(self._rxmv[got:got + k], k)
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

    def read(self, sid, addr, count):
        """READ count bytes from addr -> result code; the bytes are in self.params, the
        servo's error byte in self.last_error."""
        if self.held:  # tx is the transaction's under way
            self.skipped += 1
            return BAD_ARG
        n = build_read(self.tx, sid, addr, count)
        if not n:
            return BAD_ARG
        return self.transact(self.tx, n, sid, count)[0]

    def read_u8(self, sid, addr):
        c = self.read(sid, addr, 1)
        return c, (self.params[0] if c == OK or c == SERVO_ERROR else -1)

    def read_u16(self, sid, addr):
        c = self.read(sid, addr, 2)
        p = self.params
        return c, (p[0] | (p[1] << 8) if c == OK or c == SERVO_ERROR else -1)

    def _write(self, sid, addr, data):
        if self.held and sid != BROADCAST_ID:
            self.skipped += 1
            return BAD_ARG, 0
        buf = self._later if self.held else self.tx  # tx is the transaction's under way
        n = build_write(buf, sid, addr, data)
        if not n:
            return BAD_ARG, 0
        r = self.transact(buf, n, sid, 0)
        return r[0], r[1]

    def write_u8(self, sid, addr, value):
        if not in_range(value, 0, 255):
            return BAD_ARG, 0
        self._b1[0] = value
        return self._write(sid, addr, self._b1)

    def write_u16(self, sid, addr, value):
        if not in_range(value, 0, 0xFFFF):
            return BAD_ARG, 0
        self._b2[0] = value & 0xFF
        self._b2[1] = value >> 8
        return self._write(sid, addr, self._b2)

    def torque_all(self, on):
        return self.write_u8(BROADCAST_ID, TORQUE_ENABLE, 1 if on else 0)

    def ping(self, sid):
        """PING, then READ the model number -> (code, model)."""
        if self.held:
            self.skipped += 1
            return BAD_ARG, -1
        n = build_ping(self.tx, sid)
        if not n:
            return BAD_ARG, -1
        c = self.transact(self.tx, n, sid, 0)[0]
        if c != OK and c != SERVO_ERROR:
            return c, -1
        return self.read_u16(sid, MODEL_NUMBER)

    def read_position(self, sid):
        return self.read_u16(sid, PRESENT_POSITION)

    def set_id(self, sid, new_id):
        # never by broadcast: every servo on the bus would take the same id
        if not (in_range(sid, 0, MAX_ID) and in_range(new_id, 0, MAX_ID)):
            return BAD_ARG, 0
        c, err = self.write_u8(sid, ID, new_id)
        if c == WRONG_ID:  # the status may already carry the new id
            r = parse_status(self.rx, self.rx_len, new_id, None, self.rx_start)
            if r[0] == OK or r[0] == SERVO_ERROR:
                self.wrong_ids -= 1
                c, err = r[0], r[1]
        return c, err
