//! # ddm — the dynamic driving model of torpa
//!
//! A train drives a sectioned track, station to station, under one of the paper's three
//! driving strategies; its energy manager splits each moment's power among exchangeable power
//! modules. Out come running times, speeds, forces, power, fuel, energy and state of charge.
//!
//! The stages, each a module with one data type handed to the next:
//! - [`track`]: the XML track format ([`track::Track`]), read and written by the same code;
//! - [`vehicle`]: the TOML vehicle file and the validated [`vehicle::Vehicle`];
//! - [`profile`]: a section compiled to SI profiles ([`profile::SectionProfile`]);
//! - [`physics`]: the environment module's laws (resistances, adhesion);
//! - [`envelope`]: speed limits → braking curves ([`envelope::Envelope`]);
//! - [`driver`]: automatic drive control, the three strategies ([`driver::Adc`]);
//! - [`power`]: power modules and the energy manager ([`power::EnergyManager`]);
//! - [`sim`]: the run loop, giving a [`sim::RunResult`].
//!
//! What it is not: no data fetching, no dataframes, no plots — those live in the `torpa`
//! pipeline crate, so that this crate stays quick to build and to run.

pub mod atomic;
pub mod driver;
pub mod envelope;
pub mod physics;
pub mod power;
pub mod profile;
pub mod sim;
mod spare;
pub mod track;
pub mod vehicle;

pub use driver::{DrivingState, Strategy};
pub use envelope::{BrakeRule, SharedEnvelopes};
pub use sim::{RunError, RunResult, SimOptions, simulate, simulate_shared};
pub use track::{Track, read_track};
pub use vehicle::Vehicle;

/// The model's version: raised by every change that moves a run's results (not by one that
/// keeps them bit for bit). Results folders key each track on it with the inputs, so that a
/// resumed batch or the network's columns never keep what another model computed.
/// `2026-12-24.2`: the step of 2 s with its events, the buffer's SOC scale, the power
/// systems' limits for the stop's own length.
pub const MODEL_VERSION: &str = "2026-12-24.2";
