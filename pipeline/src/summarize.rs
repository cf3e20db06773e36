//! `torpa summarize`: the region's answer at a glance, from the tracks (`torpa tracks`) and
//! the optimisation results (`torpa batch`'s `best/`): one row per track with the recommended
//! architecture (lowest life-cycle cost of all feasible designs), the best zero-emission one
//! and what it costs over the best, the CO₂ saved against today's diesel, and the
//! infrastructure each needs. Writes `summary.parquet`, `summary.md` (region totals first),
//! `summary.geojson` (each line with its recommendation) and `summary.svg` (the lines on a
//! map coloured by recommendation, and tracks per architecture).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use polars::prelude::{Column, DataFrame, DataType, ParquetReader, SerReader};

use crate::design::catalog::ArchitectureCatalog;
use crate::design::framework::{N_SIZES, SIZE_VARIABLES, charger_sections};
use crate::output::parquet::{encode, enum_column, string_lists};
use crate::output::plot::{color_of, xml_escape};

#[derive(clap::Args)]
pub struct Args {
    /// Folder of track XML files (with `index.parquet` and `paths.geojson` when `torpa tracks`
    /// built it).
    #[arg(long)]
    pub tracks: PathBuf,
    /// Results folder of `torpa optimize` / `torpa batch` (its `best/` table is read).
    #[arg(long)]
    pub results: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
}

/// The architecture the diesel saving is counted against: today's diesel multiple unit.
const DIESEL_BASELINE: &str = "diesel_hydraulic";

/// One architecture's best design on one track, as `best/` holds it.
#[derive(Debug, Clone)]
struct Best {
    architecture: String,
    feasible: bool,
    zero_emission: bool,
    sizes: [Option<f64>; N_SIZES],
    lcc_eur_per_km: Option<f64>,
    co2_wtw_kg_per_km: Option<f64>,
    co2_wtw_t_per_year: Option<f64>,
}

/// What a track is, from its file and the tracks' index.
struct TrackInfo {
    track: ddm::track::Track,
    line: Option<String>,
    timetable: Option<String>,
    electrified_share: f64,
}

/// The summary of one track.
struct Row {
    info: TrackInfo,
    region: String,
    best: Option<Best>,
    zero: Option<Best>,
    baseline: Option<Best>,
}

impl Row {
    /// What the cheapest zero-emission design costs over the cheapest, €/train-km.
    fn premium(&self) -> Option<f64> {
        Some(self.zero.as_ref()?.lcc_eur_per_km? - self.best.as_ref()?.lcc_eur_per_km?)
    }
    /// CO₂ the recommendation saves against the diesel baseline, t a year.
    fn co2_saving(&self) -> Option<f64> {
        Some(self.baseline.as_ref()?.co2_wtw_t_per_year? - self.best.as_ref()?.co2_wtw_t_per_year?)
    }
}

fn str_col(df: &DataFrame, name: &str) -> anyhow::Result<Vec<Option<String>>> {
    let c = df.column(name).with_context(|| format!("no column {name}"))?.cast(&DataType::String)?;
    let c = c.str()?;
    Ok((0..c.len()).map(|i| c.get(i).map(str::to_string)).collect())
}

fn f64_col(df: &DataFrame, name: &str) -> anyhow::Result<Vec<Option<f64>>> {
    let c = df.column(name).with_context(|| format!("no column {name}"))?.f64()?.clone();
    Ok((0..c.len()).map(|i| c.get(i)).collect())
}

fn bool_col(df: &DataFrame, name: &str) -> anyhow::Result<Vec<bool>> {
    let c = df.column(name).with_context(|| format!("no column {name}"))?.bool()?.clone();
    Ok((0..c.len()).map(|i| c.get(i).unwrap_or(false)).collect())
}

fn read_parquet(path: &Path) -> anyhow::Result<DataFrame> {
    let f = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    ParquetReader::new(f).finish().with_context(|| format!("reading {}", path.display()))
}

