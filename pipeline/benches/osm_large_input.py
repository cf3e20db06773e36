#!/usr/bin/env python3
"""A large OSM input for the OSM-stage benchmark (issue 4, item 10): the sample extracts
replicated N times, each copy shifted in position, into one PBF with dense ids (as a real
extract has: every copy's ids are renumbered into its own contiguous range, so id-indexed
tools such as osmium are not penalised by sparse ids).

    python3 pipeline/benches/osm_large_input.py OUT.osm.pbf COPIES [SAMPLE_DIR]
    osmium sort OUT.osm.pbf -o SORTED.osm.pbf        # nodes, ways, relations in id order

Needs pyosmium (`pip install osmium`). The output is derived from OpenStreetMap data
(ODbL 1.0): keep it out of the repository.
"""
import os
import sys

import osmium

SOURCES = [
    "osm/heidelberg.test.pbf",
    "osm/lauf-200115.osm.pbf",
    "osm/liechtenstein-latest.osm.pbf",
    "osm/munchen.osm.pbf",
    "osm/cologne-railway.osm.pbf",
    "osm/vde8.2-rail.osm.pbf",
    "osm/herrenberg-minimal.osm.pbf",
]


class Ids:
    """Dense ids per object type: the n-th distinct id seen becomes base + n."""

    def __init__(self):
        self.maps = {"n": {}, "w": {}, "r": {}}

    def get(self, kind, old):
        m = self.maps[kind]
        new = m.get(old)
        if new is None:
            new = m[old] = len(m) + 1
        return new


class Shifted(osmium.SimpleHandler):
    def __init__(self, writer, ids, bases, dlon, dlat):
        super().__init__()
        self.w, self.ids, self.bases, self.dlon, self.dlat = writer, ids, bases, dlon, dlat

    def id(self, kind, old):
        return self.bases[kind] + self.ids.get(kind, old)

    def node(self, n):
        loc = n.location
        moved = osmium.osm.Location(loc.lon + self.dlon, loc.lat + self.dlat) if loc.valid() else loc
        self.w.add_node(n.replace(id=self.id("n", n.id), location=moved))

    def way(self, w):
        self.w.add_way(w.replace(id=self.id("w", w.id), nodes=[self.id("n", r.ref) for r in w.nodes]))

    def relation(self, r):
        members = [(m.type, self.id(m.type, m.ref), m.role) for m in r.members]
        self.w.add_relation(r.replace(id=self.id("r", r.id), members=members))


def main():
    out, copies = sys.argv[1], int(sys.argv[2])
    base = sys.argv[3] if len(sys.argv) > 3 else os.environ.get("TORPA_SAMPLE_DATA", "../shared/data")
    if os.path.exists(out):
        os.remove(out)
    # The renumbering of each source, learnt on its first copy; ranges per copy and source.
    ids = [Ids() for _ in SOURCES]
    span = {"n": 0, "w": 0, "r": 0}
    offsets = []
    writer = osmium.SimpleWriter(out)
    for k in range(copies):
        # Copies on a 0.7° grid so that they do not overlap.
        dlon, dlat = 0.7 * (k % 8) - 2.8, 0.7 * (k // 8) - 2.1
        for i, name in enumerate(SOURCES):
            if k == 0:
                offsets.append(dict(span))
            bases = {t: k * span_total[t] + offsets[i][t] for t in "nwr"} if k > 0 else offsets[i]
            Shifted(writer, ids[i], bases, dlon, dlat).apply_file(os.path.join(base, name))
            if k == 0:
                for t in "nwr":
                    span[t] += len(ids[i].maps[t]) + 1
        if k == 0:
            span_total = dict(span)
    writer.close()
    print(f"{out}: {copies} copies of {len(SOURCES)} extracts, {os.path.getsize(out) / 1e6:.0f} MB")


if __name__ == "__main__":
    main()
