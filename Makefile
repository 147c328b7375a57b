# rw_ros: `make test`, `make demo`, `make bench`, `make soak`, `make clean`. Needs only Python 3.10-3.14 with
# venv and pip: the first run builds the Python environment of the chosen ROS 2 distribution.
#
#   make test                         Jazzy, in .venv
#   RW_ROS_DISTRO=kilted make test    Kilted, in .venv-kilted
#
# The distribution is the project's own variable, RW_ROS_DISTRO: a sourced ROS 2 install exports
# ROS_DISTRO (humble, say), which must neither choose nor stop this build.
#   make test PYTEST_ARGS='-k lint -x'

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

# ROS 2 distribution of the PyPI wheels, and the interpreter that creates its environment.
RW_ROS_DISTRO ?= jazzy
PYTHON ?= python3
PYTEST_ARGS ?= -q

ifeq ($(RW_ROS_DISTRO),jazzy)
VENV := .venv
else ifeq ($(RW_ROS_DISTRO),kilted)
VENV := .venv-kilted
else
$(error RW_ROS_DISTRO=$(RW_ROS_DISTRO): expected jazzy (the default) or kilted)
endif

REQUIREMENTS := requirements.txt requirements-$(RW_ROS_DISTRO).txt
PY := $(VENV)/bin/python
# Holds the hash of $(REQUIREMENTS) the venv was built from: a changed file rebuilds the venv.
VENV_STAMP := $(VENV)/.rw_ros-requirements.sha256
REQUIREMENTS_HASH = $(shell cat $(REQUIREMENTS) | sha256sum | cut -d' ' -f1)
# `pip install -e .` reruns when the metadata changes or a module is added or removed (setup.py
# adds each console script once its module exists).
INSTALL_STAMP := $(VENV)/.rw_ros-installed
INSTALL_INPUTS := setup.py setup.cfg package.xml resource/rw_ros rw_ros $(wildcard rw_ros/nodes)
# Drops the one harmless pip warning that a machine's pip configuration can print by the thousand
# (an extra index folder that does not exist); every other line of pip's stderr passes.
PIP_QUIET := grep -v "^WARNING: Location '.*' is ignored: it is neither a file nor a directory"
# The benchmarks' own tools (py-spy), pinned; installed into the venv by `make bench` only.
BENCH_STAMP := $(VENV)/.rw_ros-bench-installed

# A sourced ROS 2 install puts its own rclpy (built for its own Python) on PYTHONPATH, ahead of
# the venv's site-packages: the venv's interpreter would import it and fail. The venv has all.
unexport PYTHONPATH

# The ROS 2 wheels install share/ under the venv prefix; ament_index_python needs it listed.
AMENT_PREFIX_PATH := $(abspath $(VENV))$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))
export AMENT_PREFIX_PATH

.PHONY: help venv test test-under-load demo bench soak clean distclean

help:
	@echo 'make test       build $(VENV) on first use, then run the test suite (ROS 2 $(RW_ROS_DISTRO))'
	@echo 'make test-under-load   make test beside a CPU hog of twice the cores (LOAD_RUNS=3: 3 runs)'
	@echo 'make demo       the closed-loop slew offline and live (CSVs and plots in out/demo/)'
	@echo 'make bench      the live benchmarks (at most 20 min); rewrites benchmarks/RESULTS.md'
	@echo 'make soak       the 30-minute soak; adds its run to benchmarks/RESULTS.md'
	@echo 'make venv       only build $(VENV) and install rw_ros into it'
	@echo 'make clean      remove build output (colcon, pip, caches, out/); distclean: also venvs'
	@echo 'RW_ROS_DISTRO=kilted make ...   the same with ROS 2 Kilted in .venv-kilted'

venv: $(INSTALL_STAMP)

