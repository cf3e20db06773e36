//! The sectioned track: what every stage of torpa reads and writes.
//!
//! A [`Track`] is an ordered list of [`Section`]s, station to station, each made of
//! [`Subsection`]s of constant speed limit, gradient and power supply — the attributes of
//! the paper's Table 2. The types hold the numbers exactly as the XML file states them, in
//! the file's units (the field names carry the unit), so that a write → read round trip is
//! lossless. The simulation compiles them into SI profiles (`crate::profile`).

mod xml;

pub use xml::{read_track, read_track_str, write_track, write_track_string};

/// Kind of wayside power supply of a subsection (paper, Table 2: 0 none, 1 overhead, 2 third rail).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SupplyType {
    #[default]
    None = 0,
    Overhead = 1,
    ThirdRail = 2,
}

impl SupplyType {
    pub fn from_code(code: u8) -> Option<SupplyType> {
        match code {
            0 => Some(SupplyType::None),
            1 => Some(SupplyType::Overhead),
            2 => Some(SupplyType::ThirdRail),
            _ => None,
        }
    }
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// A station, halt or other stopping point.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Station {
    /// Local id, referenced by sections (`from`/`to`). DS100 where known.
    pub id: String,
    pub name: String,
    /// DB operating-point code (Ril 100 / DS100), where known.
    pub ds100: Option<String>,
    /// UIC / EVA station number, where known.
    pub eva: Option<String>,
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
    pub elevation_m: Option<f64>,
    /// Line kilometre of the station on the line named by `line`.
    pub km: Option<f64>,
    pub line: Option<String>,
    pub source: Option<String>,
}

/// One stretch of constant attributes inside a section.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Subsection {
    pub length_m: f64,
    /// Altitude at the end minus altitude at the start.
    pub altitude_difference_m: f64,
    /// Mean inclination, positive uphill in the direction of travel, in ‰.
    pub inclination_permille: f64,
    pub max_speed_kmh: f64,
    pub supply_type: SupplyType,
    /// Power the wayside supply can deliver to the train; `None` is the paper's "N/A".
    pub power_supply_kw: Option<f64>,
    pub voltage_v: Option<f64>,
    /// Supply frequency; 0 for DC.
    pub frequency_hz: Option<f64>,
    /// The equivalent curve radius: Röckl's law at it gives the subsection's mean curve
    /// resistance (`length × r(R)` is the curve work over it); `None` for straight track or
    /// unknown. A constant curve's equivalent radius is its radius.
    pub curve_radius_m: Option<f64>,
    pub tunnel: bool,
    pub source: Option<String>,
}

/// Station to station (paper, Table 2, section attributes).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Section {
    /// Station id of the start station.
    pub from: String,
    /// Station id of the destination station.
    pub to: String,
    /// Time standing in the start station before departure.
    pub stationary_time_s: f64,
    /// Power available to charge during the stationary time; `None` is "N/A".
    pub stationary_power_supply_kw: Option<f64>,
    /// Departure at the start to arrival at the destination, from the timetable; `None` when no
    /// timetable is known (minimum-time runs only).
    pub track_time_s: Option<f64>,
    /// Power available at the destination station; `None` is "N/A".
    pub destination_power_supply_kw: Option<f64>,
    /// The train reverses its direction in the start station.
    pub reversal: bool,
    pub subsections: Vec<Subsection>,
    pub source: Option<String>,
}

impl Section {
    pub fn length_m(&self) -> f64 {
        self.subsections.iter().map(|s| s.length_m).sum()
    }
}

/// Where the track's data came from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Provenance {
    pub created_by: Option<String>,
    pub created: Option<String>,
    pub license: Option<String>,
    pub sources: Vec<SourceRef>,
    pub notes: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct SourceRef {
    pub id: String,
    pub description: String,
}

/// A whole track: stations and the ordered sections between them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Track {
    pub id: String,
    pub name: String,
    pub provenance: Provenance,
    pub stations: Vec<Station>,
    pub sections: Vec<Section>,
}

impl Track {
    pub fn length_m(&self) -> f64 {
        self.sections.iter().map(Section::length_m).sum()
    }

    pub fn station(&self, id: &str) -> Option<&Station> {
        self.stations.iter().find(|s| s.id == id)
    }

    /// "Ulm Hbf → Neu-Ulm" for section `index`, for messages and reports.
    pub fn section_label(&self, index: usize) -> String {
        let name = |id: &str| self.station(id).map_or(id.to_string(), |s| s.name.clone());
        match self.sections.get(index) {
            Some(s) => format!("{} → {}", name(&s.from), name(&s.to)),
            None => format!("section {index}"),
        }
    }
}

