//! The materials of a run and the properties of a contact between two of them
//! (`docs/model.md`, Mixed powders).
//!
//! A pipeline has one `material` or several `materials`; each particle carries the index of its
//! own ([`crate::components::MaterialId`]). A particle's mass, thermal expansion and wall
//! contacts (stiffness, damping, `wall_friction`) are its own material's. A contact between
//! particles of materials a and b uses the pair's material, [`combine`]`(a, b)`:
//!
//! | property | pair value |
//! |---|---|
//! | `contact_stiffness` k | harmonic mean `2 k_a k_b / (k_a + k_b)` (the two halves of the contact in series) |
//! | `youngs_modulus`, `poisson_ratio` | Hertz's `1/E* = (1 − ν_a²)/E_a + (1 − ν_b²)/E_b` exactly; ν the mean (so G* is approximate) |
//! | `sintering_onset` | the higher: a pair sinters only when both materials do |
//! | `boundary_diffusion` | the lower of the two at the step's temperature (the slower species limits the flow across the neck) |
//! | `surface_energy`, `dihedral_angle`, `atomic_volume`, `min_neck_radius` | means |
//! | `damping_ratio`, `plasticity`, `friction`, `rolling_friction`, `tangential_stiffness`, `neck_viscosity`, `neck_damping` | means |
//! | `hertzian_sintering`, `bond_on_cooling` | both materials ask for it |
//!
//! A pair of one material is that material, bit for bit: a single-material run is unchanged.

use crate::config::{Diffusion, Material};
use crate::contact::friction::Friction;
use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::contact::{AnyLaw, ContactLaw, LawChoice, LawContext};
use bevy_ecs::prelude::Resource;

/// The run's materials and the pair material of every two of them (a resource).
#[derive(Resource, Debug, Clone)]
pub struct Materials {
    /// The materials, by id.
    pub list: Vec<Material>,
    /// `pairs[a * n + b]`: the material of a contact between ids a and b (symmetric).
    pairs: Vec<Material>,
}

impl Materials {
    /// The table of `list` (at least one material).
    pub fn new(list: &[Material]) -> Self {
        assert!(!list.is_empty(), "a run has at least one material");
        let n = list.len();
        let mut pairs = Vec::with_capacity(n * n);
        for a in list {
            for b in list {
                pairs.push(combine(a, b));
            }
        }
        Materials {
            list: list.to_vec(),
            pairs,
        }
    }

    /// Number of materials.
    pub fn count(&self) -> usize {
        self.list.len()
    }

    /// The material of a contact between ids `a` and `b`.
    pub fn pair(&self, a: usize, b: usize) -> &Material {
        &self.pairs[a * self.list.len() + b]
    }

    /// Every pair material, `a * n + b`.
    pub fn pairs(&self) -> &[Material] {
        &self.pairs
    }

    /// Set the pairs' `boundary_diffusion` for temperature `t` (K): the lower of the two
    /// materials' values. Nothing for a pair of one material (its own law stays).
    pub fn at_temperature(&mut self, t: f64) {
        let n = self.list.len();
        for a in 0..n {
            for b in 0..n {
                if a != b {
                    let d = self.list[a]
                        .boundary_diffusion
                        .at(t)
                        .min(self.list[b].boundary_diffusion.at(t));
                    self.pairs[a * n + b].boundary_diffusion = Diffusion::Constant(d);
                }
            }
        }
    }

    /// The material that sets the time step of the run: the stiffest contact's stiffness and the
    /// highest damping ratio of any pair (a smaller critical step for both), the rest the
    /// first material's. The first material itself with one.
    pub fn governing(&self) -> Material {
        let mut m = self.list[0].clone();
        for p in &self.pairs {
            m.contact_stiffness = m.contact_stiffness.max(p.contact_stiffness);
            m.damping_ratio = m.damping_ratio.max(p.damping_ratio);
        }
        m
    }

    /// The bulk of a powder whose materials hold `volumes` (m³, by id): density and contact
    /// stiffness averaged by volume, the rest the first material's (for the time scales of the
    /// fill, the punch servo and the specimen's natural period). The first material itself with
    /// one.
    pub fn bulk(&self, volumes: &[f64]) -> Material {
        let mut m = self.list[0].clone();
        if self.list.len() == 1 {
            return m;
        }
        let total: f64 = volumes.iter().sum();
        if total > 0.0 {
            let mean = |f: &dyn Fn(&Material) -> f64| {
                self.list
                    .iter()
                    .zip(volumes)
                    .map(|(m, v)| f(m) * v)
                    .sum::<f64>()
                    / total
            };
            m.density = mean(&|m| m.density);
            m.contact_stiffness = mean(&|m| m.contact_stiffness);
        }
        m
    }
}

/// The laws of a step of a mixed powder (a resource, remade every step without allocating):
/// each pair of materials' law and friction, each material's wall law and wall friction.
#[derive(Resource, Debug, Clone, Default)]
pub struct MaterialLaws {
    /// `pair[a * n + b]`: the law of a contact between ids a and b.
    pub pair: Vec<AnyLaw>,
    /// `pair_friction[a * n + b]`: its tangential model.
    pub pair_friction: Vec<Friction>,
    /// `wall[a]`: the compaction law of a particle of id a against a wall.
    pub wall: Vec<KelvinVoigt>,
    /// `wall_friction[a]`: its wall friction.
    pub wall_friction: Vec<Friction>,
}

