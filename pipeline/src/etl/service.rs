//! A line's service (issue 21, part 1): how often it runs and how many trains that takes —
//! from the GTFS feed where one covers the line, else from the OSM relation's `interval` and
//! `opening_hours`, else the design settings' defaults; every value says its source.
//!
//! From GTFS, on the line's busiest service day: its trips (this direction and the way back,
//! the patterns of the same route that call at its terminus and then its origin), first and
//! last departure from its origin, the layover at each terminus (the next trip of the same
//! block where the feed has blocks, else the next departure back), the peak hour's headway;
//! trips a year over the feed's days, scaled to 365; the vehicles needed, counted from the
//! blocks, else from the circulation (the round trip with its layovers over the peak headway).
//! What it is not: the optimisation's use of it (the batch reads `services.parquet`).

use serde::Serialize;

use super::gtfs::{GtfsRail, StopPattern, day_number};
use super::osm::TrainRoute;
use super::plan::{LinePlan, PlanSource};

/// Where a value comes from.
pub const SOURCES: [&str; 3] = ["gtfs", "osm", "default"];
/// How the vehicles needed were counted.
pub const VEHICLE_SOURCES: [&str; 3] = ["blocks", "circulation", "default"];

/// The defaults a line without a timetable gets: `config/design.toml`'s `[service]`, per train.
#[derive(Debug, Clone, Copy)]
pub struct Defaults {
    pub annual_km: f64,
    pub daily_range_km: f64,
    pub turnaround_s: f64,
}

/// One track's service. Null (`None`) where nothing was computed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LineService {
    pub track: String,
    /// Where the trips come from: `gtfs`, `osm` or `default`.
    pub source: &'static str,
    /// The day counted (the busiest of the feed), YYYY-MM-DD.
    pub service_day: Option<String>,
    /// Trips a day in this track's direction.
    pub trips_per_day: u32,
    /// Trips a day the way back (origin and terminus swapped), where the timetable says.
    pub trips_per_day_reverse: Option<u32>,
    /// First and last departure from the track's origin, s after midnight.
    pub first_departure_s: Option<f64>,
    pub last_departure_s: Option<f64>,
    /// The shortest time between two departures within an hour of the day: 3600 / the peak
    /// hour's trips, s.
    pub peak_headway_s: Option<f64>,
    /// Median layover at the origin (after a trip back arrives) and at the terminus, s.
    pub layover_origin_s: Option<f64>,
    pub layover_destination_s: Option<f64>,
    pub layover_source: &'static str,
    /// Trips a year in this direction, and the train-km they run.
    pub trips_per_year: f64,
    pub annual_train_km: f64,
    /// Trains needed to run this track and its way back.
    pub vehicles_needed: u32,
    /// `blocks` (GTFS block_id), `circulation` (round trip over the peak headway) or `default`.
    pub vehicles_source: &'static str,
}

