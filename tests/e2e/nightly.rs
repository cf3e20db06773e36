//! `make nightly`: the nightly DAG's steps on one machine (tracks → shards as local worker
//! processes → network columns as shards → network → summary) give the same results as one
//! unsharded batch and one unsharded network.

use std::path::Path;
use std::process::Command;

use crate::{out_dir, root, torpa};

/// Every table file below `dir` (runs/ left out: it holds the wall time) with its bytes.
pub(crate) fn tables(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for table in ["designs", "pareto", "best", "network"] {
        let mut stack = vec![dir.join(table)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
                }
            }
        }
    }
    out.sort();
    out
}

#[test]
fn make_nightly_with_three_shards_equals_one_unsharded_batch_and_network() {
    let Some(data) = crate::tracks::sample_data() else { return };
    let dir = out_dir("nightly");
    let flags = "--population 16 --generations 2";
    let o = Command::new("make")
        .args(["-s", "nightly", "REGION=lauf", "SHARDS=3"])
        .arg(format!("NIGHTLY_OUT={}", dir.join("night").display()))
        .arg(format!("OPTIMIZE_FLAGS={flags}"))
        .arg(format!("TORPA_BIN={}", env!("CARGO_BIN_EXE_torpa")))
        .env("TORPA_SAMPLE_DATA", &data)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let night = dir.join("night");
    assert!(night.join("summary/summary.parquet").exists());
    // The same tracks, one batch.
    let tracks = night.join("tracks/lauf");
    let single = dir.join("single");
    let mut args = vec!["batch", "--tracks", tracks.to_str().unwrap(), "--out", single.to_str().unwrap()];
    args.extend(flags.split(' '));
    let o = torpa(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut args = vec!["network", "--tracks", tracks.to_str().unwrap(), "--out", single.to_str().unwrap()];
    args.extend(flags.split(' '));
    let o = torpa(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(night.join("results/network/summary.md").exists());
    let (a, b) = (tables(&night.join("results")), tables(&single));
    assert!(a.len() >= 3 * 4, "{} files", a.len());
    assert_eq!(a.iter().map(|(p, _)| p).collect::<Vec<_>>(), b.iter().map(|(p, _)| p).collect::<Vec<_>>());
    for ((p, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{p} differs between the sharded nightly and one batch");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
