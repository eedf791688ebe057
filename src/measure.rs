//! Measurement: the macroscopic state of the specimen — stresses by two-level averaging
//! (eq. 19–26), density, coordination, energies, punch stress.

use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::forces::{DieGeometry, SolverBodies, die_wall_contacts};
use crate::math::{Mat3, Vec3, principal_values};
use crate::neighbour::{ContactList, Space};
use bevy_ecs::prelude::*;

/// One `/process` sample (SPEC §4), SI units, tension positive.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct Sample {
    /// Process time, s.
    pub time: f64,
    /// Step.
    pub step: u64,
    /// Lower-case phase name.
    pub phase: &'static str,
    /// Temperature, K.
    pub temperature: f64,
    /// Applied pressure, Pa.
    pub pressure: f64,
    /// Measured punch force / die area, Pa (0 outside a die).
    pub punch_stress: f64,
    /// Specimen height (top punch position), m (0 outside a die).
    pub height: f64,
    /// Σ V_p / V.
    pub relative_density: f64,
    /// Specimen stress by eq. 25 (branch vectors), Pa.
    pub stress: Mat3,
    /// Specimen stress by eq. 24 (volume average of particle stresses), Pa.
    pub stress_by_particles: Mat3,
    /// Principal stresses, ascending, Pa.
    pub principal_stress: [f64; 3],
    /// Mean particle–particle contacts per particle.
    pub coordination: f64,
    /// Particle pairs touching or bonded.
    pub contacts: usize,
    /// Kinetic energy of the simulated (mass-scaled) system, J.
    pub kinetic_energy: f64,
    /// Elastic energy stored in the contact springs, J.
    pub elastic_energy: f64,
    /// Total normal force on the die wall over its contact area π D H, Pa (compression positive).
    pub wall_traction: f64,
    /// Largest overlap relative to the smaller radius.
    pub max_relative_overlap: f64,
}

impl Sample {
    /// Axial stress σ_zz, Pa.
    pub fn axial(&self) -> f64 {
        self.stress[(2, 2)]
    }
    /// Radial stress (σ_xx + σ_yy)/2, Pa.
    pub fn radial(&self) -> f64 {
        0.5 * (self.stress[(0, 0)] + self.stress[(1, 1)])
    }
}

/// Particle and specimen stresses of one state.
pub struct StressResult {
    /// σ_p of each particle (eq. 23), Pa.
    pub particle: Vec<Mat3>,
    /// Σ_c L^c ⊗ F^c over all contacts (eq. 25 times V), N m.
    pub branch_sum: Mat3,
    /// Σ_p V_p σ_p (eq. 24 times V), N m.
    pub particle_sum: Mat3,
    /// Elastic energy, J.
    pub elastic_energy: f64,
    /// Total normal force on the die wall, N.
    pub die_force: f64,
}

/// Compute per-particle stresses (eq. 23) and both specimen sums (eq. 24, 25) from the pair
/// forces of the last evaluation and the die wall contacts (which enter through `s^c`).
///
/// For a pair, the contact point lies mid-way through the overlap; the force on `i` is
/// `F = −f n` (n from i to j, f > 0 repulsive), `s_i = n (r_i − u/2)`, `s_j = −n (r_j − u/2)`,
/// so `s_i ⊗ F_i + s_j ⊗ F_j = L ⊗ F_i` with the branch vector `L = x_j − x_i` (eq. 26):
/// compression is negative.
pub fn stresses<S: Space>(
    space: &S,
    bodies: &SolverBodies,
    contacts: &ContactList,
    die: Option<(&DieGeometry, &KelvinVoigt)>,
    mass_scaling: f64,
    stiffness: f64,
) -> StressResult {
    let n = bodies.x.len();
    let mut particle = vec![Mat3::zeros(); n];
    let mut branch_sum = Mat3::zeros();
    let mut elastic = 0.0;
    for ((&(i, j), &f), st) in contacts
        .pairs
        .iter()
        .zip(&contacts.force)
        .zip(&contacts.state)
    {
        let (i, j) = (i as usize, j as usize);
        let d = space.delta(&bodies.x[i], &bodies.x[j]);
        let dist = d.norm();
        let u = bodies.r[i] + bodies.r[j] - dist;
        if u <= 0.0 || dist == 0.0 {
            continue;
        }
        let nv = d / dist;
        let fi = -nv * f;
        let si = nv * (bodies.r[i] - 0.5 * u);
        let sj = -nv * (bodies.r[j] - 0.5 * u);
        particle[i] += si * fi.transpose();
        particle[j] += sj * (-fi).transpose();
        branch_sum += d * fi.transpose();
        let e = u - st.rest_overlap;
        elastic += 0.5 * stiffness * e * e;
    }
    let mut die_force = 0.0;
    if let Some((g, law)) = die {
        die_wall_contacts(g, law, bodies, mass_scaling, |i, wall, s, fv| {
            let c = s * fv.transpose();
            particle[i] += c;
            branch_sum += c;
            let u = 2.0 * (bodies.r[i] - s.norm());
            elastic += 0.5 * stiffness * u * u;
            if wall == crate::forces::WallKind::Die {
                die_force += fv.norm();
            }
        });
    }
    let mut particle_sum = Mat3::zeros();
    for (k, p) in particle.iter_mut().enumerate() {
        let vp = sphere_volume(bodies.r[k]);
        particle_sum += *p;
        *p /= vp;
    }
    StressResult {
        particle,
        branch_sum,
        particle_sum,
        elastic_energy: elastic,
        die_force,
    }
}

/// Volume of a sphere of radius `r`, m³.
#[inline]
pub fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Kinetic energy ½ Σ m S v², J.
pub fn kinetic_energy(bodies: &SolverBodies, mass_scaling: f64) -> f64 {
    0.5 * mass_scaling
        * bodies
            .m
            .iter()
            .zip(&bodies.v)
            .map(|(m, v)| m * v.norm_squared())
            .sum::<f64>()
}

/// Principal stresses of a sample's tensor.
pub fn principal(stress: &Mat3) -> [f64; 3] {
    principal_values(stress)
}

/// Centre of mass, m.
pub fn centre(bodies: &SolverBodies) -> Vec3 {
    let m: f64 = bodies.m.iter().sum();
    bodies
        .x
        .iter()
        .zip(&bodies.m)
        .map(|(x, m)| x * *m)
        .sum::<Vec3>()
        / m
}
