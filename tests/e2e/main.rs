//! End-to-end tests: run the `torpa` binary as a user would and read back what it wrote.

use std::path::{Path, PathBuf};
use std::process::Command;

use polars::prelude::*;

mod container;
mod deploy;
mod design_sanity;
mod faults;
mod network;
mod nightly;
mod optimize;
mod readers;
mod setup;
mod slurm;
mod tracks;
mod validate;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn torpa(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_torpa")).args(args).current_dir(root()).output().expect("torpa runs")
}

/// `torpa summarize --tracks T --results R --out O`.
pub fn summarize(tracks: &Path, results: &Path, out: &Path) -> std::process::Output {
    torpa(&[
        "summarize",
        "--tracks",
        tracks.to_str().unwrap(),
        "--results",
        results.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// A column's values as numbers (cast), null as None.
pub fn f64s(df: &DataFrame, col: &str) -> Vec<Option<f64>> {
    let c = df.column(col).unwrap_or_else(|_| panic!("no column {col}")).cast(&DataType::Float64).unwrap();
    let c = c.f64().unwrap();
    (0..c.len()).map(|i| c.get(i)).collect()
}

/// A column's values as text (cast), null as "".
pub fn strs(df: &DataFrame, col: &str) -> Vec<String> {
    let c = df.column(col).unwrap().cast(&DataType::String).unwrap();
    let c = c.str().unwrap();
    (0..c.len()).map(|i| c.get(i).unwrap_or_default().to_string()).collect()
}

/// A column of flags, null as false.
pub fn bools(df: &DataFrame, col: &str) -> Vec<bool> {
    let c = df.column(col).unwrap().bool().unwrap();
    (0..c.len()).map(|i| c.get(i).unwrap_or(false)).collect()
}

pub fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("torpa-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn within(value: f64, reference: f64, tolerance: f64, what: &str) {
    let dev = (value - reference) / reference;
    assert!(
        dev.abs() <= tolerance,
        "{what}: {value:.1} against {reference} ({:+.1} %, tolerance {:.0} %)",
        dev * 100.0,
        tolerance * 100.0
    );
}

#[test]
fn the_demo_reproduces_table_3_and_writes_every_output() {
    let out = out_dir("demo");
    let o = torpa(&["simulate", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = json(&out.join("summary.json"));
    let num = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("summary.json has no number {k}"));
    // The paper's Table 3, DLR model column.
    within(num("distance_m"), 129_700.0, 0.001, "distance");
    within(num("running_time_s"), 5993.0, 0.03, "running time");
    within(num("propulsion_energy_kwh"), 564.7, 0.10, "propulsion energy");
    within(num("total_energy_kwh"), 971.8, 0.05, "total energy");
    within(num("fuel_l"), 248.0, 0.10, "fuel");
    assert!(num("energy_balance_relative_error").abs() < 1e-3);
    assert_eq!(s["sections"].as_array().unwrap().len(), 14);
    let dwell: f64 = s["sections"].as_array().unwrap().iter().map(|r| r["dwell_time_s"].as_f64().unwrap()).sum();
    assert!((dwell - num("dwell_time_s")).abs() < 1e-9);
    assert!(num("wheel_braking_energy_kwh") > 0.0);
    let modules: Vec<&str> = s["modules"].as_array().unwrap().iter().map(|m| m["module"].as_str().unwrap()).collect();
    assert_eq!(modules, ["diesel", "auxiliaries", "backup_brake"]);

    // The Parquet time series reads back and agrees with the CSV and the summary.
    let file = std::fs::File::open(out.join("timeseries.parquet")).unwrap();
    let df = ParquetReader::new(file).finish().unwrap();
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(df.height(), csv.lines().count() - 1);
    for col in [
        "t_s",
        "s_m",
        "v_mps",
        "a_mps2",
        "f_traction_n",
        "f_brake_n",
        "f_gradient_n",
        "f_rolling_n",
        "f_drag_n",
        "p_wheel_kw",
        "state",
        "section",
        "diesel_power_kw",
        "diesel_fuel_l",
    ] {
        assert!(df.column(col).is_ok(), "timeseries.parquet lacks {col}");
    }
    let t = df.column("t_s").unwrap().f64().unwrap();
    let last_t = t.get(df.height() - 1).unwrap();
    assert!((last_t - num("running_time_s") - num("dwell_time_s")).abs() < 1e-6);
    let fuel = df.column("diesel_fuel_l").unwrap().f64().unwrap();
    assert!((fuel.get(df.height() - 1).unwrap() - num("fuel_l")).abs() < 1e-6);
    // Rows carry the state during their step: standing time is exactly the dwell time.
    let states = df.column("state").unwrap().cast(&DataType::String).unwrap();
    let states = states.str().unwrap();
    let standing: f64 = (1..df.height())
        .filter(|&i| states.get(i) == Some("standstill"))
        .map(|i| t.get(i).unwrap() - t.get(i - 1).unwrap())
        .sum();
    assert!((standing - num("dwell_time_s")).abs() < 1e-6, "standing {standing} s");
    let s_m = df.column("s_m").unwrap().f64().unwrap();
    assert!((s_m.get(df.height() - 1).unwrap() - num("distance_m")).abs() < 1.0);
    // The plot is well-formed SVG with the speed and power panels.
    let svg = std::fs::read_to_string(out.join("profile.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("speed limit") && svg.contains("Power at the wheel (kW)"));
    assert!(svg.contains("Distance (km)") && svg.contains(">120<"), "km ticks on the distance axis");
    xmllint(&["--noout", out.join("profile.svg").to_str().unwrap()]);
    std::fs::remove_dir_all(out).unwrap();
}

#[test]
fn same_inputs_give_byte_identical_outputs() {
    let (a, b) = (out_dir("same-a"), out_dir("same-b"));
    for d in [&a, &b] {
        let o = torpa(&[
            "simulate",
            "--vehicle",
            "config/vehicles/vt612-hybrid.toml",
            "--strategy",
            "coast-cruise",
            "--out",
            d.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["summary.json", "timeseries.parquet", "timeseries.csv", "profile.svg"] {
        assert!(std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(), "{f} differs between runs");
    }
    let s = json(&a.join("summary.json"));
    for row in s["sections"].as_array().unwrap() {
        assert_eq!(row["timing"], "met");
        let (run, target) = (row["running_time_s"].as_f64().unwrap(), row["track_time_s"].as_f64().unwrap());
        assert!((run - target).abs() <= 1.0);
    }
    let svg = std::fs::read_to_string(a.join("profile.svg")).unwrap();
    assert!(
        svg.contains("State of charge") && svg.contains("Power of the modules"),
        "hybrid plot has SOC and module panels"
    );
    std::fs::remove_dir_all(a).unwrap();
    std::fs::remove_dir_all(b).unwrap();
}

fn xmllint(args: &[&str]) {
    let o = Command::new("xmllint").args(args).current_dir(root()).output().unwrap_or_else(|e| {
        panic!("xmllint is needed for this test ({e}); `make test` installs it (Debian: libxml2-utils)")
    });
    assert!(o.status.success(), "xmllint {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn every_xml_file_in_data_validates_against_the_schema() {
    let mut files = Vec::new();
    let mut stack = vec![root().join("data")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "xml") {
                files.push(p);
            }
        }
    }
    assert!(!files.is_empty());
    for f in &files {
        xmllint(&["--noout", "--schema", "data/schema/track.xsd", f.to_str().unwrap()]);
    }
    // What the writer writes validates too.
    let track = ddm::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
    let path = std::env::temp_dir().join(format!("torpa-written-{}.xml", std::process::id()));
    ddm::track::write_track(&track, &path).unwrap();
    xmllint(&["--noout", "--schema", "data/schema/track.xsd", path.to_str().unwrap()]);
    std::fs::remove_file(path).unwrap();
}

#[test]
fn a_bad_track_fails_with_file_line_and_value_and_writes_nothing() {
    let dir = out_dir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
    let bad = text.replacen("max_speed_kmh=\"110\"", "max_speed_kmh=\"-110\"", 1);
    let line = bad.lines().position(|l| l.contains("-110")).unwrap() + 1;
    let path = dir.join("bad.xml");
    std::fs::write(&path, bad).unwrap();
    let out = dir.join("out");
    let o = torpa(&["simulate", "--track", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("bad.xml:{line}:")) && err.contains("max_speed_kmh = -110"), "{err}");
    assert!(!err.contains("panicked"));
    assert!(!out.exists(), "nothing written for a bad input");
    let o = torpa(&["check-track", path.to_str().unwrap(), "data/tracks/ulm-oberstdorf.xml"]);
    assert!(!o.status.success());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("ulm-oberstdorf.xml: ok: 14 sections, 129.7 km"), "{stdout}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Sections are numbered from 0 in warnings as everywhere (issue 20, item 5): the first
/// section, its track time cut to 60 s, is "section 0" in the warning and in summary.json.
#[test]
fn warnings_number_sections_from_zero() {
    let dir = out_dir("numbering");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
    let at = text.find("track_time_s=\"").unwrap() + "track_time_s=\"".len();
    let end = at + text[at..].find('"').unwrap();
    let path = dir.join("tight.xml");
    std::fs::write(&path, format!("{}60{}", &text[..at], &text[end..])).unwrap();
    let out = dir.join("out");
    let o = torpa(&[
        "simulate",
        "--track",
        path.to_str().unwrap(),
        "--strategy",
        "constant-speed",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = json(&out.join("summary.json"));
    let w: Vec<&str> = s["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    assert!(w[0].starts_with("section 0 (") && w[0].contains("cannot be met even at minimum time"), "{w:?}");
    assert_eq!(s["sections"][0]["index"], 0);
    assert_eq!(s["sections"][0]["timing"], "infeasible");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_unknown_strategy_is_a_clear_usage_error() {
    let o = torpa(&["simulate", "--strategy", "fastest"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("expected min-time (1), constant-speed (2) or coast-cruise (3)")
    );
}

/// track.xsd and the reader agree on every rule about a subsection's gradient: both accept or
/// both reject (issue 10, defect 4), and the one rule XSD 1.0 cannot state is named in the
/// schema and checked here as the reader's alone.
#[test]
fn schema_and_reader_agree_on_the_gradient_rules() {
    let cases = [
        // (case, gradient attributes, schema accepts, reader accepts)
        ("both attributes, consistent", r#"altitude_difference_m="2" inclination_permille="2""#, true, true),
        ("the rise alone", r#"altitude_difference_m="2""#, true, true),
        (
            "a contradicting inclination (the rise defines the gradient)",
            r#"altitude_difference_m="12" inclination_permille="2""#,
            true,
            true,
        ),
        ("the inclination alone", r#"inclination_permille="2""#, false, false),
        ("no gradient at all", "", false, false),
        (
            "a stated inclination beyond 100 ‰",
            r#"altitude_difference_m="150" inclination_permille="150""#,
            false,
            false,
        ),
        // Across attributes: XSD 1.0 cannot compute rise / length (stated in the schema).
        ("a rise beyond 100 ‰, no inclination", r#"altitude_difference_m="150""#, true, false),
    ];
    let dir = out_dir("schema-rules");
    std::fs::create_dir_all(&dir).unwrap();
    for (k, (case, gradient, schema_ok, reader_ok)) in cases.iter().enumerate() {
        let text = format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<track id=\"t\" name=\"t\">\n  <stations>\n    <station id=\"A\" name=\"Alpha\"/>\n    <station id=\"B\" name=\"Beta\"/>\n  </stations>\n  <section from=\"A\" to=\"B\" stationary_time_s=\"0\">\n    <subsection length_m=\"1000\" {gradient} max_speed_kmh=\"100\" power_supply_type=\"0\" power_supply_kw=\"N/A\"/>\n  </section>\n</track>\n"
        );
        let path = dir.join(format!("case-{k}.xml"));
        std::fs::write(&path, &text).unwrap();
        let o = Command::new("xmllint")
            .args(["--noout", "--schema", "data/schema/track.xsd", path.to_str().unwrap()])
            .current_dir(root())
            .output()
            .expect("xmllint is needed for this test; `make test` installs it (Debian: libxml2-utils)");
        assert_eq!(o.status.success(), *schema_ok, "{case}: xmllint: {}", String::from_utf8_lossy(&o.stderr));
        let read = ddm::read_track(&path);
        assert_eq!(read.is_ok(), *reader_ok, "{case}: reader: {read:?}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
