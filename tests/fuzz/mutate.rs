//! The mutation engine and harness of the fuzz suites (issue 14), shared by `ddm`'s and `torpa`'s tests
//! (each includes this file): edits of a file's text that a careless or hostile writer makes —
//! odd values where numbers belong, removed keys, cut files, inserted snippets, doubled
//! lines — and where the values of XML, TOML and CSV files are. A proptest `Strategy` of
//! edits drives it.

#![allow(dead_code)] // each suite uses its part

use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// Cases per target (`TORPA_FUZZ_CASES`, else `default`) and the seed (`TORPA_FUZZ_SEED`, else
/// a fixed one, so that `make test` tries the same cases every time).
pub fn config(default: u32) -> ProptestConfig {
    let cases = std::env::var("TORPA_FUZZ_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(default);
    let seed = std::env::var("TORPA_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(20_261_216);
    ProptestConfig {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 200,
        ..ProptestConfig::default()
    }
}

/// Time limit of one case: a hang is a failure, not a stuck test.
pub const CASE_LIMIT: Duration = Duration::from_secs(20);

/// The memory a fuzzed process may ever hold, bytes: what `ddm` refuses a run above (its
/// 4 GB record budget) — a case whose reading or run allocates past it fails.
pub const MEMORY_BUDGET: u64 = 4 << 30;

/// The process's peak resident memory so far (`VmHWM`), bytes; 0 where `/proc` is absent.
pub fn peak_memory() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(str::to_string))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|kb| kb.parse::<u64>().ok()))
        .map_or(0, |kb| kb * 1024)
}

/// Run `f` on a thread of its own and wait at most [`CASE_LIMIT`] for it; then the process
/// must still be within [`MEMORY_BUDGET`].
pub fn within_limit<T: Send + 'static>(what: String, f: impl FnOnce() -> T + Send + 'static) -> T {
    let v = run_within_limit(&what, f);
    let peak = peak_memory();
    assert!(peak <= MEMORY_BUDGET, "{what}: the process peaked at {} MB, above the budget", peak >> 20);
    v
}

fn run_within_limit<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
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
pub const ODD: [&str; 24] = [
    "-1", "0", "-0", "NaN", "nan", "inf", "-inf", "1e308", "-1e308", "1e-300", "1e9", "1e12", "1e400", "0.5", "3",
    "100000", "", " ", "x", "1,5", "0x10", "\"7\"", "true", "[]",
];

/// One edit of a file's text.
#[derive(Debug, Clone)]
pub enum Edit {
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

pub const SNIPPETS: [&str; 10] =
    ["<", "&", "\0", "]]>", "&#x1F;", "\u{feff}", "<section/>", "\"", "=", "[power.battery]\nenabled = true\n"];

pub fn edit() -> impl Strategy<Value = Edit> {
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
pub type Spans = fn(&str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)>;

/// XML attributes: `name="value"`.
pub fn attribute_spans(text: &str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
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
pub fn toml_spans(text: &str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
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

pub fn apply(text: &str, edits: &[Edit], spans: Spans) -> String {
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

/// CSV cells of the data lines (not the header): each cell, and the cell with its comma.
pub fn csv_spans(text: &str) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
    let mut out = Vec::new();
    let mut at = 0;
    for (n, line) in text.split_inclusive('\n').enumerate() {
        let body = line.trim_end_matches(['\n', '\r']);
        if n > 0 {
            let mut start = 0;
            for cell in body.split(',') {
                let end = start + cell.len();
                out.push((at + start..at + end, at + start..(at + end + 1).min(at + body.len())));
                start = end + 1;
            }
        }
        at += line.len();
    }
    out
}

/// Byte-level edits of a binary file: bytes set, the file cut, bytes inserted.
#[derive(Debug, Clone)]
pub enum ByteEdit {
    Set(f64, u8),
    Truncate(f64),
    Insert(f64, Vec<u8>),
}

pub fn byte_edit() -> impl Strategy<Value = ByteEdit> {
    prop_oneof![
        3 => (0.0..1.0f64, any::<u8>()).prop_map(|(f, b)| ByteEdit::Set(f, b)),
        1 => (0.0..1.0f64).prop_map(ByteEdit::Truncate),
        1 => (0.0..1.0f64, prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(f, b)| ByteEdit::Insert(f, b)),
    ]
}

pub fn apply_bytes(bytes: &[u8], edits: &[ByteEdit]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for e in edits {
        let at = |f: f64, len: usize| ((len as f64) * f) as usize;
        match e {
            ByteEdit::Set(f, v) if !b.is_empty() => {
                let k = at(*f, b.len()).min(b.len() - 1);
                b[k] = *v;
            }
            ByteEdit::Truncate(f) => b.truncate(at(*f, b.len())),
            ByteEdit::Insert(f, v) => {
                let k = at(*f, b.len());
                b.splice(k..k, v.iter().copied());
            }
            _ => {}
        }
    }
    b
}
