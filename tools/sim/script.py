"""Runner command scripts: phone lines as typed, and @ directives that steer the runner."""

SERVO_SETTINGS = ("temperature", "voltage", "error", "keep-baud")  # @servo ID SETTING VALUE
SERVO_STATES = ("silent", "answer")                     # @servo ID silent | answer
SERVO_USAGE = "@servo ID temperature C | voltage V | error BITS | keep-baud 0|1 | silent | answer"


def parse_script(text):
    """Command script -> list of (kind, argument) actions; the README lists the directives.

    Kinds: send (a line, CR LF added: one reply), key (one character, no reply), raw (bytes),
    wait (seconds), wait_done (None: any completion notice; or the notice text it names),
    hold-calibration-pose, release, interrupt (Ctrl-C at the board: the script ends there),
    servo ((ID, setting, value))."""
    actions = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not line.startswith("@"):
            actions.append(("send", line.encode("ascii") + b"\r\n"))
            continue
        word, _, arg = line[1:].partition(" ")
        arg = arg.strip()
        if word == "wait" and arg == "done":
            actions.append(("wait_done", None))
        elif word == "wait" and arg.startswith("!"):
            actions.append(("wait_done", arg))
        elif word == "wait":
            try:
                actions.append(("wait", float(arg)))
            except ValueError:
                raise ValueError("line %d: @wait SECONDS | done | ! NOTICE" % n) from None
        elif word == "key":
            if len(arg) != 1:
                raise ValueError("line %d: @key takes one character" % n)
            actions.append(("key", arg.encode("ascii")))
        elif word == "raw":
            actions.append(("raw", bytes.fromhex(arg)))
        elif word in ("hold-calibration-pose", "release", "interrupt"):
            actions.append((word, None))
        elif word == "servo":
            actions.append(("servo", _servo(arg, n)))
        else:
            raise ValueError("line %d: unknown directive @%s" % (n, word))
    return actions


def _servo(arg, n):
    parts = arg.split()
    try:
        if len(parts) == 2 and parts[1] in SERVO_STATES:
            return int(parts[0]), parts[1], None
        if len(parts) == 3 and parts[1] in SERVO_SETTINGS:
            return int(parts[0]), parts[1], float(parts[2])
    except ValueError:
        pass
    raise ValueError("line %d: %s" % (n, SERVO_USAGE))


def replies_expected(kind, data):
    """Reply lines the firmware owes for one send action: one per line (keys get none)."""
    if kind == "send":
        return 1
    if kind == "raw":
        return data.replace(b"\r\n", b"\n").replace(b"\r", b"\n").count(b"\n")
    return 0
