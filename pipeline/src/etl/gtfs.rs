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
}

#[derive(Debug, Clone, Default)]
pub struct GtfsRail {
    pub routes: Vec<RailRoute>,
    pub stops: BTreeMap<String, GtfsStop>,
    pub patterns: Vec<StopPattern>,
    pub warnings: Vec<String>,
}

pub fn is_rail_route_type(t: u32) -> bool {
    t == 2 || (100..=117).contains(&t)
}

/// "HH:MM:SS" (hours may exceed 24) to seconds.
pub fn parse_time(t: &str) -> Option<u32> {
    let mut it = t.trim().split(':');
    let (h, m, s) = (it.next()?.parse::<u32>().ok()?, it.next()?.parse::<u32>().ok()?, it.next()?.parse::<u32>().ok()?);
    (m < 60 && s < 60).then_some(h * 3600 + m * 60 + s)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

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
        let entry = self.archive.by_name(file).with_context(|| format!("{}: {file} is missing", self.name))?;
        let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(Box::new(entry) as Box<dyn Read>);
        let headers: HashMap<String, usize> = reader
            .headers()
            .with_context(|| format!("{}: {file}: no header line", self.name))?
            .iter()
            .enumerate()
            .map(|(i, h)| (h.trim().trim_start_matches('\u{feff}').to_string(), i))
            .collect();
        for (line, rec) in reader.records().enumerate() {
            let rec = rec.with_context(|| format!("{}: {file}: line {}", self.name, line + 2))?;
            each(&headers, &rec);
        }
        Ok(())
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

    let mut trip_route: HashMap<String, String> = HashMap::new();
    feed.table("trips.txt", |h, r| {
        if let (Some(trip), Some(route)) = (field(h, r, "trip_id"), field(h, r, "route_id"))
            && rail_routes.contains_key(route)
        {
            trip_route.insert(trip.to_string(), route.to_string());
        }
    })?;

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

    // stop_times: streamed; only rail trips are kept.
    let mut calls: HashMap<String, Vec<(u32, String, Option<u32>, Option<u32>)>> = HashMap::new();
    let mut rows = 0usize;
    feed.table("stop_times.txt", |h, r| {
        rows += 1;
        let Some(trip) = field(h, r, "trip_id") else { return };
        if !trip_route.contains_key(trip) {
            return;
        }
        let seq = field(h, r, "stop_sequence").and_then(|s| s.parse().ok()).unwrap_or(0);
        let stop = field(h, r, "stop_id").unwrap_or_default().to_string();
        let arr = field(h, r, "arrival_time").and_then(parse_time);
        let dep = field(h, r, "departure_time").and_then(parse_time);
        calls.entry(trip.to_string()).or_default().push((seq, stop, arr, dep));
    })?;
    if rows == 0 {
        bail!("gtfs: {name}: stop_times.txt has no rows");
    }

    // Group trips by (route, station sequence).
    type Samples = (usize, Vec<Vec<f64>>, Vec<Vec<f64>>);
    let mut groups: BTreeMap<(String, Vec<String>), Samples> = BTreeMap::new();
    let mut trips: Vec<(&String, &mut Vec<(u32, String, Option<u32>, Option<u32>)>)> = calls.iter_mut().collect();
    trips.sort_by(|a, b| a.0.cmp(b.0));
    for (trip, c) in trips {
        c.sort_by_key(|x| x.0);
        let stations: Vec<String> =
            c.iter().map(|(_, s, _, _)| out.stops.get(s).map_or(s.clone(), |st| st.station.clone())).collect();
        let route = trip_route[trip].clone();
        let n = stations.len();
        let g =
            groups.entry((route, stations)).or_insert_with(|| (0, vec![vec![]; n], vec![vec![]; n.saturating_sub(1)]));
        g.0 += 1;
        for (i, (_, _, arr, dep)) in c.iter().enumerate() {
            if let (Some(a), Some(d)) = (arr, dep)
                && i > 0
                && i + 1 < n
            {
                g.1[i].push(f64::from(d.saturating_sub(*a)));
            }
            if i + 1 < n
                && let (Some(d), Some(a)) = (dep.or(*arr), c[i + 1].2.or(c[i + 1].3))
            {
                g.2[i].push(f64::from(a.saturating_sub(d)));
            }
        }
    }
    for ((route_id, stations), (trips, dwell, running)) in groups {
        if stations.len() < 2 {
            continue;
        }
        out.patterns.push(StopPattern {
            route_id,
            stations,
            trips,
            dwell_s: dwell.into_iter().map(median).collect(),
            running_s: running.into_iter().map(median).collect(),
        });
    }
    Ok(out)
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

    #[test]
    fn a_feed_without_stop_times_is_a_clear_error() {
        let dir = std::env::temp_dir().join(format!("torpa-gtfs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("broken.zip");
        {
            let f = std::fs::File::create(&path).unwrap();
            let mut z = zip::ZipWriter::new(f);
            let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
            for (name, text) in [
                ("routes.txt", "route_id,route_type\nr,2\n"),
                ("trips.txt", "route_id,trip_id\nr,t\n"),
                ("stops.txt", "stop_id,stop_name\ns,S\n"),
            ] {
                z.start_file(name, opts).unwrap();
                std::io::Write::write_all(&mut z, text.as_bytes()).unwrap();
            }
            z.finish().unwrap();
        }
        let e = read_rail(&path).unwrap_err().to_string();
        assert!(e.contains("broken.zip") && e.contains("has no stop_times.txt"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
