//! The network's per-line evaluations ("columns"), the part that runs as shards: every
//! candidate vehicle, with and without a wire island on the line's longest unwired section,
//! driven on the line through the design framework's charge-neutral inner loop with the
//! chargers left to the network (`DesignSpace::network_day`). A line's columns are written to
//! `OUT/network/columns/region=R/track=T/part-0.parquet` under a fingerprint of everything
//! they depend on, so that shards compute them and the master only reads them. What it is
//! not: the choice among them (`master`).

use std::path::Path;

use anyhow::Context;
use polars::prelude::{Column as PlColumn, DataFrame, DataType};
use rayon::prelude::*;

use super::lines::{Line, with_island};
use crate::design::config::DesignConfig;
use crate::design::framework::{Design, DesignSpace, Extra, N_SIZES, SIZE_VARIABLES};
use crate::optimize::Inputs;
use crate::output::hive::{TMP_DIR, partition, stage_table};

/// The most candidate vehicles one architecture offers the network: the lines' own best
/// designs, spread over their sizes, and their envelope [E] (more add evaluations, rarely a
/// cheaper network).
pub const MAX_CANDIDATES: usize = 6;

/// A vehicle the network may buy: an architecture and its sizes.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub architecture: usize,
    pub sizes: [Option<f64>; N_SIZES],
    /// Which lines' own best it is (empty for the envelope of them).
    pub from_lines: Vec<String>,
    /// Offered to every line (one of the spread and the envelope), or only to the lines it is
    /// the own best of: so that with a fleet per line each line keeps its own optimum however
    /// many lines the network has, and a single type is still chosen among a few.
    pub network_wide: bool,
}

impl Candidate {
    pub fn design(&self) -> Design {
        Design { architecture: self.architecture, sizes: self.sizes }
    }
    /// What a line's columns depend on: the design (whether the line runs it is the
    /// fingerprint's, per line; whether every line does is the master's, not the columns').
    fn key(&self) -> String {
        format!("{}:{:?}", self.architecture, self.sizes)
    }

    /// Whether `line` runs this candidate in its columns.
    pub fn offered_to(&self, line: &str) -> bool {
        self.network_wide || self.from_lines.iter().any(|l| l == line)
    }
}

/// Candidates from each line's best design per architecture (`best/`): per
/// architecture the distinct ones (the charging power zeroed — chargers are the network's).
/// At most [`MAX_CANDIDATES`] of them, spread over their order, and the component-wise
/// largest (which a single fleet type needs to serve every line) are offered to every line;
/// the rest only to their own lines. In architecture order, the network-wide ones first.
pub fn candidates(best: &[(String, Design)], n_architectures: usize) -> Vec<Candidate> {
    let charging = SIZE_VARIABLES.iter().position(|v| *v == "stationary_charging_kw");
    let mut out = Vec::new();
    for a in 0..n_architectures {
        let mut own: Vec<Candidate> = Vec::new();
        for (line, d) in best.iter().filter(|(_, d)| d.architecture == a) {
            let mut sizes = d.sizes;
            if let Some(k) = charging
                && sizes[k].is_some()
            {
                sizes[k] = Some(0.0);
            }
            match own.iter_mut().find(|c| c.sizes == sizes) {
                Some(c) => c.from_lines.push(line.clone()),
                None => {
                    own.push(Candidate { architecture: a, sizes, from_lines: vec![line.clone()], network_wide: false })
                }
            }
        }
        if own.is_empty() {
            continue;
        }
        own.sort_by(|x, y| x.sizes.partial_cmp(&y.sizes).unwrap_or(std::cmp::Ordering::Equal));
        let mut envelope = own[0].sizes;
        for c in &own {
            for (e, s) in envelope.iter_mut().zip(c.sizes) {
                *e = match (*e, s) {
                    (Some(x), Some(y)) => Some(x.max(y)),
                    (x, y) => x.or(y),
                };
            }
        }
        let spread: Vec<usize> = if own.len() < MAX_CANDIDATES {
            (0..own.len()).collect()
        } else {
            let n = MAX_CANDIDATES - 1;
            (0..n).map(|i| i * (own.len() - 1) / (n - 1)).collect()
        };
        for &i in &spread {
            own[i].network_wide = true;
        }
        let (mut picked, rest): (Vec<Candidate>, Vec<Candidate>) = own.into_iter().partition(|c| c.network_wide);
        if !picked.iter().any(|c| c.sizes == envelope) {
            picked.push(Candidate { architecture: a, sizes: envelope, from_lines: Vec::new(), network_wide: true });
        }
        out.extend(picked);
        out.extend(rest);
    }
    out
}

