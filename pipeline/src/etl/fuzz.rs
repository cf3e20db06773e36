//! Fuzzing the ETL readers (issue 14): mutated region configs, GTFS tables, OSM extracts (XML,
//! gzip, PBF), station lists and elevation rasters, each read under a time limit. Whatever the bytes, a
//! reader ends in data or a clear error naming the file: never a panic or an abort, never a
//! hang, never a NaN where a number was read. The engine (`tests/fuzz/mutate.rs`) and its
//! settings (`TORPA_FUZZ_CASES`, `TORPA_FUZZ_SEED`) are shared with `ddm`'s suite.

#[path = "../../../tests/fuzz/mutate.rs"]
mod mutate;

use std::io::Write;
use std::path::{Path, PathBuf};

use mutate::{ByteEdit, Edit, apply, apply_bytes, byte_edit, config, csv_spans, edit, toml_spans, within_limit};
use proptest::prelude::*;

fn scratch(tag: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("torpa-fuzz-{}-{tag}-{n}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The message of an error must name the file it is about.
fn names_the_file(what: &str, e: &anyhow::Error, path: &Path) {
    let msg = format!("{e:#}");
    let name = path.file_name().unwrap().to_string_lossy();
    assert!(msg.contains(name.as_ref()), "{what}: the error does not name {name}: {msg}");
}

/// A small feed in the shape real ones have: two rail routes and a bus, parent stations,
/// times past midnight.
const FEED: [(&str, &str); 5] = [
    ("agency.txt", "agency_id,agency_name,agency_url,agency_timezone\na,DB,https://db.de,Europe/Berlin\n"),
    (
        "routes.txt",
        "route_id,agency_id,route_short_name,route_long_name,route_type\nr1,a,S2,Nürnberg–Lauf,109\nr2,a,RE,,2\nb,a,1,,3\n",
    ),
    ("trips.txt", "route_id,service_id,trip_id\nr1,s,t1\nr1,s,t2\nr2,s,t3\nb,s,t4\n"),
    (
        "stops.txt",
        "stop_id,stop_name,stop_lat,stop_lon,parent_station\nA,Nürnberg Hbf,49.4456,11.0825,\nA1,Nürnberg Hbf Gl. 1,49.4457,11.0826,A\nB,Röthenbach,49.4843,11.2421,\nC,Lauf,49.5071,11.2853,\n",
    ),
    (
        "stop_times.txt",
        "trip_id,arrival_time,departure_time,stop_id,stop_sequence\nt1,08:00:00,08:00:00,A1,1\nt1,08:09:00,08:10:00,B,2\nt1,08:16:00,08:16:00,C,3\nt2,24:00:00,24:00:00,A,1\nt2,24:09:30,24:10:00,B,2\nt2,24:16:00,24:16:00,C,3\nt3,09:00:00,09:00:00,A,1\nt3,09:14:00,09:14:00,C,2\nt4,10:00:00,10:00:00,A,1\n",
    ),
];

/// OSM inputs to mutate: the hand-made fixtures (XML, PBF), one gzipped, and a real extract
/// when the sample data is there.
fn osm_bases() -> Vec<(&'static str, Vec<u8>)> {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/synthetic");
    let xml = std::fs::read(fixtures.join("rail-no-routes.osm")).unwrap();
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(&xml).unwrap();
    let mut bases = vec![
        ("osm", xml),
        ("osm.gz", gz.finish().unwrap()),
        ("osm.pbf", std::fs::read(fixtures.join("no-rail.osm.pbf")).unwrap()),
    ];
    if let Some(p) = super::sample_data("osm/herrenberg-minimal.osm.pbf") {
        bases.push(("osm.pbf", std::fs::read(p).unwrap()));
    }
    bases
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn mutated_region_configs_load_or_fail_naming_the_file(which in 0usize..4, edits in prop::collection::vec(edit(), 1..4)) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/regions");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).collect();
        files.sort();
        let base = std::fs::read_to_string(&files[which % files.len()]).unwrap();
        let text = apply(&base, &edits, toml_spans);
        within_limit(format!("{edits:?}"), move || {
            let d = scratch("region");
            let path = d.join("region.toml");
            std::fs::write(&path, &text).unwrap();
            match super::region::Region::load(&path) {
                Ok(r) => {
                    assert!(r.bbox.iter().all(|v| v.is_finite()), "a bbox with NaN accepted: {:?}", r.bbox);
                    let _ = (r.dem_sources(), r.osm.filter());
                }
                Err(e) => names_the_file("region", &e, &path),
            }
            std::fs::remove_dir_all(d).unwrap();
        });
    }

    #[test]
    fn mutated_gtfs_feeds_read_or_fail_naming_the_feed(which in 0usize..5, edits in prop::collection::vec(edit(), 1..4)) {
        let mut files: Vec<(String, String)> = FEED.iter().map(|(n, t)| (n.to_string(), t.to_string())).collect();
        files[which].1 = apply(&files[which].1, &edits, csv_spans);
        within_limit(format!("{} {edits:?}", FEED[which].0), move || {
            let d = scratch("gtfs");
            let path = d.join("feed.zip");
            super::gtfs::write_test_zip(&path, files.iter().map(|(n, t)| (n, t)));
            match super::gtfs::read_rail(&path) {
                Ok(feed) => {
                    for p in &feed.patterns {
                        assert_eq!((p.dwell_s.len(), p.running_s.len() + 1), (p.stations.len(), p.stations.len()));
                        assert!(p.dwell_s.iter().chain(&p.running_s).all(|t| t.is_finite() && *t >= 0.0), "{p:?}");
                    }
                }
                Err(e) => names_the_file("gtfs", &e, &path),
            }
            std::fs::remove_dir_all(d).unwrap();
        });
    }

    #[test]
    fn mutated_osm_extracts_read_or_fail_naming_the_file(which in 0usize..4, edits in prop::collection::vec(byte_edit(), 1..4)) {
        let bases = osm_bases();
        let (ext, base) = &bases[which % bases.len()];
        let (ext, bytes) = (*ext, apply_bytes(base, &edits));
        within_limit(format!("{ext} {edits:?}"), move || {
            let d = scratch("osm");
            let path = d.join(format!("extract.{ext}"));
            std::fs::write(&path, &bytes).unwrap();
            match super::osm::read_network(&path, &super::osm::OsmFilter::default()) {
                Ok(net) => assert!(net.nodes.values().all(|c| c.0.is_finite() && c.1.is_finite()), "a node without a position"),
                Err(e) => names_the_file("osm", &e, &path),
            }
            std::fs::remove_dir_all(d).unwrap();
        });
    }
}

/// A slice of the DB station list's format.
const STATIONS: &str = concat!(
    r#"{"id":"8000170","name":"Ulm Hbf","ril100":"TU","location":{"type":"location","latitude":48.399437,"longitude":9.982227}}"#,
    "\n",
    r#"{"id":"8005449","name":"Senden","location":{"latitude":48.323861,"longitude":10.044553}}"#,
    "\n",
    r#"{"id":"1","name":"no position"}"#,
    "\n",
);

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn mutated_station_lists_read_or_fail_naming_the_file(edits in prop::collection::vec(byte_edit(), 1..4)) {
        let bytes = apply_bytes(STATIONS.as_bytes(), &edits);
        within_limit(format!("{edits:?}"), move || {
            let d = scratch("stations");
            let path = d.join("stations.ndjson");
            std::fs::write(&path, &bytes).unwrap();
            match super::stations::read_db_stations(&path) {
                Ok(list) => {
                    let index = super::stations::PlaceIndex::new(list);
                    let _ = index.best("Ulm Hbf", (48.4, 9.98), None);
                }
                Err(e) => names_the_file("stations", &e, &path),
            }
            std::fs::remove_dir_all(d).unwrap();
        });
    }
}

