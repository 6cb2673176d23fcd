"""`make bench` (`python -m tools.bench`): the thesis's chapter IV redone on the MuJoCo twin.

thesis: the thesis's numbers and the experiment grid; experiments: the command scripts, the
runs and the worker pool; plan: what the firmware plans without the twin; tables and sections:
the chapter IV tables and the issue 7/8 sections; plots: the PNGs; report: report.md and
bench.json; __main__: the command line."""
