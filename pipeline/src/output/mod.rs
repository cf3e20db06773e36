//! Writers of the simulation outputs; each writes atomically (temporary file, then rename).

pub mod hive;
pub mod pareto;
pub mod parquet;
pub mod plot;
pub mod summary;
pub mod timeseries;
