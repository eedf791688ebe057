//! Necks that resist sliding: the sintering law's tangential Maxwell element against its
//! closed form. Under a constant slip rate v the neck's tangential force creeps as
//! `F_t(t) = −η_T v (1 − e^{−t/τ})`, `τ = η_T / k_t`, `η_T = η_t π a² R² / (8 D_b)`; a bonded
//! neck is an elastic spring, `F_t = −k_t v t`; with `neck_viscosity` 0 a neck slides freely.

mod common;
use sinterdem::config::{Material, parse_pipeline};
use sinterdem::contact::friction::{ContactKinematics, Friction};
use sinterdem::contact::sintering::{Sintering, effective_diffusion};
use sinterdem::contact::{ContactLaw, ContactState, LawContext, PairGeometry};
use sinterdem::math::Vec3;
use std::path::Path;

const T: f64 = 1673.15;

fn material(neck_viscosity: f64) -> Material {
    let text = format!(
        "Pipeline(name: \"m\", material: {}, powder: Particles([(0.0, 0.0, 0.0, 1e-5)]), \
         container: Open, integrator: Integrator(time_step: Fixed(1e-6), mass_scaling: 1.0), \
         phases: [Sintering(duration: 1.0)])",
        common::material(0.1).replace(
            "min_neck_radius: 0.01)",
            &format!("min_neck_radius: 0.01, neck_viscosity: {neck_viscosity})")
        )
    );
    parse_pipeline(&text, Path::new("m.ron"), &[])
        .unwrap_or_else(|e| panic!("{e}"))
        .pipeline
        .materials()[0]
        .clone()
}

/// A sintering contact of two 10 µm spheres at overlap `u`, slipping at `v` along x for
/// `steps` steps of `dt`: the tangential force after each step.
fn creep(m: &Material, bonded: bool, u: f64, v: f64, dt: f64, steps: usize) -> Vec<f64> {
    let law = Sintering::new(&LawContext {
        material: m,
        temperature: T,
    });
    let friction = Friction::between_particles(m);
    let r = 1e-5;
    let g = PairGeometry {
        overlap: u,
        approach_rate: 0.0,
        r_star: r / 2.0,
        r_min: r,
        sqrt_reduced_mass: 1e-6,
        dt,
    };
    let k = ContactKinematics {
        normal: Vec3::z(),
        slip: Vec3::new(v, 0.0, 0.0),
        relative_spin: Vec3::zeros(),
        reduced_inertia: 1.0,
    };
    let mut s = ContactState {
        prev_overlap: u,
        touching: true,
        bonded,
        ..Default::default()
    };
    let mut spring = Vec3::zeros();
    (0..steps)
        .map(|_| {
            let c = law.contact_force::<true>(&g, &k, &friction, &mut s, &mut spring);
            assert_eq!(c.tangential.force.y, 0.0);
            c.tangential.force.x
        })
        .collect()
}

#[test]
fn a_sliding_neck_creeps_as_a_tangential_maxwell_element() {
    let m = material(1.0);
    let (u, v): (f64, f64) = (0.05e-6, 1e-6);
    let r_star: f64 = 0.5e-5;
    let neck = (4.0 * r_star * u).sqrt();
    let eta = std::f64::consts::PI * neck.powi(2) * (2.0 * r_star).powi(2)
        / (8.0 * effective_diffusion(&m, T));
    let kt = m.tangential_stiffness * m.contact_stiffness;
    let tau = eta / kt;
    let dt = tau / 50.0;
    let forces = creep(&m, false, u, v, dt, 200);
    for (n, f) in forces.iter().enumerate() {
        let t = (n + 1) as f64 * dt;
        let exact = -eta * v * (1.0 - (-t / tau).exp());
        assert!(
            (f - exact).abs() <= 1e-9 * eta * v,
            "step {n}: F_t = {f:e}, closed form {exact:e}"
        );
    }
    // after four relaxation times the neck slides at its viscous force
    assert!((forces[199] / (-eta * v) - 1.0).abs() < 0.02);
}

#[test]
fn a_bonded_neck_carries_an_elastic_tangential_force() {
    let m = material(1.0);
    let kt = m.tangential_stiffness * m.contact_stiffness;
    let (v, dt) = (1e-6, 1e-4);
    let forces = creep(&m, true, 0.05e-6, v, dt, 10);
    for (n, f) in forces.iter().enumerate() {
        let exact = -kt * v * (n + 1) as f64 * dt;
        assert!(
            (f / exact - 1.0).abs() < 1e-12,
            "step {n}: {f:e} vs {exact:e}"
        );
    }
}

#[test]
fn without_neck_viscosity_a_neck_slides_freely() {
    let m = material(0.0);
    assert!(
        creep(&m, false, 0.05e-6, 1e-6, 1e-4, 10)
            .iter()
            .all(|&f| f == 0.0)
    );
}
