"""Twelve RX-28s on one bus answering PING, READ and WRITE from a register file, allocating nothing per call.

The servo UART of the VM benches (tools/ramboard.py, tools/bench_sessions.py): pure MicroPython,
no imports, so its own code never counts as the firmware's heap."""


def serve(uart, src, end, buf):
    """readinto() for uart: src[uart.pos:end] into buf, as much as fits -> count, None when nothing is left."""
    k = end - uart.pos
    if k <= 0:
        return None
    if k > len(buf):
        k = len(buf)
    p = uart.pos
    for i in range(k):
        buf[i] = src[p + i]
    uart.pos = p + k
    return k


class IdleUART:
    """What the benches' UARTs do alike, at once: nothing."""

    def init(self, *a, **kw):
        pass

    def flush(self):
        pass

    def txdone(self):
        return True

    def irq(self, *a, **kw):
        return None

    def deinit(self):
        pass


class ServoUART(IdleUART):
    """The servo bus: registers of servos 1-12 (64 bytes each), a status reply for every
    instruction to one servo; SYNC WRITE and broadcasts get none."""

    def __init__(self):
        self.regs = bytearray(64 * 256)
        self.reply = bytearray(64)
        self.n = 0
        self.pos = 0
        self.silent = 0  # id of a servo that does not answer (0: none)
        self.syncs = 0   # SYNC WRITE frames received

    def setup(self, centres):
        """Every servo well (14.8 V, 35 C) at its centre, centres[sid]."""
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
        return serve(self, self.reply, self.n, buf)

    def read(self, n=-1):
        return None
