# The two set-up commands of the README:
#   make sim    runs the digital simulation on shipped defaults
#   make test   runs the whole test suite (FlightGear and the GigE emulator included)
# Both install what they need first (Debian 12 packages via apt, crates via cargo).

# Debian packages the build and the tests need. Each line says who needs it.
BUILD_PACKAGES := pkg-config clang libclang-dev libopencv-dev libaravis-dev libusb-1.0-0-dev fonts-dejavu-core
# opencv-doc: the chessboard photographs (left01.jpg...) of tests/calibration_photos.rs.
# slurm-wlm munge: the one-node Slurm of tests/montecarlo_shards.rs.
TEST_PACKAGES := flightgear xvfb dbus-daemon libgl1-mesa-dri opencv-doc aravis-tools aravis-tools-cli systemd slurm-wlm munge

SHELL := /bin/bash
CARGO ?= cargo
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: sim test deps-build deps-test check

sim: deps-build
	$(CARGO) run --release --locked -- sim

test: deps-build deps-test
	bash .ci/test

# Installs only the packages that are missing, so a warm machine skips apt.
deps-build:
	@bash .ci/apt-install $(BUILD_PACKAGES)

deps-test:
	@bash .ci/apt-install $(TEST_PACKAGES)

check:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets --locked -- -D warnings