/// `best/region=R/track=T/part-0.parquet` → (region, track) → the architectures' best.
fn read_best(results: &Path) -> anyhow::Result<BTreeMap<String, (String, Vec<Best>)>> {
    let dir = results.join("best");
    let mut out = BTreeMap::new();
    let regions = std::fs::read_dir(&dir).with_context(|| {
        format!("{}: no best/ table (expected the results of torpa optimize or torpa batch)", dir.display())
    })?;
    let mut parts = Vec::new();
    for r in regions {
        let r = r?.path();
        for t in std::fs::read_dir(&r)? {
            parts.push((r.clone(), t?.path()));
        }
    }
    parts.sort();
    for (r, t) in parts {
        let key = |p: &Path, k: &str| p.file_name().map(|n| n.to_string_lossy().trim_start_matches(k).to_string());
        let (Some(region), Some(track)) = (key(&r, "region="), key(&t, "track=")) else { continue };
        let df = crate::output::parquet::read_checked(&t.join("part-0.parquet"))?;
        let ctx = || format!("{}", t.join("part-0.parquet").display());
        let arch = str_col(&df, "architecture").with_context(ctx)?;
        let feasible = bool_col(&df, "feasible").with_context(ctx)?;
        let zero = bool_col(&df, "zero_emission").with_context(ctx)?;
        let lcc = f64_col(&df, "lcc_eur_per_km").with_context(ctx)?;
        let co2 = f64_col(&df, "co2_wtw_kg_per_km").with_context(ctx)?;
        let co2_year = f64_col(&df, "co2_wtw_t_per_year").with_context(ctx)?;
        let sizes: Vec<Vec<Option<f64>>> =
            SIZE_VARIABLES.iter().map(|v| f64_col(&df, v)).collect::<anyhow::Result<_>>().with_context(ctx)?;
        let rows = (0..df.height())
            .map(|i| Best {
                architecture: arch[i].clone().unwrap_or_default(),
                feasible: feasible[i],
                zero_emission: zero[i],
                sizes: std::array::from_fn(|k| sizes[k][i]),
                lcc_eur_per_km: lcc[i],
                co2_wtw_kg_per_km: co2[i],
                co2_wtw_t_per_year: co2_year[i],
            })
            .collect();
        out.insert(track, (region, rows));
    }
    Ok(out)
}

/// The tracks of a folder; a file that does not read is left out and named in `unreadable`.
fn read_tracks(dir: &Path, unreadable: &mut Vec<String>) -> anyhow::Result<Vec<TrackInfo>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    // line and timetable from the tracks' index, where torpa tracks wrote one.
    let mut index: BTreeMap<String, (Option<String>, Option<String>)> = BTreeMap::new();
    let index_path = dir.join("index.parquet");
    if index_path.exists() {
        let df = read_parquet(&index_path)?;
        let (t, l, tt) = (str_col(&df, "track")?, str_col(&df, "line")?, str_col(&df, "timetable")?);
        for i in 0..df.height() {
            if let Some(id) = &t[i] {
                index.insert(id.clone(), (l[i].clone(), tt[i].clone()));
            }
        }
    }
    let mut out = Vec::new();
    for f in files {
        let track = match ddm::read_track(&f) {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!("left out of the summary: {e}");
                unreadable.push(f.display().to_string());
                continue;
            }
        };
        let (mut wired, mut all) = (0.0, 0.0);
        for s in track.sections.iter().flat_map(|s| &s.subsections) {
            all += s.length_m;
            if s.supply_type != ddm::track::SupplyType::None {
                wired += s.length_m;
            }
        }
        let (line, timetable) = index.remove(&track.id).unwrap_or_default();
        out.push(TrackInfo { electrified_share: if all > 0.0 { wired / all } else { 0.0 }, track, line, timetable });
    }
    Ok(out)
}

/// The cheapest feasible design among `rows` that `keep` accepts.
fn cheapest<'a>(rows: &'a [Best], keep: impl Fn(&Best) -> bool) -> Option<&'a Best> {
    rows.iter()
        .filter(|b| b.feasible && b.lcc_eur_per_km.is_some() && keep(b))
        .min_by(|a, b| a.lcc_eur_per_km.unwrap().total_cmp(&b.lcc_eur_per_km.unwrap()))
}

