"""The twin's fall flag in whole runs: a limp robot (relax, torque off, teach) that sinks and
stands up again did not fall; the summary says so."""
import pytest

from tools.sim.metrics import summary
from tools.sim.runner import Simulation, parse_script

SCRIPTS = {
    "relax": "@wait 1\nrelax\n@wait 2\nstand\n@wait done\n",
    "torque off": "@wait 1\ntorque off\n@wait 2\ntorque on\n@wait done\n",
    "teach": "@wait 1\nteach\n@hold-calibration-pose\n@wait 1\ncapture\n@release\n@wait done\n",
}


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_limp_and_back_up_is_no_fall(name):
    m = Simulation(parse_script(SCRIPTS[name]), physics="mujoco").run()
    assert not [r for r in m["replies"] if r.startswith("err")], m["replies"]
    assert m["body_height_m"] > 0.09  # it ends standing
    assert not m["fell"]
    text = summary(m)
    assert ", no fall" in text and "FELL" not in text
    if name != "teach":  # (teach's calibration pose is held up by the hands)
        assert m["lay_limp"] and "lay limp" in text
