"""A simulated bus of RX-28 servos: parses the real instruction packets, keeps control tables, replies."""
import random

BROADCAST = 0xFE
PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE = 1, 2, 3, 4, 5, 6, 0x83
BAUD, GOAL, SPEED, TORQUE_ENABLE, TORQUE_LIMIT = 4, 30, 32, 24, 34
PRESENT_POSITION, PRESENT_SPEED, PRESENT_LOAD, VOLTAGE, TEMPERATURE, MOVING = 36, 38, 40, 42, 43, 46
ERR_VOLTAGE, ERR_ANGLE, ERR_OVERHEAT, ERR_RANGE, ERR_CHECKSUM, ERR_OVERLOAD, ERR_INSTRUCTION = (
    1, 2, 4, 8, 16, 32, 64)
READ_ONLY_FROM = 36  # present values and status: the servo owns them
BAUD_TOLERANCE = 0.03  # a UART decodes bytes whose bit rate is within 3 % of its own


def baud_bps(value):
    """RX-28 baud register -> bit rate."""
    return 2000000 / (value + 1)


def baud_register(bps):
    """The baud register value nearest to bps."""
    return max(0, min(254, int(round(2000000 / bps - 1))))


def hears(register, bps):
    """True when a servo whose baud register is `register` decodes bytes sent at bps."""
    own = baud_bps(register)
    return abs(bps - own) <= BAUD_TOLERANCE * own


def checksum(body):
    return (~sum(body)) & 0xFF


def status_packet(sid, err, params=b""):
    body = bytes([sid, len(params) + 2, err]) + bytes(params)
    return b"\xff\xff" + body + bytes([checksum(body)])


COLLISION_SKEW_BITS = 3  # each further servo that shares an ID starts its reply this much later


def collide(replies, skew=COLLISION_SKEW_BITS):
    """What the UART decodes when several servos answer at once (they share an ID).

    RS-485 contention modelled as a wired AND of the servos' bit streams (start bit 0, 8 data
    bits LSB first, stop bit 1; the line idles at 1), each reply `skew` bits behind the one
    before (the servos' return delays are timed by their own clocks), decoded back into bytes
    as a UART does: a frame whose stop bit reads 0 is a framing error and is dropped."""
    if len(replies) < 2:
        return replies[0] if replies else b""
    streams = []
    for k, r in enumerate(replies):
        bits = [1] * (k * skew)
        for b in r:
            bits += [0] + [(b >> i) & 1 for i in range(8)] + [1]
        streams.append(bits)
    n = max(len(b) for b in streams)
    line = [min(b[i] if i < len(b) else 1 for b in streams) for i in range(n)]
    out, i = bytearray(), 0
    while i + 10 <= n:
        if line[i]:
            i += 1
            continue
        if line[i + 9]:
            out.append(sum(line[i + 1 + j] << j for j in range(8)))
        i += 10
    return bytes(out)


def wired_uart(uart_class, servo_uart, receive):
    """A subclass of the stub machine's UART whose servo UART (id servo_uart) is answered by
    receive(data, baud): the simulated servos hooked to the port main.py opens."""
    class WiredUART(uart_class):
        def __init__(self, id, *a, **kw):
            uart_class.__init__(self, id, *a, **kw)
            if id == servo_uart:
                self.peer = lambda data: receive(data, self.baudrate)
    return WiredUART


