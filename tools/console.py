"""PC console: type robot commands, over Bluetooth serial (pyserial) or TCP to the twin (tools.sim --tcp)."""
import argparse
import socket
import sys
import threading
import time

EOL = b"\r\n"


class TcpPort:
    """The twin's Bluetooth UART served by `python -m tools.sim --tcp PORT`."""

    def __init__(self, address, timeout=10.0):
        host, _, port = address.rpartition(":")
        deadline = time.monotonic() + timeout
        while True:  # the runner may still be starting up
            try:
                self.sock = socket.create_connection((host or "127.0.0.1", int(port)), timeout=1.0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.sock.settimeout(0.1)

    def write(self, data):
        self.sock.sendall(data)

    def read(self):
        """Bytes received (b'' if none yet); None once the other end closed."""
        try:
            data = self.sock.recv(4096)
        except socket.timeout:
            return b""
        return data or None

    def close(self):
        self.sock.close()


class SerialPort:
    """A real board: the Bluetooth module's serial port (e.g. /dev/rfcomm0, COM5)."""

    def __init__(self, device, baud):
        import serial  # pyserial, only needed for a real board
        self.ser = serial.Serial(device, baud, timeout=0.1)

    def write(self, data):
        self.ser.write(data)

    def read(self):
        return self.ser.read(256)

    def close(self):
        self.ser.close()


class Printer:
    """Reads the port in the background and prints every complete line."""

    def __init__(self, port, out=sys.stdout):
        self.port, self.out = port, out
        self.lines = 0
        self.closed = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        buf = b""
        while not self.closed:
            data = self.port.read()
            if data is None:
                self.closed = True
                break
            buf += data
            while b"\n" in buf:
                line, _, buf = buf.partition(b"\n")
                print(line.rstrip(b"\r").decode("ascii", "replace"), file=self.out, flush=True)
                self.lines += 1

    def wait_quiet(self, seconds):
        """Wait until no line arrived for `seconds` (or the port closed)."""
        seen = -1
        while seen != self.lines and not self.closed:
            seen = self.lines
            time.sleep(seconds)


def open_port(args):
    if args.tcp:
        return TcpPort(args.tcp)
    return SerialPort(args.serial, args.baud)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.console", description=__doc__)
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--serial", metavar="DEVICE", help="serial port of the Bluetooth module")
    where.add_argument("--tcp", metavar="HOST:PORT", help="the twin: python -m tools.sim --tcp PORT")
    ap.add_argument("--baud", type=int, default=9600)
    ap.add_argument("--send", action="append", metavar="LINE",
                    help="send this line (repeatable), print the replies and exit")
    ap.add_argument("--wait", type=float, default=0.5,
                    help="with --send: quit after this long without a reply (s)")
    args = ap.parse_args(argv)
    port = open_port(args)
    printer = Printer(port)
    lines = args.send if args.send else sys.stdin
    try:
        for line in lines:
            port.write(line.rstrip("\r\n").encode("ascii", "replace") + EOL)
            if args.send:
                time.sleep(0.05)
        printer.wait_quiet(args.wait)
    except KeyboardInterrupt:
        pass
    finally:
        printer.closed = True
        port.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
