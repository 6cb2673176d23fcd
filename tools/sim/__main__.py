"""`python -m tools.sim`: run the firmware on the simulated robot (see tools/sim/cli.py, tools/sim/runner.py)."""
import sys

from tools.sim.cli import main

sys.exit(main())
