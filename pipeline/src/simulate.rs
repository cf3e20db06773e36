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
    /// Driving strategy, with torpa's rules: min-time (1), constant-speed (2) or coast-cruise
    /// (3); or as the paper defines them: paper-1 (braking with the maximum force limited by
    /// P_max), paper-2 (constant speed with --traction-share and --brake-deceleration),
    /// paper-3 (accelerate to v_max, coast to v_cruise, with the same parameters). README,
    /// "Driving strategies", gives every rule.
    #[arg(long, default_value = "min-time")]
    strategy: StrategyChoice,
    /// Strategies 2 and 3: the share of the largest tractive force the driver uses (0.05 … 1).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    traction_share: f64,
    /// paper-2 and paper-3: the braking deceleration, m/s² (0.05 … 3); default: the vehicle's
    /// service deceleration.
    #[arg(long, allow_negative_numbers = true)]
    brake_deceleration: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
    /// Time step while moving, s (0.01 … 10); default 2 s for minimum time, 1 s for the timed
    /// strategies (their running time meets a track time within a second). A step ends early
    /// where the speed limit the train holds ends or it meets a braking curve
    #[arg(long, allow_negative_numbers = true)]
    dt: Option<f64>,
    /// The longest step of a steady cruise, s (0 … 60): where the train holds a level limit on
    /// one subsection and no storage steers the energy manager, so many steps are one (the
    /// same forces; the time series gets one row for them). At or below --dt, every step is
    /// --dt.
    #[arg(long, default_value_t = ddm::SimOptions::default().cruise_dt_s, allow_negative_numbers = true)]
    cruise_dt: f64,
}

/// A strategy by name: which of the three, and whether with torpa's rules or the paper's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrategyChoice {
    pub strategy: Strategy,
    pub paper: bool,
}

impl std::str::FromStr for StrategyChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<StrategyChoice, String> {
        let (paper, rest) = match s.strip_prefix("paper-") {
            Some(n) => (true, n),
            None => (false, s),
        };
        let strategy: Strategy = rest
            .parse()
            .map_err(|e: String| format!("{e}; or as the paper defines them: paper-1, paper-2, paper-3"))?;
        Ok(StrategyChoice { strategy, paper })
    }
}

impl StrategyChoice {
    pub fn name(&self) -> String {
        match (self.paper, self.strategy) {
            (false, s) => s.name().to_string(),
            (true, Strategy::MinimumTime) => "paper-1".into(),
            (true, Strategy::ConstantSpeed) => "paper-2".into(),
            (true, Strategy::CoastCruise) => "paper-3".into(),
        }
    }

    /// The run's options: torpa's rules (service braking, strategy 3 up to 1.25 v_cruise), or
    /// the paper's (strategy 1 brakes with the largest force P_max allows; 2 and 3 with the
    /// given deceleration; 3 accelerates to v_max before coasting).
    pub fn options(
        &self,
        base: SimOptions,
        traction_share: f64,
        brake_deceleration: Option<f64>,
        vehicle: &Vehicle,
    ) -> SimOptions {
        let mut o = SimOptions { traction_share, ..base };
        if self.paper {
            o.brake = match self.strategy {
                Strategy::MinimumTime => ddm::BrakeRule::MaxEffort,
                _ => ddm::BrakeRule::Deceleration(brake_deceleration.unwrap_or(vehicle.service_deceleration_mps2)),
            };
            if self.strategy == Strategy::CoastCruise {
                o.coast_band = f64::INFINITY;
            }
        } else if let Some(a) = brake_deceleration {
            o.brake = ddm::BrakeRule::Deceleration(a);
        }
        o
    }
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
    let opts = args.strategy.options(
        SimOptions {
            dt_s: args.dt.unwrap_or(SimOptions::default().dt_s),
            timed_dt_s: args.dt.unwrap_or(SimOptions::default().timed_dt_s),
            cruise_dt_s: args.cruise_dt,
            ..Default::default()
        },
        args.traction_share,
        args.brake_deceleration,
        &vehicle,
    );
    tracing::info!(track = %track.name, vehicle = %vehicle.name, strategy = %args.strategy.name(), "simulating");
    let started = Instant::now();
    let result = ddm::simulate(&track, &vehicle, args.strategy.strategy, &opts)
        .with_context(|| format!("simulating track {:?} with vehicle {:?}", track.id, vehicle.id))?;
    let elapsed = started.elapsed();
    let mut summary = output::summary::Summary::new(&track, &vehicle, &result, &opts);
    // The name the run was asked for: paper-1 … paper-3 say that the paper's rules were used.
    summary.strategy = args.strategy.name();
    // The four outputs appear together or not at all: a full disk leaves the folder as it was
    // (and no folder where there was none).
    let existed = args.out.exists();
    let tmp = args.out.join(crate::output::hive::TMP_DIR);
    let written = (|| {
        let mut staged = ddm::atomic::Staged::new(&tmp);
        let series = result.series.as_ref().expect("recorded");
        // Encoded and flushed to the disk side by side (most of a run's time is in its
        // writers); renamed in this order, the summary last.
        let parquet = staged.reserve(&args.out.join("timeseries.parquet"))?;
        let csv = staged.reserve(&args.out.join("timeseries.csv"))?;
        let svg = staged.reserve(&args.out.join("profile.svg"))?;
        let write = |slot: &ddm::atomic::Slot, bytes: &[u8]| {
            slot.write(bytes).with_context(|| format!("writing {}", slot.path().display()))
        };
        std::thread::scope(|scope| {
            let parquet = scope.spawn(|| write(&parquet, &output::timeseries::parquet_bytes(series)?));
            let csv = scope.spawn(|| write(&csv, &output::timeseries::csv_bytes(series)?));
            let svg = write(&svg, output::plot::render(&track, &result).as_bytes());
            parquet.join().expect("the Parquet encoder").and(csv.join().expect("the CSV encoder")).and(svg)
        })?;
        output::summary::write(&summary, &args.out.join("summary.json"), &mut staged)?;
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
