//! A sintering neck's damping (`material.neck_damping`): a dashpot on the Maxwell spring's rate
//! alone, `c Ḟ_e / k_n`, which damps a neck's elastic ringing as a linear oscillator's dashpot
//! does and leaves its creep alone.

mod common;
use common::*;
use sinterdem::config::{Diffusion, Material};
use sinterdem::contact::sintering::Sintering;
use sinterdem::contact::{ContactLaw, ContactState, LawContext, PairGeometry};
use sinterdem::process::StepMode;

/// The embedded pipeline's NiAl with a constant diffusivity, a_min = 0.5 R* (so η and the
/// driving force are constant for small overlaps) and the neck's damping ratio `zeta`.
fn damped(zeta: f64) -> Material {
    Material {
        name: "t".into(),
        boundary_diffusion: Diffusion::Constant(1.85e-20),
        min_neck_radius: 0.5,
        neck_damping: zeta,
        ..sinterdem::config::default_pipeline(&[])
            .unwrap()
            .pipeline
            .materials()[0]
            .clone()
    }
}

fn geometry(u: f64, rate: f64, dt: f64, sqrt_m: f64) -> PairGeometry {
    PairGeometry {
        overlap: u,
        approach_rate: rate,
        r_star: 2.5e-6,
        r_min: 5e-6,
        sqrt_reduced_mass: sqrt_m,
        dt,
    }
}

/// The sintering law of [`damped`]`(zeta)` at 1400 °C with its k_n, and η and F_sint of the
/// floored neck a_min = 0.5 R* (R* = 2.5 µm).
fn floored_neck(zeta: f64) -> (Sintering, f64, f64, f64) {
    let m = damped(zeta);
    let law = Sintering::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let a = law.neck_radius(1e-12, 2.5e-6, 5e-6);
    let (eta, f_sint) = (law.viscosity(a), law.driving_force(a, 2.5e-6));
    (law, m.contact_stiffness, eta, f_sint)
}

#[test]
fn a_damped_neck_creeping_under_a_constant_spring_force_carries_no_damping_force() {
    let (law, k, eta, f_sint) = floored_neck(0.5);
    let force = 1e-6;
    let mut s = ContactState {
        touching: true,
        prev_overlap: force / k,
        ..Default::default()
    };
    let dt = eta / k * 0.3;
    let mut u = force / k;
    for n in 1..=200 {
        // the increment that keeps the spring at F over an exact step (F = F e^{−x} +
        // η u̇ (1 − e^{−x}) holds for u̇ = F/η)
        let du = force * dt / eta;
        u += du;
        let f = law.normal_force::<true>(&geometry(u, du / dt, dt, 1e3), &mut s) + f_sint;
        assert!(
            (f - force).abs() <= 1e-6 * force,
            "step {n}: {f} N against {force} N"
        );
    }
}

#[test]
fn a_damped_neck_under_constant_velocity_adds_the_dashpot_on_the_springs_rate() {
    let zeta = 0.3;
    let sqrt_m = 2.0e2;
    let (law, k, eta, f_sint) = floored_neck(zeta);
    let tau = eta / k;
    let c = zeta * 2.0 * sqrt_m * k.sqrt();
    let v = 1e-7 * 2.5e-6 / tau;
    let dt = tau / 50.0;
    let mut s = ContactState {
        touching: true,
        ..Default::default()
    };
    let spring = |t: f64| eta * v * (1.0 - (-t / tau).exp());
    let mut u = 0.0;
    for n in 1..=500 {
        u += v * dt;
        let t = n as f64 * dt;
        let f = law.normal_force::<true>(&geometry(u, v, dt, sqrt_m), &mut s) + f_sint;
        let exact = spring(t) + c * (spring(t) - spring(t - dt)) / (k * dt);
        assert!(
            (f - exact).abs() <= 1e-6 * exact.abs(),
            "t = {t}: {f} vs {exact}"
        );
    }
}

