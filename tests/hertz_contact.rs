//! The Hertz–Mindlin contact against Hertz theory: two equal elastic spheres colliding head-on
//! touch for `t_c = 2 (δ_max / v) ∫₀¹ dx / √(1 − x^{5/2})` and peak at
//! `F_max = 4/3 E* √R* δ_max^{3/2}`, `δ_max = (15 m* v² / (16 E* √R*))^{2/5}` (Johnson 1985,
//! §11.4, with v the approach speed); with damping the rebound is slower.

mod common;
use common::*;
use sinterdem::process::StepMode;

const R: f64 = 1.0e-4;
const RHO: f64 = 5910.0;
const E: f64 = 2.0e8;
const NU: f64 = 0.3;
const V: f64 = 0.1;

/// Closed-form (duration, peak force) of the elastic collision.
fn hertz() -> (f64, f64) {
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let (m_star, r_star) = (m / 2.0, R / 2.0);
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let delta = (15.0 * m_star * V * V / (16.0 * e_star * r_star.sqrt())).powf(0.4);
    // ∫₀¹ dx / √(1 − x^{5/2}) by the substitution x = 1 − y², which removes the end singularity
    let k = 200_000;
    let mut integral = 0.0;
    for i in 0..k {
        let y = (i as f64 + 0.5) / k as f64;
        let x: f64 = 1.0 - y * y;
        integral += 2.0 * y / (1.0 - x.powf(2.5)).sqrt() / k as f64;
    }
    let duration = 2.0 * delta / V * integral;
    let peak = 4.0 / 3.0 * e_star * r_star.sqrt() * delta.powf(1.5);
    (duration, peak)
}

/// Collide with damping ratio `zeta`: (duration, peak force, restitution).
fn collide(zeta: f64) -> (f64, f64, f64) {
    let (t_c, _) = hertz();
    let dt = t_c / 4000.0;
    let text = format!(
        "Pipeline(name: \"hertz\", material: Material(name: \"m\", density: {RHO}, \
         contact_stiffness: 1.0e5, damping_ratio: {zeta}, youngs_modulus: {E:e}, poisson_ratio: {NU}), \
         powder: Particles([(-{R}, 0.0, 0.0, {R}, {h}, 0.0, 0.0), ({R}, 0.0, 0.0, {R}, -{h}, 0.0, 0.0)]), \
         container: Open, integrator: Integrator(time_step: Fixed({dt:e}), mass_scaling: 1.0), \
         phases: [Compaction(duration: {d:e}, contact: \"hertz_mindlin\")])",
        h = V / 2.0,
        d = 2.0 * t_c,
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let (mut touching, mut peak) = (0u64, 0.0f64);
    for _ in 0..(1.5 * t_c / dt) as u64 {
        sim.step(StepMode::Advance);
        sim.step(StepMode::Evaluate);
        let f = contacts(&sim).force.first().copied().unwrap_or(0.0);
        if f > 0.0 {
            touching += 1;
        }
        peak = peak.max(f);
    }
    let b = bodies(&sim);
    let v_rel = (b.v[1] - b.v[0]).x.abs();
    (touching as f64 * dt, peak, v_rel / V)
}

#[test]
fn an_elastic_hertz_collision_lasts_and_peaks_as_hertz_theory_says() {
    let (t_c, f_max) = hertz();
    let (t, f, e) = collide(0.0);
    assert!(
        (t / t_c - 1.0).abs() < 2e-3,
        "duration {t:e} s, Hertz {t_c:e} s"
    );
    assert!(
        (f / f_max - 1.0).abs() < 1e-3,
        "peak {f:e} N, Hertz {f_max:e} N"
    );
    assert!(
        (e - 1.0).abs() < 1e-3,
        "an elastic collision rebounds at {e} of the speed"
    );
}

#[test]
fn a_damped_hertz_collision_rebounds_slower_the_more_it_is_damped() {
    let (_, _, e1) = collide(0.1);
    let (_, _, e2) = collide(0.3);
    assert!(
        e1 < 0.95 && e2 < e1 && e2 > 0.2,
        "restitution {e1} at ζ = 0.1, {e2} at ζ = 0.3"
    );
}

#[test]
fn a_hertzian_maxwell_spring_has_the_hertz_stiffness_of_the_contact() {
    use sinterdem::contact::sintering::Sintering;
    use sinterdem::contact::{ContactLaw, ContactState, LawContext, PairGeometry};
    let text = format!(
        "Pipeline(name: \"h\", material: Material(name: \"m\", density: {RHO}, \
         contact_stiffness: 1.0e5, damping_ratio: 0.1, youngs_modulus: {E:e}, poisson_ratio: {NU}, \
         hertzian_sintering: true), powder: Particles([(0.0, 0.0, 0.0, {R})]), container: Open, \
         integrator: Integrator(time_step: Fixed(1e-9), mass_scaling: 1.0), \
         phases: [Sintering(duration: 1.0)])"
    );
    let loaded =
        sinterdem::config::parse_pipeline(&text, std::path::Path::new("h.ron"), &[]).unwrap();
    let law = Sintering::new(&LawContext {
        material: &loaded.pipeline.materials()[0],
        temperature: 1673.15,
    });
    let (r_star, u) = (R / 2.0, 1e-7);
    let g = PairGeometry {
        overlap: u,
        approach_rate: 0.0,
        r_star,
        r_min: R,
        sqrt_reduced_mass: 1e-6,
        dt: 1e-9,
    };
    // a bonded neck is the elastic spring alone: F = k (u − u_0) with k = 2 E* √(R* u)
    let mut s = ContactState {
        bonded: true,
        touching: true,
        prev_overlap: u,
        ..Default::default()
    };
    let f = law.normal_force::<false>(&g, &mut s);
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let k = 2.0 * e_star * (r_star * u).sqrt();
    assert!(
        (f / (k * u) - 1.0).abs() < 1e-12,
        "force {f:e}, Hertz spring {:e}",
        k * u
    );
    assert!(
        law.sintering().is_none(),
        "a Hertzian spring is not the vector kernel's"
    );
}

#[test]
fn a_hertzian_maxwell_spring_without_the_moduli_is_refused() {
    let text = "Pipeline(name: \"h\", material: Material(name: \"m\", density: 5910.0, \
         contact_stiffness: 1.0e5, damping_ratio: 0.1, hertzian_sintering: true), \
         powder: Particles([(0.0, 0.0, 0.0, 1e-5)]), container: Open, \
         integrator: Integrator(time_step: Fixed(1e-9), mass_scaling: 1.0), \
         phases: [Sintering(duration: 1.0)])";
    let e = sinterdem::config::parse_pipeline(text, std::path::Path::new("h.ron"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("hertzian_sintering"), "{e}");
}
