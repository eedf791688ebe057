//! Thermal expansion of the particles and of the die (`docs/model.md`, Thermal expansion).
//!
//! A particle's radius follows `r(T) = r₀ [1 + α (T − T₀)]` (linear thermal expansion, α the
//! material's `thermal_expansion`, `T₀` the pipeline's `initial_temperature`, `r₀` the radius at
//! `T₀`); its mass does not change. The die's radius follows the same law with the die's own α
//! (`Die(diameter:, thermal_expansion:)`), so a die that expands less than the powder squeezes
//! it on heating and releases it on cooling. While the temperature changes, a pair's approach
//! rate includes the radii's rates `ṙ = r₀ α Ṫ` (as the Kratos implementation of the sintering
//! law of Nosewicz et al. does): steps with an expanding powder use the general pair pass
//! ([`crate::forces::frictional`]), whose geometry takes them.

use crate::container::Walls;
use crate::forces::SolverBodies;
use crate::neighbour::VerletList;
use crate::process::Process;
use bevy_ecs::prelude::*;

/// The expansion coefficients of a run and their reference (a resource).
#[derive(Resource, Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ThermalExpansion {
    /// T₀, K: the temperature at which the radii are the pipeline's.
    pub reference_temperature: f64,
    /// α of the particles of each material id, 1/K.
    pub particles: Vec<f64>,
    /// α of the die, 1/K.
    pub die: f64,
    /// The die's radius at T₀, m (0 without a die).
    pub die_radius: f64,
}

impl ThermalExpansion {
    /// `1 + α (T − T₀)` for coefficient `alpha` at temperature `t` (K).
    #[inline]
    pub fn factor(&self, alpha: f64, t: f64) -> f64 {
        1.0 + alpha * (t - self.reference_temperature)
    }

    /// Whether the particles expand.
    pub fn particles_expand(&self) -> bool {
        self.particles.iter().any(|&a| a != 0.0)
    }

    /// The particles' solid volume at temperature `t` (K), from each material's at T₀
    /// (`by_material`, m³): `Σ V_m [1 + α_m (T − T₀)]³`, m³.
    pub fn solid_volume(&self, by_material: &[f64], t: f64) -> f64 {
        by_material
            .iter()
            .zip(&self.particles)
            .map(|(v, &a)| v * self.factor(a, t).powi(3))
            .sum()
    }
}

/// Set the radii (and their rates) and the die's radius for the step's temperature. Runs in the
/// step's preparation, after the solver view is gathered; nothing without expansion.
pub fn expand(
    process: Res<Process>,
    expansion: Res<ThermalExpansion>,
    mut bodies: ResMut<SolverBodies>,
    mut walls: ResMut<Walls>,
    mut verlet: ResMut<VerletList>,
) {
    let te = &*expansion;
    let t = process.temperature;
    if te.die != 0.0
        && let Walls::Die(d) = &mut *walls
    {
        d.geometry.radius = te.die_radius * te.factor(te.die, t);
    }
    if !te.particles_expand() {
        return;
    }
    let b = &mut *bodies;
    let n = b.r.len();
    // α of particle k: its material's (the first material's when all are of it)
    let alpha = |k: usize| te.particles[b.material.get(k).map_or(0, |&m| m as usize)];
    if b.r0.len() != n {
        // without reference radii (particles made outside the pipeline): the present ones
        b.r0 = (0..n).map(|k| b.r[k] / te.factor(alpha(k), t)).collect();
    }
    b.rdot.resize(n, 0.0);
    let mut largest = 0.0f64;
    for k in 0..n {
        let a = alpha(k);
        b.r[k] = b.r0[k] * te.factor(a, t);
        b.rdot[k] = b.r0[k] * (a * process.temperature_rate);
        largest = largest.max(b.r[k]);
    }
    // what the radii grew since the Verlet list was built is charged to its skin
    verlet.growth = (largest - verlet.r_max).max(0.0);
}
