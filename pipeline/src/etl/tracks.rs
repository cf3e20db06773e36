//! `torpa tracks`: the stages wired together for one region —
//! fetch → osm → graph → gtfs + stations → line plans → route each plan's stops → DEM profile
//! → sections → XML tracks, with `index.parquet`, `stations.parquet`, `paths.geojson` and the
//! quality report (`report.json`, `report.md`) beside them.
//!
//! A line that fails (no route, no elevation) is reported with its stage and reason; the
//! others are still written. A source that cannot be read stops the run before anything is
//! written, naming the source and the stage.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use ddm::track::{Provenance, Section, SourceRef, Station, SupplyType, Track};
use rayon::prelude::*;
use serde::Serialize;

use super::dem::{Dem, ProfileRules};
use super::fetch::Fetcher;
use super::geom::distance_m;
use super::graph::{Candidate, Route, RouteRules, TrackGraph};
use super::osm::{RailNetwork, read_network};
use super::plan::{LinePlan, Matcher, PlanSource, PlannedStop, STOP_TRACK_RADIUS_M, plan_region};
use super::region::{Region, fetch};
use super::section::{PathPoint, SectionRules, subsections};

/// One stop pair of a track, as routed.
#[derive(Debug, Clone, Serialize)]
pub struct PairReport {
    pub from: String,
    pub to: String,
    pub length_m: f64,
    pub direct_m: f64,
    /// Routed length over the straight line.
    pub detour_ratio: f64,
    pub reversals: usize,
    /// The train reverses in the start station.
    pub reversal_in_station: bool,
    /// Departure to arrival in the timetable, s (none for OSM-relation lines).
    pub scheduled_s: Option<f64>,
    /// Minimum running time of the reference train on the routed path, s.
    pub min_time_s: Option<f64>,
}

/// One row of `index.parquet` and of the report.
/// `torpa tracks`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Region config (config/regions/*.toml).
    #[arg(long)]
    pub region: std::path::PathBuf,
    /// Read sources from this folder instead of the network (default: TORPA_MIRROR).
    #[arg(long)]
    pub mirror: Option<std::path::PathBuf>,
    /// Download cache.
    #[arg(long, default_value = "out/cache")]
    pub cache: std::path::PathBuf,
    /// Output folder: the track XML files, index.parquet, services.parquet,
    /// stations.parquet, paths.geojson, report.json and report.md.
    #[arg(long)]
    pub out: std::path::PathBuf,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrackReport {
    pub track: String,
    /// Its service: trips, layovers, vehicles, train-km (services.parquet); set once built.
    pub service: Option<super::service::LineService>,
    pub line: String,
    pub name: String,
    pub source: PlanSource,
    /// GTFS route id or OSM relation id.
    pub route_ids: String,
    pub stations: Vec<String>,
    pub length_m: f64,
    pub electrified_share: f64,
    /// Share of length whose speed limit came from OSM (the rest: the default).
    pub speed_from_osm_share: f64,
    pub default_speed_kmh: f64,
    /// What was taken where OSM is silent, and on what ground.
    pub defaults: String,
    /// Share of length whose electrification came from an OSM `electrified` tag (the rest:
    /// taken as not electrified).
    pub supply_from_osm_share: f64,
    /// Where the track times come from: "gtfs" or "min-time + 7 %".
    pub timetable: String,
    pub unmatched_stops: Vec<String>,
    /// Stops of the line beyond the extract: the track is clipped to its covered stops.
    pub clipped_stops: Vec<String>,
    pub unroutable_pairs: Vec<String>,
    pub detour_ratio_max: f64,
    /// Largest reference-train minimum time over the timetable's running time: above 1 the
    /// timetable cannot be kept on the routed path (a detour, or speed limits too low).
    pub timetable_ratio_max: Option<f64>,
    pub dem_voids_filled: usize,
    pub grade_min_permille: f64,
    pub grade_max_permille: f64,
    pub pairs: Vec<PairReport>,
    pub file: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct RegionReport {
    pub region: String,
    /// west, south, east, north.
    pub bbox: [f64; 4],
    /// Rail ways in the extract, and way nodes outside it: lines leaving the covered area are
    /// clipped to their covered stop pairs.
    pub osm_rail_ways: usize,
    pub osm_nodes_outside_extract: usize,
    /// SHA-256 of every source read.
    pub sources: BTreeMap<String, String>,
    pub tracks: Vec<TrackReport>,
    /// Lines not built, with the stage and reason.
    pub failed: Vec<String>,
    /// Plans not built because another has the same stations, or no two covered stops.
    pub skipped: Vec<String>,
    pub stations: Vec<PlannedStop>,
    pub warnings: Vec<String>,
    pub notes: Vec<String>,
}

/// Default speed where OSM has no maxspeed [E]: a typical regional line; counted in the report.
pub const DEFAULT_SPEED_KMH: f64 = 100.0;

/// Where a track's times come from (`timetable` in the index): the GTFS feed; the reference
/// train's minimum time + the margin; or both, GTFS where it has running times.
pub const TIMETABLE_KINDS: [&str; 3] = ["gtfs", "min-time + 7 %", "gtfs, min-time + 7 % where it has no running time"];
/// The defaults, as the report states them.
const DEFAULTS_TEXT: &str = "speed: 100 km/h where a way has no maxspeed (estimate: a typical German regional line); \
    supply: none where a way has no electrified tag (estimate: untagged lines are mostly not electrified); \
    dwell: 30 s where there is no timetable (estimate)";
/// Dwell where the timetable has none (OSM relations), s [E].
const DEFAULT_DWELL_S: f64 = 30.0;
/// Margin on the minimum running time where no timetable is known [E: a typical running-time
/// supplement of German regional timetables is 3–7 %, plus rounding].
const TIME_MARGIN: f64 = 0.07;

/// The track time of a section without timetable: its minimum running time + 7 %, rounded up
/// to the second (not to 10 s, which made the margin 7–13 %: 160 s became 180 s).
fn track_time_from_minimum(min_running_s: f64) -> f64 {
    (min_running_s * (1.0 + TIME_MARGIN)).ceil()
}
/// Tunnel portals lie in cuttings whose slopes the DEM reads instead of the rails: elevation
/// within this distance of a portal is interpolated like the tunnel itself, m (estimate).
const PORTAL_MARGIN_M: f64 = 250.0;
/// Routing cost per metre a stop is placed away from its position (estimate).
const SNAP_COST_PER_M: f64 = 2.0;
/// Tracks considered per stop (estimate: the platform tracks of a mid-size station).
const CANDIDATES_PER_STOP: usize = 4;

/// Everything the per-line stage reads, built once.
struct Inputs<'a> {
    net: &'a RailNetwork,
    graph: &'a TrackGraph,
    dem: &'a Dem,
    rules: RouteRules,
    vt612: &'a ddm::Vehicle,
}

