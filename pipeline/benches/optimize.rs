//! One track optimised whole: Ulm Hbf – Oberstdorf, population 100 × 100 generations, every
//! design converged in the inner loop (≈ 10,000 designs). Target ≤ 30 s on this machine.
//! Under `cargo test` (no `--bench` flag) it runs a tiny problem once, as a smoke test.
//! `TORPA_BENCH_BIN=PATH` with `TORPA_BENCH_ROOT=DIR` (its checkout, whose config it reads)
//! measures another build of `torpa` (an earlier commit's) through the same harness, for
//! before/after comparisons in one session.

use std::process::Command;

use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let full = std::env::args().any(|a| a == "--bench");
    let (population, generations) = if full { ("100", "100") } else { ("8", "2") };
    let root = std::env::var_os("TORPA_BENCH_ROOT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."));
    let out = std::env::temp_dir().join(format!("torpa-bench-{}", std::process::id()));
    let mut group = c.benchmark_group("optimize");
    group.sample_size(10);
    group.bench_function(format!("ulm_oberstdorf/{population}x{generations}"), |b| {
        b.iter(|| {
            let _ = std::fs::remove_dir_all(&out);
            let bin = std::env::var_os("TORPA_BENCH_BIN").unwrap_or_else(|| env!("CARGO_BIN_EXE_torpa").into());
            let o = Command::new(bin)
                .args([
                    "optimize",
                    "--out",
                    out.to_str().unwrap(),
                    "--population",
                    population,
                    "--generations",
                    generations,
                ])
                .env("TORPA_LOG", "warn")
                .current_dir(&root)
                .output()
                .expect("torpa runs");
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(out);
}

criterion_group!(benches, bench);
criterion_main!(benches);
