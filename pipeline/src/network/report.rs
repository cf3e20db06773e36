//! What a planner reads first: `map.svg` (the lines coloured by the architecture they run in
//! the recommended design, chargers sized by power, islands drawn heavy, labels) and
//! `summary.md` (a paragraph — what this network should buy and build — then the tables).

use std::collections::BTreeMap;
use std::fmt::Write;

use super::columns::Candidate;
use super::master::Problem;
use super::tables::NetworkDesign;
use crate::design::catalog::ArchitectureCatalog;
use crate::design::framework::SIZE_VARIABLES;
use crate::output::plot::{color_of, xml_escape};

fn name_of<'a>(catalog: &'a ArchitectureCatalog, id: &'a str) -> &'a str {
    catalog.architectures.iter().find(|a| a.id == id).map_or(id, |a| a.name.as_str())
}

fn sizes_text(c: &Candidate) -> String {
    SIZE_VARIABLES
        .iter()
        .zip(c.sizes)
        .filter_map(|(n, s)| s.filter(|v| *v > 0.0).map(|v| format!("{n} {v:.0}")))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The map of `design`: each line's geometry (`paths`, else its stations), coloured by its
/// vehicle's architecture; chargers as circles whose area is their power, named; islands as
/// heavy black strokes; a legend.
pub fn map_svg(
    design: &NetworkDesign,
    problem: &Problem,
    candidates: &[Candidate],
    catalog: &ArchitectureCatalog,
    paths: &BTreeMap<String, Vec<Vec<[f64; 2]>>>,
) -> String {
    let (w, h, margin, map_w): (f64, f64, f64, f64) = (1280.0, 700.0, 30.0, 760.0);
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="{margin}" y="22" font-size="15">Network design {}: {} fleet, {:.0} k€ a year — lines by architecture, chargers by power, wire islands heavy</text>"#,
        design.id,
        design.fleet,
        design.totals.lcc_eur_per_year / 1e3
    );
    let arch_of = |l: usize| {
        let o = &problem.options[l][design.choice[l]];
        catalog.architectures[candidates[problem.columns[l][o.column].candidate].architecture].id.as_str()
    };
    let geometry: Vec<Vec<Vec<[f64; 2]>>> = problem
        .lines
        .iter()
        .map(|l| {
            paths.get(&l.id).cloned().unwrap_or_else(|| {
                let p: Vec<[f64; 2]> = l.path.iter().map(|&(x, y)| [x, y]).collect();
                if p.len() >= 2 { vec![p] } else { vec![] }
            })
        })
        .collect();
    let pts: Vec<[f64; 2]> = geometry.iter().flatten().flatten().copied().collect();
    if !pts.is_empty() {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &pts {
            (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
        }
        let k = ((y0 + y1) / 2.0).to_radians().cos();
        let scale =
            ((map_w - 2.0 * margin) / ((x1 - x0) * k).max(1e-6)).min((h - 2.0 * margin - 60.0) / (y1 - y0).max(1e-6));
        let px = |p: [f64; 2]| (margin + (p[0] - x0) * k * scale, 60.0 + (y1 - p[1]) * scale);
        for (l, legs) in geometry.iter().enumerate() {
            let dash = if problem.options[l][design.choice[l]].feasible { "" } else { r#" stroke-dasharray="7 4""# };
            for leg in legs {
                let d: Vec<String> = leg.iter().map(|&p| px(p)).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = write!(
                    out,
                    r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="3" stroke-opacity="0.85"{dash}/>"#,
                    d.join(" "),
                    color_of(catalog, arch_of(l))
                );
            }
        }
        // Islands: between their two stations' positions.
        let position = |id: &str| {
            problem
                .lines
                .iter()
                .flat_map(|l| &l.track.stations)
                .find(|s| s.id == id)
                .and_then(|s| Some([s.lon_deg?, s.lat_deg?]))
        };
        for i in &design.totals.islands {
            if let (Some(a), Some(b)) = (position(&i.from), position(&i.to)) {
                let ((ax, ay), (bx, by)) = (px(a), px(b));
                let _ = write!(
                    out,
                    r#"<line x1="{ax:.1}" y1="{ay:.1}" x2="{bx:.1}" y2="{by:.1}" stroke="black" stroke-width="7" stroke-opacity="0.6"/>"#
                );
            }
        }
        // The termini, named once each (grey), where no charger names them.
        let mut named: std::collections::BTreeSet<&str> =
            design.totals.chargers.iter().map(|c| c.station.as_str()).collect();
        for l in problem.lines {
            for stop in [&l.origin, &l.destination] {
                if let (Some(lon), Some(lat)) = (stop.lon, stop.lat)
                    && named.insert(stop.id.as_str())
                {
                    let (x, y) = px([lon, lat]);
                    let _ = write!(
                        out,
                        r##"<circle cx="{x:.1}" cy="{y:.1}" r="2.5" fill="#555"/><text x="{:.1}" y="{:.1}" fill="#555" font-size="10">{}</text>"##,
                        x + 4.0,
                        y - 4.0,
                        xml_escape(&stop.name)
                    );
                }
            }
        }
        let top = design.totals.chargers.iter().map(|c| c.power_kw).fold(1.0, f64::max);
        for c in &design.totals.chargers {
            let (Some(lon), Some(lat)) = (c.lon, c.lat) else { continue };
            let (x, y) = px([lon, lat]);
            let r = 4.0 + 10.0 * (c.power_kw / top).sqrt();
            let _ = write!(
                out,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="#ffd92f" stroke="black"/><text x="{:.1}" y="{:.1}">{} — {:.0} kW × {}</text>"##,
                x + r + 3.0,
                y + 4.0,
                xml_escape(&c.name),
                c.power_kw,
                c.points
            );
        }
    } else {
        let _ =
            write!(out, r#"<text x="{margin}" y="80">No line states its stations' positions: nothing to draw.</text>"#);
    }
    // Legend: architectures used, then the symbols.
    let mut used: Vec<&str> = (0..problem.lines.len()).map(arch_of).collect();
    used.sort_by_key(|id| catalog.architectures.iter().position(|a| a.id == *id));
    used.dedup();
    let lx = map_w + 20.0;
    let _ = write!(out, r#"<text x="{lx}" y="60" font-size="13">Architecture (lines)</text>"#);
    let mut y = 84.0;
    for id in &used {
        let n = (0..problem.lines.len()).filter(|&l| arch_of(l) == *id).count();
        let _ = write!(
            out,
            r#"<line x1="{lx}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{}" stroke-width="4"/><text x="{:.1}" y="{:.1}">{} ({n})</text>"#,
            y - 4.0,
            lx + 26.0,
            y - 4.0,
            color_of(catalog, id),
            lx + 32.0,
            y,
            xml_escape(name_of(catalog, id))
        );
        y += 22.0;
    }
    y += 10.0;
    let _ = write!(
        out,
        r##"<circle cx="{:.1}" cy="{:.1}" r="8" fill="#ffd92f" stroke="black"/><text x="{:.1}" y="{:.1}">charger (area ∝ power; kW × points)</text>"##,
        lx + 13.0,
        y - 4.0,
        lx + 32.0,
        y
    );
    y += 24.0;
    let _ = write!(
        out,
        r#"<line x1="{lx}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="7" stroke-opacity="0.6"/><text x="{:.1}" y="{:.1}">wire island</text>"#,
        y - 4.0,
        lx + 26.0,
        y - 4.0,
        lx + 32.0,
        y
    );
    y += 24.0;
    let _ = write!(
        out,
        r##"<line x1="{lx}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#999" stroke-width="3" stroke-dasharray="7 4"/><text x="{:.1}" y="{:.1}">line without a feasible option</text>"##,
        y - 4.0,
        lx + 26.0,
        y - 4.0,
        lx + 32.0,
        y
    );
    out.push_str("</svg>\n");
    out
}

/// The summary: what to buy and build, then the best design per fleet architecture, the
/// lines, chargers and islands of the recommended one.
#[allow(clippy::too_many_arguments)]
pub fn summary_md(
    region: &str,
    fleet: &str,
    recommended: Option<&NetworkDesign>,
    best: &[&NetworkDesign],
    other: Option<&NetworkDesign>,
    alone_sum: Option<f64>,
    problem: &Problem,
    candidates: &[Candidate],
    catalog: &ArchitectureCatalog,
) -> String {
    let mut s = format!("# Network {region}: what to buy and build\n\n");
    let lines = problem.lines.len();
    match recommended {
        None => {
            let _ = writeln!(
                s,
                "No feasible network design: with a {fleet} fleet, no choice of vehicles, chargers and wire islands \
                 runs every one of the {lines} lines (see designs.parquet, `lines_infeasible`).\n"
            );
        }
        Some(d) => {
            let t = &d.totals;
            let vehicle = match d.candidate {
                Some(c) => format!(
                    "one vehicle type for all {lines} lines: {} ({}), {} trains",
                    name_of(catalog, &d.fleet_architecture),
                    sizes_text(&candidates[c]),
                    t.fleet
                ),
                None => format!("each of the {lines} lines its own vehicle ({} trains in all)", t.fleet),
            };
            let build = match (t.chargers.len(), t.islands.len()) {
                (0, 0) => "no chargers and no wire islands".to_string(),
                (c, i) => {
                    let mut parts = Vec::new();
                    if c > 0 {
                        parts.push(format!(
                            "{c} charger{} ({} points)",
                            if c == 1 { "" } else { "s" },
                            t.chargers.iter().map(|c| c.points).sum::<u32>()
                        ));
                    }
                    if i > 0 {
                        parts.push(format!(
                            "{i} wire island{} ({:.1} km)",
                            if i == 1 { "" } else { "s" },
                            t.islands.iter().map(|i| i.length_m / 1e3).sum::<f64>()
                        ));
                    }
                    parts.join(" and ")
                }
            };
            let _ = write!(
                s,
                "This network should buy {vehicle}, and build {build}. It costs {:.0} k€ a year over the life \
                 cycle (of which infrastructure {:.0} k€), emits {:.0} t CO₂ a year (well to wheel) and needs {:.1} M€ \
                 of investment.",
                t.lcc_eur_per_year / 1e3,
                t.infrastructure_eur_per_year / 1e3,
                t.co2_t_per_year,
                t.investment_eur / 1e6
            );
            if let Some(a) = alone_sum {
                let _ = write!(
                    s,
                    " Each line optimised alone (`torpa batch`'s best) costs {:.0} k€ a year in sum ({:+.1} %).",
                    a / 1e3,
                    (t.lcc_eur_per_year / a - 1.0) * 100.0
                );
            }
            if let Some(o) = other {
                let _ = write!(
                    s,
                    " The cheapest {} fleet costs {:.0} k€ a year: commonality costs {:.0} k€ a year ({:+.1} %).",
                    o.fleet,
                    o.totals.lcc_eur_per_year / 1e3,
                    (t.lcc_eur_per_year - o.totals.lcc_eur_per_year).abs() / 1e3,
                    (t.lcc_eur_per_year.max(o.totals.lcc_eur_per_year)
                        / t.lcc_eur_per_year.min(o.totals.lcc_eur_per_year)
                        - 1.0)
                        * 100.0
                );
            }
            s.push_str("\n\n");
        }
    }
    s.push_str("## Best design per fleet architecture\n\n| design | fleet architecture | LCC k€/year | CO₂ t/year | investment M€ | chargers | islands |\n|---|---|---:|---:|---:|---:|---:|\n");
    for d in best {
        let _ = writeln!(
            s,
            "| {} | {} | {:.0} | {:.0} | {:.2} | {} | {} |",
            d.id,
            d.fleet_architecture,
            d.totals.lcc_eur_per_year / 1e3,
            d.totals.co2_t_per_year,
            d.totals.investment_eur / 1e6,
            d.totals.chargers.len(),
            d.totals.islands.len()
        );
    }
    if let Some(d) = recommended {
        s.push_str(
            "\n## Lines\n\n| line | architecture | fleet | LCC k€/year (own) | chargers |\n|---|---|---:|---:|---|\n",
        );
        for (l, line) in problem.lines.iter().enumerate() {
            let o = &problem.options[l][d.choice[l]];
            let c = &candidates[problem.columns[l][o.column].candidate];
            let chargers: Vec<&str> =
                d.totals.chargers.iter().filter(|c| c.lines.contains(&line.id)).map(|c| c.name.as_str()).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.0} | {} |",
                line.name.replace('|', "/"),
                catalog.architectures[c.architecture].id,
                line.service.vehicles,
                o.lcc_eur_per_year / 1e3,
                chargers.join(", ")
            );
        }
        if !d.totals.chargers.is_empty() {
            s.push_str("\n## Chargers\n\n| station | power kW | points | lines | kWh/day | occupancy |\n|---|---:|---:|---:|---:|---:|\n");
            for c in &d.totals.chargers {
                let _ = writeln!(
                    s,
                    "| {} | {:.0} | {} | {} | {:.0} | {:.0} % |",
                    c.name,
                    c.power_kw,
                    c.points,
                    c.lines.len(),
                    c.energy_kwh_per_day,
                    c.occupancy_share * 100.0
                );
            }
        }
        if !d.totals.islands.is_empty() {
            s.push_str("\n## Wire islands\n\n| section | km | capital M€ | lines |\n|---|---:|---:|---:|\n");
            for i in &d.totals.islands {
                let _ = writeln!(
                    s,
                    "| {} | {:.1} | {:.2} | {} |",
                    i.section,
                    i.length_m / 1e3,
                    i.capital_eur / 1e6,
                    i.lines.len()
                );
            }
        }
    }
    s
}