/// The overlap of two spheres that start at rest at overlap `u0` with no diffusion (the neck a
/// spring of `k_n` under the driving force) after each step of `periods` of their oscillation.
fn ringing_pair(zeta: f64, u0: f64, periods: f64) -> Vec<f64> {
    let r: f64 = 5.0e-6;
    let x = r - u0 / 2.0;
    let text = format!(
        "Pipeline(name: \"ringing_pair\", initial_temperature: 1673.15, \
         material: Material(name: \"t\", density: 5910.0, contact_stiffness: 1.0e5, damping_ratio: 0.1, \
           surface_energy: 1.57, dihedral_angle: 129.0, atomic_volume: 1.2e-29, \
           boundary_diffusion: Constant(0.0), sintering_onset: 1000.0, min_neck_radius: 0.5, \
           neck_damping: {zeta}), \
         powder: Particles([(-{x:e}, 0.0, 0.0, {r:e}), ({x:e}, 0.0, 0.0, {r:e})]), container: Open, \
         integrator: Integrator(time_step: Auto(safety: 0.05), mass_scaling: 1.0), \
         phases: [Sintering(duration: 1.0)])"
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let dt = sim.plans[0].dt;
    let mass = 5910.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let omega = (1.0e5 / (mass / 2.0)).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let steps = (periods * period / dt) as usize;
    let mut u = Vec::with_capacity(steps);
    for _ in 0..steps {
        sim.step(StepMode::Advance);
        let b = bodies(&sim);
        u.push(2.0 * r - (b.x[1] - b.x[0]).norm());
    }
    u
}

/// The local maxima of `u`.
fn peaks(u: &[f64]) -> Vec<f64> {
    (1..u.len() - 1)
        .filter(|&k| u[k] > u[k - 1] && u[k] >= u[k + 1])
        .map(|k| u[k])
        .collect()
}

#[test]
fn an_undamped_neck_rings_undiminished_and_a_damped_one_decays_by_the_logarithmic_decrement() {
    // the static overlap under the driving force (constant: a = a_min)
    let (_, k, _, f_sint) = floored_neck(0.0);
    let u_static = f_sint / k;
    // released at half the static overlap, it swings between a half and one and a half of it
    let u = ringing_pair(0.0, 0.5 * u_static, 10.5);
    let p = peaks(&u);
    assert!(p.len() >= 10, "{} peaks", p.len());
    for (k, &pk) in p.iter().enumerate() {
        assert!(
            (pk / (1.5 * u_static) - 1.0).abs() < 2e-3,
            "undamped peak {k}: {pk:e} m against {:e} m",
            1.5 * u_static
        );
    }
    let zeta = 0.05;
    let u = ringing_pair(zeta, 0.5 * u_static, 10.5);
    let p = peaks(&u);
    let decrement = 2.0 * std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt();
    for w in p.windows(2).take(6) {
        let measured = ((w[0] - u_static) / (w[1] - u_static)).ln();
        assert!(
            (measured / decrement - 1.0).abs() < 0.02,
            "log decrement {measured} against {decrement}"
        );
    }
}

#[test]
fn a_bonded_neck_under_the_compaction_law_is_damped_by_the_necks_dashpot() {
    use sinterdem::contact::kelvin_voigt::KelvinVoigt;
    let (u, u0, rate, sqrt_m) = (2e-8, 1e-8, 3e-9, 50.0);
    let force = |zeta: f64| {
        let m = damped(zeta);
        let law = KelvinVoigt::new(&LawContext {
            material: &m,
            temperature: 293.15,
        });
        let mut s = ContactState {
            touching: true,
            bonded: true,
            rest_overlap: u0,
            prev_overlap: u,
        };
        (
            law.normal_force::<true>(&geometry(u, rate, 1e-3, sqrt_m), &mut s),
            m.contact_stiffness,
        )
    };
    let (undamped, k) = force(0.0);
    assert_eq!(undamped, k * (u - u0));
    let (f, _) = force(0.4);
    let c = 0.4 * 2.0 * sqrt_m * k.sqrt();
    assert!(
        (f - (k * (u - u0) + c * rate)).abs() <= 1e-12 * f.abs(),
        "{f}"
    );
}
