//! Process phases as states: each phase is a plugin that registers only the systems it needs.
//!
//! | phase | plugin | systems while it lasts |
//! |---|---|---|
//! | `Filling` | [`filling::FillingPlugin`] | deposition gravity and settling drag; contracting walls |
//! | `Compaction`, `Heating`, `Sintering`, `Cooling`, `Unloading` | [`pressing::PressingPlugin`] | pressure-controlled top punch (die only) |
//!
//! Temperature and pressure follow each phase's linear profile (see [`crate::process`]); the
//! contact law follows the temperature (sintering at or above `sintering_onset`), so heating,
//! sintering and cooling differ from compaction through their profiles.

pub mod filling;
pub mod pressing;

use bevy_app::prelude::*;
use bevy_state::prelude::*;

/// The phase the process is in.
#[derive(
    States, Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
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
    /// After the last phase.
    Finished,
}

impl ProcessPhase {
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
        }
    }
}

/// Every phase plugin.
pub struct PhasePlugins;

impl Plugin for PhasePlugins {
    fn build(&self, app: &mut App) {
        app.add_plugins((filling::FillingPlugin, pressing::PressingPlugin));
    }
}
