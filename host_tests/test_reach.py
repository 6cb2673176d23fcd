"""Reach regions (reach.py): every point in one is reachable, and the walk and pose checks answer as the sampled check."""
import random

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import gait
import ik
import poses
import reach
from robot_config import RobotConfig
from tools import mpvm

F = np.float32
XY = st.floats(-4.0, 4.0)  # foot offsets from the default point: about a fifth end in a region
Z = st.floats(-3.0, 5.0)


def calibrated(draw_ints=None):
    """A config, its centres and limits moved by draw_ints (12 x (centre, low, high) shifts)."""
    cfg = RobotConfig()
    if draw_ints:
        for n, (dc, dlo, dhi) in enumerate(draw_ints):
            cfg.centres[n] += dc
            lo, hi = cfg.limits_min[n] + dlo, cfg.limits_max[n] - dhi
            if lo < hi:
                cfg.limits_min[n], cfg.limits_max[n] = lo, hi
    return cfg


CALIB = st.lists(st.tuples(st.integers(-60, 60), st.integers(0, 120), st.integers(0, 120)),
                 min_size=12, max_size=12)


def sampled_only(kin):
    """The same kinematics without its regions: check_segment samples every segment."""
    k = ik.LegKinematics(kin.cfg)
    k.region = None
    return k


def point(home, leg, d):
    h = home[leg]
    return [h[0] + d[0], h[1] + d[1], h[2] + d[2]]


def single(cfg):
    """cfg's numbers in float32, and ik's math in float32 (as the board) until undo()."""
    mp = pytest.MonkeyPatch()
    for name in ("sqrt", "atan2", "acos", "cos", "sin"):
        fn = getattr(np, {"atan2": "arctan2", "acos": "arccos"}.get(name, name))
        mp.setattr(ik, name, lambda *a, fn=fn: fn(*[F(v) for v in a]))
    cfg.l1, cfg.l2, cfg.l3 = F(cfg.l1), F(cfg.l2), F(cfg.l3)
    cfg.hips = [[F(v) for v in h] for h in cfg.hips]
    cfg.hip_yaw_deg = [F(v) for v in cfg.hip_yaw_deg]
    cfg.default_feet = [[F(v) for v in p] for p in cfg.default_feet]
    return mp


@settings(max_examples=1500, deadline=None)
@given(st.integers(0, 3), st.tuples(XY, XY, Z), st.tuples(XY, XY, Z), st.one_of(st.none(), CALIB), st.booleans())
def test_segment_in_a_region_is_reachable_everywhere(leg, da, db, calib, f32):
    """Two ends in one region: 65 points of the segment pass the IK check (the sampled check
    tries 9 or 5 of them), in doubles or in single precision (ik's math and the points)."""
    cfg = calibrated(calib)
    mp = single(cfg) if f32 else pytest.MonkeyPatch()
    try:
        kin = ik.LegKinematics(cfg)
        g = kin.region[leg]
        if g is None:
            return
        a, b = point(cfg.default_feet, leg, da), point(cfg.default_feet, leg, db)
        if f32:
            a, b = [F(v) for v in a], [F(v) for v in b]
        if reach.mask(g, *a) & reach.mask(g, *b):
            assert gait.sampled(kin, leg, a, b, 64) == 0
    finally:
        mp.undo()


@settings(max_examples=150, deadline=None)
@given(st.one_of(st.none(), CALIB), st.integers(0, 2 ** 32 - 1), st.booleans())
def test_region_edges_are_reachable(calib, seed, f32):
    """On 40 lines out of each leg's region from its default foot (uniform directions), the last
    point inside (bisected onto the region's edge: the cone, the half-plane, the disk or the
    slab, whichever this calibration makes the limit) and the segment to it pass the IK check."""
    cfg = calibrated(calib)
    rnd = random.Random(seed)
    mp = single(cfg) if f32 else pytest.MonkeyPatch()
    try:
        kin = ik.LegKinematics(cfg)
        for leg in range(4):
            g = kin.region[leg]
            a = cfg.default_feet[leg]
            bit = reach.mask(g, *a) if g is not None else 0
            bit &= -bit  # one box
            for _ in range(40 if bit else 0):
                b = point(cfg.default_feet, leg, [rnd.uniform(-9, 9) for _ in range(3)])
                edge = _edge(g, bit, a, b)
                if f32:
                    edge = [F(v) for v in edge]
                assert reach.mask(g, *edge) & bit
                assert kin.check_point(leg, *edge) == 0
                assert gait.sampled(kin, leg, a, edge, 64) == 0
    finally:
        mp.undo()


