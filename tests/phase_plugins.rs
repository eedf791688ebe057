//! Phases are plugins: entering a phase's state runs its set-up, and each phase ends through
//! its own condition in the `PhaseCheck` schedule.

mod common;
use bevy_state::prelude::State;
use sinterdem::phases::filling::FillingState;
use sinterdem::phases::{PhaseCheck, PhaseClock, ProcessPhase};

fn small_die() -> sinterdem::Simulation {
    common::test_sim("small_die.ron", &[])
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
    let mut sim = common::test_sim("small_die.ron", &["phases.2.duration=0.0"]);
    sim.begin_phase(2);
    assert!(sim.app.world().resource::<PhaseClock>().over);
}

#[test]
fn every_stage_reads_one_set_of_step_parameters_built_from_the_phases_plan_and_the_execution() {
    use sinterdem::forces::PairKernel;
    use sinterdem::params::{Execution, StepParams};
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = small_die();
        sim.set_execution(Execution {
            kernel: Some(PairKernel::Scalar),
            threads: Some(1),
        });
        sim.begin_phase(1);
        let p = *sim.app.world().resource::<StepParams>();
        let plan = &sim.plans[1];
        assert_eq!(p.dt, plan.dt);
        assert_eq!(p.mass_scaling, plan.mass_scaling);
        assert_eq!(p.sqrt_mass_scaling(), plan.mass_scaling.sqrt());
        assert_eq!(p.gravity, None);
        assert_eq!((p.kernel, p.threads), (PairKernel::Scalar, 1));
        // a cold die never sinters and no contact has a neck: no history is kept
        assert!(!p.history);
        // the pool's threads unless limited
        sim.set_execution(Execution::default());
        let p = *sim.app.world().resource::<StepParams>();
        assert_eq!(p.threads, 2);
        assert_eq!(p.kernel, PairKernel::fastest());
    });
}
