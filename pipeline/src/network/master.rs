//! The master problem: which vehicle each line runs, which chargers and wire islands the
//! network builds — small, because the lines' runs are already in their columns.
//!
//! A line's *options* are its columns (a candidate vehicle, with or without its island) each
//! with the charger power at its two termini (0 or the catalogue's steps), judged over a
//! train's day: run after run, the layover at each terminus giving back what its charger can
//! in the layover (at most the battery's C-rate), the storage never below its window's floor.
//! Of a column's feasible charger powers only the least are kept (more power costs more and
//! changes nothing else).
//!
//! A network design is one option per line. Infrastructure is paid once: a charger at a
//! station has the largest power a line there asks for and as many points as trains stand
//! there at once (a sweep over the lines' arrival and departure times, [`Line::standing`]),
//! priced as the catalogue's charger (its site, and power × €/kW for each point) and
//! levelised like the train (vehicle life, discount rate, maintenance share), as `torpa
//! batch` charges a line's trains for theirs (one charger a train); an island has its length's overhead line and a
//! substation, levelised over its own life.
//!
//! The search, for each fleet (one candidate for every line; or per line, each line its own
//! of one architecture, or of any): first every line alone (its cheapest option with its own
//! infrastructure; between equal ones the one whose stations most lines could use), then
//! until nothing improves: each line's best response to the others' choices, and for each
//! station or island every line that could use it moved onto it at once (then best
//! responses). Both the alone and the shared design are kept; the shared is never dearer.

use std::collections::{BTreeMap, BTreeSet};

use super::columns::{Candidate, Evaluated};
use super::lines::Line;
use crate::design::catalog::ComponentCatalog;
use crate::design::config::DesignConfig;
use crate::design::framework::CHARGER_EFFICIENCY;

/// The capital recovery factor: the annuity that repays 1 over `years` at `rate`.
pub fn crf(rate: f64, years: f64) -> f64 {
    if rate == 0.0 {
        1.0 / years
    } else {
        let q = (1.0 + rate).powf(years);
        rate * q / (q - 1.0)
    }
}

/// What infrastructure costs, from the component catalogue.
#[derive(Debug, Clone)]
pub struct Prices {
    pub charger_site_eur: f64,
    pub charger_eur_per_kw: f64,
    /// Annuity and maintenance per € of charger, a year.
    pub charger_share_per_year: f64,
    /// The powers a charger is built in, kW (not 0).
    pub levels: Vec<f64>,
    pub max_points: u32,
    pub island_eur_per_km: f64,
    pub island_substation_eur: f64,
    pub island_share_per_year: f64,
    pub island_supply_kw: f64,
    pub battery_c_rate: f64,
}

impl Prices {
    pub fn of(c: &ComponentCatalog, config: &DesignConfig) -> anyhow::Result<Prices> {
        let v = |g: &str, k: &str| c.value(g, k);
        let rate = v("economics", "discount_rate")?;
        let step = v("stationary_charger", "power_step_kw")?;
        let max = v("stationary_charger", "max_power_kw")?;
        if !(step > 0.0 && max >= step && (max / step) <= 100.0) {
            anyhow::bail!(
                "components: stationary_charger.power_step_kw = {step}, max_power_kw = {max}: expected 0 < step ≤ max ≤ 100 steps"
            );
        }
        let levels = (1..=((max / step + 1e-9).floor() as usize)).map(|k| k as f64 * step).collect();
        let _ = config;
        Ok(Prices {
            charger_site_eur: v("stationary_charger", "site_eur")?,
            charger_eur_per_kw: v("stationary_charger", "cost_eur_per_kw")?,
            charger_share_per_year: crf(rate, v("economics", "vehicle_life_years")?)
                + v("economics", "maintenance_share_per_year")?,
            levels,
            max_points: v("stationary_charger", "max_points")?.max(1.0) as u32,
            island_eur_per_km: v("overhead_line_island", "cost_eur_per_km")?,
            island_substation_eur: v("overhead_line_island", "substation_eur")?,
            island_share_per_year: crf(rate, v("overhead_line_island", "life_years")?)
                + v("overhead_line_island", "maintenance_share_per_year")?,
            island_supply_kw: v("overhead_line_island", "supply_kw")?,
            battery_c_rate: v("battery", "max_c_rate")?,
        })
    }

