//! A scene that never sinters runs without the contacts' history (`StepParams::history`): the same
//! motion bit for bit as with it, and nothing written to the history; a pipeline that reaches
//! the sintering onset keeps the history from its first phase.

mod common;

use sinterdem::Simulation;
use sinterdem::config::{LoadedPipeline, load_pipeline};
use sinterdem::contact::ContactState;
use sinterdem::forces::SolverBodies;
use sinterdem::neighbour::ContactList;
use sinterdem::params::StepParams;
use sinterdem::process::StepMode;

fn policy(sim: &Simulation) -> bool {
    sim.app.world().resource::<StepParams>().history
}

/// Phase 0 of `loaded` for `steps` steps, the history policy overridden by `force` if given,
/// then an evaluation: the positions, velocities and forces (bits) and the contact list.
fn advance(loaded: &LoadedPipeline, steps: u64, force: Option<bool>) -> (Vec<u64>, ContactList) {
    let mut sim = Simulation::new(loaded).unwrap();
    sim.begin_phase(0);
    if let Some(commit) = force {
        sim.app.world_mut().resource_mut::<StepParams>().history = commit;
    }
    sim.advance(steps);
    sim.step(StepMode::Evaluate);
    let world = sim.app.world();
    let b = world.resource::<SolverBodies>();
    let bits =
        b.x.iter()
            .chain(&b.v)
            .chain(&b.f)
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .collect();
    (bits, world.resource::<ContactList>().clone())
}

#[test]
fn a_periodic_compaction_that_never_sinters_moves_exactly_as_with_the_history_and_writes_none() {
    let loaded = load_pipeline(&common::project("pipelines/bench_dense_1751.ron"), &[]).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    assert!(!policy(&sim), "the compaction law alone needs no history");
    let (skipped, without) = advance(&loaded, 300, None);
    let (kept, with) = advance(&loaded, 300, Some(true));
    assert!(skipped == kept, "the motion differs without the history");
    assert!(
        with.state.iter().filter(|s| s.touching).count() > 5000,
        "with the history the touching contacts are marked"
    );
    assert!(
        without.state.iter().all(|s| *s == ContactState::default()),
        "without it nothing is written"
    );
    // the evaluation's pair forces are the same too (the stress reads them)
    let bits = |c: &ContactList| c.force.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
    assert!(
        bits(&without) == bits(&with),
        "the evaluated pair forces differ"
    );
}

#[test]
fn a_pipeline_that_reaches_the_sintering_onset_keeps_the_history_from_its_first_phase() {
    let nial = sinterdem::config::default_pipeline(&[]).unwrap();
    let mut sim = Simulation::new(&nial).unwrap();
    sim.begin_phase(0);
    assert!(
        policy(&sim),
        "NiAl heats to sintering later: the history is kept"
    );
    // the same cold compaction with a forced sintering law in a later phase keeps it too
    let cold = common::project("pipelines/cold_compaction.ron");
    let loaded = load_pipeline(&cold, &[]).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    assert!(!policy(&sim), "a cold compaction needs no history");
    let last = loaded.pipeline.phases.len() - 1;
    let forced = format!("phases.{last}.contact=\"sintering\"");
    let loaded = load_pipeline(&cold, &[forced]).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    assert!(policy(&sim), "a later phase forces the sintering law");
}
