"""Test helper: the phone, the controller and a real rx28_bus.Bus on the stub UART, answered by simulated servos."""
import controller
import health
import machine
import phone
import rx28_bus
from robot_config import RobotConfig
from tools.sim.servos import ServoBus


class Rig:
    """`servos` answer the firmware's bytes (tools/sim/servos.py); `bench` ({label: id}) puts only
    those servos on the bus, as a builder setting IDs does; `stand`: torque on and stood up."""

    def __init__(self, tmp_path, zero_error=0, seed=1, with_health=True, bench=None, stand=True):
        machine.reset_stub()
        self.cfg = RobotConfig()
        self.path = tmp_path / "calib.json"
        self.servos = ServoBus(self.cfg.servo_ids, self.cfg.centres, zero_error, seed)
        if bench is not None:
            self.servos.servos.clear()
            for label, sid in bench.items():
                self.servos.add(label, sid).set_u16(36, 400 + 10 * len(self.servos.servos))
        uart = machine.UART(6, 57600)
        uart.peer = self.servos.receive
        self.bus = rx28_bus.Bus(uart, machine.Pin("PC8", machine.Pin.OUT), 57600)
        self.ms = 0
        self.lines = []
        self.mon = health.HealthMonitor(self.cfg, self.bus) if with_health else None
        self.ctl = controller.Controller(self.cfg, self.bus, self.lines.append, lambda: self.ms, health=self.mon)
        self.phone = phone.Phone(self.ctl, self.lines.append, str(self.path))
        if stand:
            self.say("torque on")
            self.run(2.7)

    def say(self, text):
        self.lines.clear()
        self.phone.feed(text.encode() + b"\r\n", self.ms)
        return self.lines[0] if self.lines else None

    def run(self, seconds):
        for _ in range(int(seconds * 25)):
            self.ms += 40
            self.ctl.plan(self.ms)
            self.ctl.tick()
            self.phone.poll(self.ms)

    def servo(self, sid):
        return self.servos.servos[sid]

    def ids(self):
        """{label: the ID in its register 3} of every servo on the bus."""
        return {label: s.t[3] for label, s in self.servos.servos.items()}
