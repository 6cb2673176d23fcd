"""`python -m tools.sim`: run the firmware on the simulated robot (see tools/sim/runner.py)."""
import sys

from tools.sim.runner import main

sys.exit(main())
