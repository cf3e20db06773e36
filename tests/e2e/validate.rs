//! `torpa validate --json` (issue 10, item 10): Tables 1 and 3 reproduced beside the paper's
//! figures. The figures asserted here are the paper's, typed in from its tables, not read
//! from the command.

use crate::torpa;

/// The paper's Table 1: (train, calculated t, source t).
const TABLE1: [(&str, f64, f64); 6] = [
    ("Regioswinger", 111.63, 116.0),
    ("Talent", 125.73, 116.0),
    ("Desiro", 72.25, 69.0),
    ("Coradia", 111.41, 119.0),
    ("LINT 54", 108.21, 98.0),
    ("LINT 81", 154.35, 138.0),
];

fn within(v: &serde_json::Value, key: &str, reference: f64, tolerance: f64, what: &str) {
    let x = v[key].as_f64().unwrap_or_else(|| panic!("{what}: no {key}"));
    let dev = (x - reference) / reference;
    assert!(dev.abs() <= tolerance, "{what} {key}: {x:.1} against {reference} ({:+.1} %)", dev * 100.0);
}

#[test]
fn validate_reproduces_table_3_in_both_columns_and_says_where_table_1_cannot_be() {
    let o = torpa(&["validate", "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on standard output");
    let stderr = String::from_utf8_lossy(&o.stderr);

    // Table 3, the DLR model's column, with the DLR's setup (the VT612, diesel-hydraulic).
    let dlr = &r["table3"]["dlr"];
    for (key, reference, tolerance) in [
        ("running_time_s", 5993.0, 0.03),
        ("propulsion_energy_kwh", 564.7, 0.10),
        ("total_energy_kwh", 971.8, 0.05),
        ("fuel_l", 248.0, 0.10),
    ] {
        within(dlr, key, reference, tolerance, "DLR column");
    }
    // The paper's own column, with the paper's setup (recuperation feeding the auxiliaries).
    let paper = &r["table3"]["torpa_paper"];
    for (key, reference, tolerance) in [
        ("running_time_s", 5896.0, 0.03),
        ("propulsion_energy_kwh", 524.0, 0.10),
        ("total_energy_kwh", 958.0, 0.05),
        ("fuel_l", 270.0, 0.10),
    ] {
        within(paper, key, reference, tolerance, "paper's column");
    }
    // Both setups drive the same train the same way: the same traction work within 1 %.
    let work = |c: &serde_json::Value| c["propulsion_energy_kwh"].as_f64().unwrap();
    assert!((work(dlr) / work(paper) - 1.0).abs() < 0.01);

    // Table 1: the paper's figures as published, ours from the mass model's closed form.
    let rows = r["table1"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    for (row, (train, paper_t, real_t)) in rows.iter().zip(TABLE1) {
        assert!(row["train"].as_str().unwrap().contains(train), "{row}");
        assert_eq!(row["paper_calculated_t"].as_f64().unwrap(), paper_t);
        assert_eq!(row["real_t"].as_f64().unwrap(), real_t);
        // The paper's error column: (calculated − source) / calculated.
        let paper_err = row["paper_error_vs_real"].as_f64().unwrap();
        assert!((paper_err - (paper_t - real_t) / paper_t).abs() < 1e-12);
    }
    // Where the paper's own model leaves fewer seats than the train has, even without any
    // propulsion: the Desiro's 72.25 t, less 2 × 22 t of cabs and 3 × 6 t of bogies, leave
    // 10.25 t, 38 seats at 268 kg.
    let desiro = &rows[2];
    assert!((desiro["paper_implied_max_seats"].as_f64().unwrap() - 10_250.0 / 268.0).abs() < 1e-9);
    assert!(desiro["within"] == false);
    // Each row says whether it holds, is outside, or cannot be reproduced, and why (issue
    // 20, item 7). The Desiro's 110 seats at 268 kg (29.48 t) are more than the 10.25 t its
    // cabs and bogies leave: no propulsion mass at all, negative, reproduces 72.25 t.
    assert_eq!(desiro["status"], "irreproducible", "{desiro}");
    assert!((desiro["paper_implied_propulsion_kg"].as_f64().unwrap() - (10_250.0 - 110.0 * 268.0)).abs() < 1e-6);
    assert!(desiro["reason"].as_str().unwrap().contains("more than the paper's"), "{desiro}");
    for row in rows {
        let status = row["status"].as_str().unwrap();
        assert!(["holds", "outside", "irreproducible"].contains(&status), "{row}");
        assert_eq!(status == "holds", row["within"] == true, "{row}");
        assert_eq!(status == "irreproducible", row["reason"].is_string(), "{row}");
    }
    for column in [dlr, paper] {
        assert_eq!(column["status"], "holds", "Table 3 is torpa's claim: it holds or is outside");
        for (_, s) in column["figure_status"].as_object().unwrap() {
            assert_eq!(s, "holds");
        }
    }
    // The paper's diesel efficiencies contradict its curve: irreproducible, with the figures.
    let e = &r["diesel_efficiency"];
    assert_eq!(e["status"], "irreproducible", "{e}");
    assert!(e["note"].as_str().unwrap().contains("contradict"), "{e}");

    // The exit code is 1 only for a figure outside its tolerance, and the message names it.
    let statuses: Vec<&serde_json::Value> =
        rows.iter().map(|t| &t["status"]).chain([&dlr["status"], &paper["status"], &e["status"]]).collect();
    let outside = statuses.iter().any(|s| *s == "outside");
    assert_eq!(o.status.success(), !outside, "{stderr}");
    if outside {
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr.contains("outside the tolerance"), "{stderr}");
    }
    // The text form prints the same tables.
    let o = torpa(&["validate"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Table 1") && text.contains("DLR model column") && text.contains("paper's own model column"));
}

/// The paper's strategy 1 (braking with the largest force P_max allows) on the validation
/// line meets Table 3's DLR figures within their tolerances too (issue 10, limits).
#[test]
fn the_papers_strategy_1_meets_the_dlr_figures() {
    let out = crate::out_dir("paper-1");
    let o = torpa(&["simulate", "--strategy", "paper-1", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["strategy"], "paper-1");
    within(&s, "running_time_s", 5993.0, 0.03, "paper-1");
    within(&s, "propulsion_energy_kwh", 564.7, 0.10, "paper-1");
    within(&s, "total_energy_kwh", 971.8, 0.05, "paper-1");
    within(&s, "fuel_l", 248.0, 0.10, "paper-1");
    // Harder braking than the service deceleration: less time braking, so less running time
    // than min-time's, with the same limits.
    let min_time = crate::out_dir("paper-1-min-time");
    let o = torpa(&["simulate", "--strategy", "min-time", "--out", min_time.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(min_time.join("summary.json")).unwrap()).unwrap();
    assert!(s["running_time_s"].as_f64().unwrap() < m["running_time_s"].as_f64().unwrap());
    std::fs::remove_dir_all(min_time).unwrap();
    let o = torpa(&["simulate", "--strategy", "paper-4", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("paper-1, paper-2, paper-3"));
    std::fs::remove_dir_all(out).unwrap();
}
