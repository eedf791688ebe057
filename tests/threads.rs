//! Determinism across thread counts: the parallel force loop gives bitwise the same state as
//! the serial one (benchmark packing of 10000 particles, enough pairs for parallel tasks).

use sinterdem::Simulation;
use sinterdem::config::load_pipeline;
use sinterdem::forces::SolverBodies;
use sinterdem::process::StepMode;
use std::path::Path;

fn state_after(threads: usize, steps: usize) -> Vec<u64> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/bench_dense_10000.ron");
    let loaded = load_pipeline(&path, &[]).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new(&loaded).unwrap();
        sim.begin_phase(0);
        for _ in 0..steps {
            sim.step(StepMode::Advance);
        }
        sim.step(StepMode::Evaluate);
        let b = sim.app.world().resource::<SolverBodies>();
        b.x.iter()
            .chain(&b.v)
            .chain(&b.f)
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .collect()
    })
}

#[test]
fn one_and_two_threads_give_bitwise_identical_states() {
    let one = state_after(1, 150);
    let two = state_after(2, 150);
    assert_eq!(one.len(), two.len());
    assert!(one == two, "the states differ between 1 and 2 threads");
}
