//! One track's optimisation: one NSGA-II run per architecture of the catalogue on its own
//! variables (the population shared out), the front as the non-dominated feasible subset of
//! every design evaluated, each architecture's best; written under the track's lock, its
//! tables and plot staged and renamed into place together, the `runs/` row last.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use polars::prelude::{Column, DataFrame};
use rayon::prelude::*;

use super::rows::{DesignRow, design_frame};
use crate::design::catalog::{ArchitectureCatalog, ComponentCatalog};
use crate::design::config::DesignConfig;
use crate::design::framework::{DesignSpace, TrackProblem};
use crate::output::hive::{TMP_DIR, partition, previous_hash, stage_table, write_table};

/// Inputs shared by every track of a run.
pub struct Inputs {
    pub catalog: ArchitectureCatalog,
    pub components: ComponentCatalog,
    pub config: DesignConfig,
    /// Bytes of the three configuration files, for the input hash.
    pub config_bytes: Vec<u8>,
    /// Each line's own service, by track id (a batch reads `services.parquet` beside the
    /// tracks); a track without one runs under the design settings' `[service]`.
    pub services: std::collections::BTreeMap<String, LineService>,
}

/// A line's service as the optimisation uses it: what one of its trains runs (a year, a day)
/// and waits at a terminus, and what the whole line runs a year.
#[derive(Debug, Clone, Copy)]
pub struct LineService {
    pub per_train: crate::design::config::Service,
    pub annual_train_km: f64,
    pub vehicles: u32,
}

impl LineService {
    /// The design settings' service: one train, its `annual_km` the line's.
    pub fn default_of(config: &DesignConfig) -> LineService {
        LineService { per_train: config.service, annual_train_km: config.service.annual_km, vehicles: 1 }
    }
}

/// FNV-1a, 64 bit: a stable fingerprint of the inputs (not a security hash).
pub fn fingerprint(parts: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in *p {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h ^= 0xff;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Where a results folder's per-track locks are.
pub const LOCK_DIR: &str = ".torpa-locks";

/// A track another run is writing into the same results folder: this run leaves it alone.
#[derive(Debug)]
pub struct Busy {
    track: String,
    holder: ddm::atomic::Holder,
    out: PathBuf,
}

impl std::fmt::Display for Busy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let since = self
            .holder
            .since
            .and_then(|t| t.elapsed().ok())
            .map_or(String::new(), |a| format!(" for {:.0} s", a.as_secs_f64()));
        write!(
            f,
            "track {}: another torpa run (host {}, pid {}) is writing its results in {}{since}; this run leaves the \
             track alone — run again when that one has ended, or write into another --out",
            self.track,
            self.holder.host,
            self.holder.pid,
            self.out.display()
        )
    }
}

impl std::error::Error for Busy {}

pub struct Outcome {
    pub track_id: String,
    pub designs: usize,
    pub pareto: usize,
    pub seconds: f64,
    pub skipped: bool,
}

/// How a track's run shows its progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Show {
    /// One track (`torpa optimize`): a bar on a terminal, else a log line every tenth.
    Bar,
    /// A batch's track among others: a log line every 30 s of a long run, no bar.
    Log,
}

