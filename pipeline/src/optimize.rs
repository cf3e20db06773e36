//! `torpa optimize` (one track) and `torpa batch` (many tracks, sharded): the genetic algorithm
//! over the design framework, written as hive-partitioned Parquet for analysts:
//! `designs/`, `pareto/`, `best/`, `runs/` and `errors/`, each
//! `region=R/track=T/part-0.parquet`, and a Pareto-front plot per track in `plots/`.
//!
//! As the paper does, each architecture is optimised on its own variables (one NSGA-II run
//! per architecture, the population shared out among them), so that no architecture's front
//! is crowded out by another's; the track's front is the non-dominated union of theirs, and
//! `best/` holds each architecture's lowest-LCC feasible design.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use polars::prelude::{Column, DataFrame, ParquetReader, SerReader};
use rayon::prelude::*;

use crate::design::catalog::{ArchitectureCatalog, ComponentCatalog};
use crate::design::config::DesignConfig;
use crate::design::framework::{
    CONSTRAINTS, Design, DesignSpace, EXTRA, Extra, FAILURES, INTERNAL_EXTRA, SIZE_VARIABLES, TrackProblem,
};
use crate::output::parquet::enum_column;

/// The default catalogues and design settings, embedded so that `torpa` runs from any folder
/// and in a container without a checkout: (file name, text).
const DEFAULT_CONFIG: [(&str, &str); 3] = [
    ("architectures.toml", include_str!("../../config/architectures.toml")),
    ("components.toml", include_str!("../../config/components.toml")),
    ("design.toml", include_str!("../../config/design.toml")),
];

/// The embedded default architecture catalogue.
pub fn default_catalog() -> anyhow::Result<ArchitectureCatalog> {
    ArchitectureCatalog::parse(embedded("architectures.toml"), "config/architectures.toml (embedded)")
}

/// The text of an embedded default configuration file.
pub fn embedded(file: &str) -> &'static str {
    DEFAULT_CONFIG.iter().find(|(name, _)| *name == file).map(|(_, text)| *text).expect("an embedded file")
}

#[derive(clap::Args, Clone)]
pub struct Settings {
    /// Folder with architectures.toml, components.toml and design.toml (each optional: what
    /// is missing there is the embedded default, the repository's config/).
    #[arg(long)]
    config_dir: Option<PathBuf>,
    /// Architecture catalogue (default: --config-dir's, else the embedded config/architectures.toml).
    #[arg(long)]
    architectures: Option<PathBuf>,
    /// Component catalogue (default: --config-dir's, else the embedded config/components.toml).
    #[arg(long)]
    components: Option<PathBuf>,
    /// Design framework settings: train body, mass model, service, limits, optimiser (default:
    /// --config-dir's, else the embedded config/design.toml).
    #[arg(long)]
    design: Option<PathBuf>,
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
    /// Region partition of the results (letters, digits, '.', '_', '-': it names a folder).
    #[arg(long, default_value = "default", value_parser = region_name)]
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
    /// Run only shard i of n (0 ≤ i < n). Tracks are dealt to shards by estimated cost
    /// (length × stops), longest first, each to the least loaded shard: deterministic, the
    /// same in every shard's process.
    #[arg(long)]
    shard: Option<String>,
    /// Number of shards when the index comes from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
    #[arg(long)]
    shards: Option<usize>,
    /// After the batch, summarise the region into this folder (`torpa summarize` over
    /// `--tracks` and `--out`); for an unsharded batch — sharded ones summarise in a step
    /// after all shards.
    #[arg(long)]
    summary: Option<PathBuf>,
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
    /// The text of one configuration file and the name errors give it: the flag's file, else
    /// `--config-dir`'s, else the embedded default.
    fn config_file(&self, flag: Option<&PathBuf>, file: &str) -> anyhow::Result<(String, String)> {
        let path = flag.cloned().or_else(|| self.config_dir.as_ref().map(|d| d.join(file)).filter(|p| p.exists()));
        match path {
            Some(p) => Ok((
                std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?,
                p.display().to_string(),
            )),
            None => Ok((embedded(file).to_string(), format!("config/{file} (embedded)"))),
        }
    }

