# hydro_rig_sim developer / CI entry points.
#
#   make venv    create .venv if missing and install requirements.txt + this package (editable)
#   make test    venv, then pytest test/ examples/ (prints the 10 slowest durations)
#   make run     venv, then $(RUN_CMD)
#   make bench   venv, then benchmarks/bench_model.py, bench_bags.py, bench_dataset.py,
#                bench_node.py and bench_record.py
#   make soak    venv, then benchmarks/soak.py: node + recorder for SOAK_S seconds (default 1 h)
#   make clean   remove build/test artefacts (keeps .venv);  make distclean  also removes .venv
#
# Every target that may start rclpy runs through the domain allocator
# (hydro_rig_sim/testing/isolated_dds.py): DDS stays on loopback and each run gets a
# ROS_DOMAIN_ID of its own. Force one with e.g. `make run ROS_DOMAIN_ID=7`.

SHELL := /bin/bash
.DEFAULT_GOAL := test

VENV := .venv
PY := $(VENV)/bin/python
PYTHON ?= $(shell command -v python3.11 || command -v python3)
PIP_VERSION := 26.3
REQ_STAMP := $(VENV)/.requirements-installed
STAMP := $(VENV)/.hydro_rig_sim-installed
# @mcap/core (the Foxglove app's MCAP reader) for test/test_bags_batch.py, pinned by the lock.
JS_DIR := $(VENV)/mcap-js
JS_STAMP := $(JS_DIR)/.installed

# The main job: the rig node playing the paper scenario in real time, one status line a second.
RUN_CMD ?= hydro_rig_node --ros-args -p scenario:=paper -p status_period:=1.0
PYTEST_ARGS ?= -q --durations=10
TESTS ?= test/ examples/

export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONUNBUFFERED := 1
export NUMBA_CACHE_DIR ?= $(CURDIR)/$(VENV)/numba_cache
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export VIRTUAL_ENV := $(CURDIR)/$(VENV)

# Run the file directly (not -m) so a half-written package __init__ cannot break the wrapper.
DDS := $(PY) hydro_rig_sim/testing/isolated_dds.py --

.PHONY: venv test run bench soak clean distclean

venv: $(STAMP) $(JS_STAMP)

PIP := $(PY) -m pip --disable-pip-version-check
# pip's output goes to a log (this machine's pip config prints one warning per package);
# it is shown only if the step fails.
LOGGED = > $(VENV)/$(1).log 2>&1 || { cat $(VENV)/$(1).log; echo "make: $(1) failed (log: $(VENV)/$(1).log)"; exit 1; }

# Two stamps, both idempotent and fast when up to date:
#  - requirements: venv + pinned requirements.txt (re-runs only when requirements.txt changes);
#  - package: editable install of this package (re-runs when packaging metadata changes).
# A lock serialises concurrent set-ups sharing one .venv.
$(REQ_STAMP): requirements.txt
	@mkdir -p $(VENV)
	@exec 9>$(VENV)/.setup.lock && flock 9 && set -e && \
	if [ ! -x $(PY) ]; then \
	  echo "creating $(VENV) with $(PYTHON) ($$($(PYTHON) --version))"; \
	  $(PYTHON) -m venv $(VENV); \
	fi && \
	if [ "$$($(PIP) --version | cut -d' ' -f2)" != "$(PIP_VERSION)" ]; then \
	  echo "installing pip==$(PIP_VERSION)"; \
	  $(PIP) install pip==$(PIP_VERSION) $(call LOGGED,pip-upgrade); \
	fi && \
	echo "installing requirements.txt into $(VENV) (log: $(VENV)/pip-requirements.log)" && \
	$(PIP) install -r requirements.txt $(call LOGGED,pip-requirements) && \
	touch $@

# --no-build-isolation: build with the venv's pinned setuptools (no download, reproducible).
# pip builds a PEP 660 editable wheel, so the console scripts land in $(VENV)/bin
# (setup.cfg's [develop]/[install] script dirs only apply to setup.py develop/install, i.e. colcon).
$(STAMP): $(REQ_STAMP) setup.py setup.cfg package.xml
	@exec 9>$(VENV)/.setup.lock && flock 9 && set -e && \
	echo "installing hydro_rig_sim (editable) into $(VENV)" && \
	$(PIP) install --no-deps --no-build-isolation -e . $(call LOGGED,pip-editable) && \
	touch $@

$(JS_STAMP): test/js/package.json test/js/package-lock.json
	@mkdir -p $(JS_DIR) && cp test/js/package.json test/js/package-lock.json $(JS_DIR)/
	@command -v npm >/dev/null || { echo "make: npm (Node.js) is needed for @mcap/core"; exit 1; }
	@echo "installing @mcap/core into $(JS_DIR) (npm ci)"
	@npm ci --prefix $(JS_DIR) --no-audit --no-fund $(call LOGGED,npm-ci) && touch $@

test: $(STAMP) $(JS_STAMP)
	$(DDS) pytest $(PYTEST_ARGS) $(TESTS)

run: $(STAMP)
	$(DDS) $(RUN_CMD)

bench: $(STAMP)
	$(DDS) bash -c 'set -e; python benchmarks/bench_model.py; python benchmarks/bench_bags.py; \
	  python benchmarks/bench_dataset.py; \
	  python benchmarks/bench_node.py; python benchmarks/bench_publish.py; \
	  python benchmarks/bench_record.py; \
	  python benchmarks/bench_faults.py; \
	  python benchmarks/bench_record.py --recording-qos; \
	  python benchmarks/bench_lockstep.py; python benchmarks/bench_discovery.py; \
	  python benchmarks/bench_record_lockstep.py; \
	  python benchmarks/bench_console.py; \
	  python benchmarks/bench_calibrate_coverage.py; \
	  python benchmarks/bench_calibrate_coverage.py --supply command; \
	  python benchmarks/bench_calibrate_live.py; python benchmarks/bench_calibrate_live.py --lockstep'

SOAK_S ?= 3600
soak: $(STAMP)
	$(DDS) python benchmarks/soak.py --duration $(SOAK_S)

clean:
	rm -rf build install log .pytest_cache *.egg-info $(VENV)/numba_cache   # numba caches, one folder per source hash
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
