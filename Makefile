# Developer entry points: make venv | make test | make demo | make clean

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
PYTEST_ARGS ?=

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c

# pip prints one harmless "Location ... is ignored" warning per configured index path;
# drop those lines and keep pip's exit status (pipefail).
QUIET_PIP := { grep -v 'is ignored: it is neither' || true; }

.PHONY: venv test demo clean

venv: $(VENV)/.stamp

$(VPY):
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else "$(PYTHON) is Python %d.%d; ROS 2 Jazzy wheels need 3.10 to 3.13" % sys.version_info[:2])'
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV) || { rm -rf $(VENV); echo "python3 -m venv failed: install python3-venv (apt-get install python3-venv)" >&2; exit 1; }

# Reinstall when the pins or the package metadata (entry points) change.
# The editable install puts the console scripts (mjopd, plant, ...) in $(VENV)/bin.
$(VENV)/.stamp: requirements.txt setup.py setup.cfg package.xml | $(VPY)
	$(VPY) -m pip install -r requirements.txt 2>&1 | $(QUIET_PIP)
	$(VPY) -m pip install --no-deps -e . 2>&1 | $(QUIET_PIP)
	touch $@

# pytest exits 5 when it collects nothing; any non-zero exit fails the target.
# pytest-xdist runs the tests in TEST_WORKERS processes (auto: one per CPU), each in a ROS
# domain of its own (test/conftest.py), one test module per worker at a time (its
# module-scoped graph comes up once); it prints the 15 slowest tests (docs/testing.md).
TEST_WORKERS ?= auto
test: venv
	$(VPY) -m pytest test -q -n $(TEST_WORKERS) --dist loadfile --durations=15 $(PYTEST_ARGS)

# The main job: worker graphs, ZN and the GA through the graph, bag, report (runs/<timestamp>/).
# DDS stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise.
# DEMO_ARGS passes options to mjopd demo (mjopd demo --help), e.g. DEMO_ARGS='--workers 1'.
DEMO_ARGS ?=
demo: venv
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} $(VENV)/bin/mjopd demo $(DEMO_ARGS)

clean:
	rm -rf build/ install/ log/
