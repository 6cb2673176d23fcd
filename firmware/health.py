"""Servo health: round-robin READ of load/voltage/temperature, fault rules with hysteresis, torque restore."""
from compat import const
import rx28
from robot_config import N_SERVOS

# Motion-stopping causes (fault() reports them; cleared() waits for all of them to go):
#   "not answering"        MISS_LIMIT consecutive polls without a valid status packet
#   "overheating 72 C"     temperature > max_temperature or the servo's overheating bit;
#                          clears once the temperature is <= max_temperature - TEMP_HYST_C
#                          and the bit is gone
#   "overload"             overload bit (clears when the bit is gone)
#   "input voltage error"  input voltage bit: outside the servo's own limits (clears with the bit)
#   "battery low 13.6 V (min 14.0)"  voltage < min_voltage; clears at >= min + VOLT_HYST_DV
# A warning, once per discharge, before the cut-off: the pack below warn_dv (3.7 V a cell
# for a cut-off at 3.5: 14.8 V for 14.0), re-armed at warn_dv + VOLT_HYST_DV (take_warning()).
# Reported but not stopping (warnings(), report()): "angle limit", "range", "checksum",
# "instruction" (a rejected goal or a bad packet: the next tick rewrites everything anyway).
MISS_LIMIT = const(3)
TEMP_HYST_C = const(5)
VOLT_HYST_DV = const(3)  # 0.3 V, in the servo's 0.1 V units
HEALTH_ADDR = const(40)  # PRESENT_LOAD (2), PRESENT_VOLTAGE (1), PRESENT_TEMPERATURE (1)
HEALTH_COUNT = const(4)
TORQUE_LIMIT_MAX = const(1023)
SHUTDOWN_DEFAULT = const(0x24)  # RX-28 Alarm Shutdown (18) factory value: overheating + overload

_NO_ERROR = (rx28.OK, rx28.SERVO_ERROR)
_STOP_ERRORS = rx28.ERR_OVERLOAD | rx28.ERR_VOLTAGE  # error bits that stop motion (_stopping)
_WARN_BITS = ((rx28.ERR_ANGLE, "angle limit"), (rx28.ERR_RANGE, "range"),
              (rx28.ERR_CHECKSUM, "checksum"), (rx28.ERR_INSTRUCTION, "instruction"))


def warn_level(min_dv):
    """The warning level for a cut-off (0.1 V): 3.7 V a cell where the cut-off is 3.5."""
    return (min_dv * 37 + 17) // 35


