//! The time series as Parquet (polars) and CSV, one row per step, unit-suffixed columns.

use ddm::sim::Timeseries;
use polars::prelude::*;

use std::borrow::Cow;

/// Named numeric columns in output order (the driving state is added separately); the
/// recorded ones borrowed, the converted ones (km/h, kW) computed.
fn numeric_columns(s: &Timeseries) -> Vec<(String, Cow<'_, [f64]>)> {
    let kmh = |v: &[f64]| Cow::Owned(v.iter().map(|x| x * 3.6).collect::<Vec<f64>>());
    let kw = |v: &[f64]| Cow::Owned(v.iter().map(|x| x / 1e3).collect::<Vec<f64>>());
    fn b(v: &[f64]) -> Cow<'_, [f64]> {
        Cow::Borrowed(v)
    }
    let mut cols = vec![
        ("t_s".to_string(), b(&s.t_s)),
        ("s_m".to_string(), b(&s.s_m)),
        ("v_mps".to_string(), b(&s.v_mps)),
        ("v_kmh".to_string(), kmh(&s.v_mps)),
        ("v_limit_kmh".to_string(), kmh(&s.v_limit_mps)),
        ("a_mps2".to_string(), b(&s.a_mps2)),
        ("f_traction_n".to_string(), b(&s.f_traction_n)),
        ("f_brake_n".to_string(), b(&s.f_brake_n)),
        ("f_gradient_n".to_string(), b(&s.f_gradient_n)),
        ("f_rolling_n".to_string(), b(&s.f_rolling_n)),
        ("f_bearing_n".to_string(), b(&s.f_bearing_n)),
        ("f_drag_n".to_string(), b(&s.f_drag_n)),
        ("f_curve_n".to_string(), b(&s.f_curve_n)),
        ("p_wheel_kw".to_string(), kw(&s.p_wheel_w)),
    ];
    for c in &s.modules {
        if c.values.len() == s.len() {
            cols.push((c.name.clone(), b(&c.values)));
        }
    }
    cols
}

/// Module columns that are flags (the engine running): 0/1 in the history, booleans here.
fn is_flag(name: &str) -> bool {
    name.ends_with("_on")
}

/// The driving states' names, the categories of `state`.
const STATES: [&str; 5] = ["standstill", "accelerate", "cruise", "coast", "brake"];

pub fn parquet_bytes(s: &Timeseries) -> anyhow::Result<Vec<u8>> {
    let mut columns: Vec<Column> = Vec::new();
    for (name, values) in numeric_columns(s) {
        if is_flag(&name) {
            columns.push(Column::new(name.as_str().into(), values.iter().map(|v| *v > 0.5).collect::<Vec<bool>>()));
        } else {
            columns.push(Column::new(name.as_str().into(), values.into_owned()));
        }
    }
    let states: Vec<&str> = s.state.iter().map(|st| st.name()).collect();
    columns.push(crate::output::parquet::enum_column("state", states, &STATES)?);
    columns.push(Column::new("section".into(), s.section.clone()));
    let mut df = anyhow::Context::context(DataFrame::new(s.len(), columns), "building the time-series table")?;
    crate::output::parquet::encode_fast(&mut df, "timeseries")
}

/// A float with its decimal point ("5.0", "0.25", "1e-7"): the shortest text that reads back
/// as the same number (ryu), written into `buf`.
fn float<'a>(v: f64, buf: &'a mut ryu::Buffer) -> &'a str {
    if v.is_finite() {
        buf.format_finite(v)
    } else if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// The same columns as the Parquet file: floats with a decimal point (the shortest text that
/// reads back as the same number), flags as `true`/`false`, the state by name.
pub fn csv_bytes(s: &Timeseries) -> anyhow::Result<Vec<u8>> {
    let cols = numeric_columns(s);
    // The header through the csv crate (it quotes a name that needs it); the cells, numbers
    // and state names that never need quoting, written straight into the buffer.
    let mut w = csv::Writer::from_writer(Vec::with_capacity(s.len() * (cols.len() + 2) * 16));
    let header: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).chain(["state", "section"]).collect();
    w.write_record(&header)?;
    let mut out = w.into_inner().map_err(|e| anyhow::anyhow!("encoding the CSV: {e}"))?;
    let flags: Vec<bool> = cols.iter().map(|(n, _)| is_flag(n)).collect();
    let (mut buf, mut int) = (ryu::Buffer::new(), itoa::Buffer::new());
    for i in 0..s.len() {
        for ((_, v), flag) in cols.iter().zip(&flags) {
            let cell = if *flag { if v[i] > 0.5 { "true" } else { "false" } } else { float(v[i], &mut buf) };
            out.extend_from_slice(cell.as_bytes());
            out.push(b',');
        }
        out.extend_from_slice(s.state[i].name().as_bytes());
        out.push(b',');
        out.extend_from_slice(int.format(s.section[i]).as_bytes());
        out.push(b'\n');
    }
    Ok(out)
}
