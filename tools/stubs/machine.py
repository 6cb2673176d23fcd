"""Stand-in for MicroPython's `machine` module (host tests, simulator): logs pin and UART traffic."""

# ("pin", id, value) for every write to an output pin (even one that keeps the level),
# ("uart_write", id, bytes) for every UART write, ("machine_reset",) for reset(),
# ("i2c_write", id, addr, reg, bytes) and ("i2c_read", id, addr, reg, nbytes) for I2C transfers.
EVENTS = []

_PERIODIC = 1
_IRQ_RISING = 1
_IRQ_FALLING = 2
_IRQ_RXIDLE = 16


def reset_stub():
    EVENTS.clear()
    Pin.instances.clear()
    UART.instances.clear()
    Timer.instances.clear()
    WDT.instances.clear()
    I2C.instances.clear()
    I2C.devices.clear()


class Pin:
    IN = 0
    OUT = 1
    OPEN_DRAIN = 2
    ALT = 3
    ALT_OPEN_DRAIN = 4
    ANALOG = 5
    PULL_UP = 1
    PULL_DOWN = 2
    IRQ_RISING = _IRQ_RISING
    IRQ_FALLING = _IRQ_FALLING
    instances = {}

    def __init__(self, id, mode=-1, pull=-1, value=None, **kw):
        self.id = id
        old = Pin.instances.get(id)  # the same physical pin keeps its state
        self._mode = old._mode if old is not None else Pin.IN
        self._pull = old._pull if old is not None else None
        self._value = old._value if old is not None else 0
        self._handler = None
        self._trigger = 0
        Pin.instances[id] = self
        self.init(mode, pull, value)

    def init(self, mode=-1, pull=-1, value=None, **kw):
        if mode != -1:
            self._mode = mode
        if pull != -1:
            self._pull = pull
        if value is not None:
            self._write(value)

    def _write(self, v):
        self._value = 1 if v else 0
        if self._mode == Pin.OUT or self._mode == Pin.OPEN_DRAIN:
            EVENTS.append(("pin", self.id, self._value))

    def value(self, *v):
        if not v:
            return self._value
        self._write(v[0])

    def __call__(self, *v):
        return self.value(*v)

    def on(self):
        self._write(1)

    def off(self):
        self._write(0)

    high = on
    low = off

    def mode(self, *m):
        if not m:
            return self._mode
        self._mode = m[0]

    def pull(self, *p):
        if not p:
            return self._pull
        self._pull = p[0]

    def irq(self, handler=None, trigger=_IRQ_RISING | _IRQ_FALLING, **kw):
        self._handler = handler
        self._trigger = trigger
        return self

    def set_input(self, v):
        """Test hook: drive the input level; fires the irq handler on a matching edge."""
        v = 1 if v else 0
        old = self._value
        self._value = v
        if self._handler is not None and v != old:
            if self._trigger & (_IRQ_RISING if v else _IRQ_FALLING):
                self._handler(self)

    def __repr__(self):
        return "Pin(%r)" % (self.id,)


class UART:
    RTS = 1
    CTS = 2
    IRQ_RXIDLE = _IRQ_RXIDLE
    instances = {}

    def __init__(self, id, baudrate=9600, bits=8, parity=None, stop=1, **kw):
        self.id = id
        self.peer = None  # peer(bytes_written) -> bytes or None, appended to rx
        self.echo = False  # written bytes also come back on rx (MAX485 receiver left on)
        self._rx = bytearray()
        self._tx = bytearray()
        self._irq = None
        self.init(baudrate, bits, parity, stop, **kw)
        UART.instances[id] = self

    def init(self, baudrate=9600, bits=8, parity=None, stop=1, tx=None, rx=None, timeout=0,
             timeout_char=0, rxbuf=256, **kw):
        self.baudrate = baudrate
        self.bits = bits
        self.parity = parity
        self.stop = stop
        self.timeout = timeout
        self.timeout_char = timeout_char
        self.rxbuf = rxbuf
        self.is_open = True

    def deinit(self):
        self.is_open = False

    def write(self, buf):
        data = buf.encode() if isinstance(buf, str) else bytes(buf)  # MicroPython takes str too
        EVENTS.append(("uart_write", self.id, data))
        self._tx.extend(data)
        if self.echo:
            self._rx.extend(data)
        if self.peer is not None:
            reply = self.peer(data)
            if reply:
                self._rx.extend(reply)
        return len(data)

    def any(self):
        return len(self._rx)

    def _take(self, n):
        if n is None or n < 0 or n > len(self._rx):
            n = len(self._rx)
        out = bytes(self._rx[:n])
        self._rx = self._rx[n:]
        return out

    def read(self, n=-1):
        if not self._rx:
            return None
        return self._take(n)

    def readinto(self, buf, n=-1):
        if not self._rx:
            return None
        if n is None or n < 0 or n > len(buf):
            n = len(buf)
        data = self._take(n)
        for i in range(len(data)):
            buf[i] = data[i]
        return len(data)

    def readline(self):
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
        self._rx.extend(bytes(data))
        if self._irq is not None:
            self._irq(self)

    def take_tx(self):
        """Test hook: the bytes written since the last call."""
        out = bytes(self._tx)
        self._tx = bytearray()
        return out


