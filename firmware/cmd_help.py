"""Help replies: the command table rendered as short lines (loaded for `help`, then released)."""
from bt_cmd import TABLE, BY_NAME, MOTION, SETUP


def _render(c):
    out, prev = [c[0]], None
    for i, s in enumerate(c[2]):
        if len(s) == 5:
            name, r = s[0], "%s..%s" % s[1:3]
        elif len(s) == 4:
            name, r = "", "|".join(s[1]) + "|%s..%s" % s[2:]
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
        c = BY_NAME.get(name)
        return [_render(c)] if c else ["unknown command '%s' (try help)" % name]
    lines = [_render(c) for c in TABLE if c[2]]
    lines.append(" ".join(MOTION))
    lines.append(" ".join(SETUP))
    lines.append("units cm deg cm/s s; keys F B L R G I H J S D, speed 0-9 q")
    return lines


def reply(a, key_deadman, line_deadman):
    """The text of the `help [NAME]` reply; the deadman times as they read now."""
    if a and a[0] == "walk":
        return (" | ".join(help_text("walk")) + " | cycles 0: until stop or the deadman: "
                "%s s after a drive key, %s s after a typed walk (timeout s sets it); an "
                "unreachable walk's err says how far that way reaches" % (key_deadman, line_deadman))
    if a:
        return " | ".join(help_text(a[0]))
    return "commands: " + " ".join(c[0] for c in TABLE) + " (help NAME for details)"
