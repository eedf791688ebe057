//! The simulation: builds the ECS app from a pipeline and drives it through its phases.

use crate::checkpoint::{self, Checkpoint, RunCursor};
use crate::components::*;
use crate::config::Cadence;
use crate::config::{Container, FillMethod, LoadedPipeline, Phase, Pipeline, Powder};
use crate::contact::LawChoice;
use crate::container::{DieState, PunchServo, Walls, outside};
use crate::error::{Error, InputError, RunError, locate_field};
use crate::forces::{DieGeometry, SolverBodies};
use crate::math::Vec3;
use crate::measure::{Sample, kinetic_energy, sphere_volume};
use crate::neighbour::ContactList;
use crate::neighbour::{PeriodicSpace, VerletList};
use crate::phases::filling::FillingState;
use crate::phases::{PhasePlugins, ProcessPhase};
use crate::powder::{ParticleInit, Region, random_loose_cloud, rng, sample_radii};
use crate::process::{ActivePhase, Process, StepMode, choose_time_step};
use crate::record::{ParticleSnapshot, Recorder};
use crate::step::{MaterialRes, PhysicsStep, SpecimenInfo, StepPlugin, StepTally, solid_volume};
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_state::app::StatesPlugin;
use bevy_state::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Verlet skin as a fraction of the smallest radius (2.8 µm for the benchmark's 7 µm spheres,
/// near the 3 µm of the LAMMPS and LIGGGHTS runs of `bench/CASE.md`). The die walls' list
/// (`forces::NearWalls`) takes the particles within it of a wall.
pub const SKIN: f64 = 0.4;

/// Solid fraction of the random loose cloud a generated powder starts from.
pub const CLOUD_DENSITY: f64 = 0.30;

/// The plan of one phase, resolved before the run.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PhasePlan {
    /// Lower-case name.
    #[serde(
        serialize_with = "crate::checkpoint::static_name::serialize",
        deserialize_with = "crate::checkpoint::static_name::deserialize"
    )]
    pub name: crate::checkpoint::StaticName,
    /// Time step, s.
    pub dt: f64,
    /// Critical time step of a pair, s.
    pub critical_dt: f64,
    /// Stable limit for any packing, s (a `Fixed` step above it is refused).
    pub stable_dt: f64,
    /// Mass scaling.
    pub mass_scaling: f64,
    /// Steps (for filling: the budget).
    pub steps: u64,
    /// Duration, s (filling: its own clock's budget).
    pub duration: f64,
}

/// Per-phase results for the summary table.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PhaseSummary {
    /// Lower-case name.
    #[serde(
        serialize_with = "crate::checkpoint::static_name::serialize",
        deserialize_with = "crate::checkpoint::static_name::deserialize"
    )]
    pub name: crate::checkpoint::StaticName,
    /// Process time spent, s (filling: its own clock).
    pub duration: f64,
    /// Steps taken.
    pub steps: u64,
    /// The plan.
    pub plan: PhasePlan,
    /// State at the phase's end.
    pub last: Sample,
    /// Largest kinetic / elastic energy ratio among the phase's samples.
    pub max_energy_ratio: f64,
    /// Period of the specimen's lowest axial mode over the phase duration.
    pub period_ratio: f64,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Warnings raised.
    pub warnings: Vec<String>,
}

/// The result of a whole run.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct RunSummary {
    /// One entry per phase.
    pub phases: Vec<PhaseSummary>,
    /// Every `/process` sample, in order.
    pub samples: Vec<Sample>,
}

/// Progress reporting hook (the command line shows a bar; tests pass `()`).
pub trait Progress {
    /// Called every few hundred steps.
    fn update(&mut self, _phase: &str, _time: f64, _steps_done: u64, _steps_total: u64) {}
    /// Called when a phase ends.
    fn phase_done(&mut self, _summary: &PhaseSummary) {}
}

impl Progress for () {}

/// A simulation built from a pipeline.
pub struct Simulation {
    /// The bevy app holding the world and the schedules.
    pub app: App,
    /// Set to a signal number to stop the run at the next check (see [`crate::interrupt`]).
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
    /// What the run has done so far (kept when it fails).
    pub summary: RunSummary,
    /// The pipeline.
    pub pipeline: Pipeline,
    /// Resolved phase plans.
    pub plans: Vec<PhasePlan>,
    /// Where checkpoints go (`None`: none are written).
    pub checkpoint_path: Option<PathBuf>,
    loaded: LoadedPipeline,
    pending_cursor: Option<RunCursor>,
    last_checkpoint: Instant,
}

/// Steps between two safe points (signal, checkpoint and energy-growth checks).
pub const SAFE_POINT_EVERY: u64 = 32;

/// The most steps a phase may take (at a microsecond a step, about 30 years): a duration
/// beyond it is refused as bad input, where the step count would otherwise overflow and the
/// step be stretched to fit.
pub const MAX_PHASE_STEPS: f64 = 1e15;

/// `next` (a record time) moved past `now` by steps of `every`: by repeated addition, as the
/// recordings' cadence always was, and straight to after `now` when that would take more than
/// a thousand additions (a step longer than the cadence, or an `every` too small to move `next`
/// in floating point), so that the loop always ends.
fn advance_past(next: &mut f64, every: f64, now: f64) {
    for _ in 0..1000 {
        if *next > now {
            return;
        }
        *next += every;
    }
    if *next <= now {
        *next = (now + every).max(now.next_up());
    }
}

/// What a phase's record cadence costs when it is finer than the phase's time step: the
/// `/process` sample (the stress homogenisation) and, with a Rerun or MCAP recorder, the
/// particle snapshot are then taken at every step. It runs, so it is a warning, not an error
/// (`sinterdem check` prints it before the run, the run's summary after).
pub fn cadence_warnings(
    plan: &PhasePlan,
    every: f64,
    particles_every: f64,
    snapshots: bool,
) -> Vec<String> {
    let mut w = Vec::new();
    if plan.name == "filling" || plan.steps == 0 {
        return w;
    }
    let dt = plan.dt;
    if every < dt {
        w.push(format!(
            "record.every ({every:.3e} s) is shorter than the time step ({dt:.3e} s): every step \
             is sampled and its stresses averaged"
        ));
    }
    if snapshots && particles_every < dt {
        w.push(format!(
            "record.particles_every ({particles_every:.3e} s) is shorter than the time step \
             ({dt:.3e} s): every particle is recorded at every step"
        ));
    }
    w
}