_ENODEV = 19  # MicroPython raises OSError(ENODEV) when no device acknowledges the address


class I2C:
    """I2C controller: memory reads/writes go to devices attached with I2C.attach (test hook);
    a device has read(reg, n) -> bytes and write(reg, data), and may raise OSError itself."""
    instances = {}
    devices = {}  # bus id -> {7-bit address: device}; kept across I2C() constructions

    def __init__(self, id=-1, scl=None, sda=None, freq=400000, timeout=50000, **kw):
        self.id = id
        self.freq = freq
        self.timeout = timeout
        I2C.instances[id] = self

    @classmethod
    def attach(cls, bus_id, addr, device):
        """Test hook: put a device on bus `bus_id` at `addr` (None removes it)."""
        bus = cls.devices.setdefault(bus_id, {})
        if device is None:
            bus.pop(addr, None)
        else:
            bus[addr] = device

    def _device(self, addr):
        dev = I2C.devices.get(self.id, {}).get(addr)
        if dev is None:
            raise OSError(_ENODEV)
        return dev

    def scan(self):
        return sorted(I2C.devices.get(self.id, {}))

    def writeto_mem(self, addr, memaddr, buf, addrsize=8):
        data = bytes(buf)
        EVENTS.append(("i2c_write", self.id, addr, memaddr, data))
        self._device(addr).write(memaddr, data)

    def readfrom_mem(self, addr, memaddr, nbytes, addrsize=8):
        EVENTS.append(("i2c_read", self.id, addr, memaddr, nbytes))
        data = bytes(self._device(addr).read(memaddr, nbytes))
        if len(data) != nbytes:
            raise OSError(_ENODEV)
        return data

    def readfrom_mem_into(self, addr, memaddr, buf, addrsize=8):
        data = self.readfrom_mem(addr, memaddr, len(buf), addrsize)
        for i in range(len(buf)):
            buf[i] = data[i]

    def writeto(self, addr, buf, stop=True):
        data = bytes(buf)
        if data:
            self.writeto_mem(addr, data[0], data[1:])
        else:
            self._device(addr)
        return 1

    def deinit(self):
        pass


class Timer:
    ONE_SHOT = 0
    PERIODIC = _PERIODIC
    instances = {}

    def __init__(self, id=-1, mode=_PERIODIC, freq=None, period=None, callback=None, **kw):
        self.id = id
        self.mode = mode
        self.freq = freq
        self.period = period
        self.callback = callback
        self.running = False
        self.fired = 0
        Timer.instances[id] = self
        if callback is not None or freq is not None or period is not None:
            self.init(mode=mode, freq=freq, period=period, callback=callback)

    def init(self, mode=_PERIODIC, freq=None, period=None, callback=None, **kw):
        self.mode = mode
        self.freq = freq
        self.period = period
        self.callback = callback
        self.running = True

    def deinit(self):
        self.running = False

    def fire(self):
        """Test hook: one timer expiry; returns whether the callback ran."""
        if not self.running or self.callback is None:
            return False
        if self.mode == Timer.ONE_SHOT:
            self.running = False
        self.fired += 1
        self.callback(self)
        return True


class WDT:
    instances = {}

    def __init__(self, id=0, timeout=5000):
        self.id = id
        self.timeout = timeout
        self.feeds = 0
        WDT.instances[id] = self

    def feed(self):
        self.feeds += 1


def reset():
    EVENTS.append(("machine_reset",))


def soft_reset():
    EVENTS.append(("machine_reset",))


def freq(*args):
    return 168000000


def unique_id():
    return b"\x35\x00\x2d\x00\x0b\x51\x34\x37\x34\x35\x38\x30"


_irq_state = [1]


def disable_irq():
    state = _irq_state[0]
    _irq_state[0] = 0
    return state


def enable_irq(state=1):
    _irq_state[0] = state


def idle():
    pass
