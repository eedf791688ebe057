//! The force loop's fixed blocks: with several blocks (pairs across blocks summed in a second
//! pass), every particle's force is the plain sum of its pairs' forces.

mod common;

use sinterdem::Simulation;
use sinterdem::config::load_pipeline;
use sinterdem::forces::SolverBodies;
use sinterdem::math::Vec3;
use sinterdem::neighbour::{ContactList, PeriodicSpace, Space};
use sinterdem::process::StepMode;

/// Forces of the pairs (from the normal forces the loop found) summed pair by pair, at `x`.
fn plain_sum(x: &[Vec3], contacts: &ContactList, space: &PeriodicSpace) -> (Vec<Vec3>, usize) {
    let mut f = vec![Vec3::zeros(); x.len()];
    let mut touching = 0;
    for (&(i, j), &fk) in contacts.pairs.iter().zip(&contacts.force) {
        let (i, j) = (i as usize, j as usize);
        if fk == 0.0 {
            continue;
        }
        touching += 1;
        let d = space.delta(&x[i], &x[j]);
        let fv = d * (fk / d.norm());
        f[i] -= fv;
        f[j] += fv;
    }
    (f, touching)
}

fn assert_close(loop_f: &[Vec3], plain: &[Vec3]) {
    let scale = plain.iter().map(|v| v.norm()).fold(0.0, f64::max);
    for (p, (a, b)) in loop_f.iter().zip(plain).enumerate() {
        assert!(
            (a - b).norm() <= 1e-9 * scale,
            "particle {p}: loop {a:?}, plain sum {b:?}"
        );
    }
}

#[test]
fn blocked_force_loop_sums_every_pair_once_across_blocks() {
    let path = common::project("pipelines/bench_dense_10000.ron");
    let loaded = load_pipeline(&path, &[]).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    let side = sinterdem::powder::periodic_side(
        &std::fs::read_to_string(common::project("bench/data/dense_10000.csv")).unwrap(),
    )
    .unwrap();
    let space = PeriodicSpace::new(Vec3::repeat(side));
    // an evaluating step adds the cross pairs in the force loop
    sim.step(StepMode::Evaluate);
    let world = sim.app.world();
    let bodies = world.resource::<SolverBodies>();
    let contacts = world.resource::<ContactList>();
    assert!(contacts.blocks.pair_start.len() > 2, "several blocks");
    assert!(
        !contacts.blocks.cross_force.is_empty(),
        "pairs across blocks"
    );
    let (plain, touching) = plain_sum(&bodies.x, contacts, &space);
    assert!(touching > 10_000, "a dense packing: {touching} contacts");
    assert_close(&bodies.f, &plain);
    // an advancing step leaves them to the integration, which must add them before it moves
    // the particles: the step's forces are again the plain sum at the step's start
    let start = bodies.x.clone();
    sim.step(StepMode::Advance);
    let world = sim.app.world();
    let bodies = world.resource::<SolverBodies>();
    let contacts = world.resource::<ContactList>();
    assert!(
        !contacts.blocks.pending,
        "the integration added the cross pairs"
    );
    let (plain, _) = plain_sum(&start, contacts, &space);
    assert_close(&bodies.f, &plain);
}
