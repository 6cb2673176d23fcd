"""bt_cmd: phone bytes in -> drive keys, validated commands, errors; reply lines out (pure)."""
from compat import const, ticks_diff

_CR = const(13)
_LF = const(10)
_TAB = const(9)
_BUFS = (bytes, bytearray, memoryview)  # a module tuple: no allocation per feed()

# Bare drive keys, case-sensitive as the RC apps send them. A one-letter LINE ("f\r\n") also
# counts for the lowercase of the nine movement letters.
_KEYSTR = "FBLRGIHJS0123456789q"
KEYS = bytes(_KEYSTR, "ascii")
_MOVE = "FBLRGIHJS"
# key -> (x_sign, y_sign, w_sign): x forward, y left, w > 0 counter-clockwise (left turn).
KEY_ACTIONS = {
    "F": (1, 0, 0), "B": (-1, 0, 0), "L": (0, 0, 1), "R": (0, 0, -1),
    "G": (1, 1, 0), "I": (1, -1, 0), "H": (-1, 1, 0), "J": (-1, -1, 0), "S": (0, 0, 0),
}

# Argument spec: (name, lo, hi, unit, whole) for a number (returned as float, or int when
# whole), or (name, allowed) with allowed a tuple of words (returned lowercase) or of numbers
# (returned as int); allowed None means "any command name".
_SPD = ("speed", 1, 80, "cm/s", 0)
_ID = ("id", 1, 12, "", 1)
_ADDR = ("value", 0, 1023, "", 1)
# (name, minimum argument count, argument specs); the maximum is len(specs).
TABLE = (
    ("walk", 3, (("x", -6, 6, "cm", 0), ("y", -6, 6, "cm", 0), ("w", -30, 30, "deg", 0),
                 ("z", 0, 6, "cm", 0), _SPD, ("cycles", 0, 1000, "", 1))),
    ("pose", 6, (("x", -5, 5, "cm", 0), ("y", -5, 5, "cm", 0), ("z", -5, 5, "cm", 0),
                 ("yaw", -30, 30, "deg", 0), ("pitch", -15, 15, "deg", 0),
                 ("roll", -15, 15, "deg", 0), _SPD)),
    ("speed", 1, (_SPD,)),
    ("timeout", 1, (("timeout", 0, 60, "s", 0),)),
    ("gait", 1, (("gait", ("dualpod", "crawl", "trot")),)),
    ("torque", 1, (("torque", ("on", "off")),)),
    ("rate", 1, (("hz", (25, 50, 100)),)),
    ("jog", 2, (_ID, ("delta", -100, 100, "", 1))),
    ("set", 2, (_ID, _ADDR)),
    ("dir", 2, (_ID, ("sign", (-1, 1)))),
    ("limit", 3, (_ID, ("min", 0, 1023, "", 1), ("max", 0, 1023, "", 1))),
    ("help", 0, (("command", None),)),
)
_MOTION = ("stop", "stand", "status", "estop", "relax")  # no arguments
_SETUP = ("calib", "teach", "capture", "save", "revert", "factory", "scan", "health")
TABLE += tuple([(n, 0, ()) for n in _MOTION + _SETUP])
_BY_NAME = {c[0]: c for c in TABLE}
# First two letters of every command name, as (c0 << 8 | c1): a key followed by another key
# character starts a line only if the pair can begin a command ("LImit"), else both are keys.
_PAIRS = set((ord(c[0][0]) << 8) | ord(c[0][1]) for c in TABLE)


def ok(text=""):
    """Reply line for success: "ok" or "ok <text>" (no newline)."""
    return "ok " + text if text else "ok"


def err(text):
    """Reply line for a failure: "err <text>" (no newline)."""
    return "err " + text


def key_speed_fraction(ch):
    """'0'..'9' -> 0.0..0.9, 'q' -> 1.0, anything else -> None."""
    if ch == "q":
        return 1.0
    if len(ch) == 1 and "0" <= ch <= "9":
        return (ord(ch) - 48) / 10
    return None


