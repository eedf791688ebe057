//! The process clock and profiles: time, step, temperature and applied pressure, the active
//! phase and the contact law of the step. The step's own parameters (time step, mass scaling,
//! gravity) are [`crate::params::StepParams`].

use crate::config::Material;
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
    /// Rate of the temperature ramp, K/s.
    #[serde(default)]
    pub temperature_rate: f64,
    /// The active phase.
    pub phase: Option<ActivePhase>,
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
            temperature_rate: 0.0,
            phase: None,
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
            let ramping = p.duration > 0.0 && frac < 1.0;
            self.pressure_rate = if ramping {
                (p.pressure.1 - p.pressure.0) / p.duration
            } else {
                0.0
            };
            self.temperature_rate = if ramping {
                (p.temperature.1 - p.temperature.0) / p.duration
            } else {
                0.0
            };
            self.law = p
                .forced_law
                .unwrap_or_else(|| LawChoice::for_temperature(material, self.temperature));
        }
    }

    /// The contact law the active phase forces, if any.
    pub fn forced_law(&self) -> Option<LawChoice> {
        self.phase.as_ref().and_then(|p| p.forced_law)
    }

    /// Whether pressure-controlled punch motion applies in this step.
    pub fn is_advancing(&self) -> bool {
        self.mode == StepMode::Advance
    }
}
