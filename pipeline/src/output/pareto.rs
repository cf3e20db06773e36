//! The Pareto plot of one track's optimisation: the front zoomed, each design coloured by
//! architecture and sized by the third objective, with every feasible design evaluated as
//! context in a second panel (the main panel's window marked in it).
//!
//! The plot knows nothing of the optimiser's types: it is handed objectives as numbers
//! ([`FrontPlot`]), by `torpa optimize` (the track's own scales) and by `torpa summarize`
//! (scales common to the region's tracks, [`Scales::covering`], so that its plots compare).

use std::fmt::Write;

use super::plot::{PALETTE, nice_ticks, objective_title, tick_label, xml_escape};

/// What one track's plot shows.
pub struct FrontPlot<'a> {
    pub title: &'a str,
    /// The objectives' names (2 or 3); the first two are the axes, a third the marker size.
    pub objectives: &'a [String],
    /// The catalogue's architecture names, in catalogue order (their colours).
    pub architectures: &'a [String],
    /// How many designs were evaluated (feasible or not).
    pub evaluated: usize,
    /// The objectives of every feasible design evaluated.
    pub cloud: Vec<Vec<f64>>,
    /// The front: each design's architecture (an index into `architectures`) and objectives.
    pub front: Vec<(usize, Vec<f64>)>,
}

/// The ranges a plot draws: the main panel's axes and the marker size's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// The third objective's range mapped to the markers' radius (3 … 9 px).
    pub size: Option<(f64, f64)>,
}

fn widen(range: (f64, f64), v: f64) -> (f64, f64) {
    (range.0.min(v), range.1.max(v))
}

impl Scales {
    /// Ranges covering the fronts of all `plots` (one track's alone, or a region's).
    pub fn covering(plots: &[&FrontPlot]) -> Option<Scales> {
        let empty = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut x, mut y, mut size) = (empty, empty, empty);
        let mut any = false;
        for p in plots {
            for (_, o) in &p.front {
                any = true;
                x = widen(x, o[0]);
                y = widen(y, o[1]);
                if let Some(&s) = o.get(2) {
                    size = widen(size, s);
                }
            }
        }
        any.then_some(Scales { x: pad(x), y: pad(y), size: (size.0 <= size.1).then_some(size) })
    }
}

/// A range with 5 % of its span added each side (a point's range: 1 % of its value, or 0.01).
fn pad((lo, hi): (f64, f64)) -> (f64, f64) {
    let span = hi - lo;
    let d = if span > 1e-12 { 0.05 * span } else { (0.01 * lo.abs()).max(0.01) };
    (lo - d, hi + d)
}

/// Decimals that tell `lo` and `hi` apart (at least one).
fn decimals_between(lo: f64, hi: f64) -> usize {
    let span = (hi - lo).abs();
    if span > 0.0 { ((-span.log10()).floor() as i64 + 2).clamp(1, 6) as usize } else { 1 }
}

/// One panel's mapping from objective values to pixels.
struct Frame {
    left: f64,
    top: f64,
    width: f64,
    height: f64,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    fn px(&self, o: &[f64]) -> (f64, f64) {
        (
            self.left + self.width * (o[0] - self.x.0) / (self.x.1 - self.x.0),
            self.top + self.height - self.height * (o[1] - self.y.0) / (self.y.1 - self.y.0),
        )
    }

    fn inside(&self, o: &[f64]) -> bool {
        (self.x.0..=self.x.1).contains(&o[0]) && (self.y.0..=self.y.1).contains(&o[1])
    }

