//! The network's tables (`OUT/network/*.parquet`), one frame each, null where nothing was
//! computed: `designs`, `front`, `best`, `lines`, `chargers`, `islands`. What it is not: the
//! search (`master`) or the writing (staged by the command).

use polars::prelude::{Column, DataFrame};

use super::columns::{Candidate, Evaluated};
use super::lines::Line;
use super::master::{LineOption, Problem, Totals};
use crate::design::catalog::ArchitectureCatalog;
use crate::design::framework::SIZE_VARIABLES;
use crate::output::parquet::{enum_column, string_lists};

/// The fleets a network design can have.
pub const FLEETS: [&str; 2] = ["single", "per-line"];
/// How a design was reached: each line alone, or shared.
pub const STEPS: [&str; 2] = ["alone", "shared"];

/// One network design and its figures.
#[derive(Debug, Clone)]
pub struct NetworkDesign {
    pub id: u32,
    pub fleet: &'static str,
    /// The architecture every line runs, or `mixed`.
    pub fleet_architecture: String,
    /// The one vehicle of a single fleet.
    pub candidate: Option<usize>,
    pub step: &'static str,
    pub choice: Vec<usize>,
    pub totals: Totals,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn fleet_architectures(catalog: &ArchitectureCatalog) -> Vec<&str> {
    let mut v: Vec<&str> = catalog.architectures.iter().map(|a| a.id.as_str()).collect();
    v.push("mixed");
    v
}

/// The design a row belongs to, the first column of the per-design tables.
fn design_id<'a>(designs: impl Iterator<Item = &'a NetworkDesign>) -> Column {
    Column::new("design".into(), designs.map(|d| d.id).collect::<Vec<_>>())
}

/// The fleet's architecture (an architecture's id, or `mixed`) of each row's design.
fn fleet_architecture<'a>(designs: impl Iterator<Item = &'a NetworkDesign>, archs: &[&str]) -> anyhow::Result<Column> {
    enum_column("fleet_architecture", designs.map(|d| d.fleet_architecture.as_str()).collect(), archs)
}

/// `designs`, `front` and `best` share one layout.
pub fn designs_frame(
    designs: &[&NetworkDesign],
    candidates: &[Candidate],
    catalog: &ArchitectureCatalog,
) -> anyhow::Result<DataFrame> {
    let n = designs.len();
    let archs = fleet_architectures(catalog);
    let mut cols = vec![
        design_id(designs.iter().copied()),
        enum_column("fleet", designs.iter().map(|d| d.fleet).collect(), &FLEETS)?,
        fleet_architecture(designs.iter().copied(), &archs)?,
        enum_column("step", designs.iter().map(|d| d.step).collect(), &STEPS)?,
    ];
    for (k, name) in SIZE_VARIABLES.iter().enumerate() {
        cols.push(Column::new(
            (*name).into(),
            designs.iter().map(|d| d.candidate.and_then(|c| candidates[c].sizes[k])).collect::<Vec<Option<f64>>>(),
        ));
    }
    let t = |f: fn(&Totals) -> f64| designs.iter().map(|d| finite(f(&d.totals))).collect::<Vec<Option<f64>>>();
    cols.push(Column::new("lcc_eur_per_year".into(), t(|t| t.lcc_eur_per_year)));
    cols.push(Column::new("co2_t_per_year".into(), t(|t| t.co2_t_per_year)));
    cols.push(Column::new("investment_eur".into(), t(|t| t.investment_eur)));
    cols.push(Column::new("infrastructure_eur_per_year".into(), t(|t| t.infrastructure_eur_per_year)));
    cols.push(Column::new("feasible".into(), designs.iter().map(|d| d.totals.feasible).collect::<Vec<_>>()));
    cols.push(Column::new("violation".into(), t(|t| t.violation)));
    cols.push(Column::new(
        "lines_infeasible".into(),
        designs.iter().map(|d| d.totals.infeasible_lines as u32).collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "chargers".into(),
        designs.iter().map(|d| d.totals.chargers.len() as u32).collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "charging_points".into(),
        designs.iter().map(|d| d.totals.chargers.iter().map(|c| c.points).sum::<u32>()).collect::<Vec<_>>(),
    ));
    cols.push(Column::new("islands".into(), designs.iter().map(|d| d.totals.islands.len() as u32).collect::<Vec<_>>()));
    cols.push(Column::new(
        "island_km".into(),
        designs.iter().map(|d| d.totals.islands.iter().map(|i| i.length_m / 1e3).sum::<f64>()).collect::<Vec<_>>(),
    ));
    cols.push(Column::new("fleet_size".into(), designs.iter().map(|d| d.totals.fleet).collect::<Vec<_>>()));
    DataFrame::new(n, cols).map_err(|e| anyhow::anyhow!("network designs table: {e}"))
}

