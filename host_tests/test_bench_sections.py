"""`make bench`'s issue 7 and issue 8 sections, one short seed each on the MuJoCo twin."""
import json

import pytest

pytest.importorskip("mujoco")

from tools.bench import experiments, sections  # noqa: E402


def test_calibration_section_one_seed():
    """Seed 1 at one start time: capture reads the true zeros and the walk then matches the exact robot."""
    r = dict(experiments.run_extra(j) for j in experiments.calib_jobs(seeds=[1], waits=[1.0]))
    title, header, rows, notes = sections.table_calibration(r, seeds=[1], waits=[1.0])
    assert "issue 7" in title and len(rows[0]) == len(header)
    after = r[("cal_after", 1, 1.0)]
    assert after["captured_ok"] and after["captured_true"] and not after["fell"]
    assert r[("cal_before", 1, 1.0)]["captured_ok"] is None  # no capture in the before-walk
    assert after["goals_sha"] == r[("cal_ref", 1.0)]["goals_sha"]
    assert after["goals_sha"] != r[("cal_before", 1, 1.0)]["goals_sha"]
    assert rows[0][0] == 1 and rows[0][-2] == "yes" and rows[0][-1] == "yes"
    assert after["distance_m"] > 1.2
    json.dumps(sections.calib_summary(r, seeds=[1], waits=[1.0]))


def test_gait_section_short():
    """Dualpod and trot at one speed: both walk, 100 Hz is refused, the table and JSON build."""
    rates = experiments.probe_rates()
    assert rates[100].startswith("err rate 100 Hz needs")
    kw = dict(steps=[2.5], speeds=[30], waits=[1.0])
    r = dict(experiments.run_extra(j) for j in experiments.gait_jobs(rates, **kw))
    r[("rates",)] = rates
    labels = [c[0] for c in experiments.gait_configs(rates)]
    assert labels[:2] == ["dualpod", "trot"]
    title, header, rows, notes = sections.table_gaits(r, **kw)
    assert "issue 8" in title and [row[0] for row in rows][:2] == ["dualpod", "trot"]
    assert all(len(row) == len(header) for row in rows)
    g = sections.gaits_json(r, **kw)
    assert set(g) == {"dualpod", "trot"} and "100" in g["trot"]["rates"]
    for x in [g["dualpod"], g["trot"]]:
        assert x["top_speed_mps"] > 0.1 and x["falls"] == 0 and not x["errors"]
        assert 50 < x["distance_10_cycles_cm"] < 120
    sweep = sections.table_gait_sweep(r, steps=[2.5], speeds=[30])
    assert len(sweep[2]) == 1 and len(sweep[2][0]) == len(sweep[1])
    json.dumps(g)
