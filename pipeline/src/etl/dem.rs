//! The DEM stage of track generation (issue 4, item 4): elevation along a track path from
//! SRTM `.hgt` tiles (zipped or not), GeoTIFFs and COGs, read through GDAL into one mosaic.
//!
//! The path is resampled at equal steps of at most 25 m (the same positions from either end,
//! so the reverse profile is the mirror image), sampled bilinearly, NoData voids filled from
//! the nearest valid samples on either side, tunnels and bridges replaced by the straight line
//! between their ground ends, then made railway-like: a running median (window
//! [`ProfileRules::median_m`]) removes narrow spikes and dips of either sign (a tree, a
//! building, a river under an untagged bridge), the slope-limited lower envelope what no railway
//! can climb (SRTM pixels on a valley wall beside a track on the valley floor read high, never
//! low), and a centred moving average spreads the rest (a railway's gradient changes over
//! hundreds of metres, not at each DEM pixel). Every step is symmetric, so the reverse profile
//! is the mirror image.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::geom::{cumulative_m, point_along};

/// One raster: north-up, WGS 84. Its pixels are read on first use, so a region of many tiles
/// holds in memory only those its tracks touch, and opening costs no pixel reads.
struct Tile {
    name: String,
    /// The path GDAL opens (inside the zip for `.hgt.zip`).
    gdal_path: PathBuf,
    /// GDAL geotransform: x0, dx, 0, y0, 0, dy (dy < 0).
    gt: [f64; 6],
    width: usize,
    height: usize,
    nodata: Option<f64>,
    data: std::sync::OnceLock<Pixels>,
}

/// A tile's pixels as its raster stores them where that is 16-bit integers (SRTM: half the
/// memory of floats, 26 MB a 1″ tile), else as 32-bit floats. Either converts to f64 exactly.
enum Pixels {
    Int16(Vec<i16>),
    Float32(Vec<f32>),
}

impl Pixels {
    #[inline]
    fn get(&self, i: usize) -> f64 {
        match self {
            Pixels::Int16(v) => f64::from(v[i]),
            Pixels::Float32(v) => f64::from(v[i]),
        }
    }
}

impl Tile {
    fn pixels(&self) -> anyhow::Result<&Pixels> {
        if let Some(d) = self.data.get() {
            return Ok(d);
        }
        let ds = gdal::Dataset::open(&self.gdal_path).with_context(|| format!("dem: opening {}", self.name))?;
        let band = ds.rasterband(1).with_context(|| format!("dem: {}: no band 1", self.name))?;
        let (w, h) = (self.width, self.height);
        let reading = || format!("dem: reading {}", self.name);
        let pixels = if band.band_type() == gdal::raster::GdalDataType::Int16 {
            Pixels::Int16(
                band.read_as::<i16>((0, 0), (w, h), (w, h), None).with_context(reading)?.into_shape_and_vec().1,
            )
        } else {
            Pixels::Float32(
                band.read_as::<f32>((0, 0), (w, h), (w, h), None).with_context(reading)?.into_shape_and_vec().1,
            )
        };
        // Two threads may read the same tile at once: the first stored wins, both are equal.
        Ok(self.data.get_or_init(|| pixels))
    }
}

pub struct Dem {
    tiles: Vec<Tile>,
}

/// Heights a real surface has, m: the Dead Sea shore lies at −430 m, Everest at 8,849 m. A
/// pixel outside (SRTM's void −32,768, an int16 32,767 or −9,999 some rasters mark voids with
/// instead of their NoData tag) is a void and filled like one.
pub const ELEVATION_RANGE_M: (f64, f64) = (-500.0, 9000.0);

/// What a profile is made of, and what had to be repaired.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Distance along the path of each sample, m.
    pub s_m: Vec<f64>,
    pub elevation_m: Vec<f64>,
    /// Samples that fell in a NoData void and were filled from neighbours.
    pub voids_filled: usize,
}

/// How a profile is sampled and made railway-like.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileRules {
    /// Largest distance between samples, m (issue 4: ≤ 25 m).
    pub max_step_m: f64,
    /// Steepest gradient kept, ‰: EBO §7 allows 12.5 ‰ on main lines and 40 ‰ on branch lines
    /// (steeper only as exceptions); 40 keeps every ordinary line and removes narrower spikes.
    /// `None` keeps the raw samples.
    pub max_grade_permille: Option<f64>,
    /// Running-median window, m (estimate: removes outliers narrower than half of it).
    pub median_m: f64,
    /// Moving-average window, m (estimate: gradients change over hundreds of metres).
    pub smooth_m: f64,
}

