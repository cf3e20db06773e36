//! Station matching across sources (issue 4, item 5): a GTFS stop, an OSM station and a DB
//! station are the same place when their ids agree (an EVA number in `uic_ref` or as a GTFS
//! stop id) or when their names and positions are close enough; every match keeps its score.
//!
//! The DB station list is the `db-stations` ndjson (one JSON object per line: `id` = EVA
//! number, `ril100` = DS100 code, `name`, `location`).

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use anyhow::{Context, bail};
use serde::Serialize;

use super::geom::{PointIndex, distance_m};

/// One station of the DB list.
#[derive(Debug, Clone, PartialEq)]
pub struct DbStation {
    /// EVA number.
    pub eva: String,
    /// DS100 (RIL 100) code.
    pub ds100: Option<String>,
    pub name: String,
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// How two stations were found to be the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MatchedBy {
    /// The same EVA number.
    Id,
    /// Similar names, close positions.
    NameAndDistance,
}

/// A match with its score (1 for an id match; see [`match_score`] otherwise).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Match {
    /// Index of the matched station in the list searched.
    #[serde(skip)]
    pub index: usize,
    pub score: f64,
    pub distance_m: f64,
    pub by: MatchedBy,
}

/// Candidates farther than this are never the same station, m (estimate: the largest German
/// stations span ~700 m; a GTFS station point may sit at the building, OSM at the platforms).
pub const MATCH_RADIUS_M: f64 = 1000.0;
/// Least score for a name-and-distance match (estimate: accepts "Lauf a.d.Pegnitz Bahnhof links
/// der Pegnitz" for "Lauf (links Pegnitz)" 100 m away, refuses "Ulm Hbf" for "Neu-Ulm").
pub const MIN_SCORE: f64 = 0.3;
/// Distance at which the score halves, m (estimate).
pub const HALF_SCORE_M: f64 = 300.0;

/// Read the DB station list. A line that is not a station object, or a position off the
/// globe, is an error naming the line.
pub fn read_db_stations(path: &Path) -> anyhow::Result<Vec<DbStation>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("stations: reading {}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("stations: {} line {}: not JSON", path.display(), i + 1))?;
        let (Some(eva), Some(name)) = (v["id"].as_str(), v["name"].as_str()) else {
            bail!("stations: {} line {}: expected a station with \"id\" and \"name\"", path.display(), i + 1);
        };
        // Stations without a position cannot be matched by distance; an id match needs none.
        let (lat, lon) = (v["location"]["latitude"].as_f64(), v["location"]["longitude"].as_f64());
        for (what, value, limit) in [("latitude", lat, 90.0), ("longitude", lon, 180.0)] {
            if let Some(x) = value
                && !(-limit..=limit).contains(&x)
            {
                bail!(
                    "stations: {} line {} ({name}): {what} {x}: expected degrees in [-{limit}, {limit}]",
                    path.display(),
                    i + 1
                );
            }
        }
        out.push(DbStation {
            eva: eva.to_string(),
            ds100: v["ril100"].as_str().map(str::to_string),
            name: name.to_string(),
            lat_deg: lat.unwrap_or(f64::NAN),
            lon_deg: lon.unwrap_or(f64::NAN),
        });
    }
    if out.is_empty() {
        bail!("stations: {} holds no station", path.display());
    }
    Ok(out)
}

