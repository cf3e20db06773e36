//! What `torpa tracks` writes beside the XML tracks: `index.parquet` (one row per track),
//! `stations.parquet` (every station used, with its matches and scores), `paths.geojson` (the
//! routed path of every section), `report.json` and `report.md` (the quality report). Each
//! file is written to a temporary name and renamed.

use std::path::Path;

use polars::prelude::{Column, DataFrame};

use super::tracks::{RegionReport, TrackReport};
use crate::output::parquet::{enum_column, string_lists};

/// The routed path (lat, lon) of each section of a track, in the order of `RegionReport::tracks`.
pub type TrackPaths = Vec<Vec<(f64, f64)>>;

fn parquet(df: &mut DataFrame, path: &Path) -> anyhow::Result<()> {
    let table = path.file_stem().map(|t| t.to_string_lossy().into_owned()).unwrap_or_default();
    let bytes = crate::output::parquet::encode(df, &table).map_err(|e| anyhow::anyhow!("{}: {e:#}", path.display()))?;
    ddm::atomic::write(path, &bytes)?;
    Ok(())
}

fn index_table(report: &RegionReport) -> anyhow::Result<DataFrame> {
    let t = &report.tracks;
    let col_f = |name: &str, f: fn(&TrackReport) -> f64| Column::new(name.into(), t.iter().map(f).collect::<Vec<_>>());
    let col_s =
        |name: &str, f: fn(&TrackReport) -> String| Column::new(name.into(), t.iter().map(f).collect::<Vec<_>>());
    let timetables = super::tracks::TIMETABLE_KINDS.map(|k| k.to_string());
    let timetable_names: Vec<&str> = timetables.iter().map(String::as_str).collect();
    DataFrame::new(
        t.len(),
        vec![
            col_s("track", |r| r.track.clone()),
            col_s("line", |r| r.line.clone()),
            col_s("name", |r| r.name.clone()),
            enum_column(
                "source",
                t.iter()
                    .map(|r| match r.source {
                        super::plan::PlanSource::Gtfs { .. } => "gtfs",
                        super::plan::PlanSource::Osm { .. } => "osm",
                    })
                    .collect(),
                &["gtfs", "osm"],
            )?,
            string_lists("route_ids", &t.iter().map(|r| vec![r.route_ids.clone()]).collect::<Vec<_>>()),
            string_lists("stations", &t.iter().map(|r| r.stations.clone()).collect::<Vec<_>>()),
            Column::new("stations_n".into(), t.iter().map(|r| r.stations.len() as u32).collect::<Vec<_>>()),
            col_f("length_m", |r| r.length_m),
            col_f("electrified_share", |r| r.electrified_share),
            col_f("speed_from_osm_share", |r| r.speed_from_osm_share),
            col_f("supply_from_osm_share", |r| r.supply_from_osm_share),
            enum_column("timetable", t.iter().map(|r| r.timetable.as_str()).collect(), &timetable_names)?,
            Column::new("clipped".into(), t.iter().map(|r| !r.clipped_stops.is_empty()).collect::<Vec<_>>()),
            Column::new(
                "unroutable_pairs".into(),
                t.iter().map(|r| r.unroutable_pairs.len() as u32).collect::<Vec<_>>(),
            ),
            col_f("detour_ratio_max", |r| r.detour_ratio_max),
            Column::new("timetable_ratio_max".into(), t.iter().map(|r| r.timetable_ratio_max).collect::<Vec<_>>()),
            col_f("grade_min_permille", |r| r.grade_min_permille),
            col_f("grade_max_permille", |r| r.grade_max_permille),
            string_lists(
                "source_checksums",
                &vec![report.sources.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>(); t.len()],
            ),
            col_s("file", |r| r.file.clone()),
        ],
    )
    .map_err(|e| anyhow::anyhow!("index table: {e}"))
}