/// Optimise one track, read from `name` (errors name it) and recorded as `source` in `runs/`;
/// with `resume`, a track whose input fingerprint is unchanged is skipped.
#[allow(clippy::too_many_arguments)]
pub fn optimize_track(
    name: &str,
    source: &str,
    bytes: &[u8],
    region: &str,
    inputs: &Inputs,
    out: &Path,
    resume: bool,
    show: Show,
) -> anyhow::Result<Outcome> {
    let text = std::str::from_utf8(bytes).with_context(|| format!("{name}: not UTF-8"))?;
    let track = ddm::track::read_track_str(text, name)?;
    // The table schema and the model's version are part of the fingerprint: a folder written
    // under an older schema or model is rebuilt track by track, never left mixed with the new.
    let service = inputs.services.get(&track.id).copied().unwrap_or_else(|| LineService::default_of(&inputs.config));
    let service_key = format!("{:?}", service);
    let hash = fingerprint(&[
        bytes,
        &inputs.config_bytes,
        service_key.as_bytes(),
        env!("CARGO_PKG_VERSION").as_bytes(),
        crate::output::parquet::SCHEMA_VERSION.as_bytes(),
        ddm::MODEL_VERSION.as_bytes(),
    ]);
    // One writer per track and results folder: two runs into one folder never mix a track's
    // tables (shards of one run write disjoint tracks and never meet here).
    let lock_path = out.join(LOCK_DIR).join(format!("region={region}~track={}.lock", track.id));
    let _lock = match ddm::atomic::lock(&lock_path).with_context(|| format!("locking {}", lock_path.display()))? {
        Ok(lock) => lock,
        Err(holder) => return Err(Busy { track: track.id.clone(), holder, out: out.to_path_buf() }.into()),
    };
    let runs_path = partition(out, "runs", region, &track.id);
    if resume && previous_hash(&runs_path).as_deref() == Some(hash.as_str()) {
        return Ok(Outcome { track_id: track.id.clone(), designs: 0, pareto: 0, seconds: 0.0, skipped: true });
    }
    let started = Instant::now();
    let space = DesignSpace {
        track,
        catalog: inputs.catalog.clone(),
        components: inputs.components.clone(),
        config: DesignConfig { service: service.per_train, ..inputs.config.clone() },
        network_day: false,
        envelopes: Default::default(),
    };
    let o = &inputs.config.optimizer;
    let total = space.catalog.architectures.len()
        * population_per_architecture(o.population, space.catalog.architectures.len())
        * (o.generations + 1);
    let meter = Progress::new(&space.track.id, total, show);
    let runs = optimize_architectures(&space, &o.objectives, o.population, o.generations, o.seed, Some(&meter));
    meter.finish();
    let evaluations: usize = runs.iter().map(|r| r.evaluations).sum();
    let repeats: usize = runs.iter().map(|r| r.repeats).sum();
    let best: Vec<DesignRow> = runs.iter().filter_map(|r| best_of(&r.designs)).cloned().collect();
    let designs: Vec<DesignRow> = runs.into_iter().flat_map(|r| r.designs).collect();
    // The front of everything evaluated, not of the final populations: a design met early
    // and crowded out later still beats what dominates nothing (issue 20, item 1).
    let front = non_dominated(&designs);
    let track_id = space.track.id.clone();
    // A track's tables and plot are renamed into place together once all are written, the
    // runs row (the fingerprint a rerun resumes by) last: a full disk or a kill while writing
    // leaves the track as it was, and a rerun redoes it.
    let mut staged = ddm::atomic::Staged::new(&out.join(TMP_DIR));
    let line = super::rows::Line { annual_train_km: service.annual_train_km, fleet: service.vehicles };
    let table = |staged: &mut ddm::atomic::Staged, name: &str, rows: &[DesignRow]| {
        stage_table(staged, &partition(out, name, region, &track_id), design_frame(&space, &o.objectives, rows, line)?)
    };
    table(&mut staged, "designs", &designs)?;
    table(&mut staged, "pareto", &front)?;
    table(&mut staged, "best", &best)?;
    let names: Vec<String> = space.catalog.architectures.iter().map(|a| a.name.clone()).collect();
    let plot = crate::output::pareto::FrontPlot {
        title: &space.track.name,
        objectives: &o.objectives,
        architectures: &names,
        evaluated: designs.len(),
        cloud: designs.iter().filter(|r| on_front_candidate(r)).map(|r| r.individual.eval.objectives.clone()).collect(),
        front: front.iter().map(|r| (r.design.architecture, r.individual.eval.objectives.clone())).collect(),
    };
    let plot_path = out.join("plots").join(format!("region={region}")).join(format!("{track_id}.svg"));
    staged
        .add(&plot_path, crate::output::pareto::svg(&plot, None).as_bytes())
        .with_context(|| format!("writing {}", plot_path.display()))?;
    let seconds = started.elapsed().as_secs_f64();
    let runs = DataFrame::new(
        1,
        vec![
            Column::new("track".into(), [track_id.as_str()]),
            Column::new("track_source".into(), [source]),
            Column::new("train".into(), [inputs.config.train.name.as_str()]),
            Column::new("input_hash".into(), [hash.as_str()]),
            Column::new("torpa_version".into(), [env!("CARGO_PKG_VERSION")]),
            Column::new("population".into(), [o.population as u64]),
            Column::new(
                "population_per_architecture".into(),
                [population_per_architecture(o.population, space.catalog.architectures.len()) as u64],
            ),
            Column::new("generations".into(), [o.generations as u64]),
            Column::new("seed".into(), [o.seed]),
            crate::output::parquet::string_lists("objectives", &[o.objectives.clone()]),
            Column::new("evaluations".into(), [evaluations as u64]),
            Column::new("repeats".into(), [repeats as u64]),
            Column::new("pareto_designs".into(), [front.len() as u64]),
        ],
    )
    .map_err(|e| anyhow::anyhow!("runs table: {e}"))?;
    stage_table(&mut staged, &runs_path, runs)?;
    staged.commit().with_context(|| format!("writing the results of track {track_id} into {}", out.display()))?;
    // A track that succeeds has no error row any more (keyed by its id, or by its file's
    // stem when it did not read before).
    let _ = ddm::atomic::remove_with_empty_parents(&partition(out, "errors", region, &track_id), out);
    if let Some(stem) = Path::new(name).file_stem().map(|s| s.to_string_lossy().into_owned())
        && stem != track_id
        && ddm::track::is_path_safe_id(&stem)
    {
        let _ = ddm::atomic::remove_with_empty_parents(&partition(out, "errors", region, &stem), out);
    }
    Ok(Outcome { track_id, designs: designs.len(), pareto: front.len(), seconds, skipped: false })
}

