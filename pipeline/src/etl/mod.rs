//! Track generation (ETL), stage by stage, each module one stage and one data type handed on:
//!
//! - `region`: the region config (area, sources) → file names and URLs.
//! - `fetch`: sources into a cache (ETag/Range/SHA-256), or from a mirror → local paths.
//! - `osm`: rail ways, stops and train routes from a PBF extract → [`osm::RailNetwork`].
//! - `geom`: distances, bearings, points along a path (`geo`), a local plane, a grid index
//!   for radius look-ups: the geometry every stage below uses.
//! - `graph`: the track graph with switch angles and reversals; routing → [`graph::Route`].
//! - `gtfs`: rail routes, stop patterns, dwell and running times → [`gtfs::GtfsRail`].
//! - `stations`: the DB station list and name/distance matching with scores.
//! - `plan`: which stations each line calls at, from GTFS or OSM relations, clipped to the
//!   extract → [`plan::LinePlan`].
//! - `dem`: elevation profiles from SRTM, GeoTIFF and COG through GDAL → [`dem::Profile`].
//! - `section`: a routed path and its profile into subsections.
//! - `service`: a line's service (trips, layovers, vehicles, train-km) from GTFS, OSM tags or
//!   the defaults → [`service::LineService`].
//! - `tracks`: the stages wired into `torpa tracks` → XML tracks and [`tracks::RegionReport`].
//! - `report`: index.parquet, services.parquet, stations.parquet, paths.geojson, report.json / report.md.

pub mod dem;
pub mod fetch;
#[cfg(test)]
mod fuzz;
pub mod geom;
pub mod graph;
pub mod gtfs;
pub mod osm;
pub mod plan;
pub mod region;
pub mod report;
pub mod section;
pub mod service;
pub mod stations;
pub mod tracks;

/// A file of the real sample data (`../shared/data`, or `TORPA_SAMPLE_DATA`), for tests; says
/// why a test skips when it is absent.
#[cfg(test)]
pub fn sample_data(name: &str) -> Option<std::path::PathBuf> {
    let base = std::env::var_os("TORPA_SAMPLE_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    let p = base.join(name);
    if p.exists() {
        Some(p)
    } else {
        println!("skipped: sample data {} is absent (set TORPA_SAMPLE_DATA)", p.display());
        None
    }
}
