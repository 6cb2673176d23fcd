"""bt_cmd: phone bytes in -> drive keys, validated commands, errors; reply lines out (pure)."""
from compat import const, ticks_diff

_CR = const(13)
_LF = const(10)
_TAB = const(9)
_BUFS = (bytes, bytearray, memoryview)  # a module tuple: no allocation per feed()

# Bare drive keys, case-sensitive as the RC apps send them. A one-letter LINE ("f\r\n") also
# counts for the lowercase of the nine movement letters.
_KEYSTR = "FBLRGIHJSD0123456789q"
KEYS = bytes(_KEYSTR, "ascii")
_MOVE = "FBLRGIHJSD"
_D = const(68)  # "D": all off in the RC app, stop here
# Bytes RC apps send that mean nothing here (lights, horn; Bluetooth Electronics' "*" prefix).
IGNORED = b"WwUuVvXx*"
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
    ("baud", 1, (("bps", (57600, 1000000)),)),
    ("jog", 2, (_ID, ("delta", -100, 100, "", 1))),
    ("set", 2, (_ID, _ADDR)),
    ("dir", 2, (_ID, ("sign", (-1, 1)))),
    ("limit", 3, (_ID, ("min", 0, 1023, "", 1), ("max", 0, 1023, "", 1))),
    ("turn", 1, (("deg", -720, 720, "deg", 0), _SPD)),
    ("heading", 1, (("mode", ("hold", "free")),)),
    ("help", 0, (("command", None),)),
)
_MOTION = ("stop", "stand", "status", "estop", "relax", "imu")  # no arguments
_SETUP = ("calib", "teach", "capture", "save", "revert", "factory", "scan", "health")
TABLE += tuple([(n, 0, ()) for n in _MOTION + _SETUP])
_BY_NAME = {c[0]: c for c in TABLE}
_WORD = const(5)  # letters of a command's start held as possible keys (no name spells more)


def _letter(b):
    """1..26 for a letter (either case), else 27 (never part of a command name)."""
    b |= 32
    return b - 96 if 97 <= b <= 122 else 27


def _code_of(word):
    c = 0
    for ch in word:
        c = c * 32 + _letter(ord(ch))
    return c


