"""VM side of `make bench-ram`: a board (machine, clock, phone, servo bus) that allocates nothing per call.

Runs under MicroPython (the npm WebAssembly VM), installed as the `machine` and `time` modules
before firmware/main.py runs unmodified. Every object the model hands out (pins, UARTs, the timer,
the watchdog, the phone's bytes) exists before the baseline is taken, and its methods allocate
nothing (check() proves it), so the heap figures are the firmware's alone. The timer fires the
firmware's tick from sleep_ms() on simulated time; each tick is measured with the collector
paused. tools/bench_ram.py drives it from the top level, where this VM's collector frees."""
import gc
import sys
from array import array

_MASK = (1 << 30) - 1  # the board's 30-bit tick counters (1 << 30 itself is no small int)
_HALF = 1 << 29
MAX_SEGMENTS = 16


class Stop(BaseException):
    """Raised from sleep_ms() at the stop time: main.py's loop ends without its `except`."""


# ---- results, preallocated (a list that grew would count as the firmware's heap) ----
R = array("i", [0] * 64)                      # scratch figures read by the host
SEG_TICKS = array("i", [0] * MAX_SEGMENTS)    # ticks in each segment
SEG_BYTES = array("i", [0] * MAX_SEGMENTS)    # heap bytes allocated by those ticks
SEG_MAX = array("i", [0] * MAX_SEGMENTS)      # the largest single tick
SEG_ALL = array("i", [0] * MAX_SEGMENTS)      # everything allocated in the segment (ticks + loop)
SEG_ERRS = array("i", [0] * MAX_SEGMENTS)     # reply lines starting with "err" or "! fault"
BOOT_MODULES = ()                             # modules present at the baseline (the stubs)
BASE = array("i", [0, 0])                     # baseline heap, last measured heap

now_us = 0
seg = -1
seg_start = 0
next_tick_us = 0
period_us = 40000
script = ()       # ((t_ms, kind, data), ...): kind 0 send bytes, 1 begin segment, 2 stop, 3 call HOOKS[data]()
HOOKS = {}        # name -> function, for tests that act on the board at a scripted time
script_i = 0
MAIN = None       # main.py's globals while it runs
echo = False      # print what the robot says (debugging the scenarios; allocates)


# ---- the `time` module ----

