//! The OSM stage of track generation: rail ways, stations and train routes from a PBF
//! extract, decoded in parallel (osmpbf `par_map_reduce`), into a [`RailNetwork`].
//!
//! Two passes: the first keeps the rail ways (by `railway=*` kind, with usage and service
//! filters), the stops (stations, halts, stop positions) and the `route=train` relations; the
//! second keeps the coordinates of the nodes those ways use. Tags are parsed into typed
//! attributes: `maxspeed` with `:forward`/`:backward` and mph, `electrified` with every
//! `voltage` / `frequency` value, tunnels and bridges, `railway:preferred_direction`.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

use anyhow::Context;
use osmpbf::{Element, ElementReader, RelMemberType};

/// What to keep.
#[derive(Debug, Clone)]
pub struct OsmFilter {
    /// `railway=*` values taken as track (rail; light_rail, narrow_gauge by configuration).
    pub kinds: Vec<String>,
    /// `service=*` values left out (yards and spurs by default; crossovers and sidings stay,
    /// trains change tracks over them).
    pub excluded_service: Vec<String>,
    /// `usage=*` values left out (e.g. tourism, military).
    pub excluded_usage: Vec<String>,
}

impl Default for OsmFilter {
    fn default() -> OsmFilter {
        OsmFilter {
            kinds: vec!["rail".into()],
            excluded_service: ["yard", "spur"].map(String::from).to_vec(),
            excluded_usage: ["military", "tourism", "test"].map(String::from).to_vec(),
        }
    }
}