def _render(c):
    out, prev = [c[0]], None
    for i, s in enumerate(c[2]):
        if len(s) == 5:
            name, r = s[0], "%s..%s" % s[1:3]
        elif s[1] is None:
            name, r = s[0], ""
        elif isinstance(s[1][0], str):
            name, r = "", "|".join(s[1])
        else:
            name, r = s[0], "|".join([str(v) for v in s[1]])
        if name and r and (r, i < c[1]) == prev:  # "x,y:-6..6": neighbours share a range
            out[-1] = out[-1].replace(":", "," + name + ":", 1)
            continue
        prev = (r, i < c[1])
        t = name + ":" + r if name and r else name or r
        out.append(t if i < c[1] else "[" + t + "]")
    return " ".join(out)


def help_text(name=None):
    """The command table as short reply lines; with a command name, just that command."""
    if name is not None:
        c = _BY_NAME.get(name)
        return [_render(c)] if c else ["unknown command '%s' (try help)" % name]
    lines = [_render(c) for c in TABLE if c[2]]
    lines.append(" ".join(_MOTION))
    lines.append(" ".join(_SETUP))
    lines.append("units cm deg cm/s s; keys F B L R G I H J S, speed 0-9 q")
    return lines


def _unsign(s):
    return s[1:] if s[:1] in ("+", "-") else s


def _digits(s):
    return s != "" and not s.strip("0123456789")


def _num(t):
    # Decimal only: [+-]digits[.digits][e[+-]digits]; no hex, '_', nan or inf.
    s = t.lower()
    if s.lstrip("+-") in ("nan", "inf", "infinity"):
        raise ValueError("nan/inf not allowed")
    m = s.split("e")
    if (len(m) > 2 or not _digits(_unsign(m[0]).replace(".", "", 1))
            or (len(m) == 2 and not _digits(_unsign(m[1])))):
        raise ValueError("'%s' is not a number" % t)
    x = float(s)
    if x - x != 0:  # overflowed to inf (single precision on the board: 1e39)
        raise ValueError("nan/inf not allowed")
    return x


def _arg(spec, tok):
    if len(spec) == 2:
        allowed = spec[1]
        if allowed is None:
            w = tok.lower()
            if w in _BY_NAME:
                return w
            raise ValueError("unknown command '%s' (try help)" % w)
        if isinstance(allowed[0], str):
            w = tok.lower()
            if w in allowed:
                return w
        else:
            x = _num(tok)
            if x in allowed:
                return int(x)
        raise ValueError("%s must be %s" % (spec[0], "|".join([str(v) for v in allowed])))
    name, lo, hi, unit, whole = spec
    x = _num(tok)
    if not lo <= x <= hi:
        raise ValueError("%s must be %s..%s%s" % (name, lo, hi, " " + unit if unit else ""))
    if whole:
        if x != int(x):
            raise ValueError("'%s' must be a whole number" % tok)
        return int(x)
    return x


def _arity(c):
    lo, hi = c[1], len(c[2])
    n = "no" if hi == 0 else str(hi) if lo == hi else "%d to %d" % (lo, hi)
    return "%s takes %s argument%s" % (c[0], n, "" if hi == 1 else "s")


def parse(line):
    """One line of text -> ("cmd", name, args), ("key", ch), ("err", reason), or None if blank."""
    words = line.replace(",", " ").split()
    if not words:
        return None
    w = words[0]
    if len(words) == 1 and len(w) == 1:
        if w in _KEYSTR:
            return ("key", w)
        if w.upper() in _MOVE:
            return ("key", w.upper())
    name = w.lower()
    c = _BY_NAME.get(name)
    if c is None:
        return ("err", "unknown command '%s' (try help)" % name)
    if not c[1] <= len(words) - 1 <= len(c[2]):
        return ("err", _arity(c))
    try:
        return ("cmd", name, tuple([_arg(c[2][i], words[i + 1]) for i in range(len(words) - 1)]))
    except ValueError as e:
        return ("err", str(e))