    fn inputs(&self) -> anyhow::Result<Inputs> {
        if let Some(d) = &self.config_dir
            && !d.is_dir()
        {
            bail!("--config-dir {}: not a folder", d.display());
        }
        let (architectures, architectures_name) =
            self.config_file(self.architectures.as_ref(), "architectures.toml")?;
        let (components, components_name) = self.config_file(self.components.as_ref(), "components.toml")?;
        let (design, design_name) = self.config_file(self.design.as_ref(), "design.toml")?;
        let mut config = DesignConfig::parse(&design, &design_name)?;
        if let Some(p) = self.population {
            config.optimizer.population = p;
        }
        if let Some(g) = self.generations {
            config.optimizer.generations = g;
        }
        if let Some(s) = self.seed {
            config.optimizer.seed = s;
        }
        config.optimizer.check(&design_name)?;
        let mut config_bytes = Vec::new();
        for text in [&architectures, &components, &design] {
            config_bytes.extend(text.as_bytes());
        }
        config_bytes.extend(
            format!("{}/{}/{}", config.optimizer.population, config.optimizer.generations, config.optimizer.seed)
                .as_bytes(),
        );
        Ok(Inputs {
            catalog: ArchitectureCatalog::parse(&architectures, &architectures_name)?,
            components: ComponentCatalog::parse(&components, Path::new(&components_name))?,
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
    clean_leftovers(&args.out);
    let (name, bytes) = match &args.track {
        Some(p) => (p.display().to_string(), std::fs::read(p).with_context(|| format!("reading {}", p.display()))?),
        None => (crate::DEFAULT_TRACK_NAME.to_string(), crate::DEFAULT_TRACK.as_bytes().to_vec()),
    };
    let outcome = optimize_track(&name, &bytes, &args.region, &inputs, &args.out, false, true)?;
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
    clean_leftovers(&args.out);
    let region = args
        .tracks
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "default".into());
    let region = region_name(&region)
        .map_err(|e| anyhow::anyhow!("--tracks {}: the folder's name is the region: {e}", args.tracks.display()))?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&args.tracks)
        .with_context(|| format!("reading {}", args.tracks.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    let (shard, shards) = shard_of(args.shard.as_deref(), args.shards)?;
    let surveyed = survey(&files);
    refuse_duplicate_ids(&files, &surveyed)?;
    let mine = shard_files(&files, &surveyed, shard, shards);
    tracing::info!(region = %region, tracks = mine.len(), shard, shards, "batch");
    let started = Instant::now();
    let bar = indicatif::ProgressBar::new(mine.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} tracks, {elapsed} (eta {eta}) {msg}")
            .expect("valid template"),
    );
    // At most four tracks per rayon thread in flight, each pulled by a plain thread and run in
    // the rayon pool (architectures, then designs, in parallel). Tracks as rayon tasks let a
    // thread waiting inside one track steal whole other tracks: a shard then held its
    // tracks' designs all at once (4.4 GB for 305 tracks). Measured on 40 tracks: unbounded
    // 65 s / 765 MB, one at a time 74 s / 89 MB, four per thread 65 s / 235 MB. Each track is
    // logged when it finishes, not when the shard does.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<anyhow::Result<Outcome>>>> =
        mine.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..(4 * rayon::current_num_threads()).min(mine.len()).max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(p) = mine.get(i) else { break };
                    let r = (|| {
                        let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
                        optimize_track(&p.display().to_string(), &bytes, &region, &inputs, &args.out, true, false)
                    })();
                    bar.suspend(|| match &r {
                        Ok(o) if o.skipped => tracing::info!(track = %o.track_id, "unchanged inputs, skipped"),
                        Ok(o) => tracing::info!(
                            track = %o.track_id,
                            designs = o.designs,
                            pareto = o.pareto,
                            seconds = format!("{:.1}", o.seconds),
                            "optimised"
                        ),
                        Err(e) => tracing::warn!(track = %p.display(), "failed: {e:#}"),
                    });
                    bar.inc(1);
                    *slots[i].lock().expect("a track's slot") = Some(r);
                }
            });
        }
    });
    let results: Vec<(PathBuf, anyhow::Result<Outcome>)> = mine
        .iter()
        .zip(slots)
        .map(|(p, slot)| (p.clone(), slot.into_inner().expect("a track's slot").expect("every track ran")))
        .collect();
    bar.finish_and_clear();
    let (mut done, mut skipped, mut failed, mut busy) = (0, 0, 0, 0);
    // Failures of the machine (a write or read that failed: a full disk, a lost mount), not of
    // the track's data: the exit code says so, for a retry once the cause is fixed.
    let mut io_failed: Vec<String> = Vec::new();
    let ids: BTreeMap<&Path, &str> =
        files.iter().zip(&surveyed).filter_map(|(p, s)| s.id.as_deref().map(|id| (p.as_path(), id))).collect();
    for (p, r) in results {
        // An error row is keyed by the track's id where the file reads (so that fixing the
        // track removes it), else by the file's stem.
        let stem = ids
            .get(p.as_path())
            .map(|id| id.to_string())
            .unwrap_or_else(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
        match r {
            Ok(o) if o.skipped => skipped += 1,
            Ok(_) => done += 1,
            // The other run writes this track's tables and error row: none from this run.
            Err(e) if e.downcast_ref::<Busy>().is_some() => busy += 1,
            Err(e) => {
                failed += 1;
                if let Some(io) = e.chain().find_map(|c| c.downcast_ref::<std::io::Error>()) {
                    io_failed.push(format!("{stem}: {io}"));
                }
                // A full disk fails the error row too: said in the log, and the exit code
                // still says that tracks failed.
                if let Err(w) = write_error(&args.out, &region, &stem, &p, &format!("{e:#}")) {
                    tracing::error!(track = %stem, "its error row could not be written either: {w:#}");
                }
            }
        }
    }
    tracing::info!(
        region = %region,
        shard,
        shards,
        optimised = done,
        skipped,
        failed,
        busy,
        seconds = format!("{:.1}", started.elapsed().as_secs_f64()),
        "batch done"
    );
    if let Some(dir) = &args.summary {
        if shards > 1 {
            bail!("--summary with --shard/--shards: summarise after all shards (torpa summarize)");
        }
        let summary =
            crate::summarize::Args { tracks: args.tracks.clone(), results: args.out.clone(), out: dir.clone() };
        match crate::summarize::run(&summary, &inputs.catalog) {
            // Unreadable tracks were counted as failed tracks above.
            Err(e) if e.downcast_ref::<crate::exit::PartialFailure>().is_some() => {}
            other => other?,
        }
    }
    if !io_failed.is_empty() {
        bail!(
            "{} of {} tracks could not be read or written ({}{}); the others are done — \
             fix the cause and run again: the rerun does what is missing",
            io_failed.len(),
            done + skipped + failed + busy,
            io_failed[0],
            if io_failed.len() > 1 {
                format!("; and {} more, see the log", io_failed.len() - 1)
            } else {
                String::new()
            }
        );
    }
    if failed + busy > 0 {
        let recorded = match (failed, busy) {
            (_, 0) => format!("see {}", args.out.join("errors").display()),
            (0, b) => format!("{b} left to another run writing into {} (see the log)", args.out.display()),
            (_, b) => format!(
                "see {}; {b} left to another run writing into the same folder (see the log)",
                args.out.join("errors").display()
            ),
        };
        return Err(crate::exit::PartialFailure {
            failed: failed + busy,
            total: done + skipped + failed + busy,
            what: "tracks",
            recorded,
        }
        .into());
    }
    Ok(())
}

