//! `torpa network`: a region's lines decided together — the fleet (one vehicle type by
//! default, or one per line), the chargers at the stations where lines turn, and wire islands
//! on unwired sections — each charger and island paid once and used by every line that
//! passes it.
//!
//! Decomposed so that no machine needs every line's runs: each line's own optimisation is
//! `torpa batch`'s (its `best/`, computed here for lines that lack it); the candidate
//! vehicles are the lines' own best designs; each line drives every candidate, with and
//! without its island (`columns`, which `--shard i/n` computes for its lines and writes);
//! the master problem (`master`) then only adds up columns and infrastructure. Data flows
//! one way: `lines` → `columns` → `master` → `tables`, `report`.
//!
//! What it is not: a timetable planner. The trains' times at the termini come from a
//! regular-interval timetable of the line's first departure, peak headway and layovers
//! (`services.parquet`); the way back is taken to cost what the track's direction costs.

mod columns;
mod lines;
mod master;
mod report;
mod tables;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use rayon::prelude::*;

use crate::design::framework::{Design, N_SIZES, SIZE_VARIABLES};
use crate::optimize::{Inputs, LineService, Settings};
use crate::output::hive::{TMP_DIR, clean_leftovers};
use columns::{Candidate, Evaluated};
use lines::Line;
use master::{Prices, Problem};
use tables::NetworkDesign;

pub use master::{crf, peak_overlap};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum Fleet {
    /// One vehicle type for every line, as a tender buys one type.
    Single,
    /// Each line its own vehicle.
    PerLine,
}

#[derive(clap::Args)]
pub struct NetworkArgs {
    /// Folder of track XML files from torpa tracks (with its services.parquet, paths.geojson
    /// and report.json, which names the region).
    #[arg(long)]
    tracks: PathBuf,
    /// Results folder: the lines' own optimisation (designs/, pareto/, best/, runs/, as
    /// torpa batch writes them, computed where missing) and network/ (designs, front, best,
    /// lines, chargers, islands as Parquet; map.svg; summary.md; columns/ per line).
    #[arg(long, default_value = "out/results")]
    out: PathBuf,
    /// The fleet the answer (best, lines, chargers, islands, map, summary) is for; designs
    /// and front hold both.
    #[arg(long, value_enum, default_value = "single")]
    fleet: Fleet,
    /// Compute only the columns of shard i of n (0 ≤ i < n), dealt by estimated cost as
    /// torpa batch deals tracks; needs every line's best/ (run the batch first). A run
    /// without --shard then reads them and solves the master problem.
    #[arg(long)]
    shard: Option<String>,
    /// Number of shards when the index comes from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
    #[arg(long)]
    shards: Option<usize>,
    #[command(flatten)]
    settings: Settings,
}

/// Each line's best design per architecture, from `best/`, with its cost a year where it is
/// feasible (NaN where not: an architecture none of whose designs holds on the line offers
/// its least infeasible one, which an island may make feasible).
fn read_best(out: &Path, region: &str, line: &Line, inputs: &Inputs) -> anyhow::Result<Option<Vec<(Design, f64)>>> {
    use polars::prelude::DataType;
    let path = crate::output::hive::partition(out, "best", region, &line.id);
    if !path.exists() {
        return Ok(None);
    }
    let df = crate::output::parquet::read_checked(&path)?;
    let ctx = || path.display().to_string();
    let arch = df.column("architecture").and_then(|c| c.cast(&DataType::String)).with_context(ctx)?;
    let feasible = df.column("feasible").with_context(ctx)?.bool().with_context(ctx)?.clone();
    let lcc = df.column("lcc_eur_per_year").and_then(|c| c.cast(&DataType::Float64)).with_context(ctx)?;
    let sizes: Vec<polars::prelude::Column> = SIZE_VARIABLES
        .iter()
        .map(|v| df.column(v).and_then(|c| c.cast(&DataType::Float64)))
        .collect::<Result<_, _>>()
        .with_context(ctx)?;
    let mut rows = Vec::new();
    for i in 0..df.height() {
        let Some(id) = arch.str().ok().and_then(|c| c.get(i)) else { continue };
        let Some(a) = inputs.catalog.architectures.iter().position(|x| x.id == id) else { continue };
        let mut s = [None; N_SIZES];
        for (k, c) in sizes.iter().enumerate() {
            s[k] = c.f64().ok().and_then(|c| c.get(i));
        }
        let cost = match feasible.get(i) {
            Some(true) => lcc.f64().ok().and_then(|c| c.get(i)).unwrap_or(f64::NAN),
            _ => f64::NAN,
        };
        rows.push((Design { architecture: a, sizes: s }, cost));
    }
    Ok(Some(rows))
}

