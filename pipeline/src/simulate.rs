//! `torpa simulate`: inputs → `ddm::simulate` → the output folder.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use ddm::{SimOptions, Strategy, Track, Vehicle};

use crate::output;

#[derive(clap::Args)]
pub struct Args {
    /// Track XML; default: the embedded Ulm Hbf – Oberstdorf validation track.
    #[arg(long)]
    track: Option<PathBuf>,
    /// Vehicle TOML; default: the embedded VT612.
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Driving strategy: min-time (1), constant-speed (2) or coast-cruise (3).
    #[arg(long, default_value = "min-time")]
    strategy: Strategy,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
    /// Time step while moving, s.
    #[arg(long, default_value_t = 1.0)]
    dt: f64,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let track: Track = match &args.track {
        Some(p) => ddm::read_track(p)?,
        None => ddm::track::read_track_str(crate::DEFAULT_TRACK, crate::DEFAULT_TRACK_NAME)?,
    };
    let vehicle = match &args.vehicle {
        Some(p) => Vehicle::load(p)?,
        None => Vehicle::from_toml(crate::DEFAULT_VEHICLE, crate::DEFAULT_VEHICLE_NAME)?,
    };
    let opts = SimOptions { dt_s: args.dt, ..Default::default() };
    tracing::info!(track = %track.name, vehicle = %vehicle.name, strategy = args.strategy.name(), "simulating");
    let started = Instant::now();
    let result = ddm::simulate(&track, &vehicle, args.strategy, &opts)
        .with_context(|| format!("simulating track {:?} with vehicle {:?}", track.id, vehicle.id))?;
    let elapsed = started.elapsed();
    let summary = output::summary::Summary::new(&track, &vehicle, &result, &opts);
    // The four outputs appear together or not at all: a full disk leaves the folder as it was
    // (and no folder where there was none).
    let existed = args.out.exists();
    let tmp = args.out.join(crate::optimize::TMP_DIR);
    let written = (|| {
        let mut staged = ddm::atomic::Staged::new(&tmp);
        output::summary::write(&summary, &args.out.join("summary.json"), &mut staged)?;
        let series = result.series.as_ref().expect("recorded");
        output::timeseries::write_parquet(series, &args.out.join("timeseries.parquet"), &mut staged)?;
        output::timeseries::write_csv(series, &args.out.join("timeseries.csv"), &mut staged)?;
        output::plot::write_profile(&track, &result, &args.out.join("profile.svg"), &mut staged)?;
        staged.commit().with_context(|| format!("writing the outputs into {}", args.out.display()))
    })();
    let _ = std::fs::remove_dir(&tmp);
    if written.is_err() && !existed {
        let _ = std::fs::remove_dir(&args.out);
    }
    written?;
    for w in &summary.warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(
        distance_km = format!("{:.1}", summary.distance_m / 1e3),
        running_time_s = format!("{:.0}", summary.running_time_s),
        propulsion_energy_kwh = format!("{:.1}", summary.propulsion_energy_kwh),
        total_energy_kwh = format!("{:.1}", summary.energy.total_energy_kwh),
        fuel_l = format!("{:.1}", summary.energy.fuel_l),
        simulated_in_ms = format!("{:.1}", elapsed.as_secs_f64() * 1e3),
        out = %args.out.display(),
        "done"
    );
    Ok(())
}