impl Simulation {
    /// Build the world: particles, container, resources, schedules.
    pub fn new(loaded: &LoadedPipeline) -> Result<Self, Error> {
        let p = loaded.pipeline.clone();
        let field_err = |field: &str, msg: String| -> InputError {
            let (line, col) = locate_field(&loaded.source, field);
            InputError::new(&loaded.path, line, col, field, msg)
        };
        let mut g = rng(p.seed);
        let filling = match p.phases.first() {
            Some(Phase::Filling { method, .. }) => Some(*method),
            _ => None,
        };
        // particles
        let mut particles: Vec<ParticleInit> = match &p.powder {
            Powder::Powder { count, radius } => {
                let radii = sample_radii(radius, *count, &mut g);
                let vs: f64 = solid_volume(&radii);
                let region = match &p.container {
                    Container::Die { diameter } => {
                        let area = std::f64::consts::PI * diameter * diameter / 4.0;
                        Region::Cylinder {
                            radius: diameter / 2.0,
                            z0: 0.0,
                            // at least a few of the largest diameters, for tiny counts and wide size ratios
                            z1: (vs / (area * CLOUD_DENSITY)).max(3.0 * radii[0]),
                        }
                    }
                    Container::PeriodicBox { size } => {
                        let mut l = Vec3::new(size.0, size.1, size.2);
                        let phi = vs / (l.x * l.y * l.z);
                        if matches!(filling, Some(FillMethod::Contract { .. }))
                            && phi > CLOUD_DENSITY
                        {
                            l *= (phi / CLOUD_DENSITY).cbrt();
                        }
                        Region::PeriodicBox { size: l }
                    }
                    Container::Open => Region::Cube {
                        side: (vs / CLOUD_DENSITY).cbrt(),
                    },
                };
                if let Region::PeriodicBox { size } = region {
                    let r_max = radii[0];
                    if size.min() < 2.0 * (2.0 * r_max) * 1.2 {
                        return Err(field_err(
                            "container.size",
                            format!("the box must be larger than 5 diameters of the largest particle ({:.3e} m)", 2.0 * r_max),
                        )
                        .into());
                    }
                }
                random_loose_cloud(&radii, region, &mut g).map_err(|placed| {
                    field_err(
                        "powder.count",
                        format!(
                            "the powder cannot fit the container: only {placed} of {count} particles \
                             found room in a loose cloud (solid fraction {CLOUD_DENSITY}); use a \
                             larger container, fewer particles or Filling(method: Contract(…))"
                        ),
                    )
                })?
            }
            Powder::File(file) => {
                let path = if file.is_relative() {
                    loaded
                        .path
                        .parent()
                        .unwrap_or(std::path::Path::new("."))
                        .join(file)
                } else {
                    file.clone()
                };
                if !path.is_file() {
                    return Err(field_err(
                        "powder",
                        format!(
                            "cannot read the packing file {}: no such file",
                            path.display()
                        ),
                    )
                    .into());
                }
                crate::powder::read_packing_csv(&path)?
            }
            Powder::Particles(rows) => {
                let v = crate::powder::from_rows(rows);
                if v.is_empty() {
                    return Err(
                        field_err("powder", "Particles([...]) holds no particle".into()).into(),
                    );
                }
                if let Some(k) = v
                    .iter()
                    .position(|q| !(q.radius > 0.0 && q.radius.is_finite()))
                {
                    return Err(field_err(
                        "powder",
                        format!("particle {k} needs a positive radius"),
                    )
                    .into());
                }
                v
            }
        };
        if !matches!(p.powder, Powder::Particles(_)) {
            spatial_order(&mut particles);
        }
        let n = particles.len();
        let radii: Vec<f64> = particles.iter().map(|q| q.radius).collect();
        let vs = solid_volume(&radii);
        let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let mean_radius = radii.iter().sum::<f64>() / n as f64;
        // container
        let walls = match &p.container {
            Container::Die { diameter } => {
                let radius = diameter / 2.0;
                for (k, q) in particles.iter().enumerate() {
                    let rho = (q.position.x.powi(2) + q.position.y.powi(2)).sqrt();
                    if rho + q.radius > radius * (1.0 + 1e-9)
                        || q.position.z - q.radius < -1e-9 * radius
                    {
                        return Err(field_err(
                            "powder",
                            format!(
                                "particle {k} at {:?} lies outside the die",
                                q.position.as_slice()
                            ),
                        )
                        .into());
                    }
                }
                let top = particles
                    .iter()
                    .map(|q| q.position.z + q.radius)
                    .fold(0.0, f64::max);
                Walls::Die(DieState {
                    geometry: DieGeometry {
                        radius,
                        top,
                        top_velocity: 0.0,
                    },
                    servo: PunchServo::default(),
                    last: Default::default(),
                })
            }
            Container::PeriodicBox { size } => {
                let mut l = Vec3::new(size.0, size.1, size.2);
                if matches!(filling, Some(FillMethod::Contract { .. })) {
                    let phi = vs / (l.x * l.y * l.z);
                    if phi > CLOUD_DENSITY {
                        l *= (phi / CLOUD_DENSITY).cbrt();
                    }
                }
                if l.min() < 5.0 * r_max {
                    return Err(field_err(
                        "container.size",
                        format!("the box must be larger than 5 radii of the largest particle ({:.3e} m)", r_max),
                    )
                    .into());
                }
                for q in particles.iter_mut() {
                    for k in 0..3 {
                        q.position[k] = q.position[k].rem_euclid(l[k]);
                    }
                }
                Walls::Periodic(PeriodicSpace::new(l))
            }
            Container::Open => Walls::Open,
        };
        // phase plans
        let m_min = p.material.density * sphere_volume(r_min);
        // the specimen's lowest natural period at S = 1, for Auto mass scaling: the axial mode
        // of the die column at a packed height (solid fraction 0.6), or across the box
        let period_at_one = {
            let height = match (&walls, &p.container) {
                (Walls::Die(d), _) => {
                    let packed = vs / (d.area() * 0.6);
                    if filling.is_some() {
                        packed.min(d.geometry.top)
                    } else {
                        d.geometry.top
                    }
                }
                (_, Container::PeriodicBox { size }) => size.2,
                _ => 0.0,
            };
            PunchServo::axial_period(
                p.material.contact_stiffness,
                mean_radius,
                p.material.density,
                1.0,
                height,
            )
        };
        let mut plans = Vec::new();
        for (k, ph) in p.phases.iter().enumerate() {
            let (integ, field) = match ph.integrator() {
                Some(i) => (i, format!("phases.{k}.integrator.time_step")),
                None => (p.integrator, "integrator.time_step".to_string()),
            };
            let phase_duration = ph.spec().map_or(0.0, |s| s.duration);
            let mass_scaling = integ.mass_scaling.resolve(phase_duration, period_at_one);
            let (dt, critical) =
                choose_time_step(&integ.time_step, mass_scaling, m_min, &p.material)
                    .map_err(|m| field_err(&field, m))?;
            let (steps, duration, dt) = match ph.spec() {
                Some(s) if s.duration > 0.0 => {
                    let steps = (s.duration / dt - 1e-9).ceil().max(1.0);
                    if steps > MAX_PHASE_STEPS {
                        return Err(field_err(
                            &format!("phases.{k}.duration"),
                            format!(
                                "{:.3e} s at a time step of {dt:.3e} s would take {steps:.1e} \
                                 steps, more than the {MAX_PHASE_STEPS:.0e} a phase may take; \
                                 shorten the phase, lengthen the step or raise the mass scaling",
                                s.duration
                            ),
                        )
                        .into());
                    }
                    let steps = steps as u64;
                    let dt = s.duration / steps as f64;
                    if !dt.is_normal() {
                        // a duration of a few subnormal seconds, taken in one step that small
                        return Err(field_err(
                            &format!("phases.{k}.duration"),
                            format!(
                                "{:.3e} s is too short to take a step of: its step would be \
                                 {dt:.3e} s, below the smallest normal float",
                                s.duration
                            ),
                        )
                        .into());
                    }
                    (steps, s.duration, dt)
                }
                Some(_) => (0, 0.0, dt),
                None => {
                    // filling budget: see phases::filling
                    let m_max = p.material.density * sphere_volume(r_max);
                    let t_n = (m_max * mass_scaling / p.material.contact_stiffness).sqrt();
                    let v_t = 0.02 * r_min / t_n;
                    let height = match &walls {
                        Walls::Die(d) => d.geometry.top,
                        Walls::Periodic(b) => b.size.max(),
                        Walls::Open => 0.0,
                    };
                    let budget = 40.0 * height / v_t;
                    let steps = (budget / dt).ceil();
                    // a NaN count (an open container's zero height at no speed) is refused too
                    if steps.is_nan() || steps > MAX_PHASE_STEPS {
                        return Err(field_err(
                            &format!("phases.{k}"),
                            format!(
                                "the fill's step budget comes out as {steps:.1e} steps (the time \
                                 to settle from a height of {height:.3e} m at a contact period of \
                                 {t_n:.3e} s, at a time step of {dt:.3e} s), more than the \
                                 {MAX_PHASE_STEPS:.0e} a phase may take; check \
                                 material.contact_stiffness, material.density, powder.radius \
                                 and the filling's mass scaling"
                            ),
                        )
                        .into());
                    }
                    (steps as u64, budget, dt)
                }
            };
            plans.push(PhasePlan {
                name: ph.name(),
                dt,
                critical_dt: critical,
                stable_dt: crate::process::stable_time_step(m_min, &p.material, mass_scaling),
                mass_scaling,
                steps,
                duration,
            });
        }
        // the app
        let mut app = App::new();
        app.add_plugins(StatesPlugin);
        app.init_state::<ProcessPhase>();
        app.add_plugins((StepPlugin, PhasePlugins));
        app.insert_resource(MaterialRes(p.material.clone()));
        app.insert_resource(Process::new(
            p.initial_temperature,
            p.initial_pressure,
            &p.material,
        ));
        app.insert_resource(walls);
        app.insert_resource(VerletList::new(SKIN * r_min));
        app.insert_resource(SpecimenInfo {
            solid_volume: vs,
            mean_radius,
            fields: (p.record.layers, p.record.rings),
        });
        let world = app.world_mut();
        for (k, q) in particles.iter().enumerate() {
            world.spawn((
                ParticleIndex(k as u32),
                Position(q.position),
                Velocity(q.velocity),
                Force::default(),
                Radius(q.radius),
                Mass(p.material.density * sphere_volume(q.radius)),
                MaterialId(0),
                ParticleStress::default(),
            ));
        }
        app.finish();
        app.cleanup();
        Ok(Simulation {
            app,
            interrupt: None,
            summary: RunSummary::default(),
            pipeline: p,
            plans,
            checkpoint_path: None,
            loaded: loaded.clone(),
            pending_cursor: None,
            last_checkpoint: Instant::now(),
        })
    }