pub fn run(args: &NetworkArgs) -> anyhow::Result<()> {
    let mut inputs = args.settings.inputs()?;
    let region = crate::optimize::region_of(&args.tracks)?;
    inputs.services = crate::optimize::read_services(&args.tracks, &inputs.config)?;
    clean_leftovers(&args.out);
    let prices = Prices::of(&inputs.components, &inputs.config)?;
    let sharded = args.shard.is_some() || args.shards.is_some();
    let mut failed: Vec<String> = Vec::new();
    if !sharded {
        // The lines' own optimisation, where the results folder does not hold it yet.
        let t = crate::optimize::batch::run(&args.tracks, &args.out, &region, &inputs, None, None)?;
        if !t.io_failed.is_empty() {
            bail!(
                "{} tracks could not be read or written ({}): fix the cause and run again",
                t.io_failed.len(),
                t.io_failed[0]
            );
        }
    }
    let read = lines::read_lines(&args.tracks, &inputs.services, LineService::default_of(&inputs.config))?;
    let mut all: Vec<Line> = Vec::new();
    for r in read {
        match r {
            Ok(l) => all.push(l),
            Err((file, e)) => {
                tracing::warn!(file = %file.display(), "left out of the network: {e}");
                failed.push(file.display().to_string());
            }
        }
    }
    // Each line's own best designs: the candidates, and what the line costs alone.
    let mut best: Vec<(String, Design)> = Vec::new();
    let mut lines: Vec<Line> = Vec::new();
    let mut alone: Vec<Option<f64>> = Vec::new();
    for l in all {
        match read_best(&args.out, &region, &l, &inputs)? {
            Some(rows) => {
                let cheapest = rows.iter().map(|r| r.1).filter(|c| c.is_finite()).reduce(f64::min);
                best.extend(rows.into_iter().map(|(d, _)| (l.id.clone(), d)));
                alone.push(cheapest);
                lines.push(l);
            }
            None if sharded => bail!(
                "{}: no best/ for track {} — the network's shards need every line's own optimisation: run torpa batch \
                 (all shards) into {} first",
                args.out.display(),
                l.id,
                args.out.display()
            ),
            None => {
                tracing::warn!(track = %l.id, "left out of the network: its own optimisation failed (see errors/)");
                failed.push(l.id.clone());
            }
        }
    }
    if lines.is_empty() {
        bail!("--tracks {}: no line to decide on (no track that reads and optimises)", args.tracks.display());
    }
    let candidates = columns::candidates(&best, inputs.catalog.architectures.len());
    tracing::info!(region = %region, lines = lines.len(), candidates = candidates.len(), "network");
    // The columns: this shard's, or every line's that is not written yet.
    let hashes: Vec<String> =
        lines.iter().map(|l| columns::fingerprint(l, &candidates, &inputs, prices.island_supply_kw)).collect();
    let (shard, shards) = crate::optimize::shard_of(args.shard.as_deref(), args.shards)?;
    let costs: Vec<f64> = lines.iter().map(|l| l.track.length_m() * (l.track.sections.len() as f64 + 1.0)).collect();
    let to = crate::optimize::assign_shards(&costs, shards);
    let mine: Vec<usize> = (0..lines.len()).filter(|&i| !sharded || to[i] == shard).collect();
    let bar = crate::logging::progress_bar(mine.len() as u64);
    let computed: Vec<anyhow::Result<(usize, Vec<Evaluated>)>> = mine
        .par_iter()
        .map(|&i| {
            let l = &lines[i];
            if let Some(c) = columns::read(&args.out, &region, l, &hashes[i]) {
                bar.inc(1);
                return Ok((i, c));
            }
            let c = columns::evaluate_line(l, &candidates, &inputs, prices.island_supply_kw);
            columns::write(&args.out, &region, l, &hashes[i], &c)?;
            bar.inc(1);
            tracing::debug!(track = %l.id, columns = c.len(), "columns");
            Ok((i, c))
        })
        .collect();
    bar.finish_and_clear();
    let mut cols: Vec<Vec<Evaluated>> = vec![Vec::new(); lines.len()];
    for r in computed {
        let (i, c) = r?;
        cols[i] = c;
    }
    if sharded {
        tracing::info!(shard, shards, lines = mine.len(), "network columns written");
        return Ok(());
    }
    let plug_in: Vec<bool> = candidates
        .iter()
        .map(|c| {
            let spec = &inputs.catalog.architectures[c.architecture];
            spec.attributes().plug_in && spec.has("stationary_charging")
        })
        .collect();
    let options: Vec<_> =
        lines.iter().zip(&cols).map(|(l, c)| master::options(l, c, &candidates, &plug_in, &prices)).collect();
    let problem = Problem::new(&lines, &cols, options, &prices);
    let designs = search(&problem, &candidates, &inputs);
    write_outputs(args, &region, &problem, &candidates, &inputs, &designs, &alone)?;
    if !failed.is_empty() {
        return Err(crate::exit::PartialFailure {
            failed: failed.len(),
            total: failed.len() + lines.len(),
            what: "tracks",
            recorded: format!("left out of the network: {}", failed.join(", ")),
        }
        .into());
    }
    Ok(())
}