# The commands' starts (up to _WORD letters) as numbers: no string is built per byte to check
# whether held key bytes spell the start of a command.
_STARTS = set(_code_of(c[0][:k]) for c in TABLE for k in range(1, _WORD + 1))
_BINARY = ("err", "non-text input ignored (send text lines or drive keys)")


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
    lines.append("units cm deg cm/s s; keys F B L R G I H J S D, speed 0-9 q")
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
    if len(words) == 1 and len(w) == 1 and (w in _KEYSTR or w.upper() in _MOVE):
        k = w if w in _KEYSTR else w.upper()
        return ("key", "S" if k == "D" else k)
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

    Keys and lines are two separate things; a burst is bytes less than key_wait_ms apart.
    A drive key (KEYS) or an ignored byte (IGNORED: lights, horn, "*") at the start of a line
    is held while its burst spells the start of a command name: more letters make a typed line
    ("Status", "LImit", "walk"), while another key, a pause or garbage ends it ("FFF", "LI",
    "vF": keys, ignored bytes vanish). A key that starts a burst of its own while a line is
    pending is a key and leaves that line alone. A line ends at CR/LF or after idle_ms without
    line bytes. A byte that is not printable ASCII drops the pending line and the rest of its
    burst (up to CR/LF), with one err per run of such bytes (ended by text or idle_ms).
    At most one event per byte fed, plus 3 for held bytes.
    """

    def __init__(self, max_line=80, key_wait_ms=50, idle_ms=300, max_events=20):
        self._max = max(_WORD, max_line)
        self._buf = bytearray(self._max)
        self._wait = key_wait_ms
        self._idle = idle_ms
        self._qmax = max(1, max_events)
        self._q = []
        self._keyev = {k: ("key", chr(k)) for k in KEYS}  # prebuilt: no allocation per key
        self._keyev[_D] = self._keyev[ord("S")]  # the RC app's "all off" is stop
        self._t = 0      # ticks_ms of the last byte
        self._tline = 0  # ticks_ms of the last byte of the pending line
        self._skip = False  # after a non-text byte: drop bytes up to CR/LF or a pause
        self._hush = False  # its err is sent: none again before a text byte or a pause
        self._tbad = 0      # ticks_ms of the last such byte
        self.reset()

    def reset(self):
        """Forget the pending line and held bytes (the queue is kept)."""
        self._n = 0          # bytes in _buf
        self._word = 0       # > 0: _buf holds only key/ignored bytes spelling a command's start
        self._code = 0       # that start, as a number (_code_of)
        self._side = -1      # key/ignored byte that began a burst while a line was pending
        self._over = False   # line longer than max_line: discard to the terminator

    def feed(self, data, now_ms):
        """Consume a chunk of bytes received at now_ms (ticks_ms) and queue its events."""
        if not isinstance(data, _BUFS):
            return
        self.poll(now_ms)
        if not data:
            return
        fresh = ticks_diff(now_ms, self._t) >= self._wait
        self._t = now_ms
        for b in data:
            if b == _CR or b == _LF:
                if self._skip:
                    self._skip = False
                else:
                    self._end()
            elif b > 126 or (b < 32 and b != _TAB):
                if not self._hush:
                    self._emit(_BINARY)
                self.reset()
                self._skip = self._hush = True
                self._tbad = now_ms
            elif not self._skip:
                self._hush = False
                if fresh and self._n and not self._word and (b in KEYS or b in IGNORED):
                    self._side = b  # a key on its own, unless more of its burst follows
                else:
                    self._byte(b, now_ms)
            fresh = False

    def poll(self, now_ms):
        """End of a burst: held bytes become keys; a line idle for idle_ms ends."""
        if ticks_diff(now_ms, self._t) >= self._wait:
            self._skip = False
            if self._hush and ticks_diff(now_ms, self._tbad) >= self._idle:
                self._hush = False
            if self._word:
                self._unword()
            if self._side >= 0:
                self._key(self._side)
                self._side = -1
        if self._n and ticks_diff(now_ms, self._tline) >= self._idle:
            self._end()

    def next_event(self):
        """The oldest queued event, or None."""
        return self._q.pop(0) if self._q else None

    def _byte(self, b, now_ms):
        if self._side >= 0:  # more of the burst follows: the held byte was line content
            self._add(self._side, now_ms)
            self._side = -1
        n = self._n
        if self._word:
            c = self._code * 32 + _letter(b)
            if c in _STARTS:  # still a command's start: "LI" (limit)
                self._code = c
                self._add(b, now_ms)
                if not (b in KEYS or b in IGNORED):
                    self._word = 0  # a letter no RC app sends: a typed line
                return
            if not (b in KEYS or b in IGNORED):
                self._word = 0  # "xyz", "DIR 3 -1": a typed line
                self._add(b, now_ms)
                return
            self._unword()  # "FFF", "LIII", "vF": keys after all
            n = 0
        if n == 0 and (b in KEYS or b in IGNORED):
            c = _letter(b)
            if c in _STARTS or b in IGNORED:
                self._word = 1
                self._code = c
                self._add(b, now_ms)
            else:
                self._key(b)  # "B", "5", "q": no command starts so
            return
        self._add(b, now_ms)

    def _add(self, b, now_ms):
        n = self._n
        if n < self._max:
            self._buf[n] = b
            self._n = n + 1
        else:
            self._over = True
        self._tline = now_ms

    def _unword(self):  # the held bytes were keys and ignored bytes, not a command
        n = self._n
        self._n = self._word = 0
        for i in range(n):
            self._key(self._buf[i])

    def _key(self, b):
        ev = self._keyev.get(b)
        if ev is not None:
            self._emit(ev)

    def _end(self):
        if self._side >= 0:
            self._add(self._side, self._tline)
        ev = None
        if self._over:
            ev = ("err", "line too long (max %d)" % self._max)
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