pub fn build_region(
    region: &Region,
    mirror: Option<PathBuf>,
    cache: PathBuf,
    out: &Path,
) -> anyhow::Result<RegionReport> {
    let fetcher = Fetcher::new(cache, mirror, std::time::Duration::from_secs(60))?;
    let osm_path = fetch(&fetcher, &region.osm.source).context("stage fetch (osm)")?;
    let mut warnings = Vec::new();
    let (mut dem_paths, mut dem_names, mut missing_tiles) = (Vec::new(), Vec::new(), Vec::new());
    for s in region.dem_sources() {
        match fetch(&fetcher, &s) {
            Ok(p) => {
                dem_paths.push(p);
                dem_names.push(s.name.clone());
            }
            // A tile of a pattern that is not there: the sea, beyond the data set, or not mirrored.
            Err(e) if s.tile && e.downcast_ref::<super::fetch::NotFound>().is_some() => {
                warnings.push(format!(
                    "elevation tile {} is not there: skipped (the sea, beyond the data set, or missing from the mirror)",
                    s.name
                ));
                missing_tiles.push(s.name.clone());
            }
            Err(e) => return Err(e.context("stage fetch (dem)")),
        }
    }

    let gtfs_paths: Vec<PathBuf> = region
        .gtfs
        .sources
        .iter()
        .map(|s| fetch(&fetcher, s))
        .collect::<anyhow::Result<_>>()
        .context("stage fetch (gtfs)")?;
    let stations_path = match &region.stations {
        Some(s) => Some(fetch(&fetcher, &s.source).context("stage fetch (stations)")?),
        None => None,
    };

    let filter = region.osm.filter();
    let mut net = read_network(&osm_path, &filter).context("stage osm")?;
    if net.ways.is_empty() {
        bail!(
            "stage osm: {} holds no rail ways (railway={} after the usage/service filters; {} seen before them): region {} has no rail to build tracks on",
            osm_path.display(),
            filter.kinds.join("/"),
            net.rail_ways_seen,
            region.name
        );
    }
    if dem_paths.is_empty() {
        bail!(
            "stage dem: none of the region's elevation rasters is there ({}): expected at least one covering the area \
             — with an offline mirror (--mirror), put the tiles into it; without one, check the region's [dem]",
            if missing_tiles.is_empty() { "the region names none".to_string() } else { missing_tiles.join(", ") }
        );
    }
    let dem = Dem::open(&dem_paths).context("stage dem")?;
    let mut feeds = Vec::new();
    for p in &gtfs_paths {
        let feed = super::gtfs::read_rail(p).with_context(|| format!("stage gtfs: {}", p.display()))?;
        warnings.extend(feed.warnings.iter().cloned());
        feeds.push((p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), feed));
    }
    let db = match &stations_path {
        Some(p) => Some(super::stations::read_db_stations(p).context("stage stations")?),
        None => None,
    };
    // Keyed by source name (not by cache path), so that the outputs do not depend on where
    // the cache is.
    let mut sources = BTreeMap::new();
    let names = std::iter::once(region.osm.source.name.clone())
        .chain(dem_names)
        .chain(region.gtfs.sources.iter().map(|s| s.name.clone()))
        .chain(region.stations.as_ref().map(|s| s.source.name.clone()))
        .collect::<Vec<_>>();
    let all_paths = std::iter::once(&osm_path).chain(&dem_paths).chain(&gtfs_paths).chain(stations_path.as_ref());
    for (name, p) in names.into_iter().zip(all_paths) {
        let sha = match fetcher.cached_sha256(&name, p) {
            Some(sha) => sha,
            None => super::fetch::sha256_file(p)?,
        };
        sources.insert(name, sha);
    }

    let rules = RouteRules::default();
    // The service a line without a timetable is given: the design settings' defaults, as the
    // optimisation assumes them (config/design.toml, embedded).
    let design = crate::design::config::DesignConfig::parse(
        crate::defaults::embedded("design.toml"),
        "config/design.toml (embedded)",
    )?;
    let service_defaults = super::service::Defaults {
        annual_km: design.service.annual_km,
        daily_range_km: design.service.daily_range_km,
        turnaround_s: design.service.turnaround_s,
    };
    let graph = TrackGraph::new(&net, &rules);
    // Every later stage finds a node's coordinates in the graph: a country's map of them is
    // hundreds of MB.
    net.nodes = Default::default();
    let matcher = Matcher::new(&net, &graph, db);
    let (plans, skipped) = plan_region(region, &net, &feeds, &matcher);
    // The reference train for minimum running times, read once.
    let vt612 = ddm::Vehicle::from_toml(crate::DEFAULT_VEHICLE, crate::DEFAULT_VEHICLE_NAME)?;
    let inputs = Inputs { net: &net, graph: &graph, dem: &dem, rules, vt612: &vt612 };
    // A progress bar on a terminal (indicatif draws nothing when stderr is not one, as in CI).
    let bar = crate::logging::progress_bar(plans.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} lines, {elapsed} (eta {eta})")
            .expect("valid template"),
    );
    let built: Vec<anyhow::Result<Built>> = plans
        .par_iter()
        .map(|p| {
            let r = build_plan(&inputs, p);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();

    let mut report = RegionReport {
        region: region.name.clone(),
        bbox: region.bbox,
        osm_rail_ways: net.rail_ways_seen,
        osm_nodes_outside_extract: net.missing_nodes,
        sources,
        tracks: vec![],
        failed: vec![],
        skipped,
        stations: vec![],
        warnings,
        notes: vec![
            "stop order and times from GTFS where a feed covers the line, else from OSM route relations (train, light_rail by default)".into(),
            format!(
                "without a timetable: track times = minimum running time of a VT612 + {:.0} % (estimate), dwell {DEFAULT_DWELL_S} s (estimate)",
                TIME_MARGIN * 100.0
            ),
            format!(
                "speed limits without OSM maxspeed: {DEFAULT_SPEED_KMH} km/h (estimate); supply without an electrified tag: none"
            ),
            "elevation: running median 200 m, at most 40 ‰ (EBO §7 branch-line limit), moving average 400 m".into(),
        ],
    };
    // What a killed run left (hidden temporaries of its XML files and tables) goes first.
    let stale = ddm::atomic::clean_stale(out);
    if stale > 0 {
        tracing::info!(out = %out.display(), files = stale, "removed temporary files a killed run left");
    }
    // Made here, and removed again when no track is built: a failed run leaves no empty folder.
    let created = !out.exists();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut paths = Vec::new();
    let mut stations: BTreeMap<String, PlannedStop> = BTreeMap::new();
    for (plan, result) in plans.iter().zip(built) {
        report.warnings.extend(plan.warnings.iter().cloned());
        match result {
            Ok((track, mut tr, legs)) => {
                report.warnings.extend(track_warnings(&track, tr.speed_from_osm_share, tr.default_speed_kmh));
                let route = match plan.source {
                    PlanSource::Osm { relation } => net.routes.iter().find(|r| r.id == relation),
                    PlanSource::Gtfs { .. } => None,
                };
                let running_s: f64 = track.sections.iter().filter_map(|s| s.track_time_s).sum();
                tr.service = Some(super::service::line_service(
                    plan,
                    &track.id,
                    tr.length_m / 1e3,
                    running_s,
                    &feeds,
                    route,
                    &service_defaults,
                ));
                let file = out.join(format!("{}.xml", track.id));
                ddm::track::write_track(&track, &file).with_context(|| format!("writing {}", file.display()))?;
                tr.file = format!("{}.xml", track.id); // relative to the output folder
                for s in &plan.stops {
                    stations.entry(s.station_id()).or_insert_with(|| s.clone());
                }
                paths.push(legs);
                report.tracks.push(tr);
            }
            Err(e) => report.failed.push(format!("{} ({}): {e:#}", plan.id, plan.name)),
        }
    }
    report.stations = stations.into_values().collect();
    if report.tracks.is_empty() {
        if created {
            let _ = std::fs::remove_dir(out);
        }
        let reason = if !report.failed.is_empty() {
            report.failed.join("; ")
        } else if !report.skipped.is_empty() {
            report.skipped.join("; ")
        } else {
            // Nothing failed and nothing was skipped: there was nothing to build.
            "no line to build: no route relation (route=train, light_rail) of the OSM extract and no rail pattern of a GTFS feed \
             calls at two stations inside the region's bbox — check the bbox, that the extract holds the route \
             relations (not only the ways), and the feeds' route types (2, 100–117)"
                .to_string()
        };
        bail!(
            "region {}: no track could be built ({} line plans from {} train routes and {} GTFS feeds): {reason}",
            region.name,
            plans.len(),
            net.routes.len(),
            feeds.len(),
        );
    }
    super::report::write_all(&report, &paths, out)?;
    remove_stale_tracks(out, &report)?;
    Ok(report)
}

/// What the report must raise about a built track, not only show in a column: a gradient at
/// the smoothed profile's cap over more than 100 m (the DEM read a cutting, a bridge or a
/// tunnel the OSM tags miss, or the line really is that steep), and speed limits that are all
/// the default (OSM has none on the line).
fn track_warnings(track: &Track, speed_from_osm_share: f64, default_speed_kmh: f64) -> Vec<String> {
    let mut out = Vec::new();
    let cap = super::dem::ProfileRules::default().max_grade_permille.unwrap_or(f64::INFINITY);
    for (i, section) in track.sections.iter().enumerate() {
        let at_cap: f64 = section
            .subsections
            .iter()
            .filter(|s| (s.altitude_difference_m / s.length_m * 1e3).abs() >= cap - 0.05)
            .map(|s| s.length_m)
            .sum();
        if at_cap > 100.0 {
            out.push(format!(
                "track {}: section {i} ({} → {}) has {at_cap:.0} m at the {cap:.0} ‰ cap of the smoothed profile: \
                 check the elevation there (a cutting, bridge or tunnel the OSM tags miss?)",
                track.id,
                track.station(&section.from).map_or(section.from.as_str(), |s| s.name.as_str()),
                track.station(&section.to).map_or(section.to.as_str(), |s| s.name.as_str()),
            ));
        }
    }
    if speed_from_osm_share <= 0.0 {
        out.push(format!(
            "track {}: no speed limit from OSM on the whole line: every limit is the default {} km/h (estimate), so \
             its running times and energy are rough",
            track.id, default_speed_kmh
        ));
    }
    out
}

/// Tracks of an earlier run into the same folder that this run did not build would disagree
/// with the index: removed.
fn remove_stale_tracks(out: &Path, report: &RegionReport) -> anyhow::Result<()> {
    let current: std::collections::HashSet<&str> = report.tracks.iter().map(|t| t.file.as_str()).collect();
    for e in std::fs::read_dir(out).with_context(|| format!("listing {}", out.display()))? {
        let name = e?.file_name().to_string_lossy().into_owned();
        let ours = (name.starts_with("gtfs-") || name.starts_with("osm-")) && name.ends_with(".xml");
        if ours && !current.contains(name.as_str()) {
            std::fs::remove_file(out.join(&name)).with_context(|| format!("removing stale {name}"))?;
            tracing::info!("removed {name}: not built in this run");
        }
    }
    Ok(())
}

/// A track, its report row and the routed path of each section (lat, lon).
pub type Built = (Track, TrackReport, Vec<Vec<(f64, f64)>>);

/// Route a line's stops: each stop may sit on any of its candidate tracks; the choice that
/// makes the line's whole path cheapest wins (Viterbi over the stops). A pair without any
/// route is `None`, and the search restarts after it.
fn route_calls(graph: &TrackGraph, cands: &[Vec<Candidate>], rules: &RouteRules) -> Vec<Option<Route>> {
    struct Choice {
        cost: f64,
        back: Option<(usize, Route)>,
    }
    let fresh = |c: &[Candidate]| -> Vec<Choice> {
        c.iter().map(|c| Choice { cost: SNAP_COST_PER_M * c.distance_m, back: None }).collect()
    };
    let best = |layer: &[Choice]| -> usize {
        (0..layer.len()).min_by(|&a, &b| layer[a].cost.total_cmp(&layer[b].cost)).unwrap_or(0)
    };
    let mut layers: Vec<Vec<Choice>> = vec![fresh(&cands[0])];
    for i in 1..cands.len() {
        let targets: Vec<usize> = cands[i].iter().map(|c| c.node).collect();
        // No line runs more than thrice the straight distance (+ 10 km) between two stops [E].
        let direct = distance_m(graph.coords[cands[i - 1][0].node], graph.coords[cands[i][0].node]);
        let max_cost = 3.0 * direct + 10_000.0;
        let mut layer: Vec<Choice> = cands[i].iter().map(|_| Choice { cost: f64::INFINITY, back: None }).collect();
        for (k, prev) in layers[i - 1].iter().enumerate() {
            if !prev.cost.is_finite() {
                continue;
            }
            for (j, r) in graph.route_many(cands[i - 1][k].node, &targets, rules, max_cost).into_iter().enumerate() {
                let Some(r) = r else { continue };
                let c = prev.cost
                    + r.length_m
                    + rules.reversal_cost_m * r.reversals as f64
                    + SNAP_COST_PER_M * cands[i][j].distance_m;
                if c < layer[j].cost {
                    layer[j] = Choice { cost: c, back: Some((k, r)) };
                }
            }
        }
        if layer.iter().all(|c| !c.cost.is_finite()) {
            layer = fresh(&cands[i]); // no route into stop i: start again from it
        }
        layers.push(layer);
    }
    let mut legs = vec![None; cands.len() - 1];
    let mut j = best(&layers[cands.len() - 1]);
    for i in (1..cands.len()).rev() {
        match layers[i][j].back.take() {
            Some((k, r)) => {
                legs[i - 1] = Some(r);
                j = k;
            }
            None => j = best(&layers[i - 1]),
        }
    }
    legs
}

fn station_of(s: &PlannedStop, elevation_m: Option<f64>) -> Station {
    let mut source = vec![];
    if let (Some(n), Some(sc)) = (&s.db_name, s.db_score) {
        source.push(format!("DB station list: {n} (score {sc:.2})"));
    }
    if let (Some(id), Some(sc)) = (s.osm_id, s.osm_score) {
        source.push(format!("OSM node {id} (score {sc:.2})"));
    }
    if let Some(g) = &s.gtfs_id {
        source.push(format!("GTFS stop {g}"));
    }
    Station {
        id: s.station_id(),
        name: s.name.clone(),
        ds100: s.ds100.clone(),
        eva: s.eva.clone(),
        lat_deg: Some(s.lat_deg),
        lon_deg: Some(s.lon_deg),
        elevation_m,
        source: Some(source.join("; ")),
        ..Default::default()
    }
}

/// Totals of a track, accumulated pair by pair.
#[derive(Default)]
struct Tally {
    length: f64,
    electrified: f64,
    speed_from_osm: f64,
    supply_from_osm: f64,
    voids: usize,
    grade_min: f64,
    grade_max: f64,
}

impl Tally {
    fn new() -> Tally {
        Tally { grade_min: f64::INFINITY, grade_max: f64::NEG_INFINITY, ..Default::default() }
    }

    fn add(&mut self, o: &Tally) {
        self.length += o.length;
        self.electrified += o.electrified;
        self.speed_from_osm += o.speed_from_osm;
        self.supply_from_osm += o.supply_from_osm;
        self.voids += o.voids;
        self.grade_min = self.grade_min.min(o.grade_min);
        self.grade_max = self.grade_max.max(o.grade_max);
    }
}

/// A stop pair whose path the elevation rasters do not cover: the line is clipped around it,
/// as around a pair OSM does not cover.
#[derive(Debug)]
struct DemGap(anyhow::Error);

impl std::fmt::Display for DemGap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for DemGap {}

fn build_plan(inp: &Inputs, plan: &LinePlan) -> anyhow::Result<Built> {
    let cands: Vec<Vec<Candidate>> = plan
        .stops
        .iter()
        .map(|s| inp.graph.candidates((s.lat_deg, s.lon_deg), STOP_TRACK_RADIUS_M, CANDIDATES_PER_STOP))
        .collect();
    if let Some(i) = cands.iter().position(Vec::is_empty) {
        bail!("stage route: stop {} has no track within {STOP_TRACK_RADIUS_M} m", plan.stops[i].name);
    }
    let legs = route_calls(inp.graph, &cands, &inp.rules);
    // The longest run of routed pairs becomes the track; the rest is reported.
    let routed: Vec<bool> = legs.iter().map(Option::is_some).collect();
    let label = |i: usize| format!("{} → {}", plan.stops[i].name, plan.stops[i + 1].name);
    let unroutable: Vec<String> = (0..legs.len()).filter(|&i| legs[i].is_none()).map(label).collect();
    let Some((a, b)) = super::plan::longest_run(&routed, 1) else {
        bail!("stage route: no stop pair is routable over the track graph: {}", unroutable.join(", "));
    };
    // Each routed pair's profile; a pair the elevation rasters do not cover clips the line to
    // its longest run of covered pairs, as an OSM gap does (any other error fails the line).
    let mut profiled: Vec<Option<(Vec<ddm::track::Subsection>, (f64, f64), Tally)>> = Vec::with_capacity(legs.len());
    let mut dem_gaps = Vec::new();
    for (i, leg) in legs.iter().enumerate() {
        let Some(path) = leg.as_ref().filter(|_| i >= a && i < b) else {
            profiled.push(None);
            continue;
        };
        let mut tally = Tally::new();
        match section_of(inp, path, &mut tally) {
            Ok((subs, ends)) => profiled.push(Some((subs, ends, tally))),
            Err(e) if e.downcast_ref::<DemGap>().is_some() => {
                tracing::warn!(line = %plan.id, pair = %label(i), "no elevation: the line is clipped there: {e:#}");
                dem_gaps.push(format!("{}: {e:#}", label(i)));
                profiled.push(None);
            }
            Err(e) => return Err(e.context(label(i))),
        }
    }
    let covered: Vec<bool> = profiled.iter().map(Option::is_some).collect();
    let Some((a, b)) = super::plan::longest_run(&covered, 1) else {
        bail!("stage dem: no stop pair of the line lies on the elevation rasters: {}", dem_gaps.join("; "));
    };
    let mut clipped = plan.clipped.clone();
    clipped.extend((0..plan.stops.len()).filter(|&i| i < a || i > b).map(|i| plan.stops[i].name.clone()));

    let mut t = Tally::new();
    let (mut sections, mut stations, mut pairs, mut geo) = (Vec::new(), Vec::<Station>::new(), Vec::new(), Vec::new());
    let mut previous: Option<&Route> = None;
    for (i, leg) in legs.iter().enumerate().take(b).skip(a) {
        let path = leg.as_ref().expect("routed run");
        let (from, to) = (&plan.stops[i], &plan.stops[i + 1]);
        let (subs, profile_ends, tally) = profiled[i].take().expect("a covered pair");
        t.add(&tally);
        // Reversing in the start station: the path leaves along the track it arrived on.
        let reversal_in_station = previous.is_some_and(|p| {
            p.nodes.len() >= 2 && path.nodes.len() >= 2 && p.nodes[p.nodes.len() - 2] == path.nodes[1]
        });
        previous = Some(path);
        let (sa, sb) = (station_of(from, Some(profile_ends.0)), station_of(to, Some(profile_ends.1)));
        if !stations.iter().any(|s| s.id == sa.id) {
            stations.push(sa.clone());
        }
        if !stations.iter().any(|s| s.id == sb.id) {
            stations.push(sb.clone());
        }
        let direct = distance_m((from.lat_deg, from.lon_deg), (to.lat_deg, to.lon_deg)).max(1.0);
        pairs.push(PairReport {
            from: from.name.clone(),
            to: to.name.clone(),
            length_m: path.length_m,
            direct_m: direct,
            detour_ratio: path.length_m / direct,
            reversals: path.reversals,
            reversal_in_station,
            scheduled_s: plan.running_s[i],
            min_time_s: None,
        });
        geo.push(path.nodes.iter().map(|&n| inp.graph.coords[n]).collect());
        let timetable = if plan.running_s[i].is_some() { "GTFS" } else { "OSM route relation, no timetable" };
        sections.push(Section {
            from: sa.id,
            to: sb.id,
            stationary_time_s: if i == a { 0.0 } else { from.dwell_s.unwrap_or(DEFAULT_DWELL_S) },
            track_time_s: plan.running_s[i],
            reversal: reversal_in_station,
            subsections: subs,
            source: Some(format!("{timetable}; path over OSM tracks")),
            ..Default::default()
        });
    }
    let mut track = Track {
        id: plan.id.clone(),
        name: plan.name.clone(),
        provenance: Provenance {
            created_by: Some(format!("torpa {} tracks", env!("CARGO_PKG_VERSION"))),
            license: Some(
                "© OpenStreetMap contributors, ODbL 1.0; elevation SRTM/Copernicus; timetable and stations DELFI e.V./DB, CC BY 4.0"
                    .into(),
            ),
            sources: vec![SourceRef { id: "plan".into(), description: plan_source_text(&plan.source) }],
            notes: vec![format!("speed limits without maxspeed: {DEFAULT_SPEED_KMH} km/h (estimate)")],
            ..Default::default()
        },
        stations,
        sections,
    };
    // The reference train's minimum running times: track times where there is no timetable,
    // and the check of the timetable where there is.
    let min = ddm::simulate(
        &track,
        inp.vt612,
        ddm::Strategy::MinimumTime,
        &ddm::SimOptions { record: false, ..Default::default() },
    );
    let mut ratio: Option<f64> = None;
    if let Ok(r) = &min {
        for ((s, rs), pair) in track.sections.iter_mut().zip(&r.sections).zip(pairs.iter_mut()) {
            pair.min_time_s = Some(rs.running_time_s);
            match s.track_time_s {
                Some(sched) => ratio = Some(ratio.unwrap_or(0.0).max(rs.running_time_s / sched.max(1.0))),
                None => s.track_time_s = Some(track_time_from_minimum(rs.running_time_s)),
            }
        }
    }
    let length = t.length.max(1.0);
    let report = TrackReport {
        track: plan.id.clone(),
        service: None,
        line: plan.line.clone(),
        name: plan.name.clone(),
        source: plan.source.clone(),
        route_ids: match &plan.source {
            PlanSource::Gtfs { route_id, .. } => route_id.clone(),
            PlanSource::Osm { relation } => relation.to_string(),
        },
        stations: track.stations.iter().map(|s| s.name.clone()).collect(),
        length_m: t.length,
        electrified_share: t.electrified / length,
        speed_from_osm_share: t.speed_from_osm / length,
        default_speed_kmh: DEFAULT_SPEED_KMH,
        defaults: DEFAULTS_TEXT.into(),
        supply_from_osm_share: t.supply_from_osm / length,
        timetable: TIMETABLE_KINDS[match plan.running_s.iter().filter(|t| t.is_some()).count() {
            n if n == plan.running_s.len() => 0,
            0 => 1,
            _ => 2,
        }]
        .to_string(),
        unmatched_stops: plan.unmatched.clone(),
        clipped_stops: clipped,
        unroutable_pairs: unroutable,
        detour_ratio_max: pairs.iter().map(|p| p.detour_ratio).fold(0.0, f64::max),
        timetable_ratio_max: ratio,
        dem_voids_filled: t.voids,
        grade_min_permille: t.grade_min,
        grade_max_permille: t.grade_max,
        pairs,
        file: String::new(),
    };
    if let Err(e) = min {
        bail!("stage time: the reference train cannot drive {}: {e}", plan.id);
    }
    Ok((track, report, geo))
}

fn plan_source_text(s: &PlanSource) -> String {
    match s {
        PlanSource::Gtfs { feed, route_id, trips } => format!("GTFS {feed}, route {route_id}, {trips} trips"),
        PlanSource::Osm { relation } => format!("OSM route relation {relation}"),
    }
}

/// The subsections of one routed pair, and the elevation at its two ends.
fn section_of(inp: &Inputs, path: &Route, t: &mut Tally) -> anyhow::Result<(Vec<ddm::track::Subsection>, (f64, f64))> {
    // Path points with the attributes of the way leaving each node.
    let coords: Vec<(f64, f64)> = path.nodes.iter().map(|&n| inp.graph.coords[n]).collect();
    let cum = super::geom::cumulative_m(&coords);
    let mut points = Vec::with_capacity(coords.len());
    let mut structures: Vec<(f64, f64)> = Vec::new();
    for (k, &(lat, lon)) in coords.iter().enumerate() {
        // The edge leaving node k (the one reaching it at the last node).
        let e = if k + 1 < coords.len() { k + 1 } else { k };
        let way = path.ways[e].map(|w| &inp.net.ways[w]);
        // Against the way's node order the `:backward` limit applies.
        let speed = way.and_then(|w| {
            if path.forward[e] { w.maxspeed_forward_kmh } else { w.maxspeed_backward_kmh.or(w.maxspeed_forward_kmh) }
        });
        let e = way.map(|w| w.electrification.clone()).unwrap_or_default();
        if k + 1 < coords.len() {
            let seg = cum[k + 1] - cum[k];
            if speed.is_some() {
                t.speed_from_osm += seg;
            }
            if e.supply_type == 1 {
                t.electrified += seg;
            }
            if way.is_some_and(|w| w.electrification.tag.is_some()) {
                t.supply_from_osm += seg;
            }
            match way {
                // The DEM at a portal reads the slope above it: the ground ends are taken a
                // margin outside the tunnel.
                Some(w) if w.tunnel => structures.push((cum[k] - PORTAL_MARGIN_M, cum[k + 1] + PORTAL_MARGIN_M)),
                Some(w) if w.bridge => structures.push((cum[k], cum[k + 1])),
                _ => {}
            }
        }
        points.push(PathPoint {
            s_m: cum[k],
            lat_deg: lat,
            lon_deg: lon,
            max_speed_kmh: speed.unwrap_or(DEFAULT_SPEED_KMH),
            supply_type: match e.supply_type {
                1 => SupplyType::Overhead,
                2 => SupplyType::ThirdRail,
                _ => SupplyType::None,
            },
            voltage_v: e.voltages_v.first().copied(),
            frequency_hz: e.frequencies_hz.first().copied(),
            tunnel: way.is_some_and(|w| w.tunnel),
        });
    }
    // Profile and sections are made in the path's canonical orientation (from the end that
    // comes first by latitude, then longitude), so that the two directions of a line on the
    // same rails get mirror-image subsections: sampling, smoothing and the gradient classes'
    // hysteresis all run from one end.
    let canonical = (coords[0].0, coords[0].1) <= (coords[coords.len() - 1].0, coords[coords.len() - 1].1);
    let (c_coords, c_points, c_structures) = if canonical {
        (coords.clone(), points.clone(), structures.clone())
    } else {
        let total = cum[cum.len() - 1];
        let rc: Vec<(f64, f64)> = coords.iter().rev().copied().collect();
        (
            rc,
            super::section::reverse_points(&points, total),
            structures.iter().map(|&(a, b)| (total - b, total - a)).collect(),
        )
    };
    let profile = inp
        .dem
        .profile(&c_coords, &ProfileRules::default(), |s| c_structures.iter().any(|&(x, y)| s >= x && s <= y))
        .map_err(|e| anyhow::Error::new(DemGap(e.context("stage dem"))))?;
    t.voids += profile.voids_filled;
    let mut subs = subsections(&c_points, &profile, &SectionRules::default());
    let mut ends = (profile.elevation_m[0], *profile.elevation_m.last().expect("a profile has samples"));
    if !canonical {
        subs = super::section::reverse_subsections(subs);
        ends = (ends.1, ends.0);
    }
    for s in &subs {
        t.grade_min = t.grade_min.min(s.inclination_permille);
        t.grade_max = t.grade_max.max(s.inclination_permille);
    }
    t.length += path.length_m;
    Ok((subs, ends))
}

#[cfg(test)]
mod tests {
    use super::super::osm::{RailWay, Stop};
    use super::*;

    #[test]
    fn a_gradient_at_the_cap_and_default_speed_limits_are_raised() {
        let sub = |len: f64, dh: f64| ddm::track::Subsection {
            length_m: len,
            altitude_difference_m: dh,
            inclination_permille: dh / len * 1e3,
            max_speed_kmh: 80.0,
            ..Default::default()
        };
        let track = |subs: Vec<ddm::track::Subsection>| Track {
            id: "t".into(),
            sections: vec![ddm::track::Section {
                from: "A".into(),
                to: "B".into(),
                subsections: subs,
                ..Default::default()
            }],
            ..Default::default()
        };
        // 150 m at 40 ‰ (rising 6 m): raised; 90 m at the cap: not; 150 m at 39 ‰: not.
        let w = track_warnings(&track(vec![sub(1000.0, 0.0), sub(150.0, 6.0)]), 0.8, 80.0);
        assert!(w.len() == 1 && w[0].contains("150 m at the 40 ‰ cap"), "{w:?}");
        assert!(track_warnings(&track(vec![sub(1000.0, 0.0), sub(90.0, -3.6)]), 0.8, 80.0).is_empty());
        assert!(track_warnings(&track(vec![sub(150.0, 5.85)]), 0.8, 80.0).is_empty());
        // No OSM speed limit anywhere.
        let w = track_warnings(&track(vec![sub(1000.0, 0.0)]), 0.0, 80.0);
        assert!(w.len() == 1 && w[0].contains("default 80 km/h"), "{w:?}");
    }

    #[test]
    fn a_track_time_is_the_minimum_plus_seven_percent_rounded_up_to_the_second() {
        assert_eq!(track_time_from_minimum(160.0), 172.0, "160 s × 1.07 = 171.2 s");
        for k in 1..4000 {
            let min = 30.0 + k as f64 * 0.7;
            let t = track_time_from_minimum(min);
            assert!(t.fract() == 0.0 && t >= 1.07 * min && t < 1.07 * min + 1.0, "{min} s → {t} s");
        }
    }

    /// Double track west–east, 9 m apart, with a crossover near each end. The middle stop's
    /// point lies nearer the other track than the one the line runs on.
    #[test]
    fn stops_are_placed_on_the_track_that_makes_the_line_shortest() {
        let mut nodes = super::super::osm::IdMap::default();
        let (mut t1, mut t2) = (vec![], vec![]);
        for k in 0..=30 {
            let lon = 8.0 + 0.001 * f64::from(k);
            nodes.insert(100 + i64::from(k), (49.0, lon));
            nodes.insert(200 + i64::from(k), (49.00008, lon));
            t1.push(100 + i64::from(k));
            t2.push(200 + i64::from(k));
        }
        let way = |id: i64, n: Vec<i64>| RailWay { id, kind: "rail".into(), nodes: n, ..Default::default() };
        let stop = |id: i64, lat: f64, lon: f64| Stop {
            id,
            kind: "station".into(),
            lat_deg: lat,
            lon_deg: lon,
            ..Default::default()
        };
        let net = RailNetwork {
            ways: vec![way(1, t1), way(2, t2), way(3, vec![101, 202]), way(4, vec![228, 129])],
            stops: vec![stop(1, 49.0, 8.005), stop(2, 49.00005, 8.015), stop(3, 49.0, 8.025)],
            nodes,
            ..Default::default()
        };
        let rules = RouteRules::default();
        let g = TrackGraph::new(&net, &rules);
        let points = [(49.0, 8.005), (49.00005, 8.015), (49.0, 8.025)];
        let cands: Vec<Vec<Candidate>> = points.iter().map(|&p| g.candidates(p, 150.0, 4)).collect();
        // The middle stop may sit on either track; the nearest node is on track 2.
        assert_eq!(cands[1].len(), 2);
        assert_eq!(g.osm_ids[cands[1][0].node], 215);
        let legs = route_calls(&g, &cands, &rules);
        let direct = distance_m(points[0], points[2]);
        let length: f64 = legs.iter().map(|l| l.as_ref().unwrap().length_m).sum();
        assert!((length - direct).abs() < 0.001 * direct, "{length} m routed over {direct} m");
        assert!(legs.iter().all(|l| l.as_ref().unwrap().reversals == 0));
        assert_eq!(g.osm_ids[*legs[0].as_ref().unwrap().nodes.last().unwrap()], 115, "on track 1");
        // Placing it on the nearest node instead costs a trip through a crossover and back.
        let nearest: Vec<Vec<Candidate>> = cands.iter().map(|c| vec![c[0]]).collect();
        let naive: f64 = route_calls(&g, &nearest, &rules).iter().map(|l| l.as_ref().unwrap().length_m).sum();
        assert!(naive > 1.5 * direct, "{naive}");
    }

    #[test]
    fn a_pair_without_route_is_reported_and_the_search_restarts_after_it() {
        // Two separate lines: A–B on one, C on the other.
        let mut nodes = super::super::osm::IdMap::default();
        for k in 0..=10 {
            nodes.insert(100 + i64::from(k), (49.0, 8.0 + 0.001 * f64::from(k)));
            nodes.insert(200 + i64::from(k), (49.1, 8.0 + 0.001 * f64::from(k)));
        }
        let net = RailNetwork {
            ways: vec![
                RailWay { id: 1, kind: "rail".into(), nodes: (100..=110).collect(), ..Default::default() },
                RailWay { id: 2, kind: "rail".into(), nodes: (200..=210).collect(), ..Default::default() },
            ],
            nodes,
            ..Default::default()
        };
        let rules = RouteRules::default();
        let g = TrackGraph::new(&net, &rules);
        let points = [(49.0, 8.001), (49.0, 8.009), (49.1, 8.002), (49.1, 8.008)];
        let cands: Vec<Vec<Candidate>> = points.iter().map(|&p| g.candidates(p, 150.0, 4)).collect();
        let legs = route_calls(&g, &cands, &rules);
        assert!(legs[0].is_some() && legs[1].is_none() && legs[2].is_some());
        let expect = distance_m(points[2], points[3]);
        assert!((legs[2].as_ref().unwrap().length_m - expect).abs() < 1e-6 * expect);
    }
}
