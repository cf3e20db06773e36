//! The OSM stage of track generation: rail ways, stations and train routes from an OSM
//! extract into a [`RailNetwork`]: PBF decoded in parallel (osmpbf blocks on rayon), or OSM
//! XML (`.osm`, `.osm.gz`, `.osm.bz2`) streamed with quick-xml; the format is told by the
//! file's first bytes.
//!
//! Two passes: the first keeps the rail ways (by `railway=*` kind, with usage and service
//! filters), the stops (stations, halts, stop positions) and the `route=train` and `route=light_rail` relations (by configuration); the
//! second keeps the coordinates of the nodes those ways use. Tags are parsed into typed
//! attributes: `maxspeed` with `:forward`/`:backward` and mph, `electrified` with every
//! `voltage` / `frequency` value, tunnels and bridges, `railway:preferred_direction`.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

use anyhow::Context;
use osmpbf::{Element, RelMemberType};

/// What to keep.
#[derive(Debug, Clone)]
pub struct OsmFilter {
    /// `railway=*` values taken as track (rail and light_rail; narrow_gauge, tram by
    /// configuration).
    pub kinds: Vec<String>,
    /// `route=*` values of the relations read as lines (train and light_rail — S-Bahn and
    /// Stadtbahn lines; tram by configuration).
    pub routes: Vec<String>,
    /// `service=*` values left out (yards and spurs by default; crossovers and sidings stay,
    /// trains change tracks over them).
    pub excluded_service: Vec<String>,
    /// `usage=*` values left out (e.g. tourism, military).
    pub excluded_usage: Vec<String>,
}

