//! # sinterdem
//!
//! Discrete element simulation of powder metallurgy — die filling, cold compaction and
//! pressure-assisted sintering — with macroscopic stresses by two-level averaging, after
//! Rojek, Nosewicz et al., "Evaluation of macroscopic stresses in discrete element models of
//! sintering processes" (equation numbers in the docs are that paper's).
//!
//! The world is a bevy ECS: particles are entities with [`components`]; one time step is the
//! [`step::PhysicsStep`] schedule, a chain of [`step::StepSet`]s; process phases are bevy
//! states, each a plugin registering only the systems it needs:
//!
//! | plugin | what it does |
//! |---|---|
//! | [`step::StepPlugin`] | the step: solver view, Verlet list, contact and wall forces, integration, measurement |
//! | [`phases::filling::FillingPlugin`] | filling: deposition under gravity, contracting walls |
//! | [`phases::pressing::PressingPlugin`] | compaction to unloading: pressure-controlled top punch |
//!
//! Contact laws live in [`contact`], one file each, registered by name.

pub mod bench;
pub mod checkpoint;
pub mod components;
pub mod config;
pub mod contact;
pub mod container;
pub mod ensemble;
pub mod error;
pub mod fit;
pub mod forces;
#[cfg(feature = "mcap")]
pub mod inspect;
pub mod integrate;
pub mod interrupt;
pub mod materials;
pub mod math;
pub mod measure;
pub mod neighbour;
pub mod params;
pub mod phases;
#[cfg(feature = "plots")]
pub mod plots;
pub mod powder;
pub mod process;
pub mod record;
pub mod report;
pub mod ron_edit;
pub mod run;
pub mod sim;
pub mod step;
pub mod thermal;
pub mod units;
pub mod workers;

pub use config::{LoadedPipeline, Pipeline, load_pipeline};
pub use error::{Error, InputError, RunError};
pub use sim::Simulation;
