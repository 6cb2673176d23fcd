"""Golden bytes: SHA-256 of every scripted session's SYNC WRITE stream, replies and calib.json.

A refactor must leave these unchanged. A deliberate change of bytes regenerates them with
`GOLDEN_UPDATE=1 .venv/bin/python -m pytest host_tests/test_golden.py` and says so in its commit."""
import hashlib
import json
import os

import pytest

from tools import scenario
from tools.sim.runner import ROOT, Simulation, parse_script

HERE = os.path.dirname(os.path.abspath(__file__))
GOLDEN = os.path.join(HERE, "golden", "digests.json")
SCRIPTS = {"demo": os.path.join(ROOT, "examples", "demo.txt"),
           "calibration": os.path.join(HERE, "golden", "calibration.txt")}


def sha(parts):
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else p.encode("utf-8"))
        h.update(b"\n")
    return h.hexdigest()


def scenario_digest(name):
    frames, replies = scenario.run_scenario(name)
    return {"frames": sha(frames), "replies": sha(replies), "n_frames": len(frames),
            "n_replies": len(replies)}


def script_digest(name, tmp_path):
    flash = tmp_path / name
    with open(SCRIPTS[name]) as f:
        sim = Simulation(parse_script(f.read()), flash_dir=str(flash))
    m = sim.run()
    calib = flash / "calib.json"
    return {"bus": sha([bytes(sim.bus_log)]), "replies": sha(m["replies"]),
            "notices": sha(m["notices"]), "n_replies": len(m["replies"]),
            "calib_json": sha([calib.read_bytes()]) if calib.exists() else None}


def _load():
    if not os.path.exists(GOLDEN):
        return {}
    with open(GOLDEN) as f:
        return json.load(f)


def _check(key, got):
    golden = _load()
    if os.environ.get("GOLDEN_UPDATE"):
        golden[key] = got
        with open(GOLDEN, "w") as f:
            json.dump(golden, f, indent=1, sort_keys=True)
            f.write("\n")
        return
    assert key in golden, "no golden digest for %s: run with GOLDEN_UPDATE=1" % key
    assert got == golden[key], "%s changed bytes: %s vs golden %s" % (key, got, golden[key])


@pytest.mark.parametrize("name", sorted(scenario.SCENARIOS))
def test_scenario_bytes_unchanged(name):
    _check("scenario:" + name, scenario_digest(name))


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_runner_script_bytes_unchanged(name, tmp_path):
    _check("script:" + name, script_digest(name, tmp_path))
