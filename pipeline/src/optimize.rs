//! `torpa optimize` (one track) and `torpa batch` (many tracks, sharded): the genetic algorithm
//! over the design framework, written as hive-partitioned Parquet for analysts:
//! `designs/`, `pareto/`, `best/`, `runs/` and `errors/`, each
//! `region=R/track=T/part-0.parquet`, and a Pareto-front plot per track in `plots/`.
//!
//! As the paper does, each architecture is optimised on its own variables (one NSGA-II run
//! per architecture, the population shared out among them), so that no architecture's front
//! is crowded out by another's; the track's front is the non-dominated union of theirs, and
//! `best/` holds each architecture's lowest-LCC feasible design.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use polars::prelude::{Column, DataFrame, DataType, FrozenCategories, ParquetReader, ParquetWriter, SerReader};
use rayon::prelude::*;

use crate::design::catalog::{ArchitectureCatalog, ComponentCatalog};
use crate::design::config::DesignConfig;
use crate::design::framework::{
    CONSTRAINTS, Design, DesignSpace, EXTRA, Extra, FAILURES, INTERNAL_EXTRA, SIZE_VARIABLES, TrackProblem,
};

#[derive(clap::Args, Clone)]
pub struct Settings {
    /// Architecture catalogue.
    #[arg(long, default_value = "config/architectures.toml")]
    architectures: PathBuf,
    /// Component catalogue.
    #[arg(long, default_value = "config/components.toml")]
    components: PathBuf,
    /// Design framework settings (train body, mass model, service, limits, optimiser).
    #[arg(long, default_value = "config/design.toml")]
    design: PathBuf,
    /// Override the population size of config/design.toml (the whole run's: shared out
    /// among the architectures, at least 8 each).
    #[arg(long)]
    population: Option<usize>,
    /// Override the number of generations.
    #[arg(long)]
    generations: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
}

#[derive(clap::Args)]
pub struct OptimizeArgs {
    /// Track XML; default: the embedded Ulm Hbf – Oberstdorf validation track.
    #[arg(long)]
    track: Option<PathBuf>,
    #[arg(long, default_value = "out/optimize")]
    out: PathBuf,
    /// Region partition of the results.
    #[arg(long, default_value = "default")]
    region: String,
    #[command(flatten)]
    settings: Settings,
}

#[derive(clap::Args)]
pub struct BatchArgs {
    /// Folder of track XML files (the region is the folder's name).
    #[arg(long)]
    tracks: PathBuf,
    #[arg(long, default_value = "out/results")]
    out: PathBuf,
    /// Run only shard i of n (0 ≤ i < n): tracks whose index modulo n is i.
    #[arg(long)]
    shard: Option<String>,
    /// Number of shards when the index comes from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
    #[arg(long)]
    shards: Option<usize>,
    #[command(flatten)]
    settings: Settings,
}

/// Inputs shared by every track of a run.
struct Inputs {
    catalog: ArchitectureCatalog,
    components: ComponentCatalog,
    config: DesignConfig,
    /// Bytes of the three configuration files, for the input hash.
    config_bytes: Vec<u8>,
}

impl Settings {
    fn inputs(&self) -> anyhow::Result<Inputs> {
        let mut config = DesignConfig::load(&self.design)?;
        if let Some(p) = self.population {
            config.optimizer.population = p;
        }
        if let Some(g) = self.generations {
            config.optimizer.generations = g;
        }
        if let Some(s) = self.seed {
            config.optimizer.seed = s;
        }
        let mut config_bytes = Vec::new();
        for p in [&self.architectures, &self.components, &self.design] {
            config_bytes.extend(std::fs::read(p).with_context(|| format!("reading {}", p.display()))?);
        }
        config_bytes.extend(
            format!("{}/{}/{}", config.optimizer.population, config.optimizer.generations, config.optimizer.seed)
                .as_bytes(),
        );
        Ok(Inputs {
            catalog: ArchitectureCatalog::load(&self.architectures)?,
            components: ComponentCatalog::load(&self.components)?,
            config,
            config_bytes,
        })
    }
}

