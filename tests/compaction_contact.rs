//! The Kelvin–Voigt compaction contact (eq. 3–10) against the closed-form damped oscillator:
//! two equal spheres colliding head-on in open space. The contact ends where the total normal
//! force vanishes (it is never attractive), as Schwager & Pöschel (2007) treat it.

mod common;
use common::*;
use sinterdem::process::StepMode;

const R: f64 = 1.0e-5;
const V0: f64 = 0.1;

/// Closed form for the relative coordinate: m* ü = −k u − c u̇, u(0) = 0, u̇(0) = v0.
/// u = v0/ω_d e^{−ζω t} sin ω_d t; the force k u + c u̇ vanishes first when
/// tan ω_d t = −2ζ√(1−ζ²)/(1−2ζ²). Returns (contact duration, restitution coefficient).
fn closed_form(zeta: f64, m_star: f64, k: f64) -> (f64, f64) {
    let w0 = (k / m_star).sqrt();
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    let t_end = (std::f64::consts::PI
        - (2.0 * zeta * (1.0 - zeta * zeta).sqrt()).atan2(1.0 - 2.0 * zeta * zeta))
        / wd;
    let udot =
        (-zeta * w0 * t_end).exp() * ((wd * t_end).cos() - zeta * w0 / wd * (wd * t_end).sin());
    (t_end, -udot)
}

fn collide(zeta: f64) -> (f64, f64, f64, f64) {
    let m = 5910.0 * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let m_star = m / 2.0;
    let k = 1.0e5;
    let (t_expected, e_expected) = closed_form(zeta, m_star, k);
    let dt = t_expected / 4000.0;
    let text = format!(
        "Pipeline(name: \"pair\", material: {}, \
         powder: Particles([(-{R}, 0.0, 0.0, {R}, {h}, 0.0, 0.0), ({R}, 0.0, 0.0, {R}, -{h}, 0.0, 0.0)]), \
         container: Open, integrator: Integrator(time_step: Fixed({dt:e}), mass_scaling: 1.0), \
         phases: [Compaction(duration: {d:e}, contact: \"kelvin_voigt\")])",
        material(zeta),
        h = V0 / 2.0,
        d = 2.0 * t_expected,
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let mut in_contact = 0u64;
    let mut min_force = f64::INFINITY;
    let steps = (2.0 * t_expected / dt) as u64;
    for _ in 0..steps {
        sim.step(StepMode::Advance);
        // the pair forces are kept by evaluations (an advancing step's are read by nothing):
        // the force at the state this step reached, which the next step applies
        sim.step(StepMode::Evaluate);
        let f = contacts(&sim).force.first().copied().unwrap_or(0.0);
        if f > 0.0 {
            in_contact += 1;
        }
        min_force = min_force.min(f);
    }
    sim.step(StepMode::Evaluate);
    let v_rel = (bodies(&sim).v[1] - bodies(&sim).v[0]).x;
    let e = v_rel / V0;
    assert!(
        min_force >= 0.0,
        "the compaction contact pulled: {min_force}"
    );
    (in_contact as f64 * dt, t_expected, e, e_expected)
}

#[test]
fn head_on_collision_matches_the_damped_oscillator_for_three_damping_ratios() {
    for zeta in [0.05, 0.2, 0.5] {
        let (t, t_exp, e, e_exp) = collide(zeta);
        assert!(
            (e / e_exp - 1.0).abs() < 0.005,
            "ζ = {zeta}: restitution {e} vs {e_exp}"
        );
        assert!(
            (t / t_exp - 1.0).abs() < 0.01,
            "ζ = {zeta}: duration {t} vs {t_exp}"
        );
    }
}

#[test]
fn small_damping_tends_to_the_classical_restitution() {
    let zeta: f64 = 0.05;
    let (_, e_exp) = closed_form(zeta, 1.0, 1.0);
    let classical = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    assert!((e_exp - classical).abs() < 0.01, "{e_exp} vs {classical}");
}

#[test]
fn separating_spheres_feel_no_attraction() {
    // overlapping spheres flying apart fast with strong damping: k u + c u̇ < 0, yet no pull
    let text = format!(
        "Pipeline(name: \"apart\", material: {}, \
         powder: Particles([(-0.99e-5, 0.0, 0.0, 1.0e-5, -1.0, 0.0, 0.0), (0.99e-5, 0.0, 0.0, 1.0e-5, 1.0, 0.0, 0.0)]), \
         container: Open, integrator: Integrator(time_step: Fixed(1e-12), mass_scaling: 1.0), \
         phases: [Compaction(duration: 1e-9)])",
        material(0.5)
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let mut last_speed = 0.0;
    for _ in 0..200 {
        sim.step(StepMode::Advance);
        sim.step(StepMode::Evaluate);
        let f = contacts(&sim).force.first().copied().unwrap_or(0.0);
        assert!(f >= 0.0, "attractive force {f}");
        let speed = (bodies(&sim).v[1] - bodies(&sim).v[0]).x;
        assert!(
            speed >= last_speed - 1e-15,
            "separation slowed: {speed} < {last_speed}"
        );
        last_speed = speed;
    }
}