    pub fn island_capital_eur(&self, length_m: f64) -> f64 {
        length_m / 1e3 * self.island_eur_per_km + self.island_substation_eur
    }
}

/// One way a line can run: a column and the charger power it asks at each terminus.
#[derive(Debug, Clone, PartialEq)]
pub struct LineOption {
    /// Index into the line's columns.
    pub column: usize,
    pub origin_kw: f64,
    pub destination_kw: f64,
    pub feasible: bool,
    pub violation: f64,
    /// The line's own cost a year (its fleet, energy and maintenance), its CO₂ and its
    /// fleet's capital.
    pub lcc_eur_per_year: f64,
    pub co2_t_per_year: f64,
    pub investment_eur: f64,
    /// Grid energy a day through the charger at each terminus, all the line's trains, kWh.
    pub origin_kwh_per_day: f64,
    pub destination_kwh_per_day: f64,
}

/// How a train's day at its termini's chargers goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Day {
    /// (floor − deepest state) / usable window: ≤ 0 holds.
    pub g: f64,
    /// Grid energy through each terminus' charger in one train's day, kWh.
    pub origin_kwh: f64,
    pub destination_kwh: f64,
}

/// A plug-in train's day: it leaves the depot full, runs `runs_per_train` runs back and
/// forth, and at each layover between them (destination first) takes what the terminus'
/// charger gives in the layover, at most its battery's C-rate, up to where it started.
pub fn day(e: &Evaluated, line: &Line, battery_kwh: f64, origin_kw: f64, destination_kw: f64, prices: &Prices) -> Day {
    let usable = e.storage_usable_kwh;
    let (start, end) = (e.storage_start_kwh, e.storage_end_kwh);
    if !(usable.is_finite() && usable > 0.0 && start.is_finite() && end.is_finite()) {
        return Day { g: 0.0, origin_kwh: 0.0, destination_kwh: 0.0 };
    }
    let used = start - end;
    let dip = (e.storage_run_min_kwh - end).min(0.0);
    let eta = CHARGER_EFFICIENCY * e.storage_charge_efficiency.clamp(0.5, 1.0);
    let cap_kw = battery_kwh * prices.battery_c_rate;
    let (mut stored, mut low) = (start, f64::INFINITY);
    let (mut at_origin, mut at_destination) = (0.0, 0.0);
    for k in 0..line.runs_per_train {
        low = low.min(stored - used + dip);
        stored -= used;
        if k + 1 == line.runs_per_train {
            break;
        }
        let (kw, layover, tally) = if k % 2 == 0 {
            (destination_kw, line.layover_destination_s, &mut at_destination)
        } else {
            (origin_kw, line.layover_origin_s, &mut at_origin)
        };
        let kw = kw.min(cap_kw);
        if kw > 0.0 {
            let add = (kw * layover / 3600.0 * eta).min(start - stored).max(0.0);
            stored += add;
            *tally += add / eta;
        }
    }
    Day { g: (e.storage_floor_kwh - low) / usable, origin_kwh: at_origin, destination_kwh: at_destination }
}

