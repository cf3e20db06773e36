//! The result rows of an optimisation and their tables' schemas: a design evaluated
//! (`DesignRow`) and the `designs/`, `pareto/`, `best/` table it goes into, with its columns'
//! types (enumerations as categories, not computed as null). What it is not: a writer — the
//! tables are written by `output::hive`.

use polars::prelude::{Column, DataFrame};

use crate::design::framework::{
    CONSTRAINTS, Design, DesignSpace, EXTRA, Extra, FAILURES, INTERNAL_EXTRA, SIZE_VARIABLES,
};
use crate::output::parquet::enum_column;

/// One evaluated design and the generation that produced it.
#[derive(Debug, Clone)]
pub struct DesignRow {
    pub generation: usize,
    pub design: Design,
    pub individual: optim::Individual,
}

impl DesignRow {
    pub fn extra(&self) -> Extra {
        Extra::from_slice(&self.individual.eval.extra).expect("the framework's extras")
    }
}

/// A number, or null where it was not computed (NaN) or is no number (±∞).
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The table of designs: what each is (architecture, its attributes, sizes), how it fares
/// (objectives, feasibility, constraint values) and what it gives (every extra). Objectives
/// and metrics of a design whose run did not complete are null, never a penalty or 0.
/// The line the designs serve: its train-km a year and the trains that run them.
#[derive(Debug, Clone, Copy)]
pub struct Line {
    pub annual_train_km: f64,
    pub fleet: u32,
}

pub fn design_frame(
    space: &DesignSpace,
    objectives: &[String],
    rows: &[DesignRow],
    line: Line,
) -> anyhow::Result<DataFrame> {
    let n = rows.len();
    let specs: Vec<_> = rows.iter().map(|r| &space.catalog.architectures[r.design.architecture]).collect();
    let extras: Vec<Extra> = rows.iter().map(DesignRow::extra).collect();
    let computed: Vec<bool> = extras.iter().map(|e| e.lcc_eur_per_km.is_finite()).collect();
    let ids: Vec<&str> = space.catalog.architectures.iter().map(|a| a.id.as_str()).collect();
    let mut cols = vec![
        Column::new("track".into(), vec![space.track.id.as_str(); n]),
        Column::new("generation".into(), rows.iter().map(|r| r.generation as u32).collect::<Vec<_>>()),
        enum_column("architecture", specs.iter().map(|s| s.id.as_str()).collect(), &ids)?,
        Column::new("zero_emission".into(), specs.iter().map(|s| s.attributes().zero_emission).collect::<Vec<_>>()),
        Column::new("needs_wire".into(), specs.iter().map(|s| s.attributes().needs_wire).collect::<Vec<_>>()),
        Column::new("plug_in".into(), specs.iter().map(|s| s.attributes().plug_in).collect::<Vec<_>>()),
        enum_column(
            "energy_carrier",
            specs.iter().map(|s| s.attributes().energy_carrier).collect(),
            &crate::design::catalog::ENERGY_CARRIERS,
        )?,
    ];
    for (k, name) in SIZE_VARIABLES.iter().enumerate() {
        cols.push(Column::new((*name).into(), rows.iter().map(|r| r.design.sizes[k]).collect::<Vec<Option<f64>>>()));
    }
    for (k, name) in objectives.iter().enumerate() {
        cols.push(Column::new(
            format!("objective_{name}").as_str().into(),
            rows.iter()
                .zip(&computed)
                .map(|(r, c)| if *c { finite(r.individual.eval.objectives[k]) } else { None })
                .collect::<Vec<Option<f64>>>(),
        ));
    }
    cols.push(Column::new("feasible".into(), rows.iter().map(|r| r.individual.feasible()).collect::<Vec<bool>>()));
    cols.push(enum_column(
        "failure",
        extras.iter().map(|e| FAILURES[(e.failure_code as usize).min(FAILURES.len() - 1)]).collect(),
        &FAILURES,
    )?);
    cols.push(Column::new("violation".into(), rows.iter().map(|r| r.individual.violation).collect::<Vec<f64>>()));
    for (k, name) in CONSTRAINTS.iter().enumerate() {
        cols.push(Column::new(
            (*name).into(),
            rows.iter().map(|r| finite(r.individual.eval.constraints[k])).collect::<Vec<Option<f64>>>(),
        ));
    }
    for (k, name) in EXTRA.iter().enumerate() {
        let values = rows.iter().map(|r| r.individual.eval.extra[k]);
        match *name {
            _ if INTERNAL_EXTRA.contains(name) => {}
            "iterations" => cols.push(Column::new((*name).into(), values.map(|v| v as u32).collect::<Vec<_>>())),
            "converged" => cols.push(Column::new((*name).into(), values.map(|v| v > 0.0).collect::<Vec<_>>())),
            _ => cols.push(Column::new((*name).into(), values.map(finite).collect::<Vec<Option<f64>>>())),
        }
    }
    // The line's annual cost with its fleet: the levelised cost per train-km over the
    // train-km it runs, so that lines (and networks) compare.
    cols.push(Column::new("fleet".into(), vec![line.fleet; n]));
    cols.push(Column::new("annual_train_km".into(), vec![line.annual_train_km; n]));
    cols.push(Column::new(
        "lcc_eur_per_year".into(),
        extras.iter().map(|e| finite(e.lcc_eur_per_km * line.annual_train_km)).collect::<Vec<Option<f64>>>(),
    ));
    DataFrame::new(n, cols).map_err(|e| anyhow::anyhow!("designs table: {e}"))
}
