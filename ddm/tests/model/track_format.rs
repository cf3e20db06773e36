//! The XML track format: lossless round trip and an error for every kind of bad input that
//! names file, line, element, attribute and value.

use ddm::track::{read_track_str, write_track_string};

use crate::common::*;

#[test]
fn write_then_read_is_lossless() {
    let t = ulm_track();
    let text = write_track_string(&t);
    let back = read_track_str(&text, "round trip").unwrap();
    assert_eq!(back, t);
    assert_eq!(write_track_string(&back), text);
    // Awkward numbers survive too.
    let mut odd = track(vec![vec![sub(123.456789012345, 1.0 / 3.0, 97.3)]]);
    odd.sections[0].subsections[0].curve_radius_m = Some(299.999);
    odd.sections[0].track_time_s = Some(0.1 + 0.2);
    let again = read_track_str(&write_track_string(&odd), "odd").unwrap();
    assert_eq!(again, odd);
}

#[test]
fn the_file_writer_is_atomic_and_reads_back() {
    let dir = std::env::temp_dir().join(format!("torpa-track-{}", std::process::id()));
    let path = dir.join("t.xml");
    let t = ulm_track();
    ddm::track::write_track(&t, &path).unwrap();
    assert_eq!(ddm::read_track(&path).unwrap(), t);
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name() != "t.xml").collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    std::fs::remove_dir_all(dir).unwrap();
}

const GOOD_SUB: &str = r#"<subsection length_m="1000" altitude_difference_m="2" inclination_permille="2" max_speed_kmh="100" power_supply_type="0" power_supply_kw="N/A"/>"#;

fn doc(sections: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<track id=\"t\" name=\"t\">\n  <stations>\n    <station id=\"A\" name=\"Alpha\"/>\n    <station id=\"B\" name=\"Beta\"/>\n  </stations>\n{sections}</track>\n"
    )
}

fn section(subs: &str) -> String {
    format!("  <section from=\"A\" to=\"B\" stationary_time_s=\"0\">\n    {subs}\n  </section>\n")
}

/// Read `text`; the error must mention every fragment.
fn rejects(text: &str, line: usize, fragments: &[&str]) {
    let e = read_track_str(text, "bad.xml").expect_err("must be rejected");
    assert_eq!(e.file, "bad.xml");
    assert_eq!(e.line, line, "line of {e}");
    let msg = e.to_string();
    for f in fragments {
        assert!(msg.contains(f), "error {msg:?} does not mention {f:?}");
    }
}

#[test]
fn good_document_reads() {
    let t = read_track_str(&doc(&section(GOOD_SUB)), "good.xml").unwrap();
    assert_eq!(t.sections[0].subsections[0].length_m, 1000.0);
}

