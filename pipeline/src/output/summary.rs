//! `summary.json`: the run's totals, one row per section and one per power module.

use std::path::Path;

use anyhow::Context;
use ddm::power::ModuleKind;
use ddm::sim::Timing;
use ddm::{RunResult, SimOptions, Track, Vehicle};
use serde::Serialize;

const KWH: f64 = 3.6e6;

#[derive(Debug, Serialize)]
pub struct Summary {
    pub torpa_version: &'static str,
    pub track_id: String,
    pub track_name: String,
    pub vehicle_id: String,
    pub vehicle_name: String,
    pub strategy: String,
    pub dt_s: f64,
    /// The longest step of a steady cruise (`SimOptions::cruise_dt_s`).
    pub cruise_dt_s: f64,
    pub distance_m: f64,
    /// Sum of section running times (departure to arrival), dwell excluded.
    pub running_time_s: f64,
    pub dwell_time_s: f64,
    /// Traction energy at the wheel (the DLR study's "propulsion energy").
    pub propulsion_energy_kwh: f64,
    #[serde(flatten)]
    pub energy: Energy,
    pub propulsion_unit_losses_kwh: f64,
    pub module_losses_kwh: f64,
    /// (inputs − outputs) / inputs of the energy books; 0 up to rounding.
    pub energy_balance_relative_error: f64,
    pub sections: Vec<SectionRow>,
    pub modules: Vec<ModuleRow>,
    pub warnings: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct SectionRow {
    pub index: usize,
    pub from: String,
    pub to: String,
    pub from_name: String,
    pub to_name: String,
    pub length_m: f64,
    pub dwell_time_s: f64,
    pub running_time_s: f64,
    pub track_time_s: Option<f64>,
    /// minimum_time, met (within a second), missed (the closest speed is further off: the
    /// running time jumps across the track time), infeasible or early.
    pub timing: &'static str,
    /// v_target (strategy 2) or v_cruise (strategy 3) that met the track time, or came closest.
    pub timing_parameter_kmh: Option<f64>,
    /// Running time − track time, s (> 0 late), where the section has a track time.
    pub deviation_s: Option<f64>,
    /// How much later than the track time the train arrives even at minimum time.
    pub shortfall_s: Option<f64>,
    pub max_speed_kmh: f64,
    #[serde(flatten)]
    pub energy: Energy,
    pub losses_kwh: f64,
}

#[derive(Debug, Serialize)]
pub struct ModuleRow {
    pub module: &'static str,
    pub delivered_kwh: f64,
    pub absorbed_kwh: f64,
    pub losses_kwh: f64,
    pub fuel_kwh: f64,
    pub external_in_kwh: f64,
    pub external_out_kwh: f64,
    pub consumed_kwh: f64,
    pub peak_out_kw: f64,
    pub peak_in_kw: f64,
    pub stored_start_kwh: f64,
    pub stored_end_kwh: f64,
    pub soc_min: Option<f64>,
    pub soc_max: Option<f64>,
}

/// The energy figures of a run or of one section.
#[derive(Debug, Serialize)]
pub struct Energy {
    pub wheel_traction_energy_kwh: f64,
    pub wheel_braking_energy_kwh: f64,
    /// Energy the power sources delivered to the power node (engine / fuel-cell output, line
    /// energy taken, net storage discharge): propulsion-unit input + auxiliaries − recuperation.
    pub total_energy_kwh: f64,
    /// The paper's metric: fuel + hydrogen + external electric energy + storage difference.
    pub energy_consumption_kwh: f64,
    pub fuel_l: f64,
    pub fuel_kwh: f64,
    pub hydrogen_kg: f64,
    pub hydrogen_kwh: f64,
    pub external_in_kwh: f64,
    pub external_out_kwh: f64,
    /// Stored energy at the start minus at the end.
    pub storage_difference_kwh: f64,
    pub auxiliaries_kwh: f64,
    pub backup_brake_kwh: f64,
}

impl Energy {
    fn new(r: &RunResult, b: &ddm::power::Books, mods: &Totals) -> Energy {
        let diesel = fuel_of(mods, ModuleKind::Diesel);
        let hydrogen = fuel_of(mods, ModuleKind::FuelCell);
        let storage = storage_difference_j(mods);
        Energy {
            wheel_traction_energy_kwh: b.wheel_traction_j / KWH,
            wheel_braking_energy_kwh: b.wheel_brake_j / KWH,
            total_energy_kwh: source_energy_j(mods) / KWH,
            energy_consumption_kwh: (b.fuel_j + b.external_in_j - b.external_out_j + storage) / KWH,
            fuel_l: r.fuel_j_per_l.map_or(0.0, |per_l| diesel / per_l),
            fuel_kwh: diesel / KWH,
            hydrogen_kg: r.hydrogen_j_per_kg.map_or(0.0, |per_kg| hydrogen / per_kg),
            hydrogen_kwh: hydrogen / KWH,
            external_in_kwh: b.external_in_j / KWH,
            external_out_kwh: b.external_out_j / KWH,
            storage_difference_kwh: storage / KWH,
            auxiliaries_kwh: b.auxiliaries_j / KWH,
            backup_brake_kwh: b.backup_brake_j / KWH,
        }
    }
}

type Totals = [(ModuleKind, ddm::power::ModuleTotals)];

/// Chemical energy of one kind of source (diesel or hydrogen), J.
fn fuel_of(mods: &Totals, kind: ModuleKind) -> f64 {
    // `+ 0.0`: an empty sum is −0.0, which JSON would show as such.
    mods.iter().filter(|(k, _)| *k == kind).map(|(_, t)| t.fuel_j).sum::<f64>() + 0.0
}

/// Stored energy at the start minus at the end, J.
fn storage_difference_j(mods: &Totals) -> f64 {
    mods.iter().filter(|(k, _)| k.is_storage()).map(|(_, t)| t.stored_start_j - t.stored_end_j).sum::<f64>() + 0.0
}

/// Energy the sources delivered to the bus, J, from per-module totals.
fn source_energy_j(modules: &Totals) -> f64 {
    modules
        .iter()
        .filter(|(k, _)| k.is_primary() || k.is_external() || k.is_storage())
        .map(|(k, t)| if k.is_storage() || k.is_external() { t.delivered_j - t.absorbed_j } else { t.delivered_j })
        .sum()
}

impl Summary {
    pub fn new(track: &Track, vehicle: &Vehicle, r: &RunResult, opts: &SimOptions) -> Summary {
        // The step the run drove with (a timed strategy's own).
        let opts = &opts.for_strategy(r.strategy);
        let b = &r.books;
        let name = |id: &str| track.station(id).map_or(id.to_string(), |s| s.name.clone());
        let mut warnings = Vec::new();
        let sections = r
            .sections
            .iter()
            .map(|s| {
                let (timing, param, shortfall) = match s.timing {
                    Timing::MinimumTime => ("minimum_time", None, None),
                    Timing::Met { parameter_mps } => ("met", Some(parameter_mps * 3.6), None),
                    Timing::Infeasible { shortfall_s } => {
                        warnings.push(format!(
                            "section {} ({}): track time {:.0} s cannot be met even at minimum time: {:.1} s late",
                            s.index,
                            track.section_label(s.index),
                            s.track_time_s.unwrap_or_default(),
                            shortfall_s
                        ));
                        ("infeasible", None, Some(shortfall_s))
                    }
                    Timing::Missed { parameter_mps, deviation_s } => {
                        warnings.push(format!(
                            "section {} ({}): track time {:.0} s missed by {:+.1} s: the running time jumps across it \
                             (closest at {:.1} km/h); no speed meets it within {:.0} s",
                            s.index,
                            track.section_label(s.index),
                            s.track_time_s.unwrap_or_default(),
                            deviation_s,
                            parameter_mps * 3.6,
                            ddm::sim::MET_WITHIN_S.max(opts.dt_s),
                        ));
                        ("missed", Some(parameter_mps * 3.6), None)
                    }
                    Timing::Early { margin_s } => {
                        warnings.push(format!(
                            "section {} ({}): arrives {:.1} s early even at the slowest cruise speed tried",
                            s.index,
                            track.section_label(s.index),
                            margin_s
                        ));
                        ("early", None, None)
                    }
                };
                SectionRow {
                    index: s.index,
                    from: s.from.clone(),
                    to: s.to.clone(),
                    from_name: name(&s.from),
                    to_name: name(&s.to),
                    length_m: s.length_m,
                    dwell_time_s: s.dwell_time_s,
                    running_time_s: s.running_time_s,
                    track_time_s: s.track_time_s,
                    timing,
                    timing_parameter_kmh: param,
                    deviation_s: s.track_time_s.map(|t| s.running_time_s - t),
                    shortfall_s: shortfall,
                    max_speed_kmh: s.max_speed_mps * 3.6,
                    energy: Energy::new(r, &s.books, &s.modules),
                    losses_kwh: (s.books.pu_loss_j + s.books.module_loss_j) / KWH,
                }
            })
            .collect();
        let modules = r
            .modules
            .iter()
            .map(|(k, t)| ModuleRow {
                module: k.name(),
                delivered_kwh: t.delivered_j / KWH,
                absorbed_kwh: t.absorbed_j / KWH,
                losses_kwh: t.loss_j / KWH,
                fuel_kwh: t.fuel_j / KWH,
                external_in_kwh: t.external_in_j / KWH,
                external_out_kwh: t.external_out_j / KWH,
                consumed_kwh: t.consumed_j / KWH,
                peak_out_kw: t.peak_out_w / 1e3,
                peak_in_kw: t.peak_in_w / 1e3,
                stored_start_kwh: t.stored_start_j / KWH,
                stored_end_kwh: t.stored_end_j / KWH,
                soc_min: t.soc_min,
                soc_max: t.soc_max,
            })
            .collect();
        Summary {
            torpa_version: env!("CARGO_PKG_VERSION"),
            track_id: track.id.clone(),
            track_name: track.name.clone(),
            vehicle_id: vehicle.id.clone(),
            vehicle_name: vehicle.name.clone(),
            strategy: r.strategy.name().to_string(),
            dt_s: opts.dt_s,
            cruise_dt_s: opts.cruise_dt_s,
            distance_m: r.distance_m(),
            running_time_s: r.running_time_s(),
            dwell_time_s: r.dwell_time_s(),
            propulsion_energy_kwh: b.wheel_traction_j / KWH,
            energy: Energy::new(r, b, &r.modules),
            propulsion_unit_losses_kwh: b.pu_loss_j / KWH,
            module_losses_kwh: b.module_loss_j / KWH,
            energy_balance_relative_error: b.relative_imbalance(),
            sections,
            modules,
            warnings,
        }
    }
}

/// Stage `summary.json` at `path` into `staged` (renamed into place with the run's other files).
pub fn write(summary: &Summary, path: &Path, staged: &mut ddm::atomic::Staged) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(summary).context("serialising summary")?;
    text.push('\n');
    staged.add(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}
