//! Reading and writing track XML with one set of serde types.
//!
//! Every attribute is read as text first, so that a value that does not parse is reported
//! with the file, line, element, attribute and value — serde alone cannot tell where it was.
//! The schema is `data/schema/track.xsd`.

use std::path::Path;

use quick_xml::events::Event;
use serde::{Deserialize, Serialize};

use super::{Provenance, Section, SourceRef, Station, Subsection, SupplyType, Track, TrackError};

/// Version of the file format written by [`write_track_string`].
pub const FORMAT_VERSION: &str = "1";

#[derive(Debug, Serialize, Deserialize)]
#[serde(rename = "track", deny_unknown_fields)]
struct RawTrack {
    #[serde(rename = "@format_version", default, skip_serializing_if = "Option::is_none")]
    format_version: Option<String>,
    #[serde(rename = "@id")]
    id: String,
    #[serde(rename = "@name")]
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    provenance: Option<RawProvenance>,
    #[serde(default)]
    stations: RawStations,
    #[serde(rename = "section", default)]
    sections: Vec<RawSection>,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProvenance {
    #[serde(rename = "@created_by", default, skip_serializing_if = "Option::is_none")]
    created_by: Option<String>,
    #[serde(rename = "@created", default, skip_serializing_if = "Option::is_none")]
    created: Option<String>,
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    license: Option<String>,
    #[serde(rename = "source", default)]
    sources: Vec<RawSource>,
    #[serde(rename = "note", default)]
    notes: Vec<String>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSource {
    #[serde(rename = "@id")]
    id: String,
    #[serde(rename = "@description")]
    description: String,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStations {
    #[serde(rename = "station", default)]
    stations: Vec<RawStation>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStation {
    #[serde(rename = "@id")]
    id: String,
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@ds100", default, skip_serializing_if = "Option::is_none")]
    ds100: Option<String>,
    #[serde(rename = "@eva", default, skip_serializing_if = "Option::is_none")]
    eva: Option<String>,
    #[serde(rename = "@lat_deg", default, skip_serializing_if = "Option::is_none")]
    lat_deg: Option<String>,
    #[serde(rename = "@lon_deg", default, skip_serializing_if = "Option::is_none")]
    lon_deg: Option<String>,
    #[serde(rename = "@elevation_m", default, skip_serializing_if = "Option::is_none")]
    elevation_m: Option<String>,
    #[serde(rename = "@km", default, skip_serializing_if = "Option::is_none")]
    km: Option<String>,
    #[serde(rename = "@line", default, skip_serializing_if = "Option::is_none")]
    line: Option<String>,
    #[serde(rename = "@source", default, skip_serializing_if = "Option::is_none")]
    source: Option<String>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSection {
    #[serde(rename = "@from")]
    from: String,
    #[serde(rename = "@to")]
    to: String,
    #[serde(rename = "@stationary_time_s", default)]
    stationary_time_s: Option<String>,
    #[serde(rename = "@stationary_power_supply_kw", default)]
    stationary_power_supply_kw: Option<String>,
    #[serde(rename = "@track_time_s", default, skip_serializing_if = "Option::is_none")]
    track_time_s: Option<String>,
    #[serde(rename = "@destination_power_supply_kw", default)]
    destination_power_supply_kw: Option<String>,
    #[serde(rename = "@reversal", default, skip_serializing_if = "Option::is_none")]
    reversal: Option<String>,
    #[serde(rename = "@source", default, skip_serializing_if = "Option::is_none")]
    source: Option<String>,
    #[serde(rename = "subsection", default)]
    subsections: Vec<RawSubsection>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSubsection {
    #[serde(rename = "@length_m", default)]
    length_m: Option<String>,
    #[serde(rename = "@altitude_difference_m", default)]
    altitude_difference_m: Option<String>,
    #[serde(rename = "@inclination_permille", default)]
    inclination_permille: Option<String>,
    #[serde(rename = "@max_speed_kmh", default)]
    max_speed_kmh: Option<String>,
    #[serde(rename = "@power_supply_type", default)]
    power_supply_type: Option<String>,
    #[serde(rename = "@power_supply_kw", default)]
    power_supply_kw: Option<String>,
    #[serde(rename = "@voltage_v", default, skip_serializing_if = "Option::is_none")]
    voltage_v: Option<String>,
    #[serde(rename = "@frequency_hz", default, skip_serializing_if = "Option::is_none")]
    frequency_hz: Option<String>,
    #[serde(rename = "@curve_radius_m", default, skip_serializing_if = "Option::is_none")]
    curve_radius_m: Option<String>,
    #[serde(rename = "@tunnel", default, skip_serializing_if = "Option::is_none")]
    tunnel: Option<String>,
    #[serde(rename = "@source", default, skip_serializing_if = "Option::is_none")]
    source: Option<String>,
}

/// The paper's "N/A" for an absent power supply.
const NOT_AVAILABLE: &str = "N/A";

/// Read and validate a track file.
pub fn read_track(path: &Path) -> Result<Track, TrackError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| TrackError {
        file: file.clone(),
        line: 0,
        element: "file".into(),
        message: format!("cannot read: {e}"),
    })?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let at = e.valid_up_to();
        TrackError {
            file: file.clone(),
            line: line_of(&bytes, at),
            element: "file".into(),
            message: format!("byte {at} is not valid UTF-8: expected a UTF-8 encoded XML file"),
        }
    })?;
    read_track_str(text, &file)
}

/// Read and validate track XML held in memory; `file` names it in errors.
pub fn read_track_str(text: &str, file: &str) -> Result<Track, TrackError> {
    let lines = ElementLines::scan(text, file)?;
    let raw: RawTrack = quick_xml::de::from_str(text).map_err(|e| TrackError {
        file: file.into(),
        line: lines.track,
        element: "track".into(),
        message: format!("does not follow the track schema: {e}"),
    })?;
    Validator { file, lines: &lines }.track(raw)
}

/// Lines of the start tags of the elements, by their order in the file.
struct ElementLines {
    track: usize,
    stations: Vec<usize>,
    sections: Vec<usize>,
    /// Per section, the lines of its subsections.
    subsections: Vec<Vec<usize>>,
}

impl ElementLines {
    fn scan(text: &str, file: &str) -> Result<ElementLines, TrackError> {
        let mut reader = quick_xml::Reader::from_str(text);
        let mut out = ElementLines { track: 1, stations: vec![], sections: vec![], subsections: vec![] };
        let bytes = text.as_bytes();
        let not_well_formed = |at: usize, what: String| TrackError {
            file: file.into(),
            line: line_of(bytes, at),
            element: "file".into(),
            message: format!("is not well-formed XML: {what}"),
        };
        // XML 1.0 allows no control character but tab, newline and carriage return, neither
        // as a byte nor as a character reference.
        if let Some(at) = bytes.iter().position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r')) {
            return Err(not_well_formed(at, format!("control character 0x{:02X}", bytes[at])));
        }
        let mut from = 0;
        while let Some(k) = text[from..].find("&#") {
            let at = from + k;
            let end = text[at..].find(';').map_or(text.len(), |e| at + e);
            let digits = &text[at + 2..end];
            let code = match digits.strip_prefix('x').or_else(|| digits.strip_prefix('X')) {
                Some(hex) => u32::from_str_radix(hex, 16).ok(),
                None => digits.parse::<u32>().ok(),
            };
            let allowed = code
                .is_some_and(|c| matches!(c, 0x9 | 0xA | 0xD | 0x20..=0xD7FF | 0xE000..=0xFFFD | 0x10000..=0x10FFFF));
            if !allowed {
                return Err(not_well_formed(
                    at,
                    format!(
                        "character reference {:?} is not an XML 1.0 character",
                        &text[at..(end + 1).min(text.len())]
                    ),
                ));
            }
            from = end.min(text.len());
        }
        let (mut counted_to, mut line) = (0usize, 1usize);
        let (mut depth, mut roots, mut last_rank) = (0usize, 0usize, 0u8);
        let schema_error = |at: usize, element: &str, message: String| TrackError {
            file: file.into(),
            line: line_of(bytes, at),
            element: format!("<{element}>"),
            message,
        };
        let not_well_formed_order = |at: usize, element: String| TrackError {
            file: file.into(),
            line: line_of(bytes, at),
            element: element.clone(),
            message: "is out of the schema's order: expected <provenance> (optional), then <stations>, then the \
                      <section> elements"
                .into(),
        };
        loop {
            let before = reader.buffer_position() as usize;
            let event = reader.read_event().map_err(|e| {
                let at = reader.error_position() as usize;
                TrackError {
                    file: file.into(),
                    line: line_of(bytes, at),
                    element: "file".into(),
                    message: format!("is not well-formed XML: {e}"),
                }
            })?;
            let name = match &event {
                Event::Start(e) | Event::Empty(e) => {
                    let n: &[u8] = e.name().0.as_ref();
                    let at = before + bytes[before..].iter().position(|&b| b == b'<').unwrap_or(0);
                    if depth == 0 {
                        roots += 1;
                        if roots > 1 {
                            return Err(not_well_formed(
                                at,
                                format!("a second root element <{}>: expected one <track>", String::from_utf8_lossy(n)),
                            ));
                        }
                        if n != b"track" {
                            return Err(not_well_formed(
                                at,
                                format!("the root element is <{}>: expected <track>", String::from_utf8_lossy(n)),
                            ));
                        }
                    }
                    let element = String::from_utf8_lossy(n).into_owned();
                    let Some((allowed, required)) = schema_attributes(&element) else {
                        return Err(schema_error(
                            at,
                            &element,
                            format!("is not an element of the track schema: expected one of {SCHEMA_ELEMENTS:?}"),
                        ));
                    };
                    let mut seen: Vec<String> = Vec::new();
                    for a in e.attributes().with_checks(true) {
                        let a = a.map_err(|err| {
                            not_well_formed(at, format!("an attribute of <{}>: {err}", String::from_utf8_lossy(n)))
                        })?;
                        let key: &str = a.key.as_ref();
                        let namespace = key.starts_with("xmlns") || key.starts_with("xsi:");
                        if !namespace && !allowed.contains(&key) {
                            return Err(schema_error(
                                at,
                                &element,
                                format!("attribute {key} is not in the track schema: expected one of {allowed:?}"),
                            ));
                        }
                        seen.push(key.to_string());
                        if a.value.contains('<') {
                            return Err(not_well_formed(
                                at,
                                format!(
                                    "attribute {} of <{}> holds a '<': expected it written as &lt;",
                                    a.key.as_ref(),
                                    String::from_utf8_lossy(n)
                                ),
                            ));
                        }
                    }
                    if let Some(missing) = required.iter().find(|r| !seen.iter().any(|k| k == *r)) {
                        return Err(schema_error(
                            at,
                            &element,
                            format!("attribute {missing} is missing: the track schema requires it"),
                        ));
                    }
                    // Schema order inside <track>: <provenance>?, <stations>, <section>+.
                    if depth == 1 {
                        let rank = match n {
                            b"provenance" => 0,
                            b"stations" => 1,
                            b"section" => 2,
                            _ => 3,
                        };
                        if rank < last_rank {
                            return Err(not_well_formed_order(at, String::from_utf8_lossy(n).into_owned()));
                        }
                        last_rank = rank.min(2).max(last_rank);
                    }
                    if matches!(event, Event::Start(_)) {
                        depth += 1;
                    }
                    n.to_vec()
                }
                Event::End(_) => {
                    depth = depth.saturating_sub(1);
                    continue;
                }
                Event::Text(t) if depth == 0 && !AsRef::<str>::as_ref(t).trim().is_empty() => {
                    return Err(not_well_formed(before, "text outside the root element".into()));
                }
                Event::Eof => break,
                _ => continue,
            };
            // The tag starts at the first '<' at or after `before`.
            let start = before + bytes[before..].iter().position(|&b| b == b'<').unwrap_or(0);
            line += bytes[counted_to..start].iter().filter(|&&b| b == b'\n').count();
            counted_to = start;
            match name.as_slice() {
                b"track" => out.track = line,
                b"station" => out.stations.push(line),
                b"section" => {
                    out.sections.push(line);
                    out.subsections.push(vec![]);
                }
                b"subsection" => {
                    if let Some(last) = out.subsections.last_mut() {
                        last.push(line);
                    }
                }
                _ => {}
            }
        }
        Ok(out)
    }
}

/// The elements of data/schema/track.xsd.
const SCHEMA_ELEMENTS: [&str; 8] =
    ["track", "provenance", "source", "note", "stations", "station", "section", "subsection"];

/// The attributes track.xsd allows on `element`, and the required ones this scan reports (those
/// the deserialiser needs; the others the validator reports with the section and subsection);
/// `None` for an element the schema does not have.
type AttributeLists = (&'static [&'static str], &'static [&'static str]);

