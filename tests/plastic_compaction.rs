//! The compaction law with Walton & Braun's plasticity against its closed forms: two spheres
//! pressed together by a force F (raised slowly) settle at the loading branch's overlap `F / (k_n (1 − p))`;
//! unloaded to F/2 they settle on the stiffer unloading branch, at `p u_max + F / (2 k_n)`;
//! without plasticity both are the elastic `F / k_n`.

mod common;
use common::*;
use sinterdem::components::{ExternalForce, Position};
use sinterdem::math::Vec3;
use sinterdem::process::StepMode;

const R: f64 = 1.0e-5;
const K: f64 = 1.0e5;

/// Overlaps after settling under `f1`, then under `f2` (N), with plastic fraction `p`.
fn settle(p: f64, f1: f64, f2: f64) -> (f64, f64) {
    let text = format!(
        "Pipeline(name: \"plastic\", material: Material(name: \"m\", density: 5910.0, \
         contact_stiffness: {K}, damping_ratio: 0.5, plasticity: {p}), \
         powder: Particles([(-{R}, 0.0, 0.0, {R}), ({R}, 0.0, 0.0, {R})]), container: Open, \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0), \
         phases: [Compaction(duration: 1.0, contact: \"kelvin_voigt\")])"
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let push = |sim: &mut sinterdem::Simulation, f: f64| {
        let world = sim.app.world_mut();
        let ents: Vec<_> = world
            .query::<(bevy_ecs::entity::Entity, &Position)>()
            .iter(world)
            .map(|(e, x)| (e, x.0.x))
            .collect();
        for (e, x) in ents {
            // towards the other sphere
            let sign = if x < 0.0 { 1.0 } else { -1.0 };
            world
                .entity_mut(e)
                .insert(ExternalForce(Vec3::new(sign * f, 0.0, 0.0)));
        }
    };
    let overlap = |sim: &sinterdem::Simulation| {
        let b = bodies(sim);
        2.0 * R - (b.x[1] - b.x[0]).norm()
    };
    // loaded quasi-statically: in 100 increments, each settled (an overshoot would raise the
    // largest overlap above the static one)
    for k in 1..=100 {
        push(&mut sim, f1 * k as f64 / 100.0);
        sim.advance(400);
    }
    sim.advance(20_000);
    let u1 = overlap(&sim);
    // and unloaded as slowly
    for k in 1..=100 {
        push(&mut sim, f1 + (f2 - f1) * k as f64 / 100.0);
        sim.advance(400);
    }
    sim.advance(20_000);
    sim.step(StepMode::Evaluate);
    (u1, overlap(&sim))
}

#[test]
fn a_plastic_contact_loads_on_the_soft_branch_and_unloads_on_the_stiff_one() {
    let (p, f) = (0.4, 1e-3);
    let (loaded, unloaded) = settle(p, f, 0.5 * f);
    let u_max = f / (K * (1.0 - p));
    assert!(
        (loaded / u_max - 1.0).abs() < 1e-3,
        "loaded {loaded:e}, closed form {u_max:e}"
    );
    let back = p * u_max + 0.5 * f / K;
    assert!(
        (unloaded / back - 1.0).abs() < 1e-3,
        "unloaded {unloaded:e}, closed form {back:e}"
    );
    // nearly released: p of the largest overlap stays, a permanent one
    let (_, released) = settle(p, f, 0.05 * f);
    let kept = p * u_max + 0.05 * f / K;
    assert!(
        (released / kept - 1.0).abs() < 1e-3,
        "released to {released:e}, closed form {kept:e}"
    );
}

#[test]
fn without_plasticity_loading_and_unloading_follow_the_same_elastic_spring() {
    let f = 1e-3;
    let (loaded, unloaded) = settle(0.0, f, 0.5 * f);
    assert!((loaded / (f / K) - 1.0).abs() < 1e-6);
    assert!((unloaded / (0.5 * f / K) - 1.0).abs() < 1e-6);
}
