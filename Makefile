# SPDX-License-Identifier: BSD-3-Clause
# Thin driver: installs what is missing, then runs CMake's workflow presets (CMakePresets.json:
# configure, build and test in one command each: test, sanitize, fuzz, firmware, bench).
#   make demo    the main job: the paper scenario on the embedded defaults -> results/ (signals, figures,
#                the animation, the 3D replay)
#   make test    every test (C++ through ctest, Python through pytest, sanitizers, fuzzers, firmware)
#   make bench   the benchmarks (ctest label bench)
#   make docs    the documentation site (build/docs/html), warnings as errors
# Each target installs only what it needs: the demo needs no test framework, clang or cross compiler.
SHELL := /bin/bash
# Relative paths in the compiler cache: a second clone (CI) reuses what the first compiled.
export CCACHE_BASEDIR := $(CURDIR)
# Builds with debug information (sanitize, fuzz) would otherwise hash the build directory and miss
# in every new clone; the price is a debug-info working directory that may name the first clone.
export CCACHE_NOHASHDIR := 1
DEMO_APT := cmake ninja-build g++ ccache libeigen3-dev libsundials-dev libtomlplusplus-dev python3 python3-venv python3-dev
# The vector maths libraries the lanes are measured against (bench/bench_vector_maths.cpp).
BENCH_APT := libxsimd-dev libsleef-dev libhwy-dev
TEST_APT := $(DEMO_APT) catch2 clang clang-format socat libclang-rt-14-dev gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm liburdfdom-tools chromium doxygen
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
PRESET := release
VENV := .venv
PY := $(VENV)/bin/python
# The interpreter CMake asks for the FMI headers and runs the Python benchmarks in: the presets read
# it from the environment (unset, CMake finds one itself).
export MOBARM_PYTHON := $(CURDIR)/$(PY)
DEMO_PY := pybind11 scikit-build-core numpy matplotlib pillow meshcat
SWEEP_PY := dask distributed xarray zarr tqdm
FMU_PY := fmpy
# Runs as ROS 2 logs (mobarm.ros): the MCAP container and rosbags' CDR serialiser; mcap-ros2-support
# is the tests' independent decoder.
ROS_PY := mcap rosbags mcap-ros2-support
TUNE_PY := optuna
# The controller link's serial ports (mobarm.hil).
HIL_PY := pyserial
# yourdfpy is the independent URDF reader; Playwright drives Debian's chromium (it downloads no browser).
VIEW_PY := yourdfpy playwright
DOCS_PY := sphinx breathe myst-parser
# Drake is a peer in the benchmark only (a large wheel no test needs).
BENCH_PY := drake
# ruff runs the Python lint of pyproject.toml's [tool.ruff] (tests/python/test_package.py).
TEST_PY := $(DEMO_PY) pytest ruff scipy control ruckig toppra hypothesis gymnasium build auditwheel $(SWEEP_PY) $(FMU_PY) $(ROS_PY) $(TUNE_PY) $(HIL_PY) $(VIEW_PY) $(DOCS_PY)

.PHONY: demo test bench docs demo-deps test-deps build-demo build python-demo python firmware clean format format-check

# apt-get only for the packages that are missing.
define apt_install
	@missing=""; for p in $(1); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "== installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi
endef

# The virtual environment inside the repo, created only if absent; a stamp per package set.
define venv_install
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	@echo "== Python packages: $(1)"
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(1)
	@touch $@
endef

demo-deps:
	$(call apt_install,$(DEMO_APT))
test-deps:
	$(call apt_install,$(TEST_APT))

$(VENV)/.demo-ready: Makefile | demo-deps
	$(call venv_install,$(DEMO_PY))
$(VENV)/.test-ready: Makefile | test-deps
	$(call venv_install,$(TEST_PY))
$(VENV)/.bench-ready: Makefile | $(VENV)/.test-ready
	$(call apt_install,$(BENCH_APT))
	$(call venv_install,$(BENCH_PY))

# The demo builds its own executable only; the test configuration adds tests and benchmarks to the
# same build directory, so nothing is compiled twice.
build-demo: demo-deps
	@echo "== configure and build mobarm_demo"
	cmake --preset $(PRESET) -DMOBARM_BUILD_TESTS=OFF -DMOBARM_BUILD_BENCHMARKS=OFF
	cmake --build --preset $(PRESET) --target mobarm_demo