/// One candidate driven on one line, with or without its island: what the master needs.
/// Numbers not computed are NaN (null in the table).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    pub candidate: usize,
    pub island: bool,
    /// The run and inner loop hold every constraint but the day at the chargers.
    pub feasible: bool,
    pub violation: f64,
    pub failure: String,
    pub lcc_eur_per_km: f64,
    pub co2_wtw_kg_per_km: f64,
    pub capital_eur: f64,
    pub energy_kwh_per_km: f64,
    pub electricity_kwh: f64,
    pub diesel_l: f64,
    pub hydrogen_kg: f64,
    pub running_time_s: f64,
    pub storage_usable_kwh: f64,
    pub storage_start_kwh: f64,
    pub storage_end_kwh: f64,
    pub storage_run_min_kwh: f64,
    pub storage_floor_kwh: f64,
    pub storage_charge_efficiency: f64,
}

/// Every column of one line.
pub fn evaluate_line(line: &Line, candidates: &[Candidate], inputs: &Inputs, supply_kw: f64) -> Vec<Evaluated> {
    let config = DesignConfig { service: line.service.per_train, ..inputs.config.clone() };
    let space = |track| DesignSpace {
        track,
        catalog: inputs.catalog.clone(),
        components: inputs.components.clone(),
        config: config.clone(),
        network_day: true,
        envelopes: Default::default(),
    };
    let plain = space(line.track.clone());
    let island = line.island.as_ref().map(|site| space(with_island(&line.track, site, supply_kw)));
    let mut jobs: Vec<(usize, bool)> = Vec::new();
    for (i, c) in candidates.iter().enumerate().filter(|(_, c)| c.offered_to(&line.id)) {
        jobs.push((i, false));
        if island.is_some() && inputs.catalog.architectures[c.architecture].has("overhead_line") {
            jobs.push((i, true));
        }
    }
    jobs.par_iter()
        .map(|&(i, with)| {
            let s = if with { island.as_ref().unwrap_or(&plain) } else { &plain };
            let r = s.evaluate(&candidates[i].design(), None);
            let e: Extra = r.extra;
            let violation: f64 = r.constraints.iter().map(|g| g.max(0.0)).sum();
            let violation = if violation.is_finite() { violation } else { f64::INFINITY };
            let m = r.metrics.as_ref();
            Evaluated {
                candidate: i,
                island: with,
                feasible: m.is_some() && violation <= 0.0,
                violation,
                failure: crate::design::framework::FAILURES
                    [(e.failure_code as usize).min(crate::design::framework::FAILURES.len() - 1)]
                .to_string(),
                lcc_eur_per_km: m.map_or(f64::NAN, |m| m.lcc_eur_per_km),
                co2_wtw_kg_per_km: m.map_or(f64::NAN, |m| m.co2_wtw_kg_per_km),
                capital_eur: m.map_or(f64::NAN, |m| m.capital_eur),
                energy_kwh_per_km: e.energy_kwh_per_km,
                electricity_kwh: e.electricity_kwh,
                diesel_l: e.diesel_l,
                hydrogen_kg: e.hydrogen_kg,
                running_time_s: e.running_time_s,
                storage_usable_kwh: e.storage_usable_kwh,
                storage_start_kwh: e.storage_start_kwh,
                storage_end_kwh: e.storage_end_kwh,
                storage_run_min_kwh: e.storage_run_min_kwh,
                storage_floor_kwh: e.storage_floor_kwh,
                storage_charge_efficiency: e.storage_charge_efficiency,
            }
        })
        .collect()
}

