#!/usr/bin/env bash
# The nightly DAG on Slurm: the region's tracks once, the lines' optimisation as an array job
# of SHARDS shards, the network's per-line columns as another, the network's master problem,
# then the summary — five jobs chained with --dependency=afterok, so that a
# step starts only when the one before it succeeded. torpa's exit 3 (some tracks or lines
# failed for reasons of their data, recorded in errors/ and report.md) lets the chain go on;
# any other failure stops it. Run it nightly from scrontab, e.g.
#   0 1 * * *  REGION=germany /opt/torpa/deploy/nightly-slurm.sh
# Settings (environment): REGION, SHARDS, DATA (shared storage), REGIONS (region configs),
# TORPA (the binary, or e.g. "apptainer exec torpa.sif torpa").
set -euo pipefail
REGION=${REGION:-germany}
SHARDS=${SHARDS:-16}
DATA=${DATA:-/data}
REGIONS=${REGIONS:-/etc/torpa/regions}
TORPA=${TORPA:-torpa}

# A command whose exit 3 counts as done for the chain.
go_on_at_3() { printf '%s; rc=$?; [ $rc = 3 ] && exit 0; exit $rc' "$*"; }

tracks=$(sbatch --parsable --job-name=torpa-tracks --cpus-per-task=2 --mem=16G --time=04:00:00 \
  --wrap "$(go_on_at_3 "$TORPA" tracks --region "$REGIONS/$REGION.toml" --cache "$DATA/cache" --out "$DATA/tracks/$REGION")")
optimise=$(sbatch --parsable --job-name=torpa-optimise --dependency="afterok:$tracks" \
  --array="0-$((SHARDS - 1))" --cpus-per-task=2 --mem=4G --time=02:00:00 --export=ALL,RAYON_NUM_THREADS=2 \
  --wrap "$(go_on_at_3 "$TORPA" --log-format json batch --tracks "$DATA/tracks/$REGION" --out "$DATA/results" --shards "$SHARDS")")
columns=$(sbatch --parsable --job-name=torpa-network-columns --dependency="afterok:$optimise" \
  --array="0-$((SHARDS - 1))" --cpus-per-task=2 --mem=4G --time=02:00:00 --export=ALL,RAYON_NUM_THREADS=2 \
  --wrap "$(go_on_at_3 "$TORPA" --log-format json network --tracks "$DATA/tracks/$REGION" --out "$DATA/results" --shards "$SHARDS")")
network=$(sbatch --parsable --job-name=torpa-network --dependency="afterok:$columns" --cpus-per-task=2 --mem=8G \
  --time=01:00:00 \
  --wrap "$(go_on_at_3 "$TORPA" --log-format json network --tracks "$DATA/tracks/$REGION" --out "$DATA/results")")
summary=$(sbatch --parsable --job-name=torpa-summarize --dependency="afterok:$network" --cpus-per-task=1 --mem=4G \
  --time=00:30:00 \
  --wrap "$(go_on_at_3 "$TORPA" summarize --tracks "$DATA/tracks/$REGION" --results "$DATA/results" --out "$DATA/summary/$REGION")")
echo "submitted: tracks $tracks, optimise $optimise (array of $SHARDS), network columns $columns (array of $SHARDS), network $network, summary $summary"
