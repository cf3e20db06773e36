//! Every table torpa writes opens in every reader analysts use — polars, pyarrow's hive
//! dataset, pandas and DuckDB — with the types it means (booleans, integers, categories,
//! lists), and the time-series CSV reads with the Parquet's types. The readers are Python
//! packages pinned in tests/readers/requirements.txt; `make test` installs them into
//! target/py and sets TORPA_PYTHON. Without it this test says so and does nothing. With the
//! sample data it also runs the README's "Reading the results" snippets.

use std::path::PathBuf;

use crate::{out_dir, root, torpa};

#[test]
fn every_table_opens_in_polars_pyarrow_pandas_and_duckdb() {
    let Some(python) = std::env::var_os("TORPA_PYTHON").map(PathBuf::from) else {
        println!("skipped: TORPA_PYTHON is not set (make test sets up target/py with the readers)");
        return;
    };
    let dir = out_dir("readers");
    let sim = dir.join("simulate");
    assert!(torpa(&["simulate", "--out", sim.to_str().unwrap()]).status.success());
    // A batch over two tracks, one broken: designs, pareto, best, runs and errors.
    let tracks = dir.join("region-r");
    std::fs::create_dir_all(&tracks).unwrap();
    let full = ddm::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
    let mut t = full.clone();
    t.id = "immenstadt-oberstdorf".into();
    t.sections = full.sections[11..14].to_vec();
    t.sections[0].stationary_time_s = 0.0;
    ddm::track::write_track(&t, &tracks.join("a.xml")).unwrap();
    std::fs::write(tracks.join("broken.xml"), "<track id=\"broken\" name=\"x\"><stations/></track>").unwrap();
    let results = dir.join("results");
    let o = torpa(&[
        "batch",
        "--tracks",
        tracks.to_str().unwrap(),
        "--out",
        results.to_str().unwrap(),
        "--population",
        "16",
        "--generations",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = dir.join("summary");
    let o = crate::summarize(&tracks, &results, &summary);
    // broken.xml does not read: it is left out of the summary, and the exit code says so.
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let design_table = |name: &str| {
        serde_json::json!({
            "name": name, "path": results.join(name), "hive": true,
            "bool": ["feasible", "converged", "zero_emission", "needs_wire", "plug_in"],
            "int": ["iterations", "generation", "fleet"],
            "category": ["architecture", "failure", "energy_carrier"],
        })
    };
    let mut tables = vec![
        design_table("designs"),
        design_table("pareto"),
        design_table("best"),
        serde_json::json!({"name": "runs", "path": results.join("runs"), "hive": true,
            "int": ["population", "generations", "evaluations"], "list": ["objectives"]}),
        serde_json::json!({"name": "errors", "path": results.join("errors"), "hive": true}),
        serde_json::json!({"name": "summary", "path": summary.join("summary.parquet"), "hive": false,
            "category": ["best_architecture", "best_zero_emission_architecture", "timetable"],
            "list": ["best_charger_stations", "zero_emission_charger_stations"]}),
        serde_json::json!({"name": "timeseries", "path": sim.join("timeseries.parquet"), "hive": false,
            "bool": ["diesel_on"], "int": ["section"], "category": ["state"]}),
    ];
    if let Some(data) = crate::tracks::sample_data() {
        let out = dir.join("lauf");
        let o = crate::tracks::tracks(&root().join("config/regions/lauf.toml"), &data, &out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        tables.push(serde_json::json!({"name": "index", "path": out.join("index.parquet"), "hive": false,
            "bool": ["clipped"], "int": ["stations_n", "unroutable_pairs"], "category": ["source", "timetable"],
            "list": ["stations", "route_ids", "source_checksums"]}));
        tables.push(serde_json::json!({"name": "stations", "path": out.join("stations.parquet"), "hive": false}));
        tables.push(serde_json::json!({"name": "services", "path": out.join("services.parquet"), "hive": false,
            "int": ["trips_per_day", "vehicles_needed"], "category": ["source", "layover_source", "vehicles_source"]}));
        // The README's snippets, run from a folder laid out as they expect (out/results,
        // out/tracks/heidelberg), over the lauf tracks optimised briefly.
        let analyst = dir.join("analyst");
        std::fs::create_dir_all(analyst.join("out/tracks")).unwrap();
        std::os::unix::fs::symlink(&out, analyst.join("out/tracks/heidelberg")).unwrap();
        let o = torpa(&[
            "batch",
            "--tracks",
            out.to_str().unwrap(),
            "--out",
            analyst.join("out/results").to_str().unwrap(),
            "--population",
            "40",
            "--generations",
            "3",
            "--summary",
            analyst.join("summary").to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // The batch's summary step: one row per lauf track.
        let summary = analyst.join("summary/summary.parquet");
        use polars::prelude::SerReader;
        let rows =
            polars::prelude::ParquetReader::new(std::fs::File::open(&summary).unwrap()).finish().unwrap().height();
        assert_eq!(rows, crate::tracks::xml_files(&out).len());
        // The network's tables over the same results.
        let o = torpa(&[
            "network",
            "--tracks",
            out.to_str().unwrap(),
            "--out",
            analyst.join("out/results").to_str().unwrap(),
            "--population",
            "40",
            "--generations",
            "3",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let net = analyst.join("out/results/network");
        for name in ["designs", "front", "best"] {
            tables.push(
                serde_json::json!({"name": format!("network {name}"), "path": net.join(format!("{name}.parquet")),
                "hive": false, "bool": ["feasible"],
                "int": ["design", "lines_infeasible", "chargers", "charging_points", "islands", "fleet_size"],
                "category": ["fleet", "fleet_architecture", "step"]}),
            );
        }
        tables.push(serde_json::json!({"name": "network lines", "path": net.join("lines.parquet"), "hive": false,
            "bool": ["feasible"], "int": ["design", "fleet", "runs_per_train_per_day"],
            "category": ["fleet_architecture", "architecture"], "list": ["chargers_used", "islands_used"]}));
        tables
            .push(serde_json::json!({"name": "network chargers", "path": net.join("chargers.parquet"), "hive": false,
            "int": ["design", "points"], "category": ["fleet_architecture"], "list": ["lines_served"]}));
        tables.push(serde_json::json!({"name": "network islands", "path": net.join("islands.parquet"), "hive": false,
            "int": ["design"], "category": ["fleet_architecture"], "list": ["lines_served"]}));
        let o = std::process::Command::new(&python)
            .arg(root().join("tests/readers/readme_snippets.py"))
            .arg(root().join("README.md"))
            .current_dir(&analyst)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        println!("{text}");
        assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    }
    let spec = serde_json::json!({
        "tables": tables,
        "csv": [{"csv": sim.join("timeseries.csv"), "parquet": sim.join("timeseries.parquet")}],
    });
    let o = std::process::Command::new(&python)
        .arg(root().join("tests/readers/read_tables.py"))
        .arg(spec.to_string())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    println!("{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(dir).unwrap();
}