build: test-deps $(VENV)/.test-ready
	cmake --preset $(PRESET)
	cmake --build --preset $(PRESET)

python-demo: $(VENV)/.demo-ready
	@echo "== build the Python package (pip install .)"
	$(PY) -m pip install -q --no-build-isolation .

python: $(VENV)/.test-ready
	$(PY) -m pip install -q --no-build-isolation .

# The Python package carries the same C++ core (one build, not two); the C++ demo executable is
# built by `make test` or `make build-demo`.
demo: python-demo
	$(PY) -m mobarm run paper --out results --animate robot.gif --view replay.html --verify

# The documentation site: Doxygen's XML of the headers, then Sphinx (MyST pages, breathe, autodoc of
# the installed package), warnings as errors in both (an undocumented public symbol is one).
docs: python
	@echo "== documentation: Doxygen, then Sphinx -> build/docs/html/index.html"
	mkdir -p build/docs/doxygen
	doxygen docs/Doxyfile
	$(PY) -m sphinx -E -W --keep-going -q -b html docs build/docs/html

# The release build and its C++ suite (workflow "test"), the Cortex-M4F programs, the package and the
# docs come first: the Python suite runs the firmware under QEMU against the host build and reads
# the built site (tests/python/test_docs.py).
# pytest leaves a core idle most of the time (it is mostly one process), so the sanitizer workflow
# (build and C++ suite) runs beside it at a lower priority, its output in a log that is printed if
# it fails; a failing pytest stops it (its own process group).
# The formatters in check mode: clang-format (.clang-format) over the C++ tree, ruff
# ([tool.ruff] in pyproject.toml) over the Python; `make format` applies clang-format.
CXX_SOURCES = $(shell git ls-files '*.cpp' '*.hpp' '*.h')
format-check: test-deps $(VENV)/.test-ready
	@echo "== clang-format and ruff, check mode"
	@clang-format --dry-run --Werror $(CXX_SOURCES) && echo "clang-format: $(words $(CXX_SOURCES)) files as formatted"
	$(PY) -m ruff check --no-cache python tests/python examples bench docs/conf.py

format: test-deps
	clang-format -i $(CXX_SOURCES)

test: format-check test-deps $(VENV)/.test-ready
	cmake --workflow --preset test
	$(MAKE) --no-print-directory firmware python docs
	@mkdir -p build
	@echo "== the sanitizer workflow runs beside pytest (build/sanitize.log)"
	@set -m; nice -n 10 cmake --workflow --preset sanitize > build/sanitize.log 2>&1 & sanitize=$$!; set +m; \
	  MOBARM_DEMO=$(CURDIR)/build/$(PRESET)/src/mobarm_demo $(PY) -m pytest -q tests/python; \
	  status=$$?; \
	  if [ $$status != 0 ]; then kill -- -$$sanitize 2>/dev/null; wait $$sanitize; exit $$status; fi; \
	  echo "== waiting for the sanitizer workflow"; \
	  wait $$sanitize || { tail -n 120 build/sanitize.log; exit 1; }
	@echo "== the C++ suite under AddressSanitizer + UndefinedBehaviorSanitizer:"; tail -n 3 build/sanitize.log
	@echo "== libFuzzer: short bounded runs"
	cmake --workflow --preset fuzz
	@echo "== Cortex-M4F sizes (the emulated run was checked by tests/python/test_firmware.py)"
	cat build/cortex-m4f/size.txt

# The portable build (x86-64 baseline, the batched kernels' AVX2 and AVX-512 versions chosen at run
# time) and the same C++ benchmarks built with -march=native, side by side in one table.
bench: $(VENV)/.bench-ready python
	rm -f build/$(PRESET)/bench_results.jsonl build/native/bench_results.jsonl
	cmake --workflow --preset bench
	cmake --workflow --preset bench-native
	$(PY) bench/update_performance.py build/$(PRESET)/bench_results.jsonl build/native/bench_results.jsonl

firmware: test-deps
	@echo "== Cortex-M4F cross-compile: the firmware loop and the emulated paper scenario"
	cmake --workflow --preset firmware

clean:
	rm -rf build