def _dv_text(dv):
    return "%d.%d" % (dv // 10, dv % 10)


def bus_reader(bus):
    """read(sid, addr, count) -> (code, params, error) over an rx28_bus.Bus.

    params is the bus's own buffer (valid until the next bus call), None when nothing was read."""
    def read(sid, addr, count):
        c = bus.read(sid, addr, count)
        if c == rx28.OK or c == rx28.SERVO_ERROR:
            return c, bus.params, bus.last_error
        return c, None, 0
    return read


def scan(ping, ids=None):
    """ping(sid) -> (code, model) over ids (default 1..12) -> ([(id, model) answering], [missing ids])."""
    found = []
    missing = []
    for sid in (range(1, N_SERVOS + 1) if ids is None else ids):
        try:
            c, model = ping(sid)
        except Exception:  # noqa: BLE001 - a failing bus counts as no answer
            c, model = -1, -1
        if c == rx28.OK or c == rx28.SERVO_ERROR:
            found.append((sid, model))
        else:
            missing.append(sid)
    return found, missing


class HealthMonitor:
    """Health of the 12 servos from one short READ per call of poll_one(); pure logic, bus injected.

    bus: an rx28_bus.Bus, read split in two so that the tick never waits on the bus: poll_one()
    records the reply to the request it sent the call before (it arrived in between), then asks
    the next servo. Or a callable read(sid, addr, count) -> (code, bytes-like or None, error
    byte) with rx28 result codes, answered at once. Values are None until a servo answers.
    """

    def __init__(self, cfg, bus, min_voltage=14.0, max_temperature=70, shutdown_mask=SHUTDOWN_DEFAULT):
        self.ids = list(cfg.servo_ids)
        self.bus = None if callable(bus) else bus
        self.read = bus if callable(bus) else bus_reader(bus)
        self._asked = -1  # index of the servo whose reply the bus is holding, -1: none
        self.config_error = self.set_limits(min_voltage, max_temperature)
        if self.config_error:
            self.set_limits(14.0, 70)
        self.shutdown_mask = shutdown_mask if isinstance(shutdown_mask, int) else SHUTDOWN_DEFAULT
        n = len(self.ids)
        self.next = 0  # index of the servo the next poll_one() reads
        self.polls = 0
        self.voltage_dv = [None] * n  # 0.1 V units
        self.temperature = [None] * n  # C
        self.load = [None] * n  # signed %, negative = CW
        self.error = [0] * n  # error byte of the last status packet
        self.answered = [None] * n  # last poll got a valid reply (None: never polled)
        self.misses = [0] * n  # consecutive polls without a valid reply
        self.last_code = [None] * n
        self._hot = [False] * n  # latched until the temperature falls through the hysteresis
        self._low = [False] * n
        self._shut = [False] * n  # saw an alarm-shutdown bit: torque limit is 0 on the servo
        self._warned = False  # the pack went below warn_dv (re-armed above it + hysteresis)
        self.warn_due = -1  # the reading (0.1 V) of a warning not yet sent, -1: none

    def set_limits(self, min_voltage, max_temperature):
        """Change the thresholds (V, C) -> None or an error string (nothing changed then)."""
        for v in (min_voltage, max_temperature):
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                return "limits must be numbers"
        if not (5.0 <= min_voltage <= 25.0 and 20 <= max_temperature <= 150):
            return "min voltage must be 5..25 V and max temperature 20..150 C"
        self.min_dv = int(min_voltage * 10 + 0.5)
        self.warn_dv = warn_level(self.min_dv)
        self.max_temp = int(max_temperature)
        return None

    def clears(self, reason):
        """When a stopping reason goes away (its hysteresis), as words for the phone, or ""."""
        if reason.startswith("overheating"):
            return "clears at %d C or cooler" % (self.max_temp - TEMP_HYST_C)
        if reason.startswith("battery low"):
            return "clears at %s V" % _dv_text(self.min_dv + VOLT_HYST_DV)
        return ""

    def index(self, sid):
        for n in range(len(self.ids)):
            if self.ids[n] == sid:
                return n
        return -1

    def poll_one(self):
        """READ 4 bytes from address 40 of the next servo (round-robin) -> its id. Over a Bus the
        reply is recorded at the next call; a servo that stays silent costs one look per call."""
        n = self.next
        self.next = (n + 1) % len(self.ids)
        sid = self.ids[n]
        self.polls += 1
        bus = self.bus
        if bus is None:
            try:
                code, data, err = self.read(sid, HEALTH_ADDR, HEALTH_COUNT)
            except Exception:  # noqa: BLE001 - a raising bus counts as a miss, never stops the tick
                code, data, err = -1, None, 0
            self._record(n, code, data, err)
            return sid
        asked = self._asked
        self._asked = -1
        try:
            if asked >= 0:
                code = bus.collect()
                if code is not None:  # None: a command used the bus in between, no verdict
                    self._record(asked, code, bus.params if code in _NO_ERROR else None, bus.last_error)
            if bus.request(sid, HEALTH_ADDR, HEALTH_COUNT):
                self._asked = n
        except Exception:  # noqa: BLE001 - a raising bus counts as a miss, never stops the tick
            self._record(n, -1, None, 0)
        return sid

    def record(self, sid, code, data, err):
        """Feed one reply (as the read callable returns it) for servo sid -> False for unknown ids."""
        n = self.index(sid)
        if n < 0:
            return False
        self._record(n, code, data, err)
        return True

    def _record(self, n, code, data, err):
        self.last_code[n] = code
        ok = code in _NO_ERROR and data is not None and isinstance(err, int)
        if ok:
            try:
                raw_load = data[0] | (data[1] << 8)
                dv = data[2]
                temp = data[3]
                ok = (isinstance(raw_load, int) and isinstance(dv, int) and isinstance(temp, int)
                      and 0 <= err <= 255)
            except Exception:  # noqa: BLE001 - too short or not bytes
                ok = False
        if not ok:
            self.answered[n] = False
            self.misses[n] += 1
            return
        self.answered[n] = True
        self.misses[n] = 0
        self.error[n] = err
        self.voltage_dv[n] = dv
        self.temperature[n] = temp
        v = rx28.load_signed(raw_load)
        self.load[n] = (v + 5) // 10 if v >= 0 else -((5 - v) // 10)
        if temp > self.max_temp or err & rx28.ERR_OVERHEAT:
            self._hot[n] = True
        elif temp <= self.max_temp - TEMP_HYST_C:
            self._hot[n] = False
        if dv < self.warn_dv:
            if not self._warned:
                self._warned = True
                self.warn_due = dv
        elif dv >= self.warn_dv + VOLT_HYST_DV:
            self._warned = False
        if dv < self.min_dv:
            self._low[n] = True
        elif dv >= self.min_dv + VOLT_HYST_DV:
            self._low[n] = False
        if err & self.shutdown_mask:
            self._shut[n] = True

    def _stopping(self, n):
        """Reason the servo at index n stops motion, or None."""
        if self.misses[n] >= MISS_LIMIT:
            return "not answering"
        if self._hot[n]:
            return "overheating %d C" % self.temperature[n]
        err = self.error[n]
        if err & rx28.ERR_OVERLOAD:
            return "overload"
        if err & rx28.ERR_VOLTAGE:
            return "input voltage error"
        if self._low[n]:
            return "battery low %s V (min %s)" % (_dv_text(self.voltage_dv[n]), _dv_text(self.min_dv))
        return None

    def _warnings(self, n):
        err = self.error[n]
        return [name for bit, name in _WARN_BITS if err & bit]

    def fault(self):
        """First motion-stopping (servo_id, reason) in servo order, or None."""
        # The tick asks every period: rule out every cause of _stopping() at once first.
        if not (True in self._hot or True in self._low or max(self.misses) >= MISS_LIMIT):
            for e in self.error:
                if e & _STOP_ERRORS:
                    break
            else:
                return None
        for n in range(len(self.ids)):
            why = self._stopping(n)
            if why:
                return self.ids[n], why
        return None

    def faults(self):
        """Every motion-stopping (servo_id, reason)."""
        out = []
        for n in range(len(self.ids)):
            why = self._stopping(n)
            if why:
                out.append((self.ids[n], why))
        return out

    def warnings(self):
        """Non-stopping error bits of the last replies: [(servo_id, "angle limit"|"range"|...)]."""
        out = []
        for n in range(len(self.ids)):
            for name in self._warnings(n):
                out.append((self.ids[n], name))
        return out

    def pack_dv(self):
        """The lowest voltage the servos last reported (0.1 V), -1 before any answered."""
        low = -1
        for dv in self.voltage_dv:
            if dv is not None and (low < 0 or dv < low):
                low = dv
        return low

    def battery_text(self):
        """The `status` fields: "battery_v=14.8 cutoff_v=14.0" (battery_v=? before a reading)."""
        dv = self.pack_dv()
        return " battery_v=%s cutoff_v=%s" % (_dv_text(dv) if dv >= 0 else "?", _dv_text(self.min_dv))

    def take_warning(self):
        """The low-battery warning notice due (once per discharge), or None."""
        dv = self.warn_due
        if dv < 0:
            return None
        self.warn_due = -1
        return "warning: battery %s V, below %s V: the robot stops at %s V; charge soon" % (
            _dv_text(dv), _dv_text(self.warn_dv), _dv_text(self.min_dv))

    def cleared(self):
        """True when no motion-stopping cause remains (hysteresis included)."""
        return self.fault() is None

    def needs_torque_restore(self):
        """Ids that reported an alarm-shutdown bit (torque limit now 0) and still need 34 = 1023."""
        return [self.ids[n] for n in range(len(self.ids)) if self._shut[n]]

    def torque_restored(self, sid):
        """Forget sid's pending torque restore (after writing torque limit 1023 to it)."""
        n = self.index(sid)
        if n >= 0:
            self._shut[n] = False

    def restore_torque(self, write_u16):
        """Once cleared(): write torque limit 1023 to each shut-down servo -> ids still pending.

        write_u16(sid, addr, value) -> (code, error) as rx28_bus.Bus.write_u16; nothing is written
        while a stopping cause remains."""
        if not self.cleared():
            return self.needs_torque_restore()
        for sid in self.needs_torque_restore():
            try:
                c = write_u16(sid, rx28.TORQUE_LIMIT, TORQUE_LIMIT_MAX)[0]
            except Exception:  # noqa: BLE001
                c = -1
            if c == rx28.OK or c == rx28.SERVO_ERROR:
                self.torque_restored(sid)
        return self.needs_torque_restore()

    def line(self, n):
        """One report line for the servo at index n."""
        sid = self.ids[n]
        if self.answered[n] is None:
            return "id %d: not polled yet" % sid
        if self.voltage_dv[n] is None:
            return "id %d: no answer (%d misses)" % (sid, self.misses[n])
        if not self.answered[n]:  # silent now: its readings are from its last answer
            return "id %d: %s, last answer %s V %d C load %+d %%" % (
                sid, "not answering (%d misses)" % self.misses[n] if self.misses[n] >= MISS_LIMIT
                else "missed %d" % self.misses[n], _dv_text(self.voltage_dv[n]),
                self.temperature[n], self.load[n])
        notes = []
        why = self._stopping(n)
        if why:
            notes.append(why)
        notes.extend(self._warnings(n))
        if self._shut[n]:
            notes.append("torque off")
        return "id %d: %s V %d C load %+d %% %s" % (
            sid, _dv_text(self.voltage_dv[n]), self.temperature[n], self.load[n],
            ", ".join(notes) if notes else "ok")

    def report(self):
        """Short lines, one per servo: "id 3: 14.8 V 35 C load +12 % ok"."""
        return [self.line(n) for n in range(len(self.ids))]

    def status(self, sid):
        """Last readings of servo sid as a dict (None for an unknown id)."""
        n = self.index(sid)
        if n < 0:
            return None
        dv = self.voltage_dv[n]
        return {"id": sid, "voltage": None if dv is None else dv / 10,
                "temperature": self.temperature[n], "load": self.load[n], "error": self.error[n],
                "answered": self.answered[n], "misses": self.misses[n],
                "fault": self._stopping(n), "torque_off": self._shut[n]}
