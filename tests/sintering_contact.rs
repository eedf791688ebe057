//! The viscoelastic sintering contact (eq. 11–18) against independent solutions: the Maxwell
//! element in closed form, two free spheres against a quadrature of the same one-degree-of-
//! freedom model, and two spheres under a constant compressive force.

mod common;
use common::*;
use sinterdem::components::{ExternalForce, ParticleIndex};
use sinterdem::config::{Diffusion, Material};
use sinterdem::contact::sintering::{Sintering, effective_diffusion};
use sinterdem::contact::{ContactLaw, ContactState, LawContext, PairGeometry};
use sinterdem::math::Vec3;
use sinterdem::process::StepMode;

/// The embedded pipeline's NiAl with a constant boundary diffusivity and a given neck bound.
fn test_material(min_neck: f64, diffusion: f64) -> Material {
    Material {
        name: "t".into(),
        boundary_diffusion: Diffusion::Constant(diffusion),
        min_neck_radius: min_neck,
        ..sinterdem::config::default_pipeline(&[])
            .unwrap()
            .pipeline
            .materials()[0]
            .clone()
    }
}

fn geometry(u: f64, rate: f64, dt: f64) -> PairGeometry {
    PairGeometry {
        overlap: u,
        approach_rate: rate,
        r_star: 2.5e-6,
        r_min: 5e-6,
        sqrt_reduced_mass: 1.0,
        dt,
    }
}

#[test]
fn maxwell_element_under_constant_velocity_follows_the_closed_form() {
    // a_min = 0.5 R* dominates for tiny overlaps, so η is constant
    let m = test_material(0.5, 1.85e-20);
    let law = Sintering::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let a = law.neck_radius(1e-12, 2.5e-6, 5e-6);
    let eta = law.viscosity(a);
    let k = m.contact_stiffness;
    let tau = eta / k;
    let f_sint = law.driving_force(a, 2.5e-6);
    let v = 1e-3 * 2.5e-6 / tau / 16.0 / 100.0; // stays well inside the a_min regime
    let dt = tau / 50.0;
    let mut s = ContactState {
        touching: true,
        ..Default::default()
    };
    let mut u = 0.0;
    for n in 1..=1000 {
        u += v * dt;
        let f = law.normal_force::<true>(&geometry(u, v, dt), &mut s) + f_sint;
        let t = n as f64 * dt;
        let exact = eta * v * (1.0 - (-t / tau).exp());
        assert!(
            (f - exact).abs() <= 1e-6 * exact.abs(),
            "t = {t}: {f} vs {exact}"
        );
    }
}

#[test]
fn maxwell_element_under_constant_force_creeps_at_force_over_viscosity() {
    let m = test_material(0.5, 1.85e-20);
    let law = Sintering::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let k = m.contact_stiffness;
    let a = law.neck_radius(1e-12, 2.5e-6, 5e-6);
    let eta = law.viscosity(a);
    let f_sint = law.driving_force(a, 2.5e-6);
    let force = 1e-6; // spring force held constant: u(t) = F/k + F t / η
    let u0 = force / k;
    let mut s = ContactState {
        touching: true,
        prev_overlap: u0,
        rest_overlap: 0.0,
        bonded: false,
    };
    let dt = eta / k * 3.0; // steps far longer than the relaxation time: no stability limit
    let mut u = u0;
    for n in 1..=200 {
        // the overlap increment that keeps the Maxwell force at F over one exact step
        let x = dt * k / eta;
        let decay = (-x).exp();
        let du = force * (1.0 - decay) / (eta * (1.0 - decay) / dt);
        u += du;
        let f = law.normal_force::<true>(&geometry(u, du / dt, dt), &mut s) + f_sint;
        let t = n as f64 * dt;
        let exact_u = force / k + force * t / eta;
        assert!((f - force).abs() <= 1e-6 * force, "force drifted: {f}");
        assert!(
            (u - exact_u).abs() <= 1e-6 * exact_u,
            "u = {u} vs {exact_u}"
        );
        assert!((s.rest_overlap - force * t / eta).abs() <= 1e-6 * exact_u);
    }
}

