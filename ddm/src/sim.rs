//! The simulation: a vehicle drives a track section by section under a strategy, its energy
//! manager feeding the propulsion unit; the result is a [`RunResult`] with per-section and
//! per-module energy books and, if asked, the full time series.

use crate::driver::{Adc, DriveParams, DriverPhase, DrivingState, Steady, Strategy};
use crate::envelope::{BrakeRule, Envelope, SharedEnvelopes};
use crate::physics::{G, KMH, per_step};
use crate::power::{Books, EnergyManager, ModuleKind, ModuleTotals, StepContext};
use crate::profile::SectionProfile;
use crate::track::Track;
use crate::vehicle::Vehicle;
use std::sync::Arc;

/// Numerical settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Time step while moving, s; a step ends early at an event (the driver's phase changes
    /// within it: a level limit ends, a braking curve is met). Default 2 s [E: the VT612 on
    /// Ulm–Oberstdorf, against steps of 0.1 s: +0.01 % running time, −0.08 % traction energy,
    /// −0.08 % fuel, where steps of 1 s without the events erred by −0.04, −0.19 and −0.16 %;
    /// 1 s now errs by −0.01, −0.06 and −0.06 % (BENCHMARKS.md, eleventh sitting)].
    pub dt_s: f64,
    /// The timed strategies' (2 and 3) time step while moving, s, in place of `dt_s`. Default
    /// 1 s [E: their running time must meet a section's track time within [`MET_WITHIN_S`]
    /// (one step where the step is longer); at 2 s, a coast-cruise run over the strategies
    /// test's 70 / 90 / 100 km/h section was met only 2.0 s off its track time].
    pub timed_dt_s: f64,
    /// Time step while standing in a station, s.
    pub dwell_dt_s: f64,
    /// The longest step of a steady cruise, s: where the train holds a level envelope's
    /// speed on one subsection, so many steps of `dt_s` are one step (the driver's forces are
    /// the same in each; the energy manager splits the power once for the whole time, as it
    /// does for a dwell's `dwell_dt_s`) — as many as `EnergyManager::steady_steps` allows: all
    /// without a storage, and with one as far as none of the split's decisions can change.
    /// At or below `dt_s`, every train steps by `dt_s`.
    /// Default 10 s [E: without a storage the merged steps are to rounding the steps they
    /// stand for, so the length only sets how far apart a cruise's rows are in the time series
    /// — 300 m at 108 km/h — and how many steps are left (VT612, Ulm–Oberstdorf, 60 s take
    /// 4.6 % fewer instructions than 10 s); with a storage, minimum-time fuel on 11 lines moves
    /// by at most 1.2·10⁻⁴ of itself (2.2·10⁻⁴ with 5 s: at that level it is not the step's
    /// length that sets it)].
    pub cruise_dt_s: f64,
    /// Grid of the speed envelope, m.
    pub grid_m: f64,
    /// Keep the time series.
    pub record: bool,
    /// Timed strategies stop searching when the running time is this close to the track time.
    pub time_tolerance_s: f64,
    /// Strategy 3 accelerates up to (1 + coast_band)·v_cruise before coasting down to v_cruise;
    /// `INFINITY` accelerates to the envelope's v_max first, as the paper defines strategy 3.
    pub coast_band: f64,
    /// How the driver brakes (the envelope's braking curves): torpa's service deceleration, or
    /// the paper's rules (maximum braking force limited by P_max; a given deceleration).
    pub brake: BrakeRule,
    /// The share of the largest tractive force the driver uses (1: max effort).
    pub traction_share: f64,
}

impl SimOptions {
    /// The options a run under `strategy` drives with: a timed strategy's step is
    /// `timed_dt_s`.
    pub fn for_strategy(&self, strategy: Strategy) -> SimOptions {
        if strategy.is_timed() { SimOptions { dt_s: self.timed_dt_s, ..*self } } else { *self }
    }
}

impl Default for SimOptions {
    fn default() -> SimOptions {
        SimOptions {
            dt_s: 2.0,
            timed_dt_s: 1.0,
            dwell_dt_s: 5.0,
            cruise_dt_s: 10.0,
            grid_m: 2.0,
            record: true,
            time_tolerance_s: 0.1,
            coast_band: 0.25,
            brake: BrakeRule::Service,
            traction_share: 1.0,
        }
    }
}

/// Why a run is impossible: where (section, offset) and why (gradient, forces, energy).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    #[error(
        "section {section} ({label}) at offset {offset_m:.0} m: the brakes cannot hold the train on {gradient_permille:.1} ‰ \
         (brake force {:.0} kN against gradient force {:.0} kN)",
        brake_force_n / 1e3, gradient_force_n / 1e3
    )]
    CannotBrake {
        section: usize,
        label: String,
        offset_m: f64,
        gradient_permille: f64,
        brake_force_n: f64,
        gradient_force_n: f64,
    },
    #[error(
        "section {section} ({label}) at offset {offset_m:.0} m: the train stalls on {gradient_permille:.1} ‰ \
         (tractive force {:.1} kN, resistance {:.1} kN)",
        tractive_force_n / 1e3, resistance_n / 1e3
    )]
    Stalled {
        section: usize,
        label: String,
        offset_m: f64,
        gradient_permille: f64,
        tractive_force_n: f64,
        resistance_n: f64,
    },
    #[error(
        "section {section} ({label}) at offset {offset_m:.0} m: the power system cannot supply {shortfall_kw:.1} kW \
         (storage SOC {soc}); the architecture runs out of energy"
    )]
    EnergyExhausted { section: usize, label: String, offset_m: f64, shortfall_kw: f64, soc: String },
    #[error(
        "section {section} ({label}) at offset {offset_m:.0} m: the train stands with force to spare, but the speed \
         envelope leaves it {envelope_kmh:.3} km/h to move at: a speed limit or braking curve too low to drive"
    )]
    NoMotion { section: usize, label: String, offset_m: f64, envelope_kmh: f64 },
    #[error(
        "section {section} ({label}): no arrival after {steps} steps (at offset {offset_m:.0} m of {length_m:.0} m)"
    )]
    NoArrival { section: usize, label: String, steps: usize, offset_m: f64, length_m: f64 },
    #[error("time step {key} = {value_s}: expected {expected}")]
    BadStep { key: &'static str, value_s: f64, expected: &'static str },
    #[error(
        "driving rules: traction share {traction_share}, coast band {coast_band}, brake {brake}: expected a \
         traction share of 0.05 … 1, a coast band ≥ 0, a braking deceleration of 0.05 … 3 m/s²"
    )]
    BadRules { traction_share: f64, coast_band: f64, brake: String },
    #[error(
        "the time series of this run would take about {:.1} GB ({rows} rows): more than the {:.1} GB a run may record; \
         drive with a longer time step, or without the time series",
        bytes / 1e9, budget / 1e9
    )]
    TooLarge { rows: usize, bytes: f64, budget: f64 },
}

