//! Region configs (`config/regions/*.toml`): a name, an area and the sources to build its
//! tracks from — an OSM extract, elevation rasters, GTFS feeds and optionally the DB station
//! list — each a file name in the cache or mirror, with the URL to fetch it from.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Deserialize;

use super::fetch::{Fetcher, Source};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    pub name: String,
    pub url: Option<String>,
    pub sha256: Option<String>,
    /// One tile of a tile pattern: it may not exist (no tiles over the sea).
    #[serde(skip)]
    pub tile: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileSpec {
    /// First and last tile latitude / longitude (south-west corners, degrees).
    pub lat: [i32; 2],
    pub lon: [i32; 2],
    /// URL pattern with {NS}, {lat:02}, {EW}, {lon:03}.
    pub url: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OsmSpec {
    pub source: SourceSpec,
    /// `railway=*` values taken as track (default: rail and light_rail; add narrow_gauge, or
    /// tram for a tram network).
    pub kinds: Option<Vec<String>>,
    /// `route=*` values of the relations read as lines (default: train and light_rail, which
    /// S-Bahn and Stadtbahn lines use; add tram for trams).
    pub routes: Option<Vec<String>>,
    /// `service=*` values left out (default: yard, spur).
    pub excluded_service: Option<Vec<String>>,
    /// `usage=*` values left out (default: military, tourism, test).
    pub excluded_usage: Option<Vec<String>>,
}

impl OsmSpec {
    /// The OSM stage's filter: the defaults, with what the region sets.
    pub fn filter(&self) -> super::osm::OsmFilter {
        let d = super::osm::OsmFilter::default();
        super::osm::OsmFilter {
            kinds: self.kinds.clone().unwrap_or(d.kinds),
            routes: self.routes.clone().unwrap_or(d.routes),
            excluded_service: self.excluded_service.clone().unwrap_or(d.excluded_service),
            excluded_usage: self.excluded_usage.clone().unwrap_or(d.excluded_usage),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemSpec {
    #[serde(default)]
    pub sources: Vec<SourceSpec>,
    pub tiles: Option<TileSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GtfsSpec {
    #[serde(default)]
    pub sources: Vec<SourceSpec>,
}

/// The DB station list (`db-stations` ndjson), for station names, EVA numbers and DS100 codes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationsSpec {
    pub source: SourceSpec,
}

/// A region config (`config/regions/*.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub name: String,
    /// west, south, east, north.
    pub bbox: [f64; 4],
    pub osm: OsmSpec,
    pub dem: DemSpec,
    pub gtfs: GtfsSpec,
    pub stations: Option<StationsSpec>,
}

/// The smallest width and height of a region's area, degrees (estimate: two stations of a
/// line lie at least a few hundred metres apart).
pub const MIN_EXTENT_DEG: f64 = 0.005;

impl Region {
    pub fn load(path: &Path) -> anyhow::Result<Region> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let r: Region = toml::from_str(&text).with_context(|| format!("region {}", path.display()))?;
        let [w, s, e, n] = r.bbox;
        let lon = -180.0..=180.0;
        let lat = -90.0..=90.0;
        if !(w < e && s < n && lon.contains(&w) && lon.contains(&e) && lat.contains(&s) && lat.contains(&n)) {
            bail!("region {}: bbox {:?} is not [west, south, east, north] in degrees", path.display(), r.bbox);
        }
        if e - w < MIN_EXTENT_DEG || n - s < MIN_EXTENT_DEG {
            bail!(
                "region {}: bbox {:?} spans {:.2e}° × {:.2e}°: expected at least {MIN_EXTENT_DEG}° each way \
                 (≈ 350–550 m), the least that holds two stations of a line",
                path.display(),
                r.bbox,
                e - w,
                n - s
            );
        }
        Ok(r)
    }

    /// Whether a point (lat, lon) lies in the region's area.
    pub fn contains(&self, lat: f64, lon: f64) -> bool {
        let [w, s, e, n] = self.bbox;
        (s..=n).contains(&lat) && (w..=e).contains(&lon)
    }

    /// The DEM sources: listed files, and tiles expanded from the pattern.
    pub fn dem_sources(&self) -> Vec<SourceSpec> {
        let mut out = self.dem.sources.clone();
        if let Some(t) = &self.dem.tiles {
            for lat in t.lat[0]..=t.lat[1] {
                for lon in t.lon[0]..=t.lon[1] {
                    let url = t
                        .url
                        .replace("{NS}", if lat >= 0 { "N" } else { "S" })
                        .replace("{EW}", if lon >= 0 { "E" } else { "W" })
                        .replace("{lat:02}", &format!("{:02}", lat.abs()))
                        .replace("{lon:03}", &format!("{:03}", lon.abs()));
                    let name = format!("dem/{}", url.rsplit('/').next().unwrap_or("tile.tif"));
                    out.push(SourceSpec { name, url: Some(url), sha256: None, tile: true });
                }
            }
        }
        out
    }
}

/// Fetch a source into the cache (or find it in the mirror).
pub fn fetch(f: &Fetcher, s: &SourceSpec) -> anyhow::Result<PathBuf> {
    let source = Source { url: s.url.clone().unwrap_or_default(), name: s.name.clone(), sha256: s.sha256.clone() };
    if f.mirror.is_none() && s.url.is_none() {
        bail!("{}: no URL and no mirror: give --mirror DIR (or TORPA_MIRROR)", s.name);
    }
    Ok(f.fetch(&source)?.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(name: &str) -> Region {
        Region::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/regions").join(name)).unwrap()
    }

    #[test]
    fn every_region_config_loads_and_the_real_ones_name_a_url_for_every_source() {
        for name in ["heidelberg.toml", "lauf.toml", "bavaria.toml", "germany.toml"] {
            let r = config(name);
            assert!(r.stations.is_some(), "{name}: no station list");
            let all: Vec<SourceSpec> = std::iter::once(r.osm.source.clone())
                .chain(r.dem_sources())
                .chain(r.gtfs.sources.clone())
                .chain(r.stations.iter().map(|s| s.source.clone()))
                .collect();
            let real = matches!(name, "bavaria.toml" | "germany.toml");
            for s in &all {
                // Sample regions read a mirror; the real ones work unchanged with internet.
                assert_eq!(s.url.as_deref().is_some_and(|u| u.starts_with("https://")), real, "{name}: {}", s.name);
            }
        }
        // Bavaria's elevation: the Copernicus GLO-30 tiles 47–50 N × 8–13 E.
        let tiles = config("bavaria.toml").dem_sources();
        assert_eq!(tiles.len(), 4 * 6);
        let t = tiles.iter().find(|t| t.name == "dem/Copernicus_DSM_COG_10_N47_00_E008_00_DEM.tif").unwrap();
        assert!(t.tile);
        assert_eq!(
            t.url.as_deref(),
            Some(
                "https://copernicus-dem-30m.s3.amazonaws.com/Copernicus_DSM_COG_10_N47_00_E008_00_DEM/Copernicus_DSM_COG_10_N47_00_E008_00_DEM.tif"
            )
        );
        let mut r = config("lauf.toml");
        assert_eq!(r.osm.filter().kinds, ["rail", "light_rail"]);
        assert_eq!(r.osm.filter().routes, ["train", "light_rail"], "trams stay out by default");
        r.osm.kinds = Some(vec!["rail".into(), "narrow_gauge".into()]);
        assert_eq!(r.osm.filter().kinds, ["rail", "narrow_gauge"]);
        assert_eq!(r.osm.filter().excluded_service, ["yard", "spur"]);
        assert!(
            r.contains(49.501127, 11.277998) && !r.contains(49.445615, 11.082992),
            "Lauf West in, Nürnberg Hbf out"
        );
    }

    #[test]
    fn a_bad_area_is_refused_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("torpa-region-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("upside-down.toml");
        std::fs::write(
            &p,
            "name = \"x\"\nbbox = [11.3, 49.5, 11.2, 49.4]\n[osm]\nsource = { name = \"a.pbf\" }\n[dem]\n[gtfs]\n",
        )
        .unwrap();
        let e = format!("{:#}", Region::load(&p).unwrap_err());
        assert!(e.contains("upside-down.toml") && e.contains("[west, south, east, north]"), "{e}");
        for (bbox, what) in [
            ("[0, 0, 1e-9, 1e-9]", "expected at least 0.005°"),
            ("[11.2, 49.4, 191.0, 49.5]", "[west, south, east, north]"),
            ("[11.2, 49.4, 11.3, 95.0]", "[west, south, east, north]"),
        ] {
            std::fs::write(
                &p,
                format!("name = \"x\"\nbbox = {bbox}\n[osm]\nsource = {{ name = \"a.pbf\" }}\n[dem]\n[gtfs]\n"),
            )
            .unwrap();
            let e = format!("{:#}", Region::load(&p).unwrap_err());
            assert!(e.contains(what), "{bbox}: {e}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