/// Every option of one line over its columns. `plug_in` says of each candidate whether its
/// train charges from chargers.
pub fn options(
    line: &Line,
    columns: &[Evaluated],
    candidates: &[Candidate],
    plug_in: &[bool],
    prices: &Prices,
) -> Vec<LineOption> {
    let km = line.service.annual_train_km;
    let fleet = f64::from(line.service.vehicles.max(1));
    let mut out = Vec::new();
    for (i, e) in columns.iter().enumerate() {
        let c = &candidates[e.candidate];
        let base = |origin_kw: f64, destination_kw: f64, d: Day| {
            let g = d.g.max(0.0);
            LineOption {
                column: i,
                origin_kw,
                destination_kw,
                feasible: e.feasible && g <= 1e-9,
                violation: if e.feasible { g } else { e.violation + g },
                lcc_eur_per_year: e.lcc_eur_per_km * km,
                co2_t_per_year: e.co2_wtw_kg_per_km * km / 1e3,
                investment_eur: e.capital_eur * fleet,
                origin_kwh_per_day: d.origin_kwh * fleet,
                destination_kwh_per_day: d.destination_kwh * fleet,
            }
        };
        let battery = c.design().size("battery_kwh");
        let none = base(0.0, 0.0, day(e, line, battery, 0.0, 0.0, prices));
        if !plug_in[e.candidate] || !e.feasible || none.feasible {
            out.push(none);
            continue;
        }
        // The least charger powers that make the day hold (a Pareto set over the two termini).
        let mut levels = vec![0.0];
        levels.extend(&prices.levels);
        let mut kept: Vec<LineOption> = Vec::new();
        for &po in &levels {
            for &pd in &levels {
                if kept.iter().any(|k| k.origin_kw <= po && k.destination_kw <= pd) {
                    continue;
                }
                let o = base(po, pd, day(e, line, battery, po, pd, prices));
                if o.feasible {
                    kept.push(o);
                }
            }
        }
        if kept.is_empty() {
            // None holds: the strongest chargers say how far off it is.
            let top = *prices.levels.last().unwrap_or(&0.0);
            out.push(base(top, top, day(e, line, battery, top, top, prices)));
        } else {
            out.extend(kept);
        }
    }
    out
}

/// A facility: a charger at a station, or an island on a section.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Facility {
    Charger(String),
    Island(String),
}

fn facilities(line: &Line, o: &LineOption, columns: &[Evaluated]) -> Vec<Facility> {
    let mut f = Vec::new();
    if o.origin_kw > 0.0 {
        f.push(Facility::Charger(line.origin.id.clone()));
    }
    if o.destination_kw > 0.0 {
        f.push(Facility::Charger(line.destination.id.clone()));
    }
    if columns[o.column].island
        && let Some(s) = &line.island
    {
        f.push(Facility::Island(s.key.clone()));
    }
    f
}

/// A charger as the network builds it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChargerBuilt {
    pub station: String,
    pub name: String,
    pub lon: Option<f64>,
    pub lat: Option<f64>,
    pub power_kw: f64,
    pub points: u32,
    pub lines: Vec<String>,
    pub energy_kwh_per_day: f64,
    /// Of the points' time from the first train's arrival to the last one's departure, the
    /// share trains stand at them.
    pub occupancy_share: f64,
    pub capital_eur: f64,
    pub eur_per_year: f64,
}

/// An island as the network builds it.
#[derive(Debug, Clone, PartialEq)]
pub struct IslandBuilt {
    pub section: String,
    pub from: String,
    pub to: String,
    pub length_m: f64,
    pub lines: Vec<String>,
    pub capital_eur: f64,
    pub eur_per_year: f64,
}

/// A network design's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Totals {
    pub lcc_eur_per_year: f64,
    pub co2_t_per_year: f64,
    pub investment_eur: f64,
    pub infrastructure_eur_per_year: f64,
    pub feasible: bool,
    pub violation: f64,
    pub infeasible_lines: usize,
    /// Trains the network runs: every line's fleet.
    pub fleet: u32,
    pub chargers: Vec<ChargerBuilt>,
    pub islands: Vec<IslandBuilt>,
}

