"""firmware/main.py, unmodified, on the board-mode stub `machine`: the virtual clock, simulated servos.

BoardRig is a context: the firmware is imported fresh on the stub's clock (tools/stubs/machine/clock.py),
main.py runs in a temporary /flash with the servo UART wired to tools.sim.servos. Helpers for the
board tests (test_board_*.py): boot(), send(), idle(), soft_reset(); what it records is public."""
import contextlib
import os
import runpy
import tempfile

from tools import fwload
from tools.fwload import FIRMWARE
from tools.sim.servos import ServoBus, wired_uart


class _Lines:
    """stdout of main.py, kept line by line."""

    def __init__(self, out):
        self.out, self.buf = out, ""

    def write(self, text):
        self.buf += text
        while "\n" in self.buf:
            line, _, self.buf = self.buf.partition("\n")
            self.out.append(line)
        return len(text)

    def flush(self):
        pass


class BoardRig:
    def __init__(self, cause=None, wdt_factor=1.0, board=None, flash_dir=None, flash_stalls=False):
        self.cause = cause
        self.wdt_factor = wdt_factor
        self.board_overrides = dict(board or {})
        self.flash_dir = flash_dir
        self.flash_stalls = flash_stalls
        self.lines = []       # (t_ms, line) of everything main.py sent to the phone
        self.script = []      # (t_ms, callable) run from the clock, in order
        self.wdt_reset_ms = None
        self.result = None    # what main.py's run() returned
        self.stdout = []
        self.snapshot = []    # what rig.at() hooks choose to keep
        self.timer_late_us = []  # how late each tick started (the control timer's)
        self.controller = None

    def __enter__(self):
        self._stack = contextlib.ExitStack()
        st = self._stack
        self._tmp = st.enter_context(tempfile.TemporaryDirectory(prefix="flash-"))
        flash = self.flash_dir or self._tmp
        names = ("machine", "board", "robot_config")
        self.machine, self.board, robot_config = st.enter_context(fwload.isolated(*names, board=True))
        m = self.machine
        self.clock = st.enter_context(m.clock.install())
        m.reset_stub(self.cause if self.cause is not None else m.PWRON_RESET)
        m.WDT.FACTOR = self.wdt_factor
        for k, v in self.board_overrides.items():
            setattr(self.board, k, v)
        cfg = robot_config.RobotConfig()
        self.servos = servos = ServoBus(cfg.servo_ids, cfg.centres)
        servos.set_baud(self.board.SERVO_BAUD)
        orig = m.UART
        m.UART = wired_uart(orig, self.board.SERVO_UART, servos.receive)
        st.callback(setattr, m, "UART", orig)
        cwd = os.getcwd()
        os.chdir(flash)
        st.callback(os.chdir, cwd)
        if self.flash_stalls:
            st.enter_context(m.flashfs.stalls())
        self.clock.hooks.append(self._on_ms)
        return self

    def __exit__(self, *exc):
        self._stack.close()

    # ---- the script -------------------------------------------------------------------

    def _on_ms(self, ms):
        while self.script and self.script[0][0] <= ms:
            self.script.pop(0)[1]()
        bt = self.machine.UART.instances.get(self.board.BT_UART)
        if bt is not None:
            self._bt_out = getattr(self, "_bt_out", b"") + bt.take_tx()
            while b"\r\n" in self._bt_out:
                line, _, self._bt_out = self._bt_out.partition(b"\r\n")
                self.lines.append((ms, line.decode("ascii", "replace")))

    def at(self, t_ms, fn):
        self.script.append((t_ms, fn))
        self.script.sort(key=lambda e: e[0])

    def send(self, t_ms, text):
        """The phone sends a line at t_ms."""
        self.at(t_ms, lambda: self.bt().feed(text.encode() + b"\r\n"))

    def bt(self):
        return self.machine.UART.instances[self.board.BT_UART]

    def servo_uart(self):
        return self.machine.UART.instances[self.board.SERVO_UART]

    def timer(self):
        return next(iter(self.machine.Timer.instances.values()), None)

    def replies(self, prefix=""):
        return [text for _, text in self.lines if text.startswith(prefix)]

    # ---- running ----------------------------------------------------------------------

    def boot(self, until_ms):
        """Run main.py until a Ctrl-C at until_ms (mpremote's contact); a watchdog reset ends it too."""
        self.at(until_ms, self.clock.interrupt)
        self.at(until_ms - 1, self._keep_timer)
        try:
            with contextlib.redirect_stdout(_Lines(self.stdout)):
                ns = runpy.run_path(os.path.join(FIRMWARE, "main.py"), run_name="__main__")
            self.result = ns.get("last_status")
        except self.machine.WatchdogReset:
            self.wdt_reset_ms = self.clock.now_us // 1000
        return self

    def _keep_timer(self):
        t = self.timer()
        if t is not None:
            self.timer_late_us = list(t.late_us)
        self.controller = self.ctl()

    def servo_torque(self):
        return [s.t[24] for s in self.servos.servos.values()]

    def idle(self, ms):
        """The REPL sits idle for ms (timers still run) -> False if the watchdog reset the board."""
        try:
            self.clock.wait(ms * 1000)
        except self.machine.WatchdogReset:
            self.wdt_reset_ms = self.clock.now_us // 1000
            return False
        return True

    def ctl(self):
        """The firmware's motion controller (main.py's closure holds it: found through the timer)."""
        t = self.timer()
        cb = t.callback if t is not None else None
        for cell in (cb.__closure__ or ()) if cb is not None else ():
            inner = getattr(cell.cell_contents, "__self__", None)
            if inner is not None:
                return inner
        return None