fn stations_table(report: &RegionReport) -> anyhow::Result<DataFrame> {
    let s = &report.stations;
    let opt_s = |f: fn(&super::plan::PlannedStop) -> Option<String>| s.iter().map(f).collect::<Vec<_>>();
    let opt_f = |f: fn(&super::plan::PlannedStop) -> Option<f64>| s.iter().map(f).collect::<Vec<_>>();
    DataFrame::new(
        s.len(),
        vec![
            Column::new("station_id".into(), s.iter().map(|p| p.station_id()).collect::<Vec<_>>()),
            Column::new("name".into(), s.iter().map(|p| p.name.clone()).collect::<Vec<_>>()),
            Column::new("lat_deg".into(), s.iter().map(|p| p.lat_deg).collect::<Vec<_>>()),
            Column::new("lon_deg".into(), s.iter().map(|p| p.lon_deg).collect::<Vec<_>>()),
            Column::new("gtfs_id".into(), opt_s(|p| p.gtfs_id.clone())),
            Column::new("gtfs_name".into(), opt_s(|p| p.gtfs_name.clone())),
            Column::new("osm_id".into(), s.iter().map(|p| p.osm_id).collect::<Vec<_>>()),
            Column::new("osm_name".into(), opt_s(|p| p.osm_name.clone())),
            Column::new("osm_score".into(), opt_f(|p| p.osm_score)),
            Column::new("eva".into(), opt_s(|p| p.eva.clone())),
            Column::new("ds100".into(), opt_s(|p| p.ds100.clone())),
            Column::new("db_name".into(), opt_s(|p| p.db_name.clone())),
            Column::new("db_score".into(), opt_f(|p| p.db_score)),
            Column::new("db_distance_m".into(), opt_f(|p| p.db_distance_m)),
        ],
    )
    .map_err(|e| anyhow::anyhow!("stations table: {e}"))
}

/// Coordinates with 7 decimals (~1 cm): enough, and the same text on every run.
fn position(p: (f64, f64)) -> serde_json::Value {
    let r = |v: f64| (v * 1e7).round() / 1e7;
    serde_json::json!([r(p.1), r(p.0)])
}

fn geojson(tracks: &[TrackReport], paths: &[TrackPaths]) -> serde_json::Value {
    let features: Vec<serde_json::Value> = tracks
        .iter()
        .zip(paths)
        .flat_map(|(t, legs)| {
            legs.iter().zip(&t.pairs).map(move |(leg, pair)| {
                serde_json::json!({
                    "type": "Feature",
                    "geometry": {"type": "LineString", "coordinates": leg.iter().map(|&p| position(p)).collect::<Vec<_>>()},
                    "properties": {
                        "track": t.track, "line": t.line, "from": pair.from, "to": pair.to,
                        "length_m": (pair.length_m * 10.0).round() / 10.0,
                        "detour_ratio": (pair.detour_ratio * 1000.0).round() / 1000.0,
                        "reversals": pair.reversals,
                    },
                })
            })
        })
        .collect();
    serde_json::json!({"type": "FeatureCollection", "features": features})
}

fn markdown(report: &RegionReport) -> String {
    let mut md = format!(
        "# Tracks of region {}\n\n| track | line | source | km | electrified | speed from OSM | max detour | timetable ratio | grades ‰ | clipped | unroutable |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        report.region
    );
    for r in &report.tracks {
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.0} % | {:.0} % | {:.2} | {} | {:.1} … {:.1} | {} | {} |\n",
            r.track,
            r.line,
            r.timetable,
            r.length_m / 1e3,
            r.electrified_share * 100.0,
            r.speed_from_osm_share * 100.0,
            r.detour_ratio_max,
            r.timetable_ratio_max.map_or("–".into(), |v| format!("{v:.2}")),
            r.grade_min_permille,
            r.grade_max_permille,
            r.clipped_stops.len(),
            r.unroutable_pairs.len()
        ));
    }
    md.push_str(&format!(
        "\n{} rail ways in the extract, {} way nodes outside it (lines clipped to their covered stop pairs).\n",
        report.osm_rail_ways, report.osm_nodes_outside_extract
    ));
    let list = |md: &mut String, title: &str, items: &[String]| {
        md.push_str(&format!("\n## {title} ({})\n\n", items.len()));
        for i in items {
            md.push_str(&format!("- {i}\n"));
        }
    };
    let clipped: Vec<String> = report
        .tracks
        .iter()
        .filter(|t| !t.clipped_stops.is_empty())
        .map(|t| {
            // Members outside the extract have no name there: counted, not listed.
            let (outside, named): (Vec<&String>, Vec<&String>) =
                t.clipped_stops.iter().partition(|s| s.ends_with("(outside the extract)"));
            let mut parts: Vec<String> = named.iter().map(|s| s.to_string()).collect();
            if !outside.is_empty() {
                parts.push(format!("{} OSM stop members outside the extract", outside.len()));
            }
            format!("{} ({}): left out {}", t.track, t.line, parts.join(", "))
        })
        .collect();
    list(&mut md, "Clipped lines", &clipped);
    list(&mut md, "Failed lines", &report.failed);
    list(&mut md, "Skipped plans", &report.skipped);
    list(&mut md, "Warnings", &report.warnings);
    list(&mut md, "Notes", &report.notes);
    md
}