/// The most trains standing at once among `intervals` ([start, end)): a sweep, ends first
/// where an arrival meets a departure.
pub fn peak_overlap(intervals: &[(f64, f64)]) -> (u32, f64, f64) {
    let mut events: Vec<(f64, i32)> = Vec::with_capacity(intervals.len() * 2);
    let mut busy = 0.0;
    for &(a, b) in intervals {
        if b > a {
            events.push((a, 1));
            events.push((b, -1));
            busy += b - a;
        }
    }
    events.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let (mut now, mut peak) = (0i32, 0i32);
    for (_, d) in &events {
        now += d;
        peak = peak.max(now);
    }
    let span = match (events.first(), events.last()) {
        (Some(f), Some(l)) => l.0 - f.0,
        _ => 0.0,
    };
    (peak.max(0) as u32, busy, span)
}

/// The problem the search works on: lines, their columns and options.
pub struct Problem<'a> {
    pub lines: &'a [Line],
    pub columns: &'a [Vec<Evaluated>],
    pub options: Vec<Vec<LineOption>>,
    pub prices: &'a Prices,
    /// Each (line, side) → the times its trains stand there.
    standing: Vec<[Vec<(f64, f64)>; 2]>,
    facilities: Vec<Vec<Vec<Facility>>>,
}

impl<'a> Problem<'a> {
    pub fn new(
        lines: &'a [Line],
        columns: &'a [Vec<Evaluated>],
        options: Vec<Vec<LineOption>>,
        prices: &'a Prices,
    ) -> Self {
        let standing = lines.iter().map(|l| [l.standing(true), l.standing(false)]).collect();
        let facilities = lines
            .iter()
            .zip(&options)
            .zip(columns)
            .map(|((l, os), cs)| os.iter().map(|o| facilities(l, o, cs)).collect())
            .collect();
        Problem { lines, columns, options, prices, standing, facilities }
    }

    /// The users of a charger at `station`: (line, at its origin, power asked), among `only`
    /// where given (a line alone).
    fn charger_users(&self, station: &str, choice: &[usize]) -> Vec<(usize, bool, f64)> {
        self.charger_users_among(station, choice, None)
    }

    fn charger_users_among(&self, station: &str, choice: &[usize], only: Option<usize>) -> Vec<(usize, bool, f64)> {
        let mut u = Vec::new();
        for (l, &o) in choice.iter().enumerate() {
            if only.is_some_and(|k| k != l) {
                continue;
            }
            let opt = &self.options[l][o];
            let line = &self.lines[l];
            if opt.origin_kw > 0.0 && line.origin.id == station {
                u.push((l, true, opt.origin_kw));
            }
            if opt.destination_kw > 0.0 && line.destination.id == station {
                u.push((l, false, opt.destination_kw));
            }
        }
        u
    }

    /// A charger at `station` for `users`: its power, points, capital and what else it has.
    fn charger(&self, station: &str, users: &[(usize, bool, f64)], choice: &[usize]) -> Option<ChargerBuilt> {
        if users.is_empty() {
            return None;
        }
        let power_kw = users.iter().map(|u| u.2).fold(0.0, f64::max);
        let intervals: Vec<(f64, f64)> =
            users.iter().flat_map(|&(l, origin, _)| self.standing[l][usize::from(!origin)].iter().copied()).collect();
        let (points, busy, span) = peak_overlap(&intervals);
        let points = points.max(1);
        let capital_eur = self.prices.charger_site_eur + f64::from(points) * power_kw * self.prices.charger_eur_per_kw;
        let mut lines: Vec<String> = users.iter().map(|u| self.lines[u.0].id.clone()).collect();
        lines.dedup();
        let energy: f64 = users
            .iter()
            .map(|&(l, origin, _)| {
                let o = &self.options[l][choice[l]];
                if origin { o.origin_kwh_per_day } else { o.destination_kwh_per_day }
            })
            .sum();
        let line = &self.lines[users[0].0];
        let stop = if users[0].1 { &line.origin } else { &line.destination };
        Some(ChargerBuilt {
            station: station.to_string(),
            name: stop.name.clone(),
            lon: stop.lon,
            lat: stop.lat,
            power_kw,
            points,
            lines,
            energy_kwh_per_day: energy,
            occupancy_share: if span > 0.0 { (busy / (f64::from(points) * span)).min(1.0) } else { f64::NAN },
            capital_eur,
            eur_per_year: capital_eur * self.prices.charger_share_per_year,
        })
    }

