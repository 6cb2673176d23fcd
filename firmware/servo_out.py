"""Servo output: the tick's servo values -> one SYNC WRITE (with feed-forward speeds); bus time and rate budget."""
import rx28

HEALTH_RETURN_DELAY_US = 500  # RX-28 factory return delay (register 5 = 250 x 2 us)
COMPUTE_BUDGET_US = 6000   # worst tick compute time assumed on the STM32F4, for `rate`


class ServoOut:
    """The 12 servo values of the tick (`units`, written by the IK) and the frame that sends them."""

    def __init__(self, cfg, bus):
        self.cfg = cfg
        self.bus = bus
        self.units = [0] * 12
        self._sent = [0] * 12  # servo values of the last frame
        self.frame = rx28.SyncPositionFrame(cfg.servo_ids)
        self.frames = 0  # frames sent
        self.bus_us = rx28.wire_us(rx28.sync_write_len(12, 4), cfg.servo_baud)
        self.retime()

    def retime(self):
        """Moving speed per servo unit moved in one tick, x 256 (after a rate change): 0.2933 deg
        per unit, 0.666 deg/s per moving-speed unit (0.111 rpm)."""
        self._ff_gain = int(256 * 0.2933 / (0.666 * self.cfg.period) + 0.5)

    def send(self, speed, ff):
        """One SYNC WRITE of every servo value at moving speed `speed`, or with ff at the speed
        that makes each servo arrive at its goal just as the next tick starts (0 = full speed)."""
        frame, units, prev = self.frame, self.units, self._sent
        for n in range(12):
            u = units[n]
            if ff:
                d = u - prev[n] if u > prev[n] else prev[n] - u
                speed = (d * self._ff_gain) >> 8
                speed = 1 if speed < 1 else (rx28.SPEED_MAX if speed > rx28.SPEED_MAX else speed)
            frame.set(n, u, speed)
            prev[n] = u
        buf = frame.seal()  # None only if a servo value was refused (never set)
        if buf is not None and self.bus is not None:
            self.bus.send(buf, len(buf))
            self.frames += 1

    def tick_bus_us(self, health):
        """Bus time of one tick: the SYNC WRITE, plus with health on the READ of one servo
        (request, the servo's return delay, reply)."""
        if not health:
            return self.bus_us
        baud = self.cfg.servo_baud
        return self.bus_us + rx28.wire_us(8, baud) + HEALTH_RETURN_DELAY_US + rx28.wire_us(10, baud)

    def rate_problem(self, hz, health):
        """Why a tick rate of hz does not fit the bus and the compute budget, or None."""
        bus = self.tick_bus_us(health)
        need = bus + COMPUTE_BUDGET_US
        period = 1000000 // hz
        if need <= period:
            return None
        return "rate %d Hz needs %d us per tick (bus %d + compute %d) but the period is %d us; raise the servo baud" % (
            hz, need, bus, COMPUTE_BUDGET_US, period)