fn schema_attributes(element: &str) -> Option<AttributeLists> {
    Some(match element {
        "track" => (&["format_version", "id", "name"], &["id", "name"]),
        "provenance" => (&["created_by", "created", "license"], &[]),
        "source" => (&["id", "description"], &["id", "description"]),
        "note" | "stations" => (&[], &[]),
        "station" => (
            &["id", "name", "ds100", "eva", "lat_deg", "lon_deg", "elevation_m", "km", "line", "source"],
            &["id", "name"],
        ),
        "section" => (
            &[
                "from",
                "to",
                "stationary_time_s",
                "stationary_power_supply_kw",
                "track_time_s",
                "destination_power_supply_kw",
                "reversal",
                "source",
            ],
            &["from", "to"],
        ),
        "subsection" => (
            &[
                "length_m",
                "altitude_difference_m",
                "inclination_permille",
                "max_speed_kmh",
                "power_supply_type",
                "power_supply_kw",
                "voltage_v",
                "frequency_hz",
                "curve_radius_m",
                "tunnel",
                "source",
            ],
            &[],
        ),
        _ => return None,
    })
}

fn line_of(bytes: &[u8], at: usize) -> usize {
    1 + bytes[..at.min(bytes.len())].iter().filter(|&&b| b == b'\n').count()
}