/// FNV-1a, 64 bit: a stable fingerprint of the inputs (not a security hash).
fn fingerprint(parts: &[&[u8]]) -> String {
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

pub fn run_optimize(args: &OptimizeArgs) -> anyhow::Result<()> {
    let inputs = args.settings.inputs()?;
    let (name, bytes) = match &args.track {
        Some(p) => (p.display().to_string(), std::fs::read(p).with_context(|| format!("reading {}", p.display()))?),
        None => (crate::DEFAULT_TRACK_NAME.to_string(), crate::DEFAULT_TRACK.as_bytes().to_vec()),
    };
    let outcome = optimize_track(&name, &bytes, &args.region, &inputs, &args.out, false)?;
    tracing::info!(
        track = %outcome.track_id,
        designs = outcome.designs,
        pareto = outcome.pareto,
        seconds = format!("{:.1}", outcome.seconds),
        out = %args.out.display(),
        "optimised"
    );
    Ok(())
}

pub fn run_batch(args: &BatchArgs) -> anyhow::Result<()> {
    let inputs = args.settings.inputs()?;
    let region = args
        .tracks
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "default".into());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&args.tracks)
        .with_context(|| format!("reading {}", args.tracks.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    let (shard, shards) = shard_of(args.shard.as_deref(), args.shards)?;
    let mine: Vec<PathBuf> =
        files.into_iter().enumerate().filter(|(i, _)| i % shards == shard).map(|(_, p)| p).collect();
    tracing::info!(region = %region, tracks = mine.len(), shard, shards, "batch");
    let bar = indicatif::ProgressBar::new(mine.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} tracks, {elapsed} (eta {eta}) {msg}")
            .expect("valid template"),
    );
    let results: Vec<(PathBuf, anyhow::Result<Outcome>)> = mine
        .par_iter()
        .map(|p| {
            let r = (|| {
                let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
                optimize_track(&p.display().to_string(), &bytes, &region, &inputs, &args.out, true)
            })();
            bar.inc(1);
            (p.clone(), r)
        })
        .collect();
    bar.finish_and_clear();
    let mut failed = 0;
    for (p, r) in results {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        match r {
            Ok(o) if o.skipped => tracing::info!(track = %o.track_id, "unchanged inputs, skipped"),
            Ok(o) => tracing::info!(track = %o.track_id, designs = o.designs, pareto = o.pareto, "optimised"),
            Err(e) => {
                failed += 1;
                tracing::warn!(track = %p.display(), "failed: {e:#}");
                write_error(&args.out, &region, &stem, &p, &format!("{e:#}"))?;
            }
        }
    }
    if failed > 0 {
        tracing::warn!("{failed} track(s) failed; see {}/errors", args.out.display());
    }
    Ok(())
}

/// `i/n`, or the index from JOB_COMPLETION_INDEX (Kubernetes) or SLURM_ARRAY_TASK_ID with `--shards n`.
fn shard_of(arg: Option<&str>, shards: Option<usize>) -> anyhow::Result<(usize, usize)> {
    if let Some(a) = arg {
        let (i, n) = a.split_once('/').with_context(|| format!("--shard {a:?}: expected i/n"))?;
        let (i, n): (usize, usize) = (
            i.trim().parse().with_context(|| format!("--shard {a:?}: i is not a number"))?,
            n.trim().parse().with_context(|| format!("--shard {a:?}: n is not a number"))?,
        );
        if n == 0 || i >= n {
            bail!("--shard {a:?}: expected 0 ≤ i < n");
        }
        return Ok((i, n));
    }
    for var in ["JOB_COMPLETION_INDEX", "SLURM_ARRAY_TASK_ID"] {
        if let Ok(v) = std::env::var(var) {
            let n = shards.with_context(|| format!("{var} is set: give the number of shards with --shards"))?;
            let i: usize = v.trim().parse().with_context(|| format!("{var} = {v:?}: expected a number"))?;
            if n == 0 || i >= n {
                bail!("{var} = {i} with --shards {n}: expected 0 ≤ index < shards");
            }
            return Ok((i, n));
        }
    }
    Ok((0, 1))
}

struct Outcome {
    track_id: String,
    designs: usize,
    pareto: usize,
    seconds: f64,
    skipped: bool,
}

fn partition(out: &Path, table: &str, region: &str, track: &str) -> PathBuf {
    out.join(table).join(format!("region={region}")).join(format!("track={track}")).join("part-0.parquet")
}

