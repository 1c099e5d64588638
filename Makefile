# `make run` and `make test` do all set-up on a fresh Debian machine (see the README).
# Each step leaves a stamp, so a second run does no set-up work and rebuilds only what changed.

PYTHON      ?= python3
VENV        := .venv
PY          := $(VENV)/bin/python
PIP         := $(PY) -m pip
STAMPS      := build/stamps
CTEST_DIR   := build/ctest
# chromium + chromium-driver: the dashboard's browser tests (Playwright drives /usr/bin/chromium).
# mosquitto: the MQTT broker of the VDA 5050 fleet interface.
# gstreamer1.0-* and gir1.2-gstreamer-1.0: the JETANK camera's GStreamer path, tested with
# videotestsrc; libgirepository1.0-dev, libcairo2-dev, pkg-config: pip builds PyGObject against them.
APT_PACKAGES := libopencv-dev libeigen3-dev libgtest-dev cmake g++ make chromium chromium-driver \
                mosquitto gstreamer1.0-tools gstreamer1.0-plugins-base gstreamer1.0-plugins-good \
                gir1.2-gstreamer-1.0 libgirepository1.0-dev libcairo2-dev pkg-config \
                systemd
CPP_SOURCES := $(shell find cpp -name '*.cpp' -o -name '*.hpp' 2>/dev/null) CMakeLists.txt
CPP_TESTS   := $(shell find tests/cpp examples/cpp -name '*.cpp' -o -name '*.hpp' 2>/dev/null)
JOBS        ?= 2

.PHONY: all run test ctest pytest lint format bench clean distclean help
all: test

help:
	@echo "make run     set up (apt, .venv, build) and run python -m agv"
	@echo "make test    set up, then lint, ctest and pytest"
	@echo "make lint    ruff and mypy on the Python code"
	@echo "make bench   run the benchmarks in tools/"

$(STAMPS)/apt:
	@mkdir -p $(STAMPS)
	@if dpkg -s $(APT_PACKAGES) >/dev/null 2>&1; then echo "apt: all packages present"; \
	else echo "apt: installing $(APT_PACKAGES)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(APT_PACKAGES); fi
	@touch $@

$(STAMPS)/venv: pyproject.toml | $(STAMPS)/apt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q "scikit-build-core>=0.10" "pybind11>=2.13"
	@touch $@

# Editable install: Python files are used from the source tree; the C++ module is rebuilt
# (incrementally, in build/) whenever a C++ file or the build description changes.
$(STAMPS)/install: $(STAMPS)/venv $(CPP_SOURCES) pyproject.toml
	flock build/.install.lock $(PIP) install -q --no-build-isolation -e ".[test,serve]"
	@touch $@

$(STAMPS)/ctest-build: $(STAMPS)/apt $(CPP_SOURCES) $(CPP_TESTS)
	@mkdir -p build
	cmake -S . -B $(CTEST_DIR) -DCMAKE_BUILD_TYPE=Release -DAGV_BUILD_TESTS=ON -DAGV_BUILD_PYTHON=OFF >/dev/null
	flock build/.ctest.lock cmake --build $(CTEST_DIR) -j$(JOBS)
	@touch $@

ctest: $(STAMPS)/ctest-build
	ctest --test-dir $(CTEST_DIR) --output-on-failure -j$(JOBS)

# The C++ core on aarch64 (the Jetson Nano): cross-built against an arm64 Debian root kept in
# build/arm64, tested under qemu-user-static, outputs compared with x86-64's. Installs its own apt
# packages; not part of `make test` (about 20 min the first time, 2 min after; docs/arm64.md).
.PHONY: test-arm64
test-arm64: $(STAMPS)/ctest-build
	JOBS=$(JOBS) tools/arm64/test_arm64.sh $(CTEST_DIR)/agv_core_tests

pytest: $(STAMPS)/install
	$(PY) -m pytest -q

lint: $(STAMPS)/install
	$(PY) -m ruff check python edge arm tools tests examples
	$(PY) -m ruff format --check python edge arm tools tests examples
	$(PY) -m mypy
	$(PY) -m mypy examples/python

format: $(STAMPS)/install
	$(PY) -m ruff format python edge arm tools tests examples
	$(PY) -m ruff check --fix python edge arm tools tests examples

test: lint ctest pytest

run: $(STAMPS)/install
	$(PY) -m agv $(ARGS)

bench: $(STAMPS)/install
	$(PY) tools/bench_pipeline.py
	$(PY) tools/bench_sim.py
	$(PY) tools/bench_edge.py
	$(PY) tools/bench_missions.py
	$(PY) tools/bench_reliability.py

clean:
	rm -rf build

distclean: clean
	rm -rf $(VENV)
