//! `torpa summarize`: the region's answer at a glance, from the tracks (`torpa tracks`) and
//! the optimisation results (`torpa batch`'s `best/`): one row per track with the recommended
//! architecture (lowest life-cycle cost of all feasible designs), the best zero-emission one
//! and what it costs over the best, the CO₂ saved against today's diesel, and the
//! infrastructure each needs. Writes `summary.parquet`, `summary.md` (region totals first),
//! `summary.geojson` (each line with its recommendation), `summary.svg` (the lines on a map
//! coloured by recommendation, labelled, with their stations, and tracks per architecture)
//! and `plots/region=R/<track>.svg`, each track's Pareto plot on axes common to its region's tracks.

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
    /// Output folder: summary.parquet, summary.md, summary.geojson, summary.svg and plots/.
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

/// One track's front and feasible designs from `pareto/` and `designs/`, as the Pareto plot
/// takes them (architectures as catalogue indices).
struct TrackFront {
    objectives: Vec<String>,
    evaluated: usize,
    cloud: Vec<Vec<f64>>,
    front: Vec<(usize, Vec<f64>)>,
}

fn read_front(results: &Path, region: &str, track: &str, catalog: &ArchitectureCatalog) -> anyhow::Result<TrackFront> {
    let part = |table: &str| {
        results.join(table).join(format!("region={region}")).join(format!("track={track}")).join("part-0.parquet")
    };
    let (designs, pareto) = (
        crate::output::parquet::read_checked(&part("designs"))?,
        crate::output::parquet::read_checked(&part("pareto"))?,
    );
    let objectives: Vec<String> =
        designs.get_column_names().iter().filter_map(|c| c.strip_prefix("objective_").map(str::to_string)).collect();
    let points = |df: &DataFrame| -> anyhow::Result<Vec<Option<Vec<f64>>>> {
        let cols: Vec<Vec<Option<f64>>> =
            objectives.iter().map(|o| f64_col(df, &format!("objective_{o}"))).collect::<anyhow::Result<_>>()?;
        Ok((0..df.height()).map(|i| cols.iter().map(|c| c[i]).collect()).collect())
    };
    let feasible = bool_col(&designs, "feasible")?;
    let cloud = points(&designs)?.into_iter().zip(feasible).filter_map(|(o, f)| o.filter(|_| f)).collect();
    let arch = str_col(&pareto, "architecture")?;
    let front = points(&pareto)?
        .into_iter()
        .zip(arch)
        .filter_map(|(o, a)| {
            let a = a?;
            Some((catalog.architectures.iter().position(|c| c.id == a).unwrap_or(usize::MAX), o?))
        })
        .collect();
    Ok(TrackFront { objectives, evaluated: designs.height(), cloud, front })
}

