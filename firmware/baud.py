"""Servo bus rates: the budget of a tick rate at a bit rate; `baud` (every servo and the UART switched
together, rolled back if one is lost); the boot search.

Loaded for the `rate` and `baud` commands and the boot search only, and released after them."""
import rx28
from modes import MOVING, Refused, busy
from health import scan
from robot_config import SERVO_RATES as RATES
from servo_out import COMPUTE_BUDGET_US, HEALTH_RETURN_DELAY_US, POS_BYTES, SPEED_BYTES, health_us


def budget(hz, baud, health, delay_us=HEALTH_RETURN_DELAY_US):
    """-> None when a tick at hz fits the servo bus at baud, else the refusal with its figures.

    A tick sends the goal-position frame and reads one servo's health, or, when the moving
    speeds changed, the goal+speed frame (and the read too when both fit the period)."""
    pos, both = rx28.wire_us(POS_BYTES, baud), rx28.wire_us(SPEED_BYTES, baud)
    read = health_us(baud, delay_us) if health else 0
    bus = pos + read if pos + read > both else both
    need = bus + COMPUTE_BUDGET_US
    period = 1000000 // hz
    if need <= period:
        return None
    parts = "goal frame %d + health read %d, or goal+speed frame %d" % (pos, read, both) if read \
        else "goal+speed frame %d" % both
    return "rate %d Hz needs %d us per tick at %d baud (compute %d + bus %d: %s) but the period is %d us" % (
        hz, need, baud, COMPUTE_BUDGET_US, bus, parts, period)


def rate_problem(ctl, hz):
    """Why the controller ctl cannot tick at hz on its bus (with what to do), or None."""
    bps = ctl.cfg.servo_baud
    bad = budget(hz, bps, ctl.health is not None, ctl.cfg.servo_delay_us)
    if bad and bps < RATES[-1]:
        bad += "; send 'baud %d' first" % RATES[-1]
    return bad


def other(bps):
    """The rate the boot search tries when nothing answers at bps."""
    return RATES[1] if bps == RATES[0] else RATES[0]


def _write_all(bus, ids, bps):
    # One servo at a time, never by broadcast: each status reply (at the old rate) says it took it.
    reg = rx28.baud_register(bps)
    for sid in ids:
        bus.write_u8(sid, rx28.BAUD, reg)


def _ids(ids):
    return " ".join([str(s) for s in ids])


def switch(bus, ids, bps, set_uart):
    """Move the servos ids and the UART (set_uart(bps)) from bus.baud to bps -> None when every
    servo answers at bps; otherwise everything is rolled back to the old rate and the result
    says which servos were missing (and which answer at neither rate afterwards)."""
    old = bus.baud
    _write_all(bus, ids, bps)
    set_uart(bps)
    found, missing = scan(bus.ping, ids)
    if not missing:
        return None
    # Only the servos that answer at the new rate can be told to go back; the missing one(s)
    # either never changed or are lost either way.
    _write_all(bus, [f[0] for f in found], old)
    set_uart(old)
    lost = scan(bus.ping, ids)[1]
    text = "servo %s did not answer at %d baud: every servo rolled back to %d" % (
        _ids(missing), bps, old)
    if lost:
        text += "; servo %s answers at neither rate (check the bus)" % _ids(lost)
    return text


def find(bus, ids, first, set_uart):
    """At boot: the rate the servos answer at, first then the other -> (bps, servos answering)."""
    for bps in (first, other(first)):
        set_uart(bps)
        n = len(scan(bus.ping, ids)[0])
        if n:
            return bps, n
    set_uart(first)
    return first, 0


def boot(bus, cfg, first, set_uart):
    """The boot search from first (the rate saved with the calibration, else the board's) into
    cfg.servo_baud -> the notice saying where the servos are."""
    cfg.servo_baud, found = find(bus, cfg.servo_ids, first, set_uart)
    if not found:
        return "warning: no servo answers at %d or %d baud" % (first, other(first))
    if cfg.servo_baud != first:
        return "warning: servos at %d baud (%d answer), none at %d" % (cfg.servo_baud, found, first)
    return "servos at %d baud (%d answer)" % (first, found)


def command(ctl, bps, path):
    """The `baud` command on the controller ctl -> its reply text (the rate saved with the
    calibration at path); raises Refused, nothing changed: while moving, when the rate would
    not fit, or rolled back."""
    if bps == ctl.cfg.servo_baud:
        return "baud %d already" % bps
    done = change(ctl, bps)
    import calib_store  # released with this module (phone.py)
    problem = calib_store.save(ctl.cfg, path or calib_store.DEFAULT_PATH, ctl.on_flash)
    return done + ("; saved" if problem is None else "; " + problem)


def change(ctl, bps):
    """Every servo and the controller ctl's UART to bps -> what it did; raises Refused."""
    cfg = ctl.cfg
    if ctl.bus is None or ctl.on_baud is None:
        raise Refused("no servo UART to switch")
    if ctl.mode in MOVING:
        raise busy(ctl.mode)
    bad = budget(cfg.tick_hz, bps, ctl.health is not None, cfg.servo_delay_us)
    if bad:
        raise Refused(bad + "; set a lower rate first")
    ctl.bus_paused = True  # the ticks stay off the bus while it switches
    try:
        bad = switch(ctl.bus, cfg.servo_ids, bps, ctl.on_baud)
    finally:
        ctl.bus_paused = False
    if bad:
        raise Refused(bad)
    cfg.servo_baud = bps
    ctl.out.retime()
    return "baud %d: %d servos answer" % (bps, len(cfg.servo_ids))
