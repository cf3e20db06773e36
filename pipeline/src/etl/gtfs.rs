//! The GTFS stage of track generation: rail routes, trips grouped into stop patterns, dwell and
//! running times per stop pair — from a feed zip, with `stop_times.txt` streamed (only the
//! rows of rail trips are kept) rather than loaded whole.
//!
//! Rail routes are `route_type` 2 and 100–117 (the raw type is kept). Messy feeds load with
//! warnings: a missing `agency.txt` or agency id, unnamed stops (named by their id), platforms
//! folded into their parent station.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::Path;

use anyhow::{Context, bail};

#[derive(Debug, Clone, PartialEq)]
pub struct GtfsStop {
    pub id: String,
    pub name: String,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// The station a platform belongs to (`parent_station`), or itself.
    pub station: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RailRoute {
    pub id: String,
    pub short_name: String,
    pub long_name: String,
    /// The raw `route_type` (2, or 100–117 in the extended types).
    pub route_type: u32,
}

/// Trips of one route that call at the same stations in the same order.
#[derive(Debug, Clone, PartialEq)]
pub struct StopPattern {
    pub route_id: String,
    /// Station ids in calling order.
    pub stations: Vec<String>,
    pub trips: usize,
    /// Median dwell at each station (0 at the ends), s.
    pub dwell_s: Vec<f64>,
    /// Median departure-to-arrival time of each consecutive pair, s.
    pub running_s: Vec<f64>,
    /// Each trip of the pattern, in trip-id order: when it leaves, on which days, in which block.
    pub trip_list: Vec<PatternTrip>,
}

/// One trip of a pattern, as the line's service counts it.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternTrip {
    /// Departure from the pattern's first station (its arrival where it has no departure),
    /// seconds after midnight of its service day (may exceed a day).
    pub start_s: u32,
    /// Index into [`GtfsRail::service_days`].
    pub service: usize,
    /// `block_id`: the trips one vehicle runs in turn, where the feed says.
    pub block: Option<String>,
}

#[derive(Debug, Clone, Default)]
pub struct GtfsRail {
    pub routes: Vec<RailRoute>,
    pub stops: BTreeMap<String, GtfsStop>,
    pub patterns: Vec<StopPattern>,
    /// The days each service of a rail trip runs (YYYYMMDD), from `calendar.txt` and
    /// `calendar_dates.txt`; indexed by [`PatternTrip::service`].
    pub service_days: Vec<std::collections::BTreeSet<u32>>,
    pub warnings: Vec<String>,
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (i64::from(m) + 9) % 12;
    let doy = (153 * mp + 2) / 5 + i64::from(d) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date of a day number (the inverse of [`days_from_civil`]) as YYYYMMDD.
pub fn civil_from_days(z: i64) -> u32 {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y * 10_000 + m * 100 + d) as u32
}

/// YYYYMMDD as a day number; `None` for a date that is none.
pub fn day_number(date: u32) -> Option<i64> {
    let (y, m, d) = (i64::from(date / 10_000), date / 100 % 100, date % 100);
    ((1..=12).contains(&m) && (1..=31).contains(&d)).then(|| days_from_civil(y, m, d))
}

/// The most days a service's `calendar.txt` range is expanded to (estimate: a timetable year
/// and its margins; a range to 2099 would otherwise be expanded day by day).
const MAX_CALENDAR_DAYS: i64 = 800;

pub fn is_rail_route_type(t: u32) -> bool {
    t == 2 || (100..=117).contains(&t)
}

/// "HH:MM:SS" (hours may exceed 24) to seconds.
pub fn parse_time(t: &str) -> Option<u32> {
    let mut it = t.trim().split(':');
    let (h, m, s) = (it.next()?.parse::<u32>().ok()?, it.next()?.parse::<u32>().ok()?, it.next()?.parse::<u32>().ok()?);
    (m < 60 && s < 60).then_some(h * 3600 + m * 60 + s)
}