/// How a section's timing came out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// Strategy 1, or a timed strategy on a section without track time.
    MinimumTime,
    /// A timed strategy met the track time with this speed parameter (v_target or v_cruise).
    Met { parameter_mps: f64 },
    /// Even at minimum time the track time cannot be met; driven at minimum time.
    Infeasible { shortfall_s: f64 },
    /// Even the slowest parameter tried arrives early.
    Early { margin_s: f64 },
    /// No parameter meets the track time within [`MET_WITHIN_S`]: the running time jumps
    /// across it (as the cruise speed crosses a limit, or where the step count changes).
    /// Driven with the closest parameter; `deviation_s` = running time − track time
    /// (> 0 late, < 0 early).
    Missed { parameter_mps: f64, deviation_s: f64 },
}

/// A timed section is met when its running time lies this close to its track time, s (the
/// README's promise; one time step where the step is longer).
pub const MET_WITHIN_S: f64 = 1.0;

#[derive(Debug, Clone, PartialEq)]
pub struct SectionResult {
    pub index: usize,
    pub from: String,
    pub to: String,
    pub length_m: f64,
    pub dwell_time_s: f64,
    pub running_time_s: f64,
    pub track_time_s: Option<f64>,
    pub timing: Timing,
    pub max_speed_mps: f64,
    pub books: Books,
    pub modules: Vec<(ModuleKind, ModuleTotals)>,
}

/// The recorded time series, one row per step (and one at the start).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timeseries {
    pub t_s: Vec<f64>,
    pub s_m: Vec<f64>,
    pub v_mps: Vec<f64>,
    pub a_mps2: Vec<f64>,
    pub v_limit_mps: Vec<f64>,
    pub f_traction_n: Vec<f64>,
    pub f_brake_n: Vec<f64>,
    pub f_gradient_n: Vec<f64>,
    pub f_rolling_n: Vec<f64>,
    pub f_bearing_n: Vec<f64>,
    pub f_drag_n: Vec<f64>,
    pub f_curve_n: Vec<f64>,
    pub p_wheel_w: Vec<f64>,
    pub state: Vec<DrivingState>,
    pub section: Vec<u32>,
    /// Module columns, filled at the end of the run.
    pub modules: Vec<crate::power::Column>,
}

/// What one recorded row takes: 13 numbers, a state and a section index, and about ten
/// module columns (an estimate of their number). Bytes.
const ROW_BYTES: f64 = (13.0 + 10.0) * 8.0 + 8.0;

/// The most a run's time series may take (its rows are allocated up front), bytes [E: a
/// quarter of a 16 GB machine; the 129.7 km validation run takes ≈ 1.7 MB].
pub const RECORD_BUDGET_BYTES: f64 = 4.0e9;

/// Where the running time's slope is not known (the slow end of the bracket failed), the timed
/// strategies' search ends when its bracket on the speed parameter is this narrow, relative to
/// the parameter [E: 0.01 %, below any speed a driver or a time table can tell].
const P_RESOLUTION: f64 = 1e-4;

/// A generous guess of the number of rows a run records, to allocate once.
fn expected_rows(track: &Track, opts: &SimOptions) -> usize {
    let running: f64 = track.sections.iter().map(|s| s.track_time_s.unwrap_or(s.length_m() / 12.0) * 1.2 + 60.0).sum();
    let dwell: f64 = track.sections.iter().map(|s| s.stationary_time_s / opts.dwell_dt_s + 1.0).sum();
    (running / opts.dt_s + dwell) as usize + 16
}