/// Evaluations done of a track's run: a bar on a terminal (indicatif hides it elsewhere), and
/// a log line at every tenth, so that a run in a cluster shows it is alive.
pub struct Progress {
    track: String,
    total: usize,
    done: std::sync::atomic::AtomicUsize,
    bar: indicatif::ProgressBar,
    show: Show,
    started: std::time::Instant,
    /// Seconds since `started` of the last log line (a batch's).
    logged_s: std::sync::atomic::AtomicU64,
}

/// A batch logs a long track's progress this often, s (estimate: a few lines for a track of
/// minutes, none for the seconds most take).
const BATCH_PROGRESS_EVERY_S: u64 = 30;

impl Progress {
    fn new(track: &str, total: usize, show: Show) -> Progress {
        let bar = match show {
            Show::Bar => crate::logging::progress_bar(total as u64),
            Show::Log => indicatif::ProgressBar::hidden(),
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} designs, {elapsed} (eta {eta})")
                .expect("valid template"),
        );
        Progress {
            track: track.to_string(),
            total,
            done: Default::default(),
            bar,
            show,
            started: std::time::Instant::now(),
            logged_s: Default::default(),
        }
    }

    fn add(&self, n: usize) {
        use std::sync::atomic::Ordering;
        let before = self.done.fetch_add(n, Ordering::Relaxed);
        let after = before + n;
        self.bar.inc(n as u64);
        let tenth = |k: usize| k * 10 / self.total.max(1);
        match self.show {
            Show::Bar if self.bar.is_hidden() && tenth(after) > tenth(before) => {
                tracing::info!(track = %self.track, designs = after, of = self.total, "optimising");
            }
            Show::Log => {
                let now = self.started.elapsed().as_secs();
                let last = self.logged_s.load(Ordering::Relaxed);
                if now >= last + BATCH_PROGRESS_EVERY_S
                    && self.logged_s.compare_exchange(last, now, Ordering::Relaxed, Ordering::Relaxed).is_ok()
                {
                    tracing::info!(track = %self.track, designs = after, of = self.total, seconds = now, "optimising");
                }
            }
            _ => {}
        }
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// What optimising one architecture gave.
pub struct ArchitectureRun {
    /// Every design evaluated, in order, each once.
    pub designs: Vec<DesignRow>,
    pub evaluations: usize,
    /// Children that repeated an evaluated design (sizes on the catalogue's steps) and took
    /// its evaluation from the archive.
    pub repeats: usize,
}

/// Each architecture's share of the population: equal, at least 8 (NSGA-II needs a few to
/// keep a front's extremes and its middle).
pub fn population_per_architecture(population: usize, architectures: usize) -> usize {
    population.div_ceil(architectures.max(1)).max(8)
}

/// One NSGA-II run per architecture of the catalogue, on that architecture's variables,
/// in parallel; architecture `a` is seeded `seed + a`, so that results do not depend on
/// which thread runs which.
pub fn optimize_architectures(
    space: &DesignSpace,
    objectives: &[String],
    population: usize,
    generations: usize,
    seed: u64,
    progress: Option<&Progress>,
) -> Vec<ArchitectureRun> {
    let n = space.catalog.architectures.len();
    let population = population_per_architecture(population, n);
    (0..n)
        .into_par_iter()
        .map(|architecture| {
            let problem = TrackProblem { space, architecture, objectives: objectives.to_vec() };
            let nsga = optim::Nsga2 {
                population,
                generations,
                seed: seed.wrapping_add(architecture as u64),
                ..Default::default()
            };
            let mut designs = Vec::new();
            let pop = nsga.run_observed(&problem, |generation, evaluated, survivors| {
                if let Some(p) = progress {
                    // A generation's children, evaluated or taken from the archive.
                    p.add(survivors.individuals.len());
                }
                designs.extend(evaluated.iter().map(|i| DesignRow {
                    generation,
                    design: problem.decode(&i.x),
                    individual: i.clone(),
                }))
            });
            // -v: each architecture's run, its evaluations and best feasible life-cycle cost.
            let best = designs
                .iter()
                .filter(|r| r.individual.feasible())
                .map(|r| r.extra().lcc_eur_per_km)
                .filter(|v| v.is_finite())
                .reduce(f64::min);
            tracing::debug!(
                track = %space.track.id,
                architecture = %space.catalog.architectures[architecture].id,
                evaluations = pop.evaluations,
                repeats = pop.repeats,
                best_lcc_eur_per_km = best.map_or("none feasible".to_string(), |v| format!("{v:.3}")),
                "architecture optimised"
            );
            ArchitectureRun { designs, evaluations: pop.evaluations, repeats: pop.repeats }
        })
        .collect()
}

/// A design that may stand on the front: feasible, with every objective a number.
fn on_front_candidate(r: &DesignRow) -> bool {
    r.individual.feasible() && r.individual.eval.objectives.iter().all(|v| v.is_finite())
}

/// The candidates for the front ([`on_front_candidate`]) no other candidate dominates, in
/// their order.
fn non_dominated(rows: &[DesignRow]) -> Vec<DesignRow> {
    let candidates: Vec<&DesignRow> = rows.iter().filter(|r| on_front_candidate(r)).collect();
    let objectives: Vec<&[f64]> = candidates.iter().map(|r| r.individual.eval.objectives.as_slice()).collect();
    let keep = optim::nsga2::non_dominated(&objectives);
    candidates.into_iter().zip(keep).filter(|(_, k)| *k).map(|(r, _)| r.clone()).collect()
}

/// An architecture's best design: its lowest-LCC feasible one (the first of equals), or,
/// where none is feasible, the least infeasible one, so that the table says why.
fn best_of(designs: &[DesignRow]) -> Option<&DesignRow> {
    let lcc = |r: &DesignRow| r.extra().lcc_eur_per_km;
    let feasible = designs
        .iter()
        .filter(|r| r.individual.feasible() && lcc(r).is_finite())
        .reduce(|a, b| if lcc(b) < lcc(a) { b } else { a });
    feasible
        .or_else(|| designs.iter().reduce(|a, b| if b.individual.violation < a.individual.violation { b } else { a }))
}

/// A track's error row (`errors/`), written alone.
pub fn write_error(out: &Path, region: &str, track: &str, file: &Path, message: &str) -> anyhow::Result<()> {
    let df = DataFrame::new(
        1,
        vec![
            Column::new("track".into(), [track]),
            Column::new("file".into(), [file.display().to_string().as_str()]),
            Column::new("error".into(), [message]),
        ],
    )
    .map_err(|e| anyhow::anyhow!("errors table: {e}"))?;
    write_table(&partition(out, "errors", region, track), df)
}
