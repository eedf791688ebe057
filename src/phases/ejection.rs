//! Ejection: the die wall and the top punch are removed, and the green compact stands on the
//! bottom punch as on a plate (the container becomes `Open(floor: true)`) for the phases that
//! follow — pressureless heating, sintering and cooling of a press-and-sinter process. See
//! [`EjectionPlugin`].
//!
//! The compact springs back when the die lets it go: the elastic energy the compaction stored
//! becomes motion, which contacts without tension cannot hold, and under mass scaling gravity
//! (on the unscaled mass) cannot bring it back. The ejection therefore relaxes the compact
//! quasi-statically, as a slow ejection from a real die does: a background drag
//! `F = −β m S v` (and `T = −β I S ω`) with `β = 10 / duration` over the phase, so its motion
//! decays by e^{−10} before the next phase starts from rest.

use super::{PhaseCheck, PhaseClock, PhaseSettings, ProcessPhase};
use crate::container::{FloorState, Walls};
use crate::forces::SolverBodies;
use crate::params::StepParams;
use crate::step::{PhysicsStep, StepSet};
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_state::prelude::*;

/// On entering the phase, the die becomes a floor; the phase lasts its duration.
pub struct EjectionPlugin;

impl Plugin for EjectionPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(OnEnter(ProcessPhase::Ejection), eject);
        app.add_systems(
            PhaseCheck,
            duration_reached.run_if(in_state(ProcessPhase::Ejection)),
        );
        app.add_systems(
            PhysicsStep,
            relax
                .run_if(in_state(ProcessPhase::Ejection))
                .after(crate::step::external_forces)
                .after(crate::phases::filling::deposition_forces)
                .in_set(StepSet::BodyForces),
        );
    }
}

/// Remove the die wall and the top punch. The tangential springs of the contacts with the
/// bottom punch carry over to the floor (the same plate); those with the die wall and the top
/// punch are gone with them.
fn eject(mut walls: ResMut<Walls>) {
    if let Walls::Die(d) = &*walls {
        let mut floor = FloorState::default();
        floor.springs.springs = d
            .springs
            .springs
            .iter()
            .copied()
            // the bottom punch's contacts (wall code 1)
            .filter(|&(_, wall, _)| wall == 1)
            .collect();
        *walls = Walls::Floor(floor);
    }
}

/// The phase ends when its duration is reached.
fn duration_reached(mut clock: ResMut<PhaseClock>) {
    if clock.planned_steps_taken() {
        clock.over = true;
    }
}

/// The ejection's background drag (see the module doc).
fn relax(
    mut bodies: ResMut<SolverBodies>,
    params: Res<StepParams>,
    settings: Option<Res<PhaseSettings>>,
) {
    let duration = settings
        .and_then(|s| s.0.spec().map(|s| s.duration))
        .unwrap_or(0.0);
    if duration <= 0.0 {
        return;
    }
    let beta = 10.0 / duration;
    let s = params.mass_scaling;
    let b = &mut *bodies;
    for ((f, m), v) in b.f.iter_mut().zip(&b.m).zip(&b.v) {
        *f -= v * (beta * m * s);
    }
    for (((t, m), r), w) in b.t.iter_mut().zip(&b.m).zip(&b.r).zip(&b.w) {
        *t -= w * (beta * crate::measure::moment_of_inertia(*m, *r) * s);
    }
}
