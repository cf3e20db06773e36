//! Line plans: which stations a line calls at, in order, with the timetable's dwell and running
//! times — from GTFS stop patterns where a feed covers the line, else from the OSM
//! `route=train` relations. Each stop is matched to an OSM station and to the DB station list
//! (with scores), and the line is clipped to the stops whose track lies in the extract.
//!
//! What a plan does not have yet: the path (the next stage routes it over the track graph).

use std::collections::HashMap;

use serde::Serialize;

use super::geom::distance_m;
use super::graph::TrackGraph;
use super::gtfs::{GtfsRail, StopPattern};
use super::osm::{RailNetwork, Stop, TrainRoute};
use super::region::Region;
use super::stations::{DbStation, Match, Place, PlaceIndex};

/// A stop is on the map when a track of the graph lies this close, m (estimate: platform
/// points and station nodes sit up to ~100 m from the track axis).
pub const STOP_TRACK_RADIUS_M: f64 = 150.0;

/// Two consecutive members closer than this are one station (a platform and a stop position)
/// when their names agree (or one has none), m (estimate: the length of a long platform).
/// Differently named stops closer than this are two stops, with a warning (light-rail stops in
/// a city centre lie 290 m apart: Karlsruhe Herrenstraße–Marktplatz).
const SAME_STATION_M: f64 = 300.0;

/// An unnamed OSM stop position takes the name of a named station within this distance, m.
const NAME_FROM_STATION_M: f64 = 400.0;

/// One call of a line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlannedStop {
    /// Best known name: the DB list's, else OSM's, else the timetable's.
    pub name: String,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub gtfs_id: Option<String>,
    pub gtfs_name: Option<String>,
    pub osm_id: Option<i64>,
    pub osm_name: Option<String>,
    /// Score of the GTFS ↔ OSM match (1 for the OSM relation's own member).
    pub osm_score: Option<f64>,
    pub eva: Option<String>,
    pub ds100: Option<String>,
    pub db_name: Option<String>,
    pub db_score: Option<f64>,
    pub db_distance_m: Option<f64>,
    /// Median dwell from the timetable, s.
    pub dwell_s: Option<f64>,
}

impl PlannedStop {
    /// The station id used in the track file: DS100 where known, else the EVA number, else
    /// the OSM node or GTFS stop id.
    pub fn station_id(&self) -> String {
        if let Some(d) = &self.ds100 {
            return d.clone();
        }
        if let Some(e) = &self.eva {
            return format!("eva{e}");
        }
        match (&self.osm_id, &self.gtfs_id) {
            (Some(o), _) => format!("osm{o}"),
            (None, Some(g)) => format!("gtfs-{}", g.replace(':', "-")),
            (None, None) => self.name.clone(),
        }
    }
}

/// Where a plan came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlanSource {
    Gtfs { feed: String, route_id: String, trips: usize },
    Osm { relation: i64 },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePlan {
    /// File stem of the track: `gtfs-<route>-<n>` or `osm-<relation>`.
    pub id: String,
    pub line: String,
    pub name: String,
    pub source: PlanSource,
    pub stops: Vec<PlannedStop>,
    /// Scheduled departure-to-arrival time to the next stop, s (one per consecutive pair).
    pub running_s: Vec<Option<f64>>,
    /// Stops of the line left out because their track is not in the extract (clipped ends).
    pub clipped: Vec<String>,
    /// Stops inside the region's area without a track nearby (skipped).
    pub unmatched: Vec<String>,
    /// What a user should know about the plan (two stops closer than a station is long).
    pub warnings: Vec<String>,
}

/// Two names of one station: equal once normalised, or one within the other ("Lauf" and
/// "Lauf (links Pegnitz)"); an unnamed member belongs to the station beside it.
fn same_name(a: Option<&str>, b: Option<&str>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => {
            let (a, b) = (super::stations::normalize_name(a), super::stations::normalize_name(b));
            a == b || a.contains(&b) || b.contains(&a)
        }
        _ => true,
    }
}

/// The OSM side of matching: named stations and halts.
struct OsmStation<'a>(&'a Stop);

impl Place for OsmStation<'_> {
    fn name(&self) -> &str {
        self.0.name.as_deref().unwrap_or("")
    }
    fn position(&self) -> (f64, f64) {
        (self.0.lat_deg, self.0.lon_deg)
    }
    fn eva(&self) -> Option<&str> {
        self.0.uic_ref.as_deref()
    }
}