fn median(mut v: Vec<u32>) -> f64 {
    v.sort_unstable();
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => f64::from(v[n / 2]),
        n => 0.5 * (f64::from(v[n / 2 - 1]) + f64::from(v[n / 2])),
    }
}

/// One call of a rail trip: its stop sequence, the station's number, arrival and departure
/// ([`NO_TIME`] when the feed has none).
#[derive(Debug, Clone, Copy)]
struct Call {
    seq: u32,
    station: u32,
    arr: u32,
    dep: u32,
}

const NO_TIME: u32 = u32::MAX;

struct Feed {
    archive: zip::ZipArchive<std::fs::File>,
    name: String,
}

impl Feed {
    fn has(&self, file: &str) -> bool {
        self.archive.index_for_name(file).is_some()
    }

    /// Stream a table: `each(header index, record)` per row.
    fn table(
        &mut self,
        file: &str,
        mut each: impl FnMut(&HashMap<String, usize>, &csv::StringRecord),
    ) -> anyhow::Result<()> {
        self.table_lines(file, |_, h, r| each(h, r))
    }

    /// Stream a table: `each(line, header index, record)` per row, one record buffer reused.
    fn table_lines(
        &mut self,
        file: &str,
        mut each: impl FnMut(u64, &HashMap<String, usize>, &csv::StringRecord),
    ) -> anyhow::Result<()> {
        let entry = self.archive.by_name(file).with_context(|| format!("{}: {file} is missing", self.name))?;
        let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(Box::new(entry) as Box<dyn Read>);
        let headers: HashMap<String, usize> = reader
            .headers()
            .with_context(|| format!("{}: {file}: no header line", self.name))?
            .iter()
            .enumerate()
            .map(|(i, h)| (h.trim().trim_start_matches('\u{feff}').to_string(), i))
            .collect();
        let mut rec = csv::StringRecord::new();
        loop {
            let line = reader.position().line();
            match reader.read_record(&mut rec) {
                Ok(true) => each(rec.position().map_or(line, |p| p.line()), &headers, &rec),
                Ok(false) => return Ok(()),
                Err(e) => return Err(anyhow::Error::new(e).context(format!("{}: {file}: line {line}", self.name))),
            }
        }
    }
}

fn field<'a>(h: &HashMap<String, usize>, r: &'a csv::StringRecord, name: &str) -> Option<&'a str> {
    h.get(name).and_then(|&i| r.get(i)).map(str::trim).filter(|s| !s.is_empty())
}