/// `services.parquet`: one row per track, its service and where each value comes from
/// (`etl::service`); null where nothing was computed.
fn services_table(report: &RegionReport) -> anyhow::Result<DataFrame> {
    use super::service::{LineService, SOURCES};
    let s: Vec<&LineService> = report.tracks.iter().filter_map(|t| t.service.as_ref()).collect();
    let f =
        |name: &str, g: fn(&LineService) -> f64| Column::new(name.into(), s.iter().map(|x| g(x)).collect::<Vec<_>>());
    let o = |name: &str, g: fn(&LineService) -> Option<f64>| {
        Column::new(name.into(), s.iter().map(|x| g(x)).collect::<Vec<Option<f64>>>())
    };
    let cols = vec![
        Column::new("track".into(), s.iter().map(|x| x.track.as_str()).collect::<Vec<_>>()),
        enum_column("source", s.iter().map(|x| x.source).collect(), &SOURCES)?,
        Column::new("service_day".into(), s.iter().map(|x| x.service_day.as_deref()).collect::<Vec<_>>()),
        Column::new("trips_per_day".into(), s.iter().map(|x| x.trips_per_day).collect::<Vec<u32>>()),
        Column::new(
            "trips_per_day_reverse".into(),
            s.iter().map(|x| x.trips_per_day_reverse).collect::<Vec<Option<u32>>>(),
        ),
        o("first_departure_s", |x| x.first_departure_s),
        o("last_departure_s", |x| x.last_departure_s),
        o("peak_headway_s", |x| x.peak_headway_s),
        o("layover_origin_s", |x| x.layover_origin_s),
        o("layover_destination_s", |x| x.layover_destination_s),
        enum_column("layover_source", s.iter().map(|x| x.layover_source).collect(), &SOURCES)?,
        f("trips_per_year", |x| x.trips_per_year),
        f("annual_train_km", |x| x.annual_train_km),
        Column::new("vehicles_needed".into(), s.iter().map(|x| x.vehicles_needed).collect::<Vec<u32>>()),
        enum_column(
            "vehicles_source",
            s.iter().map(|x| x.vehicles_source).collect(),
            &super::service::VEHICLE_SOURCES,
        )?,
    ];
    DataFrame::new(s.len(), cols).map_err(|e| anyhow::anyhow!("services table: {e}"))
}

pub fn write_all(report: &RegionReport, paths: &[TrackPaths], out: &Path) -> anyhow::Result<()> {
    parquet(&mut index_table(report)?, &out.join("index.parquet"))?;
    parquet(&mut services_table(report)?, &out.join("services.parquet"))?;
    parquet(&mut stations_table(report)?, &out.join("stations.parquet"))?;
    ddm::atomic::write(&out.join("paths.geojson"), serde_json::to_string(&geojson(&report.tracks, paths))?.as_bytes())?;
    ddm::atomic::write(&out.join("report.json"), serde_json::to_string_pretty(report)?.as_bytes())?;
    ddm::atomic::write(&out.join("report.md"), markdown(report).as_bytes())?;
    Ok(())
}