/// What matching needs, built once per region.
pub struct Matcher<'a> {
    graph: &'a TrackGraph,
    osm: PlaceIndex<OsmStation<'a>>,
    db: Option<PlaceIndex<DbStation>>,
}

impl<'a> Matcher<'a> {
    pub fn new(net: &'a RailNetwork, graph: &'a TrackGraph, db: Option<Vec<DbStation>>) -> Matcher<'a> {
        let osm_named: Vec<OsmStation> = net
            .stops
            .iter()
            .filter(|s| s.name.is_some() && matches!(s.kind.as_str(), "station" | "halt" | "stop_position"))
            .map(OsmStation)
            .collect();
        Matcher { graph, osm: PlaceIndex::new(osm_named), db: db.map(PlaceIndex::new) }
    }

    fn on_track(&self, lat: f64, lon: f64) -> bool {
        self.graph.nearest((lat, lon), STOP_TRACK_RADIUS_M).is_some()
    }

    /// Add the DB station (by EVA number, else name and distance) to a stop.
    fn with_db(&self, mut stop: PlannedStop) -> PlannedStop {
        let Some(db) = &self.db else { return stop };
        if let Some(m) = db.best(&stop.name, (stop.lat_deg, stop.lon_deg), stop.eva.as_deref()) {
            let d = db.get(m.index);
            stop.eva = Some(d.eva.clone());
            stop.ds100 = d.ds100.clone().or(stop.ds100);
            stop.db_name = Some(d.name.clone());
            stop.db_score = Some(m.score);
            stop.db_distance_m = m.distance_m.is_finite().then_some(m.distance_m);
            stop.name = d.name.clone();
        }
        stop
    }

    /// A stop of an OSM relation: unnamed stop positions take a named station's name nearby.
    fn osm_stop(&self, s: &Stop) -> PlannedStop {
        let named = s.name.clone().or_else(|| {
            self.osm.nearest((s.lat_deg, s.lon_deg), NAME_FROM_STATION_M).map(|i| self.osm.get(i).name().to_string())
        });
        self.with_db(PlannedStop {
            name: named.clone().unwrap_or_else(|| format!("OSM node {}", s.id)),
            lat_deg: s.lat_deg,
            lon_deg: s.lon_deg,
            gtfs_id: None,
            gtfs_name: None,
            osm_id: Some(s.id),
            osm_name: named,
            osm_score: Some(1.0),
            eva: s.uic_ref.clone(),
            ds100: s.ds100.clone(),
            db_name: None,
            db_score: None,
            db_distance_m: None,
            dwell_s: None,
        })
    }

    /// A GTFS station, matched to an OSM station (whose position then places it: OSM nodes
    /// sit on or by the track) and to the DB list.
    fn gtfs_stop(&self, feed: &GtfsRail, station: &str, dwell_s: f64) -> Option<PlannedStop> {
        let g = feed.stops.get(station)?;
        // A numeric stop id is an EVA number in DELFI feeds.
        let eva = g.id.chars().all(|c| c.is_ascii_digit()).then(|| g.id.clone());
        let osm_index = &self.osm;
        let osm = osm_index.best(&g.name, (g.lat_deg, g.lon_deg), eva.as_deref());
        let (lat, lon, osm_id, osm_name, osm_score, ds100) = match &osm {
            Some(Match { index, score, .. }) => {
                let o = osm_index.get(*index).0;
                (o.lat_deg, o.lon_deg, Some(o.id), o.name.clone(), Some(*score), o.ds100.clone())
            }
            None => (g.lat_deg, g.lon_deg, None, None, None, None),
        };
        Some(self.with_db(PlannedStop {
            name: osm_name.clone().unwrap_or_else(|| g.name.clone()),
            lat_deg: lat,
            lon_deg: lon,
            gtfs_id: Some(g.id.clone()),
            gtfs_name: Some(g.name.clone()),
            osm_id,
            osm_name,
            osm_score,
            eva,
            ds100,
            db_name: None,
            db_score: None,
            db_distance_m: None,
            dwell_s: Some(dwell_s),
        }))
    }
}

