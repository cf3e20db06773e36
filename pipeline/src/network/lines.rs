//! The network's lines, read once from a tracks folder: each track with its service, its two
//! termini (where the network may build chargers), the times its trains stand there, and its
//! longest unwired section (where it may build a wire island). What it is not: an evaluation
//! (`columns`) or a decision (`master`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use ddm::track::{SupplyType, Track};

use crate::optimize::LineService;

/// The first departure of a line whose timetable does not say, s after midnight: 05:00 [E],
/// the start of a German regional timetable day.
pub const DEFAULT_FIRST_DEPARTURE_S: f64 = 5.0 * 3600.0;

/// A station a line stops or turns at.
#[derive(Debug, Clone, PartialEq)]
pub struct Stop {
    pub id: String,
    pub name: String,
    pub lon: Option<f64>,
    pub lat: Option<f64>,
}

/// An unwired section a wire island could cover. Lines that run over the same pair of
/// stations (in either direction) share it.
#[derive(Debug, Clone, PartialEq)]
pub struct IslandSite {
    /// The two stations' ids, sorted, joined by `–`.
    pub key: String,
    pub from: String,
    pub to: String,
    pub section: usize,
    pub length_m: f64,
}

/// One line of the network: a track and its service.
#[derive(Debug, Clone)]
pub struct Line {
    pub id: String,
    pub name: String,
    /// The file's bytes as read (part of the columns' fingerprint).
    pub bytes: Vec<u8>,
    pub track: Track,
    pub service: LineService,
    pub origin: Stop,
    pub destination: Stop,
    /// Runs one train makes a day (its day's range over the track's length, at least one).
    pub runs_per_train: u32,
    pub layover_origin_s: f64,
    pub layover_destination_s: f64,
    /// Departures from the origin: the first, the interval between them, how many a day.
    pub first_departure_s: f64,
    pub headway_s: f64,
    pub departures: u32,
    /// Origin to destination by the track times (the timetable's), s.
    pub running_time_s: f64,
    pub island: Option<IslandSite>,
    /// The stations' positions, in running order, where the track states them (for the map).
    pub path: Vec<(f64, f64)>,
}

impl Line {
    /// The times trains of this line stand at `station` in a day, [arrival, departure) in s
    /// after midnight, from a regular-interval timetable: departures from the origin at
    /// `first_departure_s + k · headway_s`, arrival at the destination after
    /// `running_time_s`, standing there for its layover; at the origin the layover before
    /// each departure.
    pub fn standing(&self, at_origin: bool) -> Vec<(f64, f64)> {
        (0..self.departures)
            .map(|k| {
                let dep = self.first_departure_s + f64::from(k) * self.headway_s;
                if at_origin {
                    (dep - self.layover_origin_s, dep)
                } else {
                    let arr = dep + self.running_time_s;
                    (arr, arr + self.layover_destination_s)
                }
            })
            .collect()
    }
}

/// What services.parquet states about a track's day beyond what the optimisation reads.
#[derive(Debug, Clone, Copy, Default)]
struct Day {
    trips: Option<f64>,
    first_departure_s: Option<f64>,
    headway_s: Option<f64>,
    layover_origin_s: Option<f64>,
    layover_destination_s: Option<f64>,
}

fn days(tracks: &Path) -> anyhow::Result<BTreeMap<String, Day>> {
    use polars::prelude::DataType;
    let path = tracks.join("services.parquet");
    let mut out = BTreeMap::new();
    if !path.exists() {
        return Ok(out);
    }
    let df = crate::output::parquet::read_checked(&path)?;
    let col = |name: &str| {
        df.column(name).and_then(|c| c.cast(&DataType::Float64)).with_context(|| path.display().to_string())
    };
    let track =
        df.column("track").and_then(|c| c.cast(&DataType::String)).with_context(|| path.display().to_string())?;
    let source =
        df.column("source").and_then(|c| c.cast(&DataType::String)).with_context(|| path.display().to_string())?;
    let (trips, first, headway) = (col("trips_per_day")?, col("first_departure_s")?, col("peak_headway_s")?);
    let (lay_o, lay_d) = (col("layover_origin_s")?, col("layover_destination_s")?);
    for i in 0..df.height() {
        let f = |c: &polars::prelude::Column| c.f64().ok().and_then(|c| c.get(i));
        let Some(id) = track.str().ok().and_then(|c| c.get(i)) else { continue };
        // A line without a timetable has no day to read: its trains' own day is the design
        // settings' (runs back to back).
        if source.str().ok().and_then(|c| c.get(i)) == Some("default") {
            continue;
        }
        out.insert(
            id.to_string(),
            Day {
                trips: f(&trips),
                first_departure_s: f(&first),
                headway_s: f(&headway),
                layover_origin_s: f(&lay_o),
                layover_destination_s: f(&lay_d),
            },
        );
    }
    Ok(out)
}

