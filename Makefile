# The two commands of the README: `make demo` (the main job) and `make test` (the suite).
# Both create .venv when it is missing and (re)install only when the package metadata changed.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.tde_control-installed
ROS_WHEELS := ros-jazzy-rclpy[fastrtps] ros-jazzy-common-interfaces

# With a sourced ROS 2 Jazzy (ROS_DISTRO=jazzy) the venv sees its rclpy; otherwise the PyPI wheels
# are installed into the venv, and ament_index_python needs the venv prefix on AMENT_PREFIX_PATH.
ifeq ($(ROS_DISTRO),jazzy)
VENV_FLAGS := --system-site-packages
else
VENV_FLAGS :=
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH),)
endif

.PHONY: demo test lint bench paper clean

$(STAMP): setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV_FLAGS) $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -e ".[test]"
ifneq ($(ROS_DISTRO),jazzy)
	$(PY) -m pip install --quiet $(ROS_WHEELS)
endif
	@# iproute2 (`ip`) for the two-host test (test/ros/test_two_hosts.py, network namespaces);
	@# installed only when missing and apt-get exists (here as root), else the test skips.
	@command -v ip >/dev/null 2>&1 || { command -v apt-get >/dev/null 2>&1 \
	  && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq iproute2 >/dev/null 2>&1 \
	  || { command -v apt-get >/dev/null 2>&1 && apt-get update -qq >/dev/null 2>&1 \
	       && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq iproute2 >/dev/null 2>&1; } \
	  || echo "note: iproute2 not installed; the two-host test will be skipped"; }
	@touch $(STAMP)

# control_msgs for the FollowJointTrajectory action: a sourced ROS's, else built from the wheels
# into the venv (~20 s once); without a compiler set-up says so and goes on (interfaces/README.md).
INTERFACES := $(VENV)/.control_msgs-installed

$(INTERFACES): $(STAMP) interfaces/build.py $(wildcard interfaces/control_msgs/*.* interfaces/control_msgs/*/*)
	@$(PY) interfaces/build.py $(VENV)

demo: $(STAMP) $(INTERFACES)
	$(VENV)/bin/tde demo

test: $(STAMP) $(INTERFACES)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m pytest

paper: $(STAMP) $(INTERFACES)
	$(VENV)/bin/tde paper

BENCH_STAMP := $(VENV)/.tde_control-bench-installed

$(BENCH_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e ".[test,bench]"
	@touch $(BENCH_STAMP)

bench: $(BENCH_STAMP) $(INTERFACES)
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) build install log *.egg-info
