"""Speed bench: its scripts, the lag fit on a known delay, and the report table's shape."""
import math

from tools import bench_speed as bs


def test_scripts_set_the_gait_and_rate_then_drive_or_walk():
    top = bs.top_script("trot", 50)
    assert "gait trot\nrate 50\n" in top and "@key q\n@key F\n@wait 8\n@key S" in top
    assert "rate" not in bs.top_script("dualpod", 25)
    assert "walk 2.5 0 0 3 30 10\n@wait done" in bs.distance_script("trot", 100)


def test_servo_lag_finds_a_known_delay():
    """A joint that follows its goal 20 ms late, sampled every ms, fits a 20 ms delay exactly."""
    rec = []
    for i in range(2000):
        t = i / 1000
        goal = [math.sin(2 * math.pi * 3 * t)] * 12
        late = [math.sin(2 * math.pi * 3 * (t - 0.020))] * 12
        rec.append((t, late, goal))
    lag = bs.servo_lag(rec, 0.5, 1.5)
    for j in bs.LAG_JOINTS:
        assert lag[j]["delay_ms"] == 20 and lag[j]["residual_deg"] < 1e-6
        assert lag[j]["lag_rms_deg"] > 10


def test_table_marks_refused_rates_and_errors():
    results = {}
    for kind, g, hz, bps in bs.jobs(("trot",), ((25, 57600), (100, 57600))):
        refused = hz == 100
        reply = "err rate 100 Hz needs more" if refused else "ok rate 25 Hz"
        results[(kind, g, hz, bps)] = {"speed_mps": 0.3, "heading_deg": 0.5, "fell": False,
                                       "rate_reply": reply, "distance_cm": 99.0}
    text = bs.table(results, ("trot",), ((25, 57600), (100, 57600)))
    rows = text.splitlines()
    assert len(rows) == 4 and all(r.count("|") == 11 for r in rows)
    assert "| trot | 25 | 57600 | ok | 0.300 | +0.5 | 99.0 |" in rows[2]
    assert "| trot | 100 | 57600 | refused | - | - | - |" in rows[3]
