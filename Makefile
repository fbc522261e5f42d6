# pgbox_sim: `make demo` runs the main job, `make test` the tests. Both set up everything they
# need first (venv, pinned wheels, the pgbox_msgs build, pgbox_sim itself), idempotently.
SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
MSG_BUILD := build/pgbox_msgs
OUT := out

# DDS stays on this machine's loopback, in a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 57

STAMP_DEPS := $(VENV)/.stamp-deps
STAMP_MSGS := $(VENV)/.stamp-msgs
STAMP_PKG := $(VENV)/.stamp-pkg
MSG_FILES := $(wildcard msg_defs/msg/*.msg msg_defs/srv/*.srv)

.PHONY: help setup test demo demo-paper offline bench clean

help:
	@echo "make demo   - the main job (sets everything up first): a car with the ZF 8HP70"
	@echo "make demo-paper - the paper's six-speed box through its shifts"
	@echo "make test   - the tests (sets everything up first)"
	@echo "make offline - one scenario through the model core, no ROS"
	@echo "make bench  - benchmarks of the model core and the node"
	@echo "make setup  - only the set-up (.venv, wheels, pgbox_msgs, pgbox_sim)"

setup: $(STAMP_PKG)

$(PY):
	$(PYTHON) -m venv $(VENV)

# The pinned wheels by uv (pinned too, in constraints.txt): it downloads and unpacks them in
# parallel, 19 s from an empty cache against pip's 89 s from a warm one on this 2-core VM
# (docs/measured.md). Where uv cannot run (no wheel for the platform, a proxy whose CA only pip
# is given) pip installs the same pins.
UV := $(VENV)/bin/uv
$(UV): requirements/constraints.txt | $(PY)
	$(PIP) install --quiet --disable-pip-version-check uv -c requirements/constraints.txt \
	    || echo "uv not installed: pip installs the wheels"

$(STAMP_DEPS): requirements/requirements.txt requirements/constraints.txt | $(UV)
	{ [ -x $(UV) ] && $(UV) pip install --quiet --python $(PY) --compile-bytecode \
	    -r requirements/requirements.txt -c requirements/constraints.txt; } || \
	$(PIP) install --quiet --disable-pip-version-check \
	    -r requirements/requirements.txt -c requirements/constraints.txt
	touch $@

# pgbox_msgs: plain cmake against the wheels, installed into the venv prefix.
$(STAMP_MSGS): $(STAMP_DEPS) msg_defs/CMakeLists.txt msg_defs/package.xml $(MSG_FILES)
	rm -rf $(MSG_BUILD) && mkdir -p $(MSG_BUILD)
	V=$(abspath $(VENV)); cd $(MSG_BUILD) && \
	  AMENT_PREFIX_PATH=$$V CMAKE_PREFIX_PATH=$$V PATH=$$V/bin:$$PATH \
	  cmake $(abspath msg_defs) -DCMAKE_INSTALL_PREFIX=$$V -DPython3_EXECUTABLE=$$V/bin/python \
	    -DBUILD_TESTING=OFF > cmake.log 2>&1 || { tail -40 cmake.log; exit 1; }
	V=$(abspath $(VENV)); cd $(MSG_BUILD) && \
	  PATH=$$V/bin:$$PATH cmake --build . --target install -j2 > build.log 2>&1 \
	    || { tail -40 build.log; exit 1; }
	$(PY) -c "import pgbox_msgs.msg"
	touch $@

# pgbox_sim itself, editable (PEP 660: pip's plain launchers in .venv/bin start without
# importlib.metadata's entry-point search, 30 ms a process); setup.py builds the C step kernel
# in place (pgbox_sim/model/kernel/*.c). colcon installs put the scripts in lib/pgbox_sim.
KERNEL_FILES := $(wildcard pgbox_sim/model/kernel/*.c pgbox_sim/model/kernel/*.h \
    pgbox_sim/control/kernel/*.c)
$(STAMP_PKG): $(STAMP_MSGS) setup.py setup.cfg package.xml Makefile $(KERNEL_FILES) \
    pgbox_sim/node/_state_sender.c
	$(PIP) install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
	    --use-pep517 -e .
	$(PY) -m pgbox_sim.model.step_kernel
	touch $@

# Two workers: the ROS tests in one of them, in order (test/conftest.py), the rest beside.
test: setup
	$(PY) -m pytest -q -n 2 --dist loadgroup test

# The whole loop: gearbox_sim in real time, shift_controller and pgbox-record as processes:
# a car with the 8HP70 (GEARBOX=zf_8hp70: the bare box's drive; demo-paper: the paper's box).
demo: setup
	$(PY) -m pgbox_sim.cli.demo --out $(OUT)/demo$(if $(GEARBOX), --gearbox $(GEARBOX))

demo-paper: setup
	$(PY) -m pgbox_sim.cli.demo --out $(OUT)/demo-paper --gearbox six_speed

# The model core alone: one scenario offline, CSV + plot + located events.
offline: setup
	@mkdir -p $(OUT)
	$(VENV)/bin/pgbox-sim run config/scenarios/six_speed/upshift_3_4.yaml --out $(OUT)/upshift_3_4.csv \
	    --plot $(OUT)/upshift_3_4.png --events $(OUT)/upshift_3_4.events.csv

bench: setup
	$(VENV)/bin/pgbox-sim bench
	$(PY) -m benchmarks.model.bench_offline
	$(PY) -m benchmarks.model.bench_boxes
	$(PY) -m benchmarks.model.bench_thermal
	$(PY) -m benchmarks.testbench.bench_feel
	$(PY) -m benchmarks.node.bench_tick
	$(PY) -m benchmarks.node.bench_tick --plant zf_8hp70_car_driveline
	$(PY) -m benchmarks.sweeps.bench_sweep
	$(PY) -m benchmarks.node.bench_node --compare-executors --seconds $${BENCH_NODE_SECONDS:-20}
	$(PY) -m benchmarks.node.bench_node --plant zf_8hp70_car_driveline --seconds $${BENCH_NODE_SECONDS:-20}
	$(PY) -m benchmarks.node.bench_faults
	$(PY) -m benchmarks.testbench.bench_lockstep
	$(PY) -m benchmarks.testbench.bench_suite

clean:
	rm -rf $(VENV) build $(OUT) *.egg-info
