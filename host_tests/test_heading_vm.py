"""In the MicroPython VM: the per-tick IMU read, heading update and heading hold allocate nothing on the heap."""
import os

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


HOLD_CODE = r'''
import sys, json, gc
sys.path.append('/scn')
import scenario
ctl, phone, clock, uart, replies = scenario.make(keep_frames=False, with_health=True)
if IMU:
    scenario.attach_imu(ctl)
scenario.advance(ctl, phone, clock, 3.5)  # stand up, the bias at rest
phone.timeout_ms = 0
phone.feed(b"walk 2.5 0 0 3 30\r\n", clock.ms)
heap = 0
for i in range(300):
    clock.ms += 40
    gc.collect()
    gc.disable()
    a = gc.mem_alloc()
    ctl.plan()  # the tick and the planning before it
    ctl.tick()
    b = gc.mem_alloc()
    gc.enable()
    if i >= 50:
        heap += b - a
print(json.dumps({"heap": heap, "active": bool(IMU) and ctl.steer.active, "mode": ctl.mode}))
'''


def test_the_hold_allocates_nothing_per_tick_while_its_correction_holds():
    """A walk held on a still gyro allocates exactly what the same walk without IMU does: the
    hold's per-tick error sum and its per-segment control law are integer work."""
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    src = open(os.path.join(os.path.dirname(__file__), "..", "tools", "scenario.py")).read()
    runs = [mpvm.run_json(HOLD_CODE.replace("IMU", imu), files={"/scn/scenario.py": src})
            for imu in ("False", "True")]
    assert runs[0]["mode"] == runs[1]["mode"] == "walk" and runs[1]["active"]
    assert runs[1]["heap"] == runs[0]["heap"]