    /// Frame, grid and tick labels; returns the frame with its ranges rounded out to the ticks.
    fn axes(mut self, out: &mut String, ticks: usize, font: f64) -> Frame {
        let ((xt, xs), (yt, ys)) = (nice_ticks(self.x.0, self.x.1, ticks), nice_ticks(self.y.0, self.y.1, ticks));
        self.x = (xt[0], xt[xt.len() - 1]);
        self.y = (yt[0], yt[yt.len() - 1]);
        let (l, t, w, h) = (self.left, self.top, self.width, self.height);
        let _ = writeln!(out, r##"<rect x="{l}" y="{t}" width="{w}" height="{h}" fill="none" stroke="#444"/>"##);
        for &v in &xt {
            let (px, _) = self.px(&[v, self.y.0]);
            let _ = writeln!(
                out,
                r##"<line x1="{px:.1}" x2="{px:.1}" y1="{t}" y2="{}" stroke="#eee"/><text x="{px:.1}" y="{}" font-size="{font}" text-anchor="middle">{}</text>"##,
                t + h,
                t + h + font + 4.0,
                tick_label(v, xs)
            );
        }
        for &v in &yt {
            let (_, py) = self.px(&[self.x.0, v]);
            let _ = writeln!(
                out,
                r##"<line x1="{l}" x2="{}" y1="{py:.1}" y2="{py:.1}" stroke="#eee"/><text x="{}" y="{:.1}" font-size="{font}" text-anchor="end">{}</text>"##,
                l + w,
                l - 5.0,
                py + font / 3.0,
                tick_label(v, ys)
            );
        }
        self
    }
}

/// The plot as SVG, with `scales` (a region's) or the front's own.
pub fn svg(p: &FrontPlot, scales: Option<&Scales>) -> String {
    let own = Scales::covering(&[p]);
    let scales = scales.or(own.as_ref());
    let (w, h) = (1180.0, 660.0);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<text x="90" y="20" font-size="14">{}</text><text x="90" y="36">Pareto front: {} designs evaluated, {} feasible, {} non-dominated over {} objectives</text>"#,
        xml_escape(p.title),
        p.evaluated,
        p.cloud.len(),
        p.front.len(),
        p.objectives.len()
    );
    let Some(scales) = scales else {
        let _ =
            writeln!(out, r#"<text x="90" y="80" font-size="14">No feasible design: no front to plot.</text></svg>"#);
        return out;
    };
    // The main panel: the front, zoomed; the designs in its window as context.
    let main =
        Frame { left: 90.0, top: 50.0, width: 640.0, height: 540.0, x: scales.x, y: scales.y }.axes(&mut out, 6, 11.0);
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
        main.left + main.width / 2.0,
        main.top + main.height + 38.0,
        xml_escape(&objective_title(&p.objectives[0]))
    );
    let _ = writeln!(
        out,
        r#"<text x="20" y="{0:.1}" transform="rotate(-90 20 {0:.1})" text-anchor="middle">{1}</text>"#,
        main.top + main.height / 2.0,
        xml_escape(&objective_title(&p.objectives[1]))
    );
    for o in p.cloud.iter().filter(|o| main.inside(o)) {
        let (x, y) = main.px(o);
        let _ = writeln!(out, r##"<circle cx="{x:.1}" cy="{y:.1}" r="2" fill="#cccccc"/>"##);
    }
    let radius = |o: &[f64]| match (scales.size, o.get(2)) {
        (Some((lo, hi)), Some(&v)) if hi > lo => 3.0 + 6.0 * ((v - lo) / (hi - lo)).clamp(0.0, 1.0),
        _ => 5.0,
    };
    let color = |a: usize| PALETTE[a % PALETTE.len()];
    for (a, o) in &p.front {
        let (x, y) = main.px(o);
        let _ = writeln!(
            out,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="{}" fill-opacity="0.85" stroke="white" stroke-width="0.5"/>"#,
            radius(o),
            color(*a)
        );
    }
    // The legend: architectures on the front, in catalogue order.
    let lx = 780.0;
    let mut legend: Vec<usize> = p.front.iter().map(|(a, _)| *a).collect();
    legend.sort_unstable();
    legend.dedup();
    let _ = writeln!(out, r#"<text x="{lx}" y="54">On the front (colour: architecture)</text>"#);
    let mut ly: f64 = 74.0;
    for a in &legend {
        let name = p.architectures.get(*a).map_or("?", String::as_str);
        let _ = writeln!(
            out,
            r#"<circle cx="{}" cy="{ly}" r="5" fill="{}"/><text x="{}" y="{}">{}</text>"#,
            lx + 5.0,
            color(*a),
            lx + 16.0,
            ly + 4.0,
            xml_escape(name)
        );
        ly += 18.0;
    }
    // Marker size: the range this plot maps, its ends and middle as drawn.
    if let (Some((lo, hi)), Some(name)) = (scales.size, p.objectives.get(2)) {
        ly += 14.0;
        let d = decimals_between(lo, hi);
        let _ = writeln!(out, r#"<text x="{lx}" y="{ly}">Marker size: {}</text>"#, xml_escape(&objective_title(name)));
        let marks: Vec<f64> = if hi > lo { vec![lo, 0.5 * (lo + hi), hi] } else { vec![lo] };
        let mut mx = lx + 9.0;
        for v in marks {
            let r = radius(&[0.0, 0.0, v]);
            let _ = writeln!(
                out,
                r##"<circle cx="{mx:.1}" cy="{}" r="{r:.1}" fill="#777"/><text x="{:.1}" y="{}">{v:.d$}</text>"##,
                ly + 18.0,
                mx + r + 4.0,
                ly + 22.0
            );
            mx += 80.0;
        }
        ly += 34.0;
    }
    let _ = writeln!(
        out,
        r##"<circle cx="{}" cy="{}" r="2" fill="#cccccc"/><text x="{}" y="{}">other feasible designs evaluated</text>"##,
        lx + 5.0,
        ly + 10.0,
        lx + 16.0,
        ly + 14.0
    );
    // The context panel: every feasible design, the main panel's window dashed.
    let (mut cx, mut cy) = ((f64::INFINITY, f64::NEG_INFINITY), (f64::INFINITY, f64::NEG_INFINITY));
    for o in p.cloud.iter().chain(p.front.iter().map(|(_, o)| o)) {
        cx = widen(cx, o[0]);
        cy = widen(cy, o[1]);
    }
    let top = (ly + 50.0).max(330.0);
    let _ = writeln!(
        out,
        r#"<text x="{lx}" y="{}">Every feasible design evaluated (the window above dashed)</text>"#,
        top - 10.0
    );
    let context = Frame { left: lx + 40.0, top, width: w - lx - 60.0, height: h - top - 60.0, x: pad(cx), y: pad(cy) }
        .axes(&mut out, 4, 9.0);
    for o in &p.cloud {
        let (x, y) = context.px(o);
        let _ = writeln!(out, r##"<circle cx="{x:.1}" cy="{y:.1}" r="1.2" fill="#bbbbbb"/>"##);
    }
    for (a, o) in &p.front {
        let (x, y) = context.px(o);
        let _ = writeln!(out, r#"<circle cx="{x:.1}" cy="{y:.1}" r="2" fill="{}"/>"#, color(*a));
    }
    let clamp = |v: (f64, f64)| {
        (v.0.clamp(context.left, context.left + context.width), v.1.clamp(context.top, context.top + context.height))
    };
    let (a, b) = (clamp(context.px(&[main.x.0, main.y.1])), clamp(context.px(&[main.x.1, main.y.0])));
    let _ = writeln!(
        out,
        r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#333" stroke-dasharray="4 3"/>"##,
        a.0,
        a.1,
        (b.0 - a.0).max(1.0),
        (b.1 - a.1).max(1.0)
    );
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plot<'a>(objectives: &'a [String], names: &'a [String]) -> FrontPlot<'a> {
        FrontPlot {
            title: "t",
            objectives,
            architectures: names,
            evaluated: 4,
            cloud: vec![vec![1.0, 2.0, 100.0], vec![9.0, 9.0, 130.0], vec![1.1, 2.1, 101.0]],
            front: vec![(0, vec![1.0, 2.0, 100.0]), (1, vec![1.2, 1.8, 110.0])],
        }
    }

    /// The main panel is the front's window, not the cloud's; the size legend gives the
    /// range it maps; a region's scales override a track's own.
    #[test]
    fn the_plot_zooms_to_the_front_and_takes_a_regions_scales() {
        let objectives: Vec<String> = ["lcc_eur_per_km", "co2_wtw_kg_per_km", "mass_t"].map(String::from).to_vec();
        let names: Vec<String> = ["A", "B"].map(String::from).to_vec();
        let p = plot(&objectives, &names);
        let s = Scales::covering(&[&p]).unwrap();
        // The front spans 1.0 … 1.2 and 1.8 … 2.0, padded by 5 %: the cloud's 9.0 is outside.
        assert!((s.x.0 - 0.99).abs() < 1e-12 && (s.x.1 - 1.21).abs() < 1e-12, "{s:?}");
        assert_eq!(s.size, Some((100.0, 110.0)));
        let svg = svg(&p, None);
        assert!(svg.contains(">100.0<") && svg.contains(">105.0<") && svg.contains(">110.0<"), "size legend: {svg}");
        assert!(svg.contains("stroke-dasharray"), "the window in the context panel");
        // A region's wider scales: the same plot maps 100 … 130 t.
        let wide = Scales { x: (0.0, 10.0), y: (0.0, 10.0), size: Some((100.0, 130.0)) };
        let svg = svg_of(&p, &wide);
        assert!(svg.contains(">115.0<") && svg.contains(">130.0<"), "{svg}");
    }

    fn svg_of(p: &FrontPlot, s: &Scales) -> String {
        svg(p, Some(s))
    }
}
