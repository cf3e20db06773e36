# torpa — Toolbox for Optimal Railway Propulsion Architectures
#   make demo    simulate the embedded default (Ulm Hbf – Oberstdorf, VT612) into out/demo/,
#                then optimise its propulsion architecture and plot the front
#   make test    the whole test suite
#   make bench   criterion benchmarks of the driving model (see BENCHMARKS.md)
# Both demo and test first install what they need (make deps).

SHELL := /bin/bash
CARGO ?= cargo
# Run apt-get as root, or through sudo when there is one.
# Written as if/elif so that root never gets sudo: `a || b && c` is `(a || b) && c` in sh.
SUDO := $(shell if [ "$$(id -u)" = 0 ]; then :; elif command -v sudo >/dev/null; then echo sudo; fi)

.PHONY: deps pyenv build demo test bench tracks fmt clean

# One debug build for demo, tracks and test: `cargo build -p torpa` resolves other features than
# `cargo test --workspace --all-targets` (dev-dependencies unify features), which compiled
# polars twice on a fresh machine; building every target at once gives the units the tests use.
TORPA_DEBUG := target/debug/torpa

# make tracks REGION=heidelberg: the sample regions read TORPA_MIRROR, else TORPA_SAMPLE_DATA, else ../shared/data;
# others (bavaria, germany) download their sources into out/cache.
REGION ?= heidelberg
SAMPLE_REGIONS := heidelberg lauf

deps:
	@command -v $(CARGO) >/dev/null || { echo "make deps: cargo is missing: install Rust (https://rustup.rs)"; exit 1; }
	@if ! command -v gdal-config >/dev/null; then \
	  echo "make deps: installing libgdal-dev (GDAL reads the elevation rasters)"; \
	  $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libgdal-dev >/dev/null; \
	fi
	@if ! python3 -c 'import ensurepip' >/dev/null 2>&1; then \
	  echo "make deps: installing python3-venv (the test suite reads every table with polars, pyarrow, pandas and DuckDB)"; \
	  $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null; \
	fi
	@if ! command -v xmllint >/dev/null; then \
	  echo "make deps: installing libxml2-utils (xmllint, used to validate track files against data/schema/track.xsd)"; \
	  $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libxml2-utils >/dev/null; \
	fi

build: deps
	$(CARGO) build --workspace --all-targets

demo: build
	$(TORPA_DEBUG) simulate --out out/demo
	$(TORPA_DEBUG) optimize --out out/demo/optimize
	@echo "make demo: wrote out/demo/summary.json, timeseries.parquet, timeseries.csv, profile.svg"
	@echo "make demo: wrote out/demo/optimize/{designs,pareto,best,runs}/ and the front, out/demo/optimize/plots/region=default/ulm-oberstdorf.svg"

# The Python readers of the results (tests/readers/requirements.txt, pinned), in the build
# folder; reinstalled only when the requirements change.
PYENV := target/py
$(PYENV)/.installed: tests/readers/requirements.txt
	python3 -m venv $(PYENV)
	$(PYENV)/bin/pip install -q --disable-pip-version-check -r tests/readers/requirements.txt
	touch $@

pyenv: deps $(PYENV)/.installed

test: deps pyenv
	TORPA_PYTHON=$(CURDIR)/$(PYENV)/bin/python $(CARGO) test --workspace --all-targets

# Sample regions run the debug build (seconds to start); real regions the release build (a
# state's extract is hundreds of MB: the OSM stage runs ~10× faster optimised).
tracks: $(if $(filter $(REGION),$(SAMPLE_REGIONS)),build,deps)
	$(if $(filter $(REGION),$(SAMPLE_REGIONS)),$(TORPA_DEBUG),$(CARGO) run --release -p torpa --) \
	  tracks --region config/regions/$(REGION).toml --out out/tracks/$(REGION) \
	  $(if $(filter $(REGION),$(SAMPLE_REGIONS)),--mirror $${TORPA_MIRROR:-$${TORPA_SAMPLE_DATA:-../shared/data}})

# Every benchmark (BENCHMARKS.md): the driving model, one optimisation, track generation.
# TORPA_BENCH_PBF=FILE measures the OSM stage on a large input (pipeline/benches/osm_large_input.py).
bench: deps
	$(CARGO) bench -p ddm
	$(CARGO) bench -p torpa

fmt:
	$(CARGO) fmt --all

clean:
	$(CARGO) clean
	rm -rf out
