//! Macroscopic stresses by two-level averaging (eq. 19–26): the particle stress of a sphere
//! under known forces, eq. 24 against eq. 25, and an isotropically compressed periodic packing.

mod common;
use common::*;
use sinterdem::Simulation;
use sinterdem::measure::Sample;
use sinterdem::process::StepMode;

fn sample(sim: &mut Simulation) -> Sample {
    sim.evaluate()
}

fn rel_diff(a: &sinterdem::math::Mat3, b: &sinterdem::math::Mat3) -> f64 {
    (a - b).norm() / a.norm().max(b.norm())
}

#[test]
fn particle_stress_of_a_sphere_under_known_forces_equals_the_hand_computed_tensor() {
    let (r, u): (f64, f64) = (1.0e-5, 1.0e-7);
    let d = 2.0 * r - u;
    let text = format!(
        "Pipeline(name: \"loaded\", material: {}, \
         powder: Particles([(0.0, 0.0, 0.0, {r:e}), ({d:e}, 0.0, 0.0, {r:e}), (-{d:e}, 0.0, 0.0, {r:e})]), \
         container: Open, integrator: Integrator(time_step: Auto(safety: 0.1), mass_scaling: 1.0), \
         phases: [Compaction(duration: 0.0)])",
        material(0.1)
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    sim.step(StepMode::Evaluate);
    let world = sim.app.world_mut();
    let mut q = world.query::<(
        &sinterdem::components::ParticleIndex,
        &sinterdem::components::ParticleStress,
    )>();
    let centre = q.iter(world).find(|(i, _)| i.0 == 0).unwrap().1.0;
    // by hand: two contacts, s = ±(r − u/2) x̂, F = ∓ k u x̂ on the centre sphere
    let f = 1.0e5 * u;
    let vp = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let expected_xx = -2.0 * (r - u / 2.0) * f / vp;
    assert!(
        (centre[(0, 0)] / expected_xx - 1.0).abs() < 1e-12,
        "{} vs {expected_xx}",
        centre[(0, 0)]
    );
    for (i, j) in [(0, 1), (0, 2), (1, 1), (1, 2), (2, 2), (1, 0)] {
        assert_eq!(centre[(i, j)], 0.0);
    }
}

#[test]
fn both_averages_agree_to_round_off_in_a_die() {
    let loaded = sinterdem::config::load_pipeline(
        &common::project("tests/pipelines/small_die.ron"),
        &["phases.1.duration=5.0".to_string()],
    )
    .unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    let summary = sim.run(&mut ()).unwrap();
    for s in summary.samples.iter().filter(|s| s.contacts > 0) {
        assert!(
            rel_diff(&s.stress, &s.stress_by_particles) < 1e-12,
            "t = {}",
            s.time
        );
    }
}

fn dense_periodic(zeta: f64, duration: f64) -> Simulation {
    let first = std::fs::read_to_string(common::project("bench/data/dense_1751.csv")).unwrap();
    let side = sinterdem::powder::periodic_side(&first).expect("the packing states its box");
    let text = format!(
        "Pipeline(name: \"dense\", material: Material(name: \"bench\", density: 5910.0, contact_stiffness: 1.0e4, \
           damping_ratio: {zeta}), \
         powder: File(\"{}\"), container: PeriodicBox(size: ({side:e}, {side:e}, {side:e})), \
         integrator: Integrator(time_step: Fixed(3.0e-9), mass_scaling: 1.0), \
         phases: [Compaction(duration: {duration:e})])",
        common::project("bench/data/dense_1751.csv").display()
    );
    sim_from(&text)
}

#[test]
fn both_averages_agree_to_round_off_in_a_periodic_box() {
    let mut sim = dense_periodic(0.2, 3.0e-7);
    sim.begin_phase(0);
    for _ in 0..100 {
        sim.step(StepMode::Advance);
    }
    let s = sample(&mut sim);
    assert!(s.contacts > 1000);
    assert!(rel_diff(&s.stress, &s.stress_by_particles) < 1e-12);
}

#[test]
fn isotropically_compressed_periodic_packing_carries_a_hydrostatic_stress() {
    let mut sim = dense_periodic(0.7, 3.0e-5);
    sim.begin_phase(0);
    for _ in 0..sim.plans[0].steps {
        sim.step(StepMode::Advance);
    }
    let s = sample(&mut sim);
    let p = -s.stress.trace() / 3.0;
    assert!(p > 0.0, "the packing should be in compression");
    for i in 0..3 {
        for j in 0..3 {
            let expected = if i == j { -p } else { 0.0 };
            assert!(
                (s.stress[(i, j)] - expected).abs() <= 0.03 * p,
                "σ[{i}{j}] = {} vs {expected}",
                s.stress[(i, j)]
            );
        }
    }
    assert!(
        s.kinetic_energy < 1e-3 * s.elastic_energy,
        "not at rest: {} vs {}",
        s.kinetic_energy,
        s.elastic_energy
    );
}

#[test]
fn periodic_contacts_across_the_box_faces_match_the_same_pair_inside() {
    let (r, l): (f64, f64) = (1.0e-5, 1.0e-4);
    let text = format!(
        "Pipeline(name: \"faces\", material: {}, \
         powder: Particles([(0.4e-5, 2.0e-5, 2.0e-5, {r:e}), ({a:e}, 2.0e-5, 2.0e-5, {r:e}), \
                            (5.0e-5, 7.0e-5, 7.0e-5, {r:e}), ({b:e}, 7.0e-5, 7.0e-5, {r:e})]), \
         container: PeriodicBox(size: ({l:e}, {l:e}, {l:e})), \
         integrator: Integrator(time_step: Auto(safety: 0.1), mass_scaling: 1.0), \
         phases: [Compaction(duration: 0.0)])",
        material(0.1),
        a = l - 1.4e-5,
        b = 5.0e-5 - 1.8e-5,
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    sim.step(StepMode::Evaluate);
    let b = bodies(&sim);
    assert!(b.f[0].x > 0.0);
    assert!(
        (b.f[0] - b.f[2]).norm() <= 1e-9 * b.f[2].norm(),
        "{:?} vs {:?}",
        b.f[0],
        b.f[2]
    );
    assert!((b.f[1] - b.f[3]).norm() <= 1e-9 * b.f[3].norm());
}

fn assert_fields_average_back(s: &Sample, volume: f64) {
    for (name, cells) in [("layers", &s.fields.layers), ("rings", &s.fields.rings)] {
        if cells.is_empty() {
            continue;
        }
        let mut sum = sinterdem::math::Mat3::zeros();
        let mut dens = 0.0;
        let mut v = 0.0;
        for c in cells.iter() {
            sum += c.stress * c.volume;
            dens += c.relative_density * c.volume;
            v += c.volume;
        }
        assert!(
            (v / volume - 1.0).abs() < 1e-12,
            "{name}: cells cover {v} of {volume}"
        );
        assert!(
            rel_diff(&(sum / v), &s.stress_by_particles) < 1e-12,
            "{name}: stress"
        );
        assert!(
            (dens / v / s.relative_density - 1.0).abs() < 1e-12,
            "{name}: density"
        );
    }
}

#[test]
fn layer_and_ring_fields_average_back_to_the_specimen_value() {
    let loaded = sinterdem::config::load_pipeline(
        &common::project("tests/pipelines/small_die.ron"),
        &[
            "phases.1.duration=5.0".to_string(),
            "record.layers=5".into(),
            "record.rings=3".into(),
        ],
    )
    .unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    let summary = sim.run(&mut ()).unwrap();
    let s = summary.samples.last().unwrap();
    assert_eq!((s.fields.layers.len(), s.fields.rings.len()), (5, 3));
    let volume = std::f64::consts::PI * 50e-6 * 50e-6 * s.height;
    assert_fields_average_back(s, volume);
    // under load every layer is in compression
    let loaded_sample = summary
        .samples
        .iter()
        .rfind(|x| x.phase.name() == "compaction")
        .unwrap();
    assert!(loaded_sample.fields.layers.iter().all(|c| c.axial() < 0.0));

    let mut sim = dense_periodic(0.2, 3.0e-7);
    sim.begin_phase(0);
    for _ in 0..50 {
        sim.step(StepMode::Advance);
    }
    let s = sample(&mut sim);
    assert_eq!(s.fields.rings.len(), 0);
    let side: f64 = 1.7572972244499024e-4;
    assert_fields_average_back(&s, side.powi(3));
}