    fn island(&self, key: &str, choice: &[usize]) -> Option<IslandBuilt> {
        self.island_among(key, choice, None)
    }

    fn island_among(&self, key: &str, choice: &[usize], only: Option<usize>) -> Option<IslandBuilt> {
        let users: Vec<usize> = (0..choice.len())
            .filter(|&l| only.is_none_or(|k| k == l))
            .filter(|&l| self.facilities[l][choice[l]].contains(&Facility::Island(key.into())))
            .collect();
        let site = self.lines[*users.first()?].island.as_ref()?;
        let capital_eur = self.prices.island_capital_eur(site.length_m);
        Some(IslandBuilt {
            section: key.to_string(),
            from: site.from.clone(),
            to: site.to.clone(),
            length_m: site.length_m,
            lines: users.iter().map(|&l| self.lines[l].id.clone()).collect(),
            capital_eur,
            eur_per_year: capital_eur * self.prices.island_share_per_year,
        })
    }

    /// Cost a year of one facility under `choice`, and whether it can be built.
    fn facility_cost(&self, f: &Facility, choice: &[usize]) -> (f64, f64) {
        match f {
            Facility::Charger(s) => match self.charger(s, &self.charger_users(s, choice), choice) {
                Some(c) => {
                    let over =
                        f64::from(c.points.saturating_sub(self.prices.max_points)) / f64::from(self.prices.max_points);
                    (c.eur_per_year, over)
                }
                None => (0.0, 0.0),
            },
            Facility::Island(k) => (self.island(k, choice).map_or(0.0, |i| i.eur_per_year), 0.0),
        }
    }

    /// Every figure of a network design.
    pub fn totals(&self, choice: &[usize]) -> Totals {
        self.totals_among(choice, None)
    }

    /// Every figure of the lines' choices each taken alone, with its own chargers and islands:
    /// the sum of the lines' own optima when each chose its best alone.
    pub fn totals_alone(&self, choice: &[usize]) -> Totals {
        let mut t = self.totals_among(choice, Some(0));
        for l in 1..choice.len() {
            let u = self.totals_among(choice, Some(l));
            t.lcc_eur_per_year += u.lcc_eur_per_year;
            t.co2_t_per_year += u.co2_t_per_year;
            t.investment_eur += u.investment_eur;
            t.infrastructure_eur_per_year += u.infrastructure_eur_per_year;
            t.violation += u.violation;
            t.infeasible_lines += u.infeasible_lines;
            t.chargers.extend(u.chargers);
            t.islands.extend(u.islands);
        }
        t.fleet = self.lines.iter().map(|l| l.service.vehicles.max(1)).sum();
        t.feasible = t.violation <= 0.0 && t.infeasible_lines == 0;
        t
    }