impl Timeseries {
    /// Room for `n` rows (the columns are taken from the thread's spare buffers, `spare`).
    pub fn with_capacity(n: usize) -> Timeseries {
        let v = || crate::spare::take(n);
        Timeseries {
            t_s: v(),
            s_m: v(),
            v_mps: v(),
            a_mps2: v(),
            v_limit_mps: v(),
            f_traction_n: v(),
            f_brake_n: v(),
            f_gradient_n: v(),
            f_rolling_n: v(),
            f_bearing_n: v(),
            f_drag_n: v(),
            f_curve_n: v(),
            p_wheel_w: v(),
            state: Vec::with_capacity(n),
            section: Vec::with_capacity(n),
            modules: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// A dropped time series gives its number columns to the thread's spare buffers, for the next
/// recorded run (`spare`: their pages are not faulted in again).
impl Drop for Timeseries {
    fn drop(&mut self) {
        let numbers = [
            &mut self.t_s,
            &mut self.s_m,
            &mut self.v_mps,
            &mut self.a_mps2,
            &mut self.v_limit_mps,
            &mut self.f_traction_n,
            &mut self.f_brake_n,
            &mut self.f_gradient_n,
            &mut self.f_rolling_n,
            &mut self.f_bearing_n,
            &mut self.f_drag_n,
            &mut self.f_curve_n,
            &mut self.p_wheel_w,
        ];
        for column in numbers.into_iter().chain(self.modules.iter_mut().map(|c| &mut c.values)) {
            crate::spare::give(std::mem::take(column));
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub track_id: String,
    pub vehicle_id: String,
    pub strategy: Strategy,
    pub sections: Vec<SectionResult>,
    pub books: Books,
    pub modules: Vec<(ModuleKind, ModuleTotals)>,
    pub series: Option<Timeseries>,
    /// Fuel energy per litre of the diesel (for litres), J/l; hydrogen J/kg.
    pub fuel_j_per_l: Option<f64>,
    pub hydrogen_j_per_kg: Option<f64>,
    pub diesel_fuel_l: f64,
    pub hydrogen_kg: f64,
}

impl RunResult {
    pub fn distance_m(&self) -> f64 {
        self.sections.iter().map(|s| s.length_m).sum()
    }
    pub fn running_time_s(&self) -> f64 {
        self.sections.iter().map(|s| s.running_time_s).sum()
    }
    pub fn dwell_time_s(&self) -> f64 {
        self.sections.iter().map(|s| s.dwell_time_s).sum()
    }
}

struct Run<'a> {
    track: &'a Track,
    vehicle: &'a Vehicle,
    opts: SimOptions,
    series: Option<Timeseries>,
    t: f64,
    s_offset: f64,
    /// Each step's duration, distance and resistance (N), while a timed search's
    /// minimum-time trial drives.
    trace: Vec<[f64; 3]>,
}

/// Drive `track` with `vehicle` under `strategy`.
pub fn simulate(
    track: &Track,
    vehicle: &Vehicle,
    strategy: Strategy,
    opts: &SimOptions,
) -> Result<RunResult, RunError> {
    simulate_shared(track, vehicle, strategy, opts, &SharedEnvelopes::default())
}

/// [`simulate`], taking the sections' envelopes from `shared` where another run of the same
/// track built them (see [`SharedEnvelopes`]): the results are bit for bit `simulate`'s.
pub fn simulate_shared(
    track: &Track,
    vehicle: &Vehicle,
    strategy: Strategy,
    opts: &SimOptions,
    shared: &SharedEnvelopes,
) -> Result<RunResult, RunError> {
    let steps = [
        ("dt_s", opts.dt_s, 0.01..=10.0, "0.01 s ≤ dt_s ≤ 10 s"),
        ("timed_dt_s", opts.timed_dt_s, 0.01..=10.0, "0.01 s ≤ timed_dt_s ≤ 10 s"),
        ("dwell_dt_s", opts.dwell_dt_s, 0.01..=60.0, "0.01 s ≤ dwell_dt_s ≤ 60 s"),
        (
            "cruise_dt_s",
            opts.cruise_dt_s,
            0.0..=60.0,
            "0 s ≤ cruise_dt_s ≤ 60 s (at or below dt_s, a cruise steps by dt_s)",
        ),
    ];
    for (key, value_s, range, expected) in steps {
        if !range.contains(&value_s) {
            return Err(RunError::BadStep { key, value_s, expected });
        }
    }
    let opts = &opts.for_strategy(strategy);
    if !((0.05..=1.0).contains(&opts.traction_share)
        && opts.coast_band >= 0.0
        && match opts.brake {
            BrakeRule::Deceleration(a) => (0.05..=3.0).contains(&a),
            _ => true,
        })
    {
        return Err(RunError::BadRules {
            traction_share: opts.traction_share,
            coast_band: opts.coast_band,
            brake: format!("{:?}", opts.brake),
        });
    }
    // Refused up front, with the figure, rather than aborting on an allocation.
    let rows = if opts.record { expected_rows(track, opts) } else { 0 };
    if opts.record {
        let bytes = rows as f64 * ROW_BYTES;
        if bytes > RECORD_BUDGET_BYTES {
            return Err(RunError::TooLarge { rows, bytes, budget: RECORD_BUDGET_BYTES });
        }
    }
    let mut em = vehicle.architecture.build().expect("architecture validated when the vehicle was loaded");
    let mut run = Run {
        track,
        vehicle,
        opts: *opts,
        series: opts.record.then(|| Timeseries::with_capacity(rows)),
        t: 0.0,
        s_offset: 0.0,
        trace: Vec::new(),
    };
    em.start_totals();
    if opts.record {
        em.reserve_history(rows);
        run.record_start(&mut em);
    }
    let mut sections = Vec::with_capacity(track.sections.len());
    let mut books = Books::default();
    let mut modules: Vec<(ModuleKind, ModuleTotals)> = Vec::new();
    for (i, section) in track.sections.iter().enumerate() {
        let profile = SectionProfile::with_lead_in(&track.sections[..i], section, vehicle.length_m);

        // Dwell in the start station.
        run.dwell(
            i,
            section.stationary_time_s,
            section.stationary_power_supply_kw.map(|k| k * 1e3),
            &profile,
            &mut em,
        )?;

        // Drive, solving the timed strategies' parameter if needed.
        let full = shared.full(i, &profile, vehicle, opts.grid_m, opts.brake).map_err(|b| run.cannot_brake(i, b))?;
        let (timing, envelope, params) = match (strategy, section.track_time_s) {
            (Strategy::MinimumTime, _) | (_, None) => (
                Timing::MinimumTime,
                full,
                DriveParams { cruise_mps: f64::INFINITY, traction_share: opts.traction_share },
            ),
            (_, Some(target)) => run.solve_timed(i, strategy, target, &profile, full, &em)?,
        };
        let (running, vmax) = run.drive::<false>(i, &profile, &envelope, params, &mut em, run.series.is_some())?;
        let (mods, sec_books) = em.take_totals();
        if modules.is_empty() {
            modules.clone_from(&mods);
        } else {
            for ((_, a), (_, b)) in modules.iter_mut().zip(&mods) {
                a.merge(b);
            }
        }
        books.merge(&sec_books);
        sections.push(SectionResult {
            index: i,
            from: section.from.clone(),
            to: section.to.clone(),
            length_m: profile.length_m,
            dwell_time_s: section.stationary_time_s,
            running_time_s: running,
            track_time_s: section.track_time_s,
            timing,
            max_speed_mps: vmax,
            books: sec_books,
            modules: mods,
        });
        run.s_offset += profile.length_m;
    }
    if let Some(series) = run.series.as_mut() {
        series.modules = em.take_history();
    }
    let diesel = em.modules.iter().find(|m| m.kind() == ModuleKind::Diesel);
    let fuel_j_per_l =
        vehicle.architecture.file.diesel.as_ref().filter(|_| diesel.is_some()).map(|d| d.fuel_kwh_per_l * 3.6e6);
    let h2 = vehicle.architecture.file.fuel_cell.as_ref().filter(|c| c.enabled).map(|c| c.hydrogen_kwh_per_kg * 3.6e6);
    let fuel_of = |kind: ModuleKind| modules.iter().filter(|(k, _)| *k == kind).map(|(_, t)| t.fuel_j).sum::<f64>();
    Ok(RunResult {
        track_id: track.id.clone(),
        vehicle_id: vehicle.id.clone(),
        strategy,
        diesel_fuel_l: fuel_j_per_l.map_or(0.0, |j| fuel_of(ModuleKind::Diesel) / j),
        hydrogen_kg: h2.map_or(0.0, |j| fuel_of(ModuleKind::FuelCell) / j),
        fuel_j_per_l,
        hydrogen_j_per_kg: h2,
        sections,
        books,
        modules,
        series: run.series,
    })
}

impl Run<'_> {
    fn label(&self, i: usize) -> String {
        self.track.section_label(i)
    }

    /// The speed envelope of section `i`, capped at `cap_mps`, or where braking is impossible.
    fn envelope(&self, i: usize, profile: &SectionProfile, cap_mps: f64) -> Result<Envelope, RunError> {
        Envelope::build(profile, self.vehicle, cap_mps, self.opts.grid_m, self.opts.brake)
            .map_err(|b| self.cannot_brake(i, b))
    }

    fn cannot_brake(&self, i: usize, b: crate::envelope::BrakingImpossible) -> RunError {
        RunError::CannotBrake {
            section: i,
            label: self.label(i),
            offset_m: b.offset_m,
            gradient_permille: b.gradient_permille,
            brake_force_n: b.brake_force_n,
            gradient_force_n: b.gradient_force_n,
        }
    }

    fn record_start(&mut self, em: &mut EnergyManager) {
        let s = self.series.as_mut().expect("recording");
        push_row(s, 0.0, 0.0, 0.0, 0.0, 0.0, &Default::default(), 0.0, DrivingState::Standstill, 0);
        em.record_all();
    }

    fn context(profile: &SectionProfile, s: f64, v: f64, dt: f64) -> StepContext {
        let (supply_type, supply_power_w) = profile.supply[profile.index_at(s)];
        StepContext { dt_s: dt, v_mps: v, standstill: false, supply_type, supply_power_w, stationary_power_w: None }
    }

    fn dwell(
        &mut self,
        i: usize,
        time_s: f64,
        station_power_w: Option<f64>,
        profile: &SectionProfile,
        em: &mut EnergyManager,
    ) -> Result<(), RunError> {
        let mut left = time_s;
        while left > 1e-9 {
            let dt = left.min(self.opts.dwell_dt_s);
            let mut ctx = Self::context(profile, 0.0, 0.0, dt);
            ctx.standstill = true;
            ctx.stationary_power_w = station_power_w;
            em.traction_limit_w(&ctx);
            let record = self.series.is_some();
            let books = em.step(0.0, 0.0, 0.0, &ctx, record);
            if books.shortfall_w > 1.0 {
                return Err(self.exhausted(i, 0.0, books.shortfall_w, em));
            }
            self.t += dt;
            left -= dt;
            if let Some(s) = self.series.as_mut() {
                let lim = profile.limit_at(0.0);
                push_row(
                    s,
                    self.t,
                    self.s_offset,
                    0.0,
                    0.0,
                    lim,
                    &Default::default(),
                    0.0,
                    DrivingState::Standstill,
                    i as u32,
                );
            }
        }
        Ok(())
    }

    fn exhausted(&self, i: usize, offset_m: f64, shortfall_w: f64, em: &EnergyManager) -> RunError {
        RunError::EnergyExhausted {
            section: i,
            label: self.label(i),
            offset_m,
            shortfall_kw: shortfall_w / 1e3,
            soc: em.buffer_soc().map_or("none".into(), |s| format!("{s:.3}")),
        }
    }

    /// Drive one section from standstill to standstill. Returns running time and top speed.
    /// `TRACE`: keep each step's duration, distance and resistance in `trace` (a separate
    /// instance, so that every other drive carries no trace code).
    fn drive<const TRACE: bool>(
        &mut self,
        i: usize,
        profile: &SectionProfile,
        envelope: &Envelope,
        params: DriveParams,
        em: &mut EnergyManager,
        record: bool,
    ) -> Result<(f64, f64), RunError> {
        let vehicle = self.vehicle;
        let adc = Adc { vehicle, profile, envelope, params };
        let dt = self.opts.dt_s;
        let mut phase = DriverPhase::default();
        let mut steady = Steady::default();
        let (mut s, mut v, mut t, mut vmax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        // A generous cap: ten times the time at 1 m/s would take.
        let max_steps = (10.0 * profile.length_m / dt).max(10_000.0) as usize;
        // A steady cruise is driven in steps of up to `cruise_dt_s` (so many kept steps merged),
        // as far as the energy manager's decisions stay as they are.
        let merge = (self.opts.cruise_dt_s / dt + 1e-9).floor() as usize;
        for _ in 0..max_steps {
            let ctx = Self::context(profile, s, v, dt);
            let merged = if merge > 1 { merged_cruise(&adc, em, &steady, &ctx, (s, v), &phase, merge) } else { None };
            // The driver's step written straight into `step` where none merged: moved through
            // a tuple, it cost the runs of trains with a storage 5 % of their time (its fields,
            // just stored one by one, read back wide).
            let mut power = match merged {
                Some((_, power)) => power,
                None => em.traction_limit_w(&ctx),
            };
            let step = match merged {
                Some((step, _)) => step,
                None => {
                    let before = phase;
                    let first = adc.step_steady(s, v, dt, power, &mut phase, &mut steady, true);
                    if first.dt_s == dt || first.dt_s <= 0.0 {
                        first
                    } else {
                        // An event or the station point set another length: the power systems'
                        // limits are those of that time (a fuel cell ramps less in a shorter
                        // one, a battery's room fills sooner in a longer one). Where they feed
                        // less traction than the step was driven with, an event's step is taken
                        // again at it, all of that time (the stop's length is the distance's).
                        let fed = em.traction_limit_w(&StepContext { dt_s: first.dt_s, ..ctx });
                        if fed < power && !first.arrived {
                            (power, phase) = (fed, before);
                            adc.step_steady(s, v, first.dt_s, power, &mut phase, &mut steady, false)
                        } else {
                            first
                        }
                    }
                }
            };
            if step.v1 <= 0.0 && !step.arrived && v <= 0.0 {
                // Nothing to drive with is not a stall: the power system feeds nothing here.
                if power <= 0.0 {
                    return Err(self.exhausted(i, s, em.aux.demand_w(&ctx).max(1.0), em));
                }
                let r = adc.resistances(0.0, s);
                let tractive_force_n = adc.max_traction_n(0.0, power);
                // Force to spare, yet no motion: the envelope leaves no speed here.
                if tractive_force_n > r.resistance_n() {
                    return Err(RunError::NoMotion {
                        section: i,
                        label: self.label(i),
                        offset_m: s,
                        envelope_kmh: envelope.speed_at(s) / KMH,
                    });
                }
                return Err(RunError::Stalled {
                    section: i,
                    label: self.label(i),
                    offset_m: s,
                    gradient_permille: -r.gradient_n / (vehicle.mass_kg * G) * 1e3,
                    tractive_force_n,
                    resistance_n: r.resistance_n(),
                });
            }
            let ds = step.s1 - s;
            let mean_v = if step.dt_s > 0.0 { per_step(ds, step.dt_s) } else { 0.0 };
            let traction_w = step.forces.traction_n * mean_v;
            let brake_w = step.forces.brake_n * mean_v;
            let dyn_limit = (vehicle.dynamic_brake_force_n * mean_v).min(vehicle.dynamic_brake_power_w);
            let ctx = StepContext { dt_s: step.dt_s, ..ctx };
            if step.dt_s > 0.0 {
                let books = em.step(traction_w, brake_w, dyn_limit, &ctx, record);
                if books.shortfall_w > 1.0 {
                    return Err(self.exhausted(i, s, books.shortfall_w, em));
                }
            }
            if let Some(series) = self.series.as_mut().filter(|_| record && step.dt_s > 0.0) {
                let a = (step.v1 - v) / step.dt_s;
                push_row(
                    series,
                    self.t + t + step.dt_s,
                    self.s_offset + step.s1,
                    step.v1,
                    a,
                    envelope.limit_at(step.s1.min(profile.length_m)),
                    &step.forces,
                    traction_w - brake_w,
                    step.state,
                    i as u32,
                );
            }
            if TRACE {
                self.trace.push([step.dt_s, step.s1 - s, step.forces.resistance_n()]);
            }
            t += step.dt_s;
            s = step.s1;
            v = step.v1;
            vmax = vmax.max(v);
            if step.arrived {
                if record {
                    self.t += t;
                }
                return Ok((t, vmax));
            }
        }
        Err(RunError::NoArrival {
            section: i,
            label: self.label(i),
            steps: max_steps,
            offset_m: s,
            length_m: profile.length_m,
        })
    }

    /// Strategies 2 and 3: find the speed parameter that meets the track time.
    fn solve_timed(
        &mut self,
        i: usize,
        strategy: Strategy,
        target_s: f64,
        profile: &SectionProfile,
        full: Arc<Envelope>,
        em: &EnergyManager,
    ) -> Result<(Timing, Arc<Envelope>, DriveParams), RunError> {
        let share = self.opts.traction_share;
        let no_coast = DriveParams { cruise_mps: f64::INFINITY, traction_share: share };
        let top = full.top_speed();
        let tolerance = self.opts.time_tolerance_s;
        let band = self.opts.coast_band;
        let mr = self.vehicle.inertial_mass_kg();
        // Strategy 2: the envelope capped at v_target = p. Strategy 3: accelerate up to
        // p·(1 + band) (the envelope's v_max when that is higher), coast down to v_cruise = p.
        let setup = |p: f64| match strategy {
            Strategy::ConstantSpeed => (p, no_coast),
            // The paper's strategy 3 (an infinite band): the envelope's v_max, then coasting.
            _ if band.is_infinite() => (f64::INFINITY, DriveParams { cruise_mps: p, traction_share: share }),
            _ => (p * (1.0 + band), DriveParams { cruise_mps: p, traction_share: share }),
        };
        // One trial drive with parameter p on a what-if copy of the energy system: the running
        // time, and the capped envelope it drove (None: the full one). The first trial (minimum
        // time) keeps its steps, for `CappedTime`.
        let (first, steps) = (std::cell::Cell::new(true), std::cell::RefCell::new(Vec::new()));
        let mut trial = |p: f64| -> Result<(f64, Option<Envelope>), RunError> {
            let mut scratch = em.what_if();
            let (cap, params) = setup(p);
            let env = if cap >= top {
                None
            } else {
                match full.capped(cap) {
                    Some(capped) => Some(capped),
                    None => Some(self.envelope(i, profile, cap)?),
                }
            };
            let env_used = env.as_ref().unwrap_or(&full);
            let driven = if first.replace(false) {
                let driven = self.drive::<true>(i, profile, env_used, params, &mut scratch, false);
                *steps.borrow_mut() = std::mem::take(&mut self.trace);
                driven
            } else {
                self.drive::<false>(i, profile, env_used, params, &mut scratch, false)
            };
            Ok((driven?.0, env))
        };
        let (t_min, _) = trial(top)?;
        let capped_time = CappedTime::new(steps.take());
        if t_min > target_s + tolerance {
            return Ok((Timing::Infeasible { shortfall_s: t_min - target_s }, full, no_coast));
        }
        // The slow end of the bracket: a speed no faster than the section's mean speed over the
        // track time, so that its trial is certainly late and costs no more steps than the
        // answer's — capped at p (strategy 2) or at (1 + band)·p (strategy 3), the train
        // cannot average more. (A trial at 1 m/s cost twenty ordinary drives.) The paper's
        // strategy 3 coasts from v_max at any p: there 1 m/s, to find out whether even the
        // slowest cruise arrives early.
        let mean_speed = profile.length_m / target_s;
        let lo_speed = match strategy {
            Strategy::ConstantSpeed => 0.95 * mean_speed,
            _ if band.is_finite() => 0.95 * mean_speed / (1.0 + band),
            _ => 1.0,
        }
        .clamp(0.1, top);
        let finish =
            |p: f64, env: Option<Envelope>, full: Arc<Envelope>| (env.map(Arc::new).unwrap_or(full), setup(p).1);
        // The closest trial: its parameter, signed deviation and envelope.
        let mut best: (f64, f64, Option<Envelope>) = (top, t_min - target_s, None);
        // Up to three guesses first: the speed at which the minimum-time drive, capped (or for
        // strategy 3 capped and coasting), would take the track time (`CappedTime`), then the
        // same aimed off by the guesses' errors (the models leave out that a capped train
        // accelerates and brakes less), until a late and an early guess bracket the track
        // time. Every trial's (1/p, T − target); the late one closest to the track time and
        // the early one closest.
        let mut known = vec![(1.0 / top, t_min - target_s)];
        let (mut late, mut early): (Option<(f64, f64)>, (f64, f64)) = (None, known[0]);
        let mut goal = target_s;
        let mut previous: Option<(f64, f64)> = None;
        // Strategy 3 coasts down from (1 + band)·v_cruise: its guesses model that coasting on
        // the same steps (the paper's, coasting from v_max, takes the capped time).
        let coasting = strategy == Strategy::CoastCruise && band.is_finite();
        for _ in 0..3 {
            let guess = if coasting {
                capped_time.coast_speed_for(goal, band, mr, lo_speed, top)
            } else {
                capped_time.speed_for(goal)
            };
            let Some(p) = guess.filter(|p| *p > lo_speed && *p < top) else {
                break;
            };
            let Ok((t, env)) = trial(p) else { break };
            let f = t - target_s;
            known.push((1.0 / p, f));
            if f > 0.0 && late.is_none_or(|(_, fl)| f < fl) {
                late = Some((1.0 / p, f));
            } else if f <= 0.0 && f > early.1 {
                early = (1.0 / p, f);
            }
            if f.abs() < best.1.abs() {
                best = (p, f, env);
            }
            if f.abs() <= tolerance || late.is_some() && early.0 != known[0].0 {
                break;
            }
            // Aimed off by the error, then by the secant through the last two guesses on the
            // capped time's scale, on which the running time is nearly linear.
            let step = match previous {
                Some((u, fu)) if f > fu && (goal - u).abs() > 0.0 => -f * (goal - u) / (f - fu),
                _ => -f,
            };
            previous = Some((goal, f));
            goal += step;
        }
        let searching = best.1.abs() > tolerance;
        // A trial that fails (a slow one can drain a storage with the auxiliaries before it
        // arrives) only bounds the search from below: its parameter is too slow to use. The
        // slow end is driven only where no guess was late.
        let lo = if searching && late.is_none() { Some(trial(lo_speed).ok()) } else { None };
        if let Some(Some((t_lo, env))) = lo.as_ref().filter(|lo| lo.as_ref().is_some_and(|(t, _)| *t < target_s)) {
            let (env, params) = finish(lo_speed, env.clone(), full);
            return Ok((Timing::Early { margin_s: target_s - t_lo }, env, params));
        }
        // Illinois false position on T − target as a function of q = 1/p, bracketed by the
        // closest late and early trials (at worst [1/top, 1/lo_speed]): the running time is
        // nearly linear in 1/p (length over speed, plus the time to accelerate and brake), so
        // the secant is close from the first step; once three trials are known, inverse
        // quadratic interpolation (as Brent's method), unless one end has stayed put twice.
        // Bisection while the slow end is a failed trial (no value to interpolate with).
        // The running time is not continuous in p (with 1 s steps it jumps by up to a step
        // where the step count changes, and where a coasting phase starts before or after a
        // restriction): where a jump straddles the track time, no p meets it. The search then
        // ends once the bracket is so narrow that the running time's slope from minimum time
        // to the slow end would change it by less than the tolerance — what is left is the
        // jump — or, without that slope, narrower than `P_RESOLUTION` of p; with the closest
        // trial.
        let (mut a, mut fa) = match (late, lo) {
            (Some((q, f)), _) => (q, Some(f)),
            (None, lo) => (1.0 / lo_speed, lo.flatten().map(|(t, _)| t - target_s)),
        };
        let (mut b, mut fb) = early;
        let slope = fa.map(|fa| (fa - known[0].1) / (a - known[0].0)).filter(|k| k.is_finite() && *k > 0.0);
        let narrow = |a: f64, b: f64| match slope {
            Some(k) => (a - b).abs() * k <= tolerance,
            None => (a - b).abs() <= P_RESOLUTION * a.min(b),
        };
        let mut side = 0i8;
        // The bracket's trials as driven (Illinois halves `fa`, `fb`), and a third trial (the
        // one the bracket last let go): inverse quadratic interpolation through the three
        // follows the running time's curvature, which the secant only approaches from one side.
        let (mut ta, mut tb) = (fa, fb);
        let mut dropped =
            known.iter().copied().filter(|(q, _)| *q != a && *q != b).min_by(|x, y| x.1.abs().total_cmp(&y.1.abs()));
        for _ in 0..if searching { 60 } else { 0 } {
            let inside = |c: f64| c.is_finite() && c > a.min(b) && c < a.max(b);
            let iqi = match (ta, dropped) {
                (Some(ta), Some((d, td))) if side != 2 && side != -2 => {
                    let (ab, ad, bd) = (ta - tb, ta - td, tb - td);
                    let c = a * tb * td / (ab * ad) - b * ta * td / (ab * bd) + d * ta * tb / (ad * bd);
                    (ab.abs() > 1e-12 && ad.abs() > 1e-12 && bd.abs() > 1e-12 && inside(c)).then_some(c)
                }
                _ => None,
            };
            let c = iqi.unwrap_or_else(|| match fa {
                Some(fa) if (fa - fb).abs() > 1e-12 => b - fb * (b - a) / (fb - fa),
                _ => 0.5 * (a + b),
            });
            let c = if inside(c) { c } else { 0.5 * (a + b) };
            let narrow = narrow(a, b);
            let Ok((tc, env)) = trial(1.0 / c) else {
                a = c;
                fa = None;
                ta = None;
                dropped = None;
                side = 0;
                if narrow {
                    break;
                }
                continue;
            };
            let fc = tc - target_s;
            let done = fc.abs() <= tolerance || narrow;
            if fc.abs() < best.1.abs() {
                best = (1.0 / c, fc, env);
            }
            if done {
                break;
            }
            // `side`: which end moved last (1 the fast, −1 the slow), ±2 when it moved twice
            // in a row: then the Illinois secant, not the interpolation, takes the next step.
            if (fc > 0.0) == (fb > 0.0) {
                dropped = Some((b, tb));
                b = c;
                fb = fc;
                tb = fc;
                if side >= 1 {
                    fa = fa.map(|f| f * 0.5);
                }
                side = if side >= 1 { 2 } else { 1 };
            } else {
                dropped = ta.map(|t| (a, t));
                a = c;
                fa = Some(fc);
                ta = Some(fc);
                if side <= -1 {
                    fb *= 0.5;
                }
                side = if side <= -1 { -2 } else { -1 };
            }
        }
        let (p, deviation_s, env) = best;
        let (env, params) = finish(p, env, full);
        let timing = if deviation_s.abs() <= MET_WITHIN_S.max(self.opts.dt_s) {
            Timing::Met { parameter_mps: p }
        } else {
            Timing::Missed { parameter_mps: p, deviation_s }
        };
        Ok((timing, env, params))
    }
}

/// The running time of a section's minimum-time drive were it capped at a speed `c`: each
/// step at its mean speed v̄, or at `c` where it was faster, T(c) = Σ ds / min(v̄, c); and
/// strategy 3's, that drive capped at (1 + band)·p, coasting down to p against each step's
/// resistance and cruising at p. Both leave out that a capped train accelerates and brakes
/// less: guesses for the timed search to start from, never a result.
struct CappedTime {
    /// The steps that moved, by mean speed: (v̄, dt, ds).
    steps: Vec<(f64, f64, f64)>,
    /// The drive in order, in stretches of at least `STRETCH_M`: (v̄, ds, mean resistance N).
    stretches: Vec<(f64, f64, f64)>,
}

/// Strategy 3's model walks the drive in stretches of at least this, m [E: walking every step
/// cost as much as the trial it saved; over the sample tracks 100 m needs 4.2 trials a
/// section (every step 4.1, 200 m 4.4, 400 m 5.1)].
const STRETCH_M: f64 = 100.0;

impl CappedTime {
    /// From each step's duration, distance and resistance.
    fn new(trace: Vec<[f64; 3]>) -> CappedTime {
        let moved: Vec<[f64; 3]> = trace.into_iter().filter(|[dt, ds, _]| *dt > 0.0 && *ds > 0.0).collect();
        let mut steps: Vec<(f64, f64, f64)> = moved.iter().map(|&[dt, ds, _]| (ds / dt, dt, ds)).collect();
        let mut stretches: Vec<(f64, f64, f64)> = Vec::new();
        let (mut t, mut d, mut w) = (0.0, 0.0, 0.0);
        for [dt, ds, r] in moved {
            (t, d, w) = (t + dt, d + ds, w + r * ds);
            if d >= STRETCH_M {
                stretches.push((d / t, d, w / d));
                (t, d, w) = (0.0, 0.0, 0.0);
            }
        }
        if d > 0.0 {
            stretches.push((d / t, d, w / d));
        }
        steps.sort_by(|x, y| x.0.total_cmp(&y.0));
        CappedTime { steps, stretches }
    }

    /// Strategy 3's running time at cruise speed `p`, modelled on the minimum-time drive: up
    /// to (1 + band)·p along it, coasting down to p against each stretch's resistance, then
    /// p; never faster than the minimum-time drive.
    fn coast_time(&self, p: f64, band: f64, mr: f64) -> f64 {
        let c = p * (1.0 + band);
        // Phase 0 accelerates (the minimum-time drive up to c), 1 coasts at u, 2 cruises at p.
        let (mut t, mut phase, mut u) = (0.0, 0u8, 0.0f64);
        for &(v, ds, r) in &self.stretches {
            let speed = match phase {
                0 => {
                    if v >= c {
                        phase = 1;
                        u = c;
                    }
                    v.min(c)
                }
                1 => {
                    u = (u - r / mr * ds / u.max(0.1)).min(c);
                    if u <= p {
                        phase = 2;
                        u = p;
                    }
                    v.min(u)
                }
                _ => v.min(p),
            };
            t += ds / speed.max(0.01);
        }
        t
    }

    /// The cruise speed in (lo, hi) at which `coast_time` is `t_s`: Illinois false position
    /// on 1/p (the modelled time is nearly linear in it), to 0.01 s of modelled time.
    fn coast_speed_for(&self, t_s: f64, band: f64, mr: f64, lo: f64, hi: f64) -> Option<f64> {
        let f = |q: f64| self.coast_time(1.0 / q, band, mr) - t_s;
        let (mut a, mut fa) = (1.0 / lo, f(1.0 / lo));
        let (mut b, mut fb) = (1.0 / hi, f(1.0 / hi));
        if !(fa > 0.0 && fb < 0.0) {
            return None;
        }
        let mut side = 0i8;
        let mut c = b;
        for _ in 0..16 {
            c = b - fb * (b - a) / (fb - fa);
            let fc = f(c);
            if fc.abs() < 0.01 {
                break;
            }
            if fc < 0.0 {
                (b, fb) = (c, fc);
                if side == 1 {
                    fa *= 0.5;
                }
                side = 1;
            } else {
                (a, fa) = (c, fc);
                if side == -1 {
                    fb *= 0.5;
                }
                side = -1;
            }
        }
        Some(1.0 / c)
    }

    /// The cap at which the capped drive takes `t_s`; `None` where no cap does (`t_s` at or
    /// below the drive's own time, or no steps). Between two steps' mean speeds,
    /// T(c) = A + B/c: A the slower steps' time, B the faster ones' distance.
    fn speed_for(&self, t_s: f64) -> Option<f64> {
        let (mut slow_s, mut fast_m) = (0.0, self.steps.iter().map(|x| x.2).sum::<f64>());
        let mut below = 0.0;
        for &(v, dt, ds) in &self.steps {
            if t_s > slow_s && fast_m > 0.0 {
                let c = fast_m / (t_s - slow_s);
                if c >= below && c <= v {
                    return Some(c);
                }
            }
            slow_s += dt;
            fast_m -= ds;
            below = v;
        }
        None
    }
}

/// A steady cruise's kept steps from `(s, v)` merged into one of up to `merge` steps, as
/// many as the energy manager allows (`steady_steps`), where they still repeat at the bus's
/// power over the whole time (asked of `em` for it), with that power; `None` where fewer than
/// two merge. Kept out of the drive loop, whose other steps then run as they did without it.
#[inline(never)]
fn merged_cruise(
    adc: &Adc,
    em: &mut EnergyManager,
    steady: &Steady,
    ctx: &StepContext,
    (s, v): (f64, f64),
    phase: &DriverPhase,
    merge: usize,
) -> Option<(crate::driver::Step, f64)> {
    let dt = ctx.dt_s;
    let n = adc.steady_span(steady, s, v, dt, phase, merge)?;
    let n = em.steady_steps(ctx, n, steady.kept_wheel_w()?);
    if n < 2 {
        return None;
    }
    let power = em.traction_limit_w(&StepContext { dt_s: n as f64 * dt, ..*ctx });
    adc.merged_steady(steady, s, v, dt, power, phase, n).map(|step| (step, power))
}

#[allow(clippy::too_many_arguments)]
fn push_row(
    s: &mut Timeseries,
    t: f64,
    pos: f64,
    v: f64,
    a: f64,
    limit: f64,
    f: &crate::driver::Forces,
    p_wheel_w: f64,
    state: DrivingState,
    section: u32,
) {
    s.t_s.push(t);
    s.s_m.push(pos);
    s.v_mps.push(v);
    s.a_mps2.push(a);
    s.v_limit_mps.push(limit);
    s.f_traction_n.push(f.traction_n);
    s.f_brake_n.push(f.brake_n);
    s.f_gradient_n.push(f.gradient_n);
    s.f_rolling_n.push(f.rolling_n);
    s.f_bearing_n.push(f.bearing_n);
    s.f_drag_n.push(f.drag_n);
    s.f_curve_n.push(f.curve_n);
    s.p_wheel_w.push(p_wheel_w);
    s.state.push(state);
    s.section.push(section);
}