/// Optimise one track; with `resume`, a track whose input fingerprint is unchanged is skipped.
fn optimize_track(
    name: &str,
    bytes: &[u8],
    region: &str,
    inputs: &Inputs,
    out: &Path,
    resume: bool,
) -> anyhow::Result<Outcome> {
    let text = std::str::from_utf8(bytes).with_context(|| format!("{name}: not UTF-8"))?;
    let track = ddm::track::read_track_str(text, name)?;
    let hash = fingerprint(&[bytes, &inputs.config_bytes, env!("CARGO_PKG_VERSION").as_bytes()]);
    let runs_path = partition(out, "runs", region, &track.id);
    if resume && previous_hash(&runs_path).as_deref() == Some(hash.as_str()) {
        return Ok(Outcome { track_id: track.id.clone(), designs: 0, pareto: 0, seconds: 0.0, skipped: true });
    }
    let started = Instant::now();
    let space = DesignSpace {
        track,
        catalog: inputs.catalog.clone(),
        components: inputs.components.clone(),
        config: inputs.config.clone(),
    };
    let o = &inputs.config.optimizer;
    let runs = optimize_architectures(&space, &o.objectives, o.population, o.generations, o.seed);
    let evaluations: usize = runs.iter().map(|r| r.evaluations).sum();
    let designs: Vec<DesignRow> = runs.iter().flat_map(|r| r.designs.iter().cloned()).collect();
    let front = non_dominated(runs.iter().flat_map(|r| r.front.iter().cloned()).collect());
    let best: Vec<DesignRow> = runs.iter().filter_map(|r| best_of(&r.designs)).cloned().collect();
    let track_id = space.track.id.clone();
    write_table(&partition(out, "designs", region, &track_id), design_frame(&space, &o.objectives, &designs)?)?;
    write_table(&partition(out, "pareto", region, &track_id), design_frame(&space, &o.objectives, &front)?)?;
    write_table(&partition(out, "best", region, &track_id), design_frame(&space, &o.objectives, &best)?)?;
    crate::output::plot::write_pareto(
        &space,
        &o.objectives,
        &designs,
        &front,
        &out.join("plots").join(format!("region={region}")).join(format!("{track_id}.svg")),
    )?;
    let seconds = started.elapsed().as_secs_f64();
    let runs = DataFrame::new(
        1,
        vec![
            Column::new("track".into(), [track_id.as_str()]),
            Column::new("track_source".into(), [name]),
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
            Column::new("objectives".into(), [o.objectives.join(",").as_str()]),
            Column::new("evaluations".into(), [evaluations as u64]),
            Column::new("pareto_designs".into(), [front.len() as u64]),
            Column::new("seconds".into(), [seconds]),
        ],
    )
    .map_err(|e| anyhow::anyhow!("runs table: {e}"))?;
    write_table(&runs_path, runs)?;
    // A track that succeeds has no error row any more.
    let _ = std::fs::remove_file(partition(out, "errors", region, &track_id));
    Ok(Outcome { track_id, designs: designs.len(), pareto: front.len(), seconds, skipped: false })
}

/// One evaluated design and the generation that produced it.
#[derive(Debug, Clone)]
pub struct DesignRow {
    pub generation: usize,
    pub design: Design,
    pub individual: optim::Individual,
}

impl DesignRow {
    pub fn extra(&self) -> Extra {
        Extra::from_slice(&self.individual.eval.extra).expect("the framework's extras")
    }
}

/// What optimising one architecture gave.
pub struct ArchitectureRun {
    /// Every design evaluated, in order.
    pub designs: Vec<DesignRow>,
    /// The final population's feasible non-dominated designs.
    pub front: Vec<DesignRow>,
    pub evaluations: usize,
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
            let pop = nsga.run_observed(&problem, |generation, evaluated, _| {
                designs.extend(evaluated.iter().map(|i| DesignRow {
                    generation,
                    design: problem.decode(&i.x),
                    individual: i.clone(),
                }))
            });
            let front = pop
                .front()
                .into_iter()
                .map(|i| DesignRow { generation: generations, design: problem.decode(&i.x), individual: i.clone() })
                .collect();
            ArchitectureRun { designs, front, evaluations: pop.evaluations }
        })
        .collect()
}

