//! `torpa-etl`: track generation, the one command that reads elevation rasters through GDAL
//! (and so loads GDAL's libraries). Users run it as `torpa tracks`, which runs this binary
//! beside it with the same arguments; it can be run directly too.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use torpa::{etl, exit, logging};

#[derive(Parser)]
#[command(name = "torpa-etl", version, about = "torpa's track generation (run as `torpa tracks`)")]
struct Cli {
    #[command(flatten)]
    global: logging::GlobalOptions,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the sectioned XML tracks of a region from OSM, elevation and timetable sources.
    Tracks(torpa::etl::tracks::Args),
}

/// mimalloc, as in `torpa`: the OSM stage's decoding allocates and frees every block's
/// vectors, a fifth of its time in glibc's allocator.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let cli: Cli = match logging::start(|c: &Cli| &c.global) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        Command::Tracks(a) => run_tracks(&a.region, a.mirror, a.cache, &a.out),
    };
    logging::finish(result, cli.global.log_format)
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