class SimServo:
    """One RX-28's control table (factory defaults) and its true calibration."""

    def __init__(self, sid, true_centre):
        t = bytearray(50)
        t[0], t[1], t[2], t[3], t[4], t[5] = 28, 0, 24, sid, 34, 250
        t[8], t[9] = 0xFF, 0x03           # CCW angle limit 1023
        t[11], t[12], t[13] = 80, 60, 190  # temperature limit, voltage limits
        t[14], t[15], t[16], t[17], t[18] = 0xFF, 0x03, 2, 36, 36
        t[26], t[27], t[28], t[29] = 1, 1, 32, 32
        t[34], t[35] = 0xFF, 0x03          # torque limit = max torque
        t[42], t[43] = 148, 35             # 14.8 V, 35 C
        t[48] = 32
        self.t = t
        self.sid = sid
        self.true_centre = true_centre
        self.forced_error = 0  # error bits a test or script imposes (e.g. overload)
        self.keep_baud = False  # a test or script: this servo misses writes to its baud register
        self.silent = False     # cut off the bus (`@servo ID silent`): it hears and says nothing
        self.goal = None  # last goal position received
        self.registered = None

    def u16(self, addr):
        return self.t[addr] | (self.t[addr + 1] << 8)

    def set_u16(self, addr, value):
        self.t[addr] = value & 0xFF
        self.t[addr + 1] = (value >> 8) & 0xFF

    def error_bits(self):
        """The status error byte; an alarm-shutdown bit also zeroes the torque limit."""
        t, err = self.t, self.forced_error
        if not t[12] <= t[VOLTAGE] <= t[13]:
            err |= ERR_VOLTAGE
        if t[TEMPERATURE] > t[11]:
            err |= ERR_OVERHEAT
        if err & t[18]:
            self.set_u16(TORQUE_LIMIT, 0)
        return err

    def write(self, addr, data):
        """Apply a WRITE; returns the error bits for the status packet."""
        if addr + len(data) > len(self.t):
            return ERR_RANGE
        if addr <= GOAL < addr + len(data) and addr + len(data) >= GOAL + 2:
            goal = data[GOAL - addr] | (data[GOAL - addr + 1] << 8)
            if goal > 1023:
                return ERR_RANGE
        for i, b in enumerate(data):
            if addr + i == BAUD and self.keep_baud:
                continue
            if addr + i < READ_ONLY_FROM or addr + i in (44, 47, 48, 49):
                self.t[addr + i] = b
        if addr <= GOAL + 1 < addr + len(data):
            self.goal = self.u16(GOAL)
            self.t[TORQUE_ENABLE] = 1  # RX-28: a goal position switches the torque on
        return 0