/// Each track's Pareto plot, on axes and a marker scale common to its region's tracks, into
/// `out/plots/`; a track whose tables do not read is left out with a warning.
fn write_fronts(rows: &[Row], results: &Path, out: &Path, catalog: &ArchitectureCatalog) -> anyhow::Result<()> {
    let names: Vec<String> = catalog.architectures.iter().map(|a| a.name.clone()).collect();
    let mut fronts: Vec<(&Row, TrackFront)> = Vec::new();
    for r in rows {
        match read_front(results, &r.region, &r.info.track.id, catalog) {
            Ok(f) => fronts.push((r, f)),
            Err(e) => tracing::warn!(track = %r.info.track.id, "no Pareto plot: {e:#}"),
        }
    }
    let plots: Vec<(&Row, crate::output::pareto::FrontPlot)> = fronts
        .iter()
        .map(|(r, f)| {
            let plot = crate::output::pareto::FrontPlot {
                title: &r.info.track.name,
                objectives: &f.objectives,
                architectures: &names,
                evaluated: f.evaluated,
                cloud: f.cloud.clone(),
                front: f.front.clone(),
            };
            (*r, plot)
        })
        .collect();
    let regions: std::collections::BTreeSet<&str> = plots.iter().map(|(r, _)| r.region.as_str()).collect();
    for region in regions {
        let mine: Vec<&(&Row, crate::output::pareto::FrontPlot)> =
            plots.iter().filter(|(r, _)| r.region == region).collect();
        let scales = crate::output::pareto::Scales::covering(&mine.iter().map(|(_, p)| p).collect::<Vec<_>>());
        for (r, p) in mine {
            let path = out.join("plots").join(format!("region={region}")).join(format!("{}.svg", r.info.track.id));
            ddm::atomic::write(&path, crate::output::pareto::svg(p, scales.as_ref()).as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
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
    write_fronts(&rows, &args.results, &args.out, catalog)?;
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
pub fn read_paths(path: &Path) -> BTreeMap<String, Vec<Vec<[f64; 2]>>> {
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

/// A line's label on the map: its ref ("S5", "RB68"), or its name cut to 14 characters where
/// it has no ref.
fn map_label(line: &str) -> String {
    if line.chars().count() <= 14 {
        line.to_string()
    } else {
        format!("{}…", line.chars().take(13).collect::<String>())
    }
}

/// A line's name in the map's list, without the ref it begins with ("S5: S-Bahn S5: …").
fn list_name(r: &Row) -> &str {
    let name = r.info.track.name.as_str();
    match r.info.line.as_deref().and_then(|l| name.strip_prefix(l)) {
        Some(rest) if !rest.trim_start_matches([':', ' ']).is_empty() => rest.trim_start_matches([':', ' ']),
        _ => name,
    }
}

/// A label's box on the map, to keep labels from covering one another.
#[derive(Clone, Copy)]
struct LabelBox(f64, f64, f64, f64);

impl LabelBox {
    fn around(x: f64, y: f64, chars: usize, size: f64) -> LabelBox {
        let w = 0.62 * size * chars as f64 + 6.0;
        LabelBox(x - w / 2.0, y - size, x + w / 2.0, y + 4.0)
    }
    fn overlaps(&self, o: &LabelBox) -> bool {
        self.0 < o.2 && o.0 < self.2 && self.1 < o.3 && o.1 < self.3
    }
}

/// The point at `share` of a polyline's length (in map pixels).
fn point_along(points: &[(f64, f64)], share: f64) -> Option<(f64, f64)> {
    let lengths: Vec<f64> = points.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).collect();
    let total: f64 = lengths.iter().sum();
    let mut left = share.clamp(0.0, 1.0) * total;
    for (k, l) in lengths.iter().enumerate() {
        if left <= *l && *l > 0.0 {
            let f = left / l;
            let (a, b) = (points[k], points[k + 1]);
            return Some((a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1)));
        }
        left -= l;
    }
    points.last().copied()
}

/// The region on a map (equirectangular, scaled by the cosine of the mean latitude): each line
/// coloured by its recommendation and labelled with its ref, dashed where no zero-emission
/// design is feasible, the stations with their names; beside it the lines with their
/// recommendation by name, and tracks per recommended architecture.
fn svg(rows: &[Row], paths: &BTreeMap<String, Vec<Vec<[f64; 2]>>>, catalog: &ArchitectureCatalog) -> String {
    let name_of =
        |id: &str| catalog.architectures.iter().find(|a| a.id == id).map_or(id.to_string(), |a| a.name.clone());
    let (map_w, margin, list_x): (f64, f64, f64) = (640.0, 30.0, 680.0);
    // Tracks per recommended architecture, in catalogue order.
    let mut per: BTreeMap<usize, (String, usize)> = BTreeMap::new();
    for r in rows {
        let (i, id) = r.best.as_ref().map_or((usize::MAX, String::new()), |b| {
            (
                catalog.architectures.iter().position(|a| a.id == b.architecture).unwrap_or(usize::MAX - 1),
                b.architecture.clone(),
            )
        });
        per.entry(i).or_insert((id, 0)).1 += 1;
    }
    let list_h = 40.0 + 32.0 * rows.len() as f64;
    let w = 1280.0;
    let h = (90.0 + list_h + 50.0 + 24.0 * per.len() as f64).max(600.0);
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="{margin}" y="22" font-size="15">Recommended propulsion per line (lowest life-cycle cost of the feasible designs)</text>"#
    );
    let lines: Vec<Vec<Vec<[f64; 2]>>> = rows.iter().map(|r| lines_of(r, paths)).collect();
    let pts: Vec<[f64; 2]> = lines.iter().flat_map(|l| l.iter().flatten().copied()).collect();
    let label = |r: &Row| map_label(r.info.line.as_deref().unwrap_or(&r.info.track.id));
    let color = |r: &Row| r.best.as_ref().map_or("#999999", |b| color_of(catalog, &b.architecture));
    if !pts.is_empty() {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &pts {
            (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
        }
        let k = ((y0 + y1) / 2.0).to_radians().cos();
        let span = ((x1 - x0) * k).max(y1 - y0).max(1e-6);
        let scale = (map_w - 2.0 * margin).min(h - 2.0 * margin - 60.0) / span;
        let px = |p: [f64; 2]| (margin + (p[0] - x0) * k * scale, 50.0 + (y1 - p[1]) * scale);
        for (r, legs) in rows.iter().zip(&lines) {
            let dash = if r.zero.is_none() { r#" stroke-dasharray="7 4""# } else { "" };
            for leg in legs {
                let d: Vec<String> = leg.iter().map(|&p| px(p)).map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = write!(
                    out,
                    r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="3"{dash}/>"#,
                    d.join(" "),
                    color(r)
                );
            }
        }
        // Stations, once each, named where the name does not cover another label.
        let mut placed: Vec<LabelBox> = Vec::new();
        let mut seen = std::collections::BTreeSet::new();
        let mut stations = Vec::new();
        for r in rows {
            for st in &r.info.track.stations {
                if let (Some(lat), Some(lon)) = (st.lat_deg, st.lon_deg)
                    && seen.insert(st.id.clone())
                {
                    stations.push((px([lon, lat]), st.name.clone()));
                }
            }
        }
        for ((x, y), _) in &stations {
            let _ = write!(
                out,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="3.5" fill="white" stroke="#222" stroke-width="1.2"/>"##
            );
        }
        // Line labels first (at a different share of each line's length, so that lines on one
        // track do not label one spot), then the station names around them.
        for (n, (r, legs)) in rows.iter().zip(&lines).enumerate() {
            let poly: Vec<(f64, f64)> = legs.iter().flatten().map(|&p| px(p)).collect();
            let text = label(r);
            let chosen = (0..12)
                .map(|t| ((n as f64 + 1.0) / (rows.len() as f64 + 1.0) + t as f64 * 0.07).fract())
                .filter_map(|share| point_along(&poly, share))
                .map(|(x, y)| (x, y - 8.0))
                .find(|&(x, y)| {
                    !placed.iter().any(|b| b.overlaps(&LabelBox::around(x, y, text.chars().count(), 11.0)))
                });
            if let Some((x, y)) = chosen {
                let b = LabelBox::around(x, y, text.chars().count(), 11.0);
                placed.push(b);
                let _ = write!(
                    out,
                    r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" rx="3" fill="white" stroke="{}" stroke-width="1.5"/><text x="{x:.1}" y="{y:.1}" font-size="11" text-anchor="middle">{}</text>"#,
                    b.0,
                    b.1 - 1.0,
                    b.2 - b.0,
                    b.3 - b.1 + 1.0,
                    color(r),
                    xml_escape(&text)
                );
            }
        }
        for ((x, y), name) in &stations {
            let b = LabelBox(*x + 5.0, *y - 12.0, *x + 8.0 + 5.3 * name.chars().count() as f64, *y + 1.0);
            if !placed.iter().any(|p| p.overlaps(&b)) {
                placed.push(b);
                let _ = write!(
                    out,
                    r##"<text x="{:.1}" y="{:.1}" font-size="9" fill="#333" stroke="white" stroke-width="3" paint-order="stroke">{}</text>"##,
                    x + 6.0,
                    y - 3.0,
                    xml_escape(name)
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
    // The lines: ref and name, the recommendation and the zero-emission answer, by name.
    let _ = write!(
        out,
        r##"<text x="{list_x}" y="52" font-size="13">Lines (dashed on the map: no feasible zero-emission design)</text>"##
    );
    for (n, r) in rows.iter().enumerate() {
        let y = 74.0 + 32.0 * n as f64;
        let dash = if r.zero.is_none() { r#" stroke-dasharray="7 4""# } else { "" };
        let best = r.best.as_ref().map_or("no feasible design".to_string(), |b| {
            format!("{}, {}", name_of(&b.architecture), b.lcc_eur_per_km.map_or("—".into(), |v| format!("{v:.2} €/km")))
        });
        let zero = match (&r.zero, &r.best) {
            (Some(z), Some(b)) if z.architecture == b.architecture => "the recommendation is zero-emission".to_string(),
            (Some(z), _) => format!(
                "zero-emission: {}{}",
                name_of(&z.architecture),
                r.premium().map_or(String::new(), |p| format!(", +{p:.2} €/km"))
            ),
            (None, _) => "no feasible zero-emission design".to_string(),
        };
        // A line without a ref is labelled by its name: said once, not cut and then whole.
        let name = list_name(r);
        let title =
            if r.info.line.as_deref() == Some(name) { name.to_string() } else { format!("{}: {name}", label(r)) };
        let _ = write!(
            out,
            r##"<line x1="{list_x}" y1="{0}" x2="{1}" y2="{0}" stroke="{2}" stroke-width="3"{dash}/><text x="{3}" y="{4}">{5}</text><text x="{3}" y="{6}" fill="#555" font-size="11">{7}; {8}</text>"##,
            y - 4.0,
            list_x + 24.0,
            color(r),
            list_x + 32.0,
            y,
            xml_escape(&title),
            y + 14.0,
            xml_escape(&best),
            xml_escape(&zero),
        );
    }
    // Tracks per recommended architecture.
    let max = per.values().map(|(_, n)| *n).max().unwrap_or(1) as f64;
    let top = 74.0 + list_h;
    let (bx, bw) = (list_x + 330.0, w - list_x - 380.0);
    let _ = write!(
        out,
        r#"<text x="{list_x}" y="{}" font-size="13">Tracks per recommended architecture</text>"#,
        top - 14.0
    );
    for (row, (_, (id, n))) in per.iter().enumerate() {
        let y = top + 24.0 * row as f64;
        let (color, name) =
            if id.is_empty() { ("#999999", "none feasible".to_string()) } else { (color_of(catalog, id), name_of(id)) };
        let _ = write!(
            out,
            r#"<text x="{}" y="{}" text-anchor="end">{}</text><rect x="{bx}" y="{}" width="{:.1}" height="18" fill="{color}"/><text x="{:.1}" y="{}">{n}</text>"#,
            bx - 6.0,
            y + 13.0,
            xml_escape(&name),
            y,
            bw * *n as f64 / max,
            bx + bw * *n as f64 / max + 4.0,
            y + 13.0
        );
    }
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn best(architecture: &str, zero_emission: bool) -> Best {
        Best {
            architecture: architecture.into(),
            feasible: true,
            zero_emission,
            sizes: [None; N_SIZES],
            lcc_eur_per_km: Some(2.5),
            co2_wtw_kg_per_km: Some(5.0),
            co2_wtw_t_per_year: Some(400.0),
        }
    }

    /// The map labels each line, draws every station once, names architectures as the plots
    /// do, and dashes a line with no feasible zero-emission design (issue 20, item 8).
    #[test]
    fn the_map_labels_lines_draws_stations_and_marks_lines_without_a_zero_emission_design() {
        let track = ddm::track::read_track_str(crate::DEFAULT_TRACK, "ulm").unwrap();
        let catalog = crate::defaults::default_catalog().unwrap();
        let row = |line: &str, zero: Option<Best>| Row {
            info: TrackInfo { track: track.clone(), line: Some(line.into()), timetable: None, electrified_share: 0.0 },
            region: "r".into(),
            best: Some(best("diesel_flywheel", false)),
            zero,
            baseline: None,
        };
        let rows = [row("RE 17", None), row("RB 99", Some(best("battery_electric", true)))];
        let svg = svg(&rows, &BTreeMap::new(), &catalog);
        assert!(svg.contains(">RE 17<") && svg.contains(">RB 99<"), "each line labelled on the map");
        let stations = track.stations.iter().filter(|s| s.lat_deg.is_some()).count();
        assert_eq!(svg.matches(r##"stroke="#222""##).count(), stations, "each station once, though two lines call");
        let name = |id: &str| catalog.architectures.iter().find(|a| a.id == id).unwrap().name.clone();
        assert!(
            svg.contains(&xml_escape(&name("diesel_flywheel"))) && svg.contains(&xml_escape(&name("battery_electric")))
        );
        assert!(!svg.contains(">diesel_flywheel<") && !svg.contains("battery_electric"), "names, not ids");
        // The line without a zero-emission design is dashed, on the map and in the list.
        assert!(svg.contains("no feasible zero-emission design"));
        assert_eq!(svg.matches("stroke-dasharray").count(), 2, "its map line and its list entry");
    }
}