/// Read the rail part of a GTFS feed.
pub fn read_rail(path: &Path) -> anyhow::Result<GtfsRail> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).with_context(|| format!("gtfs: opening {name}"))?;
    let archive = zip::ZipArchive::new(file).with_context(|| format!("gtfs: {name} is not a zip archive"))?;
    let mut feed = Feed { archive, name: name.clone() };
    let mut out = GtfsRail::default();
    for required in ["routes.txt", "trips.txt", "stops.txt", "stop_times.txt"] {
        if !feed.has(required) {
            bail!("gtfs: {name} has no {required}: expected a GTFS feed with routes, trips, stops and stop_times");
        }
    }
    if !feed.has("agency.txt") {
        out.warnings.push(format!("{name}: no agency.txt"));
    }

    let mut missing_agency = 0;
    feed.table("routes.txt", |h, r| {
        let Some(t) = field(h, r, "route_type").and_then(|t| t.parse::<u32>().ok()) else { return };
        if !is_rail_route_type(t) {
            return;
        }
        if field(h, r, "agency_id").is_none() {
            missing_agency += 1;
        }
        out.routes.push(RailRoute {
            id: field(h, r, "route_id").unwrap_or_default().to_string(),
            short_name: field(h, r, "route_short_name").unwrap_or_default().to_string(),
            long_name: field(h, r, "route_long_name").unwrap_or_default().to_string(),
            route_type: t,
        });
    })?;
    if missing_agency > 0 {
        out.warnings.push(format!("{name}: {missing_agency} rail route(s) without agency_id"));
    }
    let rail_routes: HashMap<String, usize> = out.routes.iter().enumerate().map(|(i, r)| (r.id.clone(), i)).collect();

    // Rail trips, each known by its position: stop_times rows then cost 16 bytes each, not a
    // trip id and a stop id as strings (a country's feed has tens of millions of rows).
    let mut trip_ix: HashMap<String, u32> = HashMap::new();
    // The route of each trip, its service (an index) and block.
    let mut trips: Vec<usize> = Vec::new();
    let mut trip_service: Vec<(usize, Option<String>)> = Vec::new();
    let mut service_ix: HashMap<String, usize> = HashMap::new();
    feed.table("trips.txt", |h, r| {
        if let (Some(trip), Some(route)) = (field(h, r, "trip_id"), field(h, r, "route_id"))
            && let Some(&route) = rail_routes.get(route)
            && !trip_ix.contains_key(trip)
        {
            trip_ix.insert(trip.to_string(), trips.len() as u32);
            trips.push(route);
            let service = field(h, r, "service_id").unwrap_or_default();
            let n = service_ix.len();
            let service = *service_ix.entry(service.to_string()).or_insert(n);
            trip_service.push((service, field(h, r, "block_id").map(str::to_string)));
        }
    })?;
    // The days of the rail trips' services.
    let mut days = vec![std::collections::BTreeSet::<u32>::new(); service_ix.len()];
    if feed.has("calendar.txt") {
        const WEEKDAYS: [&str; 7] = ["monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday"];
        feed.table("calendar.txt", |h, r| {
            let Some(&k) = field(h, r, "service_id").and_then(|s| service_ix.get(s)) else { return };
            let date = |c: &str| field(h, r, c).and_then(|d| d.parse::<u32>().ok()).and_then(day_number);
            let (Some(from), Some(to)) = (date("start_date"), date("end_date")) else { return };
            let on: Vec<bool> = WEEKDAYS.iter().map(|w| field(h, r, w) == Some("1")).collect();
            for day in from..=to.min(from + MAX_CALENDAR_DAYS) {
                // 1970-01-01 was a Thursday (index 3 from Monday).
                if on[(day + 3).rem_euclid(7) as usize] {
                    days[k].insert(civil_from_days(day));
                }
            }
        })?;
    }
    if feed.has("calendar_dates.txt") {
        feed.table("calendar_dates.txt", |h, r| {
            let Some(&k) = field(h, r, "service_id").and_then(|s| service_ix.get(s)) else { return };
            let Some(date) =
                field(h, r, "date").and_then(|d| d.parse::<u32>().ok()).filter(|d| day_number(*d).is_some())
            else {
                return;
            };
            match field(h, r, "exception_type") {
                Some("1") => {
                    days[k].insert(date);
                }
                Some("2") => {
                    days[k].remove(&date);
                }
                _ => {}
            }
        })?;
    }
    out.service_days = days;

    let mut unnamed = 0;
    feed.table("stops.txt", |h, r| {
        let Some(id) = field(h, r, "stop_id") else { return };
        let name = match field(h, r, "stop_name") {
            Some(n) => n.to_string(),
            None => {
                unnamed += 1;
                id.to_string()
            }
        };
        let lat = field(h, r, "stop_lat").and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
        let lon = field(h, r, "stop_lon").and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
        let station = field(h, r, "parent_station").unwrap_or(id).to_string();
        out.stops.insert(id.to_string(), GtfsStop { id: id.to_string(), name, lat_deg: lat, lon_deg: lon, station });
    })?;
    if unnamed > 0 {
        out.warnings.push(format!("{name}: {unnamed} stop(s) without a name, named by their id"));
    }

    // stop_times: streamed; only rail trips are kept, stops by their station's number.
    let mut station_ix: HashMap<String, u32> = HashMap::new();
    let mut stations: Vec<String> = Vec::new();
    let mut calls: Vec<Vec<Call>> = vec![Vec::new(); trips.len()];
    let (mut rows, mut rail_rows, mut timed_rows) = (0usize, 0usize, 0usize);
    let mut bad_times = 0usize;
    let mut first_bad: Option<String> = None;
    feed.table_lines("stop_times.txt", |line, h, r| {
        rows += 1;
        let Some(&trip) = field(h, r, "trip_id").and_then(|t| trip_ix.get(t)) else { return };
        rail_rows += 1;
        let seq = field(h, r, "stop_sequence").and_then(|s| s.parse().ok()).unwrap_or(0);
        let stop = field(h, r, "stop_id").unwrap_or_default();
        let station = out.stops.get(stop).map_or(stop, |st| st.station.as_str());
        let station = match station_ix.get(station) {
            Some(&i) => i,
            None => {
                station_ix.insert(station.to_string(), stations.len() as u32);
                stations.push(station.to_string());
                stations.len() as u32 - 1
            }
        };
        let mut time = |column: &str| {
            let text = field(h, r, column)?;
            let t = parse_time(text);
            if t.is_none() {
                bad_times += 1;
                first_bad.get_or_insert_with(|| format!("line {line}, {column} \"{text}\""));
            }
            t
        };
        let (arr, dep) = (time("arrival_time"), time("departure_time"));
        if arr.is_some() || dep.is_some() {
            timed_rows += 1;
        }
        calls[trip as usize].push(Call { seq, station, arr: arr.unwrap_or(NO_TIME), dep: dep.unwrap_or(NO_TIME) });
    })?;
    if rows == 0 {
        bail!("gtfs: {name}: stop_times.txt has no rows");
    }
    if rail_rows > 0 && timed_rows == 0 {
        bail!(
            "gtfs: {name}: stop_times.txt: none of the {rail_rows} rows of rail trips has a time \
             (arrival_time or departure_time as H:MM:SS){}: every track time would be a guess — \
             fix the feed, or leave it out of the region's [gtfs] to use minimum running time + 7 %",
            first_bad.map(|b| format!("; first unreadable: {b}")).unwrap_or_default()
        );
    }
    if let Some(b) = first_bad {
        out.warnings.push(format!(
            "{name}: stop_times.txt: {bad_times} time(s) of rail trips are not H:MM:SS (first: {b}); \
             those calls have no time, pairs without one use minimum running time + 7 %"
        ));
    }

    // Group trips by (route, station sequence), in trip-id order.
    type Samples = (usize, Vec<Vec<u32>>, Vec<Vec<u32>>, Vec<PatternTrip>);
    let mut groups: BTreeMap<(String, Vec<String>), Samples> = BTreeMap::new();
    let mut order: Vec<(&String, usize)> =
        trip_ix.iter().map(|(id, &t)| (id, t as usize)).filter(|&(_, t)| !calls[t].is_empty()).collect();
    order.sort_unstable();
    let time = |t: u32| (t != NO_TIME).then_some(t);
    for (_, t) in order {
        // Taken out, so that a trip's calls are freed once they are samples.
        let mut c = std::mem::take(&mut calls[t]);
        c.sort_by_key(|x| x.seq);
        let names: Vec<String> = c.iter().map(|x| stations[x.station as usize].clone()).collect();
        let route = out.routes[trips[t]].id.clone();
        let n = names.len();
        let g = groups
            .entry((route, names))
            .or_insert_with(|| (0, vec![vec![]; n], vec![vec![]; n.saturating_sub(1)], Vec::new()));
        g.0 += 1;
        if let Some(start) = c.iter().find_map(|x| time(x.dep).or(time(x.arr))).filter(|_| n > 0) {
            let (service, block) = trip_service[t].clone();
            g.3.push(PatternTrip { start_s: start, service, block });
        }
        for i in 0..n {
            let (arr, dep) = (time(c[i].arr), time(c[i].dep));
            if let (Some(a), Some(d)) = (arr, dep)
                && i > 0
                && i + 1 < n
            {
                g.1[i].push(d.saturating_sub(a));
            }
            if i + 1 < n
                && let (Some(d), Some(a)) = (dep.or(arr), time(c[i + 1].arr).or(time(c[i + 1].dep)))
            {
                g.2[i].push(a.saturating_sub(d));
            }
        }
    }
    for ((route_id, stations), (trips, dwell, running, trip_list)) in groups {
        if stations.len() < 2 {
            continue;
        }
        out.patterns.push(StopPattern {
            route_id,
            stations,
            trips,
            dwell_s: dwell.into_iter().map(median).collect(),
            running_s: running.into_iter().map(median).collect(),
            trip_list,
        });
    }
    Ok(out)
}

