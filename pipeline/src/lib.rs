//! # torpa — the library behind the `torpa` and `torpa-etl` commands
//!
//! What it is for: reading inputs, calling the driving model (`ddm`), the design framework
//! and optimiser, track generation (`etl`), and writing outputs (Parquet through polars, CSV,
//! JSON, SVG by hand). What it is not: the command lines — `main.rs` (`torpa`) and
//! `bin/torpa-etl.rs` (the ETL, which alone reads rasters through GDAL: `torpa` does not load
//! GDAL's libraries at start, and runs `torpa-etl` for `torpa tracks`).
//!
//! Exit codes (README "Exit codes"): 0 all done; 3 some tracks or lines failed for reasons of
//! their data, each recorded (`errors/`, `report.md`), the others done; 1 an error that stopped
//! the run (bad invocation, unreadable inputs, a failed write); 101 a crash (a panic).

pub mod defaults;
pub mod design;
pub mod etl;
pub mod exit;
pub mod logging;
pub mod network;
pub mod optimize;
pub mod output;
pub mod simulate;
pub mod summarize;
pub mod validate;

pub use defaults::{DEFAULT_TRACK, DEFAULT_TRACK_NAME, DEFAULT_VEHICLE, DEFAULT_VEHICLE_NAME};