/// Per line of each of `designs`: the vehicle it runs, its fleet, energy, cost share and the
/// infrastructure it uses. A line's share of a charger or island is its part among the lines
/// it serves, split evenly.
pub fn lines_frame(
    designs: &[&NetworkDesign],
    problem: &Problem,
    candidates: &[Candidate],
    catalog: &ArchitectureCatalog,
    alone_best: &[Option<f64>],
) -> anyhow::Result<DataFrame> {
    let archs: Vec<&str> = catalog.architectures.iter().map(|a| a.id.as_str()).collect();
    let fleet_archs = fleet_architectures(catalog);
    let mut rows: Vec<(&NetworkDesign, usize, &LineOption, &Evaluated)> = Vec::new();
    for d in designs {
        for (l, &o) in d.choice.iter().enumerate() {
            let opt = &problem.options[l][o];
            rows.push((d, l, opt, &problem.columns[l][opt.column]));
        }
    }
    let n = rows.len();
    let line = |l: usize| -> &Line { &problem.lines[l] };
    let share = |d: &NetworkDesign, id: &str| -> (f64, Vec<String>, Vec<String>) {
        let mut eur = 0.0;
        let (mut chargers, mut islands) = (Vec::new(), Vec::new());
        for c in &d.totals.chargers {
            if c.lines.iter().any(|x| x == id) {
                eur += c.eur_per_year / c.lines.len() as f64;
                chargers.push(c.station.clone());
            }
        }
        for i in &d.totals.islands {
            if i.lines.iter().any(|x| x == id) {
                eur += i.eur_per_year / i.lines.len() as f64;
                islands.push(i.section.clone());
            }
        }
        (eur, chargers, islands)
    };
    let shares: Vec<(f64, Vec<String>, Vec<String>)> = rows.iter().map(|(d, l, _, _)| share(d, &line(*l).id)).collect();
    let mut cols = vec![
        design_id(rows.iter().map(|r| r.0)),
        fleet_architecture(rows.iter().map(|r| r.0), &fleet_archs)?,
        Column::new("track".into(), rows.iter().map(|r| line(r.1).id.as_str()).collect::<Vec<_>>()),
        Column::new("name".into(), rows.iter().map(|r| line(r.1).name.as_str()).collect::<Vec<_>>()),
        enum_column(
            "architecture",
            rows.iter().map(|r| archs[candidates[r.3.candidate].architecture]).collect(),
            &archs,
        )?,
    ];
    for (k, name) in SIZE_VARIABLES.iter().enumerate() {
        cols.push(Column::new(
            (*name).into(),
            rows.iter().map(|r| candidates[r.3.candidate].sizes[k]).collect::<Vec<Option<f64>>>(),
        ));
    }
    cols.extend([
        Column::new("fleet".into(), rows.iter().map(|r| line(r.1).service.vehicles).collect::<Vec<_>>()),
        Column::new(
            "annual_train_km".into(),
            rows.iter().map(|r| line(r.1).service.annual_train_km).collect::<Vec<_>>(),
        ),
        Column::new("runs_per_train_per_day".into(), rows.iter().map(|r| line(r.1).runs_per_train).collect::<Vec<_>>()),
        Column::new("feasible".into(), rows.iter().map(|r| r.2.feasible).collect::<Vec<_>>()),
        Column::new(
            "energy_kwh_per_year".into(),
            rows.iter()
                .map(|r| finite(r.3.energy_kwh_per_km * line(r.1).service.annual_train_km))
                .collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "charger_kwh_per_day".into(),
            rows.iter()
                .map(|r| {
                    let e = r.2.origin_kwh_per_day + r.2.destination_kwh_per_day;
                    (r.2.origin_kw + r.2.destination_kw > 0.0).then_some(e)
                })
                .collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "co2_t_per_year".into(),
            rows.iter().map(|r| finite(r.2.co2_t_per_year)).collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "vehicle_lcc_eur_per_year".into(),
            rows.iter().map(|r| finite(r.2.lcc_eur_per_year)).collect::<Vec<Option<f64>>>(),
        ),
        Column::new("infrastructure_share_eur_per_year".into(), shares.iter().map(|s| s.0).collect::<Vec<_>>()),
        Column::new(
            "lcc_eur_per_year".into(),
            rows.iter().zip(&shares).map(|(r, s)| finite(r.2.lcc_eur_per_year + s.0)).collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "alone_lcc_eur_per_year".into(),
            rows.iter().map(|r| alone_best[r.1]).collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "origin_charger_kw".into(),
            rows.iter().map(|r| (r.2.origin_kw > 0.0).then_some(r.2.origin_kw)).collect::<Vec<Option<f64>>>(),
        ),
        Column::new(
            "destination_charger_kw".into(),
            rows.iter().map(|r| (r.2.destination_kw > 0.0).then_some(r.2.destination_kw)).collect::<Vec<Option<f64>>>(),
        ),
        string_lists("chargers_used", &shares.iter().map(|s| s.1.clone()).collect::<Vec<_>>()),
        string_lists("islands_used", &shares.iter().map(|s| s.2.clone()).collect::<Vec<_>>()),
    ]);
    let _ = n;
    DataFrame::new(rows.len(), cols).map_err(|e| anyhow::anyhow!("network lines table: {e}"))
}

