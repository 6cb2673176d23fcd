"""Servo output: the tick's servo values -> a goal-position SYNC WRITE (speeds only when they change),
and the bus plan of a tick with its health READ (baud.budget says which rates fit)."""
import rx28

HEALTH_RETURN_DELAY_US = 500  # RX-28 factory return delay (register 5 = 250 x 2 us; `servo delay`)
# The worst tick's compute time on the STM32F4, bus time aside (the `rate` and `baud` budget):
# its worst ordinary tick measured on the Cortex-M4F, 0.90 M instructions (instruction-counted,
# frozen build, BOARD_NOTES 2026-12-18), at 1.5 cycles an instruction (an M4 at 168 MHz running
# from flash takes 1.2-1.5) is 0.90e6 x 1.5 / 168 MHz = 8036 us (the qemu rig's worst tick that ran
# no collection: 0.84-0.86 M, a trot at 100 Hz). Issue 22's target of 0.5 M instructions would
# make it 4464 us.
COMPUTE_BUDGET_US = 8036
READS_PER_SECOND = 2       # every servo's health is read at least this often
POS_BYTES = rx28.sync_write_len(12, 2)    # 44: goal positions only
SPEED_BYTES = rx28.sync_write_len(12, 4)  # 68: goal positions + moving speeds


def health_us(baud, delay_us=HEALTH_RETURN_DELAY_US):
    """Bus time of one health READ: request, the servo's return delay, reply (4 bytes)."""
    return rx28.wire_us(8, baud) + delay_us + rx28.wire_us(10, baud)


class ServoOut:
    """The 12 servo values of the tick (`units`, written by the IK) and the frames that send them."""

    def __init__(self, cfg, bus):
        self.cfg = cfg
        self.bus = bus
        self.units = [0] * 12
        self._sent = [0] * 12  # servo values of the last frame
        self._want = [0] * 12  # moving speeds of this tick
        self._held = [-1] * 12  # moving speed each servo holds (-1: never written)
        self.pos_frame = rx28.SyncPositionFrame(cfg.servo_ids, speed=False)
        self.speed_frame = rx28.SyncPositionFrame(cfg.servo_ids)
        self._pos_ready = False  # pos_frame holds the values of _sent, sealed (a still tick resends it)
        self.frames = 0  # frames sent
        self.speed_frames = 0  # of which carried moving speeds
        self.retime()
        self.bus_us = self.pos_us  # bus time of the last tick (frame + health read)

    def retime(self):
        """After a rate or baud change: the feed-forward gain (moving speed per servo unit moved
        in one tick, x 256: 0.2933 deg per unit, 0.666 deg/s per moving-speed unit) and the bus
        plan: frame and read times, whether a speed write leaves room for the read, and how
        many ticks may pass between reads (every servo read READS_PER_SECOND times a second)."""
        cfg = self.cfg
        self._ff_gain = int(256 * 0.2933 / (0.666 * cfg.period) + 0.5)
        baud = cfg.servo_baud
        self.pos_us = rx28.wire_us(POS_BYTES, baud)
        self.speed_us = rx28.wire_us(SPEED_BYTES, baud)
        self.read_us = health_us(baud, cfg.servo_delay_us)
        room = 1000000 // cfg.tick_hz - COMPUTE_BUDGET_US - self.pos_us
        self.speed_and_read = room >= self.speed_us - self.pos_us + self.read_us
        every = cfg.tick_hz // (READS_PER_SECOND * len(cfg.servo_ids))
        self.read_every = every if every > 1 else 1

    def send(self, speed, ff, read_due):
        """One SYNC WRITE of every servo value. Moving speeds (`speed`, or with ff the speed that
        makes each servo arrive at its goal just as the next tick starts; 0 = full speed) go
        out only when a servo's differs from the one it holds, and not on a tick whose health
        read is due unless both fit. -> True when the tick has room for the health read."""
        units, prev = self.units, self._sent
        want, held = self._want, self._held  # (4 names at once would build a tuple per tick)
        changed = moved = False
        for n in range(12):
            u = units[n]
            if u != prev[n]:
                moved = True
            if ff:
                d = u - prev[n] if u > prev[n] else prev[n] - u
                speed = (d * self._ff_gain) >> 8
                speed = 1 if speed < 1 else (rx28.SPEED_MAX if speed > rx28.SPEED_MAX else speed)
            want[n] = speed
            if speed != held[n]:
                changed = True
            prev[n] = u
        with_speed = changed and (self.speed_and_read or not read_due)
        if moved:
            self._pos_ready = False
        if with_speed or not self._pos_ready:
            frame = self.speed_frame if with_speed else self.pos_frame
            for n in range(12):
                frame.set(n, units[n], want[n])
            buf = frame.seal()  # None only if a servo value was refused (never set)
            if not with_speed:
                self._pos_ready = buf is not None
        else:  # the same positions as the goal-position frame already built and sealed: resend it
            buf = self.pos_frame.buf
        # 0 sent: a main-loop transaction holds the bus (rx28_bus); the next tick sends again
        if buf is not None and self.bus is not None and self.bus.send(buf, len(buf)):
            self.frames += 1
            if with_speed:
                self.speed_frames += 1
                for n in range(12):
                    held[n] = want[n]
        self.bus_us = self.speed_us if with_speed else self.pos_us
        return self.speed_and_read or not with_speed