/// "534 kW diesel, 114 kWh battery".
fn sizes_text(b: &Best) -> String {
    const UNITS: [&str; N_SIZES] = [
        "kW diesel",
        "kWh battery",
        "kWh supercapacitor",
        "kWh flywheel",
        "kW fuel cell",
        "kg H₂ tank",
        "kW overhead line",
        "kW chargers",
        "kW third rail",
    ];
    let parts: Vec<String> =
        b.sizes.iter().zip(UNITS).filter_map(|(s, u)| s.filter(|v| *v > 0.5).map(|v| format!("{v:.0} {u}"))).collect();
    parts.join(", ")
}

/// Where a design's chargers stand: none without stationary charging.
fn charger_stations(b: Option<&Best>, track: &ddm::track::Track) -> Vec<String> {
    let charging = b.and_then(|b| b.sizes[7]).unwrap_or(0.0);
    if charging <= 0.5 {
        return vec![];
    }
    let name = |id: &str| track.stations.iter().find(|s| s.id == id).map_or(id.to_string(), |s| s.name.clone());
    let mut out: Vec<String> = charger_sections(track).into_iter().map(|i| name(&track.sections[i].from)).collect();
    out.dedup();
    out
}

pub fn run(args: &Args, catalog: &ArchitectureCatalog) -> anyhow::Result<()> {
    let mut unreadable = Vec::new();
    let tracks = read_tracks(&args.tracks, &mut unreadable)?;
    if tracks.is_empty() {
        bail!("{}: no track XML files", args.tracks.display());
    }
    let mut best = read_best(&args.results)?;
    let mut rows = Vec::new();
    let mut missing = unreadable.clone();
    for info in tracks {
        let Some((region, designs)) = best.remove(&info.track.id) else {
            missing.push(info.track.id.clone());
            continue;
        };
        rows.push(Row {
            best: cheapest(&designs, |_| true).cloned(),
            zero: cheapest(&designs, |b| b.zero_emission).cloned(),
            baseline: cheapest(&designs, |b| b.architecture == DIESEL_BASELINE).cloned(),
            region,
            info,
        });
    }
    if rows.is_empty() {
        bail!("{}: none of the tracks of {} has results", args.results.display(), args.tracks.display());
    }
    for m in &missing {
        tracing::warn!(track = %m, "no results for this track: left out of the summary");
    }
    // Categories: the catalogue's order, then any other architecture the results name.
    let mut ids: Vec<&str> = catalog.architectures.iter().map(|a| a.id.as_str()).collect();
    let mut others: Vec<&str> = rows
        .iter()
        .flat_map(|r| [&r.best, &r.zero])
        .filter_map(|b| b.as_ref().map(|b| b.architecture.as_str()))
        .filter(|a| !ids.contains(a))
        .collect();
    others.sort_unstable();
    others.dedup();
    ids.extend(others);
    let mut df = table(&rows, &ids)?;
    let bytes = encode(&mut df, "summary")?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    ddm::atomic::write(&args.out.join("summary.parquet"), &bytes)?;
    ddm::atomic::write(&args.out.join("summary.md"), markdown(&rows, &missing).as_bytes())?;
    let paths = read_paths(&args.tracks.join("paths.geojson"));
    let geo = geojson(&rows, &paths, catalog);
    ddm::atomic::write(&args.out.join("summary.geojson"), serde_json::to_string(&geo)?.as_bytes())?;
    ddm::atomic::write(&args.out.join("summary.svg"), svg(&rows, &paths, catalog).as_bytes())?;
    tracing::info!(tracks = rows.len(), left_out = missing.len(), out = %args.out.display(), "summarised");
    if !unreadable.is_empty() {
        return Err(crate::exit::PartialFailure {
            failed: unreadable.len(),
            total: unreadable.len() + rows.len(),
            what: "track files",
            recorded: format!("they do not read; see {}", args.out.join("summary.md").display()),
        }
        .into());
    }
    Ok(())
}

