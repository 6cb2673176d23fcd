"""machine.UART as on stm32: fixed pins, a blocking write that costs its wire time, reads that wait.

Board mode (clock.install()):
  * write() busy-waits its bytes' wire time (10 bits a byte at the UART's baud) and returns
    after the last stop bit; no Python callback runs meanwhile (no TX buffer);
  * a peer's reply (the servo bus) arrives byte by byte after `reply_delay_us`; a write while
    reply bytes are still arriving collides: both are lost ("uart_collision", counted);
  * readinto(buf) and read() wait timeout_char (at least 2 ms) after the last byte unless told
    how many bytes to read (readinto(buf, n) with n <= any() returns at once); the event hook
    runs in that wait (due ticks run there, a pending Ctrl-C is raised there);
  * bytes beyond rxbuf are lost.
Outside board mode writes cost nothing and replies are there at once (the simulator's model)."""
from .clock import CLOCK
from .events import EVENTS
from .pins import UART_PINS, check_bus
from . import timer

_IRQ_RXIDLE = 16


class UART:
    RTS = 1
    CTS = 2
    IRQ_RXIDLE = _IRQ_RXIDLE
    instances = {}

    def __init__(self, id, baudrate=9600, bits=8, parity=None, stop=1, **kw):
        self.pins = check_bus("UART", UART_PINS, id, (kw.get("tx"), kw.get("rx")))
        self.id = id
        self.peer = None  # peer(bytes_written) -> bytes or None, appended to rx
        self.echo = False  # written bytes also come back on rx (MAX485 receiver left on)
        self.reply_delay_us = 500  # board mode: the peer's return delay (RX-28 factory 500 us)
        self._rx = bytearray()
        self._tx = bytearray()
        self._incoming = []  # board mode: (arrival time us, byte) still on the wire
        self._irq = None
        self.collisions = 0
        self.lost = 0       # bytes dropped: rxbuf full, or garbled by a collision
        self.waited_us = 0  # board mode: time spent in reads waiting for more bytes
        self.init(baudrate, bits, parity, stop, **kw)
        UART.instances[id] = self

    def init(self, baudrate=9600, bits=8, parity=None, stop=1, tx=None, rx=None, timeout=0,
             timeout_char=0, rxbuf=256, **kw):
        self.baudrate = baudrate
        self.bits = bits
        self.parity = parity
        self.stop = stop
        self.timeout = timeout
        # machine_uart.c: at least 13 bit times, and at least 2 ms (the 1 ms SysTick)
        self.timeout_char = max(timeout_char, 13000 // baudrate + 2)
        self.rxbuf = rxbuf
        self.is_open = True

    def deinit(self):
        self.is_open = False

    def byte_us(self):
        return (1 + self.bits + (self.parity is not None) + self.stop) * 1000000 / self.baudrate

    def write(self, buf):
        timer.bus_call(self.id)
        data = buf.encode() if isinstance(buf, str) else bytes(buf)  # MicroPython takes str too
        EVENTS.append(("uart_write", self.id, data))
        self._tx.extend(data)
        lost = False
        if CLOCK.active:
            self._arrive()
            if self._incoming:
                self.collisions += 1
                self.lost += len(self._incoming)
                self._incoming = []
                lost = True
                EVENTS.append(("uart_collision", self.id))
            CLOCK.spend(len(data) * self.byte_us())
        if self.echo:
            self._rx.extend(data)
        if self.peer is not None and not lost:
            reply = self.peer(data)
            if reply:
                self._receive(reply)
        CLOCK.boundary()
        return len(data)

    def _receive(self, reply):
        if not CLOCK.active:
            self._rx.extend(reply)
            return
        t, step = CLOCK.now_us + self.reply_delay_us, self.byte_us()
        for i, b in enumerate(bytes(reply)):
            self._incoming.append((t + (i + 1) * step, b))

    def _arrive(self):
        """Board mode: reply bytes whose last bit has arrived move into the RX buffer."""
        inc, now = self._incoming, CLOCK.now_us
        k = 0
        while k < len(inc) and inc[k][0] <= now:
            k += 1
        if k:
            self._store(bytes(b for _, b in inc[:k]))
            del inc[:k]

    def _store(self, data):
        room = self.rxbuf - len(self._rx) if CLOCK.active else len(data)
        self._rx.extend(data[:max(room, 0)])
        self.lost += max(len(data) - max(room, 0), 0)

    def any(self):
        timer.bus_call(self.id)
        self._arrive()
        n = len(self._rx)
        CLOCK.boundary()
        return n

    def _take(self, n):
        if n is None or n < 0 or n > len(self._rx):
            n = len(self._rx)
        out = bytes(self._rx[:n])
        self._rx = self._rx[n:]
        return out

    def _gather(self, want):
        """Board mode: bytes up to want, waiting timeout_char after each one for the next."""
        self._arrive()
        if not self._rx:
            return b""
        out = self._take(want)
        while len(out) < want:
            t0 = CLOCK.now_us
            more = CLOCK.wait(self.timeout_char * 1000, lambda: self._arrive() or self._rx)
            self.waited_us += CLOCK.now_us - t0
            if not more:
                break
            out += self._take(want - len(out))
        return out

    def read(self, n=-1):
        timer.bus_call(self.id)
        if CLOCK.active:
            data = self._gather(n if n is not None and n >= 0 else self.rxbuf)
            return data or None
        if not self._rx:
            return None
        return self._take(n)

    def readinto(self, buf, n=-1):
        timer.bus_call(self.id)
        if n is None or n < 0 or n > len(buf):
            n = len(buf)
        if CLOCK.active:
            data = self._gather(n)
        else:
            data = self._take(n) if self._rx else b""
        if not data:
            return None
        for i in range(len(data)):
            buf[i] = data[i]
        return len(data)

    def readline(self):
        self._arrive()
        if not self._rx:
            return None
        for i in range(len(self._rx)):
            if self._rx[i] == 10:
                return self._take(i + 1)
        return self._take(-1)

    def flush(self):
        pass

    def txdone(self):
        return True

    def irq(self, handler=None, trigger=_IRQ_RXIDLE, **kw):
        self._irq = handler
        return self

    def feed(self, data):
        """Test hook: bytes arriving from outside; calls the irq handler, if any."""
        self._store(bytes(data))
        if self._irq is not None:
            self._irq(self)

    def take_tx(self):
        """Test hook: the bytes written since the last call."""
        out = bytes(self._tx)
        self._tx = bytearray()
        return out
