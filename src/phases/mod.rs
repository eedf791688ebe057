//! Process phases as states: each phase is a plugin that registers only the systems it needs.
//!
//! | phase | plugin | on entering | systems while it lasts | ends when |
//! |---|---|---|---|---|
//! | `Filling` | [`filling::FillingPlugin`] | the fill's time scales and targets | deposition gravity and settling drag; contracting walls | settled (then at rest, punch placed) or out of budget |
//! | `Compaction`, `Heating`, `Sintering`, `Cooling`, `Unloading` | [`pressing::PressingPlugin`] | — | pressure-controlled top punch (die only) | its duration is reached |
//! | `Ejection` | [`ejection::EjectionPlugin`] | the die wall and the top punch removed: the bottom punch becomes a plate | — | its duration is reached |
//!
//! The run driver ([`crate::sim::driver`]) enters a phase by setting the [`ProcessPhase`]
//! state (its `OnEnter` systems run), steps it, and runs the [`PhaseCheck`] schedule after each
//! advancing step: the phase's own condition system there sets [`PhaseClock::over`], and the
//! driver goes on to the next phase.
//!
//! Temperature and pressure follow each phase's linear profile (see [`crate::process`]); the
//! contact law follows the temperature (sintering at or above `sintering_onset`), so heating,
//! sintering and cooling differ from compaction through their profiles.

pub mod ejection;
pub mod filling;
pub mod pressing;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use bevy_state::prelude::*;

/// The schedule the driver runs after each advancing step: each phase's end condition.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct PhaseCheck;

/// Where the current phase stands: its steps, its plan's step count (for a filling, the
/// budget), whether it is over, and what it warns of at its end.
#[derive(Resource, Debug, Clone, Default)]
pub struct PhaseClock {
    /// Advancing steps taken in the phase.
    pub steps: u64,
    /// Steps the plan gives it (a filling's budget).
    pub planned: u64,
    /// The phase's end condition is met.
    pub over: bool,
    /// Warnings of the phase's own, given with its summary.
    pub warnings: Vec<String>,
}

/// The current phase's settings as the pipeline gives them (set by the driver on entering it;
/// each phase plugin reads its own).
#[derive(Resource, Debug, Clone)]
pub struct PhaseSettings(pub crate::config::Phase);

impl PhaseClock {
    /// Whether the plan's steps are taken.
    pub fn planned_steps_taken(&self) -> bool {
        self.steps >= self.planned
    }
}

/// The phase the process is in.
///
/// Serialised (checkpoints, recordings) and printed as its lower-case name.
#[derive(
    States, Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum ProcessPhase {
    /// Before the first phase.
    #[default]
    Setup,
    /// Filling the container.
    Filling,
    /// Cold compaction.
    Compaction,
    /// Temperature ramp up.
    Heating,
    /// Isothermal hold.
    Sintering,
    /// Temperature ramp down.
    Cooling,
    /// Pressure release.
    Unloading,
    /// The die wall and the top punch removed.
    Ejection,
    /// After the last phase.
    Finished,
}

impl ProcessPhase {
    /// Every phase, in the order of a process.
    pub const ALL: [ProcessPhase; 9] = [
        ProcessPhase::Setup,
        ProcessPhase::Filling,
        ProcessPhase::Compaction,
        ProcessPhase::Heating,
        ProcessPhase::Sintering,
        ProcessPhase::Cooling,
        ProcessPhase::Unloading,
        ProcessPhase::Ejection,
        ProcessPhase::Finished,
    ];

    /// Lower-case name, as in recordings and checkpoints.
    pub fn name(self) -> &'static str {
        match self {
            ProcessPhase::Setup => "setup",
            ProcessPhase::Filling => "filling",
            ProcessPhase::Compaction => "compaction",
            ProcessPhase::Heating => "heating",
            ProcessPhase::Sintering => "sintering",
            ProcessPhase::Cooling => "cooling",
            ProcessPhase::Unloading => "unloading",
            ProcessPhase::Ejection => "ejection",
            ProcessPhase::Finished => "finished",
        }
    }

    /// The phase of a lower-case name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether the phase runs on the process clock, sampled on the record cadence: every phase
    /// but the filling, which settles on its own clock and is recorded at its end only.
    pub fn is_timed(self) -> bool {
        !matches!(
            self,
            ProcessPhase::Setup | ProcessPhase::Filling | ProcessPhase::Finished
        )
    }

    /// The state of a pipeline phase.
    pub fn of(phase: &crate::config::Phase) -> Self {
        use crate::config::Phase as P;
        match phase {
            P::Filling { .. } => ProcessPhase::Filling,
            P::Compaction(_) => ProcessPhase::Compaction,
            P::Heating(_) => ProcessPhase::Heating,
            P::Sintering(_) => ProcessPhase::Sintering,
            P::Cooling(_) => ProcessPhase::Cooling,
            P::Unloading(_) => ProcessPhase::Unloading,
            P::Ejection(_) => ProcessPhase::Ejection,
        }
    }
}

impl std::fmt::Display for ProcessPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// Every phase plugin.
pub struct PhasePlugins;

impl Plugin for PhasePlugins {
    fn build(&self, app: &mut App) {
        app.add_schedule(crate::step::serial_schedule(PhaseCheck));
        app.init_resource::<PhaseClock>();
        app.add_plugins((
            filling::FillingPlugin,
            pressing::PressingPlugin,
            ejection::EjectionPlugin,
        ));
    }
}
