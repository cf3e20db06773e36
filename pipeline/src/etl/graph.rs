//! The track graph and routing between stops (issue 4, items 3 and 6 in part).
//!
//! A train may pass through a node from one track segment to the next only if the two
//! directions — measured a few metres out from the node, not at the neighbouring node, so that
//! a short switch segment does not hide a sharp turn — differ by no more than a realistic
//! switch angle. It may reverse only where a train can: near a station or at the end of a
//! track (buffer stop). Routing is Dijkstra over (node, the node it came from).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::geom::{PointIndex, bearing_deg, distance_m};
use super::osm::RailNetwork;

/// Routing settings.
#[derive(Debug, Clone, Copy)]
pub struct RouteRules {
    /// Largest change of direction through a node, degrees (railway switches: 6–15°; curves
    /// through a node a little more) [E].
    pub max_turn_deg: f64,
    /// How far out from a node the direction is measured, m.
    pub probe_m: f64,
    /// A reversal is allowed within this distance of a station or halt, m.
    pub reversal_radius_m: f64,
    /// Routing cost of one reversal, m of track (estimate: a reversal costs the driver's walk
    /// and a brake test, several minutes — a through route is preferred unless much longer).
    pub reversal_cost_m: f64,
}

impl Default for RouteRules {
    fn default() -> RouteRules {
        RouteRules { max_turn_deg: 35.0, probe_m: 15.0, reversal_radius_m: 400.0, reversal_cost_m: 2000.0 }
    }
}

/// One directed piece of track between two consecutive way nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    pub to: u32,
    /// Index of the way in `RailNetwork::ways`.
    pub way: u32,
    pub length_m: f64,
    /// Along the way's node order (`:forward` tags apply), or against it (`:backward`).
    pub forward: bool,
}

/// The rail network as a graph of way nodes, stored compactly (a country's has millions of
/// nodes): the directed edges in one array, grouped by their tail node (`out_start[a] ..
/// out_start[a + 1]` are node `a`'s), each edge's index its identity as a router state.
#[derive(Debug, Clone)]
pub struct TrackGraph {
    /// OSM node id of each graph node.
    pub osm_ids: Vec<i64>,
    pub coords: Vec<(f64, f64)>,
    /// Reversal allowed at this node.
    pub can_reverse: Vec<bool>,
    out_start: Vec<u32>,
    edges: Vec<Edge>,
    /// The tail node of each edge.
    tails: Vec<u32>,
    /// The nodes in a grid index, for nearest-node queries.
    nodes: PointIndex,
}

/// Dijkstra labels over the directed edges, kept per thread between searches (12 bytes a
/// state: a country's graph has millions).
#[derive(Default)]
struct Scratch {
    dist: Vec<f64>,
    /// The state a label came from; [`NO_STATE`] for none.
    prev: Vec<u32>,
    touched: Vec<u32>,
}

const NO_STATE: u32 = u32::MAX;

impl Scratch {
    fn prepare(&mut self, n: usize) {
        assert!(n < NO_STATE as usize, "track graph of {n} directed edges: more than the router's u32 states");
        if self.dist.len() != n {
            self.dist = vec![f64::INFINITY; n];
            self.prev = vec![NO_STATE; n];
            self.touched.clear();
        }
    }

    fn set(&mut self, id: usize, d: f64, p: Option<usize>) {
        if self.dist[id].is_infinite() {
            self.touched.push(id as u32);
        }
        self.dist[id] = d;
        self.prev[id] = p.map_or(NO_STATE, |p| p as u32);
    }

    fn prev(&self, id: usize) -> Option<usize> {
        (self.prev[id] != NO_STATE).then_some(self.prev[id] as usize)
    }

    fn reset(&mut self) {
        for &i in &self.touched {
            self.dist[i as usize] = f64::INFINITY;
            self.prev[i as usize] = NO_STATE;
        }
        self.touched.clear();
    }
}

/// A node a stop may be placed on, with its distance from the stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub node: usize,
    pub distance_m: f64,
}