fn table(rows: &[Row], ids: &[&str]) -> anyhow::Result<DataFrame> {
    let n = rows.len();
    let opt = |f: &dyn Fn(&Row) -> Option<f64>| rows.iter().map(f).collect::<Vec<Option<f64>>>();
    fn arch(b: &Option<Best>) -> &str {
        b.as_ref().map(|b| b.architecture.as_str()).unwrap_or("none")
    }
    let mut arch_ids: Vec<&str> = ids.to_vec();
    arch_ids.push("none");
    let mut cols = vec![
        Column::new("track".into(), rows.iter().map(|r| r.info.track.id.as_str()).collect::<Vec<_>>()),
        Column::new("region".into(), rows.iter().map(|r| r.region.as_str()).collect::<Vec<_>>()),
        Column::new("name".into(), rows.iter().map(|r| r.info.track.name.as_str()).collect::<Vec<_>>()),
        Column::new("line".into(), rows.iter().map(|r| r.info.line.clone()).collect::<Vec<_>>()),
        Column::new("length_m".into(), rows.iter().map(|r| r.info.track.length_m()).collect::<Vec<_>>()),
        Column::new("electrified_share".into(), rows.iter().map(|r| r.info.electrified_share).collect::<Vec<_>>()),
        crate::output::parquet::optional_enum_column(
            "timetable",
            rows.iter().map(|r| r.info.timetable.as_deref()).collect(),
            &crate::etl::tracks::TIMETABLE_KINDS,
        )?,
        enum_column("best_architecture", rows.iter().map(|r| arch(&r.best)).collect(), &arch_ids)?,
    ];
    for (k, v) in SIZE_VARIABLES.iter().enumerate() {
        cols.push(Column::new(format!("best_{v}").as_str().into(), opt(&|r| r.best.as_ref().and_then(|b| b.sizes[k]))));
    }
    cols.push(Column::new("best_lcc_eur_per_km".into(), opt(&|r| r.best.as_ref().and_then(|b| b.lcc_eur_per_km))));
    cols.push(Column::new(
        "best_co2_wtw_kg_per_km".into(),
        opt(&|r| r.best.as_ref().and_then(|b| b.co2_wtw_kg_per_km)),
    ));
    cols.push(enum_column("best_zero_emission_architecture", rows.iter().map(|r| arch(&r.zero)).collect(), &arch_ids)?);
    for (k, v) in SIZE_VARIABLES.iter().enumerate() {
        cols.push(Column::new(
            format!("zero_emission_{v}").as_str().into(),
            opt(&|r| r.zero.as_ref().and_then(|b| b.sizes[k])),
        ));
    }
    cols.push(Column::new(
        "zero_emission_lcc_eur_per_km".into(),
        opt(&|r| r.zero.as_ref().and_then(|b| b.lcc_eur_per_km)),
    ));
    cols.push(Column::new("zero_emission_premium_eur_per_km".into(), opt(&Row::premium)));
    cols.push(Column::new(
        "diesel_baseline_co2_wtw_t_per_year".into(),
        opt(&|r| r.baseline.as_ref().and_then(|b| b.co2_wtw_t_per_year)),
    ));
    cols.push(Column::new("co2_saving_vs_diesel_t_per_year".into(), opt(&Row::co2_saving)));
    cols.push(string_lists(
        "best_charger_stations",
        &rows.iter().map(|r| charger_stations(r.best.as_ref(), &r.info.track)).collect::<Vec<_>>(),
    ));
    cols.push(string_lists(
        "zero_emission_charger_stations",
        &rows.iter().map(|r| charger_stations(r.zero.as_ref(), &r.info.track)).collect::<Vec<_>>(),
    ));
    DataFrame::new(n, cols).map_err(|e| anyhow::anyhow!("summary table: {e}"))
}