struct Validator<'a> {
    file: &'a str,
    lines: &'a ElementLines,
}

/// Where in the file an attribute was found, for messages.
struct At {
    line: usize,
    element: String,
}

impl Validator<'_> {
    fn err(&self, at: &At, message: String) -> TrackError {
        TrackError { file: self.file.into(), line: at.line, element: at.element.clone(), message }
    }

    /// A number, within its range of [`super::RANGES`] where the attribute has one.
    fn number(&self, at: &At, attr: &str, value: &Option<String>) -> Result<Option<f64>, TrackError> {
        let Some(text) = value else { return Ok(None) };
        let t = text.trim();
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => match super::RANGES.iter().find(|r| r.key == attr) {
                Some(r) if !r.contains(v) => Err(self.err(at, format!("attribute {attr} = {v}: expected {r}"))),
                _ => Ok(Some(v)),
            },
            _ => Err(self.err(at, format!("attribute {attr} = {text:?}: expected a finite number"))),
        }
    }

    fn required(&self, at: &At, attr: &str, value: &Option<String>, expected: &str) -> Result<f64, TrackError> {
        self.number(at, attr, value)?
            .ok_or_else(|| self.err(at, format!("attribute {attr} is missing: expected {expected}")))
    }

    /// A power in kW, or "N/A"/absent for none.
    fn power(&self, at: &At, attr: &str, value: &Option<String>) -> Result<Option<f64>, TrackError> {
        if value.as_deref().map(str::trim) == Some(NOT_AVAILABLE) {
            return Ok(None);
        }
        let v = self.number(at, attr, value)?;
        if let Some(p) = v
            && p < 0.0
        {
            return Err(self.err(at, format!("attribute {attr} = {p}: expected a power ≥ 0 kW or \"N/A\"")));
        }
        Ok(v)
    }

    fn flag(&self, at: &At, attr: &str, value: &Option<String>) -> Result<bool, TrackError> {
        match value.as_deref().map(str::trim) {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") => Ok(true),
            Some(other) => Err(self.err(at, format!("attribute {attr} = {other:?}: expected true or false"))),
        }
    }

    fn track(&self, raw: RawTrack) -> Result<Track, TrackError> {
        let track_at = At { line: self.lines.track, element: "track".into() };
        if let Some(v) = &raw.format_version
            && v != FORMAT_VERSION
        {
            return Err(self.err(&track_at, format!("attribute format_version = {v:?}: expected {FORMAT_VERSION:?}")));
        }
        if !super::is_path_safe_id(&raw.id) {
            return Err(self.err(
                &track_at,
                format!(
                    "attribute id = {:?}: expected a path-safe id (it names the results' folders): letters, digits, \
                     '.', '_' and '-', beginning with a letter or digit, at most 128 characters",
                    raw.id
                ),
            ));
        }
        let mut stations = Vec::with_capacity(raw.stations.stations.len());
        for (i, s) in raw.stations.stations.into_iter().enumerate() {
            let at = At {
                line: self.lines.stations.get(i).copied().unwrap_or(track_at.line),
                element: format!("station {} ({})", i, s.id),
            };
            if stations.iter().any(|o: &Station| o.id == s.id) {
                return Err(self.err(&at, format!("attribute id = {:?}: expected a unique station id", s.id)));
            }
            let lat = self.number(&at, "lat_deg", &s.lat_deg)?;
            let lon = self.number(&at, "lon_deg", &s.lon_deg)?;
            if let Some(lat) = lat
                && !(-90.0..=90.0).contains(&lat)
            {
                return Err(self.err(&at, format!("attribute lat_deg = {lat}: expected −90 … 90")));
            }
            if let Some(lon) = lon
                && !(-180.0..=180.0).contains(&lon)
            {
                return Err(self.err(&at, format!("attribute lon_deg = {lon}: expected −180 … 180")));
            }
            stations.push(Station {
                elevation_m: self.number(&at, "elevation_m", &s.elevation_m)?,
                km: self.number(&at, "km", &s.km)?,
                id: s.id,
                name: s.name,
                ds100: s.ds100,
                eva: s.eva,
                lat_deg: lat,
                lon_deg: lon,
                line: s.line,
                source: s.source,
            });
        }
        if raw.sections.is_empty() {
            return Err(self.err(&track_at, "has no <section>: expected at least one section".into()));
        }
        if raw.sections.len() > super::MAX_SECTIONS {
            return Err(self.err(
                &track_at,
                format!("has {} sections: expected at most {}", raw.sections.len(), super::MAX_SECTIONS),
            ));
        }
        let mut sections = Vec::with_capacity(raw.sections.len());
        for (i, s) in raw.sections.into_iter().enumerate() {
            let name = |id: &str| stations.iter().find(|st| st.id == id).map(|st| st.name.clone());
            let label = match (name(&s.from), name(&s.to)) {
                (Some(a), Some(b)) => format!("section {} ({a} → {b})", i),
                _ => format!("section {} ({} → {})", i, s.from, s.to),
            };
            let at = At { line: self.lines.sections.get(i).copied().unwrap_or(track_at.line), element: label };
            for (attr, id) in [("from", &s.from), ("to", &s.to)] {
                if name(id).is_none() {
                    return Err(self
                        .err(&at, format!("attribute {attr} = {id:?}: expected the id of a <station> in <stations>")));
                }
            }
            if s.from == s.to {
                return Err(
                    self.err(&at, format!("runs from station {:?} to itself: expected two different stations", s.from))
                );
            }
            // The sections form one chain: each starts where the one before it ends.
            if let Some(previous) = sections.last().map(|p: &Section| p.to.clone())
                && s.from != previous
            {
                return Err(self.err(
                    &at,
                    format!(
                        "attribute from = {:?}: expected {previous:?}, where section {} ends (the sections form one chain)",
                        s.from,
                        i - 1
                    ),
                ));
            }
            let section = self.section(&at, i, s)?;
            sections.push(section);
        }
        let provenance = raw.provenance.unwrap_or_default();
        Ok(Track {
            id: raw.id,
            name: raw.name,
            provenance: Provenance {
                created_by: provenance.created_by,
                created: provenance.created,
                license: provenance.license,
                sources: provenance
                    .sources
                    .into_iter()
                    .map(|s| SourceRef { id: s.id, description: s.description })
                    .collect(),
                notes: provenance.notes,
            },
            stations,
            sections,
        })
    }

    fn section(&self, at: &At, index: usize, s: RawSection) -> Result<Section, TrackError> {
        let stationary = self.required(at, "stationary_time_s", &s.stationary_time_s, "a time ≥ 0 s")?;
        let track_time = self.number(at, "track_time_s", &s.track_time_s)?;
        if s.subsections.is_empty() {
            return Err(self.err(at, "has no <subsection>: expected at least one subsection".into()));
        }
        let mut subsections = Vec::with_capacity(s.subsections.len());
        for (j, sub) in s.subsections.into_iter().enumerate() {
            let sub_at = At {
                line: self.lines.subsections.get(index).and_then(|l| l.get(j)).copied().unwrap_or(at.line),
                element: format!("{}, subsection {}", at.element, j),
            };
            subsections.push(self.subsection(&sub_at, sub)?);
        }
        let length: f64 = subsections.iter().map(|s: &Subsection| s.length_m).sum();
        if length > super::MAX_SECTION_LENGTH_M {
            return Err(self.err(
                at,
                format!(
                    "is {length:.0} m long: expected at most {:.0} m (a day's run; longer would not fit a run's memory)",
                    super::MAX_SECTION_LENGTH_M
                ),
            ));
        }
        Ok(Section {
            stationary_time_s: stationary,
            stationary_power_supply_kw: self.power(at, "stationary_power_supply_kw", &s.stationary_power_supply_kw)?,
            track_time_s: track_time,
            destination_power_supply_kw: self.power(
                at,
                "destination_power_supply_kw",
                &s.destination_power_supply_kw,
            )?,
            reversal: self.flag(at, "reversal", &s.reversal)?,
            from: s.from,
            to: s.to,
            subsections,
            source: s.source,
        })
    }

    fn subsection(&self, at: &At, s: RawSubsection) -> Result<Subsection, TrackError> {
        let length = self.required(at, "length_m", &s.length_m, "a length > 0 m")?;
        let speed = self.required(at, "max_speed_kmh", &s.max_speed_kmh, "a speed limit > 0 km/h")?;
        // The rise is the gradient's definition (required, as in track.xsd); the inclination is
        // informative, for readers of the file: kept as written, never driven on. A stated
        // inclination that contradicts the rise is therefore accepted, as the schema accepts it.
        let dh = self.required(
            at,
            "altitude_difference_m",
            &s.altitude_difference_m,
            "the subsection's rise in m (< 0 falling)",
        )?;
        let stated = self.number(at, "inclination_permille", &s.inclination_permille)?;
        let implied = dh / length * 1000.0;
        if let Some(incl) = stated.filter(|i| i.abs() > 100.0) {
            return Err(self.err(
                at,
                format!("attribute inclination_permille = {incl}: expected −100 … 100 ‰ for adhesion railways"),
            ));
        }
        let incl = stated.unwrap_or(implied);
        if implied.abs() > 100.0 {
            return Err(self.err(
                at,
                format!(
                    "attribute altitude_difference_m = {dh} over length_m = {length} is {implied:.1} ‰: \
                     expected −100 … 100 ‰ for adhesion railways"
                ),
            ));
        }
        let supply_type = match s.power_supply_type.as_deref().map(str::trim) {
            None => SupplyType::None,
            Some(code) => code.parse::<u8>().ok().and_then(SupplyType::from_code).ok_or_else(|| {
                self.err(
                    at,
                    format!(
                        "attribute power_supply_type = {code:?}: expected 0 (none), 1 (overhead line) or 2 (third rail)"
                    ),
                )
            })?,
        };
        let power = self.power(at, "power_supply_kw", &s.power_supply_kw)?;
        if supply_type == SupplyType::None && power.is_some_and(|p| p > 0.0) {
            return Err(self.err(
                at,
                format!(
                    "attribute power_supply_kw = {} with power_supply_type 0: expected \"N/A\" on a subsection without supply",
                    power.unwrap_or_default()
                ),
            ));
        }
        let radius = self.number(at, "curve_radius_m", &s.curve_radius_m)?;
        let voltage = self.number(at, "voltage_v", &s.voltage_v)?;
        let frequency = self.number(at, "frequency_hz", &s.frequency_hz)?;
        Ok(Subsection {
            length_m: length,
            altitude_difference_m: dh,
            inclination_permille: incl,
            max_speed_kmh: speed,
            supply_type,
            power_supply_kw: power,
            voltage_v: voltage,
            frequency_hz: frequency,
            curve_radius_m: radius,
            tunnel: self.flag(at, "tunnel", &s.tunnel)?,
            source: s.source,
        })
    }
}

