# Thin driver: installs what is missing, then configures, builds and acts through CMake presets.
#   make demo    the main job: the paper scenario on the embedded defaults -> results/ (signals, figures)
#   make test    every test (C++ through ctest, Python through pytest)
#   make bench   the benchmarks (ctest label bench)
SHELL := /bin/bash
APT_PACKAGES := cmake ninja-build g++ libeigen3-dev catch2 libsundials-dev python3 python3-venv python3-dev \
  clang libclang-rt-14-dev gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
PRESET := release
VENV := .venv
PY := $(VENV)/bin/python
PY_PACKAGES := pybind11 scikit-build-core numpy matplotlib pillow pytest scipy control

.PHONY: demo test bench deps build python firmware clean

deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

# The virtual environment inside the repo, created only if absent.
$(VENV)/.ready: | deps
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(PY_PACKAGES)
	@touch $@

build: deps
	cmake --preset $(PRESET)
	cmake --build --preset $(PRESET)

python: $(VENV)/.ready
	$(PY) -m pip install -q --no-build-isolation .

demo: build python
	$(PY) -m mobarm run paper --out results --animate robot.gif --verify

test: build python
	ctest --preset $(PRESET)
	MOBARM_DEMO=$(CURDIR)/build/$(PRESET)/src/mobarm_demo $(PY) -m pytest -q tests/python
	@echo "== the C++ suite again under AddressSanitizer + UndefinedBehaviorSanitizer"
	cmake --preset sanitize
	cmake --build --preset sanitize
	ctest --preset sanitize
	@echo "== libFuzzer: short bounded runs"
	cmake --preset fuzz
	cmake --build --preset fuzz
	ctest --preset fuzz
	@echo "== Cortex-M4F cross-compile of the firmware loop"
	cmake/firmware.sh

bench: build python
	rm -f build/$(PRESET)/bench_results.jsonl
	ctest --preset bench
	$(PY) bench/update_readme.py build/$(PRESET)/bench_results.jsonl

firmware: deps
	cmake/firmware.sh

clean:
	rm -rf build