/// The supply of a way (`electrified`, `voltage`, `frequency`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Electrification {
    /// The `electrified` tag as OSM has it; `None` when absent (then a default must be taken,
    /// and the quality report says so).
    pub tag: Option<String>,
    /// 0 none, 1 overhead line (`contact_line`), 2 third rail (`rail`, `4th_rail`).
    pub supply_type: u8,
    pub voltages_v: Vec<f64>,
    pub frequencies_hz: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RailWay {
    pub id: i64,
    pub kind: String,
    pub nodes: Vec<i64>,
    pub maxspeed_forward_kmh: Option<f64>,
    pub maxspeed_backward_kmh: Option<f64>,
    /// The plain `maxspeed` tag as OSM has it (the directional ones are parsed above).
    pub maxspeed_tag: Option<String>,
    pub electrification: Electrification,
    pub tunnel: bool,
    pub bridge: bool,
    pub usage: Option<String>,
    pub service: Option<String>,
    /// `railway:preferred_direction`: forward, backward or both.
    pub preferred_direction: Option<String>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stop {
    pub id: i64,
    pub name: Option<String>,
    /// station, halt or stop_position (from `railway=*` or `public_transport=stop_position`).
    pub kind: String,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub uic_ref: Option<String>,
    /// `railway:ref`: the DS100 code in Germany.
    pub ds100: Option<String>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainRoute {
    pub id: i64,
    pub name: Option<String>,
    pub reference: Option<String>,
    /// Stop members (nodes with a `stop*` role), in relation order.
    pub stops: Vec<i64>,
    /// Way members, in relation order.
    pub ways: Vec<i64>,
}

/// What the OSM stage hands to routing.
#[derive(Debug, Clone, Default)]
pub struct RailNetwork {
    pub ways: Vec<RailWay>,
    pub stops: Vec<Stop>,
    pub routes: Vec<TrainRoute>,
    /// Coordinates (lat, lon) of every node a kept way uses.
    pub nodes: HashMap<i64, (f64, f64)>,
    /// Rail ways seen before the usage/service filters.
    pub rail_ways_seen: usize,
    /// Way nodes without coordinates: the extract was clipped there (the ways are cut at
    /// the last covered node by routing; the quality report counts them).
    pub missing_nodes: usize,
}

/// `maxspeed` text to km/h: "80", "80 mph", "80;60" (the lower), "none"/"signals" → None.
pub fn parse_maxspeed(text: &str) -> Option<f64> {
    text.split(';')
        .filter_map(|part| {
            let p = part.trim();
            let (num, mph) = match p.strip_suffix("mph") {
                Some(n) => (n.trim(), true),
                None => (p.strip_suffix("km/h").unwrap_or(p).trim(), false),
            };
            let v: f64 = num.parse().ok()?;
            (v > 0.0).then_some(if mph { v * 1.609_344 } else { v })
        })
        .reduce(f64::min)
}

fn parse_numbers(text: Option<&str>) -> Vec<f64> {
    text.map(|t| t.split(';').filter_map(|v| v.trim().parse::<f64>().ok()).collect()).unwrap_or_default()
}

fn parse_electrification(tags: &BTreeMap<String, String>) -> Electrification {
    let get = |k: &str| tags.get(k).map(String::as_str);
    let supply_type = match get("electrified") {
        Some("contact_line") | Some("yes") => 1,
        Some("rail") | Some("4th_rail") | Some("ground-level_power_supply") => 2,
        Some(other) if other.contains("contact_line") => 1,
        Some(other) if other.contains("rail") => 2,
        _ => 0,
    };
    Electrification {
        tag: get("electrified").map(str::to_string),
        supply_type,
        voltages_v: if supply_type > 0 { parse_numbers(get("voltage")) } else { vec![] },
        frequencies_hz: if supply_type > 0 { parse_numbers(get("frequency")) } else { vec![] },
    }
}

fn way_from(id: i64, kind: &str, nodes: Vec<i64>, tags: &BTreeMap<String, String>) -> RailWay {
    let get = |k: &str| tags.get(k).map(String::as_str);
    let both = get("maxspeed").and_then(parse_maxspeed);
    RailWay {
        id,
        kind: kind.to_string(),
        nodes,
        maxspeed_forward_kmh: get("maxspeed:forward").and_then(parse_maxspeed).or(both),
        maxspeed_backward_kmh: get("maxspeed:backward").and_then(parse_maxspeed).or(both),
        maxspeed_tag: get("maxspeed").map(str::to_string),
        electrification: parse_electrification(tags),
        tunnel: get("tunnel").is_some_and(|v| v != "no"),
        bridge: get("bridge").is_some_and(|v| v != "no"),
        usage: get("usage").map(str::to_string),
        service: get("service").map(str::to_string),
        preferred_direction: get("railway:preferred_direction").map(str::to_string),
    }
}

fn stop_kind(tags: &BTreeMap<String, String>) -> Option<String> {
    match tags.get("railway").map(String::as_str) {
        Some(k @ ("station" | "halt" | "stop")) => Some(if k == "stop" { "stop_position".into() } else { k.into() }),
        _ if tags.get("public_transport").map(String::as_str) == Some("stop_position")
            && tags.get("train").map(String::as_str) == Some("yes") =>
        {
            Some("stop_position".into())
        }
        _ => None,
    }
}

#[derive(Default)]
struct Pass1 {
    ways: Vec<RailWay>,
    stops: Vec<Stop>,
    routes: Vec<TrainRoute>,
    rail_ways_seen: usize,
    elements: u64,
}

impl Pass1 {
    fn merge(mut self, o: Pass1) -> Pass1 {
        self.ways.extend(o.ways);
        self.stops.extend(o.stops);
        self.routes.extend(o.routes);
        self.rail_ways_seen += o.rail_ways_seen;
        self.elements += o.elements;
        self
    }
}

fn tag_map<'a>(tags: impl Iterator<Item = (&'a str, &'a str)>) -> BTreeMap<String, String> {
    tags.map(|(k, v)| (k.to_string(), v.to_string())).collect()
}

/// Read `path` into a rail network.
pub fn read_network(path: &Path, filter: &OsmFilter) -> anyhow::Result<RailNetwork> {
    let open = || ElementReader::from_path(path).with_context(|| format!("osm: opening {}", path.display()));
    let kinds: HashSet<&str> = filter.kinds.iter().map(String::as_str).collect();
    let pass1 = open()?
        .par_map_reduce(
            |element| {
                let mut out = Pass1 { elements: 1, ..Default::default() };
                let mut stop = |id: i64, lat: f64, lon: f64, tags: BTreeMap<String, String>| {
                    if let Some(kind) = stop_kind(&tags) {
                        out.stops.push(Stop {
                            id,
                            name: tags.get("name").cloned(),
                            kind,
                            lat_deg: lat,
                            lon_deg: lon,
                            uic_ref: tags.get("uic_ref").cloned(),
                            ds100: tags.get("railway:ref").cloned(),
                        });
                    }
                };
                // Tags are copied into a map only for the elements that can matter: most nodes
                // carry no `railway` / `public_transport` key, most ways are not railways.
                let stop_key = |k: &str| k == "railway" || k == "public_transport";
                match element {
                    Element::Node(n) if n.tags().any(|(k, _)| stop_key(k)) => {
                        stop(n.id(), n.lat(), n.lon(), tag_map(n.tags()))
                    }
                    Element::DenseNode(n) if n.tags().any(|(k, _)| stop_key(k)) => {
                        stop(n.id(), n.lat(), n.lon(), tag_map(n.tags()))
                    }
                    Element::Node(_) | Element::DenseNode(_) => {}
                    Element::Way(w) if w.tags().any(|(k, v)| k == "railway" && kinds.contains(v)) => {
                        let tags = tag_map(w.tags());
                        if let Some(kind) = tags.get("railway").filter(|k| kinds.contains(k.as_str())) {
                            out.rail_ways_seen += 1;
                            let service_ok = !tags.get("service").is_some_and(|s| filter.excluded_service.contains(s));
                            let usage_ok = !tags.get("usage").is_some_and(|u| filter.excluded_usage.contains(u));
                            if service_ok && usage_ok {
                                out.ways.push(way_from(w.id(), kind, w.refs().collect(), &tags));
                            }
                        }
                    }
                    Element::Way(_) => {}
                    Element::Relation(r) if r.tags().any(|(k, v)| k == "route" && v == "train") => {
                        let tags = tag_map(r.tags());
                        if tags.get("type").map(String::as_str) == Some("route")
                            && tags.get("route").map(String::as_str) == Some("train")
                        {
                            let mut route = TrainRoute {
                                id: r.id(),
                                name: tags.get("name").cloned(),
                                reference: tags.get("ref").cloned(),
                                ..Default::default()
                            };
                            for m in r.members() {
                                let role = m.role().unwrap_or("");
                                match m.member_type {
                                    RelMemberType::Node if role.starts_with("stop") => route.stops.push(m.member_id),
                                    RelMemberType::Way
                                        if role.is_empty() || role == "forward" || role == "backward" =>
                                    {
                                        route.ways.push(m.member_id)
                                    }
                                    _ => {}
                                }
                            }
                            out.routes.push(route);
                        }
                    }
                    Element::Relation(_) => {}
                }
                out
            },
            Pass1::default,
            Pass1::merge,
        )
        .with_context(|| format!("osm: decoding {} (is it a complete, uncompressed-or-zlib PBF?)", path.display()))?;
    let wanted: HashSet<i64> = pass1.ways.iter().flat_map(|w| w.nodes.iter().copied()).collect();
    // Collected as a list (cheap to concatenate across threads), then indexed once at its size.
    let found = open()?
        .par_map_reduce(
            |element| match element {
                Element::Node(n) if wanted.contains(&n.id()) => vec![(n.id(), (n.lat(), n.lon()))],
                Element::DenseNode(n) if wanted.contains(&n.id()) => vec![(n.id(), (n.lat(), n.lon()))],
                _ => Vec::new(),
            },
            Vec::new,
            |mut a, mut b| {
                if a.len() < b.len() {
                    std::mem::swap(&mut a, &mut b);
                }
                a.extend(b);
                a
            },
        )
        .with_context(|| format!("osm: decoding nodes of {}", path.display()))?;
    let mut nodes = HashMap::with_capacity(found.len());
    nodes.extend(found);
    // Deterministic order whatever the decoding threads did.
    let missing_nodes = wanted.iter().filter(|n| !nodes.contains_key(n)).count();
    let mut net = RailNetwork {
        ways: pass1.ways,
        stops: pass1.stops,
        routes: pass1.routes,
        nodes,
        rail_ways_seen: pass1.rail_ways_seen,
        missing_nodes,
    };
    net.ways.sort_by_key(|w| w.id);
    net.stops.sort_by_key(|s| s.id);
    net.routes.sort_by_key(|r| r.id);
    if net.ways.is_empty() {
        anyhow::bail!(
            "osm: {} has no railway={} ways: the region has no rail, or the extract is filtered",
            path.display(),
            filter.kinds.join("/")
        );
    }
    Ok(net)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maxspeed_forms() {
        assert_eq!(parse_maxspeed("80"), Some(80.0));
        assert_eq!(parse_maxspeed("100;80"), Some(80.0));
        assert!((parse_maxspeed("50 mph").unwrap() - 80.467).abs() < 1e-3);
        assert_eq!(parse_maxspeed("120 km/h"), Some(120.0));
        assert_eq!(parse_maxspeed("none"), None);
        assert_eq!(parse_maxspeed("signals"), None);
    }

    #[test]
    fn electrification_keeps_every_value() {
        let tags: BTreeMap<String, String> =
            [("electrified", "contact_line"), ("voltage", "15000;25000"), ("frequency", "16.7;50")]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
        let e = parse_electrification(&tags);
        assert_eq!((e.supply_type, e.voltages_v, e.frequencies_hz), (1, vec![15000.0, 25000.0], vec![16.7, 50.0]));
        let rail: BTreeMap<String, String> = [("electrified".to_string(), "rail".to_string())].into();
        assert_eq!(parse_electrification(&rail).supply_type, 2);
    }

    use super::super::sample_data as sample;

    /// The counts `../shared/data/README.md` gives for its extracts, found independently.
    #[test]
    fn the_sample_extracts_read_as_their_readme_describes() {
        let every_rail = OsmFilter { excluded_service: vec![], excluded_usage: vec![], ..Default::default() };
        for (file, ways, with_maxspeed, electrified, stations, relations) in
            [("osm/lauf-200115.osm.pbf", 66, 38, 65, 4, 29), ("osm/heidelberg.test.pbf", 330, 179, 318, 28, 52)]
        {
            let Some(path) = sample(file) else { continue };
            let net = read_network(&path, &every_rail).unwrap();
            assert_eq!(net.rail_ways_seen, ways, "{file}: rail ways");
            assert_eq!(net.ways.len(), ways);
            let maxspeed = net.ways.iter().filter(|w| w.maxspeed_tag.is_some()).count();
            // The README's counts come from another tool: within one or two ways.
            assert!(
                maxspeed.abs_diff(with_maxspeed) <= 2,
                "{file}: {maxspeed} ways with a maxspeed tag, README {with_maxspeed}"
            );
            let directional = net.ways.iter().filter(|w| w.maxspeed_forward_kmh.is_some()).count();
            assert!(directional >= maxspeed, "{file}: :forward adds to the plain tag");
            // The README counts the ways that carry an `electrified` tag (also "no").
            let tagged = net.ways.iter().filter(|w| w.electrification.tag.is_some()).count();
            assert!(
                tagged.abs_diff(electrified) <= 2,
                "{file}: {tagged} ways with an electrified tag, README {electrified}"
            );
            let wired = net.ways.iter().filter(|w| w.electrification.supply_type == 1).count();
            println!(
                "{file}: {} rail ways, {maxspeed} with maxspeed, {wired} of {tagged} tagged ways under the wire, {} train routes, {} nodes outside",
                net.ways.len(),
                net.routes.len(),
                net.missing_nodes
            );
            assert!(wired > 0 && wired <= tagged);
            let named_stations = net.stops.iter().filter(|s| s.kind == "station" || s.kind == "halt").count();
            assert!(
                named_stations.abs_diff(stations) <= 2,
                "{file}: {named_stations} stations and halts, README {stations}"
            );
            assert!(
                net.routes.len() <= relations && net.routes.len() >= relations / 2,
                "{file}: {} train routes",
                net.routes.len()
            );
            // Extracts are clipped: a few way nodes lie outside; the rest have coordinates.
            let used: HashSet<i64> = net.ways.iter().flat_map(|w| w.nodes.iter().copied()).collect();
            assert_eq!(net.missing_nodes, used.iter().filter(|n| !net.nodes.contains_key(n)).count());
            assert!(
                net.nodes.len() as f64 >= 0.8 * used.len() as f64,
                "{file}: {} of {} nodes",
                net.nodes.len(),
                used.len()
            );
            // The German network: 15 kV 16.7 Hz overhead.
            assert!(
                net.ways.iter().filter(|w| w.electrification.supply_type == 1).all(|w| w
                    .electrification
                    .voltages_v
                    .is_empty()
                    || w.electrification.voltages_v.contains(&15000.0))
            );
        }
    }

    #[test]
    fn a_truncated_pbf_is_a_clear_error() {
        let Some(path) = sample("osm/lauf-200115.osm.pbf") else { return };
        let bytes = std::fs::read(&path).unwrap();
        let dir = std::env::temp_dir().join(format!("torpa-osm-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cut = dir.join("cut.osm.pbf");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let e = read_network(&cut, &OsmFilter::default()).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("osm: decoding") && msg.contains("cut.osm.pbf"), "{msg}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
