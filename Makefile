# The two commands of README.md: `make demo` and `make test`. Both create (or reuse) a virtual
# environment in .venv from requirements.txt and install qvs_nav into it, as `pip install .` does
# on any machine: console scripts in .venv/bin, ros2-run wrappers in .venv/lib/qvs_nav, the ament
# index marker and package data in .venv/share.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEPS := $(VENV)/.deps-installed
# ROS 2 discovery stays on this machine, in a domain of its own per run (see test/conftest.py).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: demo test install bench bags clean

$(DEPS): requirements.txt
	@$(PYTHON) -c 'import sys; assert (3, 11) <= sys.version_info[:2] <= (3, 12), "qvs_nav needs Python 3.11 or 3.12 (ROS 2 Jazzy wheels)"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -r requirements.txt
	touch $@

install: $(DEPS)
	$(BIN)/pip install --quiet --no-deps --no-build-isolation --force-reinstall .

demo: install
	$(BIN)/qvs-nav demo --json out/demo.json
	$(BIN)/qvs-nav selfcheck --out out
	$(BIN)/qvs-nav experiment exp4 --method qualitative ibvs-each ibvs-skip \
		--plot out/exp4_methods.png --json out/exp4_methods.json
	$(BIN)/qvs-nav experiment exp4 exp4-rotated --plot out/exp4_rotated.png --json out/exp4_rotated.json

test: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest

bench: install
	$(BIN)/qvs-nav bench --json out/bench.json

# The reference bags of the replay tests (bags/README.md); remake them when a change of
# tracking or control is intended.
bags: install
	rm -rf bags/planar_teach bags/exp4_nav out/bags
	$(BIN)/qvs-nav teach --scene planar --out out/bags/memory --bag bags/planar_teach
	$(BIN)/qvs-nav demo --scene planar --record-frames 100 --out out/bags/demo
	mv out/bags/demo/bag bags/exp4_nav

clean:
	rm -rf $(VENV) build out *.egg-info
