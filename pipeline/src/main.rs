//! # torpa — the command
//!
//! `torpa simulate` drives a track with a vehicle and writes `summary.json`,
//! `timeseries.parquet`, `timeseries.csv` and `profile.svg`. Without `--track` / `--vehicle`
//! it runs the embedded default: Ulm Hbf – Oberstdorf with a VT612, the paper's validation.
//! `torpa check-track` validates track files.
//!
//! What it is not: the simulation itself lives in the `ddm` crate; this crate reads inputs,
//! calls it, and writes outputs (Parquet through polars, SVG by hand).
//!
//! Exit codes (README "Exit codes"): 0 all done; 3 some tracks or lines failed for reasons of
//! their data, each recorded (`errors/`, `report.md`), the others done; 1 an error that stopped
//! the run (bad invocation, unreadable inputs, a failed write); 101 a crash (a panic).

mod defaults;
mod design;
mod etl;
mod exit;
mod optimize;
mod output;
mod simulate;
mod summarize;
mod validate;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
pub use defaults::{DEFAULT_TRACK, DEFAULT_TRACK_NAME, DEFAULT_VEHICLE, DEFAULT_VEHICLE_NAME};

#[derive(Parser)]
#[command(name = "torpa", version, about = "Toolbox for Optimal Railway Propulsion Architectures")]
struct Cli {
    /// Warnings and errors only.
    #[arg(short, long, global = true, conflicts_with = "verbose", help_heading = "Global options")]
    quiet: bool,
    /// More detail: -v debug, -vv trace. Without -q/-v the level comes from TORPA_LOG, else
    /// RUST_LOG (tracing's filter syntax, e.g. `torpa=debug`), else info.
    #[arg(short, long, global = true, action = clap::ArgAction::Count, help_heading = "Global options")]
    verbose: u8,
    /// Log format on standard error: `text` (colours only on a terminal, never with NO_COLOR
    /// or TERM=dumb) or `json` (one object a line, the outcome and errors too, for log
    /// collectors in a cluster).
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Text, help_heading = "Global options")]
    log_format: LogFormat,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

#[derive(Subcommand)]
enum Command {
    /// Drive a track with a vehicle under a driving strategy.
    Simulate(simulate::Args),
    /// Pareto-optimal propulsion architectures and sizes for one track.
    Optimize(optimize::OptimizeArgs),
    /// Optimise every track of a folder (resumable, sharded), results as hive-partitioned Parquet.
    Batch(optimize::BatchArgs),
    /// The region's answer per line from the tracks and the optimisation results:
    /// summary.parquet, summary.md, summary.geojson, summary.svg.
    Summarize(summarize::Args),
    /// Build the sectioned XML tracks of a region from OSM, elevation and timetable sources.
    Tracks {
        /// Region config (config/regions/*.toml).
        #[arg(long)]
        region: PathBuf,
        /// Read sources from this folder instead of the network (default: TORPA_MIRROR).
        #[arg(long)]
        mirror: Option<PathBuf>,
        /// Download cache.
        #[arg(long, default_value = "out/cache")]
        cache: PathBuf,
        /// Output folder: the track XML files, index.parquet, services.parquet,
        /// stations.parquet, paths.geojson, report.json and report.md.
        #[arg(long)]
        out: PathBuf,
    },
    /// Read the rail network of an OSM extract (the OSM stage alone) and print what it holds
    /// as JSON: rail ways, stops, line relations, nodes.
    Osm {
        /// OSM extract: PBF (.osm.pbf), OSM XML (.osm), or OSM XML compressed with gzip or
        /// bzip2 (.osm.gz, .osm.bz2); the format is told by the file's first bytes.
        pbf: PathBuf,
    },
    /// Reproduce what torpa claims from the paper — Table 1 (mass model) and Table 3
    /// (Ulm–Oberstdorf, the DLR's and the paper's own column) — beside the published figures;
    /// exit 1 when a figure is outside its tolerance.
    Validate(validate::Args),
    /// Read and validate track files; print one line per file.
    CheckTrack {
        /// Track XML files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // --help and --version print and exit 0; a bad invocation is an error (1).
        Err(e) => {
            let code = if e.use_stderr() { exit::ERROR } else { exit::OK };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    if let Err(e) = init_logging(&cli) {
        eprintln!("torpa: error: {e:#}");
        return ExitCode::from(exit::ERROR);
    }
    let json = cli.log_format == LogFormat::Json;
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(&args),
        Command::Optimize(args) => optimize::run_optimize(&args),
        Command::Batch(args) => optimize::run_batch(&args),
        Command::Summarize(args) => defaults::default_catalog().and_then(|c| summarize::run(&args, &c)),
        Command::Validate(args) => validate::run(&args),
        Command::CheckTrack { files } => check_tracks(&files),
        Command::Osm { pbf } => osm_summary(&pbf),
        Command::Tracks { region, mirror, cache, out } => run_tracks(&region, mirror, cache, &out),
    };
    // The outcome, as a log line in JSON (so that a collector reads only JSON), else as text.
    let (code, message) = match &result {
        Ok(()) => (exit::OK, None),
        Err(e) if e.downcast_ref::<exit::PartialFailure>().is_some() => (exit::PARTIAL, Some(format!("{e:#}"))),
        Err(e) => (exit::ERROR, Some(format!("{e:#}"))),
    };
    match (&message, json) {
        (None, true) => tracing::info!(exit_code = code, "done"),
        (Some(m), true) => tracing::error!(exit_code = code, "{m}"),
        (Some(m), false) if code == exit::PARTIAL => eprintln!("torpa: {m}"),
        (Some(m), false) => eprintln!("torpa: error: {m}"),
        (None, false) => {}
    }
    ExitCode::from(code)
}

/// The log filter: -q/-v when given, else TORPA_LOG, else RUST_LOG, else info. A filter that
/// does not parse is an error naming the variable, never a silent fallback.
fn log_filter(quiet: bool, verbose: u8) -> anyhow::Result<tracing_subscriber::EnvFilter> {
    use tracing_subscriber::EnvFilter;
    let level = match (quiet, verbose) {
        (true, _) => Some("warn"),
        (false, 0) => None,
        (false, 1) => Some("debug"),
        (false, _) => Some("trace"),
    };
    if let Some(level) = level {
        return Ok(EnvFilter::new(level));
    }
    for var in ["TORPA_LOG", "RUST_LOG"] {
        if let Some(value) = std::env::var_os(var) {
            let value = value.to_string_lossy();
            return EnvFilter::builder().parse(value.as_ref()).map_err(|e| {
                anyhow::anyhow!("{var}={value:?} is not a log filter ({e}): expected e.g. info, warn or torpa=debug")
            });
        }
    }
    Ok(EnvFilter::new("info"))
}

fn init_logging(cli: &Cli) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let filter = log_filter(cli.quiet, cli.verbose)?;
    let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty())
        || std::env::var_os("TERM").is_some_and(|t| t == "dumb");
    let ansi = std::io::stderr().is_terminal() && !no_color;
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false);
    match cli.log_format {
        LogFormat::Text => builder.with_ansi(ansi).init(),
        LogFormat::Json => builder.json().with_ansi(false).init(),
    }
    Ok(())
}

