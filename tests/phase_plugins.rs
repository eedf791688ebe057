//! Phases are plugins: entering a phase's state runs its set-up, and each phase ends through
//! its own condition in the `PhaseCheck` schedule.

mod common;
use bevy_state::prelude::State;
use sinterdem::phases::filling::FillingState;
use sinterdem::phases::{PhaseCheck, PhaseClock, ProcessPhase};

fn small_die() -> sinterdem::Simulation {
    let loaded = sinterdem::load_pipeline(
        &common::project("tests/pipelines/small_die.ron"),
        &["record.checkpoint_every=None".to_string()],
    )
    .unwrap();
    sinterdem::Simulation::new(&loaded).unwrap()
}

fn state(sim: &sinterdem::Simulation) -> ProcessPhase {
    *sim.app.world().resource::<State<ProcessPhase>>().get()
}

#[test]
fn entering_the_filling_state_sets_the_fill_up_and_its_condition_ends_it_once_settled() {
    let mut sim = small_die();
    assert!(sim.app.world().get_resource::<FillingState>().is_none());
    sim.begin_phase(0);
    assert_eq!(state(&sim), ProcessPhase::Filling);
    let fill = sim.app.world().resource::<FillingState>().clone();
    assert!(fill.terminal_speed > 0.0 && fill.gravity > 0.0 && !fill.relaxing);
    // stepped as the driver does, the fill ends by its own condition, well within its budget
    let planned = sim.app.world().resource::<PhaseClock>().planned;
    let mut steps = 0;
    while !sim.app.world().resource::<PhaseClock>().over {
        sim.advance(1);
        steps += 1;
        let world = sim.app.world_mut();
        world.resource_mut::<PhaseClock>().steps = steps;
        world.run_schedule(PhaseCheck);
    }
    assert!(steps < planned, "{steps} of {planned}");
    assert!(sim.app.world().resource::<PhaseClock>().warnings.is_empty());
    let fill = sim.app.world().resource::<FillingState>();
    assert!(fill.relaxing && fill.gravity == 0.0);
    // at rest at its end
    let b = common::bodies(&sim);
    assert!(b.v.iter().all(|v| v.norm() == 0.0));
}

#[test]
fn a_pressing_phase_ends_when_its_planned_steps_are_taken() {
    let mut sim = small_die();
    sim.begin_phase(1);
    assert_eq!(state(&sim), ProcessPhase::Compaction);
    let world = sim.app.world_mut();
    let planned = world.resource::<PhaseClock>().planned;
    assert!(planned > 0);
    world.resource_mut::<PhaseClock>().steps = planned - 1;
    world.run_schedule(PhaseCheck);
    assert!(!world.resource::<PhaseClock>().over);
    world.resource_mut::<PhaseClock>().steps = planned;
    world.run_schedule(PhaseCheck);
    assert!(world.resource::<PhaseClock>().over);
}

#[test]
fn a_phase_of_zero_duration_is_over_before_its_first_step() {
    let loaded = sinterdem::load_pipeline(
        &common::project("tests/pipelines/small_die.ron"),
        &["phases.2.duration=0.0".to_string()],
    )
    .unwrap();
    let mut sim = sinterdem::Simulation::new(&loaded).unwrap();
    sim.begin_phase(2);
    assert!(sim.app.world().resource::<PhaseClock>().over);
}
