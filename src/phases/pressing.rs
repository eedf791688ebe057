//! Phases under the pressure-controlled top punch: compaction, heating, sintering, cooling,
//! unloading. Each lasts its duration, over which temperature and pressure follow their linear
//! profiles ([`crate::process`]). See [`PressingPlugin`].

use super::ProcessPhase;
use crate::container::{ServoInput, Walls};
use crate::forces::SolverBodies;
use crate::params::StepParams;
use crate::process::Process;
use crate::step::{MaterialRes, PhysicsStep, SpecimenInfo, StepSet, StepTally, advancing, in_die};
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_state::prelude::*;

/// Moves the top punch so that its contact force follows the applied pressure
/// (control law: [`crate::container::PunchServo`]); runs only in a die.
pub struct PressingPlugin;

/// Whether the process is in a pressure-controlled phase.
pub fn pressing_phase(state: Option<Res<State<ProcessPhase>>>) -> bool {
    state.is_some_and(|s| {
        matches!(
            s.get(),
            ProcessPhase::Compaction
                | ProcessPhase::Heating
                | ProcessPhase::Sintering
                | ProcessPhase::Cooling
                | ProcessPhase::Unloading
        )
    })
}

impl Plugin for PressingPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(super::PhaseCheck, duration_reached.run_if(pressing_phase));
        app.add_systems(
            PhysicsStep,
            punch_servo
                .run_if(pressing_phase)
                .run_if(in_die)
                .run_if(advancing)
                .after(crate::phases::filling::contract_walls)
                .in_set(StepSet::Control),
        );
    }
}

/// A pressing phase ends when its duration is reached: the plan's steps are taken.
fn duration_reached(mut clock: ResMut<super::PhaseClock>) {
    if clock.planned_steps_taken() {
        clock.over = true;
    }
}

fn punch_servo(
    mut walls: ResMut<Walls>,
    process: Res<Process>,
    params: Res<StepParams>,
    tally: Res<StepTally>,
    material: Res<MaterialRes>,
    info: Res<SpecimenInfo>,
    bodies: Res<SolverBodies>,
) {
    let Walls::Die(die) = &mut *walls else { return };
    let n = bodies.x.len().max(1) as f64;
    let inp = ServoInput {
        contact_force: die.last.top_force,
        punch_contacts: die.last.top_contacts,
        pressure: process.pressure,
        pressure_rate: process.pressure_rate,
        coordination: 2.0 * tally.pairs.contacts as f64 / n,
        solid_volume: info.solid_volume,
        mean_radius: info.mean_radius,
        stiffness: material.0.contact_stiffness,
        density: material.0.density,
        mass_scaling: params.mass_scaling,
        dt: params.dt,
    };
    let area = die.area();
    let h = die.geometry.top;
    let v = die.servo.velocity(&inp, area, h);
    die.geometry.top_velocity = v;
    die.geometry.top += v * params.dt;
}
