#!/usr/bin/env bash
# OSM stage of torpa against `osmium tags-filter` on the same file: wall time and peak memory,
# three runs each (GNU time). The filter keeps what torpa's OSM stage reads: rail ways with
# their nodes, stations / halts / stop positions, train routes.
#
#   python3 pipeline/benches/osm_large_input.py /tmp/large-unsorted.osm.pbf 60
#   osmium sort /tmp/large-unsorted.osm.pbf -o /tmp/large.osm.pbf
#   bash pipeline/benches/osm_vs_osmium.sh /tmp/large.osm.pbf
set -euo pipefail
pbf=${1:?usage: osm_vs_osmium.sh FILE.osm.pbf}
torpa=${TORPA:-target/release/torpa}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "file: $pbf ($(du -h "$pbf" | cut -f1))"
for i in 1 2 3; do
  /usr/bin/time -f "torpa osm: %e s wall, %U s user, %M KB peak" "$torpa" osm "$pbf" > "$out/torpa.json"
done
grep -E '"(rail_ways|stops|train_routes|rail_nodes)"' "$out/torpa.json"
for i in 1 2 3; do
  /usr/bin/time -f "osmium tags-filter: %e s wall, %U s user, %M KB peak" \
    osmium tags-filter "$pbf" w/railway=rail n/railway=station,halt,stop n/public_transport=stop_position \
    r/route=train -o "$out/filtered.osm.pbf" --overwrite
done
osmium fileinfo -e "$out/filtered.osm.pbf" | grep -E 'Number of (nodes|ways|relations)'