/// Departure and arrival offsets of each station of a pattern from its first departure, s
/// (from the pattern's median dwell and running times).
fn offsets(p: &StopPattern) -> (Vec<f64>, Vec<f64>) {
    let n = p.stations.len();
    let (mut dep, mut arr) = (vec![0.0; n], vec![0.0; n]);
    for i in 1..n {
        arr[i] = dep[i - 1] + p.running_s[i - 1];
        dep[i] = arr[i] + p.dwell_s[i];
    }
    (dep, arr)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    (n > 0).then(|| if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// A trip as it passes the line's two ends: leaves `from` at `dep`, reaches `to` at `arr`.
#[derive(Debug, Clone)]
struct Run {
    dep: f64,
    arr: f64,
    block: Option<String>,
}

/// The runs of every pattern of `route` that call at `from` and later at `to`, on `day`, and
/// each such pattern's runs on every day (for the year).
fn runs(feed: &GtfsRail, route: &str, from: &str, to: &str, day: Option<u32>) -> (Vec<Run>, Vec<u32>) {
    let (mut on_day, mut all_days) = (Vec::new(), Vec::new());
    for p in feed.patterns.iter().filter(|p| p.route_id == route) {
        let Some(i) = p.stations.iter().position(|s| s == from) else { continue };
        let Some(j) = p.stations.iter().skip(i + 1).position(|s| s == to).map(|k| k + i + 1) else { continue };
        let (dep, arr) = offsets(p);
        for t in &p.trip_list {
            let days = &feed.service_days[t.service];
            all_days.extend(days.iter().copied());
            if day.is_some_and(|d| days.contains(&d)) {
                on_day.push(Run {
                    dep: f64::from(t.start_s) + dep[i],
                    arr: f64::from(t.start_s) + arr[j],
                    block: t.block.clone(),
                });
            }
        }
    }
    on_day.sort_by(|a, b| a.dep.total_cmp(&b.dep));
    (on_day, all_days)
}

/// The median wait, at a terminus, from each arrival to the departure that takes its train
/// on: the next of the same block where both have one, else the next departure.
fn layover(arrivals: &[Run], departures: &[Run]) -> Option<f64> {
    let waits: Vec<f64> = arrivals
        .iter()
        .filter_map(|a| {
            let next = |same_block: bool| {
                departures
                    .iter()
                    .filter(|d| d.dep >= a.arr && (!same_block || (a.block.is_some() && d.block == a.block)))
                    .map(|d| d.dep - a.arr)
                    .reduce(f64::min)
            };
            if a.block.is_some() { next(true).or_else(|| next(false)) } else { next(false) }
        })
        .collect();
    median(waits)
}

/// The most departures within any hour.
fn peak_hour_trips(runs: &[Run]) -> usize {
    (0..runs.len()).map(|i| runs[i..].iter().take_while(|r| r.dep < runs[i].dep + 3600.0).count()).max().unwrap_or(0)
}

fn date_text(d: u32) -> String {
    format!("{:04}-{:02}-{:02}", d / 10_000, d / 100 % 100, d % 100)
}

/// The service of a GTFS plan's track (`length_km` long) from its feed.
fn from_gtfs(
    track: &str,
    feed: &GtfsRail,
    route: &str,
    from: &str,
    to: &str,
    length_km: f64,
    d: &Defaults,
) -> Option<LineService> {
    // The busiest day of this direction (the earliest of equals).
    let (_, all_days) = runs(feed, route, from, to, None);
    let mut count: std::collections::BTreeMap<u32, u32> = std::collections::BTreeMap::new();
    for day in &all_days {
        *count.entry(*day).or_default() += 1;
    }
    let (&day, _) = count.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))?;
    let (there, _) = runs(feed, route, from, to, Some(day));
    let (back, _) = runs(feed, route, to, from, Some(day));
    // Trips a year: the feed's days, scaled to 365.
    let numbers: Vec<i64> = count.keys().filter_map(|&k| day_number(k)).collect();
    let span = (numbers.iter().max()? - numbers.iter().min()? + 1) as f64;
    let trips_per_year = all_days.len() as f64 * 365.0 / span.max(1.0);
    let (lay_dest, lay_orig) = (layover(&there, &back), layover(&back, &there));
    let known = lay_dest.is_some() || lay_orig.is_some();
    let blocks: std::collections::BTreeSet<&str> =
        there.iter().chain(&back).filter_map(|r| r.block.as_deref()).collect();
    let all_blocked = there.iter().chain(&back).all(|r| r.block.is_some());
    let (vehicles, vehicles_source) = if all_blocked && !blocks.is_empty() {
        (blocks.len() as u32, "blocks")
    } else {
        // The round trip with its layovers, over the peak hour's headway.
        let run = |r: &[Run]| median(r.iter().map(|x| x.arr - x.dep).collect());
        let out = run(&there).unwrap_or(0.0);
        let cycle =
            out + run(&back).unwrap_or(out) + lay_dest.unwrap_or(d.turnaround_s) + lay_orig.unwrap_or(d.turnaround_s);
        let peak = peak_hour_trips(&there).max(peak_hour_trips(&back)) as f64;
        ((cycle * peak / 3600.0).ceil().max(1.0) as u32, "circulation")
    };
    Some(LineService {
        track: track.to_string(),
        source: "gtfs",
        service_day: Some(date_text(day)),
        trips_per_day: there.len() as u32,
        trips_per_day_reverse: Some(back.len() as u32),
        first_departure_s: there.first().map(|r| r.dep),
        last_departure_s: there.last().map(|r| r.dep),
        // A headway needs two departures within the hour.
        peak_headway_s: Some(peak_hour_trips(&there)).filter(|n| *n > 1).map(|n| 3600.0 / n as f64),
        layover_origin_s: lay_orig,
        layover_destination_s: lay_dest,
        layover_source: if known { "gtfs" } else { "default" },
        trips_per_year,
        annual_train_km: trips_per_year * length_km,
        vehicles_needed: vehicles,
        vehicles_source,
    })
}