class ServoBus:
    """The servo side of the RS-485 bus: feed it what the firmware writes, get the replies.

    The firmware believes each servo's centre is `cfg.centres`; the true centres can differ
    by a seeded error (`zero_error` units), which is what a miscalibrated robot is.
    `servos` is keyed by a label (the ID each servo was made with: its joint); a servo answers
    to the ID in its register 3, so a WRITE of its ID moves it, and servos sharing an ID (as
    every RX-28 leaves the factory as ID 1) all answer and their replies collide (collide())."""

    def __init__(self, ids, centres, zero_error=0, seed=0):
        rng = random.Random(seed)
        self.servos = {}
        for sid, c in zip(ids, centres):
            err = rng.randint(-zero_error, zero_error) if zero_error else 0
            self.servos[sid] = SimServo(sid, c + err)
        self.ids = list(ids)
        self.buf = bytearray()
        self._bps = None       # bit rate of the bytes being decoded (None: not modelled)
        self.frames_ok = 0
        self.frames_rejected = 0
        self.sync_writes = 0
        self.bytes_in = 0
        self.hold_pose = None  # {sid: units} while a person holds the legs in a pose
        self.on_sync = None    # callback after each SYNC WRITE
        self.on_write = None   # callback after any write (goal, speed or torque may have changed)
        self.physics = None    # sid -> (position, speed, load, moving) from a physics twin, or None

    def add(self, label, sid=1, centre=512):
        """One more servo on the bus (label: its key in `servos`), answering as ID sid."""
        s = SimServo(sid, centre)
        s.sid = label
        self.servos[label] = s
        return s

    def true_centres(self):
        return [self.servos[s].true_centre for s in self.ids]

    def goals(self):
        """Goal positions in servo-index order (None until received)."""
        return [self.servos[s].goal for s in self.ids]

    def present(self, sid):
        s = self.servos[sid]
        if self.hold_pose is not None:
            return self.hold_pose[sid]
        if self.physics is not None:
            return self.physics(sid)[0]
        return s.goal if s.goal is not None else s.true_centre

    def power_up(self, positions):
        """Servos power up holding where they are: goal register = present position."""
        for sid, units in zip(self.ids, positions):
            s = self.servos[sid]
            s.set_u16(GOAL, units)
            s.goal = units

    def set_baud(self, bps):
        """Every servo's baud register set for bps (as the Dynamixel Wizard would)."""
        for s in self.servos.values():
            s.t[BAUD] = baud_register(bps)

    def bps(self, sid):
        """The bit rate servo sid listens at (its baud register)."""
        return baud_bps(self.servos[sid].t[BAUD])

    def receive(self, data, bps=None):
        """UART peer: bytes the firmware wrote at bps -> reply bytes (or b'').

        Only servos whose baud register matches bps (within BAUD_TOLERANCE) decode the bytes;
        to the others they are garbage. bps None: every servo hears them (no UART modelled)."""
        self.bytes_in += len(data)
        self._bps = bps
        self.buf.extend(data)
        out = b""
        while True:
            start = self.buf.find(b"\xff\xff")
            if start < 0:
                if self.buf:
                    self.frames_rejected += 1
                self.buf = bytearray()
                return out
            if start:
                self.frames_rejected += 1  # noise before a header
                del self.buf[:start]
            if len(self.buf) < 4:
                return out
            length = self.buf[3]
            if len(self.buf) < length + 4:
                return out
            pkt = bytes(self.buf[:length + 4])
            if length < 2 or checksum(pkt[2:-1]) != pkt[-1]:
                self.frames_rejected += 1
                del self.buf[:2]
                continue
            del self.buf[:length + 4]
            if self._bps is not None and not any(hears(s.t[BAUD], self._bps)
                                                 for s in self.servos.values()):
                self.frames_rejected += 1  # at the wrong baud: garbage to every servo
                continue
            reply = self._execute(pkt[2], pkt[4], pkt[5:-1])
            if reply is None:
                self.frames_rejected += 1
            else:
                self.frames_ok += 1
                out += reply

    def _execute(self, sid, inst, params):
        """Run one valid packet. Returns reply bytes, b'' for none, None if malformed."""
        if inst == SYNC_WRITE:
            if sid != BROADCAST or len(params) < 2:
                return None
            addr, n = params[0], params[1]
            body = params[2:]
            if n == 0 or len(body) % (n + 1):
                return None
            heard = {}
            for s in self._answering(BROADCAST):
                heard.setdefault(s.t[3], []).append(s)
            for i in range(0, len(body), n + 1):
                for s in heard.get(body[i], ()):
                    s.write(addr, body[i + 1:i + 1 + n])
            self.sync_writes += 1
            if self.on_write:
                self.on_write()
            if self.on_sync:
                self.on_sync()
            return b""
        targets = self._answering(sid)
        replies = []
        for s in targets:
            err = s.error_bits()
            params_out = b""
            if inst == PING:
                pass
            elif inst == READ:
                if len(params) != 2:
                    return None
                addr, count = params
                self._refresh(s)
                if addr + count > len(s.t):
                    err |= ERR_RANGE
                else:
                    params_out = bytes(s.t[addr:addr + count])
            elif inst == WRITE:
                if len(params) < 2:
                    return None
                err |= s.write(params[0], params[1:])
            elif inst == REG_WRITE:
                s.registered = (params[0], params[1:])
            elif inst == ACTION:
                if s.registered:
                    s.write(*s.registered)
                    s.registered = None
            elif inst == RESET:
                pass
            else:
                err |= ERR_INSTRUCTION
            # Broadcasts never reply; a unicast replies unless status return level forbids it.
            level = s.t[16]
            if sid != BROADCAST and (inst == PING or level == 2 or (level == 1 and inst == READ)):
                replies.append(status_packet(sid, err, params_out))  # the ID it answers to
        if inst in (WRITE, ACTION) and targets and self.on_write:
            self.on_write()
        return collide(replies)

    def _answering(self, sid):
        """The servos that hear and execute a packet to sid (every one for a broadcast)."""
        return [s for s in self.servos.values()
                if (sid == BROADCAST or s.t[3] == sid) and self._hear(s)]

    def _hear(self, s):
        return not s.silent and (self._bps is None or hears(s.t[BAUD], self._bps))

    def _refresh(self, s):
        if self.physics is not None and self.hold_pose is None:
            pos, speed, load, moving = self.physics(s.sid)
        else:
            pos, speed, load, moving = self.present(s.sid), 0, 0, 0
        s.set_u16(PRESENT_POSITION, pos)
        s.set_u16(PRESENT_SPEED, speed)
        s.set_u16(PRESENT_LOAD, load)
        s.t[MOVING] = moving