/// A fleet the search considers: its kind, architecture, one vehicle (a single fleet), and
/// which candidates its lines may run.
type FleetChoice<'a> = (&'static str, String, Option<usize>, Box<dyn Fn(usize) -> bool + Sync + 'a>);
/// A design found: fleet, step, fleet architecture, vehicle, each line's option.
type Found = (&'static str, &'static str, String, Option<usize>, Vec<usize>);

/// Every fleet the search considers, and its designs.
fn search(problem: &Problem, candidates: &[Candidate], inputs: &Inputs) -> Vec<NetworkDesign> {
    let n_arch = inputs.catalog.architectures.len();
    // (fleet, fleet architecture, candidate, which columns' candidates are allowed)
    let mut fleets: Vec<FleetChoice> = Vec::new();
    // One type for every line: among the candidates every line runs.
    for (c, cand) in candidates.iter().enumerate().filter(|(_, c)| c.network_wide) {
        fleets.push((
            "single",
            inputs.catalog.architectures[cand.architecture].id.clone(),
            Some(c),
            Box::new(move |k| k == c),
        ));
    }
    for a in 0..n_arch {
        if candidates.iter().any(|c| c.architecture == a) {
            fleets.push((
                "per-line",
                inputs.catalog.architectures[a].id.clone(),
                None,
                Box::new(move |k| candidates[k].architecture == a),
            ));
        }
    }
    fleets.push(("per-line", "mixed".into(), None, Box::new(|_| true)));
    let found: Vec<Vec<Found>> = fleets
        .par_iter()
        .map(|(fleet, arch, cand, allow)| {
            let allowed: Vec<Vec<usize>> = (0..problem.lines.len())
                .map(|l| {
                    (0..problem.options[l].len())
                        .filter(|&o| allow(problem.columns[l][problem.options[l][o].column].candidate))
                        .collect()
                })
                .collect();
            if allowed.iter().any(|a| a.is_empty()) {
                return Vec::new();
            }
            let alone = problem.alone(&allowed);
            let shared = problem.shared(&allowed, &alone);
            vec![(*fleet, "alone", arch.clone(), *cand, alone), (*fleet, "shared", arch.clone(), *cand, shared)]
        })
        .collect();
    found
        .into_iter()
        .flatten()
        .enumerate()
        .map(|(i, (fleet, step, arch, candidate, choice))| NetworkDesign {
            id: i as u32,
            fleet,
            fleet_architecture: arch,
            candidate,
            step,
            totals: if step == "alone" { problem.totals_alone(&choice) } else { problem.totals(&choice) },
            choice,
        })
        .collect()
}

/// The non-dominated feasible designs over (LCC, CO₂, investment).
fn front<'a>(designs: &[&'a NetworkDesign]) -> Vec<&'a NetworkDesign> {
    let key = |d: &NetworkDesign| [d.totals.lcc_eur_per_year, d.totals.co2_t_per_year, d.totals.investment_eur];
    let feasible: Vec<&NetworkDesign> = designs.iter().copied().filter(|d| d.totals.feasible).collect();
    feasible
        .iter()
        .copied()
        .filter(|d| {
            let a = key(d);
            !feasible.iter().any(|e| {
                let b = key(e);
                b.iter().zip(&a).all(|(x, y)| x <= y) && b.iter().zip(&a).any(|(x, y)| x < y)
            })
        })
        .collect()
}

