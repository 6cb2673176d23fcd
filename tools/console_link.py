"""The console's link to the robot: the twin's TCP port or a real board's serial port."""
import socket
import time


class LinkError(Exception):
    """Nothing to talk to: the message says what and what to do."""


class TcpPort:
    """The twin's Bluetooth UART served by `python -m tools.sim --tcp PORT`."""

    def __init__(self, address, wait=0.0):
        host, _, port = address.rpartition(":")
        host = host or "127.0.0.1"
        deadline = time.monotonic() + wait
        while True:
            try:
                self.sock = socket.create_connection((host, int(port)), timeout=2.0)
                break
            except OSError as e:
                if time.monotonic() >= deadline:
                    raise LinkError("nothing is listening on %s:%s (%s); start the twin with "
                                    "`python -m tools.sim --tcp %s`" % (
                                        host, port, e.strerror or e, port)) from None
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
        except OSError:
            return None
        return data or None

    def close(self):
        self.sock.close()


class SerialPort:
    """A real board: the Bluetooth module's serial port (e.g. /dev/rfcomm0, COM5)."""

    def __init__(self, device, baud):
        import serial  # pyserial, only needed for a real board
        try:
            self.ser = serial.Serial(device, baud, timeout=0.1)
        except (serial.SerialException, OSError) as e:
            raise LinkError("cannot open %s: %s" % (device, e)) from None

    def write(self, data):
        self.ser.write(data)

    def read(self):
        return self.ser.read(256)

    def close(self):
        self.ser.close()


def open_port(args):
    if args.tcp:
        return TcpPort(args.tcp, args.connect_wait)
    return SerialPort(args.serial, args.baud)
