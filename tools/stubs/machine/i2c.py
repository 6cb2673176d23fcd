"""machine.I2C: the hardware buses of the STM32F4DISC build (fixed pins); devices attached by tests."""
from .events import EVENTS
from .pins import I2C_PINS, check_bus

_ENODEV = 19  # MicroPython raises OSError(ENODEV) when no device acknowledges the address


class I2C:
    """I2C controller: memory reads/writes go to devices attached with I2C.attach or I2C.wire
    (test hooks); a device has read(reg, n) -> bytes and write(reg, data), and may raise OSError."""
    instances = {}
    devices = {}  # bus id or (scl, sda) -> {7-bit address: device}; kept across I2C() constructions

    def __init__(self, id=-1, scl=None, sda=None, freq=400000, timeout=50000, **kw):
        if scl is not None or sda is not None:
            # machine_i2c.c (stm32): the pins of a hardware bus come from the board file
            raise ValueError("explicit choice of scl/sda is not implemented")
        self.pins = check_bus("I2C", I2C_PINS, id, (None, None))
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

    @classmethod
    def wire(cls, scl, sda, addr, device):
        """Test hook: a device wired to header pins scl/sda: only the bus on those pins reaches it."""
        for bus_id, pins in I2C_PINS.items():
            if pins == (scl, sda):
                return cls.attach(bus_id, addr, device)
        cls.attach((scl, sda), addr, device)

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