impl Default for ProfileRules {
    fn default() -> ProfileRules {
        ProfileRules { max_step_m: 25.0, max_grade_permille: Some(40.0), median_m: 200.0, smooth_m: 400.0 }
    }
}

/// The greatest profile below `z` whose slope between neighbours is at most `rise` per step:
/// `min_j z[j] + rise·|i − j|`, in two passes. A spike narrower than its height / slope is cut
/// to a tent of that slope. The passes are mirror images: a reversed input gives the exactly
/// reversed output.
pub fn lower_envelope(z: &[f64], rise: f64) -> Vec<f64> {
    let mut out = z.to_vec();
    for i in 1..out.len() {
        out[i] = out[i].min(out[i - 1] + rise);
    }
    for i in (0..out.len().saturating_sub(1)).rev() {
        out[i] = out[i].min(out[i + 1] + rise);
    }
    out
}

/// Centred running median over `2·half + 1` samples, the window shrinking symmetrically at the
/// ends (so a reversed input gives the reversed output).
pub fn running_median(z: &[f64], half: usize) -> Vec<f64> {
    let mut window = Vec::with_capacity(2 * half + 1);
    (0..z.len())
        .map(|i| {
            let h = half.min(i).min(z.len() - 1 - i);
            window.clear();
            window.extend_from_slice(&z[i - h..=i + h]);
            window.sort_by(f64::total_cmp);
            window[h]
        })
        .collect()
}

/// The GDAL path of a source: zipped `.hgt` files are read inside the zip.
fn gdal_path(path: &Path) -> PathBuf {
    let s = path.display().to_string();
    if let Some(stem) = s.strip_suffix(".hgt.zip") {
        let inner = Path::new(stem).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        PathBuf::from(format!("/vsizip/{s}/{inner}.hgt"))
    } else {
        path.to_path_buf()
    }
}

impl Dem {
    /// Open every raster into one mosaic (georeferencing checked now, pixels read on first use).
    pub fn open(paths: &[PathBuf]) -> anyhow::Result<Dem> {
        let mut tiles = Vec::with_capacity(paths.len());
        for p in paths {
            let gp = gdal_path(p);
            if std::fs::metadata(p).is_ok_and(|m| m.len() == 0) {
                bail!(
                    "dem: {} is empty (0 bytes): expected an elevation raster (SRTM .hgt, zipped .hgt, GeoTIFF); a failed \
                     or interrupted download leaves such a file — fetch it again",
                    p.display()
                );
            }
            let ds = gdal::Dataset::open(&gp).map_err(|e| {
                // GDAL's own message is often empty ("returned a NULL pointer. Error msg: ''").
                let why = e.to_string();
                let why = match why.split_once("Error msg: '") {
                    Some((_, msg)) if !msg.trim_end_matches('\'').trim().is_empty() => {
                        format!("GDAL: {}", msg.trim_end_matches('\''))
                    }
                    Some(_) => "GDAL recognises no raster format in it".to_string(),
                    None => why,
                };
                anyhow::anyhow!(
                    "dem: {}: cannot be read as a raster ({why}): expected an elevation raster (SRTM .hgt, zipped .hgt, \
                     GeoTIFF/COG); is it truncated, or another kind of file?",
                    p.display()
                )
            })?;
            let gt = ds.geo_transform().with_context(|| format!("dem: {}: no geotransform", p.display()))?;
            if gt[2] != 0.0 || gt[4] != 0.0 || gt[5] >= 0.0 {
                bail!("dem: {}: expected a north-up raster (geotransform {gt:?})", p.display());
            }
            let band = ds.rasterband(1).with_context(|| format!("dem: {}: no band 1", p.display()))?;
            let (width, height) = band.size();
            tiles.push(Tile {
                name: p.display().to_string(),
                gdal_path: gp,
                gt,
                width,
                height,
                nodata: band.no_data_value(),
                data: std::sync::OnceLock::new(),
            });
        }
        if tiles.is_empty() {
            bail!("dem: no raster given");
        }
        Ok(Dem { tiles })
    }