/// A track's estimated optimisation cost: its length × (stops + 1), from the file; a file
/// that does not read costs its size in bytes (it will fail fast, but must land in a shard
/// to get its error row).
/// What the batch knows of a track file before optimising it: its id (`None` when it does not
/// read: that track fails later, recorded in `errors/`) and its estimated cost.
struct Surveyed {
    id: Option<String>,
    cost: f64,
}

/// Each file read once, in parallel: id and estimated cost (length × stops; the file size
/// for a file that does not read).
fn survey(files: &[PathBuf]) -> Vec<Surveyed> {
    files
        .par_iter()
        .map(|path| match ddm::read_track(path) {
            Ok(t) => Surveyed { cost: t.length_m() * (t.sections.len() as f64 + 1.0), id: Some(t.id) },
            Err(_) => Surveyed { id: None, cost: std::fs::metadata(path).map(|m| m.len() as f64).unwrap_or(0.0) },
        })
        .collect()
}

/// Two files with one track id would write the same results folders: refused before any work,
/// naming both files.
fn refuse_duplicate_ids(files: &[PathBuf], surveyed: &[Surveyed]) -> anyhow::Result<()> {
    let mut seen: BTreeMap<&str, &Path> = BTreeMap::new();
    for (path, s) in files.iter().zip(surveyed) {
        if let Some(id) = &s.id
            && let Some(first) = seen.insert(id, path)
        {
            bail!(
                "track id {id:?} is in two files, {} and {}: each track needs its own id (it names the results' folders)",
                first.display(),
                path.display()
            );
        }
    }
    Ok(())
}

