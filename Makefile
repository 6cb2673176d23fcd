# Host-side entry points: `make sim` and `make test` on a fresh machine (Python 3.11, Node 20, npm).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
PY := .venv/bin/python
STAMP := .venv/.setup-stamp

.PHONY: setup test sim bench bench-tick bench-speed clean

setup: $(STAMP) node_modules/.package-lock.json

$(STAMP): requirements-dev.txt
	$(PYTHON) -m venv .venv
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements-dev.txt
	touch $(STAMP)

node_modules/.package-lock.json: package.json package-lock.json
	npm ci --silent --no-audit --no-fund

test: setup
	$(PY) -m pytest -q host_tests

sim: setup
	$(PY) -m tools.sim --physics mujoco --commands examples/demo.txt --out out/sim --metrics out/sim/metrics.json

bench: setup
	$(PY) -m tools.bench

bench-tick: setup
	$(PY) -m tools.bench_tick

bench-speed: setup
	$(PY) -m tools.bench_speed

clean:
	rm -rf .venv node_modules out