fn num(v: f64) -> String {
    // Rust's Display for f64 prints the shortest text that parses back to the same value.
    format!("{v}")
}

fn opt_num(v: Option<f64>) -> Option<String> {
    v.map(num)
}

fn power_text(v: Option<f64>) -> Option<String> {
    Some(v.map_or_else(|| NOT_AVAILABLE.to_string(), num))
}

/// Serialise a track as XML (UTF-8, with declaration).
pub fn write_track_string(track: &Track) -> String {
    let raw = RawTrack {
        format_version: Some(FORMAT_VERSION.into()),
        id: track.id.clone(),
        name: track.name.clone(),
        provenance: Some(RawProvenance {
            created_by: track.provenance.created_by.clone(),
            created: track.provenance.created.clone(),
            license: track.provenance.license.clone(),
            sources: track
                .provenance
                .sources
                .iter()
                .map(|s| RawSource { id: s.id.clone(), description: s.description.clone() })
                .collect(),
            notes: track.provenance.notes.clone(),
        }),
        stations: RawStations {
            stations: track
                .stations
                .iter()
                .map(|s| RawStation {
                    id: s.id.clone(),
                    name: s.name.clone(),
                    ds100: s.ds100.clone(),
                    eva: s.eva.clone(),
                    lat_deg: opt_num(s.lat_deg),
                    lon_deg: opt_num(s.lon_deg),
                    elevation_m: opt_num(s.elevation_m),
                    km: opt_num(s.km),
                    line: s.line.clone(),
                    source: s.source.clone(),
                })
                .collect(),
        },
        sections: track
            .sections
            .iter()
            .map(|s| RawSection {
                from: s.from.clone(),
                to: s.to.clone(),
                stationary_time_s: Some(num(s.stationary_time_s)),
                stationary_power_supply_kw: power_text(s.stationary_power_supply_kw),
                track_time_s: opt_num(s.track_time_s),
                destination_power_supply_kw: power_text(s.destination_power_supply_kw),
                reversal: s.reversal.then(|| "true".into()),
                source: s.source.clone(),
                subsections: s
                    .subsections
                    .iter()
                    .map(|u| RawSubsection {
                        length_m: Some(num(u.length_m)),
                        altitude_difference_m: Some(num(u.altitude_difference_m)),
                        inclination_permille: Some(num(u.inclination_permille)),
                        max_speed_kmh: Some(num(u.max_speed_kmh)),
                        power_supply_type: Some(u.supply_type.code().to_string()),
                        power_supply_kw: power_text(u.power_supply_kw),
                        voltage_v: opt_num(u.voltage_v),
                        frequency_hz: opt_num(u.frequency_hz),
                        curve_radius_m: opt_num(u.curve_radius_m),
                        tunnel: u.tunnel.then(|| "true".into()),
                        source: u.source.clone(),
                    })
                    .collect(),
            })
            .collect(),
    };
    let mut body = String::new();
    let mut ser = quick_xml::se::Serializer::new(&mut body);
    ser.indent(' ', 2);
    raw.serialize(ser).expect("serialising owned strings into a String cannot fail");
    format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n")
}