/// The rows no other row dominates (all are feasible), in their order.
fn non_dominated(rows: Vec<DesignRow>) -> Vec<DesignRow> {
    let objectives: Vec<&[f64]> = rows.iter().map(|r| r.individual.eval.objectives.as_slice()).collect();
    let keep: Vec<bool> =
        objectives.iter().map(|a| !objectives.iter().any(|b| optim::nsga2::dominates(b, a))).collect();
    rows.into_iter().zip(keep).filter_map(|(r, k)| k.then_some(r)).collect()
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

fn previous_hash(runs: &Path) -> Option<String> {
    let f = std::fs::File::open(runs).ok()?;
    let df = ParquetReader::new(f).finish().ok()?;
    df.column("input_hash").ok()?.str().ok()?.get(0).map(str::to_string)
}

/// A number, or null where it was not computed (NaN) or is no number (±∞).
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The table of designs: what each is (architecture, its attributes, sizes), how it fares
/// (objectives, feasibility, constraint values) and what it gives (every extra). Objectives
/// and metrics of a design whose run did not complete are null, never a penalty or 0.
fn design_frame(space: &DesignSpace, objectives: &[String], rows: &[DesignRow]) -> anyhow::Result<DataFrame> {
    let n = rows.len();
    let specs: Vec<_> = rows.iter().map(|r| &space.catalog.architectures[r.design.architecture]).collect();
    let extras: Vec<Extra> = rows.iter().map(DesignRow::extra).collect();
    let computed: Vec<bool> = extras.iter().map(|e| e.lcc_eur_per_km.is_finite()).collect();
    let failure_type = DataType::from_frozen_categories(
        FrozenCategories::new(FAILURES.iter().copied()).map_err(|e| anyhow::anyhow!("failure categories: {e}"))?,
    );
    let mut cols = vec![
        Column::new("track".into(), vec![space.track.id.as_str(); n]),
        Column::new("generation".into(), rows.iter().map(|r| r.generation as u32).collect::<Vec<_>>()),
        Column::new("architecture".into(), specs.iter().map(|s| s.id.as_str()).collect::<Vec<_>>()),
        Column::new("zero_emission".into(), specs.iter().map(|s| s.attributes().zero_emission).collect::<Vec<_>>()),
        Column::new("needs_wire".into(), specs.iter().map(|s| s.attributes().needs_wire).collect::<Vec<_>>()),
        Column::new("plug_in".into(), specs.iter().map(|s| s.attributes().plug_in).collect::<Vec<_>>()),
        Column::new("energy_carrier".into(), specs.iter().map(|s| s.attributes().energy_carrier).collect::<Vec<_>>()),
    ];
    for (k, name) in SIZE_VARIABLES.iter().enumerate() {
        cols.push(Column::new((*name).into(), rows.iter().map(|r| r.design.sizes[k]).collect::<Vec<Option<f64>>>()));
    }
    for (k, name) in objectives.iter().enumerate() {
        cols.push(Column::new(
            format!("objective_{name}").as_str().into(),
            rows.iter()
                .zip(&computed)
                .map(|(r, c)| if *c { finite(r.individual.eval.objectives[k]) } else { None })
                .collect::<Vec<Option<f64>>>(),
        ));
    }
    cols.push(Column::new("feasible".into(), rows.iter().map(|r| r.individual.feasible()).collect::<Vec<bool>>()));
    cols.push(
        Column::new(
            "failure".into(),
            extras.iter().map(|e| FAILURES[(e.failure_code as usize).min(FAILURES.len() - 1)]).collect::<Vec<_>>(),
        )
        .cast(&failure_type)
        .map_err(|e| anyhow::anyhow!("failure column: {e}"))?,
    );
    cols.push(Column::new("violation".into(), rows.iter().map(|r| r.individual.violation).collect::<Vec<f64>>()));
    for (k, name) in CONSTRAINTS.iter().enumerate() {
        cols.push(Column::new(
            (*name).into(),
            rows.iter().map(|r| finite(r.individual.eval.constraints[k])).collect::<Vec<Option<f64>>>(),
        ));
    }
    for (k, name) in EXTRA.iter().enumerate() {
        let values = rows.iter().map(|r| r.individual.eval.extra[k]);
        match *name {
            _ if INTERNAL_EXTRA.contains(name) => {}
            "iterations" => cols.push(Column::new((*name).into(), values.map(|v| v as u32).collect::<Vec<_>>())),
            "converged" => cols.push(Column::new((*name).into(), values.map(|v| v > 0.0).collect::<Vec<_>>())),
            _ => cols.push(Column::new((*name).into(), values.map(finite).collect::<Vec<Option<f64>>>())),
        }
    }
    DataFrame::new(n, cols).map_err(|e| anyhow::anyhow!("designs table: {e}"))
}

fn write_table(path: &Path, mut df: DataFrame) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    ParquetWriter::new(&mut bytes).finish(&mut df).map_err(|e| anyhow::anyhow!("encoding {}: {e}", path.display()))?;
    ddm::atomic::write(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

fn write_error(out: &Path, region: &str, track: &str, file: &Path, message: &str) -> anyhow::Result<()> {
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
