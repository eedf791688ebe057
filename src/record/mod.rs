//! Recorders: sinks for the `/process` series, particle snapshots and phase changes (SPEC §4).
//!
//! A recorder is called at the recording cadence only, so it is a trait object. The CSV writer
//! lives here; the Rerun and MCAP recorders are plugins under `plugins/`.

pub mod csv;
#[cfg(feature = "mcap")]
pub mod mcap;
#[cfg(feature = "rerun")]
pub mod rerun;

use crate::math::Vec3;
use crate::measure::Sample;
use std::io;

/// The particles at one instant.
#[derive(Debug, Clone, Copy)]
pub struct ParticleSnapshot<'a> {
    /// Process time, s.
    pub time: f64,
    /// Step.
    pub step: u64,
    /// Positions, m.
    pub positions: &'a [Vec3],
    /// Radii, m.
    pub radii: &'a [f64],
    /// Mean stress tr(σ_p)/3 of each particle, Pa.
    pub mean_stress: &'a [f64],
}

/// A sink for recordings.
pub trait Recorder {
    /// A phase starts at process time `time`.
    fn phase_started(&mut self, name: &str, time: f64, step: u64) -> io::Result<()>;
    /// One `/process` sample.
    fn process(&mut self, sample: &Sample) -> io::Result<()>;
    /// One particle snapshot.
    fn particles(&mut self, _snapshot: &ParticleSnapshot) -> io::Result<()> {
        Ok(())
    }
    /// The run ended (normally or not): flush and close.
    fn finish(&mut self) -> io::Result<()>;
}