#[test]
fn boundary_diffusion_at_the_reference_temperature_equals_table_1() {
    let loaded = sinterdem::config::default_pipeline(&[]).unwrap();
    let m = &loaded.pipeline.materials()[0].clone();
    assert_eq!(m.boundary_diffusion.at(1673.15), 1.85e-20);
    // eq. 18
    let db = effective_diffusion(m, 1673.15);
    assert!((db - 1.85e-20 * 1.2e-29 / (1.380649e-23 * 1673.15)).abs() < 1e-12 * db);
    // Arrhenius: lower at lower temperature
    let expected = 1.85e-20
        * (-3.0e5 / sinterdem::config::GAS_CONSTANT * (1.0 / 1273.15 - 1.0 / 1673.15)).exp();
    assert!((m.boundary_diffusion.at(1273.15) / expected - 1.0).abs() < 1e-12);
}

/// Two free spheres: the quasi-static model of the pair is F_e = F_sint and
/// u̇ = Ḟ_e/k + F_e/η, so u̇ (1 − F_sint'(u)/k) = F_sint/η with a² = 4R*u. Its time to reach u
/// is the quadrature t(u) = ∫ (1 − F_sint'/k) η / F_sint du, integrated here by composite
/// Gauss–Legendre on a geometric grid.
struct PairModel {
    law: Sintering,
    k: f64,
    r_star: f64,
    r: f64,
    pi_gamma_sin: f64,
}

impl PairModel {
    fn integrand(&self, u: f64) -> f64 {
        let a = self.law.neck_radius(u, self.r_star, self.r);
        let f = self.law.driving_force(a, self.r_star);
        let eta = self.law.viscosity(a);
        let da_du = 2.0 * self.r_star / a;
        (1.0 - self.pi_gamma_sin * da_du / self.k) * eta / f
    }
    fn time_to(&self, u0: f64, u1: f64) -> f64 {
        let n = 4000;
        let g = [
            (-0.861136311594053, 0.347854845137454),
            (-0.339981043584856, 0.652145154862546),
            (0.339981043584856, 0.652145154862546),
            (0.861136311594053, 0.347854845137454),
        ];
        let ratio = (u1 / u0).powf(1.0 / n as f64);
        let mut t = 0.0;
        let mut a = u0;
        for _ in 0..n {
            let b = a * ratio;
            let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
            t += g
                .iter()
                .map(|(x, w)| w * self.integrand(m + h * x))
                .sum::<f64>()
                * h;
            a = b;
        }
        t
    }
}