def _edge(g, bit, a, b):
    """The last point of a -> b in box `bit` of region g (a is in it), to 2^-40 of the line."""
    lo, hi = 0.0, 1.0
    if reach.mask(g, *b) & bit:
        lo = 1.0
    for _ in range(40):
        t = (lo + hi) / 2
        if reach.mask(g, *[a[k] + (b[k] - a[k]) * t for k in range(3)]) & bit:
            lo = t
        else:
            hi = t
    return [a[k] + (b[k] - a[k]) * lo for k in range(3)]


def test_regions_hold_the_walks_points():
    """The default walks' foot points are in a region (so their checks take no samples)."""
    kin = ik.LegKinematics(RobotConfig())
    calls = []
    check = kin.check_point
    kin.check_point = lambda *a: calls.append(a) or check(*a)
    for x, y, w in ((2.5, 0, 0), (-2.5, 0, 0), (0, 0, 7.5), (2, 0, 6), (2.5, 0, 4), (2.5, 0, -4), (0, 2.5, 0)):
        front, rear = gait.walk_points(kin.cfg.default_feet, x, y, w)
        assert gait.check_walk(kin, kin.cfg.default_feet, front, rear, 3.0) is None
    move = poses.PoseMove(None, kin.cfg.default_feet)
    for goal in ((0, 0, 2, 10, 0, 0), (0, 0, 0, 0, 0, 0), (1, 1, 0, 0, 5, 5)):
        assert move.check(kin, goal) is None
    assert calls == []


@settings(max_examples=600, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-20, 20), st.floats(0, 6), st.one_of(st.none(), CALIB))
def test_check_walk_answers_as_the_sampled_check(x, y, w, z, calib):
    """Same (leg, reason) as sampling every segment, for any walk and calibration."""
    kin = ik.LegKinematics(calibrated(calib))
    home = kin.cfg.default_feet
    front, rear = gait.walk_points(home, x, y, w)
    assert gait.check_walk(kin, home, front, rear, z) == gait.check_walk(sampled_only(kin), home, front, rear, z)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.floats(-4, 4), min_size=3, max_size=3), st.lists(st.floats(-20, 20), min_size=3, max_size=3),
       st.one_of(st.none(), CALIB))
def test_check_pose_answers_as_the_sampled_check(t, r, calib):
    kin = ik.LegKinematics(calibrated(calib))
    move = poses.PoseMove(None, kin.cfg.default_feet)
    goal = t + r
    assert move.check(kin, goal) == move.check(sampled_only(kin), goal)


def test_no_regions_when_the_femur_is_longer():
    """l2 > l3: the femur's angle is not monotone in c^2, so there is no region (all sampled)."""
    cfg = RobotConfig()
    cfg.l2, cfg.l3 = 9.0, 5.5
    assert ik.LegKinematics(cfg).region is None


def test_bad_points_are_in_no_region():
    g = ik.LegKinematics(RobotConfig()).region[0]
    for p in ((float("nan"), -12.4, -9.3), (12.4, float("inf"), -9.3), (12.4, -12.4, float("nan")),
              (6.0, -6.0, -9.3), (30.0, -30.0, -9.3)):
        assert reach.mask(g, *p) == 0


VM_CODE = r"""
import gc, json
from robot_config import RobotConfig
from ik import LegKinematics
import gait
cfg = RobotConfig()
kin = LegKinematics(cfg)
home = cfg.default_feet
out = {}
for name, region in (("regions", kin.region), ("sampled", None)):
    kin.region = region
    front, rear = gait.walk_points(home, 2.5, 0.0, 0.0)
    gc.collect()
    gc.disable()
    a = gc.mem_alloc()
    bad = gait.check_walk(kin, home, front, rear, 3.0)
    out[name] = gc.mem_alloc() - a
    gc.enable()
    out[name + "_bad"] = bad
print(json.dumps(out))
"""


def test_walk_check_heap_under_micropython():
    """A walk's reach check allocates under 1 KB in the 32-bit VM (as on the board), about 1 %
    of what sampling every segment does."""
    if not mpvm.available():  # CI must run these: fail, never skip
        pytest.fail(mpvm.SETUP_HINT)
    r = mpvm.run_json(VM_CODE)
    print(r)
    assert r["regions_bad"] is None and r["sampled_bad"] is None
    assert r["regions"] < 1000 and r["sampled"] > 50 * r["regions"]
