//! The filling phase: a random loose cloud settles into a packing. See [`FillingPlugin`].
//!
//! Deposition is not quasi-static, so the phase picks its own time scale from the time step:
//! particles fall against a background drag at a terminal speed `v_t = 0.02 r_min / t_n`
//! (`t_n = √(m_max S / k_n)`), so that no impact overlaps more than about 2 % of the smallest
//! radius; the effective gravity is `β v_t` with the drag rate `β = 20 v_t / H`. Gravity-induced
//! overlaps at rest are then negligible against the radius, so the packing's geometry does not
//! depend on that choice. `Contract` moves the top punch (die) or shrinks the box (periodic) at
//! `v_t` until the target density. The phase ends when the kinetic energy has fallen below
//! 10⁻⁴ of `½ M v_t²`, once under the deposition gravity and once more after gravity is switched
//! off (so the packing sheds its gravity pre-stress); velocities are then zeroed and, after a pour, the top punch is placed
//! just touching the highest particle. Its clock is its own: process time stays at 0.

use super::ProcessPhase;
use crate::config::FillMethod;
use crate::container::Walls;
use crate::forces::SolverBodies;
use crate::math::Vec3;
use crate::neighbour::{PeriodicSpace, VerletList};
use crate::process::Process;
use crate::step::{PhysicsStep, StepSet, advancing};
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_state::prelude::*;

/// Parameters of the running fill.
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FillingState {
    /// The method.
    pub method: FillMethod,
    /// Terminal speed, m/s.
    pub terminal_speed: f64,
    /// Drag rate β, 1/s.
    pub drag: f64,
    /// Deposition gravity (pour only), m/s².
    pub gravity: f64,
    /// Contract target: top punch height (die) or box size (periodic).
    pub target: Vec3,
    /// The walls have reached their target.
    pub walls_done: bool,
    /// Deposition is over: gravity is off and the packing relaxes.
    pub relaxing: bool,
    /// Settling-time scale H / v_t, s.
    pub fall_time: f64,
}

/// Registers the deposition forces and the contracting walls, run only while filling.
pub struct FillingPlugin;

impl Plugin for FillingPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            PhysicsStep,
            (
                deposition_forces
                    .run_if(in_state(ProcessPhase::Filling))
                    .after(crate::step::external_forces)
                    .in_set(StepSet::BodyForces),
                contract_walls
                    .run_if(in_state(ProcessPhase::Filling))
                    .run_if(advancing)
                    .in_set(StepSet::Control),
            ),
        );
    }
}

fn deposition_forces(
    mut bodies: ResMut<SolverBodies>,
    fill: Res<FillingState>,
    process: Res<Process>,
) {
    let s = process.mass_scaling;
    let g = if matches!(fill.method, FillMethod::Pour) {
        fill.gravity
    } else {
        0.0
    };
    let b = &mut *bodies;
    for ((f, m), v) in b.f.iter_mut().zip(&b.m).zip(&b.v) {
        let inertia = m * s;
        *f -= v * (fill.drag * inertia);
        f.z -= inertia * g;
    }
}

pub fn contract_walls(
    mut walls: ResMut<Walls>,
    mut fill: ResMut<FillingState>,
    process: Res<Process>,
    mut verlet: ResMut<VerletList>,
    mut bodies: ResMut<SolverBodies>,
) {
    if fill.walls_done || !matches!(fill.method, FillMethod::Contract { .. }) {
        return;
    }
    let step = fill.terminal_speed * process.dt;
    match &mut *walls {
        Walls::Die(d) => {
            let target = fill.target.z;
            let top = (d.geometry.top - step).max(target);
            d.geometry.top_velocity = (top - d.geometry.top) / process.dt;
            d.geometry.top = top;
            if top <= target {
                d.geometry.top_velocity = 0.0;
                fill.walls_done = true;
            }
        }
        Walls::Periodic(p) => {
            // affine contraction of box and positions
            let size = p.size;
            let longest = size.max();
            let factor = ((longest - step) / longest).max(fill.target.x / size.x);
            let new = size * factor;
            for x in bodies.x.iter_mut() {
                *x *= factor;
            }
            *p = PeriodicSpace::new(new);
            verlet.contract(factor);
            if new.x <= fill.target.x * (1.0 + 1e-12) {
                fill.walls_done = true;
            }
        }
        Walls::Open => fill.walls_done = true,
    }
}
