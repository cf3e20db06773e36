//! `torpa optimize` and `torpa batch`: Parquet read back, determinism, shards, resume, errors.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{out_dir, root, torpa};

/// Small tracks cut from the validation track: a handful of sections each.
fn small_tracks(dir: &Path) -> Vec<PathBuf> {
    let full = ddm::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
    let mut out = Vec::new();
    for (id, range) in [("ulm-senden", 0..2), ("senden-illertissen", 2..4), ("immenstadt-oberstdorf", 11..14)] {
        let mut t = full.clone();
        t.id = id.into();
        t.sections = full.sections[range].to_vec();
        t.sections[0].stationary_time_s = 0.0;
        let path = dir.join(format!("{id}.xml"));
        ddm::track::write_track(&t, &path).unwrap();
        out.push(path);
    }
    out
}

fn read(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .finish()
        .unwrap()
}

fn part(out: &Path, table: &str, region: &str, track: &str) -> PathBuf {
    out.join(table).join(format!("region={region}")).join(format!("track={track}")).join("part-0.parquet")
}

const SMALL: [&str; 4] = ["--population", "12", "--generations", "3"];

#[test]
fn optimize_writes_designs_and_a_non_dominated_feasible_front() {
    let dir = out_dir("opt");
    std::fs::create_dir_all(&dir).unwrap();
    let track = &small_tracks(&dir)[2];
    let out = dir.join("out");
    let mut args =
        vec!["optimize", "--track", track.to_str().unwrap(), "--out", out.to_str().unwrap(), "--region", "allgaeu"];
    args.extend(SMALL);
    let o = torpa(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let designs = read(&part(&out, "designs", "allgaeu", "immenstadt-oberstdorf"));
    // Ten architectures, each run on its own: 12 shared out is less than 8 each, so 8 each,
    // over the initial population and 3 generations.
    let evaluations = 10 * 8 * 4;
    assert_eq!(designs.height(), evaluations, "every evaluated design is a row");
    for col in [
        "architecture",
        "diesel_kw",
        "battery_kwh",
        "objective_lcc_eur_per_km",
        "feasible",
        "violation",
        "g_run",
        "iterations",
        "diesel_l",
        "failure",
        "zero_emission",
        "needs_wire",
        "plug_in",
        "energy_carrier",
        "storage_start_kwh",
        "storage_end_kwh",
        "storage_refill_kwh",
        "g_charge_balance",
    ] {
        assert!(designs.column(col).is_ok(), "designs lacks {col}");
    }
    for internal in ["architecture_index", "failure_code", "start_battery"] {
        assert!(designs.column(internal).is_err(), "designs has the internal {internal}");
    }
    assert_eq!(designs.column("feasible").unwrap().dtype(), &DataType::Boolean);
    assert_eq!(designs.column("converged").unwrap().dtype(), &DataType::Boolean);
    assert_eq!(designs.column("iterations").unwrap().dtype(), &DataType::UInt32);
    assert!(matches!(designs.column("failure").unwrap().dtype(), DataType::Enum(..)));
    // Not computed is null, never a penalty or 0.0: a design whose run failed has no
    // objectives and no metrics; every other has all of them.
    let failure = designs.column("failure").unwrap().cast(&DataType::String).unwrap();
    let failure = failure.str().unwrap();
    let run_failed = ["energy_exhausted", "stalled", "cannot_brake", "no_arrival", "configuration", "not_finite"];
    let mut failed = 0;
    for col in ["objective_lcc_eur_per_km", "lcc_eur_per_km", "co2_wtw_kg_per_km", "mass_t", "diesel_l"] {
        let v = designs.column(col).unwrap().f64().unwrap().clone();
        failed = 0;
        for i in 0..designs.height() {
            let f = failure.get(i).unwrap();
            if run_failed.contains(&f) {
                failed += 1;
                assert_eq!(v.get(i), None, "{col} of a {f} design");
            } else {
                assert!(v.get(i).is_some_and(f64::is_finite), "{col} missing for a {f} design");
            }
        }
    }
    assert!(failed > 0, "this track has designs that cannot run (the EMU)");
    // One best design per architecture: each architecture's lowest-LCC feasible design.
    let best = read(&part(&out, "best", "allgaeu", "immenstadt-oberstdorf"));
    assert_eq!(best.height(), 10);
    let arch = designs.column("architecture").unwrap().str().unwrap();
    let lcc = designs.column("lcc_eur_per_km").unwrap().f64().unwrap();
    let feasible = designs.column("feasible").unwrap().bool().unwrap();
    for i in 0..best.height() {
        let a = best.column("architecture").unwrap().str().unwrap().get(i).unwrap();
        let mine: Vec<f64> = (0..designs.height())
            .filter(|&k| arch.get(k) == Some(a) && feasible.get(k) == Some(true))
            .filter_map(|k| lcc.get(k))
            .collect();
        let b = best.column("lcc_eur_per_km").unwrap().f64().unwrap().get(i);
        match mine.iter().copied().reduce(f64::min) {
            Some(min) => assert_eq!(b, Some(min), "{a}"),
            None => assert_eq!(best.column("feasible").unwrap().bool().unwrap().get(i), Some(false), "{a}"),
        }
    }
    let pareto = read(&part(&out, "pareto", "allgaeu", "immenstadt-oberstdorf"));
    assert!(pareto.height() > 0);
    let objs: Vec<Vec<f64>> = (0..pareto.height())
        .map(|i| {
            ["objective_lcc_eur_per_km", "objective_co2_wtw_kg_per_km", "objective_mass_t"]
                .iter()
                .map(|c| pareto.column(c).unwrap().f64().unwrap().get(i).unwrap())
                .collect()
        })
        .collect();
    let feasible = pareto.column("feasible").unwrap().bool().unwrap();
    assert!((0..pareto.height()).all(|i| feasible.get(i) == Some(true)));
    for a in &objs {
        for b in &objs {
            assert!(!optim::nsga2::dominates(a, b), "{a:?} dominates {b:?} on the front");
        }
    }
    let runs = read(&part(&out, "runs", "allgaeu", "immenstadt-oberstdorf"));
    assert_eq!(runs.column("evaluations").unwrap().u64().unwrap().get(0), Some(evaluations as u64));
    assert!(out.join("plots/region=allgaeu/immenstadt-oberstdorf.svg").exists());
    // Same seed, same inputs: the same designs, bit for bit.
    let again = dir.join("again");
    let mut args2 =
        vec!["optimize", "--track", track.to_str().unwrap(), "--out", again.to_str().unwrap(), "--region", "allgaeu"];
    args2.extend(SMALL);
    assert!(torpa(&args2).status.success());
    for table in ["designs", "pareto", "best"] {
        assert!(
            std::fs::read(part(&out, table, "allgaeu", "immenstadt-oberstdorf")).unwrap()
                == std::fs::read(part(&again, table, "allgaeu", "immenstadt-oberstdorf")).unwrap(),
            "{table} differs between two runs with the same seed"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

fn pareto_rows(out: &Path, region: &str, tracks: &[&str]) -> BTreeSet<String> {
    let mut rows = BTreeSet::new();
    for t in tracks {
        let df = read(&part(out, "pareto", region, t));
        for i in 0..df.height() {
            let arch = df.column("architecture").unwrap().str().unwrap().get(i).unwrap().to_string();
            let lcc = df.column("objective_lcc_eur_per_km").unwrap().f64().unwrap().get(i).unwrap();
            rows.insert(format!("{t} {arch} {lcc:.12}"));
        }
    }
    rows
}

#[test]
fn shards_as_separate_processes_give_the_single_process_result_and_reruns_resume() {
    let dir = out_dir("shards");
    let tracks_dir = dir.join("region-a");
    std::fs::create_dir_all(&tracks_dir).unwrap();
    small_tracks(&tracks_dir);
    // A broken track must not stop the others.
    std::fs::write(tracks_dir.join("broken.xml"), "<track id=\"broken\" name=\"x\"><stations/></track>").unwrap();
    let names = ["immenstadt-oberstdorf", "senden-illertissen", "ulm-senden"];
    let single = dir.join("single");
    let mut args = vec!["batch", "--tracks", tracks_dir.to_str().unwrap(), "--out", single.to_str().unwrap()];
    args.extend(SMALL);
    let o = torpa(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let errors = read(&part(&single, "errors", "region-a", "broken"));
    assert!(errors.column("error").unwrap().str().unwrap().get(0).unwrap().contains("has no <section>"));
    let sharded = dir.join("sharded");
    for i in 0..3 {
        let shard = format!("{i}/3");
        let mut args = vec![
            "batch",
            "--tracks",
            tracks_dir.to_str().unwrap(),
            "--out",
            sharded.to_str().unwrap(),
            "--shard",
            &shard,
        ];
        args.extend(SMALL);
        let o = torpa(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // The index from a Kubernetes Indexed Job works as --shard does.
    let k8s = dir.join("k8s");
    let mut args =
        vec!["batch", "--tracks", tracks_dir.to_str().unwrap(), "--out", k8s.to_str().unwrap(), "--shards", "2"];
    args.extend(SMALL);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_torpa"))
        .args(&args)
        .env("JOB_COMPLETION_INDEX", "1")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Sorted: broken, immenstadt-oberstdorf, senden-illertissen, ulm-senden; index 1 of 2 has the 2nd and 4th.
    assert!(part(&k8s, "pareto", "region-a", "immenstadt-oberstdorf").exists());
    assert!(part(&k8s, "pareto", "region-a", "ulm-senden").exists());
    assert!(!part(&k8s, "errors", "region-a", "broken").exists());
    assert!(!part(&k8s, "pareto", "region-a", "senden-illertissen").exists());
    assert_eq!(pareto_rows(&single, "region-a", &names), pareto_rows(&sharded, "region-a", &names));
    // A rerun with unchanged inputs skips every track: the files stay as they were.
    let before = std::fs::metadata(part(&single, "designs", "region-a", "ulm-senden")).unwrap().modified().unwrap();
    let mut args = vec!["batch", "--tracks", tracks_dir.to_str().unwrap(), "--out", single.to_str().unwrap()];
    args.extend(SMALL);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_torpa"))
        .args(&args)
        .env("TORPA_LOG", "info")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("skipped"), "{}", String::from_utf8_lossy(&o.stderr));
    let after = std::fs::metadata(part(&single, "designs", "region-a", "ulm-senden")).unwrap().modified().unwrap();
    assert_eq!(before, after);
    std::fs::remove_dir_all(dir).unwrap();
}
