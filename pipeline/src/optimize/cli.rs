//! The commands `torpa optimize` and `torpa batch`: their flags, the run's inputs (the
//! catalogues and design settings, embedded or from files, with the command line's
//! overrides), and the exit a batch ends with.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::track::{Inputs, Show, optimize_track};
use crate::defaults::embedded;
use crate::design::catalog::{ArchitectureCatalog, ComponentCatalog};
use crate::design::config::DesignConfig;
use crate::output::hive::{clean_leftovers, region_name};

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
    /// among the architectures, at least 8 each; 2 … 100000, with generations at most 2
    /// million designs a track).
    #[arg(long)]
    population: Option<usize>,
    /// Override the number of generations (0 … 100000).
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
    /// Results folder: designs/, pareto/, best/, runs/ (hive-partitioned Parquet) and plots/.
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
    /// Folder of track XML files (the region is its report.json's, from torpa tracks, else
    /// the folder's name).
    #[arg(long)]
    tracks: PathBuf,
    /// Results folder: designs/, pareto/, best/, runs/, errors/ (hive-partitioned Parquet)
    /// and plots/; shards and reruns write into the same one.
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

    pub fn inputs(&self) -> anyhow::Result<Inputs> {
        if let Some(d) = &self.config_dir {
            if !d.is_dir() {
                bail!("--config-dir {}: not a folder", d.display());
            }
            // A file torpa does not read there is a mistake (a misspelt desing.toml would
            // leave the embedded design settings in force unnoticed).
            let known = ["architectures.toml", "components.toml", "design.toml"];
            let mut names: Vec<String> = std::fs::read_dir(d)
                .with_context(|| format!("--config-dir {}", d.display()))?
                .filter_map(|e| e.ok())
                .filter(|e| e.path().is_file())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !n.starts_with('.') && !known.contains(&n.as_str()))
                .collect();
            names.sort();
            if let Some(n) = names.first() {
                bail!(
                    "--config-dir {}: {n} is not a file torpa reads: expected architectures.toml, components.toml or design.toml",
                    d.display()
                );
            }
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
        // An error blames what set the value: the flag where one did.
        config.optimizer.check(&design_name, (self.population.is_some(), self.generations.is_some()))?;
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
            services: Default::default(),
        })
    }
}

