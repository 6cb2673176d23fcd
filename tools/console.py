"""PC console for the robot or its twin: a prompt with history, drive keys, readable replies, a live status line."""
import argparse
import os
import select
import sys
import threading
import time

from tools.console_link import LinkError, SerialPort, TcpPort, open_port
from tools.console_screen import PROMPT, Screen
from tools.console_text import KEY_NAMES, KEYMAP, LEAVE, KeyRepeat, live_line, parse_status, split_keys

__all__ = ["Console", "LinkError", "PROMPT", "Screen", "SerialPort", "TcpPort", "main", "open_port"]

EOL = b"\r\n"
LIVE_PERIOD_S = 1.0    # `status` poll period of the live line
MOVING = ("walk", "pose")  # modes a robot is left in when the console quits: said, never silent
FINISH_WAIT_S = 120.0  # quitting during a walk with cycles, a pose or a turn: wait this long at most
HISTORY = os.path.expanduser("~/.quadruped_console_history")
HELP = """console commands (anything else goes to the robot as typed):
  :keys   key mode: arrows or WASD drive (F B L R, repeated while held; S on release),
          space stops (S), 0-9 set the key speed, the RC letters F B L R G I H J S
          (shifted) are sent as they are, Esc or Enter leaves key mode
  :live   toggle the live status line (a `status` poll every second)
  :quit   leave (or Ctrl-D)"""


class Console:
    """The link, a reader thread that prints what arrives, the prompt and key mode."""

    def __init__(self, port, screen, live=False):
        self.port, self.screen = port, screen
        self.write_lock = threading.Lock()
        self.sent = []         # lines awaiting their one reply: (sent by "user" or "live", time)
        self.after_key = False  # the last bytes sent were a key (a line must not glue onto it)
        self.live_on = live
        self.lines = 0
        self.closed = False
        self.asked = None      # the last status asked for by ask_status() (parsed)
        self.answered = threading.Event()
        self.endless = False   # the last motion sent runs until stopped (a walk without cycles)
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._poll_live, daemon=True).start()

    def send_keys(self, keys):
        if keys:
            with self.write_lock:
                self.port.write("".join(keys).encode("ascii"))
                self.after_key = True

    def send_line(self, text, who="user"):
        words = text.replace(",", " ").split()
        if who == "user" and words and words[0].lower() in ("walk", "pose", "turn", "stand"):
            self.endless = words[0].lower() == "walk" and (len(words) < 7 or float_or(words[6]) == 0)
        with self.write_lock:
            # a key followed by letters would read as one line ("Fstatus"): end the key first
            self.port.write((EOL if self.after_key else b"") + text.encode("ascii", "replace") + EOL)
            self.after_key = False
            now = time.monotonic()
            self.sent = [s for s in self.sent if now - s[1] < 5.0] + [(who, now)]

    def _read(self):
        buf = b""
        while not self.closed:
            data = self.port.read()
            if data is None:
                self.closed = True
                self.screen.show("(the link closed)", wrap=False)
                break
            buf += data
            while b"\n" in buf:
                raw, _, buf = buf.partition(b"\n")
                self._line(raw.rstrip(b"\r").decode("ascii", "replace"))
                self.lines += 1

    def _line(self, text):
        who = "user"
        if not text.startswith("!"):  # a reply: to the oldest line still waiting for one
            with self.write_lock:
                who = self.sent.pop(0)[0] if self.sent else "user"
        fields = parse_status(text)
        if fields is not None and who == "ask":
            self.asked = fields
            self.answered.set()
            return
        if fields is not None and self.live_on:
            self.screen.set_live(live_line(fields))
        if fields is None or who != "live":
            self.screen.show(text)

    def _poll_live(self):
        while not self.closed:
            if self.live_on and not any(s[0] == "live" for s in self.sent):
                self.send_line("status", "live")
            time.sleep(LIVE_PERIOD_S)

    def toggle_live(self):
        self.live_on = not self.live_on
        if not self.live_on:
            self.screen.set_live(None)
        else:
            self.screen.set_live("[live] waiting for status...")

    def wait_quiet(self, seconds, replies_within=10.0):
        """Wait for the replies to every line sent (at most `replies_within` s), then until no
        line arrived for `seconds` (or the link closed)."""
        deadline = time.monotonic() + replies_within
        while self.sent and not self.closed and time.monotonic() < deadline:
            time.sleep(0.02)
        seen = -1
        while seen != self.lines and not self.closed:
            seen = self.lines
            time.sleep(seconds)

    def ask_status(self, timeout=2.0):
        """The robot's status now (parsed, not printed), or None without an answer."""
        self.answered.clear()
        self.send_line("status", "ask")
        return self.asked if self.answered.wait(timeout) else None

    def leave(self, hurry=False):
        """Before quitting: a robot still walking is not left behind silently. A walk without
        cycles (and anything, in a hurry: Ctrl-C) is stopped; a walk with cycles, a pose or a
        turn is waited for (Ctrl-C stops it)."""
        fields = None if self.closed else self.ask_status()
        mode = fields and fields.get("mode")
        if mode not in MOVING:
            return
        try:
            if not (hurry or self.endless):
                self.screen.show("the robot is still moving (mode %s): waiting for it to finish "
                                 "(Ctrl-C stops it)" % mode, wrap=False)
                deadline = time.monotonic() + FINISH_WAIT_S
                while time.monotonic() < deadline and not self.closed:
                    time.sleep(LIVE_PERIOD_S)
                    fields = self.ask_status()
                    if fields is None or fields.get("mode") not in MOVING:
                        return
        except KeyboardInterrupt:
            pass
        self.screen.show("the robot is still moving (mode %s): sending stop" % mode, wrap=False)
        self.send_line("stop")
        self.wait_quiet(0.5, replies_within=3.0)

    def prompt_loop(self):
        """Line mode: readline prompt with history; `:` lines are the console's own."""
        try:
            import readline
            try:
                readline.read_history_file(HISTORY)
            except OSError:
                pass
        except ImportError:
            readline = None
        self.screen.show("robot commands as typed (help lists them); :keys drive keys, "
                         ":live status line, :help", wrap=False)
        try:
            while not self.closed:
                self.screen.reading = True
                try:
                    line = input(PROMPT)
                except EOFError:
                    break
                finally:
                    self.screen.reading = False
                cmd = line.strip().lower()
                if cmd in (":q", ":quit", ":exit"):
                    break
                elif cmd in (":k", ":keys"):
                    self.key_mode()
                elif cmd == ":live":
                    self.toggle_live()
                elif cmd.startswith(":"):
                    self.screen.show(HELP, wrap=False)
                elif cmd:
                    self.send_line(line.strip())
        finally:
            if readline is not None:
                try:
                    readline.write_history_file(HISTORY)
                except OSError:
                    pass
            self.screen.set_live(None)

    def key_mode(self, fd=None):
        """Drive keys straight from the keyboard until Esc/Enter."""
        import termios
        import tty
        fd = sys.stdin.fileno() if fd is None else fd
        saved = termios.tcgetattr(fd)
        rep, pending = KeyRepeat(), ""
        hint = "keys (arrows/WASD, space stop, 0-9 speed, Esc back): "
        self.screen.reading = True
        self.screen.set_footer(hint + "-")
        try:
            tty.setcbreak(fd)
            while not self.closed:
                ready, _, _ = select.select([fd], [], [], 0.02)
                now = time.monotonic()
                keys = []
                if ready:
                    keys, pending = split_keys(pending + os.read(fd, 64).decode("latin-1"))
                elif pending:  # a lone Esc: nothing followed it
                    keys, pending = [pending[0]], pending[1:]
                out = []
                for k in keys:
                    if k in LEAVE:
                        self.send_keys(out + (["S"] if rep.held else []))
                        return
                    if k in KEYMAP:
                        out += rep.press(KEYMAP[k], now)
                out += rep.poll(now)
                if out:
                    self.send_keys(out)
                    k = out[-1]
                    self.screen.set_footer(hint + k + " " + KEY_NAMES.get(k, "speed"))
        except KeyboardInterrupt:  # Ctrl-C: stop the robot, back to the prompt
            self.send_keys(["S"])
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            self.screen.footer = None
            self.screen.reading = False
            self.screen.out.write("\r\x1b[K")
            self.screen.out.flush()