/// The longest run of consecutive `true`s, at least `min_len` long, as a half-open range
/// (the first of equal runs). Lines are clipped to their longest covered run of stops, tracks
/// to their longest routed run of pairs.
pub fn longest_run(flags: &[bool], min_len: usize) -> Option<(usize, usize)> {
    let (mut best, mut start) = (None::<(usize, usize)>, None);
    for (i, &c) in flags.iter().chain(std::iter::once(&false)).enumerate() {
        match (c, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if i - s >= min_len.max(1) && best.is_none_or(|(a, b)| b - a < i - s) {
                    best = Some((s, i));
                }
                start = None;
            }
            _ => {}
        }
    }
    best
}

/// Plans from the GTFS patterns that call at two or more covered stations in a row, and the
/// patterns with two stations in the area that do not (why, for the report).
pub fn from_gtfs(feed_name: &str, feed: &GtfsRail, region: &Region, m: &Matcher) -> (Vec<LinePlan>, Vec<String>) {
    let routes: HashMap<&str, &super::gtfs::RailRoute> = feed.routes.iter().map(|r| (r.id.as_str(), r)).collect();
    let (mut out, mut skipped) = (Vec::new(), Vec::new());
    let mut per_route: HashMap<String, usize> = HashMap::new();
    for p in &feed.patterns {
        // Cheap test first: a pattern with no two stations in the area is skipped silently.
        let inside: Vec<bool> = p
            .stations
            .iter()
            .map(|s| feed.stops.get(s).is_some_and(|g| region.contains(g.lat_deg, g.lon_deg)))
            .collect();
        if inside.iter().filter(|&&b| b).count() < 2 {
            continue;
        }
        match plan_pattern(feed_name, feed, p, &inside, &routes, &mut per_route, m) {
            Some(plan) => out.push(plan),
            None => {
                let name = |s: &String| feed.stops.get(s).map_or(s.clone(), |g| g.name.clone());
                let inside_names: Vec<String> =
                    p.stations.iter().zip(&inside).filter(|(_, i)| **i).map(|(s, _)| name(s)).collect();
                let line = routes.get(p.route_id.as_str()).map_or(String::new(), |r| format!(" ({})", r.short_name));
                let why = format!(
                    "{feed_name} route {}{line}: no two consecutive calls on the extract's track (in the area: {})",
                    p.route_id,
                    inside_names.join(", ")
                );
                if !skipped.contains(&why) {
                    skipped.push(why);
                }
            }
        }
    }
    (out, skipped)
}

fn plan_pattern(
    feed_name: &str,
    feed: &GtfsRail,
    p: &StopPattern,
    inside: &[bool],
    routes: &HashMap<&str, &super::gtfs::RailRoute>,
    per_route: &mut HashMap<String, usize>,
    m: &Matcher,
) -> Option<LinePlan> {
    let stops: Vec<Option<PlannedStop>> = p
        .stations
        .iter()
        .zip(inside)
        .enumerate()
        .map(|(i, (s, &ins))| ins.then(|| m.gtfs_stop(feed, s, p.dwell_s[i])).flatten())
        .collect();
    let covered: Vec<bool> =
        stops.iter().map(|s| s.as_ref().is_some_and(|s| m.on_track(s.lat_deg, s.lon_deg))).collect();
    let name_of = |i: usize| feed.stops.get(&p.stations[i]).map_or(p.stations[i].clone(), |s| s.name.clone());
    let (a, b) = longest_run(&covered, 2)?;
    let unmatched = (0..p.stations.len()).filter(|&i| inside[i] && !covered[i]).map(name_of).collect();
    let clipped =
        (0..p.stations.len()).filter(|&i| !inside[i] || ((i < a || i >= b) && covered[i])).map(name_of).collect();
    let route = routes.get(p.route_id.as_str());
    let line = route
        .map(|r| if r.short_name.is_empty() { r.long_name.clone() } else { r.short_name.clone() })
        .filter(|l| !l.is_empty())
        .unwrap_or_else(|| p.route_id.clone());
    let n = per_route.entry(p.route_id.clone()).or_default();
    *n += 1;
    let first_last = (name_of(0), name_of(p.stations.len() - 1));
    Some(LinePlan {
        // Track ids name folders: everything but letters, digits, '.', '_' and '-' becomes '-'.
        id: format!("gtfs-{}-{n}", ddm::track::path_safe(&p.route_id)),
        name: format!("{line}: {} => {}", first_last.0, first_last.1),
        line,
        source: PlanSource::Gtfs { feed: feed_name.to_string(), route_id: p.route_id.clone(), trips: p.trips },
        stops: stops[a..b].iter().map(|s| s.clone().expect("covered")).collect(),
        // A running time of 0 (arrival in the minute of departure, in a messy feed) is no
        // timetable: such a pair gets the minimum time + margin like an OSM line.
        running_s: p.running_s[a..b - 1].iter().map(|&t| (t > 0.0).then_some(t)).collect(),
        clipped,
        unmatched,
        warnings: vec![],
    })
}