# A venv without a stamp (built by hand) is completed in place; one whose stamp disagrees with
# the requirement files is rebuilt from scratch.
$(VENV_STAMP): $(REQUIREMENTS)
	@if [ -f $@ ] && [ "$$(cat $@)" = '$(REQUIREMENTS_HASH)' ]; then touch $@; exit 0; fi; \
	if ! command -v $(PYTHON) >/dev/null; then \
	  echo 'make: $(PYTHON) not found: install Python 3.11 (3.10-3.14 work), or make PYTHON=...' >&2; \
	  exit 1; \
	fi; \
	if ! $(PYTHON) -c 'import sys; sys.exit(not (3, 10) <= sys.version_info[:2] <= (3, 14))'; then \
	  echo "make: the ROS 2 wheels need CPython 3.10-3.14; $(PYTHON) is $$($(PYTHON) -V 2>&1)" >&2; \
	  exit 1; \
	fi; \
	if ! $(PYTHON) -c 'import venv, ensurepip' 2>/dev/null; then \
	  v=$$($(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])'); \
	  echo "make: '$(PYTHON) -m venv' is not available: install the Debian/Ubuntu package" \
	    "python3-venv (or python$$v-venv), e.g. sudo apt-get install python$$v-venv" >&2; \
	  exit 1; \
	fi; \
	if [ -f $@ ] || [ ! -x $(PY) ]; then \
	  echo 'make: building $(VENV) (ROS 2 $(RW_ROS_DISTRO)) from $(REQUIREMENTS)'; \
	  rm -rf $(VENV); \
	  $(PYTHON) -m venv $(VENV); \
	else \
	  echo 'make: $(VENV) has no stamp: installing $(REQUIREMENTS) into it'; \
	fi; \
	$(PY) -m pip install -q -r requirements-$(RW_ROS_DISTRO).txt 2> >($(PIP_QUIET) >&2 || true); \
	rm -f $(INSTALL_STAMP); \
	echo '$(REQUIREMENTS_HASH)' > $@

$(INSTALL_STAMP): $(VENV_STAMP) $(INSTALL_INPUTS)
	$(PY) -m pip install -q --no-deps --no-build-isolation -e . 2> >($(PIP_QUIET) >&2 || true)
	@touch $@

# The tests run on TEST_WORKERS processes at once (pytest-xdist, each worker in a ROS domain of its
# own). --dist loadscope as test/xdist_balance.py groups it: the tests sharing a module fixture
# stay on one worker, so it starts once; every other test is a unit of its own; the units go out
# heaviest first (test/durations.json), so both workers finish together. Four workers on
# two cores took 7-9 min instead of 14-16 but loaded the live-loop tests enough that a wheel
# started late or a recorder fell a second behind; two keep the load of one suite and its
# nodes near the machine's cores. TEST_WORKERS=0 runs the suite in one process, as `pytest` does.
TEST_WORKERS ?= 2
test: $(INSTALL_STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadscope $(PYTEST_ARGS)

# `make test` LOAD_RUNS times in a row beside a CPU hog of twice the cores (busy shell loops):
# the load of a shared HIL bench, under which the suite must pass as it does at rest. The hogs
# start with the recipe and are killed when it ends, however it ends (a failure, Ctrl-C).
LOAD_RUNS ?= 1
test-under-load: $(INSTALL_STAMP)
	@hogs=(); trap 'kill $${hogs[@]+"$${hogs[@]}"} 2>/dev/null || true' EXIT; \
	for _ in $$(seq $$((2 * $$(nproc)))); do (while :; do :; done) & hogs+=($$!); done; \
	echo "make: $${#hogs[@]} CPU hogs beside the suite (pids $${hogs[*]})"; \
	for run in $$(seq $(LOAD_RUNS)); do \
	  echo "make: run $$run of $(LOAD_RUNS) under load"; \
	  start=$$(date +%s); \
	  $(MAKE) --no-print-directory test; \
	  echo "make: run $$run passed in $$(( $$(date +%s) - start )) s under load"; \
	done

# The closed-loop slew offline and live through the nodes; `rw-ros demo --seed` is the seed case.
demo: $(INSTALL_STAMP)
	$(VENV)/bin/rw-ros demo

$(BENCH_STAMP): requirements-bench.txt $(INSTALL_STAMP)
	$(PY) -m pip install -q -r requirements-bench.txt 2> >($(PIP_QUIET) >&2 || true)
	@touch $@

# Not part of `make test`. benchmarks/bench_system.py runs every part within its budget and
# writes benchmarks/RESULTS.md; the older bench_core.py, bench_loop.py and bench_wheel_node.py
# run by hand (`.venv/bin/python benchmarks/bench_core.py`).
bench: $(BENCH_STAMP)
	$(PY) benchmarks/bench_system.py

soak: $(BENCH_STAMP)
	$(PY) benchmarks/_soak.py

clean:
	rm -rf build install log out dist *.egg-info .pytest_cache .ruff_cache
	find . -path './.venv*' -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf .venv .venv-kilted