impl MaterialLaws {
    /// The laws at temperature `t` (K): a pair's law is `forced` when the phase names one, else
    /// the temperature rule on the pair's material (sintering from the higher of the two
    /// onsets). Updates the pairs' diffusion for `t` ([`Materials::at_temperature`]).
    pub fn update(&mut self, materials: &mut Materials, t: f64, forced: Option<LawChoice>) {
        materials.at_temperature(t);
        self.pair.clear();
        self.pair_friction.clear();
        for m in materials.pairs() {
            let ctx = LawContext {
                material: m,
                temperature: t,
            };
            let law = forced.unwrap_or_else(|| LawChoice::for_temperature(m, t));
            self.pair.push(law.build(&ctx));
            self.pair_friction.push(Friction::between_particles(m));
        }
        self.wall.clear();
        self.wall_friction.clear();
        for m in &materials.list {
            let ctx = LawContext {
                material: m,
                temperature: t,
            };
            self.wall.push(KelvinVoigt::new(&ctx));
            self.wall_friction.push(Friction::at_walls(m));
        }
    }
}

/// The material of a contact between materials `a` and `b` (the rules of the module doc).
pub fn combine(a: &Material, b: &Material) -> Material {
    if std::ptr::eq(a, b) || a.name == b.name {
        return a.clone();
    }
    let mean = |x: f64, y: f64| 0.5 * (x + y);
    let (youngs_modulus, poisson_ratio) = match (
        a.youngs_modulus,
        a.poisson_ratio,
        b.youngs_modulus,
        b.poisson_ratio,
    ) {
        (Some(ea), Some(na), Some(eb), Some(nb)) => {
            // E*/2 per body as the single-material law takes it: E_c / (2 (1 − ν_c²)) = E*
            let e_star = 1.0 / ((1.0 - na * na) / ea + (1.0 - nb * nb) / eb);
            let nu = mean(na, nb);
            (Some(2.0 * (1.0 - nu * nu) * e_star), Some(nu))
        }
        _ => (None, None),
    };
    Material {
        name: format!("{}–{}", a.name, b.name),
        density: mean(a.density, b.density),
        contact_stiffness: 2.0 * a.contact_stiffness * b.contact_stiffness
            / (a.contact_stiffness + b.contact_stiffness),
        damping_ratio: mean(a.damping_ratio, b.damping_ratio),
        surface_energy: mean(a.surface_energy, b.surface_energy),
        dihedral_angle: mean(a.dihedral_angle, b.dihedral_angle),
        atomic_volume: mean(a.atomic_volume, b.atomic_volume),
        // set per temperature by `Materials::at_temperature`
        boundary_diffusion: Diffusion::Constant(0.0),
        sintering_onset: a.sintering_onset.max(b.sintering_onset),
        min_neck_radius: mean(a.min_neck_radius, b.min_neck_radius),
        plasticity: mean(a.plasticity, b.plasticity),
        friction: mean(a.friction, b.friction),
        wall_friction: mean(a.wall_friction, b.wall_friction),
        rolling_friction: mean(a.rolling_friction, b.rolling_friction),
        tangential_stiffness: mean(a.tangential_stiffness, b.tangential_stiffness),
        thermal_expansion: mean(a.thermal_expansion, b.thermal_expansion),
        neck_viscosity: mean(a.neck_viscosity, b.neck_viscosity),
        neck_damping: mean(a.neck_damping, b.neck_damping),
        hertzian_sintering: a.hertzian_sintering && b.hertzian_sintering,
        bond_on_cooling: a.bond_on_cooling && b.bond_on_cooling,
        youngs_modulus,
        poisson_ratio,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn material(name: &str, k: f64, mu: f64, onset: f64, d: f64) -> Material {
        let text = format!(
            "(name: {name:?}, density: 5900.0, contact_stiffness: {k:e}, damping_ratio: 0.2, \
             friction: {mu}, sintering_onset: {onset}, boundary_diffusion: Constant({d:e}))"
        );
        ron::from_str(&text).unwrap()
    }

    #[test]
    fn a_pair_of_unlike_materials_takes_the_harmonic_stiffness_and_mean_friction() {
        let a = material("a", 1e4, 0.2, 1000.0, 1e-30);
        let b = material("b", 3e4, 0.4, 1800.0, 1e-32);
        let m = Materials::new(&[a, b]);
        let ab = m.pair(0, 1);
        assert!((ab.contact_stiffness - 1.5e4).abs() < 1e-9);
        assert!((ab.friction - 0.3).abs() < 1e-15);
        assert_eq!(ab.sintering_onset, 1800.0);
        assert_eq!(m.pair(1, 0).contact_stiffness, ab.contact_stiffness);
    }

    #[test]
    fn a_pair_of_one_material_is_that_material() {
        let a = material("a", 1.234e4, 0.2, 1000.0, 1e-30);
        let b = material("b", 3e4, 0.4, 1800.0, 1e-32);
        let m = Materials::new(&[a.clone(), b]);
        let aa = m.pair(0, 0);
        assert_eq!(
            aa.contact_stiffness.to_bits(),
            a.contact_stiffness.to_bits()
        );
        assert_eq!(aa.name, "a");
    }

    #[test]
    fn an_unlike_neck_diffuses_at_the_slower_rate() {
        let a = material("a", 1e4, 0.0, 1000.0, 1e-30);
        let b = material("b", 1e4, 0.0, 1000.0, 1e-32);
        let mut m = Materials::new(&[a, b]);
        m.at_temperature(1500.0);
        assert_eq!(m.pair(0, 1).boundary_diffusion.at(1500.0), 1e-32);
        assert_eq!(m.pair(0, 0).boundary_diffusion.at(1500.0), 1e-30);
    }

    #[test]
    fn the_time_step_follows_the_stiffest_pair() {
        let a = material("a", 1e4, 0.0, 1000.0, 0.0);
        let b = material("b", 3e4, 0.0, 1000.0, 0.0);
        assert_eq!(Materials::new(&[a, b]).governing().contact_stiffness, 3e4);
    }
}
