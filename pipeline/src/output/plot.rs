//! `profile.svg` — the paper's Figure 9 for the whole line: speed and speed limit over
//! distance, wheel power below, then the power modules' power and the storages' SOC — and what
//! every plot shares (ticks, labels, the architectures' colours; the Pareto plot is
//! `pareto.rs`).
//!
//! Hand-written SVG rather than a plotting crate: the output is byte-identical run to run and
//! needs no font files, and the few things a reader needs are done here once — round ticks in
//! 1-2-5 steps ([`nice_ticks`]), axis titles in words with units, km ticks on distance axes, a
//! zero line on power axes, legends outside the data, labels never cut, colours fixed per
//! architecture in catalogue order ([`PALETTE`]).

use std::fmt::Write;

use ddm::{RunResult, Track};

const W: f64 = 1400.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const PANEL_GAP: f64 = 40.0;
/// Line colours of the profile's panels.
const COLORS: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"];

struct Panel<'a> {
    title: &'a str,
    unit: &'a str,
    height: f64,
    lines: Vec<(String, &'a [f64], &'a str)>,
}

/// Fixed colours per architecture, in catalogue order: the same in every plot.
pub const PALETTE: [&str; 12] = [
    "#7f3b08", "#b35806", "#e08214", "#fdb863", "#8073ac", "#1b7837", "#2166ac", "#67a9cf", "#d6604d", "#542788",
    "#4d4d4d", "#01665e",
];

/// An architecture's colour: its place in the catalogue.
pub fn color_of(catalog: &crate::design::catalog::ArchitectureCatalog, id: &str) -> &'static str {
    catalog.architectures.iter().position(|a| a.id == id).map_or("#999999", |i| PALETTE[i % PALETTE.len()])
}

/// Round ticks covering [lo, hi]: a step of 1, 2 or 5 × 10ⁿ giving about `target` intervals;
/// returns the ticks (the first ≤ lo, the last ≥ hi) and the step.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    let (lo, hi) =
        if hi - lo > 1e-12 && lo.is_finite() && hi.is_finite() { (lo, hi) } else { (lo.min(0.0), lo.max(0.0) + 1.0) };
    let raw = (hi - lo) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step =
        [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * magnitude).find(|s| *s >= raw * 0.999).unwrap_or(10.0 * magnitude);
    let first = (lo / step).floor() as i64;
    let last = (hi / step).ceil() as i64;
    ((first..=last).map(|k| k as f64 * step).collect(), step)
}

/// A tick label with as many decimals as the step needs (0.5 → "0.5", 20 → "20").
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-step.log10()).ceil() as usize };
    let t = format!("{v:.decimals$}");
    if t.starts_with('-') && t.trim_start_matches(['-', '0', '.']).is_empty() { t[1..].to_string() } else { t }
}

