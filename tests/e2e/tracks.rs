//! `torpa tracks` on the sample regions (read from `../shared/data` or `TORPA_SAMPLE_DATA` at
//! run time, never committed): XML valid against the schema and drivable by `torpa simulate`,
//! GTFS merged where a feed covers a line, every output read back; and the errors a user gets
//! from broken sources.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{json, out_dir, root, torpa};

pub(crate) fn sample_data() -> Option<PathBuf> {
    let p = std::env::var_os("TORPA_SAMPLE_DATA").map(PathBuf::from).unwrap_or_else(|| root().join("../shared/data"));
    if p.join("osm").is_dir() {
        Some(p.canonicalize().unwrap())
    } else {
        println!("skipped: sample data {} is absent (set TORPA_SAMPLE_DATA)", p.display());
        None
    }
}

pub(crate) fn tracks(region: &Path, mirror: &Path, out: &Path) -> std::process::Output {
    torpa(&[
        "tracks",
        "--region",
        region.to_str().unwrap(),
        "--mirror",
        mirror.to_str().unwrap(),
        "--cache",
        out.with_extension("cache").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

pub(crate) fn xml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "xml")).collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn read_parquet(path: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(path).unwrap()).finish().unwrap()
}

fn haversine_m(a: (f64, f64), b: (f64, f64)) -> f64 {
    let (la1, lo1, la2, lo2) = (a.0.to_radians(), a.1.to_radians(), b.0.to_radians(), b.1.to_radians());
    let h = ((la2 - la1) / 2.0).sin().powi(2) + la1.cos() * la2.cos() * ((lo2 - lo1) / 2.0).sin().powi(2);
    2.0 * 6_371_008.8 * h.sqrt().asin()
}

/// What every region's output must satisfy: schema-valid XML, each track drivable, the index,
/// stations table and GeoJSON consistent with the report.
fn check_outputs(out: &Path) -> serde_json::Value {
    let xmls = xml_files(out);
    assert!(!xmls.is_empty(), "{}: no tracks", out.display());
    for x in &xmls {
        let v = std::process::Command::new("xmllint")
            .args(["--noout", "--schema", "data/schema/track.xsd", x.to_str().unwrap()])
            .current_dir(root())
            .output()
            .expect("xmllint (make deps installs it)");
        assert!(v.status.success(), "{}: {}", x.display(), String::from_utf8_lossy(&v.stderr));
        let sim = out.join("sim");
        let o = torpa(&["simulate", "--track", x.to_str().unwrap(), "--out", sim.to_str().unwrap()]);
        assert!(o.status.success(), "{}: {}", x.display(), String::from_utf8_lossy(&o.stderr));
        let s = json(&sim.join("summary.json"));
        assert!(s["distance_m"].as_f64().unwrap() > 0.0);
    }
    let report = json(&out.join("report.json"));
    let tracks = report["tracks"].as_array().unwrap();
    assert_eq!(tracks.len(), xmls.len());
    // index.parquet: one row per track, lengths as in the report.
    let index = read_parquet(&out.join("index.parquet"));
    assert_eq!(index.height(), tracks.len());
    let lengths: f64 = index.column("length_m").unwrap().f64().unwrap().into_no_null_iter().sum();
    let reported: f64 = tracks.iter().map(|t| t["length_m"].as_f64().unwrap()).sum();
    assert!((lengths - reported).abs() < 1e-6 * reported);
    for c in ["line", "route_ids", "stations", "electrified_share", "source_checksums"] {
        assert!(index.column(c).is_ok(), "index.parquet has no {c}");
    }
    // stations.parquet: every station of every track, with its match scores.
    let stations = read_parquet(&out.join("stations.parquet"));
    let col = stations.column("station_id").unwrap().str().unwrap();
    let ids: std::collections::BTreeSet<String> =
        (0..stations.height()).filter_map(|i| col.get(i).map(str::to_string)).collect();
    for x in &xmls {
        let track = ddm::read_track(x).unwrap();
        for s in &track.stations {
            assert!(ids.contains(&s.id), "{}: station {} not in stations.parquet", x.display(), s.id);
        }
    }
    // paths.geojson: one line per stop pair, as long as the routed pair.
    let geo = json(&out.join("paths.geojson"));
    let features = geo["features"].as_array().unwrap();
    let pairs: usize = tracks.iter().map(|t| t["pairs"].as_array().unwrap().len()).sum();
    assert_eq!(features.len(), pairs);
    for f in features {
        let c = coordinates(f);
        let len: f64 = c.windows(2).map(|w| haversine_m(w[0], w[1])).sum();
        let expect = f["properties"]["length_m"].as_f64().unwrap();
        assert!((len - expect).abs() < 0.001 * expect + 0.2, "{len} vs {expect}");
    }
    the_subsections_turn_as_the_paths_do(out, &xmls, features);
    report
}

