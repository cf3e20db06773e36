//! Tests of the driving model against closed forms, invariants and published results.
//! One test binary (build cost); one module per subject.

mod common;
mod dynamics;
mod fuzz;
mod power;
mod properties;
mod strategies;
mod track_format;
mod vehicles;
