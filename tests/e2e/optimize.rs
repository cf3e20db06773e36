//! `torpa optimize` and `torpa batch`: Parquet read back, determinism, shards, resume, errors.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{out_dir, root, torpa};

/// Small tracks cut from the validation track: a handful of sections each.
pub fn small_tracks(dir: &Path) -> Vec<PathBuf> {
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

/// A column as strings (enums cast).
fn strings(df: &DataFrame, col: &str) -> Vec<String> {
    let c = df.column(col).unwrap().cast(&DataType::String).unwrap();
    let c = c.str().unwrap();
    (0..c.len()).map(|i| c.get(i).unwrap_or_default().to_string()).collect()
}

pub const SMALL: [&str; 4] = ["--population", "12", "--generations", "3"];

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
    // Eleven architectures, each run on its own: 12 shared out is less than 8 each, so 8 each,
    // over the initial population and 3 generations.
    let children = 11 * 8 * 4;
    let runs = read(&part(&out, "runs", "allgaeu", "immenstadt-oberstdorf"));
    let count = |c: &str| runs.column(c).unwrap().u64().unwrap().get(0).unwrap() as usize;
    assert_eq!(count("evaluations") + count("repeats"), children, "every child is evaluated or repeats a design");
    assert_eq!(designs.height(), count("evaluations"), "every distinct evaluated design is a row");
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
    assert_eq!(best.height(), 11, "one row per architecture of the catalogue");
    let arch = strings(&designs, "architecture");
    let arch = arch.as_slice();
    let lcc = designs.column("lcc_eur_per_km").unwrap().f64().unwrap();
    let feasible = designs.column("feasible").unwrap().bool().unwrap();
    for i in 0..best.height() {
        let a = strings(&best, "architecture")[i].clone();
        let a = a.as_str();
        let mine: Vec<f64> = (0..designs.height())
            .filter(|&k| arch[k] == a && feasible.get(k) == Some(true))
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
    let feasible = pareto.column("feasible").unwrap().bool().unwrap();
    assert!((0..pareto.height()).all(|i| feasible.get(i) == Some(true)));
    // pareto/ is exactly the non-dominated feasible subset of designs/, recomputed here with a
    // dominance check of its own (not the optimiser's).
    same_front(&pareto, &designs);
    // The same on the whole validation line, where the final populations' fronts (what
    // pareto/ held before issue 20) miss designs of the archive that no other beats.
    let whole = dir.join("whole");
    let mut args = vec!["optimize", "--out", whole.to_str().unwrap()];
    args.extend(SMALL);
    assert!(torpa(&args).status.success());
    let (d, p) = (
        read(&part(&whole, "designs", "default", "ulm-oberstdorf")),
        read(&part(&whole, "pareto", "default", "ulm-oberstdorf")),
    );
    same_front(&p, &d);
    assert!(out.join("plots/region=allgaeu/immenstadt-oberstdorf.svg").exists());
    // Same seed, same inputs: the same tables, bit for bit — runs/ too (no clock in a result
    // table: how long a track took is in the log).
    let again = dir.join("again");
    let mut args2 =
        vec!["optimize", "--track", track.to_str().unwrap(), "--out", again.to_str().unwrap(), "--region", "allgaeu"];
    args2.extend(SMALL);
    assert!(torpa(&args2).status.success());
    for table in ["designs", "pareto", "best", "runs"] {
        assert!(
            std::fs::read(part(&out, table, "allgaeu", "immenstadt-oberstdorf")).unwrap()
                == std::fs::read(part(&again, table, "allgaeu", "immenstadt-oberstdorf")).unwrap(),
            "{table} differs between two runs with the same seed"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

const OBJECTIVES: [&str; 3] = ["objective_lcc_eur_per_km", "objective_co2_wtw_kg_per_km", "objective_mass_t"];

/// The rows of `designs` that are feasible and that no other feasible row beats: at most
/// equal on every objective and better on one.
pub fn non_dominated_feasible(designs: &DataFrame) -> DataFrame {
    let feasible = designs.column("feasible").unwrap().bool().unwrap();
    let cols: Vec<_> = OBJECTIVES.iter().map(|c| designs.column(c).unwrap().f64().unwrap().clone()).collect();
    let rows: Vec<(usize, Vec<f64>)> = (0..designs.height())
        .filter(|&i| feasible.get(i) == Some(true))
        .filter_map(|i| cols.iter().map(|c| c.get(i)).collect::<Option<Vec<f64>>>().map(|o| (i, o)))
        .collect();
    let beats = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x <= y) && a.iter().zip(b).any(|(x, y)| x < y);
    let keep: Vec<IdxSize> =
        rows.iter().filter(|(_, b)| !rows.iter().any(|(_, a)| beats(a, b))).map(|(i, _)| *i as IdxSize).collect();
    designs.take(&IdxCa::from_vec("keep".into(), keep)).unwrap()
}

/// `pareto` holds exactly the non-dominated feasible rows of `designs`.
pub fn same_front(pareto: &DataFrame, designs: &DataFrame) {
    let (written, expected) = (front_keys(pareto), front_keys(&non_dominated_feasible(designs)));
    let missing: Vec<_> = expected.difference(&written).collect();
    let extra: Vec<_> = written.difference(&expected).collect();
    assert!(missing.is_empty() && extra.is_empty(), "pareto/ lacks {missing:#?}\nand holds, beaten, {extra:#?}");
}

/// A front's rows as text keys (architecture, sizes, objectives), to compare two fronts as sets.
pub fn front_keys(df: &DataFrame) -> BTreeSet<String> {
    let arch = strings(df, "architecture");
    (0..df.height())
        .map(|i| {
            let mut key = arch[i].clone();
            for c in df.get_column_names() {
                if c.ends_with("_kw")
                    || c.ends_with("_kwh") && !c.starts_with("storage")
                    || OBJECTIVES.contains(&c.as_str())
                {
                    key.push_str(&format!(" {c}={:?}", df.column(c).unwrap().get(i).unwrap()));
                }
            }
            key
        })
        .collect()
}

fn pareto_rows(out: &Path, region: &str, tracks: &[&str]) -> BTreeSet<String> {
    let mut rows = BTreeSet::new();
    for t in tracks {
        let df = read(&part(out, "pareto", region, t));
        for i in 0..df.height() {
            let arch = strings(&df, "architecture")[i].clone();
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
    // Exit 3: a track failed for reasons of its data (recorded in errors/), the others are done.
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("1 of 4 tracks failed"), "{stderr}");
    let errors = read(&part(&single, "errors", "region-a", "broken"));
    assert!(errors.column("error").unwrap().str().unwrap().get(0).unwrap().contains("has no <section>"));
    let sharded = dir.join("sharded");
    let mut codes = Vec::new();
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
        codes.push(o.status.code());
        assert!(matches!(o.status.code(), Some(0 | 3)), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // Exactly the shard that got the broken track says so.
    assert_eq!(codes.iter().filter(|c| **c == Some(3)).count(), 1, "{codes:?}");
    assert!(part(&sharded, "errors", "region-a", "broken").exists());
    // The index from a Kubernetes Indexed Job works as --shard does.
    let shard_of = |how: &[&str], env: Option<&str>, out: &Path| {
        let mut args = vec!["batch", "--tracks", tracks_dir.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(how);
        args.extend(SMALL);
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_torpa"));
        c.args(&args).current_dir(root());
        if let Some(i) = env {
            c.env("JOB_COMPLETION_INDEX", i);
        }
        let o = c.output().unwrap();
        assert!(matches!(o.status.code(), Some(0 | 3)), "{}", String::from_utf8_lossy(&o.stderr));
        let mut got: Vec<String> = ["pareto", "errors"]
            .iter()
            .flat_map(|t| std::fs::read_dir(out.join(t).join("region=region-a")).into_iter().flatten())
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        got.sort();
        got
    };
    let k8s = shard_of(&["--shards", "2"], Some("1"), &dir.join("k8s"));
    let explicit = shard_of(&["--shard", "1/2"], None, &dir.join("explicit"));
    let other = shard_of(&["--shard", "0/2"], None, &dir.join("other"));
    assert_eq!(k8s, explicit);
    assert!(!k8s.is_empty() && !other.is_empty());
    let mut both: Vec<String> = k8s.iter().chain(&other).cloned().collect();
    both.sort();
    assert_eq!(both, ["track=broken", "track=immenstadt-oberstdorf", "track=senden-illertissen", "track=ulm-senden"]);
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
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("skipped"), "{stderr}");
    // Each track is logged, then one summary line; no colour codes when not on a terminal.
    assert!(stderr.contains("batch done") && stderr.contains("skipped=3") && stderr.contains("failed=1"), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "ANSI codes in a log that is not a terminal: {stderr}");
    let after = std::fs::metadata(part(&single, "designs", "region-a", "ulm-senden")).unwrap().modified().unwrap();
    assert_eq!(before, after);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn optimize_runs_from_any_folder_and_reads_a_config_dir() {
    let dir = out_dir("anywhere");
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    // No config/ here: the embedded defaults.
    let run = |extra: &[&str], out: &str| {
        let mut args = vec!["optimize", "--out", out, "--population", "8", "--generations", "1"];
        args.extend(extra);
        std::process::Command::new(env!("CARGO_BIN_EXE_torpa")).args(&args).current_dir(&elsewhere).output().unwrap()
    };
    let o = run(&[], "a");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(part(&elsewhere.join("a"), "best", "default", "ulm-oberstdorf").exists());
    // --config-dir with a catalogue of two architectures: the other files stay the defaults.
    let config = dir.join("config");
    std::fs::create_dir_all(&config).unwrap();
    let catalogue = std::fs::read_to_string(root().join("config/architectures.toml")).unwrap();
    let two: Vec<&str> = catalogue.split("[[architecture]]").take(3).collect();
    std::fs::write(config.join("architectures.toml"), two.join("[[architecture]]")).unwrap();
    let o = run(&["--config-dir", config.to_str().unwrap()], "b");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&part(&elsewhere.join("b"), "best", "default", "ulm-oberstdorf")).height(), 2);
    // A config dir that is not there is an error, exit 1.
    let o = run(&["--config-dir", "/nonexistent"], "c");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--config-dir /nonexistent: not a folder"));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn logs_follow_the_operators_settings() {
    let run = |env: &[(&str, &str)], args: &[&str]| {
        let out = out_dir("logs");
        let mut all = vec!["simulate", "--out", out.to_str().unwrap()];
        all.extend(args);
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_torpa"));
        c.args(&all).current_dir(root()).env_remove("TORPA_LOG").env_remove("RUST_LOG");
        for (k, v) in env {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        let _ = std::fs::remove_dir_all(out);
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (code, text) = run(&[], &[]);
    assert_eq!(code, Some(0));
    assert!(text.contains("INFO") && !text.contains('\u{1b}'), "{text}");
    // RUST_LOG is honoured when TORPA_LOG is not set; TORPA_LOG wins; -q and -v win over both.
    assert!(!run(&[("RUST_LOG", "warn")], &[]).1.contains("INFO"));
    assert!(run(&[("RUST_LOG", "warn"), ("TORPA_LOG", "info")], &[]).1.contains("INFO"));
    assert!(!run(&[("TORPA_LOG", "info")], &["-q"]).1.contains("INFO"));
    assert!(run(&[("TORPA_LOG", "warn")], &["-v"]).1.contains("INFO"));
    // An invalid filter is an error naming the variable.
    let (code, text) = run(&[("TORPA_LOG", "torpa=[")], &[]);
    assert_eq!(code, Some(1));
    assert!(text.contains("TORPA_LOG=\"torpa=[\" is not a log filter"), "{text}");
    // JSON: every line one object with a level and a message.
    let (code, text) = run(&[], &["--log-format", "json"]);
    assert_eq!(code, Some(0));
    let lines: Vec<&str> = text.lines().collect();
    assert!(!lines.is_empty());
    for l in lines {
        let v: serde_json::Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"));
        assert!(v["level"].is_string() && v["fields"]["message"].is_string(), "{l}");
    }
    // A bad invocation is exit 1, --help exit 0.
    assert_eq!(run(&[], &["--no-such-flag"]).0, Some(1));
    assert_eq!(torpa(&["--help"]).status.code(), Some(0));
}

/// A run killed while writing leaves its temporary file where no reader of the tables looks
/// (`<out>/.torpa-tmp/`, not beside `part-0.parquet`), and the next run removes it (issue 14).
#[test]
fn temporary_files_stay_out_of_the_tables_and_a_killed_runs_are_removed() {
    let dir = out_dir("tmp-files");
    std::fs::create_dir_all(&dir).unwrap();
    let track = &small_tracks(&dir)[2];
    let out = dir.join("out");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or_default();
    let tmp = out.join(".torpa-tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    // What a killed writer (no process has pid 4194305) left.
    let leftover = tmp.join(format!("{host}~4194305~3~part-0.parquet.tmp"));
    std::fs::write(&leftover, b"PAR1 half a table").unwrap();
    let mut args = vec!["optimize", "--track", track.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend(SMALL);
    let o = torpa(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    if std::path::Path::new("/proc/self").exists() {
        assert!(!leftover.exists(), "the killed run's temporary file is removed");
    }
    // Under the tables there is nothing but the tables.
    let mut stack = vec![out.join("designs"), out.join("runs"), out.join("pareto"), out.join("best")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                assert_eq!(p.file_name().unwrap(), "part-0.parquet", "{} beside the tables", p.display());
            }
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// A process's start as a lock names it: `<boot id>-<start time>` (`pid` a number or "self").
fn process_start(pid: &str) -> String {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let start = stat.rsplit_once(')').unwrap().1.split_whitespace().nth(19).unwrap().to_string();
    let boot = std::fs::read_to_string("/proc/sys/kernel/random/boot_id").unwrap();
    format!("{}-{start}", boot.trim())
}

/// A lock survives PID reuse (issue 22, item 3): a lock naming PID 1 — which in a container
/// torpa is, and a retried pod with the same host name reuses — but another process's start
/// is stale; so is an empty or cut lock (a full disk), which blocked its track for 24 h.
#[test]
fn a_lock_whose_pid_is_in_use_again_or_that_is_empty_is_stale() {
    if !std::path::Path::new("/proc/self/stat").exists() {
        println!("skipped: no /proc to tell processes apart");
        return;
    }
    let dir = out_dir("lock-reuse");
    let out = dir.join("out");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or_default();
    let lock = out.join(".torpa-locks/region=default~track=ulm-oberstdorf.lock");
    let optimize = |unshare: bool| {
        let bin = env!("CARGO_BIN_EXE_torpa");
        let args = ["optimize", "--out", out.to_str().unwrap(), "--population", "8", "--generations", "0"];
        let mut c = if unshare {
            let mut c = std::process::Command::new("unshare");
            c.args(["--pid", "--fork", "--mount-proc", bin]).args(args);
            c
        } else {
            let mut c = std::process::Command::new(bin);
            c.args(args);
            c
        };
        c.current_dir(root()).output().unwrap()
    };
    // The issue's repro: an older lock naming PID 1 (init here, no torpa); an empty lock; one
    // cut after the host.
    for text in [format!("{host}~1"), String::new(), format!("{host}~")] {
        std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
        std::fs::write(&lock, &text).unwrap();
        let o = optimize(false);
        assert!(o.status.success(), "lock {text:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(!lock.exists(), "released");
        std::fs::remove_dir_all(&out).unwrap();
    }
    // In its own PID namespace torpa is PID 1, as in a container; the lock a killed pod's
    // torpa (PID 1 too, started earlier) left is taken over.
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    std::fs::write(&lock, format!("{host}~1~{}", process_start("self"))).unwrap();
    let probe = std::process::Command::new("unshare").args(["--pid", "--fork", "--mount-proc", "true"]).output();
    if probe.is_ok_and(|o| o.status.success()) {
        let o = optimize(true);
        assert!(o.status.success(), "as PID 1: {}", String::from_utf8_lossy(&o.stderr));
        assert!(!lock.exists(), "released");
    } else {
        println!("skipped the PID-namespace case: unshare --pid needs root (CAP_SYS_ADMIN)");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// Regions name the results' folders too (issue 20, item 6): `x/../../esc` wrote outside
/// `--out`, and `a/b`, `..` or an empty region made invalid hive paths. Each is refused before
/// any work, naming it; so is a tracks folder whose name is no region.
#[test]
fn regions_are_path_safe() {
    let dir = out_dir("regions");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    for region in ["x/../../esc", "a/b", "..", "", "with space"] {
        let o = torpa(&[
            "optimize",
            "--out",
            out.to_str().unwrap(),
            "--region",
            region,
            "--population",
            "8",
            "--generations",
            "0",
        ]);
        assert_eq!(o.status.code(), Some(1), "{region:?}");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains(&format!("region {region:?} is not a path-safe name")), "{region:?}: {stderr}");
    }
    assert!(
        !out.exists() && !dir.join("esc").exists() && !dir.parent().unwrap().join("esc").exists(),
        "nothing written"
    );
    let tracks = dir.join("my tracks");
    std::fs::create_dir_all(&tracks).unwrap();
    small_tracks(&tracks);
    let o = torpa(&["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("the folder's name is the region"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(dir).unwrap();
}

/// Track ids name the results' folders (issue 14): an id that is not path-safe is a data
/// error of that track (nothing written outside `--out`), two files with one id are refused
/// before any work naming both, and an error row goes once its track is fixed.
#[test]
fn track_ids_are_path_safe_unique_and_their_error_rows_go_when_fixed() {
    let dir = out_dir("ids");
    let tracks = dir.join("tracks");
    std::fs::create_dir_all(&tracks).unwrap();
    let good = small_tracks(&tracks)[0].clone();
    let text = std::fs::read_to_string(&good).unwrap();
    let out = dir.join("a/b/out");
    let batch = |out: &Path| {
        let mut args = vec!["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(SMALL);
        torpa(&args)
    };
    for f in small_tracks(&tracks).iter().skip(1) {
        std::fs::remove_file(f).unwrap();
    }
    // An id that climbs out of the results folder.
    let escaping = tracks.join("escaping.xml");
    std::fs::write(&escaping, text.replacen("id=\"ulm-senden\"", "id=\"../../../../escaped\"", 1)).unwrap();
    let o = batch(&out);
    assert_eq!(o.status.code(), Some(3), "a data error of one track: {}", String::from_utf8_lossy(&o.stderr));
    assert!(!dir.join("escaped").exists() && !dir.join("a/escaped").exists(), "nothing outside --out");
    let errors = out.join("errors/region=tracks/track=escaping/part-0.parquet");
    let e = read(&errors);
    let msg = e.column("error").unwrap().str().unwrap().get(0).unwrap().to_string();
    assert!(msg.contains("path-safe") && msg.contains("../../../../escaped"), "{msg}");
    // Fixed: the error row keyed by the file's stem goes.
    std::fs::write(&escaping, text.replacen("id=\"ulm-senden\"", "id=\"ulm-senden-2\"", 1)).unwrap();
    let o = batch(&out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!errors.exists(), "the fixed track's error row is gone");
    // Two files with one id: refused up front, naming both, nothing written.
    std::fs::write(tracks.join("twin.xml"), &text).unwrap();
    let fresh = dir.join("fresh");
    let o = batch(&fresh);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("\"ulm-senden\"") && err.contains("twin.xml") && err.contains("ulm-senden.xml"), "{err}");
    assert!(!fresh.join("designs").exists(), "refused before any work");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Two runs into one results folder never mix a track's tables (issue 14): a track another
/// live run holds is left alone, saying so (exit 3, no error row); a lock a killed run left is
/// taken over; no lock stays behind.
#[test]
fn a_track_another_run_is_writing_is_left_alone_and_a_dead_runs_lock_taken_over() {
    let dir = out_dir("locks");
    let tracks = dir.join("tracks");
    std::fs::create_dir_all(&tracks).unwrap();
    small_tracks(&tracks);
    let out = dir.join("out");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or_default();
    let lock = out.join(".torpa-locks/region=tracks~track=ulm-senden.lock");
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    // Held by a live process: this test (a lock names its holder's start: boot id and the
    // process's start time, field 22 of /proc/<pid>/stat).
    std::fs::write(&lock, format!("{host}~{}~{}", std::process::id(), process_start("self"))).unwrap();
    let batch = || {
        let mut args = vec!["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(SMALL);
        torpa(&args)
    };
    let o = batch();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("another torpa run") && err.contains("ulm-senden"), "{err}");
    assert!(!part(&out, "designs", "tracks", "ulm-senden").exists(), "left alone");
    assert!(!out.join("errors/region=tracks/track=ulm-senden").exists(), "no error row for the other run's track");
    assert!(part(&out, "designs", "tracks", "senden-illertissen").exists(), "the others are done");
    // Left by a killed run (no process has pid 4194305): taken over.
    if std::path::Path::new("/proc/self").exists() {
        std::fs::write(&lock, format!("{host}~4194305")).unwrap();
        let o = batch();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(part(&out, "designs", "tracks", "ulm-senden").exists());
        assert!(!lock.exists(), "released");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// The operator's interface (issue 22, item 4): JSON logs are only JSON, the outcome and
/// errors included; every flag is described, the global ones apart, with its range; a
/// negative number is read as a value and refused by its range; an error blames the flag
/// that set the value; a file in --config-dir torpa does not know is an error; the region is
/// the tracks' own (report.json), and runs/ records the track file relative to --tracks.
#[test]
fn the_operators_interface_has_no_surprises() {
    let dir = out_dir("operator");
    std::fs::create_dir_all(&dir).unwrap();
    // JSON logs: every line of standard error is a JSON object, the error among them.
    let o = torpa(&["--log-format", "json", "optimize", "--population", "0", "--out", dir.join("x").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<serde_json::Value> =
        stderr.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"))).collect();
    let last = lines.last().expect("the outcome is logged");
    assert_eq!(last["level"], "ERROR");
    assert_eq!(last["fields"]["exit_code"], 1);
    // The flag is blamed, not the embedded design.toml.
    assert!(last["fields"]["message"].as_str().unwrap().starts_with("--population = 0: expected 2 … 100000"), "{last}");
    // Every option of every command is described; the global ones under their own heading.
    for cmd in ["simulate", "optimize", "batch", "summarize", "tracks", "validate", "osm", "check-track"] {
        let help = String::from_utf8_lossy(&torpa(&[cmd, "--help"]).stdout).to_string();
        assert!(help.contains("Global options:"), "{cmd}: {help}");
        let lines: Vec<&str> = help.lines().collect();
        for (i, line) in lines.iter().enumerate().filter(|(_, l)| l.trim_start().starts_with('-')) {
            // The description beside the flag, or on the next line, indented further.
            let beside = line.trim_start().split("  ").skip(1).any(|t| !t.trim().is_empty());
            let indent = |l: &str| l.len() - l.trim_start().len();
            let below = lines
                .get(i + 1)
                .is_some_and(|n| !n.trim().is_empty() && indent(n) > indent(line) && !n.trim_start().starts_with('-'));
            assert!(beside || below, "{cmd}: {line:?} has no description");
        }
    }
    let help = String::from_utf8_lossy(&torpa(&["simulate", "--help"]).stdout).to_string();
    assert!(help.contains("(0.01 … 10)"), "the step's range in the help: {help}");
    // A negative number is a value, refused by its range, naming it.
    let o = torpa(&["simulate", "--dt", "-1", "--out", dir.join("sim").to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr.contains("dt_s = -1: expected 0.01 s ≤ dt_s ≤ 10 s") && !stderr.contains("unexpected argument"),
        "{stderr}"
    );
    // A misspelt file in --config-dir.
    let config = dir.join("config");
    std::fs::create_dir_all(&config).unwrap();
    std::fs::write(config.join("desing.toml"), "").unwrap();
    let o = torpa(&["optimize", "--config-dir", config.to_str().unwrap(), "--out", dir.join("x").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("desing.toml is not a file torpa reads"));
    // The region is the tracks' own, and runs/ names the file as found in --tracks.
    let tracks = dir.join("some-folder");
    std::fs::create_dir_all(&tracks).unwrap();
    small_tracks(&tracks);
    std::fs::write(tracks.join("report.json"), r#"{"region": "allgaeu"}"#).unwrap();
    let out = dir.join("out");
    let mut args = vec!["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend(SMALL);
    let o = torpa(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = read(&part(&out, "runs", "allgaeu", "ulm-senden"));
    assert_eq!(strings(&runs, "track_source"), ["ulm-senden.xml"]);
    std::fs::remove_dir_all(dir).unwrap();
}

/// What `cmd` writes on a pseudo-terminal (`script`, util-linux). Its standard input stays
/// open until the command ends: `script` ends the session when its input closes, and a
/// command slower than that (a debug build under load) would write nothing.
fn in_terminal(cmd: &str, dir: &std::path::Path) -> String {
    use std::io::Read;
    let mut child = std::process::Command::new("script")
        .args(["-qec", cmd, dir.join("typescript").to_str().unwrap()])
        .current_dir(root())
        .env_remove("NO_COLOR")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let input = child.stdin.take();
    let mut text = String::new();
    child.stdout.take().unwrap().read_to_string(&mut text).unwrap();
    drop(input);
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    child.wait().unwrap();
    if !err.is_empty() {
        text.push_str(&format!("\n[script's stderr: {err}]"));
    }
    text
}

/// On a terminal, colours — unless NO_COLOR or TERM=dumb says the terminal has none; and JSON
/// logs there are JSON lines only, no progress bar among them (issue 22, item 4). The
/// terminal is a real pseudo-terminal (`script`, util-linux).
#[test]
fn a_dumb_terminal_gets_no_colour() {
    let has_script = std::process::Command::new("script").arg("--version").output().is_ok_and(|o| o.status.success());
    if !has_script {
        println!("skipped: no `script` (util-linux) to give torpa a terminal");
        return;
    }
    let dir = out_dir("dumb");
    std::fs::create_dir_all(&dir).unwrap();
    let probe = in_terminal("echo terminal-probe", &dir);
    if !probe.contains("terminal-probe") {
        println!("skipped: `script` gave no pseudo-terminal here (it wrote {probe:?})");
        return;
    }
    let bin = env!("CARGO_BIN_EXE_torpa");
    let sim = dir.join("sim");
    let run = |term: &str| {
        in_terminal(&format!("env TERM={term} TORPA_LOG=info {bin} simulate --out {}", sim.display()), &dir)
    };
    let (xterm, dumb) = (run("xterm"), run("dumb"));
    assert!(xterm.contains('\u{1b}'), "colour on a terminal: {xterm:?}");
    assert!(dumb.contains("INFO") && !dumb.contains('\u{1b}'), "colour on a dumb terminal: {dumb:?}");
    let opt = dir.join("opt");
    let text = in_terminal(
        &format!(
            "env TORPA_LOG=info {bin} --log-format json optimize --population 8 --generations 2 --out {}",
            opt.display()
        ),
        &dir,
    );
    let lines: Vec<&str> = text.split(['\n', '\r']).filter(|l| !l.trim().is_empty()).collect();
    assert!(lines.len() >= 2, "{text:?}");
    for l in lines {
        assert!(serde_json::from_str::<serde_json::Value>(l).is_ok(), "not a JSON line on a terminal: {l:?}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// A tracks folder whose services.parquet another torpa tracks wrote (another table schema)
/// is refused naming the file and what to rerun: the tracks, not the batch.
#[test]
fn services_of_another_schema_ask_for_the_tracks_to_be_rebuilt() {
    let dir = out_dir("services-schema");
    let tracks = dir.join("tracks");
    std::fs::create_dir_all(&tracks).unwrap();
    small_tracks(&tracks);
    // Written as before schema versions: polars' plain writer.
    let mut df = DataFrame::new(1, vec![Column::new("track".into(), ["ulm-senden"])]).unwrap();
    ParquetWriter::new(std::fs::File::create(tracks.join("services.parquet")).unwrap()).finish(&mut df).unwrap();
    let out = dir.join("out");
    let mut args = vec!["batch", "--tracks", tracks.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend(SMALL);
    let o = torpa(&args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("services.parquet: written by a torpa tracks of another table schema"), "{stderr}");
    assert!(stderr.contains("rebuild the tracks (torpa tracks)") && !stderr.contains("rerun torpa batch"), "{stderr}");
    assert!(!out.join("designs").exists(), "nothing optimised");
    std::fs::remove_dir_all(dir).unwrap();
}