impl Default for OsmFilter {
    fn default() -> OsmFilter {
        OsmFilter {
            kinds: vec!["rail".into(), "light_rail".into()],
            routes: vec!["train".into(), "light_rail".into()],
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
    /// station, halt or stop_position (from `railway=*` — a `tram_stop` is a stop position —
    /// or `public_transport=stop_position` for trains, light rail or trams).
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
    /// Stop members, in relation order: nodes with a `stop*` role, and nodes without a role
    /// that are stops (many real relations list their stops so).
    pub stops: Vec<i64>,
    /// Way members, in relation order.
    pub ways: Vec<i64>,
    /// `interval` (the headway, "30" or "00:30") and `opening_hours`, as tagged.
    pub interval: Option<String>,
    pub opening_hours: Option<String>,
}

/// Maps and sets keyed by OSM ids, hashed with foldhash rather than std's SipHash: ids are no
/// adversary's choice, and an extract asks tens of millions of look-ups.
pub type IdMap<V> = HashMap<i64, V, foldhash::fast::RandomState>;
pub type IdSet = HashSet<i64, foldhash::fast::RandomState>;

/// What the OSM stage hands to routing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RailNetwork {
    pub ways: Vec<RailWay>,
    pub stops: Vec<Stop>,
    pub routes: Vec<TrainRoute>,
    /// Coordinates (lat, lon) of every node a kept way uses.
    pub nodes: IdMap<(f64, f64)>,
    /// Rail ways seen before the usage/service filters.
    pub rail_ways_seen: usize,
    /// Way nodes without coordinates: the extract was clipped there (the ways are cut at
    /// the last covered node by routing; the quality report counts them).
    pub missing_nodes: usize,
    /// Relations of any kind in the file.
    pub relations_seen: u64,
}

/// `maxspeed` text to km/h: "80", "80 mph", "80;60" (the lower), "none"/"signals" → None; a
/// value a track file cannot hold (below 5 or above 600 km/h: "0", a typo "1000") → None too,
/// so that the line's default applies instead of a limit no train drives.
pub fn parse_maxspeed(text: &str) -> Option<f64> {
    text.split(';')
        .filter_map(|part| {
            let p = part.trim();
            let (num, mph) = match p.strip_suffix("mph") {
                Some(n) => (n.trim(), true),
                None => (p.strip_suffix("km/h").unwrap_or(p).trim(), false),
            };
            let v: f64 = num.parse().ok()?;
            let kmh = if mph { v * 1.609_344 } else { v };
            ddm::track::range("max_speed_kmh").contains(kmh).then_some(kmh)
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

/// What kind of stop a node is, if any. Light-rail and tram-train lines stop at nodes tagged
/// for them (`light_rail=yes`, `tram=yes`, `railway=tram_stop`), not only `train=yes`; which
/// lines are read is the route filter's choice, so every rail stop is kept here.
fn stop_kind(tags: &BTreeMap<String, String>) -> Option<String> {
    let yes = |k: &str| tags.get(k).map(String::as_str) == Some("yes");
    match tags.get("railway").map(String::as_str) {
        Some(k @ ("station" | "halt")) => Some(k.into()),
        Some("stop" | "tram_stop") => Some("stop_position".into()),
        _ if tags.get("public_transport").map(String::as_str) == Some("stop_position")
            && (yes("train") || yes("light_rail") || yes("tram")) =>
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
    /// (relation, node) of node members without a role: stops only if the node is one.
    roleless: Vec<(i64, i64)>,
    rail_ways_seen: usize,
    relations_seen: u64,
    elements: u64,
    /// The ordinals of the PBF blocks that hold nodes (the second pass reads only those).
    node_blocks: Vec<usize>,
}

impl Pass1 {
    fn merge(mut self, o: Pass1) -> Pass1 {
        self.ways.extend(o.ways);
        self.stops.extend(o.stops);
        self.routes.extend(o.routes);
        self.roleless.extend(o.roleless);
        self.rail_ways_seen += o.rail_ways_seen;
        self.relations_seen += o.relations_seen;
        self.elements += o.elements;
        self.node_blocks.extend(o.node_blocks);
        self
    }
}

fn tag_map<'a>(tags: impl Iterator<Item = (&'a str, &'a str)>) -> BTreeMap<String, String> {
    tags.map(|(k, v)| (k.to_string(), v.to_string())).collect()
}

/// What an OSM file is, told by its first bytes (not its name).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OsmFormat {
    Pbf,
    Xml,
    XmlGzip,
    XmlBzip2,
}

/// The format of `path`, or an error naming the file, what its first bytes look like and
/// what was expected (an empty file, a folder, an HTML page from a failed download, …).
pub fn detect_format(path: &Path) -> anyhow::Result<OsmFormat> {
    use std::io::Read;
    if path.is_dir() {
        anyhow::bail!(
            "osm: {} is a folder: expected an OSM file (.osm.pbf, .osm, .osm.gz or .osm.bz2)",
            path.display()
        );
    }
    let mut head = Vec::with_capacity(64);
    std::fs::File::open(path)
        .with_context(|| format!("osm: opening {}", path.display()))?
        .take(64)
        .read_to_end(&mut head)
        .with_context(|| format!("osm: reading {}", path.display()))?;
    if head.is_empty() {
        anyhow::bail!(
            "osm: {} is empty (0 bytes): expected an OSM extract; a failed or interrupted download leaves such a file — fetch it again",
            path.display()
        );
    }
    let text = String::from_utf8_lossy(&head);
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if head.starts_with(&[0x1f, 0x8b]) {
        return Ok(OsmFormat::XmlGzip);
    }
    if head.starts_with(b"BZh") {
        return Ok(OsmFormat::XmlBzip2);
    }
    if trimmed.starts_with("<?xml") || trimmed.starts_with("<osm") {
        return Ok(OsmFormat::Xml);
    }
    // A PBF file begins with a 4-byte header length and the header type "OSMHeader".
    if head.len() > 13 && head[4..head.len().min(32)].windows(9).any(|w| w == b"OSMHeader") {
        return Ok(OsmFormat::Pbf);
    }
    let shown: String = trimmed.chars().take(40).map(|c| if c.is_control() { '·' } else { c }).collect();
    anyhow::bail!(
        "osm: {}: not an OSM file: it begins with {shown:?}; expected PBF (.osm.pbf), OSM XML (.osm), or OSM XML compressed \
         with gzip (.osm.gz) or bzip2 (.osm.bz2)",
        path.display()
    )
}

/// What the first pass keeps of an element; shared by the PBF and the XML readers.
struct Keep<'a> {
    filter: &'a OsmFilter,
    kinds: HashSet<&'a str>,
}

impl Keep<'_> {
    fn node(&self, out: &mut Pass1, id: i64, lat: f64, lon: f64, tags: BTreeMap<String, String>) {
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
    }

    fn way(&self, out: &mut Pass1, id: i64, refs: Vec<i64>, tags: &BTreeMap<String, String>) {
        if let Some(kind) = tags.get("railway").filter(|k| self.kinds.contains(k.as_str())) {
            out.rail_ways_seen += 1;
            let service_ok = !tags.get("service").is_some_and(|s| self.filter.excluded_service.contains(s));
            let usage_ok = !tags.get("usage").is_some_and(|u| self.filter.excluded_usage.contains(u));
            if service_ok && usage_ok {
                out.ways.push(way_from(id, kind, refs, tags));
            }
        }
    }

    /// `members`: (is a node, is a way, id, role).
    fn relation(
        &self,
        out: &mut Pass1,
        id: i64,
        members: &[(bool, bool, i64, String)],
        tags: &BTreeMap<String, String>,
    ) {
        if tags.get("type").map(String::as_str) != Some("route")
            || !tags.get("route").is_some_and(|r| self.filter.routes.contains(r))
        {
            return;
        }
        let mut route = TrainRoute {
            id,
            name: tags.get("name").cloned(),
            reference: tags.get("ref").cloned(),
            interval: tags.get("interval").cloned(),
            opening_hours: tags.get("opening_hours").cloned(),
            ..Default::default()
        };
        for (is_node, is_way, member, role) in members {
            if *is_node && role.starts_with("stop") {
                route.stops.push(*member);
            } else if *is_node && role.is_empty() {
                route.stops.push(*member);
                out.roleless.push((id, *member));
            } else if *is_way && (role.is_empty() || role == "forward" || role == "backward") {
                route.ways.push(*member);
            }
        }
        out.routes.push(route);
    }
}

/// Read `path` into a rail network: a PBF extract (decoded in parallel), or OSM XML, plain or
/// compressed with gzip or bzip2 (streamed), told apart by the file's first bytes.
pub fn read_network(path: &Path, filter: &OsmFilter) -> anyhow::Result<RailNetwork> {
    let keep = Keep { filter, kinds: filter.kinds.iter().map(String::as_str).collect() };
    let format = detect_format(path)?;
    let (pass1, nodes, missing_nodes) = match format {
        OsmFormat::Pbf => read_pbf(path, &keep)?,
        _ => read_xml(path, format, &keep)?,
    };
    let mut net = RailNetwork {
        ways: pass1.ways,
        stops: pass1.stops,
        routes: pass1.routes,
        nodes,
        rail_ways_seen: pass1.rail_ways_seen,
        missing_nodes,
        relations_seen: pass1.relations_seen,
    };
    // Deterministic order whatever the decoding threads did.
    net.ways.sort_by_key(|w| w.id);
    net.stops.sort_by_key(|s| s.id);
    net.routes.sort_by_key(|r| r.id);
    // A member without a role is a stop only if its node is one.
    let roleless: HashSet<(i64, i64)> = pass1.roleless.into_iter().collect();
    for r in &mut net.routes {
        let id = r.id;
        r.stops.retain(|n| !roleless.contains(&(id, *n)) || net.stops.binary_search_by_key(n, |s| s.id).is_ok());
    }
    if net.ways.is_empty() {
        anyhow::bail!(
            "osm: {} has no railway={} ways: the region has no rail, or the extract is filtered",
            path.display(),
            filter.kinds.join("/")
        );
    }
    if net.relations_seen == 0 {
        // An extract is sorted nodes, ways, relations: one cut short (a download broken at a
        // block boundary) reads as valid and ends before its relations.
        tracing::warn!(
            "osm: {} ends without relations: no line relations can be read from it (a rail-only extract has none; \
             a file cut short ends so — fetch it again if it should have some)",
            path.display()
        );
    }
    Ok(net)
}

/// What a reader hands back: the first pass, the wanted nodes' coordinates, and how many
/// wanted nodes the extract lacks.
type Read = (Pass1, IdMap<(f64, f64)>, usize);

fn missing(wanted: &IdSet, nodes: &IdMap<(f64, f64)>) -> usize {
    wanted.iter().filter(|n| !nodes.contains_key(n)).count()
}

/// What the first pass keeps of one element of a PBF block: tags are copied into a map only
/// for the elements that can matter (most nodes carry no `railway` / `public_transport` key,
/// most ways are not railways).
fn pass1_element(element: Element, keep: &Keep, out: &mut Pass1) {
    let stop_key = |k: &str| k == "railway" || k == "public_transport";
    out.elements += 1;
    match element {
        Element::Node(n) if n.tags().any(|(k, _)| stop_key(k)) => {
            keep.node(out, n.id(), n.lat(), n.lon(), tag_map(n.tags()))
        }
        Element::DenseNode(n) if n.tags().any(|(k, _)| stop_key(k)) => {
            keep.node(out, n.id(), n.lat(), n.lon(), tag_map(n.tags()))
        }
        Element::Way(w) if w.tags().any(|(k, v)| k == "railway" && keep.kinds.contains(v)) => {
            keep.way(out, w.id(), w.refs().collect(), &tag_map(w.tags()))
        }
        Element::Relation(r) => {
            out.relations_seen += 1;
            if r.tags().any(|(k, v)| k == "route" && keep.filter.routes.iter().any(|x| x == v)) {
                let members: Vec<(bool, bool, i64, String)> = r
                    .members()
                    .map(|m| {
                        let role = m.role().unwrap_or("").to_string();
                        (m.member_type == RelMemberType::Node, m.member_type == RelMemberType::Way, m.member_id, role)
                    })
                    .collect();
                keep.relation(out, r.id(), &members, &tag_map(r.tags()))
            }
        }
        _ => {}
    }
}

/// Decode the blocks of a PBF file in parallel (rayon, as they are read), folding each block's
/// elements into one value with `scan` (given the block's ordinal in the file), then the
/// blocks' values with `merge` (in no fixed order: the caller sorts what order matters for).
/// Blocks `decode` refuses are read past, not decoded.
fn fold_blocks<T: Send>(
    path: &Path,
    decode: impl Fn(usize) -> bool + Sync,
    scan: impl Fn(usize, &osmpbf::PrimitiveBlock, &mut T) + Sync,
    merge: impl Fn(T, T) -> T + Sync,
    empty: impl Fn() -> T + Sync,
) -> anyhow::Result<T> {
    use rayon::iter::{ParallelBridge, ParallelIterator};
    let blobs = osmpbf::BlobReader::from_path(path).with_context(|| format!("osm: opening {}", path.display()))?;
    let folded = blobs
        .enumerate()
        .filter(|(i, blob)| blob.is_err() || decode(*i))
        .par_bridge()
        .map(|(i, blob)| {
            let mut out = empty();
            if let osmpbf::BlobDecode::OsmData(block) = blob?.decode()? {
                scan(i, &block, &mut out);
            }
            Ok::<T, osmpbf::Error>(out)
        })
        .try_reduce(&empty, |a, b| Ok(merge(a, b)))?;
    Ok(folded)
}

fn read_pbf(path: &Path, keep: &Keep) -> anyhow::Result<Read> {
    // One value per block, not per element: an element's own (empty) value, merged 38 million
    // times, cost a quarter of the stage.
    let pass1 = fold_blocks(
        path,
        |_| true,
        |i, block, out: &mut Pass1| {
            if block.groups().any(|g| g.dense_nodes().len() > 0 || g.nodes().len() > 0) {
                out.node_blocks.push(i);
            }
            block.for_each_element(|e| pass1_element(e, keep, out))
        },
        Pass1::merge,
        Pass1::default,
    )
    .with_context(|| format!("osm: decoding {} (is it a complete, uncompressed-or-zlib PBF?)", path.display()))?;
    let wanted: IdSet = pass1.ways.iter().flat_map(|w| w.nodes.iter().copied()).collect();
    // The second pass decodes only the blocks that hold nodes (in a sorted extract, the ways'
    // and relations' blocks are skipped: 40 % of the file).
    let node_blocks: HashSet<usize> = pass1.node_blocks.iter().copied().collect();
    // Collected as a list (cheap to concatenate across threads), then indexed once at its size.
    let found = fold_blocks(
        path,
        |i| node_blocks.contains(&i),
        |_, block, out: &mut Vec<(i64, (f64, f64))>| {
            for group in block.groups() {
                out.extend(
                    group.dense_nodes().filter(|n| wanted.contains(&n.id())).map(|n| (n.id(), (n.lat(), n.lon()))),
                );
                out.extend(group.nodes().filter(|n| wanted.contains(&n.id())).map(|n| (n.id(), (n.lat(), n.lon()))));
            }
        },
        |mut a, mut b| {
            if a.len() < b.len() {
                std::mem::swap(&mut a, &mut b);
            }
            a.extend(b);
            a
        },
        Vec::new,
    )
    .with_context(|| format!("osm: decoding nodes of {}", path.display()))?;
    let mut nodes = IdMap::with_capacity_and_hasher(found.len(), Default::default());
    nodes.extend(found);
    let missing_nodes = missing(&wanted, &nodes);
    Ok((pass1, nodes, missing_nodes))
}

/// The decompressed text of an OSM XML file.
fn xml_source(path: &Path, format: OsmFormat) -> anyhow::Result<Box<dyn std::io::BufRead>> {
    let file = std::fs::File::open(path).with_context(|| format!("osm: opening {}", path.display()))?;
    let raw = std::io::BufReader::with_capacity(1 << 16, file);
    Ok(match format {
        OsmFormat::XmlGzip => {
            Box::new(std::io::BufReader::with_capacity(1 << 16, flate2::bufread::MultiGzDecoder::new(raw)))
        }
        OsmFormat::XmlBzip2 => {
            Box::new(std::io::BufReader::with_capacity(1 << 16, bzip2::bufread::MultiBzDecoder::new(raw)))
        }
        _ => Box::new(raw),
    })
}

/// OSM XML, streamed twice: the first pass keeps what `keep` keeps, the second the
/// coordinates of the nodes the kept ways use.
fn read_xml(path: &Path, format: OsmFormat, keep: &Keep) -> anyhow::Result<Read> {
    let mut pass1 = Pass1::default();
    scan_xml(path, format, |e| match e {
        XmlElement::Node { id, lat, lon, tags } => {
            if tags.keys().any(|k| k == "railway" || k == "public_transport") {
                keep.node(&mut pass1, id, lat, lon, tags)
            }
        }
        XmlElement::Way { id, refs, tags } => keep.way(&mut pass1, id, refs, &tags),
        XmlElement::Relation { id, members, tags } => {
            pass1.relations_seen += 1;
            keep.relation(&mut pass1, id, &members, &tags)
        }
    })?;
    let wanted: IdSet = pass1.ways.iter().flat_map(|w| w.nodes.iter().copied()).collect();
    let mut nodes = IdMap::with_capacity_and_hasher(wanted.len(), Default::default());
    scan_xml(path, format, |e| {
        if let XmlElement::Node { id, lat, lon, .. } = e
            && wanted.contains(&id)
        {
            nodes.insert(id, (lat, lon));
        }
    })?;
    let missing_nodes = missing(&wanted, &nodes);
    Ok((pass1, nodes, missing_nodes))
}

enum XmlElement {
    Node {
        id: i64,
        lat: f64,
        lon: f64,
        tags: BTreeMap<String, String>,
    },
    Way {
        id: i64,
        refs: Vec<i64>,
        tags: BTreeMap<String, String>,
    },
    /// Members: (is a node, is a way, id, role).
    Relation {
        id: i64,
        members: Vec<(bool, bool, i64, String)>,
        tags: BTreeMap<String, String>,
    },
}

/// Stream the nodes, ways and relations of an OSM XML file to `each`. Errors name the file,
/// the byte position and what was expected.
fn scan_xml(path: &Path, format: OsmFormat, mut each: impl FnMut(XmlElement)) -> anyhow::Result<()> {
    use quick_xml::events::{BytesStart, Event};
    let mut reader = quick_xml::Reader::from_reader(xml_source(path, format)?);
    let mut buf = Vec::new();
    let mut current: Option<XmlElement> = None;
    let at = |r: &quick_xml::Reader<Box<dyn std::io::BufRead>>| r.buffer_position();
    let attrs = |e: &BytesStart, pos: u64| -> anyhow::Result<BTreeMap<String, String>> {
        let mut m = BTreeMap::new();
        for a in e.attributes() {
            let a = a.with_context(|| format!("osm: {} at byte {pos}: a malformed attribute", path.display()))?;
            let key = a.key.as_ref().to_string();
            let value = a
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .with_context(|| format!("osm: {} at byte {pos}: attribute {key}", path.display()))?
                .into_owned();
            m.insert(key, value);
        }
        Ok(m)
    };
    let number = |m: &BTreeMap<String, String>, key: &str, element: &str, pos: u64| -> anyhow::Result<f64> {
        let v = m.get(key).with_context(|| {
            format!("osm: {} at byte {pos}: <{element}> without {key}: expected OSM XML (0.6)", path.display())
        })?;
        v.parse::<f64>().ok().filter(|x| x.is_finite()).with_context(|| {
            format!("osm: {} at byte {pos}: <{element} {key}=\"{v}\">: expected a number", path.display())
        })
    };
    let id_of = |m: &BTreeMap<String, String>, key: &str, element: &str, pos: u64| -> anyhow::Result<i64> {
        let v =
            m.get(key).with_context(|| format!("osm: {} at byte {pos}: <{element}> without {key}", path.display()))?;
        v.parse::<i64>().with_context(|| {
            format!("osm: {} at byte {pos}: <{element} {key}=\"{v}\">: expected an integer id", path.display())
        })
    };
    loop {
        let pos = at(&reader);
        let event = reader
            .read_event_into(&mut buf)
            .with_context(|| format!("osm: {} at byte {pos}: not well-formed XML", path.display()))?;
        match event {
            Event::Start(ref e) | Event::Empty(ref e) => {
                let empty = matches!(event, Event::Empty(_));
                let name = e.name();
                match name.as_ref() {
                    "node" => {
                        let m = attrs(e, pos)?;
                        let node = XmlElement::Node {
                            id: id_of(&m, "id", "node", pos)?,
                            lat: number(&m, "lat", "node", pos)?,
                            lon: number(&m, "lon", "node", pos)?,
                            tags: BTreeMap::new(),
                        };
                        if empty { each(node) } else { current = Some(node) }
                    }
                    "way" => {
                        let m = attrs(e, pos)?;
                        let way = XmlElement::Way {
                            id: id_of(&m, "id", "way", pos)?,
                            refs: Vec::new(),
                            tags: BTreeMap::new(),
                        };
                        if empty { each(way) } else { current = Some(way) }
                    }
                    "relation" => {
                        let m = attrs(e, pos)?;
                        let rel = XmlElement::Relation {
                            id: id_of(&m, "id", "relation", pos)?,
                            members: Vec::new(),
                            tags: BTreeMap::new(),
                        };
                        if empty { each(rel) } else { current = Some(rel) }
                    }
                    "tag" => {
                        let m = attrs(e, pos)?;
                        if let (Some(k), Some(v)) = (m.get("k"), m.get("v")) {
                            match &mut current {
                                Some(
                                    XmlElement::Node { tags, .. }
                                    | XmlElement::Way { tags, .. }
                                    | XmlElement::Relation { tags, .. },
                                ) => {
                                    tags.insert(k.clone(), v.clone());
                                }
                                None => {}
                            }
                        }
                    }
                    "nd" => {
                        if let Some(XmlElement::Way { refs, .. }) = &mut current {
                            let m = attrs(e, pos)?;
                            refs.push(id_of(&m, "ref", "nd", pos)?);
                        }
                    }
                    "member" => {
                        if let Some(XmlElement::Relation { members, .. }) = &mut current {
                            let m = attrs(e, pos)?;
                            let kind = m.get("type").map(String::as_str).unwrap_or("");
                            let role = m.get("role").cloned().unwrap_or_default();
                            members.push((kind == "node", kind == "way", id_of(&m, "ref", "member", pos)?, role));
                        }
                    }
                    _ => {}
                }
            }
            Event::End(ref e) if matches!(e.name().as_ref(), "node" | "way" | "relation") => {
                if let Some(done) = current.take() {
                    each(done);
                }
            }
            Event::Eof => break,
            _ => {}
        }
        buf.clear();
    }
    Ok(())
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
        // Values no track file can hold: the default applies instead.
        assert_eq!(parse_maxspeed("0"), None);
        assert_eq!(parse_maxspeed("1000"), None);
        assert_eq!(parse_maxspeed("2 mph"), None);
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
        // The README counts railway=rail ways and route=train relations.
        let every_rail = OsmFilter {
            kinds: vec!["rail".into()],
            routes: vec!["train".into()],
            excluded_service: vec![],
            excluded_usage: vec![],
        };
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

    /// The real extract, written out as OSM XML from its PBF (every node, way and relation
    /// with its tags and members, as OSM's XML 0.6 has them), read to the very same network
    /// as the PBF: plain, gzip and bzip2 (issue 13, item 1).
    #[test]
    fn an_osm_xml_extract_reads_as_its_pbf_plain_gzip_and_bzip2() {
        use std::fmt::Write as _;
        use std::io::Write as _;
        let Some(pbf) = sample("osm/herrenberg-minimal.osm.pbf") else { return };
        let esc = |v: &str| v.replace('&', "&amp;").replace('<', "&lt;").replace('"', "&quot;").replace('>', "&gt;");
        let tags = |out: &mut String, t: &mut dyn Iterator<Item = (&str, &str)>| {
            for (k, v) in t {
                let _ = writeln!(out, "    <tag k=\"{}\" v=\"{}\"/>", esc(k), esc(v));
            }
        };
        let (mut nodes, mut ways, mut relations) = (String::new(), String::new(), String::new());
        osmpbf::ElementReader::from_path(&pbf)
            .unwrap()
            .for_each(|e| match e {
                Element::Node(n) => {
                    let _ = writeln!(nodes, "  <node id=\"{}\" lat=\"{}\" lon=\"{}\">", n.id(), n.lat(), n.lon());
                    tags(&mut nodes, &mut n.tags());
                    nodes.push_str("  </node>\n");
                }
                Element::DenseNode(n) => {
                    let _ = writeln!(nodes, "  <node id=\"{}\" lat=\"{}\" lon=\"{}\">", n.id(), n.lat(), n.lon());
                    tags(&mut nodes, &mut n.tags());
                    nodes.push_str("  </node>\n");
                }
                Element::Way(w) => {
                    let _ = writeln!(ways, "  <way id=\"{}\">", w.id());
                    for r in w.refs() {
                        let _ = writeln!(ways, "    <nd ref=\"{r}\"/>");
                    }
                    tags(&mut ways, &mut w.tags());
                    ways.push_str("  </way>\n");
                }
                Element::Relation(r) => {
                    let _ = writeln!(relations, "  <relation id=\"{}\">", r.id());
                    for m in r.members() {
                        let kind = match m.member_type {
                            RelMemberType::Node => "node",
                            RelMemberType::Way => "way",
                            RelMemberType::Relation => "relation",
                        };
                        let role = esc(m.role().unwrap_or(""));
                        let _ = writeln!(
                            relations,
                            "    <member type=\"{kind}\" ref=\"{}\" role=\"{role}\"/>",
                            m.member_id
                        );
                    }
                    tags(&mut relations, &mut r.tags());
                    relations.push_str("  </relation>\n");
                }
            })
            .unwrap();
        let xml = format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<osm version=\"0.6\" generator=\"torpa test\">\n{nodes}{ways}{relations}</osm>\n"
        );
        let dir = std::env::temp_dir().join(format!("torpa-osm-xml-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plain = dir.join("herrenberg.osm");
        std::fs::write(&plain, &xml).unwrap();
        let gz = dir.join("herrenberg.osm.gz");
        let mut enc = flate2::write::GzEncoder::new(std::fs::File::create(&gz).unwrap(), flate2::Compression::fast());
        enc.write_all(xml.as_bytes()).unwrap();
        enc.finish().unwrap();
        let bz = dir.join("herrenberg.osm.bz2");
        let mut enc = bzip2::write::BzEncoder::new(std::fs::File::create(&bz).unwrap(), bzip2::Compression::fast());
        enc.write_all(xml.as_bytes()).unwrap();
        enc.finish().unwrap();
        let filter = OsmFilter::default();
        let from_pbf = read_network(&pbf, &filter).unwrap();
        assert!(from_pbf.ways.len() > 30 && !from_pbf.routes.is_empty() && !from_pbf.stops.is_empty());
        for (path, format) in [(&plain, OsmFormat::Xml), (&gz, OsmFormat::XmlGzip), (&bz, OsmFormat::XmlBzip2)] {
            assert_eq!(detect_format(path).unwrap(), format, "{}", path.display());
            let from_xml = read_network(path, &filter).unwrap();
            assert!(from_xml == from_pbf, "{}: the network differs from the PBF's", path.display());
        }
        assert_eq!(detect_format(&pbf).unwrap(), OsmFormat::Pbf);
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// What is not an OSM file says what it is and what was expected (issue 13, items 1, 6).
    #[test]
    fn a_file_that_is_no_osm_extract_is_named_with_what_it_looks_like() {
        let dir = std::env::temp_dir().join(format!("torpa-osm-format-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases = [
            ("empty.osm.pbf", &b""[..], &["is empty (0 bytes)", "download"][..]),
            (
                "page.osm.pbf",
                b"<!DOCTYPE html><html><body>404</body></html>",
                &["not an OSM file", "<!DOCTYPE html>", "expected PBF"],
            ),
            ("zip.osm.pbf", b"PK\x03\x04rest of a zip", &["not an OSM file", "PK"]),
        ];
        for (name, bytes, fragments) in cases {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = format!("{:#}", read_network(&p, &OsmFilter::default()).unwrap_err());
            for f in fragments {
                assert!(e.contains(f) && e.contains(name), "{name}: {e}");
            }
        }
        let e = format!("{:#}", read_network(&dir, &OsmFilter::default()).unwrap_err());
        assert!(e.contains("is a folder"), "{e}");
        // Not well-formed XML: the byte where it breaks.
        let p = dir.join("broken.osm");
        std::fs::write(&p, "<?xml version=\"1.0\"?>\n<osm><node id=\"1\" lat=\"49\" lon=\"8\"></way></osm>").unwrap();
        let e = format!("{:#}", read_network(&p, &OsmFilter::default()).unwrap_err());
        assert!(e.contains("broken.osm") && e.contains("at byte") && e.contains("well-formed"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// S-Bahn and Stadtbahn lines are `route=light_rail` on `railway=light_rail` (or rail)
    /// tracks: read by default; trams only when the region asks (issue 13, item 5).
    #[test]
    fn light_rail_lines_are_read_and_trams_only_by_configuration() {
        let dir = std::env::temp_dir().join(format!("torpa-osm-light-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("lines.osm");
        std::fs::write(
            &p,
            r#"<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6">
  <node id="1" lat="49.00" lon="8.40"><tag k="railway" v="stop"/><tag k="name" v="A"/></node>
  <node id="2" lat="49.01" lon="8.41"/>
  <node id="3" lat="49.02" lon="8.42"><tag k="railway" v="stop"/><tag k="name" v="B"/></node>
  <node id="4" lat="49.03" lon="8.43"><tag k="railway" v="tram_stop"/></node>
  <way id="10"><nd ref="1"/><nd ref="2"/><nd ref="3"/><tag k="railway" v="light_rail"/></way>
  <way id="11"><nd ref="3"/><nd ref="4"/><tag k="railway" v="tram"/></way>
  <relation id="100"><member type="node" ref="1" role="stop"/><member type="way" ref="10" role=""/>
    <member type="node" ref="3" role="stop"/><tag k="type" v="route"/><tag k="route" v="light_rail"/><tag k="ref" v="S4"/></relation>
  <relation id="101"><member type="way" ref="11" role=""/><tag k="type" v="route"/><tag k="route" v="tram"/></relation>
</osm>
"#,
        )
        .unwrap();
        let net = read_network(&p, &OsmFilter::default()).unwrap();
        assert_eq!(net.routes.iter().map(|r| r.id).collect::<Vec<_>>(), [100], "the light-rail line, not the tram");
        assert_eq!(net.routes[0].stops, [1, 3]);
        assert_eq!(net.ways.iter().map(|w| w.id).collect::<Vec<_>>(), [10], "light_rail track; no tram track");
        let trams = OsmFilter {
            kinds: vec!["rail".into(), "light_rail".into(), "tram".into()],
            routes: vec!["train".into(), "light_rail".into(), "tram".into()],
            ..Default::default()
        };
        let net = read_network(&p, &trams).unwrap();
        assert_eq!((net.routes.len(), net.ways.len()), (2, 2));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
