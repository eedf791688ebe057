//! Edits of the particles' components outside the solver (by hand between steps, or by a
//! system) reach the solver view at the next step's change check, in whichever table the
//! particle lives; a plain run of steps copies nothing back.

mod common;

use bevy_ecs::prelude::*;
use sinterdem::Simulation;
use sinterdem::components::{ExternalForce, Mass, ParticleIndex, Position, Radius, Velocity};
use sinterdem::config::load_pipeline;
use sinterdem::forces::SolverBodies;
use sinterdem::math::Vec3;
use sinterdem::process::StepMode;

fn die() -> Simulation {
    let loaded = load_pipeline(&common::project("tests/pipelines/small_die.ron"), &[]).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    sim.advance(20);
    sim
}

/// Run `edit` on the components of particle `k`.
fn edit(sim: &mut Simulation, k: u32, edit: impl FnOnce(EntityWorldMut)) {
    let world = sim.app.world_mut();
    let entity = world
        .query::<(Entity, &ParticleIndex)>()
        .iter(world)
        .find(|(_, i)| i.0 == k)
        .map(|(e, _)| e)
        .expect("the particle exists");
    edit(world.entity_mut(entity));
}

fn bodies(sim: &Simulation) -> SolverBodies {
    sim.app.world().resource::<SolverBodies>().clone()
}

#[test]
fn components_edited_by_hand_between_steps_reach_the_solver_in_every_table() {
    let mut sim = die();
    let before = bodies(&sim);
    assert!(before.x.len() > 20, "the die holds particles");
    // particle 3 moves to another table (an extra component) before its edit
    edit(&mut sim, 3, |mut e| {
        e.insert(ExternalForce(Vec3::zeros()));
    });
    let (x3, v7, r9, m11) = (
        before.x[3] + Vec3::new(1e-7, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -1e-3),
        before.r[9] * 0.99,
        before.m[11] * 1.01,
    );
    edit(&mut sim, 3, |mut e| e.get_mut::<Position>().unwrap().0 = x3);
    edit(&mut sim, 7, |mut e| e.get_mut::<Velocity>().unwrap().0 = v7);
    edit(&mut sim, 9, |mut e| e.get_mut::<Radius>().unwrap().0 = r9);
    edit(&mut sim, 11, |mut e| e.get_mut::<Mass>().unwrap().0 = m11);
    sim.step(StepMode::Evaluate);
    let after = bodies(&sim);
    assert_eq!(after.x[3], x3, "a position edited in the second table");
    assert_eq!(after.v[7], v7, "a velocity edited");
    assert_eq!(after.r[9], r9, "a radius edited");
    assert_eq!(after.m[11], m11, "a mass edited");
    // the particles nobody edited keep the solver's state (an evaluation moves nothing)
    for i in [0, 1, 2, 4, 5] {
        assert_eq!(after.x[i], before.x[i], "particle {i} was not edited");
        assert_eq!(after.v[i], before.v[i], "particle {i} was not edited");
    }
}

#[test]
fn a_plain_run_of_steps_copies_no_component_back_into_the_solver() {
    let mut sim = die();
    // the solver's positions differ from the components on purpose, as after steps that
    // advanced without a write-back: a check that copied unedited rows would undo this
    sim.app
        .world_mut()
        .resource_mut::<SolverBodies>()
        .x
        .iter_mut()
        .for_each(|x| x.z += 1e-9);
    let nudged = bodies(&sim);
    sim.step(StepMode::Evaluate);
    assert_eq!(
        bodies(&sim).x,
        nudged.x,
        "the change check copied components nobody edited over the solver's positions"
    );
}

/// A user's system in the step schedule that pushes particle 5 down once.
fn push_once(mut q: Query<(&ParticleIndex, &mut Velocity)>, mut done: Local<bool>) {
    if *done {
        return;
    }
    *done = true;
    for (i, mut v) in &mut q {
        if i.0 == 5 {
            v.0 = Vec3::new(0.0, 0.0, -2e-3);
        }
    }
}

#[test]
fn a_velocity_set_by_a_system_in_the_step_schedule_reaches_the_solver() {
    let mut sim = die();
    sim.app.add_systems(
        sinterdem::step::PhysicsStep,
        push_once.before(sinterdem::step::StepSet::Prepare),
    );
    sim.step(StepMode::Evaluate);
    assert_eq!(bodies(&sim).v[5], Vec3::new(0.0, 0.0, -2e-3));
}