    fn totals_among(&self, choice: &[usize], only: Option<usize>) -> Totals {
        let mut t = Totals {
            lcc_eur_per_year: 0.0,
            co2_t_per_year: 0.0,
            investment_eur: 0.0,
            infrastructure_eur_per_year: 0.0,
            feasible: true,
            violation: 0.0,
            infeasible_lines: 0,
            fleet: self.lines.iter().map(|l| l.service.vehicles.max(1)).sum(),
            chargers: Vec::new(),
            islands: Vec::new(),
        };
        let mut used: BTreeSet<Facility> = BTreeSet::new();
        for (l, &o) in choice.iter().enumerate() {
            if only.is_some_and(|k| k != l) {
                continue;
            }
            let opt = &self.options[l][o];
            t.lcc_eur_per_year += opt.lcc_eur_per_year;
            t.co2_t_per_year += opt.co2_t_per_year;
            t.investment_eur += opt.investment_eur;
            if !opt.feasible {
                t.infeasible_lines += 1;
                t.violation += if opt.violation.is_finite() { opt.violation } else { 1e6 };
            }
            used.extend(self.facilities[l][o].iter().cloned());
        }
        for f in &used {
            match f {
                Facility::Charger(s) => {
                    if let Some(c) = self.charger(s, &self.charger_users_among(s, choice, only), choice) {
                        if c.points > self.prices.max_points {
                            t.violation +=
                                f64::from(c.points - self.prices.max_points) / f64::from(self.prices.max_points);
                        }
                        t.infrastructure_eur_per_year += c.eur_per_year;
                        t.investment_eur += c.capital_eur;
                        t.chargers.push(c);
                    }
                }
                Facility::Island(k) => {
                    if let Some(i) = self.island_among(k, choice, only) {
                        t.infrastructure_eur_per_year += i.eur_per_year;
                        t.investment_eur += i.capital_eur;
                        t.islands.push(i);
                    }
                }
            }
        }
        t.lcc_eur_per_year += t.infrastructure_eur_per_year;
        t.feasible = t.violation <= 0.0 && t.infeasible_lines == 0;
        t
    }

    /// The network's cost a year under `choice`, as a sum that changes locally: lines' own
    /// costs plus each facility's; infeasibility as a penalty the search avoids first.
    fn objective(&self, choice: &[usize]) -> (f64, f64) {
        let t = self.totals(choice);
        (t.violation + t.infeasible_lines as f64, t.lcc_eur_per_year)
    }

    /// The change in (violation, cost) when line `l` switches to option `o`.
    fn delta(&self, choice: &mut [usize], l: usize, o: usize) -> (f64, f64) {
        let old = choice[l];
        if old == o {
            return (0.0, 0.0);
        }
        let touched: BTreeSet<Facility> =
            self.facilities[l][old].iter().chain(&self.facilities[l][o]).cloned().collect();
        let measure = |choice: &[usize], opt: &LineOption| {
            let (mut cost, mut over) =
                (opt.lcc_eur_per_year, if opt.feasible { 0.0 } else { 1.0 + opt.violation.min(1e6) });
            for f in &touched {
                let (c, v) = self.facility_cost(f, choice);
                cost += c;
                over += v;
            }
            (over, cost)
        };
        let before = measure(choice, &self.options[l][old]);
        choice[l] = o;
        let after = measure(choice, &self.options[l][o]);
        choice[l] = old;
        (after.0 - before.0, after.1 - before.1)
    }

    /// Each line's cheapest option alone (infeasible ones only when it has no other), ties
    /// to the one whose chargers' stations most lines could use.
    pub fn alone(&self, allowed: &[Vec<usize>]) -> Vec<usize> {
        let mut popularity: BTreeMap<&Facility, usize> = BTreeMap::new();
        for (l, os) in allowed.iter().enumerate() {
            let mut seen = BTreeSet::new();
            for &o in os {
                for f in &self.facilities[l][o] {
                    if seen.insert(f) {
                        *popularity.entry(f).or_default() += 1;
                    }
                }
            }
        }
        allowed
            .iter()
            .enumerate()
            .map(|(l, os)| {
                let mut best: Option<(usize, (f64, f64, i64))> = None;
                for &o in os {
                    let opt = &self.options[l][o];
                    let mut choice = vec![usize::MAX; self.lines.len()];
                    choice[l] = o;
                    let infra: f64 = self.facilities[l][o]
                        .iter()
                        .map(|f| match f {
                            Facility::Charger(s) => {
                                let users = self.charger_users_of(l, o, s);
                                self.charger_alone(s, &users, l, o).map_or(0.0, |c| c.eur_per_year)
                            }
                            Facility::Island(_) => self.lines[l].island.as_ref().map_or(0.0, |s| {
                                self.prices.island_capital_eur(s.length_m) * self.prices.island_share_per_year
                            }),
                        })
                        .sum();
                    let shared: i64 = self.facilities[l][o].iter().map(|f| popularity[f] as i64).sum();
                    let v = if opt.feasible { 0.0 } else { 1.0 + opt.violation.min(1e6) };
                    let key = (v, opt.lcc_eur_per_year + infra, -shared);
                    let better = match &best {
                        None => true,
                        Some((_, b)) => {
                            key.0 < b.0
                                || (key.0 == b.0
                                    && (key.1 < b.1 - 1e-9 || ((key.1 - b.1).abs() <= 1e-9 && key.2 < b.2)))
                        }
                    };
                    if better {
                        best = Some((o, key));
                    }
                }
                best.map_or(0, |b| b.0)
            })
            .collect()
    }