fn run_tracks(
    region: &std::path::Path,
    mirror: Option<PathBuf>,
    cache: PathBuf,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let r = etl::region::Region::load(region)?;
    let mirror = mirror.or_else(|| std::env::var_os("TORPA_MIRROR").map(PathBuf::from));
    let report = etl::tracks::build_region(&r, mirror, cache, out)?;
    for s in &report.failed {
        tracing::warn!("failed: {s}");
    }
    for s in &report.warnings {
        tracing::warn!("{s}");
    }
    // Skipped plans (duplicates, lines beyond the extract) can be thousands: in report.md.
    for s in &report.skipped {
        tracing::debug!("skipped: {s}");
    }
    tracing::info!(region = %r.name, tracks = report.tracks.len(), failed = report.failed.len(), skipped = report.skipped.len(), out = %out.display(), "tracks built");
    if !report.failed.is_empty() {
        return Err(exit::PartialFailure {
            failed: report.failed.len(),
            total: report.failed.len() + report.tracks.len(),
            what: "lines",
            recorded: format!("see {}", out.join("report.md").display()),
        }
        .into());
    }
    Ok(())
}

fn osm_summary(pbf: &std::path::Path) -> anyhow::Result<()> {
    let start = std::time::Instant::now();
    let filter = etl::osm::OsmFilter::default();
    let net = etl::osm::read_network(pbf, &filter)?;
    let seconds = start.elapsed().as_secs_f64();
    let size = std::fs::metadata(pbf)?.len();
    let summary = serde_json::json!({
        "file": pbf.display().to_string(),
        "size_bytes": size,
        "rail_ways_seen": net.rail_ways_seen,
        "rail_ways": net.ways.len(),
        "stops": net.stops.len(),
        // Line relations of the kinds the filter reads (route=train and route=light_rail by
        // default): not train routes alone.
        "routes": net.routes.len(),
        "route_kinds": filter.routes,
        "rail_nodes": net.nodes.len(),
        "rail_nodes_outside_extract": net.missing_nodes,
        "relations_seen": net.relations_seen,
        "seconds": seconds,
        "mb_per_s": size as f64 / 1e6 / seconds,
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

fn check_tracks(files: &[PathBuf]) -> anyhow::Result<()> {
    let mut bad = 0;
    for f in files {
        match ddm::read_track(f) {
            Ok(t) => println!(
                "{}: ok: {} sections, {:.1} km, {} stations",
                f.display(),
                t.sections.len(),
                t.length_m() / 1e3,
                t.stations.len()
            ),
            Err(e) => {
                println!("{e}");
                bad += 1;
            }
        }
    }
    if bad > 0 {
        anyhow::bail!("{bad} of {} track files are invalid", files.len());
    }
    Ok(())
}
