"""Pin, and the STM32F4DISC pin table of MicroPython v1.27: fixed hardware I2C/UART pins, shared parts."""
from .events import EVENTS

_IRQ_RISING = 1
_IRQ_FALLING = 2

# Hardware buses (ports/stm32/boards/STM32F4DISC/mpconfigboard.h): their pins cannot be changed.
I2C_PINS = {1: ("PB6", "PB7"), 2: ("PB10", "PB11")}           # (SCL, SDA)
UART_PINS = {1: ("PA9", "PA10"), 2: ("PA2", "PA3"), 3: ("PD8", "PD9"), 6: ("PC6", "PC7")}  # (TX, RX)
NO_UART = {4: "UART4 (PA0/PA1) is off: PA0 is the user switch"}
# On-board parts on header pins (UM1472): what else a wire to that pin reaches.
SHARED = {
    "PA0": "user button B1 (boot menu at reset)",
    "PA9": "USB OTG VBUS sense",
    "PB6": "CS43L22 audio DAC SCL (I2C address 0x4A)",
    "PB9": "CS43L22 audio DAC SDA",
    "PB10": "MP45DT02 microphone CLK input",
    "PC7": "CS43L22 MCLK input",
    "PD12": "green LED", "PD13": "orange LED", "PD14": "red LED", "PD15": "blue LED",
}


def check_bus(kind, table, id, given):
    """The fixed pins of hardware bus `id`; raises as the port does for a missing bus or other pins."""
    if id in NO_UART and kind == "UART":
        raise ValueError("UART(%d) doesn't exist (%s)" % (id, NO_UART[id]))
    pins = table.get(id)
    if pins is None:
        raise ValueError("%s(%r) doesn't exist" % (kind, id))
    for want, got in zip(pins, given):
        if got is not None and _name(got) != want:
            raise ValueError("explicit choice of pins is not implemented: %s(%d) uses %s/%s" % (
                kind, id, pins[0], pins[1]))
    return pins


def _name(pin):
    return pin.id if isinstance(pin, Pin) else pin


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
            if self._mode == Pin.IN:
                EVENTS.append(("pin_read", self.id))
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


# The boot menu (ports/stm32/boardctrl.c): the user button held at reset steps every 600 ms
# through these modes, showing each on LED2/LED3 (green PD12 / orange PD13); release selects.
BOOT_MODES = (("normal", ("PD12",)), ("safe", ("PD13",)), ("reformat", ("PD12", "PD13")))
BOOT_STEP_MS = 600


def boot_menu(held_ms):
    """The button released held_ms after reset -> (mode, LEDs lit): "safe" skips boot.py and
    main.py; "reformat" erases the filesystem (every file lost) and makes a fresh one."""
    return BOOT_MODES[(held_ms // BOOT_STEP_MS) % len(BOOT_MODES)]