/// `interval` as OSM tags it: minutes ("30"), or "HH:MM", "HH:MM:SS"; in seconds.
pub fn parse_interval_s(text: &str) -> Option<f64> {
    let parts: Vec<f64> = text.trim().split(':').map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().ok()?;
    let s = match parts[..] {
        [m] => m * 60.0,
        [h, m] => h * 3600.0 + m * 60.0,
        [h, m, s] => h * 3600.0 + m * 60.0 + s,
        _ => return None,
    };
    (s >= 60.0 && s <= 86_400.0).then_some(s)
}

/// The hours of service in `opening_hours`: its first "HH:MM-HH:MM" (end after midnight
/// counted on), s; `None` where it has none ("24/7" is a whole day).
pub fn parse_service_span_s(text: &str) -> Option<f64> {
    if text.trim() == "24/7" {
        return Some(86_400.0);
    }
    let t = |s: &str| -> Option<f64> {
        let (h, m) = s.trim().split_once(':')?;
        Some(h.parse::<f64>().ok()? * 3600.0 + m.parse::<f64>().ok()? * 60.0)
    };
    let range = text.split(|c: char| c == ' ' || c == ',' || c == ';').find(|w| w.contains(':') && w.contains('-'))?;
    let (a, b) = range.split_once('-')?;
    let (a, b) = (t(a)?, t(b)?);
    let span = if b > a { b - a } else { b + 86_400.0 - a };
    (span > 0.0).then_some(span)
}

/// The hours a line without `opening_hours` runs, s (estimate: 05:00–23:00, a regional line's day).
const DEFAULT_SERVICE_SPAN_S: f64 = 18.0 * 3600.0;

/// The service of one track: from its plan's feed, its OSM relation, or the defaults.
pub fn line_service(
    plan: &LinePlan,
    track_id: &str,
    length_km: f64,
    running_s: f64,
    feeds: &[(String, GtfsRail)],
    route: Option<&TrainRoute>,
    d: &Defaults,
) -> LineService {
    if let PlanSource::Gtfs { feed, route_id, .. } = &plan.source
        && let Some((_, f)) = feeds.iter().find(|(n, _)| n == feed)
        && let (Some(from), Some(to)) = (
            plan.stops.first().and_then(|s| s.gtfs_id.as_deref()),
            plan.stops.last().and_then(|s| s.gtfs_id.as_deref()),
        )
        && let Some(s) = from_gtfs(track_id, f, route_id, &station_of(f, from), &station_of(f, to), length_km, d)
    {
        return s;
    }
    let default_trips = ((d.daily_range_km / length_km.max(1e-3)).floor() as u32).max(1);
    if let Some(headway) = route.and_then(|r| r.interval.as_deref()).and_then(parse_interval_s) {
        let span = route
            .and_then(|r| r.opening_hours.as_deref())
            .and_then(parse_service_span_s)
            .unwrap_or(DEFAULT_SERVICE_SPAN_S);
        let trips = (span / headway).floor() as u32 + 1;
        let cycle = 2.0 * (running_s + d.turnaround_s);
        return LineService {
            track: track_id.to_string(),
            source: "osm",
            service_day: None,
            trips_per_day: trips,
            trips_per_day_reverse: None,
            first_departure_s: None,
            last_departure_s: None,
            peak_headway_s: Some(headway),
            layover_origin_s: Some(d.turnaround_s),
            layover_destination_s: Some(d.turnaround_s),
            layover_source: "default",
            // Every day of the year alike (estimate: OSM tags one interval).
            trips_per_year: f64::from(trips) * 365.0,
            annual_train_km: f64::from(trips) * 365.0 * length_km,
            vehicles_needed: ((cycle / headway).ceil() as u32).max(1),
            vehicles_source: "circulation",
        };
    }
    LineService {
        track: track_id.to_string(),
        source: "default",
        service_day: None,
        trips_per_day: default_trips,
        trips_per_day_reverse: None,
        first_departure_s: None,
        last_departure_s: None,
        peak_headway_s: None,
        layover_origin_s: Some(d.turnaround_s),
        layover_destination_s: Some(d.turnaround_s),
        layover_source: "default",
        trips_per_year: d.annual_km / length_km.max(1e-3),
        annual_train_km: d.annual_km,
        vehicles_needed: 1,
        vehicles_source: "default",
    }
}

