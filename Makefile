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

.PHONY: sim test deps-build deps-test check install

# `make install` (README, "Running on the rig under systemd"): the binary, the
# unit, and the rig's config with every file it names. The config keeps the
# repository's layout under $(CONFDIR) (config/hil.toml beside markers.csv,
# calibration/ beside config/), so the names in it, relative to the config
# file, point at the installed files. DESTDIR stages into another root.
DESTDIR ?=
PREFIX ?= /usr/local
SYSCONFDIR ?= /etc
CONFDIR := $(SYSCONFDIR)/aar-hil
UNITDIR ?= /etc/systemd/system
# The binary to install; `cargo build --release` makes it.
AAR_HIL_BIN ?= target/release/aar-hil
CONFIG_FILES := config/hil.toml config/markers.csv
CALIBRATION_FILES := $(wildcard calibration/*.yml)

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

# Files under $(CONFDIR) are the operator's once installed: an existing one is
# kept, and the shipped version is put beside it as FILE.new.
install:
	@test -x "$(AAR_HIL_BIN)" || { echo "error: $(AAR_HIL_BIN) not found: run cargo build --release first" >&2; exit 1; }
	install -D -m 0755 "$(AAR_HIL_BIN)" "$(DESTDIR)$(PREFIX)/bin/aar-hil"
	@set -e; for f in $(CONFIG_FILES) $(CALIBRATION_FILES); do \
	  dest="$(DESTDIR)$(CONFDIR)/$$f"; \
	  if [ -e "$$dest" ] && ! cmp -s "$$f" "$$dest"; then \
	    install -D -m 0644 "$$f" "$$dest.new"; echo "kept $$dest (changed); the shipped one is $$dest.new"; \
	  else \
	    install -D -m 0644 "$$f" "$$dest"; echo "installed $$dest"; \
	  fi; \
	done
	install -d "$(DESTDIR)$(UNITDIR)"
	sed -e 's|/usr/local/|$(PREFIX)/|g' -e 's|/etc/aar-hil/|$(CONFDIR)/|g' systemd/aar-hil.service \
	  > "$(DESTDIR)$(UNITDIR)/aar-hil.service"
	chmod 0644 "$(DESTDIR)$(UNITDIR)/aar-hil.service"
	install -D -m 0644 README.md "$(DESTDIR)$(PREFIX)/share/doc/aar-hil/README.md"