def float_or(word, default=None):
    try:
        return float(word)
    except ValueError:
        return default


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.console", description=__doc__)
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--serial", metavar="DEVICE", help="serial port of the Bluetooth module")
    where.add_argument("--tcp", metavar="HOST:PORT", help="the twin: python -m tools.sim --tcp PORT")
    ap.add_argument("--baud", type=int, default=9600)
    ap.add_argument("--connect-wait", type=float, default=0.0, metavar="S",
                    help="with --tcp: keep trying this long (a runner still starting up)")
    ap.add_argument("--live", action="store_true", help="start with the live status line on")
    ap.add_argument("--raw", action="store_true", help="print replies as received, unwrapped")
    ap.add_argument("--send", action="append", metavar="LINE",
                    help="send this line (repeatable), print the replies and exit")
    ap.add_argument("--wait", type=float, default=0.5,
                    help="with --send or piped input: quit after this long without a reply (s)")
    args = ap.parse_args(argv)
    try:
        port = open_port(args)
    except LinkError as e:
        print("console: %s" % e, file=sys.stderr)
        return 1
    interactive = not args.send and sys.stdin.isatty() and sys.stdout.isatty()
    screen = Screen(sys.stdout, interactive, wrap=not args.raw and sys.stdout.isatty())
    con = Console(port, screen, live=args.live and interactive)
    try:
        if interactive:
            if args.live:
                screen.set_live("[live] waiting for status...")
            con.prompt_loop()
        else:
            for line in args.send or sys.stdin:
                con.send_line(line.rstrip("\r\n"))
                time.sleep(0.05)
            con.wait_quiet(args.wait)
        con.leave()
    except KeyboardInterrupt:
        con.leave(hurry=True)
    finally:
        con.closed = True
        port.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