/// A GeoJSON line's points as (lat, lon).
fn coordinates(feature: &serde_json::Value) -> Vec<(f64, f64)> {
    feature["geometry"]["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[1].as_f64().unwrap(), p[0].as_f64().unwrap()))
        .collect()
}

/// The turning of a polyline of (lat, lon), rad: the heading changes between chords of
/// `chord` metres along it (resampled in a local plane, so that the jitter of mapped nodes a
/// metre apart does not count as turning).
fn turning_rad(points: &[(f64, f64)], chord: f64) -> f64 {
    let (lat0, lon0) = points[0];
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|&(la, lo)| {
            let r = 6_371_008.8;
            ((lo - lon0).to_radians() * r * lat0.to_radians().cos(), (la - lat0).to_radians() * r)
        })
        .collect();
    let mut along = vec![0.0];
    for w in xy.windows(2) {
        along.push(along.last().unwrap() + ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt());
    }
    let total = *along.last().unwrap();
    let mut samples = Vec::new();
    let (mut t, mut i) = (0.0, 0);
    while t < total {
        while along[i + 1] < t {
            i += 1;
        }
        let f = if along[i + 1] > along[i] { (t - along[i]) / (along[i + 1] - along[i]) } else { 0.0 };
        samples.push((xy[i].0 + f * (xy[i + 1].0 - xy[i].0), xy[i].1 + f * (xy[i + 1].1 - xy[i].1)));
        t += chord;
    }
    samples.push(*xy.last().unwrap());
    let headings: Vec<f64> = samples
        .windows(2)
        .filter(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) > 1e-6)
        .map(|w| (w[1].1 - w[0].1).atan2(w[1].0 - w[0].0))
        .collect();
    let pi = std::f64::consts::PI;
    headings.windows(2).map(|h| ((h[1] - h[0] + pi).rem_euclid(2.0 * pi) - pi).abs()).sum()
}

/// The curve work a track states matches its path's (issue 20, item 2): the turning its
/// subsections imply, Σ length / radius, lies within 10 % of the turning of its routed path
/// in paths.geojson, line by line. (The tightest radius standing for a whole subsection made
/// a line turn 280–382° where its path turns 47–108°.)
fn the_subsections_turn_as_the_paths_do(out: &Path, xmls: &[PathBuf], features: &[serde_json::Value]) {
    for x in xmls {
        let track = ddm::read_track(x).unwrap();
        let implied: f64 = track
            .sections
            .iter()
            .flat_map(|s| &s.subsections)
            .filter_map(|s| s.curve_radius_m.map(|r| s.length_m / r))
            .sum();
        let geometric: f64 = features
            .iter()
            .filter(|f| f["properties"]["track"] == track.id.as_str())
            .map(|f| turning_rad(&coordinates(f), 25.0))
            .sum();
        assert!(
            (implied - geometric).abs() <= 0.10 * geometric,
            "{}: {}: the subsections turn {:.1}°, the path {:.1}°",
            out.display(),
            track.id,
            implied.to_degrees(),
            geometric.to_degrees()
        );
    }
}