def ticks_ms():
    return (now_us // 1000) & _MASK


def ticks_us():
    global now_us
    now_us += 5  # a busy-wait on the clock makes time pass
    return now_us & _MASK


def ticks_diff(a, b):
    return ((a - b + _HALF) & _MASK) - _HALF


def ticks_add(t, d):
    return (t + d) & _MASK


def sleep_us(us):
    sleep_ms(us // 1000)


def sleep(s):
    sleep_ms(int(s * 1000))


def sleep_ms(ms):
    """Simulated time passes: the timer ticks, the phone's scripted bytes arrive, Stop at the end."""
    global now_us, next_tick_us
    end = now_us + ms * 1000
    while next_tick_us <= end:
        if next_tick_us > now_us:
            now_us = next_tick_us
        next_tick_us += period_us
        TIMER.fire()
    now_us = end
    _run_script()


def _run_script():
    global script_i, seg, seg_start
    t = now_us // 1000
    while script_i < len(script) and script[script_i][0] <= t:
        ev = script[script_i]
        script_i += 1
        if ev[1] == 0:
            BT.arrive(ev[2])
        elif ev[1] == 3:
            HOOKS[ev[2]]()
        else:
            a = gc.mem_alloc()
            if seg >= 0:
                SEG_ALL[seg] += a - seg_start
            if ev[1] == 2:
                raise Stop()
            seg = ev[2]
            seg_start = a


# ---- the `machine` module ----

class _Pin:
    def __init__(self, name):
        self.name = name
        self.level = 0

    def init(self, *a, **kw):
        pass

    def value(self, v=None):
        if v is None:
            return self.level
        self.level = 1 if v else 0

    def on(self):
        self.level = 1

    def off(self):
        self.level = 0

    def irq(self, *a, **kw):
        return None


class _PinClass:
    """machine.Pin: the pin constants, and Pin(name, ...) -> the pin made at setup (no allocation
    on the board either: stm32 pins live in flash)."""
    IN = 0
    OUT = 1
    OPEN_DRAIN = 2
    PULL_UP = 1
    PULL_DOWN = 2
    IRQ_RISING = 1
    IRQ_FALLING = 2

    def __init__(self):
        self.pins = {}

    def __call__(self, name, *a, **kw):
        p = self.pins.get(name)
        if p is None:
            raise ValueError("ramboard: pin %s not made at setup" % name)
        return p

    def make(self, name):
        self.pins[name] = _Pin(name)


class _UART:
    """What both UARTs do alike: nothing, at once."""

    def init(self, *a, **kw):
        pass

    def _serve(self, src, end, buf):
        """readinto(): src[pos:end] into buf, as much as fits -> count, None when nothing is left."""
        k = end - self.pos
        if k <= 0:
            return None
        if k > len(buf):
            k = len(buf)
        p = self.pos
        for i in range(k):
            buf[i] = src[p + i]
        self.pos = p + k
        return k

    def flush(self):
        pass

    def txdone(self):
        return True

    def irq(self, *a, **kw):
        return None

    def deinit(self):
        pass


_ERR = b"err"
_FAULT = b"! fault"


class _PhoneUART(_UART):
    """The Bluetooth UART: scripted bytes in, reply lines counted (not kept) out."""

    def __init__(self):
        self.data = b""
        self.pos = 0
        self.last_buf = None  # main.py's receive buffer, kept referenced past Stop
        self.col = 0   # position in the line being written
        self.cand = 3  # prefixes it may still start with: 1 "err", 2 "! fault"

    def arrive(self, data):
        self.data = data
        self.pos = 0

    def any(self):
        return len(self.data) - self.pos

    def readinto(self, buf, n=-1):
        self.last_buf = buf
        return self._serve(self.data, len(self.data), buf)

    def write(self, text):
        # main.py writes its output queue in chunks (bt_out): lines are found byte by byte
        n = len(text)
        for i in range(n):
            b = text[i]
            if b == 10:
                self.col, self.cand = 0, 3
                continue
            c, m = self.col, self.cand
            if m & 1 and (c >= 3 or b != _ERR[c]):
                m &= 2
            if m & 2 and (c >= 7 or b != _FAULT[c]):
                m &= 1
            if (m & 1 and c == 2) or (m & 2 and c == 6):
                if seg >= 0:
                    SEG_ERRS[seg] += 1
                m = 0
            self.col, self.cand = c + 1, m
        if echo:
            print(bytes(text).decode(), end="")
        return n



class _ServoUART(_UART):
    """The servo bus: 12 RX-28s answering PING, READ and WRITE from a register file."""

    def __init__(self):
        self.regs = bytearray(64 * 256)
        self.reply = bytearray(64)
        self.n = 0
        self.pos = 0
        self.silent = 0  # id of a servo that does not answer (0: none)
        self.syncs = 0   # SYNC WRITE frames received

    def setup(self, centres):
        r = self.regs
        for sid in range(1, 13):
            o = sid * 64
            r[o] = 28  # model number
            r[o + 5] = 250  # return delay, 2 us units
            r[o + 36] = centres[sid] & 255
            r[o + 37] = centres[sid] >> 8
            r[o + 42] = 148  # 14.8 V
            r[o + 43] = 35   # C

    def write(self, buf):
        n = len(buf)
        if n < 6 or buf[0] != 255 or buf[1] != 255:
            return n
        sid = buf[2]
        inst = buf[4]
        r = self.regs
        if inst == 0x83:  # SYNC WRITE: goals of every servo, no reply
            self.syncs += 1
            addr = buf[5]
            ln = buf[6]
            o = 7
            while o + ln < n:
                b = buf[o] * 64 + addr
                for j in range(ln):
                    r[b + j] = buf[o + 1 + j]
                o += ln + 1
            return n
        if sid == 254 or sid == 0 or sid > 12:
            if sid == 254 and inst == 3:
                for s in range(1, 13):
                    for j in range(n - 7):
                        r[s * 64 + buf[5] + j] = buf[6 + j]
            return n
        if sid == self.silent:
            return n
        q = self.reply
        np = 0
        if inst == 2:  # READ
            addr = buf[5]
            np = buf[6]
            for j in range(np):
                q[5 + j] = r[sid * 64 + addr + j]
        elif inst == 3:  # WRITE
            for j in range(n - 7):
                r[sid * 64 + buf[5] + j] = buf[6 + j]
        q[0] = 255
        q[1] = 255
        q[2] = sid
        q[3] = np + 2
        q[4] = 0
        s = 0
        for j in range(2, 5 + np):
            s += q[j]
        q[5 + np] = ~s & 255
        self.n = 6 + np
        self.pos = 0
        return n

    def any(self):
        return self.n - self.pos

    def readinto(self, buf, n=-1):
        return self._serve(self.reply, self.n, buf)

    def read(self, n=-1):
        return None



class _I2C:
    """An I2C bus with an MPU-6050 at 0x68 (WHO_AM_I answers, everything else reads 0)."""

    def __init__(self):
        self.regs = bytearray(128)
        self.regs[0x75] = 0x68

    def __call__(self, *a, **kw):
        return self

    def init(self, *a, **kw):
        pass

    def scan(self):
        return [0x68]

    def readfrom_mem_into(self, addr, reg, buf, addrsize=8):
        if addr != 0x68:
            raise OSError(19)
        r = self.regs
        for i in range(len(buf)):
            buf[i] = r[(reg + i) & 127]

    def writeto_mem(self, addr, reg, buf, addrsize=8):
        if addr != 0x68:
            raise OSError(19)
        r = self.regs
        for i in range(len(buf)):
            if reg + i != 0x75:
                r[(reg + i) & 127] = buf[i]


class _UARTClass:
    def __init__(self):
        self.uarts = {}

    def __call__(self, id, *a, **kw):
        return self.uarts[id]


class _Timer:
    ONE_SHOT = 0
    PERIODIC = 1

    def __init__(self):
        self.callback = None

    def __call__(self, *a, **kw):
        return self

    def init(self, mode=1, period=40, callback=None, freq=None):
        global period_us, next_tick_us
        self.callback = callback
        p = 1000000 // freq if freq else period * 1000
        if p != period_us or next_tick_us == 0:
            period_us = p
            next_tick_us = now_us + p

    def deinit(self):
        self.callback = None

    def fire(self):
        cb = self.callback
        if cb is None:
            return
        gc.disable()
        a = gc.mem_alloc()
        cb(self)
        d = gc.mem_alloc() - a
        gc.enable()
        if seg >= 0:
            SEG_TICKS[seg] += 1
            SEG_BYTES[seg] += d
            if d > SEG_MAX[seg]:
                SEG_MAX[seg] = d


class _WDT:
    def __init__(self):
        self.feeds = 0

    def __call__(self, *a, **kw):
        return self

    def feed(self):
        self.feeds += 1


Pin = _PinClass()
I2C = _I2C()
SoftI2C = I2C
UART = _UARTClass()
TIMER = _Timer()
Timer = TIMER
WDT = _WDT()
BT = _PhoneUART()
SERVOS = _ServoUART()


def reset():
    raise Stop()


PWRON_RESET = 1
WDT_RESET = 3


def reset_cause():
    return PWRON_RESET


class _MicroPython:
    """`micropython` as on the board: this VM's lacks alloc_emergency_exception_buf."""

    def __init__(self, real):
        self.real = real

    def alloc_emergency_exception_buf(self, n):
        pass

    def const(self, x):
        return x

    def schedule(self, f, arg):
        f(arg)
        return True

    def mem_info(self, *a):
        pass

    def heap_lock(self):
        return 0

    def heap_unlock(self):
        return 0


def freq(*a):
    return 168000000


def idle():
    pass


# ---- driven from the host, one top-level chunk at a time ----

def setup(pins, bt_id, servo_id, centres):
    """Make every object the board hands out, and install this module as machine and time."""
    for p in pins:
        Pin.make(p)
    UART.uarts[bt_id] = BT
    UART.uarts[servo_id] = SERVOS
    SERVOS.setup(centres)
    import micropython
    me = sys.modules[__name__]
    sys.modules["machine"] = me
    sys.modules["time"] = me
    sys.modules["micropython"] = _MicroPython(micropython)


def check():
    """The model's per-call methods allocate nothing: -> bytes they allocated (must be 0)."""
    p = Pin.pins[next(iter(Pin.pins))]
    frame = bytearray(b"\xff\xff\x01\x04\x02\x28\x04\xcc")
    buf = bytearray(16)
    gc.disable()
    a = gc.mem_alloc()
    for _ in range(3):
        p.value(1)
        p.value()
        SERVOS.write(frame)
        SERVOS.any()
        SERVOS.readinto(buf)
        BT.any()
        WDT.feed()
        ticks_ms()
        ticks_diff(ticks_us(), 0)
    d = gc.mem_alloc() - a
    gc.enable()
    return d


SCRIPTS = ()


def load(scripts):
    """Every scripted session of the run (made before the baseline): ((t_ms, kind, data), ...)."""
    global SCRIPTS
    SCRIPTS = scripts


def select(k):
    global script
    script = SCRIPTS[k]


def base():
    global BOOT_MODULES
    BOOT_MODULES = tuple(sys.modules)  # the stubs: what release() keeps
    BASE[0] = gc.mem_alloc()


def measure(i):
    """Heap kept over the baseline into R[i] (call from a fresh chunk after gc.collect())."""
    R[i] = gc.mem_alloc() - BASE[0]


def delta(i):
    """Heap kept since the last delta() into R[i]."""
    m = gc.mem_alloc()
    R[i] = m - BASE[1]
    BASE[1] = m


def go(path):
    """Run main.py from source, as the board does, until the script's stop."""
    global MAIN
    MAIN = {"__name__": "__main__"}
    with open(path) as f:
        src = f.read()
    code = compile(src, "main.py", "exec")
    src = None
    try:
        exec(code, MAIN)
    except Stop:
        pass


def loaded(names, i):
    """Bit k of R[i] set when names[k] is imported now."""
    m = 0
    for k in range(len(names)):
        if names[k] in sys.modules:
            m |= 1 << k
    R[i] = m


def release():
    """Forget the firmware's objects and modules (the next go() boots afresh, as after a reset)
    and rewind the clock."""
    global MAIN, now_us, next_tick_us, script_i, seg, seg_start
    MAIN = None
    for name in [n for n in sys.modules if n not in BOOT_MODULES]:
        del sys.modules[name]
    TIMER.callback = None
    BT.last_buf = None
    BT.arrive(b"")
    now_us = 0
    next_tick_us = 0
    script_i = 0
    seg = -1
    seg_start = 0


def imported(name, i):
    """Import one module with the collector paused: bytes allocated -> R[i]."""
    gc.disable()
    a = gc.mem_alloc()
    try:
        __import__(name)
    except SystemExit:  # a probe: its code loaded, nothing ran
        pass
    R[i] = gc.mem_alloc() - a
    gc.enable()