/// The files of shard `shard` of `shards`, in file order (see [`assign_shards`]).
fn shard_files(files: &[PathBuf], surveyed: &[Surveyed], shard: usize, shards: usize) -> Vec<PathBuf> {
    if shards <= 1 {
        return files.to_vec();
    }
    let costs: Vec<f64> = surveyed.iter().map(|s| s.cost).collect();
    let to = assign_shards(&costs, shards);
    files.iter().zip(to).filter(|(_, s)| *s == shard).map(|(p, _)| p.clone()).collect()
}

/// The shard of each item: longest first, each to the least loaded shard (ties: the lower
/// shard, the earlier item) — Graham's LPT rule, within 4/3 of the best makespan, and the same
/// in every process.
fn assign_shards(costs: &[f64], shards: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
    let mut load = vec![0.0f64; shards.max(1)];
    let mut to = vec![0; costs.len()];
    for i in order {
        let target = (0..load.len()).min_by(|&a, &b| load[a].total_cmp(&load[b]).then(a.cmp(&b))).unwrap_or(0);
        load[target] += costs[i];
        to[i] = target;
    }
    to
}

#[cfg(test)]
mod tests {
    use super::assign_shards;

    #[test]
    fn shards_are_balanced_by_cost_longest_first() {
        // By hand: 7 → 0, 6 → 1, 5 → 2, 4 → 2 (least loaded, 5), 3 → 1 (6), 2 → 0 (7): 9 each.
        assert_eq!(assign_shards(&[7.0, 6.0, 5.0, 4.0, 3.0, 2.0], 3), [0, 1, 2, 2, 1, 0]);
        // A 130 km line gets a shard to itself; index modulo n would have given shard 0 the
        // long line and two short ones.
        assert_eq!(assign_shards(&[130.0, 2.6, 2.6, 2.6, 2.6], 2), [0, 1, 1, 1, 1]);
        // Ties go to the lower shard and the earlier item; one shard takes everything.
        assert_eq!(assign_shards(&[1.0, 1.0, 1.0], 2), [0, 1, 0]);
        assert_eq!(assign_shards(&[1.0, 2.0], 1), [0, 0]);
    }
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

struct Outcome {
    track_id: String,
    designs: usize,
    pareto: usize,
    seconds: f64,
    skipped: bool,
}

/// A region's name as it names the results' folders (`region=R`): path-safe as a track id is,
/// so that `x/../../esc`, `a/b`, `..` or an empty name neither leave `--out` nor make an
/// invalid hive path.
pub fn region_name(name: &str) -> Result<String, String> {
    if ddm::track::is_path_safe_id(name) {
        Ok(name.to_string())
    } else {
        Err(format!(
            "region {name:?} is not a path-safe name: expected 1–128 letters, digits, '.', '_' or '-', beginning with a letter or digit"
        ))
    }
}

fn partition(out: &Path, table: &str, region: &str, track: &str) -> PathBuf {
    out.join(table).join(format!("region={region}")).join(format!("track={track}")).join("part-0.parquet")
}

/// Optimise one track; with `resume`, a track whose input fingerprint is unchanged is
/// skipped; with `progress`, its evaluations are shown (a bar on a terminal, else a log line
/// every tenth of the run).
fn optimize_track(
    name: &str,
    bytes: &[u8],
    region: &str,
    inputs: &Inputs,
    out: &Path,
    resume: bool,
    progress: bool,
) -> anyhow::Result<Outcome> {
    let text = std::str::from_utf8(bytes).with_context(|| format!("{name}: not UTF-8"))?;
    let track = ddm::track::read_track_str(text, name)?;
    // The table schema is part of the fingerprint: a folder written under an older schema is
    // rebuilt track by track, never left mixed with the new one.
    let hash = fingerprint(&[
        bytes,
        &inputs.config_bytes,
        env!("CARGO_PKG_VERSION").as_bytes(),
        crate::output::parquet::SCHEMA_VERSION.as_bytes(),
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
        config: inputs.config.clone(),
    };
    let o = &inputs.config.optimizer;
    let total = space.catalog.architectures.len()
        * population_per_architecture(o.population, space.catalog.architectures.len())
        * (o.generations + 1);
    let meter = progress.then(|| Progress::new(&space.track.id, total));
    let runs = optimize_architectures(&space, &o.objectives, o.population, o.generations, o.seed, meter.as_ref());
    if let Some(m) = meter {
        m.finish();
    }
    let evaluations: usize = runs.iter().map(|r| r.evaluations).sum();
    let repeats: usize = runs.iter().map(|r| r.repeats).sum();
    let designs: Vec<DesignRow> = runs.iter().flat_map(|r| r.designs.iter().cloned()).collect();
    // The front of everything evaluated, not of the final populations: a design met early
    // and crowded out later still beats what dominates nothing (issue 20, item 1).
    let front = non_dominated(designs.iter().filter(|r| on_front_candidate(r)).cloned().collect());
    let best: Vec<DesignRow> = runs.iter().filter_map(|r| best_of(&r.designs)).cloned().collect();
    let track_id = space.track.id.clone();
    // A track's tables and plot are renamed into place together once all are written, the
    // runs row (the fingerprint a rerun resumes by) last: a full disk or a kill while writing
    // leaves the track as it was, and a rerun redoes it.
    let mut staged = ddm::atomic::Staged::new(&out.join(TMP_DIR));
    let table = |staged: &mut ddm::atomic::Staged, name: &str, rows: &[DesignRow]| {
        stage_table(staged, &partition(out, name, region, &track_id), design_frame(&space, &o.objectives, rows)?)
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
}

impl Progress {
    fn new(track: &str, total: usize) -> Progress {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} designs, {elapsed} (eta {eta})")
                .expect("valid template"),
        );
        Progress { track: track.to_string(), total, done: Default::default(), bar }
    }

    fn add(&self, n: usize) {
        use std::sync::atomic::Ordering;
        let before = self.done.fetch_add(n, Ordering::Relaxed);
        let after = before + n;
        self.bar.inc(n as u64);
        let tenth = |k: usize| k * 10 / self.total.max(1);
        if self.bar.is_hidden() && tenth(after) > tenth(before) {
            tracing::info!(track = %self.track, designs = after, of = self.total, "optimising");
        }
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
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
            ArchitectureRun { designs, evaluations: pop.evaluations, repeats: pop.repeats }
        })
        .collect()
}