pub fn run_optimize(args: &OptimizeArgs) -> anyhow::Result<()> {
    let mut inputs = args.settings.inputs()?;
    // A track of `torpa tracks` runs on its line's service (services.parquet beside it).
    if let Some(dir) = args.track.as_ref().and_then(|p| p.parent()) {
        inputs.services = read_services(dir, &inputs.config)?;
    }
    clean_leftovers(&args.out);
    let (name, bytes) = match &args.track {
        Some(p) => (p.display().to_string(), std::fs::read(p).with_context(|| format!("reading {}", p.display()))?),
        None => (crate::DEFAULT_TRACK_NAME.to_string(), crate::DEFAULT_TRACK.as_bytes().to_vec()),
    };
    let outcome = optimize_track(&name, &name, &bytes, &args.region, &inputs, &args.out, false, Show::Bar)?;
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
    let region = region_of(&args.tracks)?;
    let mut inputs = inputs;
    inputs.services = read_services(&args.tracks, &inputs.config)?;
    let t = super::batch::run(&args.tracks, &args.out, &region, &inputs, args.shard.as_deref(), args.shards)?;
    if let Some(dir) = &args.summary {
        if t.shards > 1 {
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
    if !t.io_failed.is_empty() {
        bail!(
            "{} of {} tracks could not be read or written ({}{}); the others are done — \
             fix the cause and run again: the rerun does what is missing",
            t.io_failed.len(),
            t.done + t.skipped + t.failed + t.busy,
            t.io_failed[0],
            if t.io_failed.len() > 1 {
                format!("; and {} more, see the log", t.io_failed.len() - 1)
            } else {
                String::new()
            }
        );
    }
    if t.failed + t.busy > 0 {
        let recorded = match (t.failed, t.busy) {
            (_, 0) => format!("see {}", args.out.join("errors").display()),
            (0, b) => format!("{b} left to another run writing into {} (see the log)", args.out.display()),
            (_, b) => format!(
                "see {}; {b} left to another run writing into the same folder (see the log)",
                args.out.join("errors").display()
            ),
        };
        return Err(crate::exit::PartialFailure {
            failed: t.failed + t.busy,
            total: t.done + t.skipped + t.failed + t.busy,
            what: "tracks",
            recorded,
        }
        .into());
    }
    Ok(())
}

/// The region a tracks folder was built for (its report.json, from torpa tracks), else the
/// folder's name.
pub fn region_of(tracks: &Path) -> anyhow::Result<String> {
    // The region the tracks were built for (their report.json), else the folder's name.
    let reported = std::fs::read_to_string(tracks.join("report.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["region"].as_str().map(str::to_string));
    match reported {
        Some(r) => region_name(&r)
            .map_err(|e| anyhow::anyhow!("--tracks {}: report.json names the region: {e}", tracks.display())),
        None => {
            let folder = tracks
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .filter(|n| !n.is_empty())
                .unwrap_or_else(|| "default".into());
            region_name(&folder)
                .map_err(|e| anyhow::anyhow!("--tracks {}: the folder's name is the region: {e}", tracks.display()))
        }
    }
}

/// Each line's own service from `services.parquet` beside the tracks (`torpa tracks` writes
/// it): a train's year is the line's train-km over its fleet, its day both directions' trips
/// over the fleet, its turnaround the shorter layover. Lines whose trips have no source but
/// the defaults keep the design settings' `[service]`; without the file, every line does.
pub fn read_services(
    tracks: &Path,
    config: &DesignConfig,
) -> anyhow::Result<std::collections::BTreeMap<String, super::track::LineService>> {
    use polars::prelude::DataType;
    let path = tracks.join("services.parquet");
    let mut out = std::collections::BTreeMap::new();
    if !path.exists() {
        return Ok(out);
    }
    // torpa tracks writes it: a file of another schema wants the tracks rebuilt, not the batch.
    let df = match crate::output::parquet::read_checked(&path) {
        Ok(df) => df,
        Err(e) if format!("{e:#}").contains("schema") => bail!(
            "{}: written by a torpa tracks of another table schema than this build's ({}): rebuild the tracks \
             (torpa tracks) with this build",
            path.display(),
            crate::output::parquet::SCHEMA_VERSION
        ),
        Err(e) => return Err(e),
    };
    let ctx = || format!("{}", path.display());
    let col = |name: &str, t: &DataType| df.column(name).and_then(|c| c.cast(t)).with_context(ctx);
    let (track, source) = (col("track", &DataType::String)?, col("source", &DataType::String)?);
    let (trips, back) = (col("trips_per_day", &DataType::Float64)?, col("trips_per_day_reverse", &DataType::Float64)?);
    let (annual, vehicles) = (col("annual_train_km", &DataType::Float64)?, col("vehicles_needed", &DataType::Float64)?);
    let (lay_o, lay_d) =
        (col("layover_origin_s", &DataType::Float64)?, col("layover_destination_s", &DataType::Float64)?);
    let lengths = tracks_lengths(tracks);
    for i in 0..df.height() {
        let s = |c: &polars::prelude::Column| c.str().ok().and_then(|c| c.get(i)).map(str::to_string);
        let f = |c: &polars::prelude::Column| c.f64().ok().and_then(|c| c.get(i));
        let (Some(id), Some(src)) = (s(&track), s(&source)) else { continue };
        if src == "default" {
            continue;
        }
        let Some(length_km) = lengths.get(&id).copied() else { continue };
        let n = f(&vehicles).unwrap_or(1.0).max(1.0);
        let annual_train_km = f(&annual).unwrap_or(config.service.annual_km);
        let day_trips = f(&trips).unwrap_or(0.0) + f(&back).unwrap_or(0.0);
        let turnaround_s =
            [f(&lay_o), f(&lay_d)].into_iter().flatten().reduce(f64::min).unwrap_or(config.service.turnaround_s);
        let per_train = crate::design::config::Service {
            annual_km: annual_train_km / n,
            // At least one run of the track a day.
            daily_range_km: (day_trips * length_km / n).max(length_km),
            turnaround_s,
        };
        out.insert(id, super::track::LineService { per_train, annual_train_km, vehicles: n as u32 });
    }
    Ok(out)
}

/// Each track's length, km, from the tracks' `index.parquet` (empty without one).
fn tracks_lengths(tracks: &Path) -> std::collections::BTreeMap<String, f64> {
    let mut out = std::collections::BTreeMap::new();
    let Ok(df) = crate::output::parquet::read_checked(&tracks.join("index.parquet")) else { return out };
    let (Ok(t), Ok(l)) = (df.column("track"), df.column("length_m")) else { return out };
    let (Ok(t), Ok(l)) = (t.str(), l.f64()) else { return out };
    for i in 0..df.height() {
        if let (Some(id), Some(m)) = (t.get(i), l.get(i)) {
            out.insert(id.to_string(), m / 1e3);
        }
    }
    out
}
