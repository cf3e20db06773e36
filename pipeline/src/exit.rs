//! Exit codes an engine (Kubernetes, Slurm, make) can act on: retry a crash, do not retry
//! bad data. Documented in the README ("Exit codes").

/// All done.
pub const OK: u8 = 0;
/// An error stopped the run: a bad invocation, unreadable inputs, a failed write. (A panic
/// exits 101, Rust's code for a crash.)
pub const ERROR: u8 = 1;
/// Some items (tracks, lines) failed for reasons of their data, each recorded; the others are
/// done. Rerunning without changing the data fails the same way.
pub const PARTIAL: u8 = 3;

/// Some items of a run failed for reasons of their data; returned as the run's error so that
/// `main` exits with [`PARTIAL`].
#[derive(Debug, thiserror::Error)]
#[error("{failed} of {total} {what} failed ({recorded}); the others are done")]
pub struct PartialFailure {
    pub failed: usize,
    pub total: usize,
    pub what: &'static str,
    pub recorded: String,
}