/// A plan from an OSM train route: its stop members in order, one per station, clipped like a
/// GTFS pattern to the longest run inside the extract and the region's area.
pub fn from_osm(
    route: &TrainRoute,
    stops_by_id: &HashMap<i64, &Stop>,
    region: &Region,
    m: &Matcher,
) -> Result<LinePlan, String> {
    // `None`: a member outside the extract or the region's area.
    let (mut calls, mut clipped, mut unmatched) = (Vec::<Option<PlannedStop>>::new(), Vec::new(), Vec::new());
    let (mut warnings, mut merged) = (Vec::new(), 0);
    // The OSM name of the last call, to tell a station's second member from the next stop.
    let mut last_osm_name: Option<String> = None;
    let label = line_label(route);
    for id in &route.stops {
        let Some(&stop) = stops_by_id.get(id) else {
            clipped.push(format!("OSM node {id} (outside the extract)"));
            calls.push(None);
            continue;
        };
        if !region.contains(stop.lat_deg, stop.lon_deg) {
            clipped.push(format!(
                "{} (outside the region's area)",
                stop.name.clone().unwrap_or_else(|| format!("OSM node {id}"))
            ));
            calls.push(None);
            continue;
        }
        if let Some(Some(last)) = calls.last() {
            let apart = distance_m((last.lat_deg, last.lon_deg), (stop.lat_deg, stop.lon_deg));
            if apart < SAME_STATION_M {
                if same_name(last_osm_name.as_deref(), stop.name.as_deref()) {
                    merged += 1;
                    continue; // the platform and the stop position of one station
                }
                warnings.push(format!(
                    "{label}: {} and {} are {apart:.0} m apart, closer than a station is long ({SAME_STATION_M:.0} m): \
                     kept as two stops, their names differ",
                    last.name,
                    stop.name.as_deref().unwrap_or_default()
                ));
            }
        }
        let planned = m.osm_stop(stop);
        if !m.on_track(stop.lat_deg, stop.lon_deg) {
            unmatched.push(planned.name);
            continue;
        }
        last_osm_name = stop.name.clone().or(planned.osm_name.clone());
        calls.push(Some(planned));
    }
    let covered: Vec<bool> = calls.iter().map(Option::is_some).collect();
    let Some((a, b)) = longest_run(&covered, 2) else {
        let outside_extract = clipped.iter().filter(|c| c.ends_with("(outside the extract)")).count();
        let outside_area = clipped.len() - outside_extract;
        return Err(format!(
            "osm-{} ({label}): fewer than two stops in a row on the extract's track inside the region's area: of {} stop \
             members, {} on the track ({}), {outside_extract} outside the extract, {outside_area} outside the region's \
             area, {} without a track within {STOP_TRACK_RADIUS_M:.0} m{}, {merged} merged as a second member of the \
             station before",
            route.id,
            route.stops.len(),
            covered.iter().filter(|c| **c).count(),
            calls.iter().flatten().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", "),
            unmatched.len(),
            if unmatched.is_empty() { String::new() } else { format!(" ({})", unmatched.join(", ")) },
        ));
    };
    for (i, c) in calls.iter().enumerate() {
        if let Some(c) = c
            && (i < a || i >= b)
        {
            clipped.push(c.name.clone());
        }
    }
    let line = route.reference.clone().or(route.name.clone()).unwrap_or_else(|| route.id.to_string());
    Ok(LinePlan {
        id: format!("osm-{}", route.id),
        name: route.name.clone().unwrap_or_else(|| format!("OSM relation {}", route.id)),
        line,
        source: PlanSource::Osm { relation: route.id },
        running_s: vec![None; b - a - 1],
        stops: calls[a..b].iter().flatten().cloned().collect(),
        clipped,
        unmatched,
        warnings,
    })
}

