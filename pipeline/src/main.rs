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

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use torpa::{defaults, etl, logging, network, optimize, simulate, summarize, validate};

#[derive(Parser)]
#[command(name = "torpa", version, about = "Toolbox for Optimal Railway Propulsion Architectures")]
struct Cli {
    #[command(flatten)]
    global: logging::GlobalOptions,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Drive a track with a vehicle under a driving strategy.
    Simulate(simulate::Args),
    /// Pareto-optimal propulsion architectures and sizes for one track.
    Optimize(optimize::OptimizeArgs),
    /// Optimise every track of a folder (resumable, sharded), results as hive-partitioned Parquet.
    Batch(optimize::BatchArgs),
    /// Decide a region's lines together: the fleet, shared chargers and wire islands, each
    /// paid once (runs the lines' own optimisation where the results lack it; sharded).
    Network(network::NetworkArgs),
    /// The region's answer per line from the tracks and the optimisation results:
    /// summary.parquet, summary.md, summary.geojson, summary.svg.
    Summarize(summarize::Args),
    /// Build the sectioned XML tracks of a region from OSM, elevation and timetable sources
    /// (runs torpa-etl, installed beside torpa: the one command that loads GDAL).
    Tracks(etl::tracks::Args),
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

/// mimalloc rather than glibc's allocator: the OSM stage (`torpa osm`) decodes blocks whose
/// vectors are allocated and freed by the million (a fifth of its time went to glibc's
/// malloc and free; 26 % less CPU with mimalloc on the replicated network).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let cli: Cli = match logging::start(|c: &Cli| &c.global) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(&args),
        Command::Optimize(args) => optimize::run_optimize(&args),
        Command::Batch(args) => optimize::run_batch(&args),
        Command::Network(args) => network::run(&args),
        Command::Summarize(args) => defaults::default_catalog().and_then(|c| summarize::run(&args, &c)),
        Command::Validate(args) => validate::run(&args),
        Command::CheckTrack { files } => check_tracks(&files),
        Command::Osm { pbf } => osm_summary(&pbf),
        Command::Tracks(_) => return run_etl(&cli.global),
    };
    logging::finish(result, cli.global.log_format)
}

/// `torpa tracks`: the ETL binary beside this one (`torpa-etl`), with the same arguments; its
/// exit code is this one's. The ETL alone reads rasters, so that `torpa` does not load GDAL.
fn run_etl(global: &logging::GlobalOptions) -> ExitCode {
    let etl = std::env::current_exe().ok().and_then(|p| p.parent().map(|d| d.join("torpa-etl")));
    let Some(etl) = etl.filter(|p| p.exists()) else {
        let r: anyhow::Result<()> = Err(anyhow::anyhow!(
            "torpa tracks runs torpa-etl, which is not beside {}: install both (cargo build builds both)",
            std::env::current_exe().map(|p| p.display().to_string()).unwrap_or_default()
        ));
        return logging::finish(r, global.log_format);
    };
    // Everything after the program name, as given (global flags included); the ETL takes
    // this process's place, so that its exit status — a signal too — and pid are torpa's.
    use std::os::unix::process::CommandExt;
    let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    let e = std::process::Command::new(&etl).args(&args).exec();
    logging::finish(Err(anyhow::anyhow!("running {}: {e}", etl.display())), global.log_format)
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
