# drivetrain_sim: environment, tests and demo. `make test` / `make run` on a fresh
# clone create .venv themselves (Python 3.11, pins in requirements.txt).

SHELL := /bin/bash
.DEFAULT_GOAL := test

PYTHON ?= python3.11
VENV := $(CURDIR)/.venv
VENV_PY := $(VENV)/bin/python
# Two stamps: the pinned requirements, and the editable install of this package.
REQS_STAMP := $(VENV)/.requirements.stamp
PKG_STAMP := $(VENV)/.package.stamp
# The interface packages of interfaces/, built with CMake into the venv (docs/environment.md).
IFACE_STAMP := $(VENV)/.interfaces.stamp
IFACE_SOURCES := $(shell find interfaces -type f -not -name '*~')

# --- Environment of every recipe -------------------------------------------------
# DDS traffic must stay on loopback: mandatory, not overridable from the environment.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
unexport ROS_STATIC_PEERS
# Default domain; override with `make test ROS_DOMAIN_ID=7` or in the environment.
ROS_DOMAIN_ID ?= 42
export ROS_DOMAIN_ID
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp
export MPLBACKEND := Agg
export PATH := $(VENV)/bin:$(PATH)
# The venv is the ROS underlay (the wheels install their ament index there); a
# sourced /opt/ros PYTHONPATH would shadow the venv's packages with another Python's.
export AMENT_PREFIX_PATH := $(VENV)
unexport PYTHONPATH

.PHONY: venv test test-core run lint bench soak mutate clean distclean

venv: $(PKG_STAMP) $(IFACE_STAMP)

$(VENV_PY):
	$(PYTHON) -m venv $(VENV)

$(REQS_STAMP): requirements.txt | $(VENV_PY)
	$(VENV_PY) -m pip install $$(grep -E '^pip==' requirements.txt || echo --upgrade pip)
	$(VENV_PY) -m pip install -r <(grep -v -E '^fmpy==' requirements.txt)
	$(VENV_PY) -m pip install --no-deps $$(grep -E '^fmpy==' requirements.txt)
	touch $@

# --no-build-isolation: build with the pinned setuptools from requirements.txt.
# An editable install puts the console scripts on .venv/bin but skips setup.py's
# data_files, so the ament index entry and share/ are linked into the venv by hand
# (as `colcon build --symlink-install` would): get_package_share_directory() then
# finds the live config/ of this checkout. Keep in step with data_files in setup.py.
# The editable install also builds the compiled kernel in place (docs/kernel.md):
# a changed _kernel.c rebuilds it.
$(PKG_STAMP): $(REQS_STAMP) setup.py setup.cfg drivetrain_sim/core/_kernel.c
	$(VENV_PY) -m pip install --no-deps --no-build-isolation -e .
	mkdir -p $(VENV)/share/ament_index/resource_index/packages $(VENV)/share/drivetrain_sim
	ln -sfn $(CURDIR)/resource/drivetrain_sim \
		$(VENV)/share/ament_index/resource_index/packages/drivetrain_sim
	ln -sfn $(CURDIR)/package.xml $(VENV)/share/drivetrain_sim/package.xml
	ln -sfn $(CURDIR)/config $(VENV)/share/drivetrain_sim/config
	ln -sfn $(CURDIR)/launch $(VENV)/share/drivetrain_sim/launch
	touch $@

# tools/build_interfaces.py first mends the message wheels' exported CMake targets (they name
# the wheels' build machine's Python and numpy include directories), then builds
# simulation_interfaces (the part the node serves) and drivetrain_sim_interfaces with CMake
# and installs them into the venv: AMENT_PREFIX_PATH and the venv's lib/ find them as they
# find the wheels. A new requirements.txt may reinstall a wheel, so it is mended again.
$(IFACE_STAMP): $(REQS_STAMP) tools/build_interfaces.py $(IFACE_SOURCES)
	$(VENV_PY) tools/build_interfaces.py
	touch $@

# --durations: the slowest tests, named in every run's log (where the suite's minutes go).
# Workers: one a core and one more, since many tests wait on nodes running in real time;
# worksteal hands a worker that is done the tests another has not started (TEST_WORKERS=0:
# in this process, one test after another).
TEST_WORKERS ?= $(shell echo $$(( $$(nproc) + 1 )))
test: venv
	$(VENV_PY) -m pytest test -q -n $(TEST_WORKERS) --dist worksteal --durations=15

# The pure parts alone, no DDS: seconds.
test-core: venv
	$(VENV_PY) -m pytest test/core test/sizing test/files -q -m "not ros"

run: venv
	$(VENV)/bin/drivetrain-sim demo

lint: venv
	$(VENV_PY) -m pytest test/house/test_flake8.py test/house/test_pep257.py -q

# Benchmarks (not tests): each compares against a peer measured in the same run,
# prints its table and writes benchmarks/results/<name>.json; report.py then
# regenerates the table of docs/performance.md from those files (about 15 minutes).
BENCHMARKS := bench_core bench_node bench_recorder bench_visualization bench_tuning bench_sweep bench_fmu
bench: venv
	@set -e; for b in $(BENCHMARKS); do \
		echo "== benchmarks/$$b.py"; $(VENV_PY) benchmarks/$$b.py; echo; done
	$(VENV_PY) benchmarks/report.py

# An hour of simulated drive in fast mode and 10 minutes in real time, with recording.
soak: venv
	$(VENV_PY) tools/soak.py $(SOAK_ARGS)

# Mutation testing (not in CI: hours in full): the kill rate of the core, the encoders,
# the sweep's table and hand-listed _kernel.c mutants; e.g. MUTATE_ARGS='--sample 30'.
mutate: venv
	$(VENV_PY) tools/mutate.py $(MUTATE_ARGS)

clean:
	rm -rf build install log .pytest_cache .hypothesis *.egg-info
	find . -path ./.venv -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

# clean, and remove the virtual environment too
distclean: clean
	rm -rf $(VENV)
