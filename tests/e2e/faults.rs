//! Faults while writing (issue 14): a batch killed at each of its write points, or meeting a
//! full disk there, and then run again, ends with exactly the tables of an uninterrupted run
//! and no stray file. The faults are injected at the one place every table goes through
//! (`ddm::atomic`, `TORPA_FAULT`), so that each point is hit deterministically, not at random.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::optimize::{SMALL, small_tracks};
use crate::{out_dir, root};

/// Every file under `dir`, by relative path, with its bytes; and every folder that is empty.
fn contents(dir: &Path) -> (BTreeMap<PathBuf, Vec<u8>>, Vec<PathBuf>) {
    let (mut files, mut empty) = (BTreeMap::new(), Vec::new());
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries: Vec<PathBuf> = std::fs::read_dir(&d).unwrap().flatten().map(|e| e.path()).collect();
        // The hidden working folders may stay, empty: they are where writers meet.
        let working = d.file_name().is_some_and(|n| n == ".torpa-tmp" || n == ".torpa-locks");
        if entries.is_empty() && d != dir && !working {
            empty.push(d.strip_prefix(dir).unwrap().to_path_buf());
        }
        for p in entries {
            if p.is_dir() {
                stack.push(p);
            } else {
                files.insert(p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    (files, empty)
}

fn batch(tracks: &Path, out: &Path, fault: Option<&str>) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_torpa"));
    c.args(["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"]).args(SMALL);
    match fault {
        Some(f) => c.env("TORPA_FAULT", f),
        None => c.env_remove("TORPA_FAULT"),
    };
    c.current_dir(root()).output().expect("torpa runs")
}

/// The files a track's run writes: three tables, the plot, the runs row.
const PER_TRACK: usize = 5;

#[test]
fn a_batch_killed_or_out_of_disk_at_any_write_point_ends_as_if_never_interrupted() {
    let dir = out_dir("faults");
    let tracks = dir.join("region");
    std::fs::create_dir_all(&tracks).unwrap();
    let all = small_tracks(&tracks);
    // Two tracks: one failing never stops the other.
    std::fs::remove_file(&all[1]).unwrap();
    let reference = dir.join("reference");
    let o = batch(&tracks, &reference, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (want, empty) = contents(&reference);
    assert!(empty.is_empty(), "{empty:?}");
    assert_eq!(want.len(), 2 * PER_TRACK, "{:?}", want.keys().collect::<Vec<_>>());

    // Each file is one temporary written and one rename: 2 points a file.
    let o = batch(&tracks, &dir.join("count"), Some("count"));
    let points = String::from_utf8_lossy(&o.stderr).lines().filter(|l| l.starts_with("torpa-fault-point")).count();
    assert_eq!(points, 2 * 2 * PER_TRACK);

    for k in 1..=points {
        for kind in ["abort", "enospc"] {
            let out = dir.join(format!("{kind}-{k}"));
            let o = batch(&tracks, &out, Some(&format!("{kind}:{k}")));
            let stderr = String::from_utf8_lossy(&o.stderr);
            if kind == "abort" {
                assert_eq!(o.status.code(), None, "point {k}: killed (by SIGABRT), not exited: {stderr}");
                // No folder before its file (issue 20, item 6): an empty partition folder makes
                // a hive-partitioned read of the table fail until the rerun.
                // (Among the temporaries, where no reader looks, a kill may leave a folder a
                // file was being moved in with; the rerun removes it, checked below.)
                let (_, empty) = contents(&out);
                let empty: Vec<_> = empty.into_iter().filter(|p| !p.starts_with(".torpa-tmp")).collect();
                assert!(empty.is_empty(), "point {k}: a kill left empty folders {empty:?}");
            } else {
                // One track failed for want of space, the other is done: a failed write (exit
                // 1, retry once fixed), not a failure of the data (3).
                assert_eq!(o.status.code(), Some(1), "point {k}: {stderr}");
                assert!(stderr.contains("1 of 2 tracks could not be read or written"), "point {k}: {stderr}");
                assert!(stderr.contains("No space left on device"), "point {k}: {stderr}");
                let (files, empty) = contents(&out);
                assert!(empty.is_empty(), "point {k}: empty folders left {empty:?}");
                assert!(!files.keys().any(|p| p.starts_with(".torpa-tmp")), "point {k}: a temporary file left");
                // The track that failed has no runs row, so that a rerun redoes it.
                let runs = files.keys().filter(|p| p.starts_with("runs")).count();
                assert_eq!(runs, 1, "point {k}: {:?}", files.keys().collect::<Vec<_>>());
            }
            let o = batch(&tracks, &out, None);
            assert!(o.status.success(), "{kind} at point {k}, rerun: {}", String::from_utf8_lossy(&o.stderr));
            let (got, empty) = contents(&out);
            assert!(empty.is_empty(), "{kind} at point {k}: empty folders left {empty:?}");
            let keys = |m: &BTreeMap<PathBuf, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(&got), keys(&want), "{kind} at point {k}: other files than an uninterrupted run's");
            for (p, bytes) in &want {
                assert!(&got[p] == bytes, "{kind} at point {k}: {} differs from an uninterrupted run's", p.display());
            }
            std::fs::remove_dir_all(&out).unwrap();
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// `torpa simulate` writes four files; a full disk at any of its 8 write points leaves no
/// folder where there was none, and an earlier run's folder exactly as it was.
#[test]
fn a_simulation_out_of_disk_leaves_nothing_or_what_was_there() {
    let dir = out_dir("faults-simulate");
    let simulate = |out: &Path, fault: Option<&str>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_torpa"));
        c.args(["simulate", "--out", out.to_str().unwrap(), "-q"]);
        match fault {
            Some(f) => c.env("TORPA_FAULT", f),
            None => c.env_remove("TORPA_FAULT"),
        };
        c.current_dir(root()).output().expect("torpa runs")
    };
    let earlier = dir.join("earlier");
    assert!(simulate(&earlier, None).status.success());
    let (before, _) = contents(&earlier);
    assert_eq!(before.len(), 4, "{:?}", before.keys().collect::<Vec<_>>());
    for k in 1..=8 {
        let fresh = dir.join(format!("fresh-{k}"));
        let o = simulate(&fresh, Some(&format!("enospc:{k}")));
        assert_eq!(o.status.code(), Some(1), "point {k}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains("No space left on device"));
        // Points 1-4 are the temporaries, 5-8 the renames: a rename that fails after others
        // succeeded is the one case that leaves files (the earlier ones of the set).
        if k <= 5 {
            assert!(!fresh.exists(), "point {k}: {} was made", fresh.display());
            let o = simulate(&earlier, Some(&format!("enospc:{k}")));
            assert_eq!(o.status.code(), Some(1));
            let (after, _) = contents(&earlier);
            assert!(after == before, "point {k}: the earlier outputs changed");
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// `torpa tracks` killed at any of its write points leaves hidden temporaries beside its
/// files; the next run into the folder removes them (issue 20, item 6: no rerun did).
#[test]
fn a_killed_tracks_run_leaves_no_temporary_a_rerun_keeps() {
    let Some(data) = crate::tracks::sample_data() else { return };
    let dir = out_dir("tracks-kill");
    let run =
        |out: &Path, fault: Option<&str>| {
            let mut c = Command::new(env!("CARGO_BIN_EXE_torpa"));
            c.args(["tracks", "-q", "--region", "config/regions/lauf.toml", "--mirror", data.to_str().unwrap()])
                .args(["--cache", dir.join("cache").to_str().unwrap(), "--out", out.to_str().unwrap()]);
            match fault {
                Some(f) => c.env("TORPA_FAULT", f),
                None => c.env_remove("TORPA_FAULT"),
            };
            c.current_dir(root()).output().expect("torpa runs")
        };
    let o = run(&dir.join("count"), Some("count"));
    let points = String::from_utf8_lossy(&o.stderr).lines().filter(|l| l.starts_with("torpa-fault-point")).count();
    assert!(points >= 4, "{points} write points");
    let temporaries =
        |out: &Path| contents(out).0.into_keys().filter(|p| p.to_string_lossy().ends_with(".tmp")).collect::<Vec<_>>();
    // Killed once a temporary is written (odd points), and at a rename (even points).
    for k in [1, 2, points - 1] {
        let out = dir.join(format!("abort-{k}"));
        let o = run(&out, Some(&format!("abort:{k}")));
        assert_eq!(o.status.code(), None, "point {k}: killed");
        if k % 2 == 1 {
            assert!(!temporaries(&out).is_empty(), "point {k}: the kill leaves a temporary");
        }
        let o = run(&out, None);
        assert!(o.status.success() || o.status.code() == Some(3), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(temporaries(&out), Vec::<PathBuf>::new(), "point {k}: temporaries left after the rerun");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