pub fn chargers_frame(designs: &[&NetworkDesign], catalog: &ArchitectureCatalog) -> anyhow::Result<DataFrame> {
    let rows: Vec<_> = designs.iter().flat_map(|d| d.totals.chargers.iter().map(move |c| (*d, c))).collect();
    let fleet_archs = fleet_architectures(catalog);
    let cols = vec![
        design_id(rows.iter().map(|r| r.0)),
        fleet_architecture(rows.iter().map(|r| r.0), &fleet_archs)?,
        Column::new("station".into(), rows.iter().map(|r| r.1.station.as_str()).collect::<Vec<_>>()),
        Column::new("name".into(), rows.iter().map(|r| r.1.name.as_str()).collect::<Vec<_>>()),
        Column::new("lon".into(), rows.iter().map(|r| r.1.lon).collect::<Vec<_>>()),
        Column::new("lat".into(), rows.iter().map(|r| r.1.lat).collect::<Vec<_>>()),
        Column::new("power_kw".into(), rows.iter().map(|r| r.1.power_kw).collect::<Vec<_>>()),
        Column::new("points".into(), rows.iter().map(|r| r.1.points).collect::<Vec<_>>()),
        string_lists("lines_served", &rows.iter().map(|r| r.1.lines.clone()).collect::<Vec<_>>()),
        Column::new("energy_kwh_per_day".into(), rows.iter().map(|r| r.1.energy_kwh_per_day).collect::<Vec<_>>()),
        Column::new("occupancy_share".into(), rows.iter().map(|r| finite(r.1.occupancy_share)).collect::<Vec<_>>()),
        Column::new("capital_eur".into(), rows.iter().map(|r| r.1.capital_eur).collect::<Vec<_>>()),
        Column::new("cost_eur_per_year".into(), rows.iter().map(|r| r.1.eur_per_year).collect::<Vec<_>>()),
    ];
    DataFrame::new(rows.len(), cols).map_err(|e| anyhow::anyhow!("network chargers table: {e}"))
}

pub fn islands_frame(designs: &[&NetworkDesign], catalog: &ArchitectureCatalog) -> anyhow::Result<DataFrame> {
    let rows: Vec<_> = designs.iter().flat_map(|d| d.totals.islands.iter().map(move |i| (*d, i))).collect();
    let fleet_archs = fleet_architectures(catalog);
    let cols = vec![
        design_id(rows.iter().map(|r| r.0)),
        fleet_architecture(rows.iter().map(|r| r.0), &fleet_archs)?,
        Column::new("section".into(), rows.iter().map(|r| r.1.section.as_str()).collect::<Vec<_>>()),
        Column::new("from".into(), rows.iter().map(|r| r.1.from.as_str()).collect::<Vec<_>>()),
        Column::new("to".into(), rows.iter().map(|r| r.1.to.as_str()).collect::<Vec<_>>()),
        Column::new("km".into(), rows.iter().map(|r| r.1.length_m / 1e3).collect::<Vec<_>>()),
        Column::new("capital_eur".into(), rows.iter().map(|r| r.1.capital_eur).collect::<Vec<_>>()),
        Column::new("cost_eur_per_year".into(), rows.iter().map(|r| r.1.eur_per_year).collect::<Vec<_>>()),
        string_lists("lines_served", &rows.iter().map(|r| r.1.lines.clone()).collect::<Vec<_>>()),
    ];
    DataFrame::new(rows.len(), cols).map_err(|e| anyhow::anyhow!("network islands table: {e}"))
}