/// Write a track file atomically: to a temporary file beside it, then renamed.
pub fn write_track(track: &Track, path: &Path) -> std::io::Result<()> {
    crate::atomic::write(path, write_track_string(track).as_bytes())
}

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};

    use quick_xml::events::Event;

    use super::{SCHEMA_ELEMENTS, schema_attributes};

    /// Every element of track.xsd with its attributes (name → required), read from the schema
    /// itself: an attribute belongs to the innermost `xs:element` open around it.
    fn xsd_attributes() -> BTreeMap<String, BTreeMap<String, bool>> {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/schema/track.xsd");
        let text = std::fs::read_to_string(&path).expect("data/schema/track.xsd");
        let mut reader = quick_xml::Reader::from_str(&text);
        let mut open: Vec<String> = Vec::new();
        let mut out: BTreeMap<String, BTreeMap<String, bool>> = BTreeMap::new();
        let attr = |e: &quick_xml::events::BytesStart, key: &str| {
            e.attributes()
                .flatten()
                .find(|a| {
                    let k: &str = a.key.as_ref();
                    k == key
                })
                .map(|a| {
                    let v: &str = a.value.as_ref();
                    v.to_string()
                })
        };
        loop {
            let event = reader.read_event().expect("track.xsd is well-formed");
            let (e, children) = match &event {
                Event::Start(e) => (e, true),
                Event::Empty(e) => (e, false),
                Event::End(e) => {
                    let n: &[u8] = e.name().0.as_ref();
                    if n == b"xs:element" {
                        open.pop();
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let n: &[u8] = e.name().0.as_ref();
            if n == b"xs:element" {
                let name = attr(e, "name").expect("every xs:element is named");
                out.entry(name.clone()).or_default();
                if children {
                    open.push(name);
                }
            } else if n == b"xs:attribute" {
                let element = open.last().expect("an attribute inside an element").clone();
                let name = attr(e, "name").expect("every xs:attribute is named");
                let required = attr(e, "use").as_deref() == Some("required");
                out.entry(element).or_default().insert(name, required);
            }
        }
        out
    }

    /// The reader's attribute lists are a copy of the schema's: they must stay the same lists.
    /// (The reader requires only what its deserialiser needs; the schema may require more,
    /// which the validator then reports with its section and subsection.)
    #[test]
    fn the_readers_attribute_lists_are_the_schemas() {
        let xsd = xsd_attributes();
        let elements: BTreeSet<&str> = xsd.keys().map(String::as_str).collect();
        assert_eq!(elements, SCHEMA_ELEMENTS.into_iter().collect::<BTreeSet<_>>(), "the schema's elements");
        for (element, attributes) in &xsd {
            let (allowed, required) = schema_attributes(element).expect("an element of the schema");
            let names: BTreeSet<&str> = attributes.keys().map(String::as_str).collect();
            assert_eq!(allowed.iter().copied().collect::<BTreeSet<_>>(), names, "attributes of <{element}>");
            for r in required {
                assert_eq!(attributes.get(*r), Some(&true), "<{element}> {r}: the reader requires it, the schema must");
            }
        }
    }
}
