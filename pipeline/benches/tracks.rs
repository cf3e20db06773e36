//! Track generation, measured through the `torpa` binary as a user runs it:
//!
//! - `osm/<file>`: the OSM stage alone (`torpa osm FILE`: two parallel passes over the PBF).
//!   FILE is `TORPA_BENCH_PBF` when set — a large input built with `osm_large_input.py`, to
//!   compare with `osmium tags-filter` (see `osm_vs_osmium.sh` and BENCHMARKS.md) — else the
//!   heidelberg sample extract.
//! - `tracks/heidelberg`: the whole sample region, target < 10 s (issue 4).
//!
//! Reads the sample data at run time (`../shared/data` or `TORPA_SAMPLE_DATA`); skips with a
//! message when it is absent. Under `cargo test` (no `--bench` flag) each runs once, as a
//! smoke test.

use std::path::PathBuf;
use std::process::Command;

use criterion::{Criterion, criterion_group, criterion_main};

fn torpa(args: &[&str]) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let o = Command::new(env!("CARGO_BIN_EXE_torpa"))
        .args(args)
        .env("TORPA_LOG", "warn")
        .current_dir(&root)
        .output()
        .expect("torpa runs");
    assert!(o.status.success(), "torpa {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let data = std::env::var_os("TORPA_SAMPLE_DATA").map(PathBuf::from).unwrap_or_else(|| root.join("../shared/data"));
    if !data.join("osm").is_dir() {
        println!("skipped: sample data {} is absent (set TORPA_SAMPLE_DATA)", data.display());
        return;
    }
    let pbf =
        std::env::var_os("TORPA_BENCH_PBF").map(PathBuf::from).unwrap_or_else(|| data.join("osm/heidelberg.test.pbf"));
    let name = pbf.file_name().unwrap().to_string_lossy().into_owned();
    let mut group = c.benchmark_group("tracks");
    group.sample_size(10);
    group.bench_function(format!("osm/{name}"), |b| b.iter(|| torpa(&["osm", pbf.to_str().unwrap()])));
    let out = std::env::temp_dir().join(format!("torpa-bench-tracks-{}", std::process::id()));
    group.bench_function("tracks/heidelberg", |b| {
        b.iter(|| {
            torpa(&[
                "tracks",
                "--region",
                "config/regions/heidelberg.toml",
                "--mirror",
                data.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group!(benches, bench);
criterion_main!(benches);
