//! Particle components: the ECS holds every particle's state. Within a run of steps the solver
//! advances its structure-of-arrays view ([`crate::forces::SolverBodies`], like Avian's solver
//! bodies) and writes the positions, velocities and forces back into these components whenever
//! they are read or edited: at every record, safe point, phase change and checkpoint, and after
//! [`crate::sim::Simulation::step`]. What a system or a user edits in them is copied into the
//! solver view at the start of the next step (change detection).

use crate::math::{Mat3, Vec3};
use bevy_ecs::prelude::*;

/// Stable index of a particle (its row in the solver's structure-of-arrays view).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct ParticleIndex(pub u32);

/// Centre position, m.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(summary_tick)]
pub struct Position(pub Vec3);

/// Velocity, m/s (half-step velocity of the central-difference scheme).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(summary_tick)]
pub struct Velocity(pub Vec3);

/// The radius at the pipeline's initial temperature, m: with thermal expansion the radius is
/// `r₀ [1 + α (T − T₀)]` ([`crate::thermal`]).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct ReferenceRadius(pub f64);

/// Angular velocity ω, rad/s (half-step, as [`Velocity`]). It changes only under the torques
/// of tangential contact forces (friction, rolling resistance, neck shear): spheres' orientations
/// are not tracked, so without those forces it is carried unchanged.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
#[component(summary_tick)]
pub struct AngularVelocity(pub Vec3);

/// Resultant force of the last step (eq. 2), N.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Force(pub Vec3);

/// An applied external force `F_ext` (eq. 2), N; constant until changed.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalForce(pub Vec3);

/// Radius, m.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(summary_tick)]
pub struct Radius(pub f64);

/// Physical (unscaled) mass, kg. Inertia is `mass × mass_scaling`.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(summary_tick)]
pub struct Mass(pub f64);

/// Index of the particle's material in the pipeline's materials (0 with a single `material`).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MaterialId(pub u16);

/// Per-particle stress σ_p (eq. 23), Pa, tension positive; updated at every record step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct ParticleStress(pub Mat3);
