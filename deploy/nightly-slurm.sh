#!/usr/bin/env bash
# The nightly DAG on Slurm: the region's tracks once, the lines' optimisation as an array job
# of SHARDS shards, the network's per-line columns as another, the network's master problem,
# then the summary — five jobs chained with --dependency=afterok, so that a step starts only
# when the one before it succeeded. torpa's exit 3 (some tracks or lines failed for reasons of
# their data, recorded in errors/ and report.md) lets the chain go on, and is remembered: with
# WAIT=1 this script waits for the chain and exits 3. Any other failure stops the chain (its
# dependants are cancelled: the cluster should set SchedulerParameters=kill_invalid_depend).
# A step whose torpa is killed by a signal (kill -9 of the step, a node's OOM killer) is run
# again within its job, up to twice: torpa resumes where it stopped (finished tracks are
# skipped by their fingerprint, a dead run's locks taken over), so the tables are the same.
# Run it nightly from scrontab, e.g.
#   0 1 * * *  REGION=germany /opt/torpa/deploy/nightly-slurm.sh
# Settings (environment): REGION, SHARDS, DATA (shared storage), REGIONS (region configs),
# TORPA (the binary, or e.g. "apptainer exec torpa.sif torpa"), MIRROR (an offline mirror of
# the sources, for the sample regions), FLAGS (for batch and network, e.g. "--population 40"),
# WAIT=1 (wait for the chain; exit 0, 3, or 1 naming the step that failed).
set -euo pipefail
REGION=${REGION:-germany}
SHARDS=${SHARDS:-16}
DATA=${DATA:-/data}
REGIONS=${REGIONS:-/etc/torpa/regions}
TORPA=${TORPA:-torpa}
MIRROR=${MIRROR:-}
FLAGS=${FLAGS:-}
WAIT=${WAIT:-0}

run=$(date -u +%Y%m%dT%H%M%S)-$$
marks="$DATA/.nightly/$run"
mkdir -p "$marks" "$DATA/logs"

# A step's command: rerun after a signal death, exit 3 counted as done and marked.
step() {
  printf '%s' "for attempt in 1 2 3; do $*; rc=\$?; "
  printf '%s' "if [ \$rc -gt 128 ] && [ \$rc -lt 160 ] && [ \$attempt -lt 3 ]; then echo \"torpa died of signal \$((rc - 128)): running it again (attempt \$((attempt + 1)))\" >&2; continue; fi; break; done; "
  printf '%s' "if [ \$rc = 3 ]; then touch '$marks/partial.'\$SLURM_JOB_ID; exit 0; fi; exit \$rc"
}
mirror=${MIRROR:+--mirror "$MIRROR"}
out() { echo "--output=$DATA/logs/$1-%A_%a.out"; }

tracks=$(sbatch --parsable --job-name=torpa-tracks "$(out tracks)" --cpus-per-task=2 --mem=16G --time=04:00:00 \
  --wrap "$(step "$TORPA" tracks --region "$REGIONS/$REGION.toml" --cache "$DATA/cache" --out "$DATA/tracks/$REGION" $mirror)")
optimise=$(sbatch --parsable --job-name=torpa-optimise "$(out optimise)" --dependency="afterok:$tracks" \
  --array="0-$((SHARDS - 1))" --cpus-per-task=2 --mem=4G --time=02:00:00 --export=ALL,RAYON_NUM_THREADS=2 \
  --wrap "$(step "$TORPA" --log-format json batch --tracks "$DATA/tracks/$REGION" --out "$DATA/results" --shards "$SHARDS" $FLAGS)")
columns=$(sbatch --parsable --job-name=torpa-network-columns "$(out network-columns)" --dependency="afterok:$optimise" \
  --array="0-$((SHARDS - 1))" --cpus-per-task=2 --mem=4G --time=02:00:00 --export=ALL,RAYON_NUM_THREADS=2 \
  --wrap "$(step "$TORPA" --log-format json network --tracks "$DATA/tracks/$REGION" --out "$DATA/results" --shards "$SHARDS" $FLAGS)")
network=$(sbatch --parsable --job-name=torpa-network "$(out network)" --dependency="afterok:$columns" --cpus-per-task=2 \
  --mem=8G --time=01:00:00 \
  --wrap "$(step "$TORPA" --log-format json network --tracks "$DATA/tracks/$REGION" --out "$DATA/results" $FLAGS)")
summary=$(sbatch --parsable --job-name=torpa-summarize "$(out summarize)" --dependency="afterok:$network" --cpus-per-task=1 \
  --mem=4G --time=00:30:00 \
  --wrap "$(step "$TORPA" summarize --tracks "$DATA/tracks/$REGION" --results "$DATA/results" --out "$DATA/summary/$REGION")")
echo "submitted: tracks $tracks, optimise $optimise (array of $SHARDS), network columns $columns (array of $SHARDS), network $network, summary $summary"
[ "$WAIT" = 1 ] || exit 0

# Wait until no job of the chain is queued or running, then read how each ended.
jobs="$tracks,$optimise,$columns,$network,$summary"
# A job whose dependency failed can never run: the chain has ended (a cluster without
# kill_invalid_depend would keep it pending), so its dependants are cancelled here.
while [ -n "$(squeue -h -j "$jobs" -o %i 2>/dev/null)" ]; do
  if squeue -h -j "$jobs" -o %r 2>/dev/null | grep -q DependencyNeverSatisfied; then
    scancel $tracks $optimise $columns $network $summary 2>/dev/null || true
  fi
  sleep 2
done
for j in $tracks $optimise $columns $network $summary; do
  states=$(scontrol -o show job "$j" | grep -o 'JobState=[A-Z_]*' | sort -u | cut -d= -f2 | tr '\n' ' ')
  name=$(scontrol -o show job "$j" | grep -o 'JobName=[^ ]*' | head -1 | cut -d= -f2)
  if [ "$states" != "COMPLETED " ]; then
    echo "nightly-slurm: $name (job $j) ended $states— see $DATA/logs/" >&2
    exit 1
  fi
done
if compgen -G "$marks/partial.*" >/dev/null; then
  echo "nightly-slurm: done; some steps recorded data failures (exit 3): $(ls "$marks" | tr '\n' ' ')"
  exit 3
fi
echo "nightly-slurm: done: $DATA/summary/$REGION/summary.md"