/// The fingerprint of a line's columns: the track, the settings, the line's service and the
/// candidates (which come from every line's best), each with whether this line runs it.
pub fn fingerprint(line: &Line, candidates: &[Candidate], inputs: &Inputs, supply_kw: f64) -> String {
    let keys: Vec<String> = candidates.iter().map(|c| format!("{}:{}", c.key(), c.offered_to(&line.id))).collect();
    let service = format!("{:?}/{supply_kw}", line.service);
    crate::optimize::fingerprint(&[
        &line.bytes,
        &inputs.config_bytes,
        service.as_bytes(),
        keys.join(";").as_bytes(),
        env!("CARGO_PKG_VERSION").as_bytes(),
        crate::output::parquet::SCHEMA_VERSION.as_bytes(),
        ddm::MODEL_VERSION.as_bytes(),
    ])
}

const NUMBERS: [&str; 17] = [
    "violation",
    "lcc_eur_per_km",
    "co2_wtw_kg_per_km",
    "capital_eur",
    "energy_kwh_per_km",
    "electricity_kwh",
    "diesel_l",
    "hydrogen_kg",
    "running_time_s",
    "storage_usable_kwh",
    "storage_start_kwh",
    "storage_end_kwh",
    "storage_run_min_kwh",
    "storage_floor_kwh",
    "storage_charge_efficiency",
    "candidate_f",
    "island_f",
];

fn numbers(e: &Evaluated) -> [f64; 17] {
    [
        e.violation,
        e.lcc_eur_per_km,
        e.co2_wtw_kg_per_km,
        e.capital_eur,
        e.energy_kwh_per_km,
        e.electricity_kwh,
        e.diesel_l,
        e.hydrogen_kg,
        e.running_time_s,
        e.storage_usable_kwh,
        e.storage_start_kwh,
        e.storage_end_kwh,
        e.storage_run_min_kwh,
        e.storage_floor_kwh,
        e.storage_charge_efficiency,
        e.candidate as f64,
        if e.island { 1.0 } else { 0.0 },
    ]
}

/// Write a line's columns (staged: the file appears whole or not at all).
pub fn write(out: &Path, region: &str, line: &Line, hash: &str, rows: &[Evaluated]) -> anyhow::Result<()> {
    let n = rows.len();
    let mut cols = vec![
        PlColumn::new("track".into(), vec![line.id.as_str(); n]),
        PlColumn::new("candidate".into(), rows.iter().map(|r| r.candidate as u32).collect::<Vec<_>>()),
        PlColumn::new("island".into(), rows.iter().map(|r| r.island).collect::<Vec<_>>()),
        PlColumn::new("feasible".into(), rows.iter().map(|r| r.feasible).collect::<Vec<_>>()),
        PlColumn::new("failure".into(), rows.iter().map(|r| r.failure.as_str()).collect::<Vec<_>>()),
    ];
    let values: Vec<[f64; 17]> = rows.iter().map(numbers).collect();
    for (k, name) in NUMBERS.iter().enumerate().take(15) {
        cols.push(PlColumn::new(
            (*name).into(),
            values.iter().map(|v| crate::optimize::finite(v[k])).collect::<Vec<Option<f64>>>(),
        ));
    }
    cols.push(PlColumn::new("input_hash".into(), vec![hash; n]));
    let df = DataFrame::new(n, cols).map_err(|e| anyhow::anyhow!("network columns table: {e}"))?;
    let mut staged = ddm::atomic::Staged::new(&out.join(TMP_DIR));
    let path = partition(&out.join("network"), "columns", region, &line.id);
    stage_table(&mut staged, &path, df)?;
    staged.commit().with_context(|| format!("writing {}", path.display()))
}

