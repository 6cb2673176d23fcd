"""What the firmware itself plans (no twin): phase ticks, gait travel, trot floor, bus budget."""
import math

from tools import fwload
from tools.bench.experiments import GAIT_DISTANCE, LIFT


def phase_ticks(step, speed, lift=LIFT, period=0.04):
    """Ticks of the dualpod's two phase kinds at a foot speed: (swing+stance, put-down)."""
    ticks_for = fwload.load("trajectory")[0].ticks_for
    swing = ticks_for(math.hypot(2 * step, lift), speed, period)
    stance = ticks_for(2 * step, speed, period)
    down = ticks_for(lift, speed, period)
    return max(swing, stance), down


def plan_distance_cm(gait_name, hz=25, step=GAIT_DISTANCE[0], speed=GAIT_DISTANCE[1],
                     cycles=GAIT_DISTANCE[2]):
    """Body travel the firmware's gait commands (planted feet's mean travel, no slip), cm."""
    with fwload.isolated("gait", "gaits", "trajectory", "robot_config") as (gait, gaits, trajectory, cfg_mod):
        cfg = cfg_mod.RobotConfig()
        cfg.tick_hz = hz
        home = cfg.default_feet
        traj = trajectory.FootTrajectories(4, cfg.period)
        for leg in range(4):
            traj.place(leg, *home[leg])
        g = gaits.build(gait_name, traj, home)
        g.start(*gait.walk_points(home, step, 0, 0), LIFT, speed, cycles)
        dist, alive = 0.0, True
        while alive:
            before = [list(p) for p in traj.pos]
            alive = g.update()
            traj.advance()
            down = [i for i in range(4) if traj.pos[i][2] == before[i][2] == home[i][2]]
            if down:
                dist -= sum(traj.pos[i][0] - before[i][0] for i in down) / len(down)
    return dist


def trot_floor():
    """(MIN_SWING_TICKS, MIN_SWING_S) of firmware/trot_clock.py."""
    trot_clock = fwload.load("trot_clock")[0]
    return trot_clock.MIN_SWING_TICKS, trot_clock.MIN_SWING_S


def rate_note(rates):
    """What a tick needs on the servo bus at 57600 baud (the firmware's own budget) and which
    rates the firmware accepted there."""
    with fwload.isolated("rx28", "servo_out", "robot_config") as (rx28, servo_out, cfg_mod):
        baud = cfg_mod.RobotConfig().servo_baud
        pos = rx28.wire_us(rx28.sync_write_len(12, 2), baud)
        both = rx28.wire_us(rx28.sync_write_len(12, 4), baud)
        read = servo_out.health_us(baud)
        compute = servo_out.COMPUTE_BUDGET_US
    accepted = [hz for hz, reply in sorted(rates.items()) if reply.startswith("ok")]
    text = ("At %d baud a tick sends the goal-position SYNC WRITE (44 bytes, %d us) and one health "
            "READ (%d us: request, 500 us return delay, reply), or, when the moving speeds change, "
            "the goal+speed frame (68 bytes, %d us), plus the compute budget (%d us): %d us at "
            "worst." % (baud, pos, read, both, compute, compute + max(pos + read, both)))
    text += " Accepted here: %s Hz (25 always)." % ("/".join("%d" % h for h in accepted) or "none")
    text += " 100 Hz needs the servos at 1 Mbps (`baud 1000000`)."
    return text