/// The station a GTFS stop id belongs to (patterns list stations).
fn station_of(feed: &GtfsRail, stop: &str) -> String {
    feed.stops.get(stop).map_or(stop.to_string(), |s| s.station.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn osm_tags_read_as_seconds() {
        assert_eq!(parse_interval_s("30"), Some(1800.0));
        assert_eq!(parse_interval_s("01:00"), Some(3600.0));
        assert_eq!(parse_interval_s("00:20:00"), Some(1200.0));
        assert_eq!(parse_interval_s("half-hourly"), None);
        assert_eq!(parse_interval_s("0"), None);
        assert_eq!(parse_service_span_s("Mo-Fr 05:00-23:30"), Some(18.5 * 3600.0));
        assert_eq!(parse_service_span_s("22:00-02:00"), Some(4.0 * 3600.0));
        assert_eq!(parse_service_span_s("24/7"), Some(86_400.0));
        assert_eq!(parse_service_span_s("sunrise-sunset"), None);
    }

    /// A synthetic feed worked by hand: A → B in 30 min every hour 06:00–09:00 (4 trips) and
    /// B → A at :40 (4 trips), weekdays of one week; one feed with blocks, one without.
    #[test]
    fn a_feeds_service_is_counted_as_by_hand() {
        let dir = std::env::temp_dir().join(format!("torpa-service-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for blocks in [false, true] {
            let mut trips = String::from("route_id,service_id,trip_id,block_id\n");
            let mut times = String::from("trip_id,arrival_time,departure_time,stop_id,stop_sequence\n");
            for h in 6..10 {
                let block = if blocks { format!("b{}", h % 2) } else { String::new() };
                trips.push_str(&format!("r,wk,out{h},{block}\nr,wk,back{h},{block}\n"));
                times
                    .push_str(&format!("out{h},{h:02}:00:00,{h:02}:00:00,A,1\nout{h},{h:02}:30:00,{h:02}:30:00,B,2\n"));
                times.push_str(&format!(
                    "back{h},{h:02}:40:00,{h:02}:40:00,B,1\nback{h},{:02}:10:00,{:02}:10:00,A,2\n",
                    h + 1,
                    h + 1
                ));
            }
            let zip = dir.join(format!("feed-{blocks}.zip"));
            super::super::gtfs::write_test_zip(
                &zip,
                [
                    ("agency.txt", "agency_id,agency_name\nx,X\n".to_string()),
                    ("routes.txt", "route_id,agency_id,route_short_name,route_type\nr,x,S9,2\n".to_string()),
                    ("stops.txt", "stop_id,stop_name,stop_lat,stop_lon\nA,A,49.0,8.0\nB,B,49.1,8.1\n".to_string()),
                    ("trips.txt", trips),
                    ("stop_times.txt", times),
                    // Mon 2025-06-16 … Sun 06-22, weekdays; Wednesday removed, Saturday added.
                    ("calendar.txt", "service_id,monday,tuesday,wednesday,thursday,friday,saturday,sunday,start_date,end_date\nwk,1,1,1,1,1,0,0,20250616,20250622\n".to_string()),
                    ("calendar_dates.txt", "service_id,date,exception_type\nwk,20250618,2\nwk,20250621,1\n".to_string()),
                ],
            );
            let feed = super::super::gtfs::read_rail(&zip).unwrap();
            assert_eq!(feed.service_days[0].len(), 5, "Mon, Tue, Thu, Fri, Sat");
            let d = Defaults { annual_km: 150_000.0, daily_range_km: 600.0, turnaround_s: 1200.0 };
            let s = from_gtfs("t", &feed, "r", "A", "B", 20.0, &d).unwrap();
            assert_eq!((s.trips_per_day, s.trips_per_day_reverse), (4, Some(4)));
            assert_eq!(s.service_day.as_deref(), Some("2025-06-16"), "the earliest of the busiest days");
            assert_eq!((s.first_departure_s, s.last_departure_s), (Some(6.0 * 3600.0), Some(9.0 * 3600.0)));
            // Out arrives at B at :30, the next back leaves at :40: 10 min. Back arrives at A
            // at :10, the next out at :00: 50 min (the last back has no out after it).
            assert_eq!(s.layover_destination_s, Some(600.0));
            assert_eq!(s.layover_origin_s, Some(3000.0));
            // 4 trips × 5 days over the feed's 6 days (Mon … Sat), scaled to 365.
            assert!((s.trips_per_year - 20.0 * 365.0 / 6.0).abs() < 1e-9);
            assert!((s.annual_train_km - s.trips_per_year * 20.0).abs() < 1e-9);
            if blocks {
                // Two blocks alternate hour by hour (b0: 6, 8; b1: 7, 9): two trains.
                assert_eq!((s.vehicles_needed, s.vehicles_source), (2, "blocks"));
            } else {
                // The round trip 30 + 30 + 10 + 50 min = 2 h at one trip an hour: two trains.
                assert_eq!((s.vehicles_needed, s.vehicles_source), (2, "circulation"));
            }
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
