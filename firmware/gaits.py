"""Gait registry: the walking gaits by name, and the one protocol every gait implements.

A gait drives the four feet through the shared trajectory (foot i: traj.pos[i]); the
controller uses nothing else of it:
  start(front, rear, lift, speed, cycles)  walk from the default stance (front/rear foot
                                           points from gait.walk_points); cycles 0 = until stopped
  update() -> bool                         once per tick before the trajectory advances;
                                           False once the walk has ended with every foot home
  stop()                                   finish the step, set the feet down, close onto home
  set_maneuver(front, rear, lift, speed), set_speed(speed), set_cycles(cycles)
                                           re-aim, retime or re-count a walk under way
  segment_due() -> bool                    this tick's update() starts a segment: a phase
                                           (dualpod, crawl) or a cycle (trot), where a new
                                           maneuver takes effect (the heading hold corrects there)
  name, feed_forward, speed, lift, cycles_done, stopping, lifted[i], cycle_distance (body
  travel per cycle in steps), segments (per cycle)   read-only state
"""
from gait import Crawl, Dualpod
from trot import Trot

GAITS = {"dualpod": Dualpod, "crawl": Crawl, "trot": Trot}
DEFAULT = "dualpod"


def build(traj, home):
    """One instance of every gait on the trajectory, by name."""
    out = {}
    for name in GAITS:
        out[name] = GAITS[name](traj, home)
    return out