    /// The pipeline this simulation was built from.
    pub fn loaded(&self) -> &LoadedPipeline {
        &self.loaded
    }

    /// Number of particles.
    pub fn particle_count(&mut self) -> usize {
        let w = self.app.world_mut();
        w.query::<&ParticleIndex>().iter(w).len()
    }

    /// Enter phase `k`: resolve its profile, integrator and state.
    pub fn begin_phase(&mut self, k: usize) {
        let ph = self.pipeline.phases[k].clone();
        let plan = self.plans[k].clone();
        self.sync_components();
        let world = self.app.world_mut();
        {
            let mut process = world.resource_mut::<Process>();
            let (t0, p0) = (process.temperature, process.pressure);
            let spec = ph.spec();
            let start_time = process.time;
            process.phase = Some(ActivePhase {
                index: k,
                name: ph.name(),
                start_time,
                duration: plan.duration,
                temperature: (t0, spec.and_then(|s| s.temperature).unwrap_or(t0)),
                pressure: (p0, spec.and_then(|s| s.pressure).unwrap_or(p0)),
                forced_law: spec
                    .and_then(|s| s.contact.as_deref())
                    .and_then(LawChoice::from_name),
            });
            if matches!(ph, Phase::Filling { .. }) {
                process.phase.as_mut().unwrap().duration = 0.0;
                process.phase.as_mut().unwrap().temperature.1 = t0;
                process.phase.as_mut().unwrap().pressure.1 = p0;
            }
            process.dt = plan.dt;
            let previous = std::mem::replace(&mut process.mass_scaling, plan.mass_scaling);
            process.gravity = spec.and_then(|s| s.gravity);
            // a phase with another mass scaling: the inertia m·S changes at once. In a heavier
            // phase the particles keep their momentum (v ← v S_old/S_new), as a body whose mass
            // is increased at rest does, so it does not start with a burst of kinetic energy. In
            // a lighter one they keep their velocity: momentum would multiply it by S_old/S_new
            // (27 000 for a 10 s hold after a 27.5 min heating) and blow the packing apart in a
            // few steps. Either way the kinetic energy ½ m S v² does not grow.
            // The punch moves with its particles: its last velocity, which the wall damping
            // reads until the servo's first update, follows the same rule. Left at a light
            // phase's speed, it met the heavy phase's damping (∝ √S) in a force of 4e5 N.
            if k > 0 && previous < plan.mass_scaling {
                let factor = previous / plan.mass_scaling;
                for mut v in world.query::<&mut Velocity>().iter_mut(world) {
                    v.0 *= factor;
                }
                if let Walls::Die(d) = &mut *world.resource_mut::<Walls>() {
                    d.geometry.top_velocity *= factor;
                }
            }
        }
        if let Phase::Filling { method, .. } = ph {
            self.begin_filling(method, &plan);
        }
        // the punch controller carries its state across phases: the control is continuous
        let world = self.app.world_mut();
        world
            .resource_mut::<NextState<ProcessPhase>>()
            .set(ProcessPhase::of(&ph));
        world.run_schedule(StateTransition);
        self.set_history_policy(k);
        self.refresh_bodies();
    }