/// A zip of `files` (name, text) at `path`, as a feed is shipped: for tests.
#[cfg(test)]
pub(crate) fn write_test_zip<N: AsRef<str>, T: AsRef<str>>(path: &Path, files: impl IntoIterator<Item = (N, T)>) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, text) in files {
        z.start_file(name.as_ref(), opts).unwrap();
        std::io::Write::write_all(&mut z, text.as_ref().as_bytes()).unwrap();
    }
    z.finish().unwrap();
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::super::sample_data as sample;

    #[test]
    fn times_and_route_types() {
        assert_eq!(parse_time("09:51:00"), Some(35_460));
        assert_eq!(parse_time("25:01:30"), Some(90_090));
        assert_eq!(parse_time("9:61:00"), None);
        assert!(is_rail_route_type(2) && is_rail_route_type(109) && !is_rail_route_type(3) && !is_rail_route_type(700));
    }

    /// The IC 32 Oberstdorf – Ulm of the validation line, against `ulm-oberstdorf.md`.
    #[test]
    fn the_ic_feed_has_the_oberstdorf_ulm_pattern_with_its_times() {
        let Some(path) = sample("gtfs/ic_ice_gtfs_germany.zip") else { return };
        let feed = read_rail(&path).unwrap();
        assert!(feed.routes.iter().all(|r| r.route_type == 2));
        let name = |id: &String| feed.stops.get(id).map_or(id.clone(), |s| s.name.clone());
        // The IC 32 runs on beyond Ulm: take the pattern from Oberstdorf, up to Ulm Hbf.
        let pattern = feed
            .patterns
            .iter()
            .find(|p| {
                p.stations.first().map(name).as_deref() == Some("Oberstdorf")
                    && p.stations.iter().map(name).any(|n| n == "Ulm Hbf")
            })
            .expect("an Oberstdorf → Ulm pattern");
        let names: Vec<String> = pattern.stations.iter().map(name).collect();
        let ulm = names.iter().position(|n| n == "Ulm Hbf").unwrap();
        assert_eq!(
            names[..=ulm],
            ["Oberstdorf", "Fischen", "Sonthofen", "Immenstadt", "Kempten(Allgäu)Hbf", "Memmingen", "Ulm Hbf"]
        );
        // 09:51 – Fischen 09:59/10:01 – Sonthofen 10:09/10:11 – Immenstadt 10:20/10:38 –
        // Kempten 10:52/10:54 – Memmingen 11:21/11:24 – Ulm 11:55.
        assert_eq!(pattern.running_s[..ulm], [480.0, 480.0, 540.0, 840.0, 1620.0, 1860.0]);
        assert_eq!(pattern.dwell_s[1..ulm], [120.0, 120.0, 1080.0, 120.0, 180.0]);
        assert_eq!(pattern.dwell_s[0], 0.0);
    }

    #[test]
    fn a_messy_feed_loads_with_warnings() {
        let Some(path) = sample("gtfs/s2_nuernberg_lauf.zip") else { return };
        let feed = read_rail(&path).unwrap();
        assert!(feed.routes.iter().any(|r| r.short_name == "S2" && r.route_type == 109));
        println!("warnings: {:?}", feed.warnings);
        assert!(
            feed.warnings.iter().any(|w| w.contains("without a name") || w.contains("agency")),
            "{:?}",
            feed.warnings
        );
        let name = |id: &String| feed.stops.get(id).map_or(id.clone(), |s| s.name.clone());
        let lauf = feed.patterns.iter().filter(|p| p.stations.iter().map(name).any(|n| n == "Lauf West")).count();
        assert!(lauf > 0, "the S2 calls at Lauf West");
        // Platforms fold into stations: no pattern station is a platform id ("…:2:2").
        for p in &feed.patterns {
            for s in &p.stations {
                assert!(feed.stops.get(s).is_none_or(|st| st.station == *s), "{s} is a platform");
            }
        }
    }

    /// A feed of `files` (name, text) as a zip in a fresh folder.
    fn feed_zip(tag: &str, files: &[(&str, &str)]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("torpa-gtfs-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{tag}.zip"));
        write_test_zip(&path, files.iter().copied());
        path
    }

    #[test]
    fn broken_times_are_named_and_a_feed_with_no_usable_time_is_refused() {
        let base = [
            ("agency.txt", "agency_id,agency_name\na,A\n"),
            ("routes.txt", "route_id,agency_id,route_type\nr,a,2\nbus,a,3\n"),
            ("trips.txt", "route_id,trip_id\nr,t1\nr,t2\nbus,b1\n"),
            ("stops.txt", "stop_id,stop_name,stop_lat,stop_lon\nx,X,49,8\ny,Y,49.1,8\nz,Z,49.2,8\n"),
        ];
        // All of the rail trips' times broken (the bus has good ones: they do not count).
        let all_bad = "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n\
                       t1,8:61:00,8:61:00,x,1\nt1,x,x,y,2\nt1,25h,25h,z,3\nb1,08:00:00,08:00:00,x,1\nb1,08:05:00,08:05:00,y,2\n";
        let path = feed_zip("allbad", &[&base[..], &[("stop_times.txt", all_bad)]].concat());
        let e = read_rail(&path).unwrap_err().to_string();
        assert!(
            e.contains("allbad.zip")
                && e.contains("none of the 3 rows of rail trips has a time")
                && e.contains("line 2, arrival_time \"8:61:00\""),
            "{e}"
        );
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
        // One broken time among good ones: a warning naming it; that call counts as having no
        // arrival, so its departure (09:11) stands in: median of 600 and 660 s.
        let one_bad = "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n\
                       t1,08:00:00,08:00:00,x,1\nt1,08:10:00,08:11:00,y,2\nt1,08:20:00,08:20:00,z,3\n\
                       t2,09:00:00,09:00:00,x,1\nt2,9:1O:00,09:11:00,y,2\nt2,09:20:00,09:20:00,z,3\n";
        let path = feed_zip("onebad", &[&base[..], &[("stop_times.txt", one_bad)]].concat());
        let feed = read_rail(&path).unwrap();
        let w = feed.warnings.join("; ");
        assert!(w.contains("1 time(s) of rail trips are not H:MM:SS (first: line 6, arrival_time \"9:1O:00\")"), "{w}");
        assert_eq!(feed.patterns.len(), 1);
        assert_eq!(feed.patterns[0].running_s, vec![630.0, 540.0]);
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn a_feed_without_stop_times_is_a_clear_error() {
        let dir = std::env::temp_dir().join(format!("torpa-gtfs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("broken.zip");
        write_test_zip(
            &path,
            [
                ("routes.txt", "route_id,route_type\nr,2\n"),
                ("trips.txt", "route_id,trip_id\nr,t\n"),
                ("stops.txt", "stop_id,stop_name\ns,S\n"),
            ],
        );
        let e = read_rail(&path).unwrap_err().to_string();
        assert!(e.contains("broken.zip") && e.contains("has no stop_times.txt"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