fn data_range(lines: &[(String, &[f64], &str)]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, v, _) in lines {
        for &x in v.iter() {
            if x.is_finite() {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    (lo.min(0.0), hi.max(0.0))
}

/// `x,y` with one decimal each, as `{:.1}` writes them but rounded half away from zero (a
/// tenth of a pixel either way): `format!`'s exact decimal expansion was most of a
/// `torpa simulate`'s plotting time.
fn point(d: &mut String, x: f64, y: f64) {
    tenths(d, x);
    d.push(',');
    tenths(d, y);
}

fn tenths(d: &mut String, v: f64) {
    let t = (v * 10.0).round();
    if !(t.abs() < 1e15) {
        let _ = write!(d, "{v:.1}");
        return;
    }
    let t = t as i64;
    if t < 0 {
        d.push('-');
    }
    let a = t.unsigned_abs();
    d.push_str(itoa::Buffer::new().format(a / 10));
    d.push('.');
    d.push(char::from(b'0' + (a % 10) as u8));
}

/// Downsample a polyline to at most ~2 points per pixel column, keeping extremes.
fn path(xs: &[f64], ys: &[f64], x: impl Fn(f64) -> f64, y: impl Fn(f64) -> f64) -> String {
    let mut d = String::new();
    let mut last_px = f64::NEG_INFINITY;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, (&a, &b)) in xs.iter().zip(ys).enumerate() {
        let px = x(a).round();
        lo = lo.min(b);
        hi = hi.max(b);
        if px > last_px || i + 1 == xs.len() {
            let cmd = if d.is_empty() { 'M' } else { 'L' };
            if hi > lo && cmd == 'L' {
                for v in [lo, hi] {
                    d.push('L');
                    point(&mut d, px, y(v));
                }
            }
            d.push(cmd);
            point(&mut d, px, y(b));
            last_px = px;
            lo = f64::INFINITY;
            hi = f64::NEG_INFINITY;
        }
    }
    d
}

pub fn render(track: &Track, r: &RunResult) -> String {
    let s = r.series.as_ref().expect("recorded run");
    let km: Vec<f64> = s.s_m.iter().map(|m| m / 1e3).collect();
    let v: Vec<f64> = s.v_mps.iter().map(|x| x * 3.6).collect();
    let lim: Vec<f64> = s.v_limit_mps.iter().map(|x| x * 3.6).collect();
    let p: Vec<f64> = s.p_wheel_w.iter().map(|x| x / 1e3).collect();
    let mut panels = vec![
        Panel {
            title: "Speed",
            unit: "km/h",
            height: 260.0,
            lines: vec![("speed limit".into(), &lim[..], "#999999"), ("speed".into(), &v[..], COLORS[0])],
        },
        Panel {
            title: "Power at the wheel",
            unit: "kW",
            height: 180.0,
            lines: vec![("wheel".into(), &p[..], COLORS[1])],
        },
    ];
    let module_power: Vec<&ddm::power::Column> =
        s.modules.iter().filter(|c| c.name.ends_with("_power_kw") && !c.name.contains("fuel_power")).collect();
    if !module_power.is_empty() {
        panels.push(Panel {
            title: "Power of the modules",
            unit: "kW",
            height: 200.0,
            lines: module_power
                .iter()
                .enumerate()
                .map(|(i, c)| (c.name.trim_end_matches("_power_kw").to_string(), &c.values[..], COLORS[(i + 2) % 8]))
                .collect(),
        });
    }
    let socs: Vec<&ddm::power::Column> = s.modules.iter().filter(|c| c.name.ends_with("_soc")).collect();
    if !socs.is_empty() {
        panels.push(Panel {
            title: "State of charge",
            unit: "0 … 1",
            height: 140.0,
            lines: socs.iter().enumerate().map(|(i, c)| (c.name.clone(), &c.values[..], COLORS[(i + 3) % 8])).collect(),
        });
    }
    let total_km = km.last().copied().unwrap_or(1.0).max(1e-3);
    let names: Vec<String> = std::iter::once(track.sections.first().map(|s| s.from.clone()).unwrap_or_default())
        .chain(track.sections.iter().map(|s| s.to.clone()))
        .map(|id| track.station(&id).map_or(id.clone(), |s| s.name.clone()))
        .collect();
    // Station names stand vertically below the km ticks, so none is cut: room for the longest.
    let longest = names.iter().map(|n| n.chars().count()).max().unwrap_or(0) as f64;
    let below = 30.0 + 5.6 * longest + 24.0;
    let height: f64 = 60.0 + panels.iter().map(|p| p.height + PANEL_GAP).sum::<f64>() + below;
    let x = |k: f64| LEFT + (W - LEFT - RIGHT) * k / total_km;
    let (km_ticks, km_step) = nice_ticks(0.0, total_km, 12);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{height}" viewBox="0 0 {W} {height}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<text x="{LEFT}" y="22" font-size="15">{} — {} — strategy {} — {:.1} km, {:.0} s running</text>"#,
        xml_escape(&track.name),
        xml_escape(&r.vehicle_id),
        r.strategy.name(),
        total_km,
        r.running_time_s()
    );
    let mut top = 50.0;
    for panel in &panels {
        let (lo, hi) = data_range(&panel.lines);
        let (ticks, step) = nice_ticks(lo, hi, 4);
        let (lo, hi) = (ticks[0], ticks[ticks.len() - 1]);
        let h = panel.height;
        let y = |val: f64| top + h - h * (val - lo) / (hi - lo);
        // The legend sits above the panel, outside the data.
        for (i, (name, _, color)) in panel.lines.iter().enumerate() {
            let lx = LEFT + 160.0 * i as f64;
            let _ = writeln!(
                out,
                r#"<line x1="{lx}" x2="{}" y1="{}" y2="{}" stroke="{color}" stroke-width="2"/><text x="{}" y="{}">{}</text>"#,
                lx + 18.0,
                top - 8.0,
                top - 8.0,
                lx + 22.0,
                top - 4.0,
                xml_escape(name)
            );
        }
        let _ = writeln!(
            out,
            r##"<rect x="{LEFT}" y="{top}" width="{}" height="{h}" fill="none" stroke="#444"/>"##,
            W - LEFT - RIGHT
        );
        for &val in &ticks {
            let yy = y(val);
            let stroke = if val == 0.0 && lo < 0.0 { "#555" } else { "#eee" };
            let _ = writeln!(
                out,
                r##"<line x1="{LEFT}" x2="{}" y1="{yy:.1}" y2="{yy:.1}" stroke="{stroke}"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
                W - RIGHT,
                LEFT - 4.0,
                yy + 4.0,
                tick_label(val, step)
            );
        }
        for &k in km_ticks.iter().filter(|k| **k <= total_km + 1e-9) {
            let _ = writeln!(
                out,
                r##"<line x1="{0:.1}" x2="{0:.1}" y1="{top}" y2="{1}" stroke="#f2f2f2"/>"##,
                x(k),
                top + h
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="14" y="{:.1}" transform="rotate(-90 14 {:.1})" text-anchor="middle">{} ({})</text>"#,
            top + h / 2.0,
            top + h / 2.0,
            panel.title,
            panel.unit
        );
        for (_, ys, color) in &panel.lines {
            let _ =
                writeln!(out, r#"<path d="{}" fill="none" stroke="{color}" stroke-width="1.2"/>"#, path(&km, ys, x, y));
        }
        top += h + PANEL_GAP;
    }
    let bottom = top - PANEL_GAP;
    // km ticks along the bottom axis.
    for &k in km_ticks.iter().filter(|k| **k <= total_km + 1e-9) {
        let _ = writeln!(
            out,
            r##"<line x1="{0:.1}" x2="{0:.1}" y1="{bottom}" y2="{1}" stroke="#444"/><text x="{0:.1}" y="{2}" text-anchor="middle">{3}</text>"##,
            x(k),
            bottom + 5.0,
            bottom + 17.0,
            tick_label(k, km_step)
        );
    }
    // Stations: a dashed line through the panels and the name standing below the ticks.
    let mut pos = 0.0;
    station_mark(&mut out, x(0.0), bottom, &names[0]);
    for (i, sec) in track.sections.iter().enumerate() {
        pos += sec.length_m() / 1e3;
        station_mark(&mut out, x(pos), bottom, &names[i + 1]);
    }
    let _ = writeln!(out, r#"<text x="{}" y="{}" text-anchor="middle">Distance (km)</text>"#, W / 2.0, height - 8.0);
    out.push_str("</svg>\n");
    out
}

fn station_mark(out: &mut String, x: f64, bottom: f64, name: &str) {
    let ty = bottom + 26.0;
    let _ = writeln!(
        out,
        r##"<line x1="{x:.1}" x2="{x:.1}" y1="50" y2="{bottom}" stroke="#bbb" stroke-dasharray="2,3"/><text x="{x:.1}" y="{ty}" transform="rotate(90 {x:.1} {ty})" font-size="9" dominant-baseline="middle">{}</text>"##,
        xml_escape(name)
    );
}

pub fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// An objective's axis title in words, with its unit.
pub fn objective_title(name: &str) -> String {
    match name {
        "lcc_eur_per_km" => "Life-cycle cost (€ per train-km)".into(),
        "co2_wtw_kg_per_km" => "CO₂ well-to-wheel (kg per train-km)".into(),
        "co2_ttw_kg_per_km" => "CO₂ tank-to-wheel (kg per train-km)".into(),
        "energy_cost_eur_per_km" => "Energy cost (€ per train-km)".into(),
        "energy_kwh_per_km" => "Energy (kWh per train-km)".into(),
        "mass_t" => "Vehicle mass (t)".into(),
        "volume_m3" => "Propulsion volume (m³)".into(),
        other => other.replace('_', " "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        // By hand: 57.8 … 116 in about 6 steps: step 10, from 50 to 120.
        let (t, step) = nice_ticks(57.8, 116.0, 6);
        assert_eq!(step, 10.0);
        assert_eq!((t[0], *t.last().unwrap()), (50.0, 120.0));
        // −643 … 901: the raw step 257 lies between 2 × 100 and 5 × 100, so 500.
        let (t, step) = nice_ticks(-643.0, 901.0, 6);
        assert_eq!(step, 500.0);
        assert_eq!((t[0], *t.last().unwrap()), (-1000.0, 1000.0));
        assert!(t.contains(&0.0), "a zero line for powers");
        let (_, step) = nice_ticks(0.0, 129.7, 12);
        assert_eq!(step, 20.0);
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(20.0, 20.0), "20");
        assert_eq!(tick_label(-0.0, 0.2), "0.0");
        assert_eq!(tick_label(1.25, 0.05), "1.25");
    }

    #[test]
    fn a_point_is_written_with_one_decimal_as_format_does() {
        // Against `{:.1}` where the decimal is not a tie; a tie goes away from zero.
        for v in [0.0, 7.0, 12.34, 99.96, -3.21, 1379.99, 250.049, 0.05 + 1e-9] {
            let mut d = String::new();
            tenths(&mut d, v);
            assert_eq!(d, format!("{v:.1}"), "{v}");
        }
        let mut d = String::new();
        point(&mut d, 0.25, -0.04);
        assert_eq!(d, "0.3,0.0");
        let mut d = String::new();
        tenths(&mut d, f64::NAN);
        assert_eq!(d, "NaN");
    }
}
