//! `profile.svg` — the paper's Figure 9 for the whole line: speed and speed limit over
//! distance, wheel power below, then the power modules' power and the storages' SOC.

use std::fmt::Write;
use std::path::Path;

use anyhow::Context;
use ddm::{RunResult, Track};

const W: f64 = 1400.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const PANEL_GAP: f64 = 40.0;
const COLORS: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"];

struct Panel<'a> {
    title: &'a str,
    unit: &'a str,
    height: f64,
    lines: Vec<(String, &'a [f64], &'a str)>,
}

fn nice_range(lines: &[(String, &[f64], &str)]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, v, _) in lines {
        for &x in v.iter() {
            if x.is_finite() {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    if !lo.is_finite() || hi - lo < 1e-9 {
        return (lo.min(0.0).max(-1.0), hi.max(1.0));
    }
    let pad = 0.05 * (hi - lo);
    (if lo >= 0.0 { 0.0 } else { lo - pad }, hi + pad)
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
                let _ = write!(d, "L{px:.1},{:.1}L{px:.1},{:.1}", y(lo), y(hi));
            }
            let _ = write!(d, "{cmd}{px:.1},{:.1}", y(b));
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
            title: "speed",
            unit: "km/h",
            height: 260.0,
            lines: vec![("speed limit".into(), &lim[..], "#999999"), ("speed".into(), &v[..], COLORS[0])],
        },
        Panel { title: "power at wheel", unit: "kW", height: 180.0, lines: vec![("wheel".into(), &p[..], COLORS[1])] },
    ];
    let module_power: Vec<&ddm::power::Column> =
        s.modules.iter().filter(|c| c.name.ends_with("_power_kw") && !c.name.contains("fuel_power")).collect();
    if !module_power.is_empty() {
        panels.push(Panel {
            title: "power modules",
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
            title: "state of charge",
            unit: "–",
            height: 140.0,
            lines: socs.iter().enumerate().map(|(i, c)| (c.name.clone(), &c.values[..], COLORS[(i + 3) % 8])).collect(),
        });
    }
    let total_km = km.last().copied().unwrap_or(1.0).max(1e-3);
    let height: f64 = 60.0 + panels.iter().map(|p| p.height + PANEL_GAP).sum::<f64>() + 40.0;
    let x = |k: f64| LEFT + (W - LEFT - RIGHT) * k / total_km;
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
        let (lo, hi) = nice_range(&panel.lines);
        let h = panel.height;
        let y = |val: f64| top + h - h * (val - lo) / (hi - lo);
        let _ = writeln!(
            out,
            r##"<rect x="{LEFT}" y="{top}" width="{}" height="{h}" fill="none" stroke="#444"/>"##,
            W - LEFT - RIGHT
        );
        for k in 0..=4 {
            let val = lo + (hi - lo) * k as f64 / 4.0;
            let yy = y(val);
            let _ = writeln!(
                out,
                r##"<line x1="{LEFT}" x2="{}" y1="{yy:.1}" y2="{yy:.1}" stroke="#eee"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
                W - RIGHT,
                LEFT - 4.0,
                yy + 4.0,
                fmt_tick(val)
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="14" y="{:.1}" transform="rotate(-90 14 {:.1})" text-anchor="middle">{} [{}]</text>"#,
            top + h / 2.0,
            top + h / 2.0,
            panel.title,
            panel.unit
        );
        for (i, (name, ys, color)) in panel.lines.iter().enumerate() {
            let _ =
                writeln!(out, r#"<path d="{}" fill="none" stroke="{color}" stroke-width="1.2"/>"#, path(&km, ys, x, y));
            let lx = LEFT + 10.0 + 150.0 * i as f64;
            let _ = writeln!(
                out,
                r#"<line x1="{lx}" x2="{}" y1="{}" y2="{}" stroke="{color}" stroke-width="2"/><text x="{}" y="{}">{}</text>"#,
                lx + 18.0,
                top + 12.0,
                top + 12.0,
                lx + 22.0,
                top + 16.0,
                xml_escape(name)
            );
        }
        top += h + PANEL_GAP;
    }
    // Stations along the bottom axis.
    let mut pos = 0.0;
    let bottom = top - PANEL_GAP;
    for (i, sec) in track.sections.iter().enumerate() {
        if i == 0 {
            station_mark(
                &mut out,
                x(0.0),
                bottom,
                &track.station(&sec.from).map_or(sec.from.clone(), |s| s.name.clone()),
            );
        }
        pos += sec.length_m() / 1e3;
        station_mark(&mut out, x(pos), bottom, &track.station(&sec.to).map_or(sec.to.clone(), |s| s.name.clone()));
    }
    let _ = writeln!(out, r#"<text x="{}" y="{}" text-anchor="middle">distance [km]</text>"#, W / 2.0, height - 6.0);
    out.push_str("</svg>\n");
    out
}

fn station_mark(out: &mut String, x: f64, bottom: f64, name: &str) {
    let _ = writeln!(
        out,
        r##"<line x1="{x:.1}" x2="{x:.1}" y1="50" y2="{bottom}" stroke="#bbb" stroke-dasharray="2,3"/><text x="{x:.1}" y="{}" transform="rotate(35 {x:.1} {})" font-size="9">{}</text>"##,
        bottom + 12.0,
        bottom + 12.0,
        xml_escape(name)
    );
}

fn fmt_tick(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

pub fn write_profile(track: &Track, r: &RunResult, path: &Path) -> anyhow::Result<()> {
    let svg = render(track, r);
    ddm::atomic::write(path, svg.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// The Pareto front of one track: every feasible design evaluated (grey) and the front,
/// coloured by architecture, over the first two objectives.
pub fn write_pareto(
    space: &crate::design::framework::DesignSpace,
    objectives: &[String],
    designs: &[crate::optimize::DesignRow],
    front: &[crate::optimize::DesignRow],
    path: &Path,
) -> anyhow::Result<()> {
    let (w, h, left, bottom, top, right) = (1100.0, 610.0, 80.0, 60.0, 50.0, 400.0);
    let feasible: Vec<&optim::Individual> = designs
        .iter()
        .map(|r| &r.individual)
        .filter(|i| i.feasible() && i.eval.objectives.iter().all(|f| f.is_finite()))
        .collect();
    let all: Vec<&optim::Individual> = feasible.iter().copied().chain(front.iter().map(|r| &r.individual)).collect();
    let range = |k: usize| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in &all {
            lo = lo.min(i.eval.objectives[k]);
            hi = hi.max(i.eval.objectives[k]);
        }
        if !lo.is_finite() || hi - lo < 1e-12 {
            (lo.min(0.0), lo.max(0.0) + 1.0)
        } else {
            (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
        }
    };
    let ((x0, x1), (y0, y1)) = (range(0), range(1));
    let x = |v: f64| left + (w - left - right) * (v - x0) / (x1 - x0);
    let y = |v: f64| h - bottom - (h - top - bottom) * (v - y0) / (y1 - y0);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<text x="{left}" y="20" font-size="14">{}</text><text x="{left}" y="36">Pareto front: {} designs evaluated, {} non-dominated over {} objectives (the first two shown)</text>"#,
        xml_escape(&space.track.name),
        designs.len(),
        front.len(),
        objectives.len()
    );
    let _ = writeln!(
        out,
        r##"<rect x="{left}" y="{top}" width="{}" height="{}" fill="none" stroke="#444"/>"##,
        w - left - right,
        h - top - bottom
    );
    for k in 0..=4 {
        let (vx, vy) = (x0 + (x1 - x0) * k as f64 / 4.0, y0 + (y1 - y0) * k as f64 / 4.0);
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#,
            x(vx),
            h - bottom + 16.0,
            fmt_tick(vx)
        );
        let _ = writeln!(
            out,
            r#"<text x="{}" y="{:.1}" text-anchor="end">{}</text>"#,
            left - 4.0,
            y(vy) + 4.0,
            fmt_tick(vy)
        );
    }
    let _ = writeln!(
        out,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        left + (w - left - right) / 2.0,
        h - 16.0,
        xml_escape(&objectives[0])
    );
    let _ = writeln!(
        out,
        r#"<text x="16" y="{0}" transform="rotate(-90 16 {0})" text-anchor="middle">{1}</text>"#,
        top + (h - top - bottom) / 2.0,
        xml_escape(&objectives[1])
    );
    for i in &feasible {
        let _ = writeln!(
            out,
            r##"<circle cx="{:.1}" cy="{:.1}" r="2" fill="#cccccc"/>"##,
            x(i.eval.objectives[0]),
            y(i.eval.objectives[1])
        );
    }
    let mut legend: Vec<usize> = Vec::new();
    for row in front {
        let (i, a) = (&row.individual, row.design.architecture);
        if !legend.contains(&a) {
            legend.push(a);
        }
        let color = COLORS[legend.iter().position(|&l| l == a).unwrap_or(0) % COLORS.len()];
        let _ = writeln!(
            out,
            r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{color}"/>"#,
            x(i.eval.objectives[0]),
            y(i.eval.objectives[1])
        );
    }
    for (k, a) in legend.iter().enumerate() {
        let ly = top + 16.0 + 18.0 * k as f64;
        let _ = writeln!(
            out,
            r#"<circle cx="{}" cy="{ly}" r="4" fill="{}"/><text x="{}" y="{}">{}</text>"#,
            w - right + 16.0,
            COLORS[k % COLORS.len()],
            w - right + 26.0,
            ly + 4.0,
            xml_escape(&space.catalog.architectures[*a].name)
        );
    }
    out.push_str("</svg>\n");
    ddm::atomic::write(path, out.as_bytes()).with_context(|| format!("writing {}", path.display()))
}
