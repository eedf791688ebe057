//! Rotation and the Cundall–Strack tangential contact against closed forms: a sphere launched
//! along a frictional floor ends rolling at 5/7 of its speed after the sliding time
//! 2 v₀ / (7 μ g); a sphere pushed at its centre rolls (friction 2F/7) or slides (friction
//! μ m g) on either side of Coulomb's limit; an oblique collision with friction conserves the
//! angular momentum; and the pass with tangential forces gives the same bits on any thread count.

mod common;
use common::*;
use sinterdem::Simulation;
use sinterdem::components::{ExternalForce, ParticleIndex};
use sinterdem::config::parse_pipeline;
use sinterdem::math::Vec3;
use sinterdem::measure::moment_of_inertia;
use sinterdem::process::StepMode;
use std::path::Path;

const R: f64 = 1.0e-3;
const RHO: f64 = 5910.0;
const K: f64 = 1.0e5;
const G: f64 = 9.81;

fn mass() -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3)
}

/// The contact period of a sphere on the floor, s.
fn floor_period() -> f64 {
    2.0 * std::f64::consts::PI * (mass() / K).sqrt()
}

/// One sphere resting on a floor (at its static overlap m g / k) with velocity `vx` along x,
/// under gravity, with friction `mu` at the floor.
fn on_floor(mu: f64, vx: f64, duration: f64) -> Simulation {
    let z = R - mass() * G / K;
    let dt = floor_period() / 60.0;
    let text = format!(
        "Pipeline(name: \"floor\", material: Material(name: \"m\", density: {RHO}, \
         contact_stiffness: {K}, damping_ratio: 0.3, wall_friction: {mu}), \
         powder: Particles([(0.0, 0.0, {z:e}, {R}, {vx}, 0.0, 0.0)]), \
         container: Open(floor: true), \
         integrator: Integrator(time_step: Fixed({dt:e}), mass_scaling: 1.0), \
         phases: [Compaction(duration: {duration:e}, contact: \"kelvin_voigt\", gravity: Some({G}))])"
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    sim
}

#[test]
fn a_sphere_launched_along_a_frictional_floor_ends_rolling_at_five_sevenths_of_its_speed() {
    let v0 = 0.1;
    for mu in [0.2, 0.5] {
        let t_slide = 2.0 * v0 / (7.0 * mu * G);
        let mut sim = on_floor(mu, v0, 3.0 * t_slide);
        let dt = floor_period() / 60.0;
        let steps = (2.0 * t_slide / dt) as u64;
        let mut rolled_at = None;
        for k in 0..steps {
            sim.step(StepMode::Advance);
            let b = bodies(&sim);
            // slip of the contact point: v_x − r ω_y
            let slip = b.v[0].x - R * b.w[0].y;
            if rolled_at.is_none() && slip < 1e-3 * v0 {
                rolled_at = Some(k as f64 * dt);
            }
        }
        let b = bodies(&sim);
        let (v, w) = (b.v[0], b.w[0]);
        assert!(
            (v.x / v0 - 5.0 / 7.0).abs() < 2e-3,
            "μ = {mu}: rolls at {} v₀, not 5/7",
            v.x / v0
        );
        assert!(
            (R * w.y / v.x - 1.0).abs() < 2e-3,
            "μ = {mu}: ω r = {} v, not v (rolling without slipping)",
            R * w.y / v.x
        );
        let t = rolled_at.expect("the sphere stops sliding");
        assert!(
            (t / t_slide - 1.0).abs() < 0.02,
            "μ = {mu}: slides for {t:e} s, closed form {t_slide:e} s"
        );
    }
}

/// A sphere at rest on the floor pushed at its centre along x by `push` (N), with floor
/// friction μ = 0.3: its acceleration and angular acceleration over the first `duration`.
fn pushed(push: f64, duration: f64) -> (f64, f64) {
    let mu = 0.3;
    let mut sim = on_floor(mu, 0.0, 2.0 * duration);
    // let the normal contact settle
    let world = sim.app.world_mut();
    let e = world
        .query::<(bevy_ecs::entity::Entity, &ParticleIndex)>()
        .iter(world)
        .next()
        .unwrap()
        .0;
    world
        .entity_mut(e)
        .insert(ExternalForce(Vec3::new(push, 0.0, 0.0)));
    let dt = floor_period() / 60.0;
    let steps = (duration / dt) as u64;
    for _ in 0..steps {
        sim.step(StepMode::Advance);
    }
    let b = bodies(&sim);
    let t = steps as f64 * dt;
    (b.v[0].x / t, b.w[0].y / t)
}

#[test]
fn a_sphere_pushed_at_its_centre_rolls_below_the_coulomb_limit_and_slides_above_it() {
    let (m, mu) = (mass(), 0.3);
    let weight = m * G;
    let inertia = moment_of_inertia(m, R);
    // rolling needs a friction force 2F/7 ≤ μ m g: F ≤ 3.5 μ m g
    let below = 2.0 * mu * weight;
    let (a, alpha) = pushed(below, 20.0 * floor_period());
    let rolling = 5.0 * below / (7.0 * m);
    assert!(
        (a / rolling - 1.0).abs() < 0.02,
        "below the limit: a = {a:e}, rolling 5F/7m = {rolling:e}"
    );
    assert!(
        (alpha * R / a - 1.0).abs() < 0.02,
        "below the limit the sphere rolls: α r = {:e}, a = {a:e}",
        alpha * R
    );
    let above = 6.0 * mu * weight;
    let (a, alpha) = pushed(above, 20.0 * floor_period());
    let sliding = (above - mu * weight) / m;
    let spin = mu * weight * R / inertia;
    assert!(
        (a / sliding - 1.0).abs() < 0.02,
        "above the limit: a = {a:e}, sliding (F − μ m g)/m = {sliding:e}"
    );
    assert!(
        (alpha / spin - 1.0).abs() < 0.02,
        "above the limit the friction force is μ m g: α = {alpha:e}, μ m g r / I = {spin:e}"
    );
}

/// Two spheres colliding off-centre in open space with friction μ = 0.5 and rolling
/// resistance, one spinning.
fn oblique_pair(threads: usize) -> Simulation {
    let v = 0.2;
    let dt = floor_period() / 200.0;
    let text = format!(
        "Pipeline(name: \"pair\", material: Material(name: \"m\", density: {RHO}, \
         contact_stiffness: {K}, damping_ratio: 0.2, friction: 0.5, rolling_friction: 0.05), \
         powder: Particles([(-{x:e}, -{y:e}, 0.0, {R}, {v}, 0.0, 0.0, 0.0, 0.0, 30.0), \
                            ({x:e}, {y:e}, 0.0, {r2:e}, -{v}, 0.0, 0.01, 5.0, 0.0, 0.0)]), \
         container: Open, \
         integrator: Integrator(time_step: Fixed({dt:e}), mass_scaling: 3.0), \
         phases: [Compaction(duration: 1.0, contact: \"kelvin_voigt\")])",
        x = 0.8 * R,
        y = 0.5 * R,
        r2 = 0.8 * R,
    );
    let loaded = parse_pipeline(&text, Path::new("pair.ron"), &[]).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    let mut execution = sim.execution();
    execution.threads = Some(threads);
    sim.set_execution(execution);
    sim.begin_phase(0);
    sim
}

/// Total angular momentum about the origin, Σ m S (x × v) + I S ω, of the solver view.
fn angular_momentum(sim: &Simulation, s: f64) -> Vec3 {
    let b = bodies(sim);
    let mut l = Vec3::zeros();
    for k in 0..b.x.len() {
        l += b.x[k].cross(&b.v[k]) * (b.m[k] * s);
        l += b.w[k] * (moment_of_inertia(b.m[k], b.r[k]) * s);
    }
    l
}

#[test]
fn an_oblique_collision_with_friction_conserves_the_angular_momentum() {
    let mut sim = oblique_pair(1);
    let s = 3.0;
    let before = angular_momentum(&sim, s);
    let scale = mass() * s * 0.2 * R;
    let spins = bodies(&sim).w.clone();
    for _ in 0..1500 {
        sim.step(StepMode::Advance);
    }
    let changed = bodies(&sim)
        .w
        .iter()
        .zip(&spins)
        .any(|(w, w0)| (w - w0).norm() > 1.0);
    assert!(changed, "friction changes the spins");
    let after = angular_momentum(&sim, s);
    assert!(
        (after - before).norm() < 1e-12 * scale,
        "L changed by {:e} (scale {scale:e})",
        (after - before).norm()
    );
}

/// Positions, velocities, spins, forces, torques and the specimen stress, as bits, of the
/// 10 000-sphere benchmark packing
/// with friction μ = 0.3 and rolling resistance after `steps` steps on `threads` workers.
fn frictional_packing(threads: usize, steps: usize) -> Vec<u64> {
    let overrides = [
        "material.friction=0.3".to_string(),
        "material.rolling_friction=0.02".to_string(),
    ];
    let path = project("pipelines/bench_dense_10000.ron");
    let loaded = sinterdem::config::load_pipeline(&path, &overrides).unwrap();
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
        // the stresses too: an evaluation reads every pair's whole force
        let stress = sim.evaluate().stress;
        assert!(stress.norm() > 0.0, "the packing carries a stress");
        let b = bodies(&sim);
        assert!(b.w.iter().any(|w| w.norm() > 0.0), "the particles spin");
        b.x.iter()
            .chain(&b.v)
            .chain(&b.w)
            .chain(&b.f)
            .chain(&b.t)
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .chain(stress.iter().map(|s| s.to_bits()))
            .collect()
    })
}

