//! `torpa optimize` (one track) and `torpa batch` (many tracks, sharded): the genetic algorithm
//! over the design framework, written as hive-partitioned Parquet for analysts:
//! `designs/`, `pareto/`, `best/`, `runs/` and `errors/`, each
//! `region=R/track=T/part-0.parquet`, and a Pareto-front plot per track in `plots/`.
//!
//! As the paper does, each architecture is optimised on its own variables (one NSGA-II run
//! per architecture, the population shared out among them), so that no architecture's front
//! is crowded out by another's; the track's front is the non-dominated feasible subset of every design evaluated, and
//! `best/` holds each architecture's lowest-LCC feasible design.

//!
//! One job a module, data flowing one way: `cli` (the commands) → `batch` (many tracks) →
//! `track` (one track) → `rows` (the result rows and their tables); the tables are written
//! through `crate::output::hive`.

pub mod batch;
mod cli;
mod rows;
mod track;

pub use batch::{assign_shards, shard_of};
pub use cli::{BatchArgs, OptimizeArgs, Settings, read_services, region_of, run_batch, run_optimize};
pub use rows::finite;
pub use track::{Inputs, LineService, fingerprint};
