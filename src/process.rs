//! The process clock and profiles: time, step, temperature and applied pressure, the active
//! phase, and the time step of the mass-scaled system.

use crate::config::{Material, TimeStep};
use crate::contact::LawChoice;
use bevy_ecs::prelude::*;

/// Whether a pass of the step schedule advances the state or only evaluates it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum StepMode {
    /// Forces, integration, control: one time step.
    #[default]
    Advance,
    /// Forces and measurement only; no history is committed and nothing moves.
    Evaluate,
}

/// The active phase's schedule of temperature and pressure.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ActivePhase {
    /// Index in the pipeline's `phases`.
    pub index: usize,
    /// The phase kind.
    pub name: crate::phases::ProcessPhase,
    /// Process time at the phase's start, s.
    pub start_time: f64,
    /// Duration, s (0 for an evaluation; for filling, the settling budget).
    pub duration: f64,
    /// Temperature at the start and the end, K.
    pub temperature: (f64, f64),
    /// Applied pressure at the start and the end, Pa.
    pub pressure: (f64, f64),
    /// Contact law forced by the phase, if any.
    pub forced_law: Option<LawChoice>,
}

/// Global state of the process (a resource).
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Process {
    /// Process time, s (the filling phase runs on its own clock and leaves it at 0).
    pub time: f64,
    /// Steps taken so far (all phases).
    pub step: u64,
    /// Specimen temperature, K.
    pub temperature: f64,
    /// Applied punch pressure, Pa.
    pub pressure: f64,
    /// Rate of change of the applied pressure, Pa/s.
    pub pressure_rate: f64,
    /// The active phase.
    pub phase: Option<ActivePhase>,
    /// Mass scaling factor S of the active phase.
    pub mass_scaling: f64,
    /// Time step of the active phase, s.
    pub dt: f64,
    /// Gravity along −z acting on the unscaled mass, m/s² (`None`: off).
    pub gravity: Option<f64>,
    /// Contact law of the current step.
    pub law: LawChoice,
    /// Advance or evaluate.
    pub mode: StepMode,
    /// The clock of the filling phase, s.
    pub filling_time: f64,
}

impl Process {
    /// The state before the first phase.
    pub fn new(temperature: f64, pressure: f64, material: &Material) -> Self {
        Process {
            time: 0.0,
            step: 0,
            temperature,
            pressure,
            pressure_rate: 0.0,
            phase: None,
            mass_scaling: 1.0,
            dt: 0.0,
            gravity: None,
            law: LawChoice::for_temperature(material, temperature),
            mode: StepMode::Advance,
            filling_time: 0.0,
        }
    }

    /// Update temperature, pressure and contact law for the current time (linear ramps).
    pub fn update_profiles(&mut self, material: &Material) {
        if let Some(p) = &self.phase {
            let frac = if p.duration > 0.0 {
                ((self.time - p.start_time) / p.duration).clamp(0.0, 1.0)
            } else {
                1.0
            };
            self.temperature = p.temperature.0 + (p.temperature.1 - p.temperature.0) * frac;
            self.pressure = p.pressure.0 + (p.pressure.1 - p.pressure.0) * frac;
            self.pressure_rate = if p.duration > 0.0 && frac < 1.0 {
                (p.pressure.1 - p.pressure.0) / p.duration
            } else {
                0.0
            };
            self.law = p
                .forced_law
                .unwrap_or_else(|| LawChoice::for_temperature(material, self.temperature));
        }
    }

    /// Whether pressure-controlled punch motion applies in this step.
    pub fn is_advancing(&self) -> bool {
        self.mode == StepMode::Advance
    }
}

/// Critical time step of the mass-scaled system, s: the undamped pair limit `2/ω`,
/// `ω = √(k_n / m*)`, for two of the lightest particles (`m* = m_min S / 2`), reduced for the
/// dashpot by `√(1 + ζ²) − ζ`. Dense packings with many contacts need a smaller step: see
/// [`stable_time_step`], the limit that holds for any packing.
pub fn critical_time_step(m_min: f64, material: &Material, mass_scaling: f64) -> f64 {
    let reduced = 0.5 * m_min * mass_scaling;
    let omega = (material.contact_stiffness / reduced).sqrt();
    let z = material.damping_ratio;
    2.0 / omega * ((1.0 + z * z).sqrt() - z)
}

/// The time step chosen by `time_step` at mass scaling `mass_scaling`, with the pair critical
/// step, or an error naming the stable limit.
pub fn choose_time_step(
    time_step: &TimeStep,
    mass_scaling: f64,
    m_min: f64,
    material: &Material,
) -> Result<(f64, f64), String> {
    let critical = critical_time_step(m_min, material, mass_scaling);
    let stable = stable_time_step(m_min, material, mass_scaling);
    let dt = match *time_step {
        TimeStep::Auto { safety } => safety * critical,
        TimeStep::Fixed(dt) if dt <= stable => dt,
        TimeStep::Fixed(dt) => {
            return Err(format!(
                "the fixed time step {dt:.3e} s is above the stable limit {stable:.3e} s of this \
                 system (mass scaling {:.3e}; the pair critical step is {critical:.3e} s); use at \
                 most {stable:.3e} s or Auto(safety: …)",
                mass_scaling
            ));
        }
    };
    // zero (an underflow), subnormal, infinite or NaN: no clock can advance by it
    if !dt.is_normal() {
        return Err(format!(
            "the time step comes out as {dt:.3e} s (the pair critical step is {critical:.3e} s \
             at mass scaling {mass_scaling:.3e}): check the material's density and stiffness \
             and the safety factor"
        ));
    }
    Ok((dt, critical))
}

/// Most coordinated sphere assumed by [`stable_time_step`] (the kissing number of equal spheres).
pub const MAX_COORDINATION: f64 = 12.0;

/// Time step below which central differences are stable for any packing, s: Gershgorin's bound
/// `ω_max² ≤ 2 Z_max k_n / (m_min S)` on the stiffness of spheres with at most
/// [`MAX_COORDINATION`] contacts, `dt = 2/ω_max`, reduced for the dashpot like
/// [`critical_time_step`]. It is 0.29 of the pair critical step, so `Auto(safety: 0.29)` or less
/// is always inside it.
pub fn stable_time_step(m_min: f64, material: &Material, mass_scaling: f64) -> f64 {
    let omega =
        (2.0 * MAX_COORDINATION * material.contact_stiffness / (m_min * mass_scaling)).sqrt();
    let z = material.damping_ratio;
    2.0 / omega * ((1.0 + z * z).sqrt() - z)
}