class CommandReader:
    """Byte stream from the BT UART -> queue of events; feed() and poll() never raise.

    A key character arriving as the first byte of a line is held back: it becomes a key when
    no byte follows within key_wait_ms (see poll), when CR/LF follows, or when another key
    character follows that cannot continue a command name ("FFF", "FG": runs of keys). Any
    other first byte left alone for key_wait_ms is dropped (the RC apps' accessory buttons
    W/U/V/X/D); an unterminated line idle for idle_ms is dropped silently.
    """

    def __init__(self, max_line=80, key_wait_ms=60, idle_ms=500, max_events=16):
        self._max = max(1, max_line)
        self._buf = bytearray(self._max)
        self._wait = key_wait_ms
        self._idle = idle_ms
        self._qmax = max(1, max_events)
        self._q = []
        self._keyev = {k: ("key", chr(k)) for k in KEYS}  # prebuilt: no allocation per key
        self._t = 0  # ticks_ms of the last byte
        self.reset()

    def reset(self):
        """Forget the partial line and the held key (the queue is kept)."""
        self._n = 0        # bytes in _buf
        self._pend = -1    # held first byte of a line, or -1
        self._over = False  # line longer than max_line: discard to the terminator
        self._bad = False   # line has a byte >= 0x80 or a control byte other than TAB

    def feed(self, data, now_ms):
        """Consume a chunk of bytes received at now_ms (ticks_ms) and queue its events."""
        if not isinstance(data, _BUFS):
            return
        self.poll(now_ms)
        if not data:
            return
        self._t = now_ms
        buf = self._buf
        for b in data:
            if b == _CR or b == _LF:
                self._end()
                continue
            p = self._pend
            if p >= 0:
                if p in KEYS and b in KEYS and ((p | 32) << 8 | b | 32) not in _PAIRS:
                    self._pend = -1
                    self._emit(self._keyev[p])
                else:
                    self._unhold()
            n = self._n
            if n == 0:
                self._pend = b
            elif n < self._max:
                buf[n] = b
                self._n = n + 1
                if b > 126 or (b < 32 and b != _TAB):
                    self._bad = True
            else:
                self._over = True

    def poll(self, now_ms):
        """Release a held key after key_wait_ms of silence; drop a stale partial line."""
        if self._pend < 0 and self._n == 0:
            return
        dt = ticks_diff(now_ms, self._t)
        if self._pend >= 0:
            if dt >= self._wait:
                p = self._pend
                self._pend = -1
                if p in KEYS:
                    self._emit(self._keyev[p])
        elif dt >= self._idle:
            self.reset()

    def next_event(self):
        """The oldest queued event, or None."""
        return self._q.pop(0) if self._q else None

    def _unhold(self):  # the held first byte starts a line after all
        p = self._pend
        self._pend = -1
        self._buf[0] = p
        self._n = 1
        self._bad = p > 126 or (p < 32 and p != _TAB)

    def _end(self):
        if self._pend >= 0:
            self._unhold()
        ev = None
        if self._over:
            ev = ("err", "line too long (max %d)" % self._max)
        elif self._bad:
            ev = ("err", "non-ascii input")
        elif self._n:
            try:
                ev = parse(str(self._buf[:self._n], "ascii"))
            except Exception:  # never let a bad line escape to the main loop
                ev = ("err", "bad line")
        self.reset()
        if ev:
            self._emit(ev)

    def _emit(self, ev):
        q = self._q
        if len(q) >= self._qmax:
            for i in range(len(q)):
                if q[i][0] == "key":
                    del q[i]
                    break
            else:
                del q[0]
        q.append(ev)
