"""In the MicroPython VM: the per-tick IMU read and heading update allocate nothing on the heap."""
import pytest

from tools import mpvm

# A chip on a fake bus that allocates nothing either: 8 FIFO samples per tick, a little noise.
CODE = """
import gc, json
import heading, mpu6050

class Bus:
    def __init__(self):
        self.regs = bytearray(128)
        self.regs[0x75] = 0x68
        self.k = 0
    def writeto_mem(self, addr, reg, buf):
        self.regs[reg] = buf[0]
    def readfrom_mem_into(self, addr, reg, buf):
        n = len(buf)
        if reg == 0x72:
            buf[0] = 0
            buf[1] = 16
        elif reg == 0x74:
            for i in range(0, n, 2):
                self.k += 1
                buf[i] = 0x01
                buf[i + 1] = self.k & 7
        elif reg == 0x3B:
            for i in range(n):
                buf[i] = 0
            buf[4] = 0x40
            buf[5] = self.k & 3
        else:
            for i in range(n):
                buf[i] = self.regs[reg + i]

hd = heading.Heading(mpu6050.MPU6050(Bus()), 25)
assert hd.start() is None
out = {}


def measure(still, n):
    for i in range(30):  # the first calibration window, then steady state
        hd.update(still)
    gc.collect()
    gc.disable()
    a = gc.mem_alloc()
    for i in range(n):
        hd.update(still)
    b = gc.mem_alloc()
    gc.enable()
    return (b - a) / n


out["still"] = measure(True, 300)  # over a window restart (BIAS_MAX samples)
out["moving"] = measure(False, 100)
out["calibrated"] = hd.calibrated
out["ok"] = hd.ok
print(json.dumps(out))
"""


def test_heading_update_allocates_nothing_per_tick():
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    res = mpvm.run_json(CODE)
    assert res["ok"] and res["calibrated"]
    assert res["still"] == 0 and res["moving"] == 0
