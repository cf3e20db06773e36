//! The time series as Parquet (polars) and CSV, one row per step, unit-suffixed columns.

use ddm::sim::Timeseries;
use polars::prelude::*;

/// Named numeric columns in output order (the driving state is added separately).
fn numeric_columns(s: &Timeseries) -> Vec<(String, Vec<f64>)> {
    let kmh = |v: &[f64]| v.iter().map(|x| x * 3.6).collect::<Vec<f64>>();
    let kw = |v: &[f64]| v.iter().map(|x| x / 1e3).collect::<Vec<f64>>();
    let mut cols = vec![
        ("t_s".to_string(), s.t_s.clone()),
        ("s_m".to_string(), s.s_m.clone()),
        ("v_mps".to_string(), s.v_mps.clone()),
        ("v_kmh".to_string(), kmh(&s.v_mps)),
        ("v_limit_kmh".to_string(), kmh(&s.v_limit_mps)),
        ("a_mps2".to_string(), s.a_mps2.clone()),
        ("f_traction_n".to_string(), s.f_traction_n.clone()),
        ("f_brake_n".to_string(), s.f_brake_n.clone()),
        ("f_gradient_n".to_string(), s.f_gradient_n.clone()),
        ("f_rolling_n".to_string(), s.f_rolling_n.clone()),
        ("f_bearing_n".to_string(), s.f_bearing_n.clone()),
        ("f_drag_n".to_string(), s.f_drag_n.clone()),
        ("f_curve_n".to_string(), s.f_curve_n.clone()),
        ("p_wheel_kw".to_string(), kw(&s.p_wheel_w)),
    ];
    for c in &s.modules {
        if c.values.len() == s.len() {
            cols.push((c.name.clone(), c.values.clone()));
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
            columns.push(Column::new(name.as_str().into(), values));
        }
    }
    let states: Vec<&str> = s.state.iter().map(|st| st.name()).collect();
    columns.push(crate::output::parquet::enum_column("state", states, &STATES)?);
    columns.push(Column::new("section".into(), s.section.clone()));
    let mut df = anyhow::Context::context(DataFrame::new(s.len(), columns), "building the time-series table")?;
    crate::output::parquet::encode(&mut df, "timeseries")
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

/// The same columns as the Parquet file, through the `csv` crate: floats with a decimal
/// point, flags as `true`/`false`, the state by name.
pub fn csv_bytes(s: &Timeseries) -> anyhow::Result<Vec<u8>> {
    let cols = numeric_columns(s);
    let mut w = csv::Writer::from_writer(Vec::with_capacity(s.len() * cols.len() * 10));
    let header: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).chain(["state", "section"]).collect();
    w.write_record(&header)?;
    let flags: Vec<bool> = cols.iter().map(|(n, _)| is_flag(n)).collect();
    let (mut buf, mut int) = (ryu::Buffer::new(), itoa::Buffer::new());
    for i in 0..s.len() {
        for ((_, v), flag) in cols.iter().zip(&flags) {
            if *flag {
                w.write_field(if v[i] > 0.5 { "true" } else { "false" })?;
            } else {
                w.write_field(float(v[i], &mut buf))?;
            }
        }
        w.write_field(s.state[i].name())?;
        w.write_field(int.format(s.section[i]))?;
        w.write_record(None::<&[u8]>)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("encoding the CSV: {e}"))
}