/// The cheapest feasible design of each fleet architecture, in catalogue order (mixed last).
fn best_per_architecture<'a>(designs: &[&'a NetworkDesign], inputs: &Inputs) -> Vec<&'a NetworkDesign> {
    let mut order: Vec<&str> = inputs.catalog.architectures.iter().map(|a| a.id.as_str()).collect();
    order.push("mixed");
    order
        .iter()
        .filter_map(|a| {
            designs
                .iter()
                .copied()
                .filter(|d| d.totals.feasible && d.fleet_architecture == *a)
                .min_by(|x, y| x.totals.lcc_eur_per_year.total_cmp(&y.totals.lcc_eur_per_year).then(x.id.cmp(&y.id)))
        })
        .collect()
}

fn write_outputs(
    args: &NetworkArgs,
    region: &str,
    problem: &Problem,
    candidates: &[Candidate],
    inputs: &Inputs,
    designs: &[NetworkDesign],
    alone: &[Option<f64>],
) -> anyhow::Result<()> {
    let catalog = &inputs.catalog;
    let fleet = match args.fleet {
        Fleet::Single => "single",
        Fleet::PerLine => "per-line",
    };
    let all: Vec<&NetworkDesign> = designs.iter().collect();
    let ours: Vec<&NetworkDesign> = all.iter().copied().filter(|d| d.fleet == fleet).collect();
    let front = front(&ours);
    let best = best_per_architecture(&ours, inputs);
    let cheapest = |set: &[&NetworkDesign]| -> Option<usize> {
        set.iter()
            .enumerate()
            .filter(|(_, d)| d.totals.feasible)
            .min_by(|a, b| {
                a.1.totals.lcc_eur_per_year.total_cmp(&b.1.totals.lcc_eur_per_year).then(a.1.id.cmp(&b.1.id))
            })
            .map(|(i, _)| i)
    };
    let recommended = cheapest(&best).map(|i| best[i]);
    let others: Vec<&NetworkDesign> = all.iter().copied().filter(|d| d.fleet != fleet).collect();
    let other = cheapest(&others).map(|i| others[i]);
    let alone_sum: Option<f64> = alone.iter().copied().sum();
    let dir = args.out.join("network");
    let mut staged = ddm::atomic::Staged::new(&args.out.join(TMP_DIR));
    let mut table = |name: &str, df: polars::prelude::DataFrame| -> anyhow::Result<()> {
        let path = dir.join(format!("{name}.parquet"));
        let mut df = df;
        let bytes = crate::output::parquet::encode(&mut df, &format!("network_{name}"))?;
        staged.add(&path, &bytes).with_context(|| format!("writing {}", path.display()))
    };
    table("designs", tables::designs_frame(&all, candidates, catalog)?)?;
    table("front", tables::designs_frame(&front, candidates, catalog)?)?;
    table("best", tables::designs_frame(&best, candidates, catalog)?)?;
    table("lines", tables::lines_frame(&best, problem, candidates, catalog, alone)?)?;
    table("chargers", tables::chargers_frame(&best, catalog)?)?;
    table("islands", tables::islands_frame(&best, catalog)?)?;
    let paths = crate::summarize::read_paths(&args.tracks.join("paths.geojson"));
    let map = match recommended {
        Some(d) => report::map_svg(d, problem, candidates, catalog, &paths),
        None => report::map_svg(ours.first().copied().unwrap_or(&designs[0]), problem, candidates, catalog, &paths),
    };
    staged.add(&dir.join("map.svg"), map.as_bytes()).context("writing map.svg")?;
    let md = report::summary_md(region, fleet, recommended, &best, other, alone_sum, problem, candidates, catalog);
    staged.add(&dir.join("summary.md"), md.as_bytes()).context("writing summary.md")?;
    staged.commit().with_context(|| format!("writing {}", dir.display()))?;
    match recommended {
        Some(d) => tracing::info!(
            region = %region,
            fleet,
            architecture = %d.fleet_architecture,
            lcc_k_eur_per_year = format!("{:.0}", d.totals.lcc_eur_per_year / 1e3),
            chargers = d.totals.chargers.len(),
            islands = d.totals.islands.len(),
            designs = designs.len(),
            out = %dir.display(),
            "network decided"
        ),
        None => tracing::warn!(region = %region, fleet, out = %dir.display(), "no feasible network design"),
    }
    Ok(())
}