/// The longest unwired section of a track: one with a subsection without supply.
fn longest_unwired(track: &Track) -> Option<IslandSite> {
    let mut best: Option<IslandSite> = None;
    for (i, s) in track.sections.iter().enumerate() {
        if s.subsections.iter().all(|u| u.supply_type != SupplyType::None) {
            continue;
        }
        let length_m = s.length_m();
        if best.as_ref().is_none_or(|b| length_m > b.length_m) {
            let (a, b) = if s.from <= s.to { (&s.from, &s.to) } else { (&s.to, &s.from) };
            best = Some(IslandSite {
                key: format!("{a}–{b}"),
                from: s.from.clone(),
                to: s.to.clone(),
                section: i,
                length_m,
            });
        }
    }
    best
}

fn stop(track: &Track, id: &str) -> Stop {
    match track.station(id) {
        Some(s) => Stop { id: s.id.clone(), name: s.name.clone(), lon: s.lon_deg, lat: s.lat_deg },
        None => Stop { id: id.to_string(), name: id.to_string(), lon: None, lat: None },
    }
}

/// Every track of the folder that reads, in file order, with its service (`services` from
/// [`crate::optimize::read_services`]); a track that does not read is returned as its error.
pub fn read_lines(
    tracks: &Path,
    services: &BTreeMap<String, LineService>,
    default: LineService,
) -> anyhow::Result<Vec<Result<Line, (PathBuf, String)>>> {
    let files = crate::optimize::batch::track_files(tracks)?;
    let days = days(tracks)?;
    let mut out = Vec::new();
    for file in files {
        let read = std::fs::read(&file).map_err(|e| e.to_string()).and_then(|bytes| {
            let text = String::from_utf8(bytes.clone()).map_err(|_| format!("{}: not UTF-8", file.display()))?;
            ddm::track::read_track_str(&text, &file.display().to_string())
                .map(|t| (bytes, t))
                .map_err(|e| e.to_string())
        });
        let (bytes, track) = match read {
            Ok(r) => r,
            Err(e) => {
                out.push(Err((file, e)));
                continue;
            }
        };
        let (Some(first), Some(last)) = (track.sections.first(), track.sections.last()) else {
            out.push(Err((file, "a track without sections".into())));
            continue;
        };
        let service = services.get(&track.id).copied().unwrap_or(default);
        let day = days.get(&track.id).copied().unwrap_or_default();
        let length_km = track.length_m() / 1e3;
        let runs_per_train = (service.per_train.daily_range_km / length_km).ceil().max(1.0) as u32;
        let turnaround = service.per_train.turnaround_s;
        let layover_origin_s = day.layover_origin_s.unwrap_or(turnaround);
        let layover_destination_s = day.layover_destination_s.unwrap_or(turnaround);
        let running_time_s: f64 =
            track.sections.iter().map(|s| s.track_time_s.unwrap_or(0.0) + s.stationary_time_s).sum();
        // Without a timetable, the trains run back to back: a round trip with its two
        // layovers, the fleet spread evenly over it.
        let cycle_s = 2.0 * running_time_s + layover_origin_s + layover_destination_s;
        let fleet = f64::from(service.vehicles.max(1));
        let headway_s = day.headway_s.filter(|h| *h > 0.0).unwrap_or(cycle_s / fleet).max(60.0);
        let departures = day
            .trips
            .filter(|t| *t >= 1.0)
            .unwrap_or_else(|| (f64::from(runs_per_train) * fleet / 2.0).ceil().max(1.0))
            as u32;
        let path = track.stations.iter().filter_map(|s| Some((s.lon_deg?, s.lat_deg?))).collect();
        out.push(Ok(Line {
            id: track.id.clone(),
            name: track.name.clone(),
            origin: stop(&track, &first.from),
            destination: stop(&track, &last.to),
            island: longest_unwired(&track),
            bytes,
            service,
            runs_per_train,
            layover_origin_s,
            layover_destination_s,
            first_departure_s: day.first_departure_s.unwrap_or(DEFAULT_FIRST_DEPARTURE_S),
            headway_s,
            departures,
            running_time_s,
            path,
            track,
        }));
    }
    Ok(out)
}

/// The track with a wire island on `site`: every subsection of its section fed by the
/// overhead line at `supply_kw` (15 kV 16.7 Hz, the German network's).
pub fn with_island(track: &Track, site: &IslandSite, supply_kw: f64) -> Track {
    let mut t = track.clone();
    for u in &mut t.sections[site.section].subsections {
        if u.supply_type == SupplyType::None {
            u.supply_type = SupplyType::Overhead;
            u.power_supply_kw = Some(supply_kw);
            u.voltage_v = Some(15_000.0);
            u.frequency_hz = Some(16.7);
        }
    }
    t
}
