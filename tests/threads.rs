//! Determinism across thread counts: the parallel force loop gives bitwise the same state as
//! the serial one (benchmark packing of 10000 particles: ten force-loop blocks, many pairs across
//! them; of 1751 particles: one block, which two threads share).

mod common;

use sinterdem::Simulation;
use sinterdem::config::load_pipeline;
use sinterdem::forces::SolverBodies;
use sinterdem::process::StepMode;

fn state_after(threads: usize, steps: usize) -> Vec<u64> {
    state_of("pipelines/bench_dense_10000.ron", threads, steps)
}

/// `f` of a simulation of `pipeline` in its first phase, after `steps` advancing steps, on a
/// pool of `threads` workers.
fn after_steps<T: Send>(
    pipeline: &str,
    threads: usize,
    steps: usize,
    f: impl FnOnce(&mut Simulation) -> T + Send,
) -> T {
    let loaded = load_pipeline(&common::project(pipeline), &[]).unwrap();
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
        f(&mut sim)
    })
}

/// Positions, velocities and forces of `pipeline`'s first phase after `steps` steps and an
/// evaluation, as bits.
fn state_of(pipeline: &str, threads: usize, steps: usize) -> Vec<u64> {
    after_steps(pipeline, threads, steps, |sim| {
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
fn one_two_or_four_threads_give_bitwise_identical_states() {
    // two threads each keep their side of a split that moves with their times every 64 steps
    // (`forces::owned_halves`); four halve the run of blocks
    let one = state_after(1, 150);
    for threads in [2, 4] {
        let more = state_after(threads, 150);
        assert_eq!(one.len(), more.len());
        assert!(
            one == more,
            "the states differ between 1 and {threads} threads"
        );
    }
}

#[test]
fn two_or_four_threads_sharing_the_single_block_of_1751_particles_give_the_one_thread_state() {
    // one force-loop block, which two threads share (pairs, integration in halves; the split
    // of the pairs moves with the two tasks' times every 64 steps); with four, the other two
    // poll, and on a 2-core machine the threads outnumber the cores
    let one = state_of("pipelines/bench_dense_1751.ron", 1, 300);
    assert_eq!(one.len(), 9 * 1751);
    for threads in [2, 4] {
        let more = state_of("pipelines/bench_dense_1751.ron", threads, 300);
        assert!(
            one == more,
            "the states differ between 1 and {threads} threads"
        );
    }
}

/// Record the benchmark packing's first 200 steps (a sample every 20) with `threads` workers.
fn recordings_with(threads: usize) -> (Vec<u8>, Vec<u8>) {
    let out = common::Scratch::new(&format!("threads-{threads}"));
    let path = common::project("pipelines/bench_dense_10000.ron");
    let mut overrides = vec![
        "phases.0.duration=6.0e-7".to_string(),
        "record.every=6.0e-8".to_string(),
        "record.particles_every=3.0e-7".to_string(),
        "record.csv=true".to_string(),
    ];
    if cfg!(feature = "mcap") {
        overrides.push("record.mcap=true".to_string());
    }
    let loaded = load_pipeline(&path, &overrides).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let opts = sinterdem::run::RunOptions {
            out_dir: out.to_path_buf(),
            quiet: true,
            ..Default::default()
        };
        sinterdem::run::run_pipeline(&loaded, &opts, &mut ()).unwrap();
    });
    let read =
        |ext: &str| std::fs::read(out.join(format!("bench_dense_10000.{ext}"))).unwrap_or_default();
    (read("csv"), read("mcap"))
}

#[test]
fn one_and_two_threads_and_two_runs_give_identical_recordings() {
    let one = recordings_with(1);
    let two = recordings_with(2);
    assert!(one.0.len() > 1000, "the CSV holds samples");
    assert!(
        one.0 == two.0,
        "/process (CSV) differs between 1 and 2 threads"
    );
    assert!(one.1 == two.1, "the MCAP differs between 1 and 2 threads");
    let again = recordings_with(1);
    assert!(one == again, "two runs of the same pipeline differ");
}

/// The particle that one step reports non-finite, with `threads` workers, after the positions
/// of particles `bad` of the benchmark packing (warmed up for 20 steps) are made NaN; and the
/// lowest of `bad` and of their candidate partners (a NaN position reaches only the forces of
/// its pairs, and so those partners' positions).
fn reported_non_finite(threads: usize, bad: &[usize]) -> (Option<usize>, usize) {
    after_steps("pipelines/bench_dense_10000.ron", threads, 20, |sim| {
        let pairs = &sim
            .app
            .world()
            .resource::<sinterdem::neighbour::ContactList>()
            .pairs;
        let reached = pairs
            .iter()
            .filter(|&&(i, j)| bad.contains(&(i as usize)) || bad.contains(&(j as usize)))
            .map(|&(i, _)| i as usize)
            .chain(bad.iter().copied())
            .min()
            .unwrap();
        let mut bodies = sim.app.world_mut().resource_mut::<SolverBodies>();
        for &i in bad {
            bodies.x[i] = sinterdem::math::Vec3::repeat(f64::NAN);
        }
        sim.step(StepMode::Advance);
        let reported = sim
            .app
            .world()
            .resource::<sinterdem::step::StepTally>()
            .non_finite;
        (reported, reached)
    })
}

#[test]
fn two_threads_report_the_lowest_non_finite_particle_although_the_ghosts_move_first() {
    // the second thread updates the first's ghosts (`SplitRows::ghosts`) before the particles
    // between them: a NaN in a ghost run above a gap, and one in the gap
    let (row, ghosts) = after_steps("pipelines/bench_dense_10000.ron", 2, 1, |sim| {
        let split = &sim
            .app
            .world()
            .resource::<sinterdem::neighbour::ContactList>()
            .blocks
            .split;
        (split.row, split.ghosts.clone())
    });
    assert!(
        ghosts.len() >= 2,
        "the split layer and the wrap: {ghosts:?}"
    );
    let last = ghosts[ghosts.len() - 1];
    let (ghost, gap) = (last.0 as usize + 1, ghosts[ghosts.len() - 2].1 as usize + 1);
    assert!(row < gap && gap < last.0 as usize);
    let first_ghost = ghosts[0].0 as usize + 1;
    for bad in [[ghost, gap], [gap, ghost], [first_ghost, gap]] {
        let (one, reached) = reported_non_finite(1, &bad);
        let lowest = bad[0].min(bad[1]);
        assert!(
            one.is_some_and(|i| reached <= i && i <= lowest),
            "one thread: {one:?} for NaN at {bad:?} (their pairs reach down to {reached})"
        );
        assert_eq!(reported_non_finite(2, &bad).0, one, "NaN at {bad:?}");
    }
}
