"""Gait registry: the walking gaits by name, and the one protocol every gait implements.

A gait drives the four feet through the shared trajectory (foot i: traj.pos[i]); the
controller uses nothing else of it:
  start(front, rear, lift, speed, cycles)  walk from the default stance (front/rear foot
                                           points from gait.walk_points); cycles 0 = until stopped
  update() -> bool                         once per tick before the trajectory advances;
                                           False once the walk has ended with every foot home
  stop()                                   finish the step, set the feet down, close onto home
  hurry(speed) -> int                      after stop(): finish at `speed` at least (every stop
                                           is quick); -> gait steps to run per tick
  set_maneuver(front, rear, lift, speed), set_speed(speed), set_cycles(cycles)
                                           re-aim, retime or re-count a walk under way
  segment_due() -> bool                    this tick's update() starts a segment: a phase
                                           (dualpod, crawl) or a cycle (trot), where a new
                                           maneuver takes effect (the heading hold corrects there)
  name, feed_forward, speed, lift, cycles_done, stopping, lifted[i], cycle_distance (body
  travel per cycle in steps), segments (per cycle)   read-only state
  replay                                   its replay.PhaseReplay: the controller records the servo
                                           values of its repeated phases there and replays them
"""
from compat import unload

# name -> (module, class). Only the gait in use is built; a module no resident gait lives in
# (the trot, about 5 KB of heap as .mpy) is imported when its gait is chosen and released after.
GAITS = {"dualpod": ("gait", "Dualpod"), "crawl": ("gait", "Crawl"), "trot": ("trot", "Trot")}
# gait module -> the modules released with it (gait.py stays: the controller uses its geometry)
RELEASE = {"trot": ("trot", "trot_clock")}
DEFAULT = "dualpod"


def gait_class(name):
    """The class of the gait called name (imports its module when it is not loaded)."""
    module, cls = GAITS[name]
    return getattr(__import__(module), cls)


def build(name, traj, home, old=None):
    """A new gait called name on the trajectory; the module of the gait called old (the one it
    replaces) is released unless it is resident or the new gait's own."""
    if old is not None:
        was = GAITS[old][0]
        if was != GAITS[name][0]:
            unload(*RELEASE.get(was, ()))
    return gait_class(name)(traj, home)
