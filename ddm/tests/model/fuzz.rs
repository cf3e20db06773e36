//! Fuzzing on stable Rust (issue 14): structured mutations of the track XML and the vehicle
//! TOML, driven by proptest. Whatever a mutation makes of a file, reading it and driving it
//! must end in a result or a clear error: never a panic or an abort, never a run past its time
//! limit, never a NaN or an infinity in a result or an error message.
//!
//! `make test` runs a few hundred cases of each with a fixed seed (the same cases every time);
//! `make fuzz SECS=…` runs them with fresh seeds and many cases until the time is up
//! (`TORPA_FUZZ_CASES`, `TORPA_FUZZ_SEED`).

use proptest::prelude::*;

use crate::common::*;

#[path = "../../../tests/fuzz/mutate.rs"]
mod mutate;
use mutate::{Edit, apply, attribute_spans, config, edit, toml_spans, within_limit};

/// A result's numbers, all of them (not the time series): Debug prints every field, a
/// number as `NaN`, `inf` or `-inf` right after `: `, `(`, `[` or `, ` (text is quoted).
fn assert_finite(what: &str, r: &ddm::RunResult) {
    let mut r = r.clone();
    r.series = None;
    let text = format!("{r:?}");
    if let Some(k) = odd_number(&text) {
        let from = text[..k].char_indices().rev().nth(120).map_or(0, |(i, _)| i);
        panic!("{what}: a result holds NaN or inf: …{}…", &text[from..(k + 10).min(text.len())]);
    }
}

/// Where `text` (Debug output) holds a number that is NaN or infinite.
fn odd_number(text: &str) -> Option<usize> {
    ["NaN", "inf", "-inf"].iter().flat_map(|n| [": ", "(", "[", ", "].map(|p| format!("{p}{n}"))).find_map(|pat| {
        text.match_indices(&pat).map(|(k, _)| k).find(|&k| {
            let end = k + pat.len();
            !text[end..].starts_with(|c: char| c.is_alphanumeric() || c == '_')
        })
    })
}

/// An error must say what is wrong in numbers that mean something: a NaN or an infinity in it
/// is allowed only when the file itself holds one (quoted back as the bad value).
fn assert_clear(what: &str, input: &str, message: &str) {
    let lower = input.to_ascii_lowercase();
    let input_odd = lower.contains("nan") || lower.contains("inf") || lower.contains("e400") || lower.contains("e308");
    let odd =
        message.contains("NaN") || message.contains("inf ") || message.contains(" inf") || message.ends_with("inf");
    assert!(input_odd || !odd, "{what}: an error message with NaN/inf: {message}");
    assert!(!message.trim().is_empty(), "{what}: an empty error message");
}

/// The first three sections of the validation line, with track times: small enough for
/// hundreds of runs, and every strategy can drive it.
fn short_track() -> ddm::track::Track {
    let mut t = ulm_track();
    t.sections.truncate(3);
    t
}

fn drive(what: &str, track: &ddm::track::Track, vehicle: &ddm::Vehicle) {
    for strategy in [ddm::Strategy::MinimumTime, ddm::Strategy::ConstantSpeed] {
        match ddm::simulate(track, vehicle, strategy, &ddm::SimOptions::default()) {
            Ok(r) => assert_finite(what, &r),
            // A run's error is about the run: its numbers are computed, never the input's NaN,
            // and they agree with what it says (a stall is a force below the resistance).
            Err(e) => {
                assert_clear(what, "", &e.to_string());
                if let ddm::RunError::Stalled { tractive_force_n, resistance_n, .. } = e {
                    assert!(tractive_force_n <= resistance_n, "{what}: {e}");
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(config(1500))]

    #[test]
    fn mutated_track_files_read_and_drive_or_fail_clearly(edits in prop::collection::vec(edit(), 1..4)) {
        let text = apply(&ddm::track::write_track_string(&short_track()), &edits, attribute_spans);
        within_limit(format!("{edits:?}"), move || {
            match ddm::track::read_track_str(&text, "fuzz.xml") {
                Ok(track) => drive("track", &track, &vehicle("vt612")),
                Err(e) => assert_clear("track", &text, &e.to_string()),
            }
        });
    }

    #[test]
    fn mutated_vehicle_files_load_and_drive_or_fail_clearly(
        which in 0usize..8,
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let names = [
            "vt612",
            "vt612-hybrid",
            "mireo-plus-h",
            "flirt-akku",
            "vt642-supercap",
            "mireo-emu",
            "s-bahn-481",
            "br218-n-wagen",
        ];
        let base = std::fs::read_to_string(root().join(format!("config/vehicles/{}.toml", names[which]))).unwrap();
        let text = apply(&base, &edits, toml_spans);
        within_limit(format!("{} {edits:?}", names[which]), move || {
            match ddm::Vehicle::from_toml(&text, "fuzz.toml") {
                Ok(v) => drive("vehicle", &short_track(), &v),
                Err(e) => assert_clear("vehicle", &text, &e.to_string()),
            }
        });
    }
}

#[test]
fn the_mutations_reach_what_they_aim_at() {
    // A fuzzer whose edits never land tests nothing: each kind changes the text as meant.
    let xml = "<a x=\"1\" y_z=\"2\"/>\n<b/>\n";
    assert_eq!(attribute_spans(xml).len(), 2);
    assert_eq!(apply(xml, &[Edit::Value(1, 3)], attribute_spans), "<a x=\"1\" y_z=\"NaN\"/>\n<b/>\n");
    assert_eq!(apply(xml, &[Edit::Remove(0)], attribute_spans), "<a y_z=\"2\"/>\n<b/>\n");
    assert_eq!(apply(xml, &[Edit::Repeat(1)], attribute_spans), "<a x=\"1\" y_z=\"2\"/>\n<b/>\n<b/>\n");
    let toml = "[power.diesel]\nmax_power_kw = 1120.0\n# note = 3\n";
    assert_eq!(toml_spans(toml).len(), 1);
    assert_eq!(apply(toml, &[Edit::Value(0, 0)], toml_spans), "[power.diesel]\nmax_power_kw = -1\n# note = 3\n");
    // And a valid file drives without NaN: the check itself can pass.
    drive("unmutated", &short_track(), &vehicle("vt612"));
}
