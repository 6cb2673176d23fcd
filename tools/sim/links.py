"""Real-time links standing in for the Bluetooth module: a TCP socket or a serial port (pyserial).

Both keep what the firmware sends before anyone is there (the boot notices) and hand it to the
first client: for TCP when it connects, for a serial port when the first byte arrives from it
(a serial port cannot tell that a phone or a terminal opened the other end). One twin per port:
a TCP port or a serial port another program holds is refused with PortBusy."""
import errno
import socket

try:
    import fcntl  # POSIX: the serial port is locked (flock) while a twin serves it
except ImportError:  # Windows: a COM port opens only once anyway
    fcntl = None

PENDING_MAX = 65536  # bytes kept for the first client at most (the oldest are kept)


class PortBusy(Exception):
    """The port is held by another program (another twin?): the message says which."""


class Link:
    """One client: poll() -> bytes it sent, send(bytes) to it, closed once it is gone."""

    def __init__(self):
        self.connected = False  # a client is there (TCP: accepted; serial: it has spoken)
        self.closed = False     # the client came and went, or the port disappeared
        self.pending = bytearray()

    def send(self, data):
        if not data:
            return
        if not self.connected:
            if not self.closed:
                self.pending.extend(data[:max(0, PENDING_MAX - len(self.pending))])
            return
        self._write(data)

    def _connect(self):
        self.connected = True
        if self.pending:
            data, self.pending = bytes(self.pending), bytearray()
            self._write(data)

    def _write(self, data):
        raise NotImplementedError

    def poll(self):
        raise NotImplementedError

    def close(self):
        self.connected = False
        self.closed = True


class TcpLink(Link):
    """A TCP socket on 127.0.0.1: one client, then done."""

    def __init__(self, port):
        Link.__init__(self)
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind(("127.0.0.1", port))
        except OSError as e:
            self.server.close()
            if e.errno == errno.EADDRINUSE:
                raise PortBusy("port %d in use by another program (another twin?)" % port) from None
            raise
        self.server.listen(1)
        self.server.setblocking(False)
        self.port = self.server.getsockname()[1]
        self.client = None
        self.where = "127.0.0.1:%d" % self.port

    def poll(self):
        """Bytes the client sent since the last call (b'' if none); accepts the client first."""
        if self.client is None:
            if self.closed:
                return b""
            try:
                self.client, _ = self.server.accept()
            except BlockingIOError:
                return b""
            self.client.setblocking(False)
            self._connect()
            if self.client is None:  # it left while the boot notices were sent
                return b""
        try:
            data = self.client.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:
            self.close()
        return data

    def _write(self, data):
        try:
            self.client.sendall(data)
        except OSError:
            self.close()

    def close(self):
        if self.client is not None:
            self.client.close()
            self.client = None
        Link.close(self)


class SerialLink(Link):
    """A serial port (a paired phone's /dev/rfcommN or COMn, a USB-serial HC-05, a pty)."""

    def __init__(self, port, baud=9600):
        import serial  # pyserial, only needed here
        Link.__init__(self)
        self.errors = (serial.SerialException, OSError)
        self.port = serial.Serial(port, baud, timeout=0, write_timeout=1)
        self.where = "%s at %d baud" % (port, baud)
        if fcntl is not None:
            try:  # released when the port is closed or the process ends
                fcntl.flock(self.port.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                self.port.close()
                raise PortBusy("serial port %s in use by another program (another twin?)"
                               % port) from None

    def poll(self):
        if self.closed:
            return b""
        try:
            data = self.port.read(self.port.in_waiting or 1)
        except self.errors:
            self.close()  # the port went away (unplugged, rfcomm hung up, pty closed)
            return b""
        if data and not self.connected:
            self._connect()
        return data

    def _write(self, data):
        try:
            self.port.write(data)
        except self.errors:
            self.close()

    def close(self):
        if self.port.is_open:
            self.port.close()
        Link.close(self)