    /// Decide for the steps of phase `k` on (from the current temperature, as at the phase's
    /// start or a resume within it) whether the force loop keeps the contacts' history
    /// ([`crate::step::HistoryPolicy`]): it does if some remaining phase can use a law with
    /// [`crate::contact::ContactLaw::HISTORY`] — its forced law, or the temperature rule at
    /// the highest temperature of its (linear) profile — or if some contact already has a
    /// permanent overlap or a bond.
    fn set_history_policy(&mut self, k: usize) {
        let world = self.app.world_mut();
        let material = &self.pipeline.material;
        let mut t = world.resource::<Process>().temperature;
        let mut later = false;
        for ph in &self.pipeline.phases[k.min(self.pipeline.phases.len())..] {
            let spec = ph.spec();
            let end = spec.and_then(|s| s.temperature).unwrap_or(t);
            let law = spec
                .and_then(|s| s.contact.as_deref())
                .and_then(LawChoice::from_name)
                .unwrap_or_else(|| LawChoice::for_temperature(material, t.max(end)));
            later |= law.history();
            t = end;
        }
        let kept = world
            .resource::<ContactList>()
            .state
            .iter()
            .any(|s| s.bonded || s.rest_overlap != 0.0);
        world.resource_mut::<crate::step::HistoryPolicy>().commit = later || kept;
    }

    /// Copy into the solver view what was edited in the particles' components (the step's
    /// first system does the same; this is for reading the solver view before a step).
    fn refresh_bodies(&mut self) {
        self.app
            .world_mut()
            .run_system_cached(crate::step::gather_bodies)
            .expect("the gather system runs on the simulation's world");
    }