    fn charger_users_of(&self, l: usize, o: usize, station: &str) -> Vec<(usize, bool, f64)> {
        let opt = &self.options[l][o];
        let line = &self.lines[l];
        let mut u = Vec::new();
        if opt.origin_kw > 0.0 && line.origin.id == station {
            u.push((l, true, opt.origin_kw));
        }
        if opt.destination_kw > 0.0 && line.destination.id == station {
            u.push((l, false, opt.destination_kw));
        }
        u
    }

    fn charger_alone(&self, station: &str, users: &[(usize, bool, f64)], l: usize, o: usize) -> Option<ChargerBuilt> {
        let mut choice = vec![0; self.lines.len()];
        choice[l] = o;
        self.charger(station, users, &choice)
    }

    /// From `start`, best responses and consolidations until nothing improves.
    pub fn shared(&self, allowed: &[Vec<usize>], start: &[usize]) -> Vec<usize> {
        let mut choice = start.to_vec();
        let better = |d: (f64, f64)| d.0 < -1e-12 || (d.0 <= 1e-12 && d.1 < -1e-6);
        for _round in 0..20 {
            let mut improved = false;
            // Best responses.
            for _pass in 0..20 {
                let mut moved = false;
                for l in 0..self.lines.len() {
                    let mut best = (choice[l], (0.0, 0.0));
                    for &o in &allowed[l] {
                        let d = self.delta(&mut choice, l, o);
                        if better((d.0 - best.1.0, d.1 - best.1.1)) {
                            best = (o, d);
                        }
                    }
                    if best.0 != choice[l] {
                        choice[l] = best.0;
                        moved = true;
                        improved = true;
                    }
                }
                if !moved {
                    break;
                }
            }
            // Consolidation: every line that can use a facility moved onto it at once.
            let mut all: BTreeSet<&Facility> = BTreeSet::new();
            for (l, os) in allowed.iter().enumerate() {
                for &o in os {
                    all.extend(self.facilities[l][o].iter());
                }
            }
            let current = self.objective(&choice);
            let mut best: Option<(Vec<usize>, (f64, f64))> = None;
            for f in all {
                let mut trial = choice.clone();
                for l in 0..self.lines.len() {
                    if self.facilities[l][trial[l]].contains(f) {
                        continue;
                    }
                    let mut pick: Option<(usize, (f64, f64))> = None;
                    for &o in allowed[l].iter().filter(|&&o| self.facilities[l][o].contains(f)) {
                        let d = self.delta(&mut trial, l, o);
                        if pick.as_ref().is_none_or(|p| better((d.0 - p.1.0, d.1 - p.1.1))) {
                            pick = Some((o, d));
                        }
                    }
                    if let Some((o, _)) = pick
                        && self.options[l][o].feasible
                    {
                        trial[l] = o;
                    }
                }
                let score = self.objective(&trial);
                let reference = best.as_ref().map_or(current, |b| b.1);
                if better((score.0 - reference.0, score.1 - reference.1)) {
                    best = Some((trial, score));
                }
            }
            if let Some((trial, _)) = best {
                choice = trial;
                improved = true;
            }
            if !improved {
                break;
            }
        }
        choice
    }
}