    /// Bilinear elevation at a point; `None` outside the mosaic or next to a void. An error
    /// when a tile's pixels cannot be read.
    pub fn sample(&self, lat: f64, lon: f64) -> anyhow::Result<Option<f64>> {
        for t in &self.tiles {
            // Pixel centres at x0 + (i + 0.5)·dx.
            let fx = (lon - t.gt[0]) / t.gt[1] - 0.5;
            let fy = (lat - t.gt[3]) / t.gt[5] - 0.5;
            if fx < 0.0 || fy < 0.0 || fx > (t.width - 1) as f64 || fy > (t.height - 1) as f64 {
                continue;
            }
            let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(t.width - 1), (y0 + 1).min(t.height - 1));
            let (ax, ay) = (fx - x0 as f64, fy - y0 as f64);
            let data = t.pixels()?;
            let v = |x: usize, y: usize| {
                let z = data.get(y * t.width + x);
                let void =
                    t.nodata.is_some_and(|nd| z == nd) || !(ELEVATION_RANGE_M.0..=ELEVATION_RANGE_M.1).contains(&z);
                if void { None } else { Some(z) }
            };
            let corners = (v(x0, y0), v(x1, y0), v(x0, y1), v(x1, y1));
            let (Some(a), Some(b), Some(c), Some(d)) = corners else { return Ok(None) };
            return Ok(Some((a * (1.0 - ax) + b * ax) * (1.0 - ay) + (c * (1.0 - ax) + d * ax) * ay));
        }
        Ok(None)
    }

    fn covers(&self, lat: f64, lon: f64) -> bool {
        self.tiles.iter().any(|t| {
            let fx = (lon - t.gt[0]) / t.gt[1];
            let fy = (lat - t.gt[3]) / t.gt[5];
            fx >= 0.0 && fy >= 0.0 && fx <= t.width as f64 && fy <= t.height as f64
        })
    }

    /// The elevation profile along `path` (lat, lon points). `structure(s)` tells whether the
    /// track at distance `s` runs in a tunnel or on a bridge.
    pub fn profile(
        &self,
        path: &[(f64, f64)],
        rules: &ProfileRules,
        structure: impl Fn(f64) -> bool,
    ) -> anyhow::Result<Profile> {
        let ProfileRules { max_step_m, max_grade_permille, median_m, smooth_m } = *rules;
        if path.len() < 2 {
            bail!("dem: a path needs two points");
        }
        // Distance along the polyline; samples on the great circle between its points.
        let cum = cumulative_m(path);
        let length = *cum.last().unwrap();
        let n = (length / max_step_m).ceil().max(1.0) as usize;
        let step = length / n as f64;
        let point_at = |s: f64| point_along(path, &cum, s);
        let s_m: Vec<f64> = (0..=n).map(|k| k as f64 * step).collect();
        let mut z: Vec<Option<f64>> = Vec::with_capacity(n + 1);
        for &s in &s_m {
            let (lat, lon) = point_at(s);
            if !self.covers(lat, lon) {
                bail!(
                    "dem: the rasters ({}) do not cover the track at {s:.0} m ({lat:.5} N, {lon:.5} E)",
                    self.tiles.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")
                );
            }
            z.push(if structure(s) { None } else { self.sample(lat, lon)? });
        }
        let voids_filled = s_m.iter().zip(&z).filter(|(s, v)| v.is_none() && !structure(**s)).count();
        // Fill voids and structures: straight line between the valid neighbours.
        let valid: Vec<usize> = (0..z.len()).filter(|&i| z[i].is_some()).collect();
        if valid.is_empty() {
            bail!("dem: no valid elevation along the whole path");
        }
        let mut filled = vec![0.0; z.len()];
        for i in 0..z.len() {
            filled[i] = match z[i] {
                Some(v) => v,
                None => {
                    let after = valid.partition_point(|&j| j < i);
                    match (after.checked_sub(1).map(|k| valid[k]), valid.get(after).copied()) {
                        (Some(a), Some(b)) => {
                            let (za, zb) = (z[a].unwrap(), z[b].unwrap());
                            za + (zb - za) * (i - a) as f64 / (b - a) as f64
                        }
                        (Some(a), None) => z[a].unwrap(),
                        (None, Some(b)) => z[b].unwrap(),
                        (None, None) => unreachable!("valid is not empty"),
                    }
                }
            };
        }
        // Railway-like: narrow outliers out, then nothing steeper than the limit.
        let half = ((median_m / 2.0) / step).round() as usize;
        if half > 0 {
            filled = running_median(&filled, half);
        }
        if let Some(g) = max_grade_permille {
            filled = lower_envelope(&filled, g / 1000.0 * step);
        }
        // Centred moving average, shrinking at the ends: symmetric, so the reverse profile is
        // the mirror image.
        let half = ((smooth_m / 2.0) / step).round() as usize;
        let mut prefix = vec![0.0; filled.len() + 1];
        for (i, v) in filled.iter().enumerate() {
            prefix[i + 1] = prefix[i] + v;
        }
        let elevation_m = (0..filled.len())
            .map(|i| {
                let h = half.min(i).min(filled.len() - 1 - i);
                (prefix[i + h + 1] - prefix[i - h]) / (2 * h + 1) as f64
            })
            .collect();
        Ok(Profile { s_m, elevation_m, voids_filled })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::super::sample_data as sample;

    /// Bilinear value read straight from the big-endian int16 grid, independently of GDAL.
    fn raw_hgt(path: &Path, lat: f64, lon: f64) -> f64 {
        let bytes = std::fs::read(path).unwrap();
        let n = 1201usize;
        let (la, lo) = (lat.floor(), lon.floor());
        let r = (la + 1.0 - lat) * (n - 1) as f64;
        let c = (lon - lo) * (n - 1) as f64;
        let (r0, c0) = (r as usize, c as usize);
        let h =
            |i: usize, j: usize| f64::from(i16::from_be_bytes([bytes[2 * (i * n + j)], bytes[2 * (i * n + j) + 1]]));
        let (fr, fc) = (r - r0 as f64, c - c0 as f64);
        h(r0, c0) * (1.0 - fr) * (1.0 - fc)
            + h(r0, c0 + 1) * (1.0 - fr) * fc
            + h(r0 + 1, c0) * fr * (1.0 - fc)
            + h(r0 + 1, c0 + 1) * fr * fc
    }

    #[test]
    fn hgt_zipped_hgt_and_geotiff_agree_with_the_raw_grid() {
        let (Some(hgt), Some(tif), Some(zipped)) =
            (sample("dem/N48E009.hgt"), sample("dem/ulm_oberstdorf_srtm3_crop.tif"), sample("dem/N49E011.hgt.zip"))
        else {
            return;
        };
        let dem = Dem::open(&[hgt.clone()]).unwrap();
        // Ulm Hbf (DB station data).
        let (lat, lon) = (48.399437, 9.982227);
        let z = dem.sample(lat, lon).unwrap().unwrap();
        assert!((z - raw_hgt(&hgt, lat, lon)).abs() < 1e-3, "{z}");
        assert!((z - 478.0).abs() < 5.0, "Ulm Hbf is at 478 m: {z}");
        // The GeoTIFF cut from the same tiles gives the same ground near Kempten.
        let crop = Dem::open(&[tif]).unwrap();
        let both = Dem::open(&[sample("dem/N47E010.hgt").unwrap()]).unwrap();
        let (klat, klon) = (47.711745, 10.31761);
        assert!((crop.sample(klat, klon).unwrap().unwrap() - both.sample(klat, klon).unwrap().unwrap()).abs() < 2.0);
        // Zipped tiles open inside the zip: Lauf West.
        let lauf = Dem::open(&[zipped]).unwrap().sample(49.501127, 11.277998).unwrap().unwrap();
        assert!((300.0..360.0).contains(&lauf), "Lauf at {lauf} m");
    }

    #[test]
    fn the_reverse_profile_is_the_mirror_image_and_structures_are_bridged() {
        let (Some(west), Some(east)) = (sample("dem/N48E009.hgt"), sample("dem/N48E010.hgt")) else { return };
        // Ulm – Neu-Ulm crosses 10° E: one mosaic of two tiles, whose pixels are read only
        // once a sample needs them.
        let dem = Dem::open(&[west, east]).unwrap();
        assert!(dem.tiles.iter().all(|t| t.data.get().is_none()), "opening reads no pixels");
        dem.sample(48.399437, 9.982227).unwrap().unwrap();
        assert!(dem.tiles[0].data.get().is_some() && dem.tiles[1].data.get().is_none());
        let path = [(48.399437, 9.982227), (48.393039, 10.004823), (48.389993, 10.026228)];
        let rules = ProfileRules { smooth_m: 150.0, ..Default::default() };
        let fwd = dem.profile(&path, &rules, |_| false).unwrap();
        let rev_path: Vec<_> = path.iter().rev().copied().collect();
        let rev = dem.profile(&rev_path, &rules, |_| false).unwrap();
        assert_eq!(fwd.s_m.len(), rev.s_m.len());
        for (a, b) in fwd.elevation_m.iter().zip(rev.elevation_m.iter().rev()) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
        assert!(fwd.s_m.windows(2).all(|w| w[1] - w[0] <= 25.0 + 1e-9));
        // A bridge over the Danube from 800 m to 1200 m: a straight line between its ends.
        let bridged = dem
            .profile(&path, &ProfileRules { smooth_m: 0.0, median_m: 0.0, max_grade_permille: None, ..rules }, |s| {
                (800.0..1200.0).contains(&s)
            })
            .unwrap();
        let inside: Vec<usize> =
            (0..bridged.s_m.len()).filter(|&i| (800.0..1200.0).contains(&bridged.s_m[i])).collect();
        let (a, b) = (inside[0] - 1, inside[inside.len() - 1] + 1);
        for &i in &inside {
            let expect = bridged.elevation_m[a]
                + (bridged.elevation_m[b] - bridged.elevation_m[a]) * (i - a) as f64 / (b - a) as f64;
            assert!((bridged.elevation_m[i] - expect).abs() < 1e-9);
        }
    }

    #[test]
    fn voids_are_filled_and_a_track_outside_the_rasters_is_refused() {
        let Some(alps) = sample("dem/N47E010.hgt") else { return };
        // Find a void in the Alpine tile (SRTM v2.1 has tens of thousands there).
        let bytes = std::fs::read(&alps).unwrap();
        let n = 1201usize;
        let k = (0..n * n).find(|&k| i16::from_be_bytes([bytes[2 * k], bytes[2 * k + 1]]) == -32768).expect("a void");
        let (r, c) = (k / n, k % n);
        let (lat, lon) = (48.0 - r as f64 / 1200.0, 10.0 + c as f64 / 1200.0);
        let dem = Dem::open(&[alps]).unwrap();
        assert!(dem.sample(lat, lon).unwrap().is_none());
        let path = [(lat, lon - 0.01), (lat, lon + 0.01)];
        let p = dem.profile(&path, &ProfileRules::default(), |_| false).unwrap();
        assert!(p.voids_filled > 0);
        assert!(p.elevation_m.iter().all(|z| z.is_finite() && *z > 0.0 && *z < 4000.0));
        let e =
            dem.profile(&[(50.5, 10.1), (50.6, 10.2)], &ProfileRules::default(), |_| false).unwrap_err().to_string();
        assert!(e.contains("do not cover the track") && e.contains("N47E010.hgt"), "{e}");
    }

    #[test]
    fn heights_no_surface_has_are_voids_not_mountains() {
        let Some(alps) = sample("dem/N47E010.hgt") else { return };
        let mut bytes = std::fs::read(&alps).unwrap();
        // Mark a 5 × 5 pixel block around (47.5 N, 10.5 E) with 32,767, the int16 maximum
        // some rasters use for "no data" without saying so.
        let n = 1201usize;
        for r in 598..603 {
            for c in 598..603 {
                bytes[2 * (r * n + c)..2 * (r * n + c) + 2].copy_from_slice(&32767i16.to_be_bytes());
            }
        }
        let dir = std::env::temp_dir().join(format!("torpa-dem-void-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tile = dir.join("N47E010.hgt");
        std::fs::write(&tile, &bytes).unwrap();
        let dem = Dem::open(&[tile]).unwrap();
        assert_eq!(dem.sample(47.5, 10.5).unwrap(), None);
        let p = dem.profile(&[(47.5, 10.49), (47.5, 10.51)], &ProfileRules::default(), |_| false).unwrap();
        assert!(p.voids_filled > 0);
        let (lo, hi) = p.elevation_m.iter().fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
        assert!(lo > 300.0 && hi < 4000.0, "{lo}..{hi} m");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn railway_like_filtering_cuts_what_no_railway_climbs_and_keeps_real_gradients() {
        // 25 m steps: a 10 ‰ ramp over 5 km with a +15 m, 300 m wide rise (a valley-wall
        // stretch) and a −20 m, 50 m wide dip (an untagged bridge).
        let step = 25.0;
        let z: Vec<f64> = (0..=200)
            .map(|i| {
                let s = f64::from(i) * step;
                let wall = if (2000.0..2300.0).contains(&s) { 15.0 } else { 0.0 };
                let dip = if (3500.0..3550.0).contains(&s) { -20.0 } else { 0.0 };
                200.0 + 0.010 * s + wall + dip
            })
            .collect();
        let rise = 0.040 * step;
        let f = lower_envelope(&running_median(&z, 4), rise);
        let ramp = |i: usize| 200.0 + 0.010 * i as f64 * step;
        // Nothing steeper than 40 ‰ remains.
        assert!(f.windows(2).all(|w| (w[1] - w[0]).abs() <= rise + 1e-9));
        // The 15 m wall is cut to a tent of ±40 ‰ on the 10 ‰ ramp: 30 ‰ over the ramp uphill,
        // 50 ‰ downhill; the two meet at 0.03·d₁ = 0.05·d₂ with d₁ + d₂ = 325 m → 6.1 m.
        let wall = (70..100).map(|i| f[i] - ramp(i)).fold(0.0, f64::max);
        assert!(wall <= 0.03 * 325.0 * 5.0 / 8.0 + 1e-9 && wall > 5.0, "{wall}");
        // The dip is gone: within the median's 2-sample shift of the ramp.
        let dip = (130..150).map(|i| (f[i] - ramp(i)).abs()).fold(0.0, f64::max);
        assert!(dip <= 2.0 * 0.010 * step + 1e-9, "{dip}");
        // Away from the defects the 10 ‰ ramp is untouched.
        for i in (0..70).chain(160..=200) {
            assert!((f[i] - ramp(i)).abs() < 1e-9, "{i}: {} vs {}", f[i], ramp(i));
        }
        // Mirror: the reversed input gives the exactly reversed output.
        let zr: Vec<f64> = z.iter().rev().copied().collect();
        let fr = lower_envelope(&running_median(&zr, 4), rise);
        assert!(f.iter().zip(fr.iter().rev()).all(|(a, b)| a == b));
    }

    /// A Cloud Optimized GeoTIFF (tiled, with overviews: what Copernicus GLO-30 serves) reads
    /// through the same mosaic and gives the values of the tile it was made from.
    #[test]
    fn a_cloud_optimized_geotiff_reads_like_its_source() {
        let Some(zipped) = sample("dem/N49E011.hgt.zip") else { return };
        let src = gdal::Dataset::open(gdal_path(&zipped)).unwrap();
        let dir = std::env::temp_dir().join(format!("torpa-cog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cog = dir.join("N49E011.tif");
        let driver = gdal::DriverManager::get_driver_by_name("COG").expect("GDAL ≥ 3.1 has the COG driver");
        let opts: gdal::cpl::CslStringList = ["COMPRESS=DEFLATE", "BLOCKSIZE=256"].into_iter().collect();
        src.create_copy(&driver, &cog, &opts).unwrap();
        let layout = gdal::Metadata::metadata_item(&gdal::Dataset::open(&cog).unwrap(), "LAYOUT", "IMAGE_STRUCTURE");
        assert_eq!(layout.as_deref(), Some("COG"));
        let (a, b) = (Dem::open(&[zipped]).unwrap(), Dem::open(&[cog]).unwrap());
        // Lauf West, Lauf (links Pegnitz), and a point on a slope.
        for (lat, lon) in [(49.501127, 11.277998), (49.507130, 11.285283), (49.5333, 11.4111)] {
            let (za, zb) = (a.sample(lat, lon).unwrap().unwrap(), b.sample(lat, lon).unwrap().unwrap());
            assert!((za - zb).abs() < 1e-6, "{za} vs {zb}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
