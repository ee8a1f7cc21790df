# Thin driver: installs what is missing, then configures, builds and acts through CMake presets.
#   make demo    the main job (paper scenario on the embedded defaults)
#   make test    every test
#   make bench   the benchmarks (ctest label bench)
SHELL := /bin/bash
APT_PACKAGES := cmake ninja-build g++ libeigen3-dev catch2 libsundials-dev
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
PRESET := release

.PHONY: demo test bench deps build clean

deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

build: deps
	cmake --preset $(PRESET)
	cmake --build --preset $(PRESET)

demo: build
	./build/$(PRESET)/src/mobarm_demo

test: build
	ctest --preset $(PRESET)

bench: build
	ctest --preset bench

clean:
	rm -rf build