/// A design that may stand on the front: feasible, with every objective a number.
fn on_front_candidate(r: &DesignRow) -> bool {
    r.individual.feasible() && r.individual.eval.objectives.iter().all(|v| v.is_finite())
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
    let ids: Vec<&str> = space.catalog.architectures.iter().map(|a| a.id.as_str()).collect();
    let mut cols = vec![
        Column::new("track".into(), vec![space.track.id.as_str(); n]),
        Column::new("generation".into(), rows.iter().map(|r| r.generation as u32).collect::<Vec<_>>()),
        enum_column("architecture", specs.iter().map(|s| s.id.as_str()).collect(), &ids)?,
        Column::new("zero_emission".into(), specs.iter().map(|s| s.attributes().zero_emission).collect::<Vec<_>>()),
        Column::new("needs_wire".into(), specs.iter().map(|s| s.attributes().needs_wire).collect::<Vec<_>>()),
        Column::new("plug_in".into(), specs.iter().map(|s| s.attributes().plug_in).collect::<Vec<_>>()),
        enum_column(
            "energy_carrier",
            specs.iter().map(|s| s.attributes().energy_carrier).collect(),
            &crate::design::catalog::ENERGY_CARRIERS,
        )?,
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
    cols.push(enum_column(
        "failure",
        extras.iter().map(|e| FAILURES[(e.failure_code as usize).min(FAILURES.len() - 1)]).collect(),
        &FAILURES,
    )?);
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

/// Write one partition of a hive-partitioned table. The hive keys (`region`, `track`) live in
/// the path, not in the file: a reader derives them from the path, and pyarrow refuses a
/// column that is also a key when their types differ.
/// Where a results folder's tables are written before they are renamed into place: beside
/// the tables, where no reader of `designs/`, `pareto/`, … looks.
pub const TMP_DIR: &str = ".torpa-tmp";

/// `path` is `<out>/<table>/region=R/track=T/part-0.parquet`.
fn encode_table(path: &Path, mut df: DataFrame) -> anyhow::Result<Vec<u8>> {
    for key in ["region", "track"] {
        let _ = df.drop_in_place(key);
    }
    let table = path.iter().rev().nth(3).map(|t| t.to_string_lossy().into_owned()).unwrap_or_default();
    crate::output::parquet::encode(&mut df, &table).with_context(|| format!("{}", path.display()))
}

fn stage_table(staged: &mut ddm::atomic::Staged, path: &Path, df: DataFrame) -> anyhow::Result<()> {
    let bytes = encode_table(path, df)?;
    staged.add(path, &bytes).with_context(|| format!("writing {}", path.display()))
}

/// One table alone (an error row): its folders are made only once it is written.
fn write_table(path: &Path, df: DataFrame) -> anyhow::Result<()> {
    let out = path.ancestors().nth(4).unwrap_or(Path::new("."));
    let mut staged = ddm::atomic::Staged::new(&out.join(TMP_DIR));
    stage_table(&mut staged, path, df)?;
    staged.commit().with_context(|| format!("writing {}", path.display()))
}

/// Remove what killed runs left in `out`'s temporary folder (their writers are gone).
fn clean_leftovers(out: &Path) {
    let n = ddm::atomic::clean_stale(&out.join(TMP_DIR));
    if n > 0 {
        tracing::info!(out = %out.display(), files = n, "removed temporary files a killed run left");
    }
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