proptest! {
    // A raster of half a megabyte is written per case: fewer cases.
    #![proptest_config(config(60))]

    #[test]
    fn mutated_elevation_rasters_open_and_sample_or_fail_naming_the_file(edits in prop::collection::vec(byte_edit(), 1..4)) {
        let Some(base) = super::sample_data("dem/ulm_oberstdorf_srtm3_crop.tif") else { return Ok(()) };
        let bytes = apply_bytes(&std::fs::read(base).unwrap(), &edits);
        within_limit(format!("{edits:?}"), move || {
            let d = scratch("dem");
            let path = d.join("crop.tif");
            std::fs::write(&path, &bytes).unwrap();
            match super::dem::Dem::open(std::slice::from_ref(&path)) {
                Ok(dem) => {
                    // Ulm Hbf to Senden, on the crop.
                    let path = [(48.3994, 9.9829), (48.3244, 10.0447)];
                    match dem.profile(&path, &super::dem::ProfileRules::default(), |_| false) {
                        Ok(p) => assert!(p.elevation_m.iter().all(|z| z.is_finite()), "a profile with NaN"),
                        Err(e) => assert!(!format!("{e:#}").is_empty()),
                    }
                }
                Err(e) => names_the_file("dem", &e, &path),
            }
            std::fs::remove_dir_all(d).unwrap();
        });
    }
}

#[test]
fn the_byte_and_cell_edits_land() {
    // A fuzzer whose edits never land tests nothing.
    assert_eq!(apply_bytes(b"abcd", &[ByteEdit::Set(0.5, b'X')]), b"abXd");
    assert_eq!(apply_bytes(b"abcd", &[ByteEdit::Truncate(0.5)]), b"ab");
    assert_eq!(apply_bytes(b"abcd", &[ByteEdit::Insert(0.25, vec![0, 1])]), b"a\0\x01bcd");
    let csv = "a,b\n1,2\n";
    assert_eq!(csv_spans(csv).len(), 2);
    assert_eq!(apply(csv, &[Edit::Value(1, 0)], csv_spans), "a,b\n1,-1\n");
    assert_eq!(apply(csv, &[Edit::Remove(0)], csv_spans), "a,b\n2\n");
}