#[test]
fn missing_length_is_rejected() {
    let s = GOOD_SUB.replace(r#"length_m="1000" "#, "");
    rejects(&doc(&section(&s)), 8, &["section 0 (Alpha → Beta), subsection 0", "length_m", "missing"]);
}

#[test]
fn negative_length_is_rejected() {
    let s = GOOD_SUB.replace(r#"length_m="1000""#, r#"length_m="-5""#);
    rejects(&doc(&section(&s)), 8, &["subsection 0", "length_m = -5", "expected a value in (0, 100000] m"]);
}

#[test]
fn non_numeric_value_is_rejected() {
    let s = GOOD_SUB.replace(r#"max_speed_kmh="100""#, r#"max_speed_kmh="fast""#);
    rejects(&doc(&section(&s)), 8, &["max_speed_kmh", "\"fast\"", "expected a finite number"]);
}

#[test]
fn zero_speed_is_rejected() {
    let s = GOOD_SUB.replace(r#"max_speed_kmh="100""#, r#"max_speed_kmh="0""#);
    rejects(&doc(&section(&s)), 8, &["max_speed_kmh = 0", "expected a value in [5, 600] km/h"]);
}

#[test]
fn the_rise_defines_the_gradient_and_a_contradicting_inclination_is_kept_as_written() {
    let s = GOOD_SUB.replace(r#"altitude_difference_m="2""#, r#"altitude_difference_m="12""#);
    let t = read_track_str(&doc(&section(&s)), "contradicting.xml").expect("accepted, as by track.xsd");
    let sub = &t.sections[0].subsections[0];
    assert_eq!((sub.altitude_difference_m, sub.inclination_permille), (12.0, 2.0), "kept as written");
    let p = ddm::profile::SectionProfile::new(&t.sections[0], 0.0);
    assert!((p.train_mean(500.0).0 - 0.012).abs() < 1e-12, "driven on the rise: 12 m over 1000 m");
}

#[test]
fn a_subsection_without_its_rise_is_rejected() {
    let s = GOOD_SUB.replace(r#"altitude_difference_m="2" "#, "");
    rejects(&doc(&section(&s)), 8, &["altitude_difference_m", "missing", "rise"]);
}

#[test]
fn a_rise_steeper_than_100_permille_is_rejected() {
    let s = GOOD_SUB.replace(r#"altitude_difference_m="2" inclination_permille="2""#, r#"altitude_difference_m="120""#);
    rejects(&doc(&section(&s)), 8, &["altitude_difference_m = 120", "120.0 ‰", "−100 … 100 ‰"]);
}

#[test]
fn unknown_supply_type_is_rejected() {
    let s = GOOD_SUB.replace(r#"power_supply_type="0""#, r#"power_supply_type="7""#);
    rejects(
        &doc(&section(&s)),
        8,
        &["power_supply_type = \"7\"", "expected 0 (none), 1 (overhead line) or 2 (third rail)"],
    );
}

#[test]
fn empty_track_is_rejected() {
    rejects(&doc(""), 2, &["track", "has no <section>"]);
}

#[test]
fn section_without_subsections_is_rejected() {
    let text = doc("  <section from=\"A\" to=\"B\" stationary_time_s=\"0\">\n  </section>\n");
    rejects(&text, 7, &["section 0 (Alpha → Beta)", "has no <subsection>"]);
}

#[test]
fn unknown_station_is_rejected() {
    let text = doc(&section(GOOD_SUB).replace("to=\"B\"", "to=\"C\""));
    rejects(&text, 7, &["attribute to = \"C\"", "expected the id of a <station>"]);
}

#[test]
fn second_subsection_is_located_by_line() {
    let bad = GOOD_SUB.replace(r#"length_m="1000""#, r#"length_m="-1""#);
    let text = doc(&section(&format!("{GOOD_SUB}\n    {bad}")));
    rejects(&text, 9, &["subsection 1", "length_m = -1"]);
}

#[test]
fn non_utf8_is_rejected() {
    let dir = std::env::temp_dir().join(format!("torpa-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("latin1.xml");
    let mut bytes = doc(&section(GOOD_SUB)).into_bytes();
    let at = bytes.windows(5).position(|w| w == b"Alpha").unwrap();
    bytes[at] = 0xC4; // 'Ä' in Latin-1
    std::fs::write(&path, &bytes).unwrap();
    let e = ddm::read_track(&path).unwrap_err();
    assert_eq!(e.line, 4);
    assert!(e.to_string().contains("not valid UTF-8"), "{e}");
    assert!(e.file.ends_with("latin1.xml"));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn malformed_xml_is_rejected_with_its_line() {
    let text = doc(&section(GOOD_SUB)).replace("</section>", "</sektion>");
    let e = read_track_str(&text, "bad.xml").unwrap_err();
    assert!(e.to_string().contains("not well-formed"), "{e}");
    assert_eq!(e.line, 9);
}

#[test]
fn a_track_id_that_is_not_path_safe_is_rejected() {
    for bad in ["../../escaped", "a/b", "", ".", "..", "-x", "tab\tid", "ümlaut"] {
        let text = doc(&section(GOOD_SUB)).replace("<track id=\"t\"", &format!("<track id=\"{bad}\""));
        rejects(&text, 2, &["attribute id", "path-safe"]);
    }
    for good in ["osm-183612", "gtfs-de_DB-1_2-3", "ulm-oberstdorf", "A.b_c-9"] {
        let text = doc(&section(GOOD_SUB)).replace("<track id=\"t\"", &format!("<track id=\"{good}\""));
        assert!(read_track_str(&text, "good.xml").is_ok(), "{good}");
    }
}

/// Every number of a track file has an admissible range, checked when reading, with the
/// range in the message (issue 14: such values aborted runs on allocations of 10–800 GB).
#[test]
fn values_outside_their_range_are_refused_when_read() {
    let cases = [
        (r#"length_m="1000""#, r#"length_m="1e12""#, "length_m = 1000000000000"),
        (r#"length_m="1000""#, r#"length_m="NaN""#, "expected a finite number"),
        (r#"max_speed_kmh="100""#, r#"max_speed_kmh="1e6""#, "km/h"),
        // A limit of almost nothing: the fuzz suite found it "stalling" a train that had
        // 150 kN against 5.5 kN of resistance.
        (r#"max_speed_kmh="100""#, r#"max_speed_kmh="1e-300""#, "expected a value in [5, 600] km/h"),
        (
            r#"power_supply_type="0" power_supply_kw="N/A""#,
            r#"power_supply_type="1" power_supply_kw="-5""#,
            "power_supply_kw",
        ),
    ];
    for (from, to, fragment) in cases {
        let s = GOOD_SUB.replace(from, to);
        assert_ne!(s, GOOD_SUB, "{to}");
        rejects(&doc(&section(&s)), 8, &[fragment]);
    }
    let sec = section(GOOD_SUB);
    for (to, fragment) in [
        (r#"stationary_time_s="1e9""#, "stationary_time_s = 1000000000: expected a value in [0, 86400] s"),
        (r#"stationary_time_s="1e308""#, "at most a day"),
        (r#"stationary_time_s="0" track_time_s="1e12""#, "track_time_s = 1000000000000"),
    ] {
        rejects(&doc(&sec.replace(r#"stationary_time_s="0""#, to)), 7, &[fragment]);
    }
    let long = GOOD_SUB.replace(r#"length_m="1000""#, r#"length_m="90000""#);
    let many = vec![long; 12].join("\n    ");
    rejects(&doc(&section(&many)), 7, &["1080000 m long", "at most 1000000 m"]);
}

/// A run whose time series would not fit the recording budget is refused before it starts,
/// with the figure; a time step outside 0.01 … 10 s likewise (issue 14), and a cruise step
/// outside 0 … 60 s.
#[test]
fn a_run_too_large_to_record_or_a_bad_step_is_refused_up_front() {
    let t = track(vec![vec![sub(1_000_000.0, 0.0, 100.0)]; 10]);
    let v = vehicle("vt612");
    let opts = ddm::SimOptions { dt_s: 0.01, ..Default::default() };
    match ddm::simulate(&t, &v, ddm::Strategy::MinimumTime, &opts) {
        Err(e @ ddm::RunError::TooLarge { .. }) => {
            let m = e.to_string();
            assert!(m.contains("GB") && m.contains("rows") && m.contains("longer time step"), "{m}");
        }
        other => panic!("expected TooLarge, got {:?}", other.map(|r| r.running_time_s())),
    }
    for dt in [1e-6, 0.0, -1.0, 11.0, f64::NAN] {
        let opts = ddm::SimOptions { dt_s: dt, ..Default::default() };
        assert!(
            matches!(ddm::simulate(&t, &v, ddm::Strategy::MinimumTime, &opts), Err(ddm::RunError::BadStep { .. })),
            "{dt}"
        );
    }
    for cruise in [-1.0, 61.0, f64::NAN] {
        let opts = ddm::SimOptions { cruise_dt_s: cruise, ..Default::default() };
        match ddm::simulate(&t, &v, ddm::Strategy::MinimumTime, &opts) {
            Err(e @ ddm::RunError::BadStep { key: "cruise_dt_s", .. }) => {
                assert!(e.to_string().contains("cruise_dt_s ≤ 60 s"), "{e}")
            }
            other => panic!("cruise_dt_s = {cruise}: expected BadStep, got {:?}", other.map(|r| r.running_time_s())),
        }
    }
}

/// What is not well-formed XML is refused, naming the line and what is wrong (issue 14: these
/// five passed check-track).
#[test]
fn not_well_formed_xml_is_refused_naming_the_line() {
    let good = doc(&section(GOOD_SUB));
    assert!(read_track_str(&good, "good.xml").is_ok());
    let cases: Vec<(String, usize, &str)> = vec![
        (format!("{good}<track id=\"u\" name=\"u\"/>\n"), 11, "a second root element <track>"),
        (good.replace("<track id", "<trak id").replace("</track>", "</trak>"), 2, "the root element is <trak>"),
        (good.replace("name=\"Alpha\"", "name=\"A<pha\""), 4, "holds a '<'"),
        (good.replace("name=\"Alpha\"", "name=\"Al\u{0}pha\""), 4, "control character 0x00"),
        (good.replace("name=\"Alpha\"", "name=\"Al&#x1F;pha\""), 4, "character reference \"&#x1F;\""),
    ];
    for (text, line, fragment) in cases {
        let e = read_track_str(&text, "bad.xml").expect_err(fragment);
        assert_eq!(e.line, line, "{fragment}: {e}");
        assert!(e.to_string().contains("not well-formed") && e.to_string().contains(fragment), "{e}");
    }
}

/// Accepted before, refused now (issue 14): elements out of the schema's order, a gap in the
/// chain of sections, a section from a station to itself.
#[test]
fn schema_order_a_broken_chain_and_a_section_to_itself_are_refused() {
    let sec = |from: &str, to: &str| {
        format!("  <section from=\"{from}\" to=\"{to}\" stationary_time_s=\"0\">\n    {GOOD_SUB}\n  </section>\n")
    };
    let stations =
        "  <stations>\n    <station id=\"A\" name=\"Alpha\"/>\n    <station id=\"B\" name=\"Beta\"/>\n  </stations>\n";
    let head = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<track id=\"t\" name=\"t\">\n";
    // <section> before <stations>.
    let text = format!("{head}{}{stations}</track>\n", sec("A", "B"));
    let e = read_track_str(&text, "bad.xml").unwrap_err();
    assert!(e.to_string().contains("out of the schema's order") && e.line == 6, "{e}");
    // A → B, then A → B again: the second does not start where the first ends.
    let text = format!("{head}{stations}{}{}</track>\n", sec("A", "B"), sec("A", "B"));
    rejects(&text, 10, &["section 1", "attribute from = \"A\": expected \"B\"", "one chain"]);
    // A → A.
    let text = format!("{head}{stations}{}</track>\n", sec("A", "A"));
    rejects(&text, 7, &["to itself"]);
    // A → B → A is a chain (a return trip).
    let text = format!("{head}{stations}{}{}</track>\n", sec("A", "B"), sec("B", "A"));
    assert!(read_track_str(&text, "good.xml").is_ok());
}

/// Schema-level errors point at the element, not at line 2 (issue 14): an attribute the schema
/// does not have, an element it does not have, a duplicate attribute, a missing `@id`.
#[test]
fn schema_errors_name_the_element_and_its_line() {
    let good = doc(&section(GOOD_SUB));
    let cases = [
        (
            good.replace("max_speed_kmh=\"100\"", "max_speed_kmh=\"100\" maxspeed=\"100\""),
            8,
            "attribute maxspeed is not in the track schema",
        ),
        (good.replace("    <station id=\"B\"", "    <platform id=\"P\"/>\n    <station id=\"B\""), 5, "<platform>"),
        (good.replace("name=\"Alpha\"", "name=\"Alpha\" name=\"Beta\""), 4, "duplicated attribute"),
        (good.replace("<station id=\"B\" name=\"Beta\"/>", "<station name=\"Beta\"/>"), 5, "attribute id is missing"),
    ];
    for (text, line, fragment) in cases {
        let e = read_track_str(&text, "bad.xml").expect_err(fragment);
        assert_eq!(e.line, line, "{fragment}: {e}");
        assert!(e.to_string().contains(fragment), "{e}");
    }
}

/// The schema states the reader's ranges (issue 14: it stated only signs): every ranged
/// attribute has its `range_<key>` type whose bounds are those of `ddm::track::RANGES`.
#[test]
fn the_schema_states_the_same_ranges_as_the_reader() {
    let xsd = std::fs::read_to_string(root().join("data/schema/track.xsd")).unwrap();
    let value = |block: &str, facet: &str| -> Option<f64> {
        let k = block.find(&format!("<xs:{facet} value=\""))? + facet.len() + 12;
        block[k..block[k..].find('"')? + k].parse().ok()
    };
    for r in ddm::track::RANGES {
        let start = xsd
            .find(&format!("<xs:simpleType name=\"range_{}\">", r.key))
            .unwrap_or_else(|| panic!("no range_{}", r.key));
        let block = &xsd[start..start + xsd[start..].find("\n  </xs:simpleType>").unwrap()];
        let (low, open) = match (value(block, "minInclusive"), value(block, "minExclusive")) {
            (Some(v), None) => (v, false),
            (None, Some(v)) => (v, true),
            other => panic!("{}: lower bound {other:?}", r.key),
        };
        assert_eq!((low, open, value(block, "maxInclusive")), (r.low, r.low_open, Some(r.high)), "{}", r.key);
        let attribute = format!("<xs:attribute name=\"{}\" type=\"range_{}\"", r.key, r.key);
        assert!(xsd.contains(&attribute), "the attribute {} does not use its range", r.key);
    }
}