/// Why a track file cannot be used: names the file, the line and element, the attribute, the
/// value found and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {element}: {message}")]
pub struct TrackError {
    pub file: String,
    /// 1-based line of the element's start tag (0 when the file could not be read at all).
    pub line: usize,
    /// e.g. `section 3 (Senden → Vöhringen), subsection 2`.
    pub element: String,
    pub message: String,
}

/// A track id that is safe as one path component (results go to `…/track=<id>/`): ASCII
/// letters, digits, '.', '_' and '-', beginning with a letter or digit, 1–128 characters — so
/// never empty, never "." or "..", never a separator.
pub fn is_path_safe_id(id: &str) -> bool {
    let mut chars = id.chars();
    id.len() <= 128 && chars.next().is_some_and(|c| c.is_ascii_alphanumeric()) && chars.all(is_path_safe_char)
}

fn is_path_safe_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')
}

/// `text` with every character an id may not hold replaced by '-' (for ids made from
/// others' names, such as GTFS route ids).
pub fn path_safe(text: &str) -> String {
    text.chars().map(|c| if is_path_safe_char(c) { c } else { '-' }).collect()
}

/// The admissible range of a number in a track file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub key: &'static str,
    pub low: f64,
    /// `low` itself is outside (a length must be > 0).
    pub low_open: bool,
    pub high: f64,
    pub unit: &'static str,
    /// Why these bounds: what a railway line has, and what keeps a run's memory bounded.
    pub why: &'static str,
}

impl Range {
    pub fn contains(&self, v: f64) -> bool {
        (if self.low_open { v > self.low } else { v >= self.low }) && v <= self.high
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let open = if self.low_open { "(" } else { "[" };
        write!(f, "a value in {open}{}, {}] {} ({})", self.low, self.high, self.unit, self.why)
    }
}

/// The range of the track file's key `key` (one of [`RANGES`]).
pub fn range(key: &str) -> &'static Range {
    RANGES.iter().find(|r| r.key == key).unwrap_or_else(|| panic!("no range for {key}"))
}

/// Every number a track file states, with its admissible range, checked when a track is read
/// (the README's "Input limits" lists them). [E] estimates unless a source is named.
pub const RANGES: [Range; 11] = [
    Range { key: "stationary_time_s", low: 0.0, low_open: false, high: 86_400.0, unit: "s", why: "at most a day [E]" },
    Range { key: "track_time_s", low: 0.0, low_open: true, high: 86_400.0, unit: "s", why: "at most a day [E]" },
    Range {
        key: "length_m",
        low: 0.0,
        low_open: true,
        high: 100_000.0,
        unit: "m",
        why: "a subsection of at most 100 km: no plain line runs longer without a change of limit, supply or gradient [E]",
    },
    Range {
        key: "max_speed_kmh",
        low: 5.0,
        low_open: false,
        high: 600.0,
        unit: "km/h",
        why: "shunting runs at 5 km/h, the lowest line speeds are 10-20 km/h [E]; the wheel-rail record is 574.8 km/h [S]",
    },
    Range {
        key: "altitude_difference_m",
        low: -10_000.0,
        low_open: false,
        high: 10_000.0,
        unit: "m",
        why: "within the 100 ‰ of a 100 km subsection",
    },
    Range {
        key: "curve_radius_m",
        low: 50.0,
        low_open: false,
        high: 1.0e7,
        unit: "m",
        why: "Röckl's curve resistance holds above 30 m; rail lines curve down to ≈ 100 m, light rail to 50 m; straight track has none [E]",
    },
    Range {
        key: "voltage_v",
        low: 0.0,
        low_open: false,
        high: 50_000.0,
        unit: "V",
        why: "railway supplies run to 25 kV [S: EN 50163] [E: margin]",
    },
    Range {
        key: "frequency_hz",
        low: 0.0,
        low_open: false,
        high: 100.0,
        unit: "Hz",
        why: "0 (DC), 16.7 or 50 Hz [S: EN 50163]",
    },
    Range { key: "power_supply_kw", low: 0.0, low_open: false, high: 100_000.0, unit: "kW", why: "at most 100 MW [E]" },
    Range {
        key: "stationary_power_supply_kw",
        low: 0.0,
        low_open: false,
        high: 100_000.0,
        unit: "kW",
        why: "at most 100 MW [E]",
    },
    Range {
        key: "destination_power_supply_kw",
        low: 0.0,
        low_open: false,
        high: 100_000.0,
        unit: "kW",
        why: "at most 100 MW [E]",
    },
];

/// The longest section a track may have, m: a day's run at most, so that a run's envelope and
/// time series stay within memory [E].
pub const MAX_SECTION_LENGTH_M: f64 = 1_000_000.0;

/// The most sections a track may have [E: a line of 10,000 stops is none].
pub const MAX_SECTIONS: usize = 10_000;