/// A route: graph nodes in order, with the way used to reach each (none for the first).
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    pub nodes: Vec<usize>,
    pub ways: Vec<Option<usize>>,
    /// Whether the edge reaching each node runs along its way's node order (true for the first).
    pub forward: Vec<bool>,
    pub length_m: f64,
    pub reversals: usize,
}

fn angle_between(b1: f64, b2: f64) -> f64 {
    let d = (b2 - b1).rem_euclid(360.0);
    d.min(360.0 - d)
}

impl TrackGraph {
    pub fn new(net: &RailNetwork, rules: &RouteRules) -> TrackGraph {
        // The nodes, numbered in order of first use along the ways. Clipped extracts: a way is
        // cut where its nodes leave the covered area (no coordinates).
        let mut index: super::osm::IdMap<u32> = Default::default();
        let (mut osm_ids, mut coords) = (Vec::new(), Vec::new());
        let mut ids: Vec<Vec<Option<u32>>> = Vec::with_capacity(net.ways.len());
        for way in &net.ways {
            let of_way = way.nodes.iter().map(|&osm| {
                if let Some(&i) = index.get(&osm) {
                    return Some(i);
                }
                let c = *net.nodes.get(&osm)?;
                let i = u32::try_from(osm_ids.len()).expect("a track graph of fewer than 2³² nodes");
                osm_ids.push(osm);
                coords.push(c);
                index.insert(osm, i);
                Some(i)
            });
            ids.push(of_way.collect());
        }
        drop(index);
        // Each pair of consecutive nodes gives an edge each way, in the order of the ways: count
        // them per tail node, then place them (same order within a node).
        fn pairs(ids: &[Option<u32>]) -> impl Iterator<Item = (u32, u32)> + '_ {
            ids.windows(2).filter_map(|p| match (p[0], p[1]) {
                (Some(a), Some(b)) if a != b => Some((a, b)),
                _ => None,
            })
        }
        let n = osm_ids.len();
        let mut degree = vec![0u32; n + 1];
        for of_way in &ids {
            for (a, b) in pairs(of_way) {
                degree[a as usize] += 1;
                degree[b as usize] += 1;
            }
        }
        let mut out_start = Vec::with_capacity(n + 1);
        let mut total = 0u32;
        for d in &degree[..n] {
            out_start.push(total);
            total = total.checked_add(*d).expect("a track graph of fewer than 2³² directed edges");
        }
        out_start.push(total);
        let mut cursor = degree;
        cursor[..n].copy_from_slice(&out_start[..n]);
        let unset = Edge { to: 0, way: 0, length_m: 0.0, forward: false };
        let (mut edges, mut tails) = (vec![unset; total as usize], vec![0u32; total as usize]);
        for (w, of_way) in ids.iter().enumerate() {
            let way = u32::try_from(w).expect("fewer than 2³² ways");
            for (a, b) in pairs(of_way) {
                let length_m = distance_m(coords[a as usize], coords[b as usize]);
                for (tail, to, forward) in [(a, b, true), (b, a, false)] {
                    let at = &mut cursor[tail as usize];
                    edges[*at as usize] = Edge { to, way, length_m, forward };
                    tails[*at as usize] = tail;
                    *at += 1;
                }
            }
        }
        drop(ids);
        let nodes = PointIndex::new(coords.iter().copied());
        let mut g = TrackGraph { osm_ids, coords, can_reverse: vec![false; n], out_start, edges, tails, nodes };
        for i in 0..n {
            g.can_reverse[i] = g.out(i).len() == 1; // end of track
        }
        let stations = net.stops.iter().filter(|s| s.kind == "station" || s.kind == "halt");
        for s in stations {
            for (i, _) in g.within((s.lat_deg, s.lon_deg), rules.reversal_radius_m) {
                g.can_reverse[i] = true;
            }
        }
        g
    }

    /// The edges leaving node `a`.
    pub fn out(&self, a: usize) -> &[Edge] {
        &self.edges[self.out_ids(a)]
    }

    /// The router states (edge indices) leaving node `a`.
    fn out_ids(&self, a: usize) -> std::ops::Range<usize> {
        self.out_start[a] as usize..self.out_start[a + 1] as usize
    }

    #[cfg(test)] // by OSM id; the tracks command matches stops by position
    pub fn node(&self, osm_id: i64) -> Option<usize> {
        self.osm_ids.iter().position(|&i| i == osm_id)
    }

    /// Every node within `radius_m` of `point`, with its distance, nearest first.
    fn within(&self, point: (f64, f64), radius_m: f64) -> Vec<(usize, f64)> {
        self.nodes.within(point, radius_m)
    }

    /// The graph node nearest to `point` within `radius_m`.
    pub fn nearest(&self, point: (f64, f64), radius_m: f64) -> Option<usize> {
        self.within(point, radius_m).first().map(|&(i, _)| i)
    }

    /// Where a stop at `point` may be placed: the nearest node of each track (way) within
    /// `radius_m`, nearest first, at most `max`. A station with four platform tracks gives
    /// four candidates; routing picks the one that makes the line's path shortest.
    pub fn candidates(&self, point: (f64, f64), radius_m: f64, max: usize) -> Vec<Candidate> {
        let mut seen_ways = std::collections::HashSet::new();
        let mut out = Vec::new();
        for (i, d) in self.within(point, radius_m) {
            // A node is new if one of its ways has no candidate yet.
            let mut new = false;
            for e in self.out(i) {
                new |= seen_ways.insert(e.way);
            }
            if new {
                out.push(Candidate { node: i, distance_m: d });
                if out.len() == max {
                    break;
                }
            }
        }
        out
    }

    /// A point `probe_m` along the track from `from` through `next`, following the way
    /// straight on (the neighbour the way continues to), for measuring direction.
    fn probe(&self, from: usize, next: usize, way: usize, probe_m: f64) -> (f64, f64) {
        let (mut prev, mut cur, mut travelled) = (from, next, distance_m(self.coords[from], self.coords[next]));
        while travelled < probe_m {
            let Some(e) = self.out(cur).iter().find(|e| e.way as usize == way && e.to as usize != prev) else { break };
            travelled += e.length_m;
            prev = cur;
            cur = e.to as usize;
        }
        self.coords[cur]
    }

    /// Whether a train arriving at `at` from `from` (on `in_way`) may leave towards `to` (on `out_way`).
    fn turn_allowed(
        &self,
        from: usize,
        at: usize,
        in_way: usize,
        to: usize,
        out_way: usize,
        rules: &RouteRules,
    ) -> bool {
        if to == from {
            return self.can_reverse[at];
        }
        let back = self.probe(at, from, in_way, rules.probe_m);
        let ahead = self.probe(at, to, out_way, rules.probe_m);
        let here = self.coords[at];
        // Arriving direction is from `back` to `here`; leaving is from `here` to `ahead`.
        angle_between(bearing_deg(back, here), bearing_deg(here, ahead)) <= rules.max_turn_deg
    }

    /// Shortest route from `from` to `to` that obeys the turning and reversal rules (the
    /// one-pair form of [`TrackGraph::route_many`]).
    #[cfg(test)]
    pub fn route(&self, from: usize, to: usize, rules: &RouteRules) -> Option<Route> {
        self.route_many(from, &[to], rules, f64::INFINITY).pop().flatten()
    }

    /// Cheapest routes from `from` to each of `targets` (one search for all): Dijkstra over
    /// directed edges — a state is the piece of track the train arrived on — with a reversal
    /// costing [`RouteRules::reversal_cost_m`] on top of its length. The search gives up beyond
    /// `max_cost_m` (a target not reached by then is `None`), so an unroutable pair does not
    /// search a whole country. Its labels live in a per-thread scratch space reset by the
    /// states touched, not by the size of the graph.
    pub fn route_many(
        &self,
        from: usize,
        targets: &[usize],
        rules: &RouteRules,
        max_cost_m: f64,
    ) -> Vec<Option<Route>> {
        thread_local! {
            static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
        }
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            s.prepare(self.edges.len());
            let found = self.search(from, targets, rules, max_cost_m, &mut s);
            s.reset();
            found
        })
    }

    fn search(
        &self,
        from: usize,
        targets: &[usize],
        rules: &RouteRules,
        max_cost_m: f64,
        s: &mut Scratch,
    ) -> Vec<Option<Route>> {
        #[derive(PartialEq)]
        struct Item(f64, usize);
        impl Eq for Item {}
        impl PartialOrd for Item {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Item {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        let mut found: Vec<Option<Route>> = targets
            .iter()
            .map(|&t| {
                (t == from).then(|| Route {
                    nodes: vec![from],
                    ways: vec![None],
                    forward: vec![true],
                    length_m: 0.0,
                    reversals: 0,
                })
            })
            .collect();
        let mut left = found.iter().filter(|f| f.is_none()).count();
        let edges = &self.edges;
        let mut heap = BinaryHeap::new();
        if left > 0 {
            for id in self.out_ids(from) {
                s.set(id, edges[id].length_m, None);
                heap.push(Item(edges[id].length_m, id));
            }
        }
        while let Some(Item(d, id)) = heap.pop() {
            if d > s.dist[id] {
                continue;
            }
            if d > max_cost_m {
                break;
            }
            let (tail, e) = (self.tails[id] as usize, edges[id]);
            let to = e.to as usize;
            for (k, &t) in targets.iter().enumerate() {
                if t == to && found[k].is_none() {
                    let mut chain = vec![id];
                    while let Some(p) = s.prev(*chain.last().expect("non-empty")) {
                        chain.push(p);
                    }
                    chain.reverse();
                    let mut nodes = vec![self.tails[chain[0]] as usize];
                    let (mut ways, mut forward) = (vec![None], vec![true]);
                    let mut length_m = 0.0;
                    for &c in &chain {
                        nodes.push(edges[c].to as usize);
                        ways.push(Some(edges[c].way as usize));
                        forward.push(edges[c].forward);
                        length_m += edges[c].length_m;
                    }
                    let reversals = nodes.windows(3).filter(|w| w[0] == w[2]).count();
                    found[k] = Some(Route { nodes, ways, forward, length_m, reversals });
                    left -= 1;
                }
            }
            if left == 0 {
                break;
            }
            for next in self.out_ids(to) {
                let f = edges[next];
                let f_to = f.to as usize;
                if !self.turn_allowed(tail, to, e.way as usize, f_to, f.way as usize, rules) {
                    continue;
                }
                let reversal = if f_to == tail { rules.reversal_cost_m } else { 0.0 };
                let nd = d + f.length_m + reversal;
                if nd < s.dist[next] {
                    s.set(next, nd, Some(id));
                    heap.push(Item(nd, next));
                }
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::super::osm::{RailWay, Stop};
    use super::*;

    /// A Y junction: a line west–east with a branch leaving at node 2 towards the north-east,
    /// and a station far east on the branch.
    fn y_network() -> RailNetwork {
        let mut nodes = super::super::osm::IdMap::default();
        // Main line along the equator-ish latitude 49.0, 0.001° lon ≈ 73 m.
        for (id, lon) in [(1, 8.000), (2, 8.010), (3, 8.020)] {
            nodes.insert(id, (49.0, lon));
        }
        // Branch: leaves node 2 at ~10° towards north-east, ends at node 5.
        nodes.insert(4, (49.0003, 8.0125));
        nodes.insert(5, (49.002, 8.030));
        // A sharp spur from node 2 going back west-north-west (a 160° turn from the main line).
        nodes.insert(6, (49.0015, 8.002));
        let way = |id: i64, n: Vec<i64>| RailWay { id, kind: "rail".into(), nodes: n, ..Default::default() };
        RailNetwork {
            ways: vec![way(10, vec![1, 2, 3]), way(11, vec![2, 4, 5]), way(12, vec![2, 6])],
            stops: vec![Stop {
                id: 100,
                kind: "station".into(),
                lat_deg: 49.002,
                lon_deg: 8.030,
                ..Default::default()
            }],
            nodes,
            ..Default::default()
        }
    }

    #[test]
    fn a_route_takes_the_switch_but_not_a_sharp_turn() {
        let net = y_network();
        let rules = RouteRules::default();
        let g = TrackGraph::new(&net, &rules);
        let (n1, n5, n6) = (g.node(1).unwrap(), g.node(5).unwrap(), g.node(6).unwrap());
        // West end to the branch: through the switch, ~10° — allowed.
        let r = g.route(n1, n5, &rules).expect("through the switch");
        assert_eq!(r.nodes.iter().map(|&i| g.osm_ids[i]).collect::<Vec<_>>(), vec![1, 2, 4, 5]);
        assert_eq!(r.reversals, 0);
        assert_eq!(r.forward, [true, true, true, true], "1→2 on way 10, 2→4→5 on way 11: all along");
        let straight: f64 = distance_m((49.0, 8.0), (49.0, 8.01))
            + distance_m((49.0, 8.01), (49.0003, 8.0125))
            + distance_m((49.0003, 8.0125), (49.002, 8.03));
        assert!((r.length_m - straight).abs() < 1e-6);
        // A search bounded below the route's cost gives up; above it, finds the same route,
        // also on a second search from the same thread (the scratch labels were reset).
        assert!(g.route_many(n1, &[n5], &rules, 0.9 * straight,).pop().flatten().is_none());
        assert_eq!(g.route_many(n1, &[n5], &rules, 1.1 * straight).pop().flatten(), Some(r.clone()));
        // West end to the spur: the ~160° turn at node 2 is not allowed; the train goes on to the
        // end of the track at 3, reverses there, and takes the spur coming back.
        let to_spur = g.route(n1, n6, &rules).expect("with a reversal");
        assert_eq!(to_spur.nodes.iter().map(|&i| g.osm_ids[i]).collect::<Vec<_>>(), vec![1, 2, 3, 2, 6]);
        assert_eq!(to_spur.reversals, 1);
        // Where it may reverse nowhere, there is no route at all: never a sharp turn.
        let mut no_reversal = g.clone();
        no_reversal.can_reverse.iter_mut().for_each(|r| *r = false);
        assert!(no_reversal.route(n1, n6, &rules).is_none());
        // From the east end to the branch likewise needs a reversal (at the west end, 1).
        let n3 = g.node(3).unwrap();
        let back = g.route(n3, n5, &rules).unwrap();
        let ids: Vec<i64> = back.nodes.iter().map(|&i| g.osm_ids[i]).collect();
        assert_eq!(back.reversals, 1, "{ids:?}");
        // From 3 the train first runs against way 10's node order (3 → 2).
        assert!(!back.forward[1], "{:?}", back.forward);
        assert_eq!(&ids[ids.len() - 3..], &[2, 4, 5], "{ids:?}");
    }

    #[test]
    fn a_route_in_the_heidelberg_extract_follows_the_rails() {
        let Some(path) = super::super::sample_data("osm/heidelberg.test.pbf") else { return };
        let net = super::super::osm::read_network(&path, &Default::default()).unwrap();
        let rules = RouteRules::default();
        let g = TrackGraph::new(&net, &rules);
        // Consecutive stops of a train route, matched to the nearest track node.
        let coord = |id: i64| net.stops.iter().find(|s| s.id == id).map(|s| (s.lat_deg, s.lon_deg));
        let mut routed = 0;
        for r in net.routes.iter().filter(|r| r.stops.len() >= 3).take(6) {
            for pair in r.stops.windows(2) {
                let (Some(a), Some(b)) = (coord(pair[0]), coord(pair[1])) else { continue };
                let (Some(na), Some(nb)) = (g.nearest(a, 150.0), g.nearest(b, 150.0)) else { continue };
                // Two members of one station (platform and stop position) are no stop pair.
                if na == nb || distance_m(a, b) < 300.0 {
                    continue;
                }
                if let Some(route) = g.route(na, nb, &rules) {
                    let direct = distance_m(a, b);
                    let detour = route.length_m / direct.max(1.0);
                    println!(
                        "{:?}: {:.0} m routed over {direct:.0} m direct ({detour:.2}), {} reversals",
                        r.name, route.length_m, route.reversals
                    );
                    assert!(detour >= 0.9 && detour < 2.0, "{:?}: {detour:.2} detour over {direct:.0} m", r.name);
                    routed += 1;
                }
            }
        }
        println!("routed {routed} stop pairs of the Heidelberg train routes");
        assert!(routed >= 5, "only {routed} stop pairs routed");
    }
}
