"""The console's pure parts: long replies as tables, the live status line, terminal keys -> drive keys, key repeat."""
import textwrap

REPEAT_S = 0.08        # a held key is sent again this often (the RC apps repeat every 50-100 ms)
FIRST_RELEASE_S = 0.7  # a key counts as held this long after its first press (terminal repeat delay)
RELEASE_S = 0.15       # ... and this long after each auto-repeat; then it is released: S

# Terminal key sequences -> drive key (the firmware's RC-app letters).
KEYMAP = {"\x1b[A": "F", "\x1b[B": "B", "\x1b[D": "L", "\x1b[C": "R",
          "\x1bOA": "F", "\x1bOB": "B", "\x1bOD": "L", "\x1bOC": "R",
          "w": "F", "s": "B", "a": "L", "d": "R", " ": "S"}
KEYMAP.update({k: k for k in "FBLRGIHJS0123456789"})  # the RC letters themselves (shifted)
KEY_NAMES = {"F": "forward", "B": "back", "L": "turn left", "R": "turn right", "S": "stop",
             "G": "forward-left", "I": "forward-right", "H": "back-left", "J": "back-right"}
LEAVE = ("\x1b", "\r", "\n", "\x03", "\x04")  # Esc, Enter, Ctrl-C, Ctrl-D


def wrap_reply(line, width):
    """One reply line -> screen lines: as is when it fits, else a table (key=value cells,
    `;`-separated records in aligned columns) or wrapped text."""
    if len(line) <= width:
        return [line]
    head, _, body = line.partition(" ")
    rows = [r.split() for r in body.split("; ")]
    if _records(rows):  # e.g. health: "id 3: 14.8 V 35 C load +0 % ok; id 2: ..."
        cols = max(len(r) for r in rows)
        widths = [max(len(r[c]) for r in rows if c < len(r)) for c in range(cols)]
        out = ["  " + " ".join(w.rjust(widths[c]) if w[:1].isdigit() or w[:1] in "+-" else
                               w.ljust(widths[c]) for c, w in enumerate(r)).rstrip() for r in rows]
        return [head] + out
    words = body.split()
    first = len(words)  # the table: the longest run of key=value / key:value words at the end
    while first > 0 and ("=" in words[first - 1] or ":" in words[first - 1][:-1]):
        first -= 1
    cells = words[first:]
    if len(cells) < 3:
        return textwrap.wrap(line, width, subsequent_indent="  ", break_on_hyphens=False)
    title = " ".join([head] + words[:first])
    cell = max(len(c) for c in cells) + 2
    per_row = max(1, (width - 2) // cell)
    rows = [cells[i:i + per_row] for i in range(0, len(cells), per_row)]
    return [title] + ["  " + "".join(c.ljust(cell) for c in r).rstrip() for r in rows]


def _records(rows):
    """Rows of a real table: two or more, each "WORD N: ...", the same WORD in every row (a
    sentence with a "; " in it is not one)."""
    return len(rows) > 1 and all(
        len(r) > 2 and r[0] == rows[0][0] and r[1][:-1].isdigit() and r[1].endswith(":")
        for r in rows)


def parse_status(line):
    """`ok mode=... gait=...` -> {"mode": ..., ...}; None for any other line."""
    if not line.startswith("ok mode="):
        return None
    return dict(w.split("=", 1) for w in line[3:].split() if "=" in w)


def live_line(fields):
    """The live status line from a parsed `status` reply (heading only if the robot has one)."""
    parts = ["mode " + fields.get("mode", "?"), "gait " + fields.get("gait", "?")]
    if "heading" in fields:
        parts.append("heading %s deg" % fields["heading"])
    parts.append("speed %s cm/s" % fields.get("speed", "?"))
    return "[live] " + "  ".join(parts)


def split_keys(data):
    """Terminal input -> (whole keys, unfinished escape sequence kept for the next read)."""
    keys, i = [], 0
    while i < len(data):
        if data[i] != "\x1b":
            keys.append(data[i])
            i += 1
            continue
        if i + 1 == len(data) or (data[i + 1] in "[O" and i + 2 == len(data)):
            return keys, data[i:]  # maybe the start of an arrow key: wait for the rest
        if data[i + 1] not in "[O":
            keys.append("\x1b")  # a lone Esc followed by something else
            i += 1
            continue
        j = i + 2
        while j < len(data) and not ("@" <= data[j] <= "~"):
            j += 1  # parameters of a CSI sequence, up to its final byte
        if j == len(data):
            return keys, data[i:]
        keys.append(data[i:j + 1])
        i = j + 1
    return keys, ""


class KeyRepeat:
    """A held drive key, as the RC apps send it: at once, then every REPEAT_S while the
    terminal keeps auto-repeating it, and S once it is let go. Times in seconds."""

    def __init__(self, repeat=REPEAT_S, first_release=FIRST_RELEASE_S, release=RELEASE_S):
        self.repeat, self.first_release, self.release = repeat, first_release, release
        self.held = None

    def press(self, key, now):
        """A key came from the terminal: what to send now."""
        if key not in "FBLRGIHJ":  # S and the speed digits: once, and nothing stays held
            self.held = None
            return [key]
        if key == self.held:  # the terminal's auto-repeat: still held
            self.last, self.window = now, self.release
            return []
        self.held, self.last, self.window, self.next = key, now, self.first_release, now + self.repeat
        return [key]

    def poll(self, now):
        """What to send at time `now` (call often)."""
        if self.held is None:
            return []
        if now - self.last > self.window:
            self.held = None
            return ["S"]
        if now >= self.next:
            self.next = max(self.next + self.repeat, now)
            return [self.held]
        return []
