"""Servo setup from the phone: `servo id NEW` (one servo on the bus), `servo delay US`, `scan`, `battery`.

Loaded by the phone for one of these commands and released after it (phone.SETUP)."""
import rx28
from modes import MOVING, Refused, busy
from robot_config import N_SERVOS

SCAN_COUNT = 14  # READ from 0: model, firmware, ID, baud, return delay, angle limits, ..., voltage limits
CELL_DV = 35     # the cut-off: 3.5 V a cell under load (0.1 V)
PACKS = {"3s": 3, "4s": 4}
_ANSWER = (rx28.OK, rx28.SERVO_ERROR)


def _ids(ids):
    return " ".join([str(s) for s in ids])


def _still(ctl):
    """Raise Refused while the robot moves or when there is no bus."""
    if ctl.mode in MOVING:
        raise busy(ctl.mode)
    if ctl.bus is None:
        raise Refused("no servo bus")


def _heard(bus, code):
    """-> "ok", "garbled" (bytes came, no clean reply: servos sharing an ID collide) or None."""
    if code in _ANSWER:
        return "ok"
    return "garbled" if code != rx28.TIMEOUT or bus.rx_len > bus.rx_start else None


def find(bus, ids):
    """PING each id -> ([(id, model)] answering cleanly, [ids whose replies were garbled])."""
    found, garbled = [], []
    for sid in ids:
        code, model = bus.ping(sid)
        h = _heard(bus, code)
        if h == "ok":
            found.append((sid, model))
        elif h:
            garbled.append(sid)
    return found, garbled


def _paused(ctl, fn, *args):
    """fn(*args) with the ticks kept off the servo bus."""
    ctl.bus_paused = True
    try:
        return fn(*args)
    finally:
        ctl.bus_paused = False


def set_id(ctl, new):
    """`servo id NEW`: the only servo on the bus takes ID new (register 3) -> what it found."""
    _still(ctl)
    if not 0 <= new <= rx28.MAX_ID:
        raise Refused("servo id must be 0..%d" % rx28.MAX_ID)
    if ctl.torque:
        raise Refused("servo id: torque is on: send 'torque off' first (goal frames would move the servo)")
    bus = ctl.bus
    found, garbled = _paused(ctl, find, bus, range(rx28.MAX_ID + 1))
    where = "at %d baud" % bus.baud
    keep = ": connect only the servo to set (nothing changed)"
    if garbled:
        raise Refused("servo id: the replies to ID %s collide %s: more than one servo answers to it%s" % (
            _ids(garbled), where, keep))
    if not found:
        raise Refused("servo id: no servo answers %s (IDs 0-%d): check its power and cable" % (
            where, rx28.MAX_ID))
    if len(found) > 1:
        raise Refused("servo id: %d servos answer %s (IDs %s)%s" % (
            len(found), where, _ids([f[0] for f in found]), keep))
    sid, model = found[0]
    what = "servo id: one servo, ID %d (model %d) %s" % (sid, model, where)
    if sid == new:
        return what + ": already ID %d" % new
    _paused(ctl, bus.set_id, sid, new)
    if _paused(ctl, bus.ping, new)[0] not in _ANSWER:
        raise Refused(what + ": it does not answer as ID %d after the write; try again" % new)
    return what + ": now ID %d (kept in the servo)" % new


def set_delay(ctl, us, path):
    """`servo delay US`: every servo's return delay (register 5, 2 us a unit), the bus timing
    and calib.json follow; rolled back when a servo does not take it."""
    _still(ctl)
    if not 0 <= us <= 508 or us & 1:
        raise Refused("servo delay must be 0..508 us in steps of 2")
    cfg, bus = ctl.cfg, ctl.bus
    old = cfg.servo_delay_us
    bad = _paused(ctl, _write_delay, bus, cfg.servo_ids, us // 2, old // 2)
    if bad:
        raise Refused("servo delay: servo %d did not answer: every servo kept %d us" % (bad, old))
    cfg.servo_delay_us = us
    bus.return_delay_us = us
    ctl.out.retime()
    return "servo delay %d us on %d servos (was %d); health read %d us%s" % (
        us, len(cfg.servo_ids), old, ctl.out.read_us, _save(cfg, path))


def _write_delay(bus, ids, reg, old):
    """Register 5 = reg on each servo -> None, or the first id that failed (the others put back)."""
    done = []
    for sid in ids:
        if bus.write_u8(sid, rx28.RETURN_DELAY, reg)[0] not in _ANSWER:
            for d in done:
                bus.write_u8(d, rx28.RETURN_DELAY, old)
            return sid
        done.append(sid)
    return None


def _save(cfg, path):
    import calib_store  # released with this module (phone.py)
    problem = calib_store.save(cfg, path or calib_store.DEFAULT_PATH)
    return "; saved" if problem is None else "; " + problem


def scan(ctl):
    """`scan`: IDs 1..12 with their model, voltage, angle limits and return delay."""
    _still(ctl)
    return "scan at %d baud (id model volts angle-limits delay): %s" % (
        ctl.bus.baud, _paused(ctl, _scan, ctl.bus))


def _scan(bus):
    parts, missing, garbled = [], [], []
    for sid in range(1, N_SERVOS + 1):
        code = bus.read(sid, 0, SCAN_COUNT)
        h = _heard(bus, code)
        if h != "ok":
            (garbled if h else missing).append(sid)
            continue
        p = bus.params
        model, delay = p[0] | (p[1] << 8), 2 * p[5]
        lo, hi = p[6] | (p[7] << 8), p[8] | (p[9] << 8)
        c, dv = bus.read_u8(sid, rx28.PRESENT_VOLTAGE)
        volts = "%d.%dV" % (dv // 10, dv % 10) if c in _ANSWER else "?V"
        parts.append("%d %d %s %d-%d %dus" % (sid, model, volts, lo, hi, delay))
    text = ", ".join(parts) or "none"
    if garbled:
        text += "; garbled %s (servos sharing an ID?)" % _ids(garbled)
    if missing:
        text += "; missing " + _ids(missing)
    return text


def battery(ctl, arg, path):
    """`battery 3s|4s|VOLTS`: the low-battery cut-off (and its warning level), kept in calib.json."""
    if ctl.mode in MOVING:
        raise busy(ctl.mode)
    if arg in PACKS:
        dv, how = PACKS[arg] * CELL_DV, "%s at 3.5 V a cell" % arg.upper()
    else:
        dv, how = int(arg * 10 + 0.5), "set"
    cfg, mon = ctl.cfg, ctl.health
    cfg.battery_dv = dv
    if mon is None:
        return "battery cut-off %d.%d V (%s); no health monitor to watch it%s" % (
            dv // 10, dv % 10, how, _save(cfg, path))
    mon.set_limits(dv / 10, mon.max_temp)
    w = mon.warn_dv
    return "battery cut-off %d.%d V (%s), warning below %d.%d V%s" % (
        dv // 10, dv % 10, how, w // 10, w % 10, _save(cfg, path))


def run(name, ctl, path, a):
    """One setup command by name -> its reply text; raises Refused, nothing changed."""
    if name == "scan":
        return scan(ctl)
    if name == "battery":
        return battery(ctl, a[0], path)
    if a[0] == "id":
        return set_id(ctl, a[1])
    return set_delay(ctl, a[1], path)
