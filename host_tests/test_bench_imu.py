"""`make bench-imu`'s runs and tables (the sections issue 14's figures come from), without the twin."""
from tools import bench_imu


def test_trot_section_runs_the_trot_at_both_fast_rates_held_and_open():
    jobs = bench_imu.jobs(["trot"], False)
    keys = {j[0] for j in jobs}
    assert keys == {("trot", h, s, hz) for h in ("on", "off") for s in range(1, 9) for hz in (50, 100)}
    for key, script, _, _, imu in jobs:
        assert "gait trot\nrate %d\n" % key[3] in script and imu == "mpu6050"
        assert ("heading hold" if key[1] == "on" else "heading free") in script


def test_distance_section_pairs_held_and_open_loop_runs_from_the_same_start():
    jobs = bench_imu.jobs(["distance"], False)
    runs = {j[0]: j[1:4] for j in jobs}  # script, servo zero error, seed
    assert len(jobs) == 2 * 9 * bench_imu.START_TIMES
    for (kind, hold, seed, k), run in runs.items():
        assert run == runs[(kind, "off" if hold == "on" else "on", seed, k)]
        assert run[2] == seed and (run[1] > 0) == (seed > 0)
    assert len({run[0] for run in runs.values()}) == bench_imu.START_TIMES
    assert {(j[0][1], j[4]) for j in jobs} == {("on", "mpu6050"), ("off", "none")}


def test_distance_table_reports_the_paired_difference():
    r = {}
    for k, (on, off) in enumerate(((1.70, 1.69), (1.60, 1.62), (1.65, 1.64))):
        r[("distance", "on", 1, k)] = {"distance_m": on, "heading_deg": 0.5}
        r[("distance", "off", 1, k)] = {"distance_m": off, "heading_deg": -9.0}
    r[("distance", "on", 2, 0)] = {"distance_m": 9.0, "heading_deg": 0.0}  # no open-loop pair: left out
    title, header, rows, notes = bench_imu.table_distance(r)
    assert "from 3 start times" in title
    assert [row[:2] for row in rows] == [["on", 3], ["off", 3]]
    assert abs(rows[0][2] - 1.65) < 1e-9 and abs(rows[1][2] - 1.65) < 1e-9
    assert rows[1][6] == 9.0
    assert "+0.0000 m" in notes[0] and "held at least as far in 2 of 3" in notes[0]