    fn begin_filling(&mut self, method: FillMethod, plan: &PhasePlan) {
        let world = self.app.world_mut();
        let material = world.resource::<MaterialRes>().0.clone();
        let info = world.resource::<SpecimenInfo>().clone();
        let radii: Vec<f64> = world.query::<&Radius>().iter(world).map(|r| r.0).collect();
        let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let m_max = material.density * sphere_volume(r_max);
        let t_n = (m_max * plan.mass_scaling / material.contact_stiffness).sqrt();
        let v_t = 0.02 * r_min / t_n;
        let walls = world.resource::<Walls>().clone();
        let (height, target) = match (&walls, method) {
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
        world.insert_resource(FillingState {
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

    /// Run one pass of the step schedule in `mode`; the particles' components are current
    /// afterwards.
    pub fn step(&mut self, mode: StepMode) {
        self.run_step(mode);
        self.sync_components();
    }

    /// Advance `steps` steps as the run loop does (the components are written back once, at
    /// the end).
    pub fn advance(&mut self, steps: u64) {
        let _warm = crate::workers::KeepWarm::start(self.particle_count());
        for _ in 0..steps {
            self.run_step(StepMode::Advance);
        }
        self.sync_components();
    }

    /// One pass of the step schedule; after an advancing step the particles' components lag
    /// behind the solver view until [`Simulation::sync_components`].
    fn run_step(&mut self, mode: StepMode) {
        let world = self.app.world_mut();
        world.resource_mut::<Process>().mode = mode;
        world.run_schedule(PhysicsStep);
        world.resource_mut::<Process>().mode = StepMode::Advance;
    }

    /// Copy the solver's state into the particles' components (positions, velocities, forces)
    /// if it advanced since the last copy. The run loop calls it wherever it reads or edits the
    /// components: records, safe points, phase changes, checkpoints and the end of the run.
    pub fn sync_components(&mut self) {
        self.app
            .world_mut()
            .run_system_cached(crate::step::write_back)
            .expect("the write-back system runs on the simulation's world");
    }

    /// Stop with [`Error::Interrupted`] if a signal arrived.
    fn check_interrupt(&self) -> Result<(), Error> {
        let Some(flag) = &self.interrupt else {
            return Ok(());
        };
        let signal = flag.load(std::sync::atomic::Ordering::Relaxed);
        if signal == 0 {
            return Ok(());
        }
        let p = self.app.world().resource::<Process>();
        let name = if signal == 15 { "SIGTERM" } else { "SIGINT" };
        Err(Error::Interrupted {
            signal: signal as i32,
            message: format!(
                "interrupted by {name} at step {}, process time {:.3} s, in phase {} ({}); recordings are closed and hold the run up to here",
                p.step,
                p.time,
                p.phase.as_ref().map_or(0, |ph| ph.index + 1),
                p.phase.as_ref().map_or("setup", |ph| ph.name),
            ),
        })
    }

    /// One advancing step, failing on a non-finite position.
    fn advance_checked(&mut self) -> Result<(), RunError> {
        self.run_step(StepMode::Advance);
        if self
            .app
            .world()
            .resource::<StepTally>()
            .non_finite
            .is_some()
        {
            self.health(None)?;
        }
        Ok(())
    }

    /// Evaluate the current state (forces and measurement, nothing moves) and return the sample.
    pub fn evaluate(&mut self) -> Sample {
        self.step(StepMode::Evaluate);
        self.app.world().resource::<Sample>().clone()
    }

    /// Check for a numerical blow-up: non-finite values, particles outside the container.
    pub fn health(&mut self, sample: Option<&Sample>) -> Result<(), RunError> {
        let world = self.app.world_mut();
        let process = world.resource::<Process>().clone();
        let where_ = |i: usize| {
            format!(
                "at step {}, process time {:.6} s (phase {}), particle {i}",
                process.step,
                process.time,
                process.phase.as_ref().map_or("setup", |p| p.name)
            )
        };
        if let Some(i) = world.resource::<StepTally>().non_finite {
            return Err(RunError {
                message: format!(
                    "numerical instability: non-finite position {}; reduce the time step \
                     (integrator.time_step) or increase the mass scaling",
                    where_(i)
                ),
            });
        }
        if let Some(s) = sample {
            let values = [
                s.kinetic_energy,
                s.relative_density,
                s.punch_stress,
                s.stress.norm(),
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(RunError {
                    message: format!(
                        "numerical instability: non-finite measurement {}",
                        where_(0)
                    ),
                });
            }
            let walls = world.resource::<Walls>().clone();
            let bodies = world.resource::<SolverBodies>();
            if let Some(i) = bodies
                .x
                .iter()
                .zip(&bodies.r)
                .position(|(x, r)| outside(&walls, x, *r))
            {
                return Err(RunError {
                    message: format!(
                        "numerical instability: a particle left the container {}; reduce the time \
                         step or the loading rate",
                        where_(i)
                    ),
                });
            }
            if s.max_relative_overlap > 1.0 {
                return Err(RunError {
                    message: format!(
                        "numerical instability: an overlap exceeds the particle radius {}",
                        where_(0)
                    ),
                });
            }
        }
        Ok(())
    }

    /// Run every phase, feeding `recorders`; returns the summary.
    pub fn run(
        &mut self,
        recorders: &mut [Box<dyn Recorder>],
        progress: &mut dyn Progress,
    ) -> Result<RunSummary, Error> {
        let result = {
            // the other threads poll for work through the run instead of sleeping between the
            // parallel sections of each step
            let _warm = crate::workers::KeepWarm::start(self.particle_count());
            self.run_inner(recorders, progress)
        };
        self.sync_components();
        for r in recorders.iter_mut() {
            let _ = r.finish();
        }
        result
    }

    fn record(
        &mut self,
        recorders: &mut [Box<dyn Recorder>],
        sample: Sample,
        particles: bool,
    ) -> Result<(), Error> {
        let io = |e: std::io::Error| RunError {
            message: format!("cannot write a recording: {e}"),
        };
        for r in recorders.iter_mut() {
            r.process(&sample).map_err(io)?;
        }
        if particles && !recorders.is_empty() {
            let world = self.app.world_mut();
            let bodies = world.resource::<SolverBodies>().clone();
            let mut mean = vec![0.0; bodies.x.len()];
            for (i, s) in world
                .query::<(&ParticleIndex, &ParticleStress)>()
                .iter(world)
            {
                mean[i.0 as usize] = s.0.trace() / 3.0;
            }
            let snap = ParticleSnapshot {
                time: sample.time,
                step: sample.step,
                positions: &bodies.x,
                radii: &bodies.r,
                mean_stress: &mean,
            };
            for r in recorders.iter_mut() {
                r.particles(&snap).map_err(io)?;
            }
        }
        self.summary.samples.push(sample);
        Ok(())
    }

    fn run_inner(
        &mut self,
        recorders: &mut [Box<dyn Recorder>],
        progress: &mut dyn Progress,
    ) -> Result<RunSummary, Error> {
        let io = |e: std::io::Error| RunError {
            message: format!("cannot write a recording: {e}"),
        };
        let resumed = self.pending_cursor.take();
        let mut c = match &resumed {
            Some(c) => {
                // the recordings start with what was recorded before the checkpoint
                for (j, &(t, step, first)) in c.phase_starts.iter().enumerate() {
                    let last = c
                        .phase_starts
                        .get(j + 1)
                        .map_or(self.summary.samples.len(), |n| n.2);
                    for r in recorders.iter_mut() {
                        r.phase_started(self.plans[j].name, t, step).map_err(io)?;
                        for sample in &self.summary.samples[first..last] {
                            r.process(sample).map_err(io)?;
                        }
                    }
                }
                c.clone()
            }
            None => {
                self.summary = RunSummary::default();
                RunCursor::default()
            }
        };
        let every = self.pipeline.record.every;
        let particles_every = self.pipeline.record.particles_every;
        let total_steps: u64 = self
            .plans
            .iter()
            .filter(|p| p.name != "filling")
            .map(|p| p.steps)
            .sum();
        let first_phase = c.phase;
        for k in first_phase..self.pipeline.phases.len() {
            let wall = Instant::now();
            let plan = self.plans[k].clone();
            if !(resumed.is_some() && k == first_phase) {
                self.begin_phase(k);
                let p = self.app.world().resource::<Process>();
                c.phase = k;
                c.step_in_phase = 0;
                c.energies.clear();
                c.last_recorded_step = u64::MAX;
                c.warnings.clear();
                c.warnings.extend(cadence_warnings(
                    &plan,
                    every,
                    particles_every,
                    self.pipeline.record.rerun || self.pipeline.record.mcap,
                ));
                c.wall_seconds = 0.0;
                c.phase_start = (p.time, p.step);
                c.phase_starts
                    .push((p.time, p.step, self.summary.samples.len()));
                for r in recorders.iter_mut() {
                    r.phase_started(plan.name, p.time, p.step).map_err(io)?;
                }
                // a new mass scaling changes every kinetic energy at once: the growth check
                // compares with the state at the phase's start under the new S
                c.fast_ratio = self.fastest_particle().0;
            }
            let (t_start, step_start) = c.phase_start;
            if plan.name == "filling" {
                self.run_filling(&plan, &mut c, wall, progress)?;
            } else {
                while c.step_in_phase < plan.steps {
                    let s = c.step_in_phase;
                    if s % SAFE_POINT_EVERY == 0 {
                        self.safe_point(&mut c, wall)?;
                    }
                    let time = self.app.world().resource::<Process>().time;
                    if time + 0.5 * plan.dt >= c.next_record {
                        let sample = self.evaluate();
                        self.health(Some(&sample))?;
                        c.energies
                            .push((sample.kinetic_energy, sample.elastic_energy));
                        let particles = time + 0.5 * plan.dt >= c.next_particles;
                        if particles {
                            advance_past(
                                &mut c.next_particles,
                                particles_every,
                                time + 0.5 * plan.dt,
                            );
                        }
                        c.last_recorded_step = sample.step;
                        self.record(recorders, sample, particles)?;
                        advance_past(&mut c.next_record, every, time + 0.5 * plan.dt);
                    }
                    self.advance_checked()?;
                    c.steps_done += 1;
                    c.step_in_phase += 1;
                    if s % 256 == 0 {
                        progress.update(
                            plan.name,
                            self.app.world().resource::<Process>().time,
                            c.steps_done,
                            total_steps,
                        );
                    }
                }
            }
            let sample = self.evaluate();
            self.health(Some(&sample))?;
            if sample.step != c.last_recorded_step {
                c.energies
                    .push((sample.kinetic_energy, sample.elastic_energy));
                let time = sample.time;
                // the next records past this one by half the next phase's step, as that phase's
                // steps test them: not at its first step (this same state), and not half of this
                // phase's step late (which once hid the first 0.3 s of a 1 s sintering after a
                // heating of 0.57 s steps)
                let next_dt = self.plans.get(k + 1).map_or(plan.dt, |p| p.dt);
                let particles =
                    time + 0.5 * plan.dt >= c.next_particles || k + 1 == self.pipeline.phases.len();
                if particles {
                    advance_past(&mut c.next_particles, particles_every, time + 0.5 * next_dt);
                }
                self.record(recorders, sample.clone(), particles)?;
                advance_past(&mut c.next_record, every, time + 0.5 * next_dt);
            }
            let energies = &c.energies;
            let mut warnings = std::mem::take(&mut c.warnings);
            let max_ratio = energy_ratio(energies);
            let process = self.app.world().resource::<Process>().clone();
            let duration = if plan.name == "filling" {
                process.filling_time
            } else {
                process.time - t_start
            };
            let period_ratio = self.column_period() / plan.duration.max(f64::MIN_POSITIVE);
            if plan.name != "filling" && plan.duration > 0.0 {
                // calibrated on the NiAl study of docs/performance.md: at a typical ratio of
                // 1e-2 the stresses differ from a run with 10× less mass scaling by ≤ 1.2 % of
                // the load; the warning starts at three times that
                let typical = median_energy_ratio(energies);
                if typical > 3e-2 {
                    warnings.push(format!(
                        "not quasi-static: the kinetic energy is typically {:.1e} of the elastic energy; lower the mass scaling",
                        typical
                    ));
                }
                let ph = self.app.world().resource::<Process>().phase.clone();
                let ramps = ph.is_some_and(|p| {
                    p.temperature.0 != p.temperature.1 || p.pressure.0 != p.pressure.1
                });
                if ramps && period_ratio > 0.05 && self.app.world().resource::<Walls>().is_die() {
                    warnings.push(format!(
                        "not quasi-static: the specimen's natural period is {:.1} % of the phase duration; lower the mass scaling",
                        100.0 * period_ratio
                    ));
                }
            }
            let ps = PhaseSummary {
                name: plan.name,
                duration,
                steps: process.step - step_start,
                plan: plan.clone(),
                last: sample,
                max_energy_ratio: max_ratio,
                period_ratio,
                wall_seconds: c.wall_seconds + wall.elapsed().as_secs_f64(),
                warnings,
            };
            progress.phase_done(&ps);
            self.summary.phases.push(ps);
        }
        let world = self.app.world_mut();
        world
            .resource_mut::<NextState<ProcessPhase>>()
            .set(ProcessPhase::Finished);
        world.run_schedule(StateTransition);
        Ok(self.summary.clone())
    }

    /// Between two steps: stop on a signal (writing a checkpoint), write a periodic checkpoint,
    /// and watch for energy growth.
    fn safe_point(&mut self, c: &mut RunCursor, phase_wall: Instant) -> Result<(), Error> {
        if let Err(e) = self.check_interrupt() {
            let Error::Interrupted { signal, message } = e else {
                return Err(e);
            };
            let message = match self.write_checkpoint(c, phase_wall) {
                Some(Ok(path)) => format!(
                    "{message}; checkpoint written: continue with `sinterdem run {} --resume {}`",
                    self.loaded.path.display(),
                    path.display()
                ),
                Some(Err(w)) => format!("{message}; the checkpoint could not be written: {w}"),
                None => message,
            };
            return Err(Error::Interrupted { signal, message });
        }
        let step = self.app.world().resource::<Process>().step;
        let due = match self.pipeline.record.checkpoint_every {
            Some(Cadence::Steps(n)) => step >= c.last_checkpoint_step + n,
            Some(Cadence::Minutes(m)) => self.last_checkpoint.elapsed().as_secs_f64() >= 60.0 * m,
            None => false,
        };
        if due
            && step > 0
            && let Some(Err(e)) = self.write_checkpoint(c, phase_wall)
        {
            return Err(RunError {
                message: format!("cannot write the checkpoint: {e}"),
            }
            .into());
        }
        self.energy_check(c)?;
        Ok(())
    }

    /// Write the current state to the checkpoint file, if there is one.
    fn write_checkpoint(
        &mut self,
        c: &mut RunCursor,
        phase_wall: Instant,
    ) -> Option<std::io::Result<PathBuf>> {
        let path = self.checkpoint_path.clone()?;
        c.last_checkpoint_step = self.app.world().resource::<Process>().step;
        let mut cursor = c.clone();
        cursor.wall_seconds += phase_wall.elapsed().as_secs_f64();
        let ck = self.capture(cursor);
        self.last_checkpoint = Instant::now();
        Some(checkpoint::write(&path, &ck).map(|_| path))
    }

    /// The full state between two steps, with the run loop's `cursor`.
    pub fn capture(&mut self, cursor: RunCursor) -> Checkpoint {
        self.sync_components();
        let world = self.app.world_mut();
        Checkpoint {
            version: env!("CARGO_PKG_VERSION").to_string(),
            fingerprint: checkpoint::fingerprint(&self.pipeline),
            seed: self.pipeline.seed,
            particles: checkpoint::save_particles(world),
            contacts: world.resource::<ContactList>().clone(),
            verlet: world.resource::<VerletList>().clone(),
            walls: world.resource::<Walls>().clone(),
            process: world.resource::<Process>().clone(),
            filling: world.get_resource::<FillingState>().cloned(),
            state: *world.resource::<State<ProcessPhase>>().get(),
            cursor,
            summary: self.summary.clone(),
        }
    }

    /// Replace the state by a checkpoint's; the next [`Simulation::run`] continues from it.
    /// `source` names the checkpoint file in messages.
    pub fn restore(&mut self, ck: Checkpoint, source: &Path) -> Result<(), InputError> {
        let bad = |msg: String| InputError::new(source, 0, 0, "--resume", msg);
        if ck.fingerprint != checkpoint::fingerprint(&self.pipeline) {
            return Err(bad(format!(
                "the checkpoint belongs to another pipeline than {} (only its `record` block may \
                 change on resume)",
                self.loaded.path.display()
            )));
        }
        if ck.cursor.phase >= self.plans.len() {
            return Err(bad("the checkpoint's phase is not in the pipeline".into()));
        }
        let world = self.app.world_mut();
        checkpoint::load_particles(world, &ck.particles).map_err(bad)?;
        world.insert_resource(ck.contacts);
        world.insert_resource(ck.verlet);
        world.insert_resource(ck.walls);
        world.insert_resource(ck.process);
        if let Some(f) = ck.filling {
            world.insert_resource(f);
        }
        world.insert_resource(SolverBodies::default());
        world
            .resource_mut::<NextState<ProcessPhase>>()
            .set(ck.state);
        world.run_schedule(StateTransition);
        self.summary = ck.summary;
        self.set_history_policy(ck.cursor.phase);
        self.pending_cursor = Some(ck.cursor);
        self.refresh_bodies();
        Ok(())
    }

    /// The largest `m S v² / (k_n (r/2)²)` over the particles (in the solver view), and its
    /// particle.
    fn fastest_particle(&mut self) -> (f64, usize) {
        let world = self.app.world();
        let s = world.resource::<Process>().mass_scaling;
        let k = world.resource::<MaterialRes>().0.contact_stiffness;
        let b = world.resource::<SolverBodies>();
        let (mut worst, mut at) = (0.0f64, 0usize);
        for (i, ((v, m), r)) in b.v.iter().zip(&b.m).zip(&b.r).enumerate() {
            let ratio = m * s * v.norm_squared() / (k * 0.25 * r * r);
            if ratio > worst {
                (worst, at) = (ratio, i);
            }
        }
        (worst, at)
    }

    /// Energy growth: stop when a particle's kinetic energy exceeds the elastic energy of an
    /// overlap of half its radius, `½ m S v² > ½ k_n (r/2)²` (a quasi-static process never comes
    /// near it), while growing fourfold or more since the last check.
    fn energy_check(&mut self, c: &mut RunCursor) -> Result<(), RunError> {
        let (worst, at) = self.fastest_particle();
        let process = self.app.world().resource::<Process>();
        let before = std::mem::replace(&mut c.fast_ratio, worst);
        if worst > 1.0 && worst > 4.0 * before {
            return Err(RunError {
                message: format!(
                    "numerical instability: energy growth at step {}, process time {:.4e} s \
                     (phase {}), particle {at}: its kinetic energy reached {worst:.1} × the \
                     elastic energy of an overlap of half its radius{}; reduce the time step \
                     (integrator.time_step: Auto(safety: …)) or increase the mass scaling",
                    process.step,
                    process.time,
                    process.phase.as_ref().map_or("setup", |p| p.name),
                    if before > 0.0 {
                        let growth = worst / before;
                        if growth < 1e3 {
                            format!(", {growth:.0}× more than {SAFE_POINT_EVERY} steps before")
                        } else {
                            format!(", {growth:.1e}× more than {SAFE_POINT_EVERY} steps before")
                        }
                    } else {
                        String::new()
                    },
                ),
            });
        }
        Ok(())
    }

    /// Period of the specimen's lowest axial mode (die), s; 0 elsewhere.
    pub fn column_period(&self) -> f64 {
        let world = self.app.world();
        let Walls::Die(d) = world.resource::<Walls>() else {
            return 0.0;
        };
        let info = world.resource::<SpecimenInfo>();
        let m = &world.resource::<MaterialRes>().0;
        let s = world.resource::<Process>().mass_scaling;
        PunchServo::axial_period(
            m.contact_stiffness,
            info.mean_radius,
            m.density,
            s,
            d.geometry.top,
        )
    }

    fn run_filling(
        &mut self,
        plan: &PhasePlan,
        c: &mut RunCursor,
        phase_wall: Instant,
        progress: &mut dyn Progress,
    ) -> Result<(), Error> {
        let mut settled = false;
        while c.step_in_phase < plan.steps {
            let s = c.step_in_phase;
            if s.is_multiple_of(SAFE_POINT_EVERY) {
                self.safe_point(c, phase_wall)?;
            }
            self.advance_checked()?;
            c.step_in_phase += 1;
            if s % 200 == 199 {
                let world = self.app.world();
                let fill = world.resource::<FillingState>();
                let process = world.resource::<Process>();
                let bodies = world.resource::<SolverBodies>();
                let ke = kinetic_energy(bodies, process.mass_scaling);
                let total_m: f64 = bodies.m.iter().sum::<f64>() * process.mass_scaling;
                let scale = 0.5 * total_m * fill.terminal_speed * fill.terminal_speed;
                if fill.walls_done && process.filling_time > fill.fall_time && ke < 1e-4 * scale {
                    if fill.relaxing {
                        settled = true;
                        break;
                    }
                    // deposited: switch the deposition gravity off and let the packing relax
                    // its gravity pre-stress before it counts as settled
                    let world = self.app.world_mut();
                    let mut fill = world.resource_mut::<FillingState>();
                    fill.relaxing = true;
                    fill.gravity = 0.0;
                    let b = world.resource::<SolverBodies>();
                    let highest =
                        b.x.iter()
                            .zip(&b.r)
                            .map(|(x, r)| x.z + r)
                            .fold(0.0, f64::max);
                    if let Walls::Die(d) = &mut *world.resource_mut::<Walls>() {
                        d.geometry.top = d.geometry.top.max(highest * 1.05);
                    }
                    continue;
                }
                progress.update("filling", process.filling_time, s, plan.steps);
            }
        }
        if !settled {
            c.warnings
                .push("the fill did not settle within its step budget".into());
        }
        // settled packing: at rest, punch just touching (pour)
        self.sync_components();
        let world = self.app.world_mut();
        for mut v in world.query::<&mut Velocity>().iter_mut(world) {
            v.0 = Vec3::zeros();
        }
        let pour = matches!(world.resource::<FillingState>().method, FillMethod::Pour);
        let top = world
            .query::<(&Position, &Radius)>()
            .iter(world)
            .map(|(x, r)| x.0.z + r.0)
            .fold(0.0, f64::max);
        if let Walls::Die(d) = &mut *world.resource_mut::<Walls>() {
            if pour {
                d.geometry.top = top;
            }
            d.geometry.top_velocity = 0.0;
        }
        Ok(())
    }
}

/// Median kinetic / elastic energy ratio of the loaded samples (bursts of rearrangement in a
/// frictionless packing are dynamic by nature; a quasi-static run keeps the typical ratio small).
fn median_energy_ratio(energies: &[(f64, f64)]) -> f64 {
    let mut r = loaded_energy_ratios(energies);
    if r.is_empty() {
        return 0.0;
    }
    r.sort_by(|a, b| a.total_cmp(b));
    r[r.len() / 2]
}

/// Kinetic / elastic energy of the samples whose elastic energy is at least 1 % of the
/// phase's largest (the ratio means nothing in an unloaded packing).
fn loaded_energy_ratios(energies: &[(f64, f64)]) -> Vec<f64> {
    let e_max = energies.iter().map(|e| e.1).fold(0.0, f64::max);
    energies
        .iter()
        .filter(|e| e.1 > 0.01 * e_max && e.1 > 0.0)
        .map(|e| e.0 / e.1)
        .collect()
}

/// Number generated and file powders in a spatial order (cells of two largest diameters,
/// lexicographic in z, y, x), so that neighbours sit close in memory and the force loop stays in
/// cache; explicit `Particles([…])` keep the order the user gave.
fn spatial_order(particles: &mut [ParticleInit]) {
    if particles.len() < 2 {
        return;
    }
    let r_max = particles.iter().map(|q| q.radius).fold(0.0, f64::max);
    let cell = 4.0 * r_max;
    let mut lo = particles[0].position;
    for q in particles.iter() {
        lo = lo.inf(&q.position);
    }
    let key = |q: &ParticleInit| {
        let c = (q.position - lo) / cell;
        (c.z.floor() as i64, c.y.floor() as i64, c.x.floor() as i64)
    };
    particles.sort_by(|a, b| {
        key(a)
            .cmp(&key(b))
            .then(a.position.x.total_cmp(&b.position.x))
    });
}

/// Largest kinetic / elastic energy ratio among samples whose elastic energy is at least 1 % of
/// the phase's largest (the ratio means nothing in an unloaded packing).
fn energy_ratio(energies: &[(f64, f64)]) -> f64 {
    loaded_energy_ratios(energies)
        .into_iter()
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::{PhasePlan, advance_past, cadence_warnings};

    #[test]
    fn a_record_cadence_moves_past_the_clock_by_the_same_additions_as_before() {
        let (mut next, every, now) = (0.0, 0.1, 0.35);
        advance_past(&mut next, every, now);
        let mut by_hand: f64 = 0.0;
        while by_hand <= now {
            by_hand += every;
        }
        assert_eq!(next.to_bits(), by_hand.to_bits());
    }

    #[test]
    fn a_record_cadence_too_fine_for_the_clock_still_moves_past_it() {
        // 1e-9 s added to 1e12 s leaves it unchanged in f64: the loop used to spin for ever
        let mut next = 1e12;
        advance_past(&mut next, 1e-9, 1e12);
        assert!(next > 1e12, "{next}");
        // a step far longer than the cadence: just past the clock, not a million additions
        let mut next = 0.0;
        advance_past(&mut next, 1e-6, 1.0);
        assert!(next > 1.0 && next <= 1.0 + 1e-6, "{next}");
    }

    #[test]
    fn a_record_cadence_finer_than_the_time_step_is_a_warning_naming_its_field() {
        let plan = |name| PhasePlan {
            name,
            dt: 1e-3,
            critical_dt: 5e-3,
            stable_dt: 2e-3,
            mass_scaling: 1.0,
            steps: 1000,
            duration: 1.0,
        };
        assert!(cadence_warnings(&plan("compaction"), 1e-2, 1e-1, true).is_empty());
        let w = cadence_warnings(&plan("compaction"), 1e-4, 1e-1, true);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("record.every (1.000e-4 s)"), "{w:?}");
        let w = cadence_warnings(&plan("sintering"), 1e-4, 1e-4, true);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[1].starts_with("record.particles_every"), "{w:?}");
        // snapshots are taken only for a Rerun or MCAP recording
        assert_eq!(
            cadence_warnings(&plan("sintering"), 1e-4, 1e-4, false).len(),
            1
        );
        // the filling takes no samples on the cadence
        assert!(cadence_warnings(&plan("filling"), 1e-4, 1e-4, true).is_empty());
    }
}