/// A line's columns as written, if they were written under `hash`.
pub fn read(out: &Path, region: &str, line: &Line, hash: &str) -> Option<Vec<Evaluated>> {
    let path = partition(&out.join("network"), "columns", region, &line.id);
    if !path.exists() {
        return None;
    }
    let df = crate::output::parquet::read_checked(&path).ok()?;
    let h = df.column("input_hash").ok()?.str().ok()?.get(0)?.to_string();
    if h != hash {
        return None;
    }
    let f = |name: &str| -> Option<Vec<f64>> {
        let c = df.column(name).ok()?.cast(&DataType::Float64).ok()?;
        let c = c.f64().ok()?;
        Some((0..c.len()).map(|i| c.get(i).unwrap_or(f64::NAN)).collect())
    };
    let candidate = f("candidate")?;
    let flags = |name: &str| -> Option<Vec<bool>> {
        let c = df.column(name).ok()?.bool().ok()?.clone();
        Some((0..c.len()).map(|i| c.get(i).unwrap_or(false)).collect())
    };
    let (island, feasible) = (flags("island")?, flags("feasible")?);
    let failure: Vec<String> = {
        let c = df.column("failure").ok()?.cast(&DataType::String).ok()?;
        let c = c.str().ok()?;
        (0..c.len()).map(|i| c.get(i).unwrap_or("").to_string()).collect()
    };
    let cols: Vec<Vec<f64>> = NUMBERS.iter().take(15).map(|n| f(n)).collect::<Option<_>>()?;
    Some(
        (0..df.height())
            .map(|i| {
                let v = |k: usize| cols[k][i];
                Evaluated {
                    candidate: candidate[i] as usize,
                    island: island[i],
                    feasible: feasible[i],
                    failure: failure[i].clone(),
                    // Null was infinite (a design the framework could not judge) or not computed.
                    violation: if v(0).is_nan() { f64::INFINITY } else { v(0) },
                    lcc_eur_per_km: v(1),
                    co2_wtw_kg_per_km: v(2),
                    capital_eur: v(3),
                    energy_kwh_per_km: v(4),
                    electricity_kwh: v(5),
                    diesel_l: v(6),
                    hydrogen_kg: v(7),
                    running_time_s: v(8),
                    storage_usable_kwh: v(9),
                    storage_start_kwh: v(10),
                    storage_end_kwh: v(11),
                    storage_run_min_kwh: v(12),
                    storage_floor_kwh: v(13),
                    storage_charge_efficiency: v(14),
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_line_keeps_its_own_best_and_a_few_are_offered_to_all() {
        // Twelve lines, each with its own battery size (architecture 1), one diesel shared
        // by all (architecture 0): the diesel is one candidate for every line; of the twelve
        // batteries, MAX_CANDIDATES − 1 spread ones and their envelope go to every line, and
        // each line still runs its own.
        let mut sizes = [None; N_SIZES];
        sizes[0] = Some(500.0);
        let mut best: Vec<(String, Design)> =
            (0..12).map(|l| (format!("line-{l}"), Design { architecture: 0, sizes })).collect();
        for l in 0..12 {
            let mut s = [None; N_SIZES];
            // Battery up, a second size down: their envelope is no line's own design.
            s[1] = Some(100.0 + 10.0 * l as f64);
            s[2] = Some(50.0 - 2.0 * l as f64);
            best.push((format!("line-{l}"), Design { architecture: 1, sizes: s }));
        }
        let c = candidates(&best, 2);
        let diesel: Vec<&Candidate> = c.iter().filter(|c| c.architecture == 0).collect();
        assert_eq!(diesel.len(), 1);
        assert!(diesel[0].network_wide && diesel[0].from_lines.len() == 12);
        let wide = c.iter().filter(|c| c.architecture == 1 && c.network_wide).count();
        assert_eq!(wide, MAX_CANDIDATES, "the spread ones and the envelope");
        let envelope = c.iter().find(|c| c.architecture == 1 && c.from_lines.is_empty()).unwrap();
        assert_eq!((envelope.sizes[1], envelope.sizes[2]), (Some(210.0), Some(50.0)), "the largest of each");
        for l in 0..12 {
            let line = format!("line-{l}");
            let own = c.iter().filter(|c| c.architecture == 1 && c.from_lines.contains(&line)).count();
            assert_eq!(own, 1, "{line} runs its own battery");
            let offered = c.iter().filter(|c| c.architecture == 1 && c.offered_to(&line)).count();
            assert!(offered == MAX_CANDIDATES || offered == MAX_CANDIDATES + 1, "{line}: {offered}");
        }
        assert_eq!(c.iter().filter(|c| c.architecture == 1).count(), 12 + 1, "each battery once, and the envelope");
    }
}