fn markdown(rows: &[Row], missing: &[String]) -> String {
    let mut md = String::from("# Region summary\n\n");
    let km: f64 = rows.iter().map(|r| r.info.track.length_m()).sum::<f64>() / 1e3;
    let mut per: BTreeMap<&str, usize> = BTreeMap::new();
    for r in rows {
        *per.entry(r.best.as_ref().map_or("none feasible", |b| b.architecture.as_str())).or_default() += 1;
    }
    let zero_best = rows.iter().filter(|r| r.best.as_ref().is_some_and(|b| b.zero_emission)).count();
    let saving: f64 = rows.iter().filter_map(Row::co2_saving).sum();
    let _ = writeln!(md, "- tracks: {} ({km:.1} track-km)", rows.len());
    let _ = writeln!(md, "- recommended (lowest life-cycle cost of the feasible designs):");
    for (a, n) in &per {
        let _ = writeln!(md, "  - {a}: {n}");
    }
    let _ = writeln!(md, "- zero-emission recommended: {zero_best} of {}", rows.len());
    let _ = writeln!(
        md,
        "- CO₂ (well-to-wheel) saved against today's diesel ({DIESEL_BASELINE}), one train per track: {saving:.0} t a year"
    );
    if !missing.is_empty() {
        let _ = writeln!(md, "- left out (no results, or the file does not read): {}", missing.join(", "));
    }
    md.push_str("\n| track | line | km | wire | recommended | LCC €/km | zero-emission best | premium €/km | CO₂ saved t/a | chargers at |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.2}"));
        let describe = |b: &Option<Best>| {
            b.as_ref().map_or("none feasible".to_string(), |b| format!("{} ({})", b.architecture, sizes_text(b)))
        };
        let (premium, saved) = (r.premium(), r.co2_saving());
        let chargers = charger_stations(r.best.as_ref(), &r.info.track);
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.0} % | {} | {} | {} | {} | {} | {} |",
            r.info.track.id,
            r.info.line.as_deref().unwrap_or(&r.info.track.name),
            r.info.track.length_m() / 1e3,
            r.info.electrified_share * 100.0,
            describe(&r.best),
            f(r.best.as_ref().and_then(|b| b.lcc_eur_per_km)),
            describe(&r.zero),
            f(premium),
            saved.map_or("—".into(), |v| format!("{v:.0}")),
            if chargers.is_empty() { "—".into() } else { chargers.join(", ") },
        );
    }
    md
}

/// Each track's routed legs from `paths.geojson` as (lon, lat) lines; empty without it.
fn read_paths(path: &Path) -> BTreeMap<String, Vec<Vec<[f64; 2]>>> {
    let mut out: BTreeMap<String, Vec<Vec<[f64; 2]>>> = BTreeMap::new();
    let Ok(text) = std::fs::read_to_string(path) else { return out };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return out };
    for f in v["features"].as_array().into_iter().flatten() {
        let (Some(track), Some(coords)) = (f["properties"]["track"].as_str(), f["geometry"]["coordinates"].as_array())
        else {
            continue;
        };
        let line: Vec<[f64; 2]> =
            coords.iter().filter_map(|c| Some([c.get(0)?.as_f64()?, c.get(1)?.as_f64()?])).collect();
        out.entry(track.to_string()).or_default().push(line);
    }
    out
}

/// A track's geometry: its routed legs, else the line through its stations' coordinates.
fn lines_of(r: &Row, paths: &BTreeMap<String, Vec<Vec<[f64; 2]>>>) -> Vec<Vec<[f64; 2]>> {
    if let Some(p) = paths.get(&r.info.track.id) {
        return p.clone();
    }
    let pts: Vec<[f64; 2]> = r.info.track.stations.iter().filter_map(|s| Some([s.lon_deg?, s.lat_deg?])).collect();
    if pts.len() >= 2 { vec![pts] } else { vec![] }
}

fn geojson(
    rows: &[Row],
    paths: &BTreeMap<String, Vec<Vec<[f64; 2]>>>,
    catalog: &ArchitectureCatalog,
) -> serde_json::Value {
    let round = |v: f64| (v * 1e7).round() / 1e7;
    let features: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let lines: Vec<Vec<[f64; 2]>> = lines_of(r, paths)
                .into_iter()
                .map(|l| l.into_iter().map(|p| [round(p[0]), round(p[1])]).collect())
                .collect();
            let arch = r.best.as_ref().map(|b| b.architecture.clone());
            serde_json::json!({
                "type": "Feature",
                "geometry": {"type": "MultiLineString", "coordinates": lines},
                "properties": {
                    "track": r.info.track.id, "name": r.info.track.name, "line": r.info.line,
                    "best_architecture": arch,
                    "best_sizes": r.best.as_ref().map(sizes_text),
                    "best_lcc_eur_per_km": r.best.as_ref().and_then(|b| b.lcc_eur_per_km),
                    "best_zero_emission_architecture": r.zero.as_ref().map(|b| b.architecture.clone()),
                    "zero_emission_premium_eur_per_km": r.premium(),
                    "stroke": arch.as_deref().map_or("#999999", |a| color_of(catalog, a)),
                },
            })
        })
        .collect();
    serde_json::json!({"type": "FeatureCollection", "features": features})
}

