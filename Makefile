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

.PHONY: deps deps-engines pyenv build demo test fuzz bench tracks nightly fmt clean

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

# What the test suite runs for real beside the build: a single-node Slurm cluster (munge,
# slurmctld, slurmd, slurm-client) and the container image (podman with runc, mmdebstrap for
# its Debian base, since no registry image can be pulled).
ENGINE_PACKAGES := munge slurmctld slurmd slurm-client podman runc mmdebstrap
deps-engines: deps
	@missing=""; for c in munged slurmctld slurmd sbatch podman runc mmdebstrap; do command -v $$c >/dev/null || missing="$$missing $$c"; done; \
	if [ -n "$$missing" ]; then \
	  echo "make deps-engines: installing $(ENGINE_PACKAGES) (the tests run the nightly on a real Slurm cluster and build the image;$$missing missing)"; \
	  $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(ENGINE_PACKAGES) >/dev/null; \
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

test: deps deps-engines pyenv
	TORPA_PYTHON=$(CURDIR)/$(PYENV)/bin/python $(CARGO) test --workspace --all-targets

# The fuzz suites (issue 14) with fresh seeds until SECS have passed: make fuzz SECS=3600.
# Each round runs FUZZ_CASES cases of every target; a failure prints the seed to replay it
# (TORPA_FUZZ_SEED=… TORPA_FUZZ_CASES=… cargo test fuzz).
SECS ?= 600
FUZZ_CASES ?= 5000
fuzz: deps
	@end=$$(( $$(date +%s) + $(SECS) )); seed=$$(date +%s); rounds=0; \
	while [ $$(date +%s) -lt $$end ]; do \
	  for suite in "-p ddm --test model" "-p torpa --lib"; do \
	    TORPA_FUZZ_SEED=$$seed TORPA_FUZZ_CASES=$(FUZZ_CASES) $(CARGO) test -q $$suite fuzz >$(CURDIR)/target/fuzz.log 2>&1 \
	      || { cat $(CURDIR)/target/fuzz.log; echo "fuzz: failed, replay with TORPA_FUZZ_SEED=$$seed TORPA_FUZZ_CASES=$(FUZZ_CASES) cargo test $$suite fuzz"; exit 1; }; \
	  done; \
	  rounds=$$((rounds + 1)); seed=$$((seed + 1)); \
	done; \
	echo "fuzz: $$rounds rounds of $(FUZZ_CASES) cases a target, seeds from $$((seed - rounds)), nothing found"

# Sample regions run the debug build (seconds to start); real regions the release build (a
# state's extract is hundreds of MB: the OSM stage runs ~10× faster optimised).
tracks: $(if $(filter $(REGION),$(SAMPLE_REGIONS)),build,deps)
	$(if $(filter $(REGION),$(SAMPLE_REGIONS)),$(TORPA_DEBUG),$(CARGO) build --release -p torpa --bins && target/release/torpa) \
	  tracks --region config/regions/$(REGION).toml --out out/tracks/$(REGION) \
	  $(if $(filter $(REGION),$(SAMPLE_REGIONS)),--mirror $${TORPA_MIRROR:-$${TORPA_SAMPLE_DATA:-../shared/data}})

# The nightly DAG on one machine, the same steps as deploy/ (Argo, Slurm): the region's
# tracks once (exit 3 — some lines failed for data reasons — goes on), the optimisation as
# SHARDS local worker processes (rayon's threads shared out), the network's columns as SHARDS
# more, the network's master problem, then the summary. Its recipe exits 3 when a
# step recorded data failures, 1 when one failed outright (make itself then exits 2 and prints
# the recipe's "Error 3"; deploy/nightly-slurm.sh with WAIT=1 exits 3 itself).
#   make nightly REGION=heidelberg SHARDS=3 [NIGHTLY_OUT=dir] [OPTIMIZE_FLAGS="--population 40"]
#   [TORPA_BIN=path: a torpa already built] [ENGINE=slurm: the same steps as jobs on the Slurm
#   cluster SLURM_CONF names (deploy/nightly-slurm.sh, waited for); deploy/slurm-local.sh
#   starts a single-node one]
SHARDS ?= 2
NIGHTLY_OUT ?= out/nightly/$(REGION)
OPTIMIZE_FLAGS ?=
TORPA_BIN ?=
ENGINE ?= local
nightly: $(if $(TORPA_BIN),,$(if $(filter $(REGION),$(SAMPLE_REGIONS)),build,deps))
	@set -u; \
	$(if $(or $(TORPA_BIN),$(filter $(REGION),$(SAMPLE_REGIONS))),,$(CARGO) build -q --release -p torpa --bins || exit 1;) \
	torpa="$(or $(TORPA_BIN),$(if $(filter $(REGION),$(SAMPLE_REGIONS)),$(TORPA_DEBUG),target/release/torpa))"; \
	$(if $(filter slurm,$(ENGINE)),REGION=$(REGION) SHARDS=$(SHARDS) DATA="$$(mkdir -p $(NIGHTLY_OUT) && realpath $(NIGHTLY_OUT))" \
	  REGIONS=$(CURDIR)/config/regions TORPA="$$(realpath $$torpa)" FLAGS="$(OPTIMIZE_FLAGS)" WAIT=1 \
	  $(if $(filter $(REGION),$(SAMPLE_REGIONS)),MIRROR="$$(realpath $${TORPA_MIRROR:-$${TORPA_SAMPLE_DATA:-../shared/data}})") \
	  bash deploy/nightly-slurm.sh; exit $$?;) \
	tracks="$(NIGHTLY_OUT)/tracks/$(REGION)"; results="$(NIGHTLY_OUT)/results"; worst=0; \
	note() { rc=$$1; if [ $$rc = 3 ]; then worst=3; elif [ $$rc != 0 ]; then echo "make nightly: $$2 failed (exit $$rc)"; exit $$rc; fi; }; \
	$$torpa tracks --region config/regions/$(REGION).toml --cache $(NIGHTLY_OUT)/cache --out $$tracks \
	  $(if $(filter $(REGION),$(SAMPLE_REGIONS)),--mirror $${TORPA_MIRROR:-$${TORPA_SAMPLE_DATA:-../shared/data}}); note $$? tracks; \
	threads=$$(( $$(nproc) / $(SHARDS) )); [ $$threads -ge 1 ] || threads=1; pids=""; \
	for i in $$(seq 0 $$(( $(SHARDS) - 1 ))); do \
	  RAYON_NUM_THREADS=$$threads $$torpa batch --tracks $$tracks --out $$results --shard $$i/$(SHARDS) $(OPTIMIZE_FLAGS) & pids="$$pids $$!"; \
	done; \
	for p in $$pids; do wait $$p; note $$? "a shard"; done; \
	pids=""; for i in $$(seq 0 $$(( $(SHARDS) - 1 ))); do \
	  RAYON_NUM_THREADS=$$threads $$torpa network --tracks $$tracks --out $$results --shard $$i/$(SHARDS) $(OPTIMIZE_FLAGS) & pids="$$pids $$!"; \
	done; \
	for p in $$pids; do wait $$p; note $$? "a network shard"; done; \
	$$torpa network --tracks $$tracks --out $$results $(OPTIMIZE_FLAGS); note $$? network; \
	$$torpa summarize --tracks $$tracks --results $$results --out $(NIGHTLY_OUT)/summary; note $$? summarize; \
	echo "make nightly: $(NIGHTLY_OUT)/summary/summary.md"; exit $$worst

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