/// A route as a user names it: its ref and its name ("S4: Karlsruhe – Heilbronn").
fn line_label(route: &TrainRoute) -> String {
    match (&route.reference, &route.name) {
        (Some(r), Some(n)) => format!("{r}: {n}"),
        (Some(x), None) | (None, Some(x)) => x.clone(),
        (None, None) => format!("OSM relation {}", route.id),
    }
}

impl LinePlan {
    /// The stations in order, as ids: two plans with the same key describe the same track.
    pub fn key(&self) -> String {
        self.stops.iter().map(PlannedStop::station_id).collect::<Vec<_>>().join(">")
    }
}

/// All plans of a region: GTFS first (they carry the timetable), then the OSM relations whose
/// stations no GTFS plan already has. Returns the plans and what was left out, with why.
pub fn plan_region(
    region: &Region,
    net: &RailNetwork,
    feeds: &[(String, GtfsRail)],
    m: &Matcher,
) -> (Vec<LinePlan>, Vec<String>) {
    // An area that misses the extract is said once, not once for every line. (The graph's
    // nodes are the rail nodes: the network's own coordinates are dropped once it is built.)
    let rail_nodes = &m.graph.coords;
    if !rail_nodes.iter().any(|&(lat, lon)| region.contains(lat, lon)) {
        let (lats, lons): (Vec<f64>, Vec<f64>) = rail_nodes.iter().copied().unzip();
        let span = |v: &[f64]| {
            (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        };
        let ((s, n), (w, e)) = (span(&lats), span(&lons));
        return (
            vec![],
            vec![format!(
                "the region's area {:?} (west, south, east, north) misses the OSM extract: none of its {} rail nodes \
                 lies inside (they span {w:.3}…{e:.3} E, {s:.3}…{n:.3} N); no line can be built",
                region.bbox,
                rail_nodes.len()
            )],
        );
    }
    let mut plans: Vec<LinePlan> = Vec::new();
    let mut skipped = Vec::new();
    let mut keys: HashMap<String, String> = HashMap::new();
    let mut add = |plan: LinePlan, plans: &mut Vec<LinePlan>, skipped: &mut Vec<String>| {
        let key = plan.key();
        if let Some(first) = keys.get(&key) {
            skipped.push(format!("{} ({}): same stations as {first}", plan.id, plan.name));
        } else {
            keys.insert(key, plan.id.clone());
            plans.push(plan);
        }
    };
    for (name, feed) in feeds {
        // Patterns with more trips first, so that the main pattern keeps the plain name.
        let (mut from_feed, not_covered) = from_gtfs(name, feed, region, m);
        skipped.extend(not_covered);
        from_feed.sort_by_key(|p| match p.source {
            PlanSource::Gtfs { trips, .. } => std::cmp::Reverse(trips),
            PlanSource::Osm { .. } => std::cmp::Reverse(0),
        });
        for p in from_feed {
            add(p, &mut plans, &mut skipped);
        }
    }
    let stops_by_id: HashMap<i64, &Stop> = net.stops.iter().map(|s| (s.id, s)).collect();
    for route in &net.routes {
        match from_osm(route, &stops_by_id, region, m) {
            Ok(p) => add(p, &mut plans, &mut skipped),
            Err(why) => skipped.push(why),
        }
    }
    (plans, skipped)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Stadtbahn line as OSM maps it (issue 20, item 3): stops tagged for light rail and
    /// trams, not `train=yes`, listed as members without a role, two of them 290 m apart.
    #[test]
    fn a_light_rail_line_keeps_its_stops_and_says_why_another_has_too_few() {
        let dir = std::env::temp_dir().join(format!("torpa-plan-light-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("stadtbahn.osm");
        // Nodes along 49.0 N every ≈ 145 m (0.002° of longitude); stops at 1, 3 (290 m on),
        // 9 and 15.
        let mut xml = String::from("<?xml version=\"1.0\"?>\n<osm version=\"0.6\">\n");
        for k in 1..=16 {
            xml.push_str(&format!("<node id=\"{k}\" lat=\"49.0\" lon=\"{:.3}\">", 8.4 + 0.002 * k as f64));
            xml.push_str(match k {
                1 => r#"<tag k="railway" v="tram_stop"/><tag k="name" v="Herrenstraße"/>"#,
                3 => r#"<tag k="public_transport" v="stop_position"/><tag k="light_rail" v="yes"/><tag k="name" v="Marktplatz"/>"#,
                4 => r#"<tag k="public_transport" v="stop_position"/><tag k="tram" v="yes"/><tag k="name" v="Marktplatz (Kaiserstraße)"/>"#,
                9 => r#"<tag k="public_transport" v="stop_position"/><tag k="tram" v="yes"/><tag k="name" v="Durlacher Tor"/>"#,
                15 => r#"<tag k="railway" v="tram_stop"/><tag k="name" v="Gottesauer Platz"/>"#,
                _ => "",
            });
            xml.push_str("</node>\n");
        }
        xml.push_str("<way id=\"10\">");
        for k in 1..=16 {
            xml.push_str(&format!("<nd ref=\"{k}\"/>"));
        }
        xml.push_str(r#"<tag k="railway" v="light_rail"/></way>"#);
        // Members without a role (node 5 is no stop), and a way member.
        xml.push_str(
            r#"<relation id="100"><member type="node" ref="1" role=""/><member type="node" ref="3" role=""/>"#,
        );
        xml.push_str(r#"<member type="node" ref="4" role="stop"/><member type="node" ref="5" role=""/>"#);
        xml.push_str(r#"<member type="node" ref="9" role=""/><member type="node" ref="15" role="stop_exit_only"/>"#);
        xml.push_str(
            r#"<member type="way" ref="10" role=""/><tag k="type" v="route"/><tag k="route" v="light_rail"/>"#,
        );
        xml.push_str(r#"<tag k="ref" v="S4"/><tag k="name" v="S4 Herrenstraße – Gottesauer Platz"/></relation>"#);
        // A line of one stop on the track and one outside the extract.
        xml.push_str(
            r#"<relation id="101"><member type="node" ref="9" role="stop"/><member type="node" ref="99" role="stop"/>"#,
        );
        xml.push_str(r#"<tag k="type" v="route"/><tag k="route" v="light_rail"/><tag k="ref" v="S5"/></relation>"#);
        xml.push_str("</osm>\n");
        std::fs::write(&p, xml).unwrap();
        let net = super::super::osm::read_network(&p, &Default::default()).unwrap();
        assert_eq!(net.routes[0].stops, [1, 3, 4, 9, 15], "role-less stops kept, the role-less non-stop node 5 not");
        let region: Region = toml::from_str(
            "name = \"ka\"\nbbox = [8.3, 48.9, 8.5, 49.1]\n[osm]\nsource = { name = \"x\" }\n[dem]\nsources = []\n[gtfs]\nsources = []\n",
        )
        .unwrap();
        let graph = TrackGraph::new(&net, &Default::default());
        let m = Matcher::new(&net, &graph, None);
        let stops_by_id: HashMap<i64, &Stop> = net.stops.iter().map(|s| (s.id, s)).collect();
        let plan = from_osm(&net.routes[0], &stops_by_id, &region, &m).unwrap();
        let names: Vec<&str> = plan.stops.iter().map(|s| s.name.as_str()).collect();
        // Marktplatz and its second member (Marktplatz (Kaiserstraße), 145 m on) are one
        // station; Herrenstraße, 290 m before it, is another stop, with a warning.
        assert_eq!(names, ["Herrenstraße", "Marktplatz", "Durlacher Tor", "Gottesauer Platz"]);
        assert_eq!(plan.warnings.len(), 1, "{:?}", plan.warnings);
        assert!(
            plan.warnings[0].contains("Herrenstraße and Marktplatz are 29") && plan.warnings[0].contains("S4"),
            "{:?}",
            plan.warnings
        );
        let why = from_osm(&net.routes[1], &stops_by_id, &region, &m).unwrap_err();
        for part in ["osm-101 (S5)", "of 2 stop members, 1 on the track (Durlacher Tor)", "1 outside the extract"] {
            assert!(why.contains(part), "{part:?} not in {why}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn the_longest_covered_run_is_kept() {
        assert_eq!(longest_run(&[false, true, true, false, true, true, true], 2), Some((4, 7)));
        assert_eq!(longest_run(&[true, true, false], 2), Some((0, 2)));
        assert_eq!(longest_run(&[true, false, true], 2), None);
        assert_eq!(longest_run(&[true, false, true], 1), Some((0, 1)), "the first of equal runs");
        assert_eq!(longest_run(&[], 1), None);
    }
}
