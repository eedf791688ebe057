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

use super::{PhaseCheck, PhaseClock, ProcessPhase};
use crate::config::FillMethod;
use crate::container::Walls;
use crate::forces::SolverBodies;
use crate::math::Vec3;
use crate::measure::kinetic_energy;
use crate::neighbour::{PeriodicSpace, VerletList};
use crate::params::{FillScales, StepParams};
use crate::process::Process;
use crate::step::{MaterialRes, PhysicsStep, SpecimenInfo, StepSet, advancing};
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

/// Steps between two settling tests.
pub const SETTLE_TEST_EVERY: u64 = 200;

/// Registers the fill's set-up, its deposition forces and contracting walls, and its end
/// condition, run only while filling.
pub struct FillingPlugin;

impl Plugin for FillingPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(OnEnter(ProcessPhase::Filling), begin_filling);
        app.add_systems(PhaseCheck, settling.run_if(in_state(ProcessPhase::Filling)));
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

/// On entering the fill: its time scales, drag, deposition gravity and wall targets, at the
/// phase's mass scaling.
fn begin_filling(
    mut commands: Commands,
    material: Res<MaterialRes>,
    info: Res<SpecimenInfo>,
    walls: Res<Walls>,
    params: Res<StepParams>,
    settings: Res<super::PhaseSettings>,
) {
    let crate::config::Phase::Filling { method, .. } = &settings.0 else {
        return;
    };
    let method = *method;
    let (r_min, r_max) = info.radii;
    let m = &material.0;
    let v_t = FillScales::new(
        r_min,
        r_max,
        m.density,
        m.contact_stiffness,
        params.mass_scaling,
    )
    .terminal_speed;
    let (height, target) = match (&*walls, method) {
        (Walls::Die(d), FillMethod::Contract { target_density }) => (
            d.geometry.top,
            Vec3::new(0.0, 0.0, info.solid_volume / (d.area() * target_density)),
        ),
        (Walls::Die(d), FillMethod::Pour) => (d.geometry.top, Vec3::zeros()),
        (Walls::Periodic(b), FillMethod::Contract { target_density }) => {
            let phi = info.solid_volume / (b.size.x * b.size.y * b.size.z);
            (b.size.max(), b.size * (phi / target_density).cbrt())
        }
        _ => (r_max, Vec3::zeros()),
    };
    let drag = 20.0 * v_t / height;
    commands.insert_resource(FillingState {
        method,
        terminal_speed: v_t,
        drag,
        gravity: drag * v_t,
        target,
        walls_done: matches!(method, FillMethod::Pour),
        relaxing: false,
        fall_time: height / v_t,
    });
}

/// The fill's end condition, every [`SETTLE_TEST_EVERY`] steps: once the walls are done and
/// the particles have had the fall time, a kinetic energy below 10⁻⁴ of `½ M v_t²` switches the
/// deposition gravity off (the top punch is raised above the highest particle if it is lower)
/// and, the next time, ends the fill. A fill out of its step budget ends too, with a warning.
/// At its end the packing is put at rest and, after a pour, the top punch just touches it.
fn settling(
    mut clock: ResMut<PhaseClock>,
    mut fill: ResMut<FillingState>,
    mut walls: ResMut<Walls>,
    mut bodies: ResMut<SolverBodies>,
    mut verlet: ResMut<VerletList>,
    process: Res<Process>,
    params: Res<StepParams>,
) {
    let mut settled = false;
    if clock.steps.is_multiple_of(SETTLE_TEST_EVERY) && clock.steps > 0 {
        let ke = kinetic_energy(&bodies, params.mass_scaling);
        let total_m: f64 = bodies.m.iter().sum::<f64>() * params.mass_scaling;
        let scale = 0.5 * total_m * fill.terminal_speed * fill.terminal_speed;
        if fill.walls_done && process.filling_time > fill.fall_time && ke < 1e-4 * scale {
            if fill.relaxing {
                settled = true;
            } else {
                // deposited: switch the deposition gravity off and let the packing relax its
                // gravity pre-stress before it counts as settled
                fill.relaxing = true;
                fill.gravity = 0.0;
                let highest = bodies.highest_point();
                if let Walls::Die(d) = &mut *walls {
                    d.geometry.top = d.geometry.top.max(highest * 1.05);
                }
            }
        }
    }
    if !settled && !clock.planned_steps_taken() {
        return;
    }
    if !settled {
        clock
            .warnings
            .push("the fill did not settle within its step budget".into());
    }
    clock.over = true;
    // the settled packing at rest (edited like a hand edit: the Verlet list measures the
    // displacements again before it trusts itself), the punch just touching it after a pour
    for v in bodies.v.iter_mut() {
        *v = Vec3::zeros();
    }
    verlet.moved = None;
    let top = bodies.highest_point();
    if let Walls::Die(d) = &mut *walls {
        if matches!(fill.method, FillMethod::Pour) {
            d.geometry.top = top;
        }
        d.geometry.top_velocity = 0.0;
    }
}

pub fn deposition_forces(
    mut bodies: ResMut<SolverBodies>,
    fill: Res<FillingState>,
    params: Res<StepParams>,
) {
    let s = params.mass_scaling;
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
    params: Res<StepParams>,
    mut verlet: ResMut<VerletList>,
    mut bodies: ResMut<SolverBodies>,
) {
    if fill.walls_done || !matches!(fill.method, FillMethod::Contract { .. }) {
        return;
    }
    let step = fill.terminal_speed * params.dt;
    match &mut *walls {
        Walls::Die(d) => {
            let target = fill.target.z;
            let top = (d.geometry.top - step).max(target);
            d.geometry.top_velocity = (top - d.geometry.top) / params.dt;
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
        Walls::Open | Walls::Floor(_) => fill.walls_done = true,
    }
}
