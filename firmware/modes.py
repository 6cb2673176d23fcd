"""The robot's modes (as `status` reports them) and the one refusal every request raises."""

# Modes, as `status` reports them; only the controller changes the mode.
RELAXED = "relaxed"    # torque off, no frames sent
TEACH = "teach"        # torque off: the user holds the legs in the calibration pose
STANDUP = "standup"    # torque on, servos slewing slowly to the default stance
IDLE = "idle"          # standing (default stance or a held pose)
WALK = "walk"
POSE = "pose"
HOLD = "hold"          # frozen where it stood: estop, a tick fault or an unreachable target
MANUAL = "manual"      # single servos moved by hand commands (set/jog); no IK
MOVING = (WALK, POSE, STANDUP)
TICK_FAILED = "tick failed"  # the fault latched by a failed tick (no heap needed to latch it)


class Refused(Exception):
    """A request the robot cannot take now; str() is the reason (nothing was changed)."""


def busy(what, cmd="stop"):
    """The one wording of every busy refusal: "busy: walk; send 'stop' first"."""
    return Refused("busy: %s; send '%s' first" % (what, cmd))


def needs_imu(what, why):
    """The one wording of a refusal for want of the IMU: "turn needs the IMU (I2C errors)"."""
    return "%s needs the IMU (%s)" % (what, why)