/// A station name normalised for matching across sources: lower case, umlauts spelt out,
/// "Hbf" as "hauptbahnhof", brackets and punctuation as spaces ("Kempten(Allgäu)Hbf" →
/// "kempten allgaeu hauptbahnhof").
pub fn normalize_name(name: &str) -> String {
    let mut s = name.to_lowercase();
    for (a, b) in [("ä", "ae"), ("ö", "oe"), ("ü", "ue"), ("ß", "ss")] {
        s = s.replace(a, b);
    }
    let spaced: String = s.chars().map(|c| if c.is_alphanumeric() { c } else { ' ' }).collect();
    // "kempten allgaeu hbf", also glued: "allgaeuhbf" → "allgaeu hbf".
    let spaced = spaced.replace("hbf", " hbf ");
    spaced
        .split_whitespace()
        .map(|w| match w {
            "hbf" => "hauptbahnhof",
            "bf" => "bahnhof",
            "str" => "strasse",
            other => other,
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Tokens that carry no identity in a German station name.
const FILLER: [&str; 9] = ["a", "d", "an", "der", "bahnhof", "station", "s", "bahn", "am"];

fn tokens(name: &str) -> BTreeSet<String> {
    let all: BTreeSet<String> = normalize_name(name).split(' ').map(str::to_string).collect();
    let meaningful: BTreeSet<String> = all.iter().filter(|t| !FILLER.contains(&t.as_str())).cloned().collect();
    if meaningful.is_empty() { all } else { meaningful }
}

/// Name similarity in 0…1: the share of the shorter name's tokens found in the other
/// (filler words like "Bahnhof", "a.d." left out), so "Lauf (links Pegnitz)" is all in
/// "Lauf a.d.Pegnitz Bahnhof links der Pegnitz".
pub fn name_similarity(a: &str, b: &str) -> f64 {
    let (ta, tb) = (tokens(a), tokens(b));
    let inter = ta.intersection(&tb).count() as f64;
    let shorter = ta.len().min(tb.len()).max(1) as f64;
    // Penalise the unmatched rest of the longer name a little, so an exact name wins.
    let longer = ta.len().max(tb.len()).max(1) as f64;
    inter / shorter * (0.8 + 0.2 * inter / longer)
}

/// Match score of two stations: name similarity, halved every [`HALF_SCORE_M`] of distance.
pub fn match_score(a: &str, b: &str, distance_m: f64) -> f64 {
    name_similarity(a, b) * (-std::f64::consts::LN_2 / HALF_SCORE_M * distance_m).exp()
}

/// Something with a name and a position that can be matched.
pub trait Place {
    fn name(&self) -> &str;
    fn position(&self) -> (f64, f64);
    /// Its EVA number, when it has one.
    fn eva(&self) -> Option<&str>;
}

impl Place for DbStation {
    fn name(&self) -> &str {
        &self.name
    }
    fn position(&self) -> (f64, f64) {
        (self.lat_deg, self.lon_deg)
    }
    fn eva(&self) -> Option<&str> {
        Some(&self.eva)
    }
}

/// Places in a `PointIndex`, for matching by name and distance.
pub struct PlaceIndex<P: Place> {
    places: Vec<P>,
    at: PointIndex,
    by_eva: HashMap<String, usize>,
}

impl<P: Place> PlaceIndex<P> {
    pub fn new(places: Vec<P>) -> PlaceIndex<P> {
        let mut by_eva = HashMap::new();
        for (i, p) in places.iter().enumerate() {
            if let Some(e) = p.eva() {
                by_eva.entry(e.to_string()).or_insert(i);
            }
        }
        let at = PointIndex::new(places.iter().map(Place::position));
        PlaceIndex { places, at, by_eva }
    }

    pub fn get(&self, i: usize) -> &P {
        &self.places[i]
    }

    /// The nearest place within `radius_m` (at most [`MATCH_RADIUS_M`]).
    pub fn nearest(&self, position: (f64, f64), radius_m: f64) -> Option<usize> {
        self.at.nearest(position, radius_m.min(MATCH_RADIUS_M))
    }

    /// The best match for a station: by EVA number when it has one in the list, else the
    /// highest-scoring place within [`MATCH_RADIUS_M`] scoring at least [`MIN_SCORE`].
    pub fn best(&self, name: &str, position: (f64, f64), eva: Option<&str>) -> Option<Match> {
        if let Some(&i) = eva.and_then(|e| self.by_eva.get(e)) {
            let p = self.places[i].position();
            let d = if p.0.is_finite() { distance_m(position, p) } else { f64::NAN };
            return Some(Match { index: i, score: 1.0, distance_m: d, by: MatchedBy::Id });
        }
        if !position.0.is_finite() || !position.1.is_finite() {
            return None;
        }
        let mut best: Option<Match> = None;
        for (i, d) in self.at.within(position, MATCH_RADIUS_M) {
            let score = match_score(name, self.places[i].name(), d);
            let better = match &best {
                None => true,
                Some(m) => score > m.score || (score == m.score && i < m.index),
            };
            if score >= MIN_SCORE && better {
                best = Some(Match { index: i, score, distance_m: d, by: MatchedBy::NameAndDistance });
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::super::sample_data as sample;
    use super::*;

    #[test]
    fn names_normalise_and_score() {
        assert_eq!(normalize_name("Kempten(Allgäu)Hbf"), "kempten allgaeu hauptbahnhof");
        assert_eq!(normalize_name("Kempten (Allgäu) Hbf"), "kempten allgaeu hauptbahnhof");
        assert!(match_score("Kempten(Allgäu)Hbf", "Kempten (Allgäu) Hauptbahnhof", 0.0) > 0.99);
        assert!((match_score("Ulm Hbf", "Ulm Hbf", HALF_SCORE_M) - 0.5).abs() < 1e-12);
        // "Ulm" is half of "Ulm Hbf" and of "Neu-Ulm": 0.5 · (0.8 + 0.2/3) ≈ 0.43 at 0 m, and
        // the two are 1.8 km apart — outside the radius anyway.
        assert!(match_score("Ulm Hbf", "Neu-Ulm", 0.0) < 0.5);
        // A HAFAS spelling and OSM's name, 100 m apart.
        let s = match_score("Lauf a.d.Pegnitz Bahnhof links der Pegnitz", "Lauf (links Pegnitz)", 100.0);
        assert!(s > MIN_SCORE && s < 1.0, "{s}");
        // Lauf West is 870 m from Lauf (links Pegnitz): one shared word is not enough there.
        assert!(match_score("Lauf West", "Lauf (links Pegnitz)", 870.0) < MIN_SCORE);
    }

    /// The 23 stations of the validation line, cut from the DB list by the data README, are
    /// found again in the full list by name and position alone, and by EVA number.
    #[test]
    fn the_validation_stations_are_found_in_the_db_list() {
        let (Some(full), Some(cut)) =
            (sample("stations/db-stations-full.ndjson"), sample("stations/ulm_oberstdorf_stations.csv"))
        else {
            return;
        };
        let db = read_db_stations(&full).unwrap();
        assert_eq!(db.len(), 5388, "the data README's count");
        let index = PlaceIndex::new(db);
        let mut rows = csv::Reader::from_path(&cut).unwrap();
        let mut n = 0;
        for r in rows.records() {
            let r = r.unwrap();
            let (eva, ds100, name) = (&r[1], &r[2], &r[3]);
            let pos: (f64, f64) = (r[4].parse().unwrap(), r[5].parse().unwrap());
            // Spelt the HAFAS way, 150 m off.
            let hafas = name.replace(" Hbf", "Hbf").replace(" (", "(");
            let off = super::super::geom::from_local_xy(pos, (0.0, 150.0));
            let m = index.best(&hafas, off, None).unwrap_or_else(|| panic!("{name} not matched"));
            let found = index.get(m.index);
            assert_eq!((found.eva.as_str(), found.ds100.as_deref()), (eva, Some(ds100)), "{name}");
            assert!((m.distance_m - 150.0).abs() < 1e-6 && m.score > 0.5 && m.by == MatchedBy::NameAndDistance);
            let by_id = index.best("anything", (0.0, 0.0), Some(eva)).unwrap();
            assert_eq!((by_id.index, by_id.score, by_id.by), (m.index, 1.0, MatchedBy::Id));
            n += 1;
        }
        assert_eq!(n, 23);
    }

    #[test]
    fn a_bad_station_line_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("torpa-stations-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.ndjson");
        std::fs::write(&p, "{\"id\":\"1\",\"name\":\"A\"}\n{\"name\":\"no id\"}\n").unwrap();
        let e = format!("{:#}", read_db_stations(&p).unwrap_err());
        assert!(e.contains("bad.ndjson line 2") && e.contains("\"id\""), "{e}");
        std::fs::write(&p, "{\"id\":\"1\",\"name\":\"A\",\"location\":{\"latitude\":491.2,\"longitude\":8.1}}\n")
            .unwrap();
        let e = format!("{:#}", read_db_stations(&p).unwrap_err());
        assert!(e.contains("bad.ndjson line 1 (A): latitude 491.2: expected degrees in [-90, 90]"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