#[test]
fn the_pass_with_tangential_forces_gives_the_same_bits_on_one_two_or_four_threads() {
    let one = frictional_packing(1, 120);
    for threads in [2, 4] {
        assert!(
            one == frictional_packing(threads, 120),
            "the states differ between 1 and {threads} threads"
        );
    }
}

#[test]
fn without_friction_the_spins_of_the_particles_stay_as_they_were() {
    let text = format!(
        "Pipeline(name: \"pair\", material: Material(name: \"m\", density: {RHO}, \
         contact_stiffness: {K}, damping_ratio: 0.2), \
         powder: Particles([(-{R}, -{y:e}, 0.0, {R}, 0.2, 0.0, 0.0, 0.0, 0.0, 30.0), \
                            ({R}, {y:e}, 0.0, {R}, -0.2, 0.0, 0.0, 5.0, 0.0, 0.0)]), \
         container: Open, \
         integrator: Integrator(time_step: Fixed(1e-6), mass_scaling: 1.0), \
         phases: [Compaction(duration: 1.0, contact: \"kelvin_voigt\")])",
        y = 0.5 * R,
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    for _ in 0..300 {
        sim.step(StepMode::Advance);
    }
    let b = bodies(&sim);
    let mut spins: Vec<Vec3> = b.w.clone();
    spins.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    assert_eq!(spins, [Vec3::new(5.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 30.0)]);
    assert!(b.t.is_empty(), "no torques are computed without friction");
}

#[test]
fn a_neighbour_rebuild_keeps_the_tangential_springs_of_the_pairs_that_survive() {
    use sinterdem::neighbour::{ContactList, VerletList};
    let r = vec![1e-5; 4];
    let m = vec![1e-11; 4];
    let mut x = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.9e-5, 0.0, 0.0),
        Vec3::new(0.0, 1.9e-5, 0.0),
        Vec3::new(0.0, 0.0, 1.9e-5),
    ];
    let mut verlet = VerletList::new(2e-6);
    let mut contacts = ContactList::default();
    verlet.rebuild(&x, &r, &m, None, &mut contacts, true, 1);
    let before = contacts.pairs.clone();
    contacts.tangential = (0..before.len())
        .map(|k| Vec3::new(k as f64 + 1.0, 0.0, 0.0))
        .collect();
    // particle 3 leaves; a new particle 2–3 pair cannot form, the others stay
    x[3] = Vec3::new(0.0, 0.0, 1e-3);
    verlet.rebuild(&x, &r, &m, None, &mut contacts, true, 1);
    assert_eq!(contacts.tangential.len(), contacts.pairs.len());
    for (p, pair) in contacts.pairs.iter().enumerate() {
        let k = before
            .iter()
            .position(|q| q == pair)
            .expect("only old pairs remain");
        assert_eq!(contacts.tangential[p].x, k as f64 + 1.0, "pair {pair:?}");
    }
    assert!(
        contacts.pairs.len() < before.len(),
        "the pairs of particle 3 are gone"
    );
}
