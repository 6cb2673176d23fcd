"""The same scripted sessions on CPython and on the MicroPython VM: byte-identical frames and replies."""
import json
import os

import pytest

from tools import mpvm, scenario

HERE = os.path.dirname(os.path.abspath(__file__))
SCENARIO_SRC = open(os.path.join(HERE, "..", "tools", "scenario.py")).read()


def on_micropython(code):
    out = mpvm.run_or_raise("import sys\nsys.path.append('/scn')\n" + code,
                            files={"/scn/scenario.py": SCENARIO_SRC}, timeout=300)
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize("name", sorted(scenario.SCENARIOS))
def test_frames_and_replies_are_identical_on_micropython(name):
    frames, replies = scenario.run_scenario(name)
    mp = on_micropython("import json, scenario\nf, r = scenario.run_scenario(%r)\n"
                        "print(json.dumps({'frames': f, 'replies': r}))" % name)
    assert len(frames) > 20
    # goal positions only (44 bytes) or, when the speeds change, goal + speed (68 bytes)
    assert all(f.startswith("fffffe2883") if len(f) == 44 * 2 else
               len(f) == 68 * 2 and f.startswith("fffffe4083") for f in frames)
    assert sum(len(f) == 44 * 2 for f in frames) > len(frames) // 2
    assert mp["replies"] == replies
    assert len(mp["frames"]) == len(frames)
    first_diff = next((i for i, (a, b) in enumerate(zip(frames, mp["frames"])) if a != b), None)
    assert first_diff is None, "frame %d differs: %s vs %s" % (first_diff, frames[first_diff], mp["frames"][first_diff])


def test_scenarios_exercise_what_they_claim():
    _, replies = scenario.run_scenario("bad_input")
    errs = [r for r in replies if r.startswith("err")]
    assert len(errs) == 7 and len(replies) == 10 and "ok gait trot" in replies
    _, replies = scenario.run_scenario("deadman")
    assert any(r.startswith("! deadman") for r in replies)
    frames, replies = scenario.run_scenario("walk")
    assert "! walk done: 2 cycles" in replies