#[test]
fn two_free_spheres_sinter_as_the_independent_quadrature_and_stop_at_the_equilibrium_neck() {
    let r = 5.0e-6;
    let diffusion = 1.0e-15;
    let m = test_material(0.01, diffusion);
    let law = Sintering::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let r_star = r / 2.0;
    let k = m.contact_stiffness;
    // start in equilibrium: k u0 = F_sint(a(u0))
    let mut u0 = 1e-10;
    for _ in 0..50 {
        u0 = law.driving_force(law.neck_radius(u0, r_star, r), r_star) / k;
    }
    let model = PairModel {
        law,
        k,
        r_star,
        r,
        pi_gamma_sin: std::f64::consts::PI * 1.57 * (64.5f64).to_radians().sin(),
    };
    let a_eq = law.equilibrium_neck(r);
    let u_eq = a_eq * a_eq / (4.0 * r_star);
    let t_eq = model.time_to(u0, u_eq);
    let duration = 1.5 * t_eq;
    let x = r - u0 / 2.0;
    let text = format!(
        "Pipeline(name: \"free_pair\", initial_temperature: 1673.15, \
         material: Material(name: \"t\", density: 5910.0, contact_stiffness: 1.0e5, damping_ratio: 0.1, \
           surface_energy: 1.57, dihedral_angle: 129.0, atomic_volume: 1.2e-29, \
           boundary_diffusion: Constant({diffusion:e}), sintering_onset: 1000.0, min_neck_radius: 0.01), \
         powder: Particles([(-{x:e}, 0.0, 0.0, {r:e}), ({x:e}, 0.0, 0.0, {r:e})]), container: Open, \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e8), \
         phases: [Sintering(duration: {duration:e})])"
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let dt = sim.plans[0].dt;
    let steps = sim.plans[0].steps;
    let mut worst: f64 = 0.0;
    for n in 1..=steps {
        sim.step(StepMode::Advance);
        let t = n as f64 * dt;
        if n % 97 == 0 && t > 0.05 * t_eq && t < 0.98 * t_eq {
            let b = bodies(&sim);
            let u_dem = 2.0 * r - (b.x[1] - b.x[0]).norm();
            // invert the quadrature: u_ode(t) by bisection
            let (mut lo, mut hi) = (u0, u_eq);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if model.time_to(u0, mid) < t {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let u_ode = 0.5 * (lo + hi);
            worst = worst.max((u_dem / u_ode - 1.0).abs());
        }
    }
    assert!(worst < 0.005, "largest relative deviation of u(t): {worst}");
    sim.step(StepMode::Evaluate);
    let b = bodies(&sim);
    let u_end = 2.0 * r - (b.x[1] - b.x[0]).norm();
    let a_end = (4.0 * r_star * u_end).sqrt();
    assert!(
        contacts(&sim).state[0].bonded,
        "the neck should have reached equilibrium"
    );
    assert!(
        (a_end / a_eq - 1.0).abs() < 0.005,
        "final neck {a_end} vs a_eq {a_eq}"
    );
}

#[test]
fn spheres_under_a_constant_force_approach_at_force_plus_driving_force_over_viscosity() {
    let r = 5.0e-6;
    let diffusion = 1.0e-17;
    let force = 1.0e-3;
    let u0 = force / 1.0e5;
    let x = r - u0 / 2.0;
    let text = format!(
        "Pipeline(name: \"loaded_pair\", initial_temperature: 1673.15, \
         material: Material(name: \"t\", density: 5910.0, contact_stiffness: 1.0e5, damping_ratio: 0.1, \
           surface_energy: 1.57, dihedral_angle: 129.0, atomic_volume: 1.2e-29, \
           boundary_diffusion: Constant({diffusion:e}), sintering_onset: 1000.0, min_neck_radius: 0.01), \
         powder: Particles([(-{x:e}, 0.0, 0.0, {r:e}), ({x:e}, 0.0, 0.0, {r:e})]), container: Open, \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e8), \
         phases: [Sintering(duration: 1.0)])"
    );
    let mut sim = sim_from(&text);
    {
        let world = sim.app.world_mut();
        let ents: Vec<_> = world
            .query::<(bevy_ecs::entity::Entity, &ParticleIndex)>()
            .iter(world)
            .map(|(e, i)| (e, i.0))
            .collect();
        for (e, i) in ents {
            let sign = if i == 0 { 1.0 } else { -1.0 };
            world
                .entity_mut(e)
                .insert(ExternalForce(Vec3::new(sign * force, 0.0, 0.0)));
        }
    }
    sim.begin_phase(0);
    let dt = sim.plans[0].dt;
    let m = test_material(0.01, diffusion);
    let law = Sintering::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let overlap = |sim: &sinterdem::Simulation| {
        let b = bodies(sim);
        2.0 * r - (b.x[1] - b.x[0]).norm()
    };
    let steps = sim.plans[0].steps;
    let mut checked = 0;
    sim.step(StepMode::Evaluate);
    let mut prev = overlap(&sim);
    for n in 1..=steps {
        sim.step(StepMode::Advance);
        if n % 500 == 0 && n as f64 > 0.2 * steps as f64 {
            sim.step(StepMode::Evaluate);
            let u = overlap(&sim);
            let rate = (u - prev) / (500.0 * dt);
            let um = 0.5 * (u + prev);
            let a = law.neck_radius(um, r / 2.0, r);
            let expected = (force + law.driving_force(a, r / 2.0)) / law.viscosity(a);
            assert!(
                (rate / expected - 1.0).abs() < 0.01,
                "step {n}: rate {rate} vs {expected}"
            );
            checked += 1;
        }
        if n % 500 == 0 {
            prev = overlap(&sim);
        }
    }
    assert!(checked > 5);
}