/// The lines on a map (equirectangular, scaled by the cosine of the mean latitude) coloured
/// by recommendation, the legend beside it, and a bar chart of tracks per architecture.
fn svg(rows: &[Row], paths: &BTreeMap<String, Vec<Vec<[f64; 2]>>>, catalog: &ArchitectureCatalog) -> String {
    let (w, h, map_w, margin): (f64, f64, f64, f64) = (1000.0, 560.0, 600.0, 30.0);
    let lines: Vec<(Vec<Vec<[f64; 2]>>, &str)> = rows
        .iter()
        .map(|r| (lines_of(r, paths), r.best.as_ref().map_or("#999999", |b| color_of(catalog, &b.architecture))))
        .collect();
    let pts: Vec<[f64; 2]> = lines.iter().flat_map(|(l, _)| l.iter().flatten().copied()).collect();
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="{margin}" y="20" font-size="15">Recommended propulsion per line (lowest life-cycle cost of the feasible designs)</text>"#
    );
    if !pts.is_empty() {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &pts {
            (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
        }
        let k = ((y0 + y1) / 2.0).to_radians().cos();
        let span = ((x1 - x0) * k).max(y1 - y0).max(1e-6);
        let scale = (map_w - 2.0 * margin).min(h - 2.0 * margin - 30.0) / span;
        let px = |p: [f64; 2]| (margin + (p[0] - x0) * k * scale, 40.0 + (y1 - p[1]) * scale);
        for (legs, color) in &lines {
            for leg in legs {
                let d: Vec<String> = leg.iter().map(|&p| px(p)).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = write!(
                    out,
                    r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="3"/>"#,
                    d.join(" ")
                );
            }
        }
        let bar_km = 10f64.powf(((span * 111.0 / 4.0).log10()).floor());
        let _ = write!(
            out,
            r##"<line x1="{margin}" y1="{y}" x2="{x2:.1}" y2="{y}" stroke="#333" stroke-width="2"/><text x="{margin}" y="{ty}">{bar_km} km</text>"##,
            y = h - 20.0,
            ty = h - 26.0,
            x2 = margin + bar_km / 111.0 * scale,
        );
    }
    // Tracks per recommended architecture.
    let mut per: BTreeMap<usize, (String, usize)> = BTreeMap::new();
    for r in rows {
        let (i, id) = r.best.as_ref().map_or((usize::MAX, "none feasible".to_string()), |b| {
            (
                catalog.architectures.iter().position(|a| a.id == b.architecture).unwrap_or(usize::MAX - 1),
                b.architecture.clone(),
            )
        });
        per.entry(i).or_insert((id, 0)).1 += 1;
    }
    let max = per.values().map(|(_, n)| *n).max().unwrap_or(1) as f64;
    let (bx, bw) = (map_w + 160.0, w - map_w - 190.0);
    let _ = write!(out, r#"<text x="{}" y="52">Tracks per recommended architecture</text>"#, map_w + 10.0);
    for (row, (_, (id, n))) in per.iter().enumerate() {
        let y = 70.0 + 26.0 * row as f64;
        let color = color_of(catalog, id);
        let _ = write!(
            out,
            r#"<text x="{}" y="{}" text-anchor="end">{}</text><rect x="{bx}" y="{}" width="{:.1}" height="18" fill="{color}"/><text x="{:.1}" y="{}">{n}</text>"#,
            bx - 6.0,
            y + 13.0,
            xml_escape(id),
            y,
            bw * *n as f64 / max,
            bx + bw * *n as f64 / max + 4.0,
            y + 13.0
        );
    }
    out.push_str("</svg>\n");
    out
}