#[test]
fn lauf_merges_the_s2_timetable_and_the_osm_lines() {
    let Some(data) = sample_data() else { return };
    let out = out_dir("tracks-lauf");
    let o = tracks(&root().join("config/regions/lauf.toml"), &data, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = check_outputs(&out);
    let built = report["tracks"].as_array().unwrap();
    // The S2 from the GTFS feed, clipped to the two stations the extract covers.
    let s2 = built.iter().find(|t| t["line"] == "S2").expect("the S2 track");
    assert_eq!(s2["source"]["kind"], "gtfs");
    assert_eq!(s2["timetable"], "gtfs");
    let stations: Vec<&str> = s2["stations"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(stations, ["Lauf West", "Lauf (links Pegnitz)"]);
    let clipped: Vec<&str> = s2["clipped_stops"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert!(clipped.contains(&"Nürnberg Hbf") && clipped.contains(&"Schwabach"), "{clipped:?}");
    let track = ddm::read_track(&out.join(s2["file"].as_str().unwrap())).unwrap();
    // DB station list: EVA and DS100 (db-stations 5.0.2).
    let ids: Vec<(Option<&str>, Option<&str>)> =
        track.stations.iter().map(|s| (s.eva.as_deref(), s.ds100.as_deref())).collect();
    assert_eq!(ids, [(Some("8003587"), Some("NLLW")), (Some("8003580"), Some("NLL"))]);
    // 11:24 from Lauf West, 11:26 at Lauf (links Pegnitz).
    assert_eq!(track.sections.len(), 1);
    assert_eq!(track.sections[0].track_time_s, Some(120.0));
    // 15 kV 16.7 Hz from OSM; the route is about 1 km (the stations are 870 m apart).
    let len = track.length_m();
    assert!((950.0..1150.0).contains(&len), "{len}");
    assert!(track.sections[0].subsections.iter().all(|s| s.voltage_v == Some(15000.0)));
    // Each station's matches, with scores: GTFS stop ↔ OSM node ↔ DB list.
    let st = read_parquet(&out.join("stations.parquet"));
    let row = (0..st.height())
        .find(|&i| st.column("station_id").unwrap().str().unwrap().get(i) == Some("NLLW"))
        .expect("Lauf West in stations.parquet");
    let text = |c: &str| st.column(c).unwrap().str().unwrap().get(row).map(str::to_string);
    let num = |c: &str| st.column(c).unwrap().f64().unwrap().get(row).unwrap();
    assert_eq!(text("gtfs_id").as_deref(), Some("de:09574:7040"));
    assert_eq!(text("eva").as_deref(), Some("8003587"));
    assert!(st.column("osm_id").unwrap().i64().unwrap().get(row).is_some());
    assert!(num("osm_score") > 0.9 && num("db_score") > 0.9, "{} {}", num("osm_score"), num("db_score"));
    assert!(num("db_distance_m") < 100.0);
    // The reference train keeps the timetable on this path.
    assert!(s2["timetable_ratio_max"].as_f64().unwrap() < 1.0);
    // The OSM relations give the lines the feed does not have, with min-time track times.
    assert!(built.iter().any(|t| t["source"]["kind"] == "osm" && t["timetable"] == "min-time + 7 %"));
    // The same stops from an OSM relation are not written twice.
    let skipped = report["skipped"].as_array().unwrap();
    assert!(skipped.iter().any(|s| s.as_str().unwrap().contains("same stations as")));

    // The line's service (issue 21, part 1), against counts made by hand from the feed's
    // files: the S2's one trip a day (trips.txt: one trip of route 162465_109, direction 0),
    // leaving Lauf West at 11:24:00 (stop_times.txt); service 9782 runs Mo–Fr from 2025-06-14
    // to 2025-12-13 less 32 removed days (calendar_dates.txt, exception_type 2): 98 days,
    // the first 2025-06-16, the last 2025-12-12, 180 days apart: 98 × 365 / 180 trips a year.
    let services = read_parquet(&out.join("services.parquet"));
    assert_eq!(services.height(), built.len());
    let ids = services.column("track").unwrap().str().unwrap().clone();
    let row = (0..services.height()).find(|&i| ids.get(i) == s2["track"].as_str()).expect("the S2's row");
    let num = |c: &str| services.column(c).unwrap().cast(&DataType::Float64).unwrap().f64().unwrap().get(row);
    let text = |c: &str| {
        services.column(c).unwrap().cast(&DataType::String).unwrap().str().unwrap().get(row).map(str::to_string)
    };
    assert_eq!(text("source").as_deref(), Some("gtfs"));
    assert_eq!(text("service_day").as_deref(), Some("2025-06-16"));
    assert_eq!((num("trips_per_day"), num("trips_per_day_reverse")), (Some(1.0), Some(0.0)));
    assert_eq!((num("first_departure_s"), num("last_departure_s")), (Some(41_040.0), Some(41_040.0)));
    assert!((num("trips_per_year").unwrap() - 98.0 * 365.0 / 180.0).abs() < 1e-9);
    let length_km = s2["length_m"].as_f64().unwrap() / 1e3;
    assert!((num("annual_train_km").unwrap() - 98.0 * 365.0 / 180.0 * length_km).abs() < 1e-6);
    assert_eq!(num("vehicles_needed"), Some(1.0));
    // No trip back in this cut feed: no layover is known, the default stands and says so.
    assert_eq!((num("layover_origin_s"), text("layover_source").as_deref()), (None, Some("default")));
    // The OSM lines have no interval tag: the design settings' defaults, said so.
    for i in (0..services.height()).filter(|&i| i != row) {
        let src = services.column("source").unwrap().cast(&DataType::String).unwrap();
        assert_eq!(src.str().unwrap().get(i), Some("default"));
    }

    // Same inputs → byte-identical outputs, wherever the output and cache are.
    let again = out_dir("tracks-lauf-again");
    let o = tracks(&root().join("config/regions/lauf.toml"), &data, &again);
    assert!(o.status.success());
    for f in ["report.json", "index.parquet", "services.parquet", "stations.parquet", "paths.geojson", "report.md"] {
        assert!(std::fs::read(out.join(f)).unwrap() == std::fs::read(again.join(f)).unwrap(), "{f} differs");
    }
    for x in xml_files(&out) {
        assert_eq!(std::fs::read(&x).unwrap(), std::fs::read(again.join(x.file_name().unwrap())).unwrap());
    }
    for d in [out.clone(), again.clone(), out.with_extension("cache"), again.with_extension("cache")] {
        let _ = std::fs::remove_dir_all(d); // the cache stays empty with a mirror
    }
}

#[test]
fn heidelberg_gives_the_neckar_valley_s_bahn() {
    let Some(data) = sample_data() else { return };
    let out = out_dir("tracks-heidelberg");
    let o = tracks(&root().join("config/regions/heidelberg.toml"), &data, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = check_outputs(&out);
    let built = report["tracks"].as_array().unwrap();
    // S-Bahn lines from Heidelberg Hbf along the Neckar, stop order from the OSM relations.
    let neckar: Vec<&serde_json::Value> = built
        .iter()
        .filter(|t| t["line"].as_str().unwrap().starts_with('S'))
        .filter(|t| {
            let s: Vec<&str> = t["stations"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
            s.contains(&"Heidelberg Hbf") && s.iter().any(|n| n.starts_with("Neckargemünd"))
        })
        .collect();
    assert!(neckar.len() >= 2, "{} Neckar valley S-Bahn tracks", neckar.len());
    for t in &neckar {
        assert_eq!(t["source"]["kind"], "osm");
        // Under the 15 kV 16.7 Hz wire, with speed limits from OSM on most of the length.
        assert!(t["electrified_share"].as_f64().unwrap() > 0.99, "{}", t["track"]);
        assert!(t["speed_from_osm_share"].as_f64().unwrap() > 0.5, "{}", t["track"]);
        let track = ddm::read_track(&out.join(t["file"].as_str().unwrap())).unwrap();
        for s in track.sections.iter().flat_map(|s| &s.subsections) {
            assert_eq!((s.voltage_v, s.frequency_hz), (Some(15000.0), Some(16.7)));
        }
        // Stations carry the DB list's EVA numbers.
        assert!(track.stations.iter().filter(|s| s.eva.is_some()).count() >= track.stations.len() - 1);
    }
    for t in built {
        // Railway-like gradients: nothing beyond the 40 ‰ limit, and the stops on the right
        // tracks (no detour beyond the Neckar's bends).
        let (lo, hi) = (t["grade_min_permille"].as_f64().unwrap(), t["grade_max_permille"].as_f64().unwrap());
        assert!(lo >= -40.0 - 1e-9 && hi <= 40.0 + 1e-9, "{}: {lo} … {hi}", t["track"]);
        assert!(t["detour_ratio_max"].as_f64().unwrap() < 1.6, "{}", t["track"]);
        assert!(t["unroutable_pairs"].as_array().unwrap().is_empty(), "{}", t["track"]);
    }
    // The IC feed touches Heidelberg Hbf only: no GTFS track, no error.
    assert!(report["failed"].as_array().unwrap().is_empty(), "{:?}", report["failed"]);
    std::fs::remove_dir_all(&out).unwrap();
    let _ = std::fs::remove_dir_all(out.with_extension("cache"));
}

/// A mirror holding the lauf sources, with one replaced.
fn lauf_mirror(dir: &Path, data: &Path, replace: &str, with: &dyn Fn(&Path)) -> PathBuf {
    let m = dir.join("mirror");
    for f in [
        "osm/lauf-200115.osm.pbf",
        "dem/N49E011.hgt.zip",
        "gtfs/s2_nuernberg_lauf.zip",
        "stations/db-stations-full.ndjson",
    ] {
        let p = m.join(f);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        if f == replace {
            with(&p);
        } else {
            std::os::unix::fs::symlink(data.join(f), &p).unwrap();
        }
    }
    m
}

fn fails_with(o: &std::process::Output, out: &Path, expect: &[&str]) {
    assert!(!o.status.success(), "expected a failure");
    let err = String::from_utf8_lossy(&o.stderr);
    for e in expect {
        assert!(err.contains(e), "stderr lacks {e:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    // Nothing half-written, and no empty folder left behind (issue 13, item 7).
    assert!(xml_files(out).is_empty() && !out.join("report.json").exists());
    assert!(!out.exists(), "{} left behind", out.display());
}

/// Every library train that carries its own energy drives every heidelberg line at the
/// default step. Where an event ends a step early, the power systems feed it what they can in
/// that shorter time (a fuel cell ramps less in it): fed what a whole step allows, the
/// Mireo Plus H fell short on six of the ten lines.
#[test]
fn every_self_sufficient_train_drives_every_heidelberg_line() {
    let Some(data) = sample_data() else { return };
    let out = out_dir("tracks-heidelberg-drive");
    let o = tracks(&root().join("config/regions/heidelberg.toml"), &data, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files = xml_files(&out);
    assert!(files.len() >= 8, "{} tracks", files.len());
    let opts = ddm::SimOptions { record: false, ..Default::default() };
    for name in ["mireo-plus-h", "vt612-hybrid", "vt642-supercap", "flirt-akku", "vt612", "br218-n-wagen"] {
        let v = ddm::Vehicle::load(&root().join("config/vehicles").join(format!("{name}.toml"))).unwrap();
        for f in &files {
            let t = ddm::read_track(f).unwrap();
            if let Err(e) = ddm::simulate(&t, &v, ddm::Strategy::MinimumTime, &opts) {
                panic!("{name} on {}: {e}", f.display());
            }
        }
    }
}

#[test]
fn broken_sources_fail_naming_the_source_and_the_stage() {
    let Some(data) = sample_data() else { return };
    let dir = out_dir("tracks-broken");
    let lauf = root().join("config/regions/lauf.toml");

    // A truncated PBF.
    let d = dir.join("pbf");
    let pbf = data.join("osm/lauf-200115.osm.pbf");
    let m = lauf_mirror(&d, &data, "osm/lauf-200115.osm.pbf", &|p| {
        let bytes = std::fs::read(&pbf).unwrap();
        std::fs::write(p, &bytes[..bytes.len() * 3 / 5]).unwrap();
    });
    fails_with(&tracks(&lauf, &m, &d.join("out")), &d.join("out"), &["stage osm", "lauf-200115.osm.pbf"]);

    // A GTFS feed without stop_times.txt.
    let d = dir.join("gtfs");
    let m = lauf_mirror(&d, &data, "gtfs/s2_nuernberg_lauf.zip", &|p| {
        let mut z = ::zip::ZipWriter::new(std::fs::File::create(p).unwrap());
        let opts = ::zip::write::SimpleFileOptions::default().compression_method(::zip::CompressionMethod::Deflated);
        for (name, text) in [
            ("routes.txt", "route_id,route_type\nr,2\n"),
            ("trips.txt", "route_id,trip_id\nr,t\n"),
            ("stops.txt", "stop_id,stop_name\ns,S\n"),
        ] {
            z.start_file(name, opts).unwrap();
            std::io::Write::write_all(&mut z, text.as_bytes()).unwrap();
        }
        z.finish().unwrap();
    });
    fails_with(
        &tracks(&lauf, &m, &d.join("out")),
        &d.join("out"),
        &["stage gtfs", "s2_nuernberg_lauf.zip", "stop_times.txt"],
    );

    // A DEM that does not cover the tracks: every line fails at stage dem, and says where.
    let d = dir.join("dem");
    std::fs::create_dir_all(&d).unwrap();
    let region = d.join("lauf-wrong-dem.toml");
    let text = std::fs::read_to_string(&lauf).unwrap().replace("dem/N49E011.hgt.zip", "dem/N47E009.hgt");
    std::fs::write(&region, text).unwrap();
    fails_with(&tracks(&region, &data, &d.join("out")), &d.join("out"), &["stage dem", "do not cover", "N47E009.hgt"]);

    // A region without rail.
    let d = dir.join("norail");
    let m = d.join("mirror/osm");
    std::fs::create_dir_all(&m).unwrap();
    std::fs::copy(root().join("tests/fixtures/synthetic/no-rail.osm.pbf"), m.join("no-rail.osm.pbf")).unwrap();
    let region = d.join("norail.toml");
    std::fs::write(
        &region,
        "name = \"norail\"\nbbox = [7.99, 48.99, 8.01, 49.01]\n[osm]\nsource = { name = \"osm/no-rail.osm.pbf\" }\n\
         [dem]\nsources = []\n[gtfs]\nsources = []\n",
    )
    .unwrap();
    fails_with(
        &tracks(&region, &d.join("mirror"), &d.join("out")),
        &d.join("out"),
        &["stage osm", "no railway=rail/light_rail ways", "no-rail.osm.pbf"],
    );

    // An OSM XML extract (read since issue 13) with rail but no line on it: the message says
    // why nothing was built instead of ending on an empty reason.
    let d = dir.join("noroutes");
    let m = d.join("mirror/osm");
    std::fs::create_dir_all(&m).unwrap();
    std::fs::copy(root().join("tests/fixtures/synthetic/rail-no-routes.osm"), m.join("rail-no-routes.osm")).unwrap();
    std::fs::create_dir_all(d.join("mirror/dem")).unwrap();
    std::os::unix::fs::symlink(data.join("dem/N49E008.hgt"), d.join("mirror/dem/N49E008.hgt")).unwrap();
    let region = d.join("noroutes.toml");
    std::fs::write(
        &region,
        "name = \"noroutes\"\nbbox = [7.99, 48.99, 8.01, 49.03]\n[osm]\nsource = { name = \"osm/rail-no-routes.osm\" }\n\
         [dem]\nsources = [{ name = \"dem/N49E008.hgt\" }]\n[gtfs]\nsources = []\n",
    )
    .unwrap();
    fails_with(
        &tracks(&region, &d.join("mirror"), &d.join("out")),
        &d.join("out"),
        &["no track could be built (0 line plans", "no line to build", "route=train", "bbox"],
    );

    // The region's area 250 km away from the extract: OSM relations are clipped to the area
    // as GTFS patterns are, so nothing is built, and the message says why (issue 13, item 2).
    let d = dir.join("faraway");
    std::fs::create_dir_all(&d).unwrap();
    let region = d.join("lauf-faraway.toml");
    let text = std::fs::read_to_string(&lauf)
        .unwrap()
        .replace("bbox = [11.247, 49.499, 11.308, 49.530]", "bbox = [7.847, 49.499, 7.908, 49.530]");
    assert!(text.contains("7.847"));
    std::fs::write(&region, text).unwrap();
    fails_with(
        &tracks(&region, &data, &d.join("out")),
        &d.join("out"),
        &["no track could be built", "misses the OSM extract"],
    );

    // A mirror without the source.
    let d = dir.join("empty");
    std::fs::create_dir_all(d.join("mirror")).unwrap();
    fails_with(
        &tracks(&lauf, &d.join("mirror"), &d.join("out")),
        &d.join("out"),
        &["stage fetch (osm)", "osm/lauf-200115.osm.pbf", "not in the mirror"],
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// A sample region's config with another `[dem]` table, written to `to`.
fn region_with_dem(region: &str, dem: &str, to: &Path) {
    let text = std::fs::read_to_string(root().join(format!("config/regions/{region}.toml"))).unwrap();
    let (start, end) = (text.find("[dem]").unwrap(), text.find("[gtfs]").unwrap());
    std::fs::write(to, format!("{}[dem]\n{dem}\n\n{}", &text[..start], &text[end..])).unwrap();
}

/// A GeoTIFF of the west part of an SRTM tile, written with GDAL.
fn crop_west(tile: &Path, east_lon: f64, to: &Path) {
    let src = gdal::Dataset::open(tile).unwrap();
    let gt = src.geo_transform().unwrap();
    let band = src.rasterband(1).unwrap();
    let (w, h) = band.size();
    let cols = (((east_lon - gt[0]) / gt[1]) as usize).min(w);
    let buf = band.read_as::<i16>((0, 0), (cols, h), (cols, h), None).unwrap();
    let driver = gdal::DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut dst = driver.create_with_band_type::<i16, _>(to, cols, h, 1).unwrap();
    dst.set_geo_transform(&gt).unwrap();
    dst.set_spatial_ref(&gdal::spatial_ref::SpatialRef::from_epsg(4326).unwrap()).unwrap();
    let mut b = dst.rasterband(1).unwrap();
    b.set_no_data_value(Some(-32768.0)).unwrap();
    let mut buf = buf;
    b.write((0, 0), (cols, h), &mut buf).unwrap();
}

/// Elevation only west of 8.70° E (issue 13, item 3): a DEM gap clips a line to its longest
/// run of covered stop pairs, as an OSM gap does, instead of failing the whole line; a line
/// with no covered pair fails alone, and the others are built.
#[test]
fn a_dem_gap_clips_the_line_to_its_covered_stop_pairs() {
    let Some(data) = sample_data() else { return };
    let dir = out_dir("tracks-partial");
    let mirror = dir.join("mirror");
    std::fs::create_dir_all(mirror.join("dem")).unwrap();
    crop_west(&data.join("dem/N49E008.hgt"), 8.70, &mirror.join("dem/west.tif"));
    for f in ["osm/heidelberg.test.pbf", "gtfs/ic_ice_gtfs_germany.zip", "stations/db-stations-full.ndjson"] {
        std::fs::create_dir_all(mirror.join(f).parent().unwrap()).unwrap();
        std::os::unix::fs::symlink(data.join(f), mirror.join(f)).unwrap();
    }
    let region = dir.join("heidelberg-west.toml");
    region_with_dem("heidelberg", "sources = [{ name = \"dem/west.tif\" }]", &region);
    let out = dir.join("out");
    let o = tracks(&region, &mirror, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0 | 3)), "{err}");
    let report = json(&out.join("report.json"));
    let built = report["tracks"].as_array().unwrap();
    // What the whole DEM builds, for comparison.
    let full_out = dir.join("full");
    let full = tracks(&root().join("config/regions/heidelberg.toml"), &data, &full_out);
    assert!(full.status.success(), "{}", String::from_utf8_lossy(&full.stderr));
    let full_report = json(&full_out.join("report.json"));
    let full_len = |id: &str| {
        full_report["tracks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["track"] == id)
            .map(|t| t["length_m"].as_f64().unwrap())
    };
    let mut shortened = 0;
    for t in built {
        let id = t["track"].as_str().unwrap();
        let track = ddm::read_track(&out.join(t["file"].as_str().unwrap())).unwrap();
        // Every station the clipped track keeps lies on the covered raster (a station's point
        // may sit a platform's length beyond the last covered sample).
        for st in &track.stations {
            assert!(st.lon_deg.unwrap() < 8.70 + 0.005, "{id}: {} at {:?}° E", st.name, st.lon_deg);
        }
        let (len, was) = (t["length_m"].as_f64().unwrap(), full_len(id).expect("built with the whole DEM too"));
        if len < was - 1.0 {
            shortened += 1;
            assert!(!t["clipped_stops"].as_array().unwrap().is_empty(), "{id}: shortened but no clipped stop named");
        }
    }
    assert!(shortened >= 1, "some line crossing 8.70° E is clipped, not lost: {err}");
    // A line without a covered pair fails alone, saying so.
    for f in report["failed"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        assert!(f.contains("stage dem") && f.contains("west.tif"), "{f}");
    }
    assert_eq!(xml_files(&out).len(), built.len());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_missing_tile_of_a_tile_pattern_is_skipped_with_a_warning() {
    let Some(data) = sample_data() else { return };
    let dir = out_dir("tracks-tiles");
    std::fs::create_dir_all(&dir).unwrap();
    // Tiles N49E010 (absent from the mirror: as over the sea, where Copernicus has none) and
    // N49E011 (Lauf).
    let tiles = "tiles = { lat = [49, 49], lon = [10, 11], url = \"https://example.invalid/{NS}{lat:02}{EW}{lon:03}.hgt.zip\" }";
    let region = dir.join("lauf-tiles.toml");
    region_with_dem("lauf", tiles, &region);
    let out = dir.join("out");
    let o = tracks(&region, &data, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = json(&out.join("report.json"));
    let warnings: Vec<&str> = report["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    assert!(warnings.iter().any(|w| w.contains("dem/N49E010.hgt.zip") && w.contains("skipped")), "{warnings:?}");
    assert!(report["sources"].as_object().unwrap().contains_key("dem/N49E011.hgt.zip"));
    assert!(!report["tracks"].as_array().unwrap().is_empty());

    // No tile of the pattern in the offline mirror: the message says so and what to do
    // (issue 13, item 6: it said "no raster given").
    let region = dir.join("lauf-no-tiles.toml");
    region_with_dem("lauf", &tiles.replace("lat = [49, 49], lon = [10, 11]", "lat = [47, 47], lon = [5, 5]"), &region);
    let o = tracks(&region, &data, &dir.join("out-none"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("none of the region's elevation rasters is there"), "{err}");
    assert!(err.contains("dem/N47E005.hgt.zip") && err.contains("mirror"), "{err}");

    // A broken or empty raster: named, with what was expected (it said GDAL's "returned a
    // NULL pointer. Error msg: ''").
    for (name, bytes, fragment) in [
        ("empty.hgt", &b""[..], "is empty (0 bytes)"),
        ("broken.tif", &b"II*\0 not really a TIFF"[..], "cannot be read as a raster"),
    ] {
        let d = dir.join(name);
        std::fs::create_dir_all(d.join("mirror/dem")).unwrap();
        std::fs::write(d.join("mirror/dem").join(name), bytes).unwrap();
        for f in ["osm/lauf-200115.osm.pbf", "gtfs/s2_nuernberg_lauf.zip", "stations/db-stations-full.ndjson"] {
            std::fs::create_dir_all(d.join("mirror").join(f).parent().unwrap()).unwrap();
            let _ = std::os::unix::fs::symlink(data.join(f), d.join("mirror").join(f));
        }
        let region = d.join("lauf-broken-dem.toml");
        region_with_dem("lauf", &format!("sources = [{{ name = \"dem/{name}\" }}]"), &region);
        let o = tracks(&region, &d.join("mirror"), &d.join("out"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(fragment) && err.contains(name), "{name}: {err}");
        assert!(!err.contains("NULL pointer"), "{err}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// A static file server on 127.0.0.1 with ETags (304 on If-None-Match), counting requests.
struct Server {
    port: u16,
    log: std::sync::Arc<std::sync::Mutex<Vec<(String, u16)>>>,
}

fn serve(dir: PathBuf) -> Server {
    use std::io::{BufRead, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let l = log.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(mut stream) = stream else { continue };
            let mut reader = std::io::BufReader::new(stream.try_clone().unwrap());
            let (mut request, mut etag_in) = (String::new(), None);
            reader.read_line(&mut request).unwrap();
            loop {
                let mut h = String::new();
                if reader.read_line(&mut h).unwrap() == 0 || h == "\r\n" {
                    break;
                }
                if let Some(v) = h.to_ascii_lowercase().strip_prefix("if-none-match:") {
                    etag_in = Some(v.trim().to_string());
                }
            }
            let path = request.split_whitespace().nth(1).unwrap_or("/").trim_start_matches('/').to_string();
            let file = dir.join(&path);
            let (status, body, etag) = match std::fs::read(&file) {
                Ok(bytes) => {
                    let etag = format!("\"{}\"", bytes.len());
                    if etag_in.as_deref() == Some(etag.as_str()) { (304, vec![], etag) } else { (200, bytes, etag) }
                }
                Err(_) => (404, b"not found".to_vec(), String::new()),
            };
            l.lock().unwrap().push((path, status));
            let reason = match status {
                200 => "OK",
                304 => "Not Modified",
                _ => "Not Found",
            };
            let head = format!(
                "HTTP/1.1 {status} {reason}\r\nContent-Length: {}\r\nETag: {etag}\r\nConnection: close\r\n\r\n",
                body.len()
            );
            let _ = stream.write_all(head.as_bytes()).and_then(|_| stream.write_all(&body));
        }
    });
    Server { port, log }
}

/// The region config as `bavaria.toml` has it — every source with a URL, no mirror — served
/// from 127.0.0.1: the sources are downloaded into the cache, revalidated (304) on the next
/// run, and the tracks equal the ones built from the mirror.
#[test]
fn a_region_with_urls_downloads_caches_revalidates_and_builds() {
    let Some(data) = sample_data() else { return };
    let dir = out_dir("tracks-http");
    std::fs::create_dir_all(&dir).unwrap();
    let server = serve(data.clone());
    let url = |name: &str| format!("{{ name = \"{name}\", url = \"http://127.0.0.1:{}/{name}\" }}", server.port);
    let region = dir.join("lauf-online.toml");
    std::fs::write(
        &region,
        format!(
            "name = \"lauf\"\nbbox = [11.247, 49.499, 11.308, 49.530]\n[osm]\nsource = {}\n[dem]\nsources = [{}]\n\
             [gtfs]\nsources = [{}]\n[stations]\nsource = {}\n",
            url("osm/lauf-200115.osm.pbf"),
            url("dem/N49E011.hgt.zip"),
            url("gtfs/s2_nuernberg_lauf.zip"),
            url("stations/db-stations-full.ndjson")
        ),
    )
    .unwrap();
    let (cache, out) = (dir.join("cache"), dir.join("out"));
    let run = |out: &Path| {
        torpa(&[
            "tracks",
            "--region",
            region.to_str().unwrap(),
            "--cache",
            cache.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = run(&out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first: Vec<(String, u16)> = server.log.lock().unwrap().drain(..).collect();
    assert_eq!(first.len(), 4, "{first:?}");
    assert!(first.iter().all(|(_, s)| *s == 200), "{first:?}");
    // The cache holds the files and their SHA-256 in the manifest.
    assert!(cache.join("osm/lauf-200115.osm.pbf").is_file());
    let manifest = std::fs::read_to_string(cache.join("manifest.json")).unwrap();
    assert!(manifest.contains("6c66ef683985a5d2514d1edecb816849be5a0f805fc42dd370241e68794423eb"), "lauf's SHA-256");
    // Second run: every source revalidated with its ETag, nothing downloaded again.
    let again = dir.join("again");
    let o = run(&again);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let second: Vec<(String, u16)> = server.log.lock().unwrap().drain(..).collect();
    assert!(second.len() == 4 && second.iter().all(|(_, s)| *s == 304), "{second:?}");
    // Built from downloads, the tracks equal those built from the mirror.
    let mirror = dir.join("mirror-out");
    let o = tracks(&root().join("config/regions/lauf.toml"), &data, &mirror);
    assert!(o.status.success());
    let names = |d: &Path| xml_files(d).iter().map(|p| p.file_name().unwrap().to_owned()).collect::<Vec<_>>();
    assert_eq!(names(&out), names(&mirror));
    for x in xml_files(&out) {
        assert_eq!(std::fs::read(&x).unwrap(), std::fs::read(mirror.join(x.file_name().unwrap())).unwrap());
    }
    for d in [&out, &again] {
        assert_eq!(
            std::fs::read(d.join("index.parquet")).unwrap(),
            std::fs::read(mirror.join("index.parquet")).unwrap()
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
    let _ = std::fs::remove_dir_all(mirror.with_extension("cache"));
}

/// The two directions of a line on the same rails get mirror-image subsections — lengths in
/// reverse order, rises negated — also over a 40 m step in the elevation (issue 13, item 4:
/// one direction got a single −30 ‰ subsection, the other +13.8 and +40 ‰). On the Lauf
/// extract the R3 and R31 run Lauf (rechts Pegnitz) – Ludwigshöhe in opposite directions.
#[test]
fn the_two_directions_of_a_line_are_mirror_images() {
    let Some(data) = sample_data() else { return };
    let dir = out_dir("tracks-mirror");
    let mirror = dir.join("mirror");
    std::fs::create_dir_all(mirror.join("dem")).unwrap();
    for f in ["osm/lauf-200115.osm.pbf", "gtfs/s2_nuernberg_lauf.zip", "stations/db-stations-full.ndjson"] {
        std::fs::create_dir_all(mirror.join(f).parent().unwrap()).unwrap();
        std::os::unix::fs::symlink(data.join(f), mirror.join(f)).unwrap();
    }
    // 330 m west of 11.263° E, 370 m east of it: a 40 m step halfway between the stations.
    let (w, h) = (540usize, 360usize);
    let gt = [11.20, 1.0 / 3600.0, 0.0, 49.55, 0.0, -1.0 / 3600.0];
    let z: Vec<i16> = (0..w * h).map(|k| if gt[0] + (k % w) as f64 * gt[1] < 11.263 { 330 } else { 370 }).collect();
    let mut z = gdal::raster::Buffer::new((w, h), z);
    let driver = gdal::DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = driver.create_with_band_type::<i16, _>(mirror.join("dem/step.tif"), w, h, 1).unwrap();
    ds.set_geo_transform(&gt).unwrap();
    ds.set_spatial_ref(&gdal::spatial_ref::SpatialRef::from_epsg(4326).unwrap()).unwrap();
    ds.rasterband(1).unwrap().write((0, 0), (w, h), &mut z).unwrap();
    drop(ds);
    let region = dir.join("lauf-step.toml");
    region_with_dem("lauf", "sources = [{ name = \"dem/step.tif\" }]", &region);
    let out = dir.join("out");
    let o = tracks(&region, &mirror, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |id: &str| ddm::read_track(&out.join(format!("{id}.xml"))).unwrap();
    let (a, b) = (read("osm-966697"), read("osm-1019712"));
    let subs = |t: &ddm::track::Track| -> Vec<(f64, f64)> {
        t.sections.iter().flat_map(|s| s.subsections.iter().map(|u| (u.length_m, u.altitude_difference_m))).collect()
    };
    let (fa, fb) = (subs(&a), subs(&b));
    assert!(fa.len() >= 2, "the step splits the line: {fa:?}");
    let mirrored: Vec<(f64, f64)> = fb.iter().rev().map(|&(l, dh)| (l, -dh)).collect();
    assert_eq!(fa.len(), mirrored.len(), "{fa:?} against the reverse {fb:?}");
    for (x, y) in fa.iter().zip(&mirrored) {
        assert!((x.0 - y.0).abs() < 1e-6 && (x.1 - y.1).abs() < 1e-6, "{fa:?} against the reverse {fb:?}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// Blob boundaries of a PBF file: each blob is a 4-byte big-endian header length, a
/// BlobHeader (protobuf; field 3, `datasize`, is the blob's length) and the blob.
fn pbf_blob_ends(bytes: &[u8]) -> Vec<usize> {
    let (mut ends, mut pos) = (Vec::new(), 0);
    while pos + 4 <= bytes.len() {
        let header_len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        let header = &bytes[pos + 4..pos + 4 + header_len];
        // Walk the header's fields to the varint of field 3 (tag 0x18).
        let (mut i, mut datasize) = (0, None);
        let varint = |i: &mut usize| {
            let (mut v, mut shift) = (0usize, 0);
            loop {
                let b = header[*i];
                *i += 1;
                v |= ((b & 0x7f) as usize) << shift;
                shift += 7;
                if b & 0x80 == 0 {
                    return v;
                }
            }
        };
        while i < header.len() {
            let tag = varint(&mut i);
            match (tag >> 3, tag & 7) {
                (3, 0) => datasize = Some(varint(&mut i)),
                (_, 0) => {
                    varint(&mut i);
                }
                (_, 2) => {
                    let n = varint(&mut i);
                    i += n;
                }
                _ => panic!("unexpected wire type in a BlobHeader"),
            }
        }
        pos += 4 + header_len + datasize.expect("a BlobHeader states its datasize");
        ends.push(pos);
    }
    ends
}

/// `torpa osm` (issue 20, item 6): its help names every format it reads, and an extract cut
/// at a block boundary (valid, but ending before its relations) is said to end so; a region's
/// area that misses the extract is said once, not once for every line.
#[test]
fn osm_says_what_it_reads_and_a_cut_extract_or_a_missed_area_is_said_once() {
    let o = torpa(&["osm", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("OSM XML") && help.contains("gzip") && help.contains("PBF"), "{help}");
    let Some(data) = sample_data() else { return };
    let dir = out_dir("osm-cut");
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read(data.join("osm/heidelberg.test.pbf")).unwrap();
    let ends = pbf_blob_ends(&bytes);
    assert_eq!(*ends.last().unwrap(), bytes.len(), "the blobs tile the file");
    // The longest prefix, at a blob boundary, that still has rail ways but no relation.
    let mut found = false;
    for &end in ends.iter().rev().skip(1) {
        let cut = dir.join("cut.osm.pbf");
        std::fs::write(&cut, &bytes[..end]).unwrap();
        let o = torpa(&["osm", cut.to_str().unwrap()]);
        if !o.status.success() {
            continue; // no rail ways in so short a prefix
        }
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        if j["relations_seen"] == 0 && j["rail_ways"].as_u64().unwrap() > 0 {
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert!(stderr.contains("ends without relations"), "{stderr}");
            found = true;
            break;
        }
    }
    assert!(found, "a prefix of the extract with ways and no relations");
    // The lauf region moved 1° east: its area misses the extract.
    let region = std::fs::read_to_string(root().join("config/regions/lauf.toml"))
        .unwrap()
        .replace("bbox = [11.247, 49.499, 11.308, 49.530]", "bbox = [12.247, 49.499, 12.308, 49.530]");
    assert!(region.contains("12.247"));
    let region_file = dir.join("lauf-east.toml");
    std::fs::write(&region_file, region).unwrap();
    let o = tracks(&region_file, &data, &dir.join("out"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(stderr.matches("misses the OSM extract").count(), 1, "{stderr}");
    assert!(!stderr.contains("fewer than two stops"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}
