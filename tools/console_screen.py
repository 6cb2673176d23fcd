"""The console's terminal: reply lines printed above the line being typed, a live line in the last row."""
import shutil
import threading

from tools.console_text import wrap_reply

PROMPT = "> "


def _readline_state():
    """(the line being typed, how far the cursor is from its end) while input() waits."""
    try:
        import ctypes
        import readline
        buf = readline.get_line_buffer()
        point = ctypes.c_int.in_dll(ctypes.CDLL(readline.__file__), "rl_point").value
        return buf, max(0, len(buf) - point)
    except (ImportError, OSError, ValueError):
        return "", 0


class Screen:
    """Prints reply lines above the line being typed (and the live line in the terminal's
    last row, outside the scrolling region). Plain lines when not on a terminal."""

    def __init__(self, out, tty, wrap):
        self.out, self.tty, self.wrap = out, tty, wrap
        self.lock = threading.RLock()
        self.footer = None  # None: the prompt of readline; else the key-mode line
        self.reading = False
        self.live = None
        self.rows = 0

    def width(self):
        return max(40, shutil.get_terminal_size().columns - 1)

    def show(self, line, wrap=True):
        """Print one line from the robot (wrapped if long), or the console's own text (wrap=False)."""
        lines = wrap_reply(line, self.width()) if self.wrap and wrap else line.split("\n")
        with self.lock:
            if self.tty and self.reading:
                self.out.write("\r\x1b[K")
            self.out.write("".join(s + "\n" for s in lines))
            self._redraw_footer()
            self.out.flush()

    def _redraw_footer(self):
        if not (self.tty and self.reading):
            return
        if self.footer is not None:
            self.out.write("\r\x1b[K" + self.footer)
            return
        buf, back = _readline_state()
        self.out.write(PROMPT + buf + ("\x1b[%dD" % back if back else ""))

    def set_footer(self, text):
        with self.lock:
            self.footer = text[:self.width()]
            self.out.write("\r\x1b[K" + self.footer)
            self.out.flush()

    def set_live(self, text):
        """Show `text` in the last row (None: give the row back to the scrolling region)."""
        if not self.tty:
            return
        with self.lock:
            rows = shutil.get_terminal_size().lines
            if text is None:
                if self.live is not None:
                    self.out.write("\x1b7\x1b[r\x1b[%d;1H\x1b[K\x1b8" % rows)
                self.live = None
            elif (text, rows) != (self.live, self.rows):
                if self.live is None or rows != self.rows:  # make room, then fence the row off
                    self.out.write("\n\x1b[A\x1b7\x1b[1;%dr\x1b8" % (rows - 1))
                self.live, self.rows = text, rows
                self.out.write("\x1b7\x1b[%d;1H\x1b[K%s\x1b8" % (rows, text[:self.width()]))
            self.out.flush()
