//! Fuzzing on stable Rust (issue 14): structured mutations of the track XML and the vehicle
//! TOML, driven by proptest. Whatever a mutation makes of a file, reading it and driving it
//! must end in a result or a clear error: never a panic or an abort, never a run past its time
//! limit, never a NaN or an infinity in a result or an error message.
//!
//! `make test` runs a few hundred cases of each with a fixed seed (the same cases every time);
//! `make fuzz SECS=…` runs them with fresh seeds and many cases until the time is up
//! (`TORPA_FUZZ_CASES`, `TORPA_FUZZ_SEED`).

use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use crate::common::*;

/// Cases per target (`TORPA_FUZZ_CASES`, else `default`) and the seed (`TORPA_FUZZ_SEED`, else
/// a fixed one, so that `make test` tries the same cases every time).
pub fn config(default: u32) -> ProptestConfig {
    let cases = std::env::var("TORPA_FUZZ_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(default);
    let seed = std::env::var("TORPA_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x746f_7270_61);
    ProptestConfig {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 200,
        ..ProptestConfig::default()
    }
}

/// Time limit of one case: a hang is a failure, not a stuck test.
const CASE_LIMIT: Duration = Duration::from_secs(20);

/// Run `f` on a thread of its own and wait at most [`CASE_LIMIT`] for it.
fn within_limit<T: Send + 'static>(what: String, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
    });
    match rx.recv_timeout(CASE_LIMIT) {
        Ok(Ok(v)) => v,
        Ok(Err(panic)) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("{what}: panicked: {msg}")
        }
        Err(_) => panic!("{what}: still running after {CASE_LIMIT:?}"),
    }
}

/// Values a careless or hostile file holds where a number belongs.
const ODD: [&str; 24] = [
    "-1", "0", "-0", "NaN", "nan", "inf", "-inf", "1e308", "-1e308", "1e-300", "1e9", "1e12", "1e400", "0.5", "3",
    "100000", "", " ", "x", "1,5", "0x10", "\"7\"", "true", "[]",
];

/// One edit of a file's text.
#[derive(Debug, Clone)]
enum Edit {
    /// The i-th value (modulo their count) set to `ODD[j]`, or to a random number.
    Value(usize, usize),
    Number(usize, f64),
    /// The i-th value's key and value removed (an attribute, a TOML line).
    Remove(usize),
    /// The text cut at a fraction of its length.
    Truncate(f64),
    /// A snippet inserted at a fraction of the length.
    Insert(f64, usize),
    /// The i-th line doubled.
    Repeat(usize),
}

const SNIPPETS: [&str; 10] =
    ["<", "&", "\0", "]]>", "&#x1F;", "\u{feff}", "<section/>", "\"", "=", "[power.battery]\nenabled = true\n"];

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (any::<usize>(), 0..ODD.len()).prop_map(|(i, j)| Edit::Value(i, j)),
        3 => (any::<usize>(), prop_oneof![-1e6..1e6f64, -10.0..10.0f64, any::<f64>()]).prop_map(|(i, v)| Edit::Number(i, v)),
        2 => any::<usize>().prop_map(Edit::Remove),
        1 => (0.0..1.0f64).prop_map(Edit::Truncate),
        1 => (0.0..1.0f64, 0..SNIPPETS.len()).prop_map(|(f, k)| Edit::Insert(f, k)),
        1 => any::<usize>().prop_map(Edit::Repeat),
    ]
}

/// Where the values are: byte ranges of each value and of its whole `key=value` item.
type Spans = fn(&str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)>;

/// XML attributes: `name="value"`.
fn attribute_spans(text: &str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(k) = text[i..].find("=\"").map(|k| k + i) {
        let start = k + 2;
        let Some(end) = text[start..].find('"').map(|e| e + start) else { break };
        let mut key = k;
        while key > 0 && (b[key - 1].is_ascii_alphanumeric() || b[key - 1] == b'_') {
            key -= 1;
        }
        out.push((start..end, key.saturating_sub(1)..end + 1));
        i = end + 1;
    }
    out
}

/// TOML `key = value` lines (not tables).
fn toml_spans(text: &str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
    let mut out = Vec::new();
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if let Some(eq) = line.find(" = ")
            && !t.starts_with('#')
            && !t.starts_with('[')
        {
            let value_end = line.trim_end_matches(['\n', '\r']).len();
            out.push((at + eq + 3..at + value_end, at..at + line.len()));
        }
        at += line.len();
    }
    out
}

fn apply(text: &str, edits: &[Edit], spans: Spans) -> String {
    let mut t = text.to_string();
    let floor = |t: &str, f: f64| {
        let mut k = ((t.len() as f64) * f) as usize;
        while !t.is_char_boundary(k) {
            k -= 1;
        }
        k
    };
    for e in edits {
        let s = spans(&t);
        match *e {
            Edit::Value(i, j) if !s.is_empty() => t.replace_range(s[i % s.len()].0.clone(), ODD[j]),
            Edit::Number(i, v) if !s.is_empty() => t.replace_range(s[i % s.len()].0.clone(), &format!("{v}")),
            Edit::Remove(i) if !s.is_empty() => t.replace_range(s[i % s.len()].1.clone(), ""),
            Edit::Truncate(f) => t.truncate(floor(&t, f)),
            Edit::Insert(f, k) => {
                let at = floor(&t, f);
                t.insert_str(at, SNIPPETS[k]);
            }
            Edit::Repeat(i) => {
                let lines: Vec<&str> = t.split_inclusive('\n').collect();
                if !lines.is_empty() {
                    let k = i % lines.len();
                    let mut out: String = lines[..=k].concat();
                    out.push_str(lines[k]);
                    out.push_str(&lines[k + 1..].concat());
                    t = out;
                }
            }
            _ => {}
        }
    }
    t
}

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
            // A run's error is about the run: its numbers are computed, never the input's NaN.
            Err(e) => assert_clear(what, "", &e.to_string()),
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
        which in 0usize..7,
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let names = ["vt612", "vt612-hybrid", "mireo-plus-h", "flirt-akku", "vt642-supercap", "mireo-emu", "s-bahn-481"];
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
