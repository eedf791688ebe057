//! The simulation: builds the ECS app from a pipeline ([`setup`], [`plan`]); the
//! [`driver`] runs it through its phases.

pub mod driver;
pub mod plan;
pub mod setup;

pub use driver::SAFE_POINT_EVERY;
pub use plan::{MAX_PHASE_STEPS, PhasePlan, cadence_warnings};
pub use setup::CLOUD_DENSITY;

use crate::checkpoint::{self, Checkpoint, RunCursor};
use crate::components::*;
use crate::config::LoadedPipeline;
use crate::config::Pipeline;
use crate::contact::LawChoice;
use crate::contact::entities::ParticleEntities;
use crate::container::Walls;
use crate::error::{Error, InputError};
use crate::forces::SolverBodies;
use crate::measure::{Sample, sphere_volume};
use crate::neighbour::{ContactList, VerletList};
use crate::params::{Execution, StepParams};
use crate::phases::filling::FillingState;
use crate::phases::{PhaseClock, PhasePlugins, PhaseSettings, ProcessPhase};
use crate::process::{ActivePhase, Process, StepMode};
use crate::record::RecordPlugin;
use crate::step::{MaterialRes, PhysicsStep, SpecimenInfo, StepPlugin};
use bevy_app::prelude::*;
use bevy_state::app::StatesPlugin;
use bevy_state::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Verlet skin as a fraction of the smallest radius (2.8 µm for the benchmark's 7 µm spheres,
/// near the 3 µm of the LAMMPS and LIGGGHTS runs of `bench/CASE.md`). The die walls' list
/// (`forces::NearWalls`) takes the particles within it of a wall.
pub const SKIN: f64 = 0.4;

/// Per-phase results for the summary table.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PhaseSummary {
    /// The phase kind (printed as its lower-case name).
    pub name: ProcessPhase,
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
    /// The packing carried next to nothing of the run's largest elastic energy (an ejected
    /// compact at rest): its energy ratio means nothing and is not shown.
    pub unloaded: bool,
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
    fn update(&mut self, _phase: ProcessPhase, _time: f64, _steps_done: u64, _steps_total: u64) {}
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
    plugins_finished: bool,
    execution: Execution,
}

impl Simulation {
    /// Build the world: particles, container, resources, schedules. No recorder is added
    /// ([`Simulation::add_recorders`] adds the pipeline's).
    pub fn new(loaded: &LoadedPipeline) -> Result<Self, Error> {
        let p = loaded.pipeline.clone();
        let specimen = setup::specimen(loaded)?;
        let plans = plan::plan_phases(loaded, &specimen)?;
        let setup::Specimen {
            particles,
            walls,
            solid_volume: vs,
            solid_volumes,
            r_min,
            r_max,
            mean_radius,
            ..
        } = specimen;
        let materials = crate::materials::Materials::new(p.materials());
        // the app
        let mut app = App::new();
        app.add_plugins(StatesPlugin);
        app.init_state::<ProcessPhase>();
        app.add_plugins((StepPlugin, PhasePlugins, RecordPlugin));
        // the bulk of the powder for the time scales (the material itself with one)
        app.insert_resource(MaterialRes(materials.bulk(&solid_volumes)));
        app.insert_resource(Process::new(
            p.initial_temperature,
            p.initial_pressure,
            &p.materials()[0],
        ));
        let die_expansion = match p.container {
            crate::config::Container::Die {
                thermal_expansion, ..
            } => thermal_expansion,
            _ => 0.0,
        };
        let die_radius = match &walls {
            Walls::Die(d) => d.geometry.radius,
            _ => 0.0,
        };
        app.insert_resource(crate::thermal::ThermalExpansion {
            reference_temperature: p.initial_temperature,
            particles: p.materials().iter().map(|m| m.thermal_expansion).collect(),
            die: die_expansion,
            die_radius,
        });
        app.insert_resource(walls);
        app.insert_resource(VerletList::new(SKIN * r_min));
        app.insert_resource(materials);
        app.insert_resource(crate::materials::MaterialLaws::default());
        app.insert_resource(SpecimenInfo {
            solid_volume: vs,
            solid_volumes,
            mean_radius,
            radii: (r_min, r_max),
            fields: (p.record.layers, p.record.rings),
        });
        let world = app.world_mut();
        let mut entities = Vec::with_capacity(particles.len());
        for (k, q) in particles.iter().enumerate() {
            let e = world.spawn((
                ParticleIndex(k as u32),
                Position(q.position),
                Velocity(q.velocity),
                AngularVelocity(q.angular_velocity),
                Force::default(),
                Radius(q.radius),
                ReferenceRadius(q.radius),
                Mass(p.materials()[q.material as usize].density * sphere_volume(q.radius)),
                MaterialId(q.material),
                ParticleStress::default(),
            ));
            entities.push(e.id());
        }
        world.insert_resource(ParticleEntities(entities));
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
            plugins_finished: false,
            execution: Execution::default(),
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

    /// Add a plugin to the simulation's app (a recorder, a measurement), as
    /// [`App::add_plugins`] does, before the first phase begins or step runs (the app's plugins
    /// are then finished, [`Simulation::finish_plugins`]).
    pub fn add_plugins<M>(&mut self, plugins: impl bevy_app::Plugins<M>) -> &mut Self {
        assert!(
            !self.plugins_finished,
            "plugins are added before the simulation steps"
        );
        self.app.add_plugins(plugins);
        self
    }

    /// Run the plugins' `finish` and `cleanup` once (before the first phase or step); no
    /// plugin can be added afterwards.
    pub fn finish_plugins(&mut self) {
        if !self.plugins_finished {
            self.app.finish();
            self.app.cleanup();
            self.plugins_finished = true;
        }
    }

    /// Enter phase `k`: resolve its profile, integrator and state.
    pub fn begin_phase(&mut self, k: usize) {
        self.finish_plugins();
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
                name: ph.kind(),
                start_time,
                duration: plan.duration,
                temperature: (t0, spec.and_then(|s| s.temperature).unwrap_or(t0)),
                pressure: (p0, spec.and_then(|s| s.pressure).unwrap_or(p0)),
                forced_law: spec
                    .and_then(|s| s.contact.as_deref())
                    .and_then(LawChoice::from_name),
            });
            if !plan.name.is_timed() {
                // the fill runs on its own clock and holds temperature and pressure
                let active = process.phase.as_mut().expect("just set");
                active.duration = 0.0;
                active.temperature.1 = t0;
                active.pressure.1 = p0;
            }
            let previous = world.resource::<StepParams>().mass_scaling;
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
                // the angular momentum I S ω likewise
                for mut w in world.query::<&mut AngularVelocity>().iter_mut(world) {
                    w.0 *= factor;
                }
                if let Walls::Die(d) = &mut *world.resource_mut::<Walls>() {
                    d.geometry.top_velocity *= factor;
                }
            }
        }
        self.set_step_params(k);
        // the phase's own set-up runs on entering its state (`OnEnter`); the punch controller
        // carries its state across phases: the control is continuous
        self.insert_phase(k, 0);
        let world = self.app.world_mut();
        world
            .resource_mut::<NextState<ProcessPhase>>()
            .set(plan.name);
        world.run_schedule(StateTransition);
        self.refresh_bodies();
    }

    /// The resources of phase `k` that its plugins read, `steps` into it: its clock (over once
    /// the plan's steps are taken) and its settings.
    fn insert_phase(&mut self, k: usize, steps: u64) {
        let planned = self.plans[k].steps;
        let settings = PhaseSettings(self.pipeline.phases[k].clone());
        let world = self.app.world_mut();
        world.insert_resource(PhaseClock {
            steps,
            planned,
            over: steps >= planned,
            warnings: Vec::new(),
        });
        world.insert_resource(settings);
    }

    /// The [`StepParams`] of phase `k`: its plan's time step and mass scaling, its gravity,
    /// the execution's kernel and threads, and the history policy for the steps of phase `k`
    /// on (from the current temperature, as at the phase's start or a resume within it): the
    /// force loop keeps the contacts' history if some remaining phase can use a law with
    /// [`crate::contact::ContactLaw::HISTORY`] — its forced law, or the temperature rule at
    /// the highest temperature of its (linear) profile — or if some contact already has a
    /// permanent overlap or a bond.
    fn set_step_params(&mut self, k: usize) {
        let plan = &self.plans[k];
        let gravity = self.pipeline.phases[k].spec().and_then(|s| s.gravity);
        let mut params = StepParams::new(plan.dt, plan.mass_scaling, gravity, &self.execution);
        let world = self.app.world_mut();
        let materials = world.resource::<crate::materials::Materials>();
        let mut t = world.resource::<Process>().temperature;
        let mut later = false;
        for ph in &self.pipeline.phases[k.min(self.pipeline.phases.len())..] {
            let spec = ph.spec();
            let end = spec.and_then(|s| s.temperature).unwrap_or(t);
            let forced = spec
                .and_then(|s| s.contact.as_deref())
                .and_then(LawChoice::from_name);
            // any pair's law (a pair of one material is that material)
            for material in materials.pairs() {
                let law =
                    forced.unwrap_or_else(|| LawChoice::for_temperature(material, t.max(end)));
                later |= law.history();
            }
            t = end;
        }
        let plastic = materials.list.iter().any(|m| m.plasticity > 0.0);
        let kept = world
            .resource::<ContactList>()
            .state
            .iter()
            .any(|s| s.bonded || s.rest_overlap != 0.0);
        // a plastic compaction law writes permanent overlaps
        params.history = later || kept || plastic;
        world.insert_resource(params);
    }

    /// Run the steps as `execution` says from now on (the kernel and the threads; the results
    /// are the same bits for any).
    pub fn set_execution(&mut self, execution: Execution) {
        self.execution = execution;
        let world = self.app.world_mut();
        let mut params = *world.resource::<StepParams>();
        params.kernel = execution.kernel();
        params.threads = execution.threads();
        world.insert_resource(params);
    }

    /// How the steps run.
    pub fn execution(&self) -> Execution {
        self.execution
    }

    /// Copy into the solver view what was edited in the particles' components (the step's
    /// first system does the same; this is for reading the solver view before a step).
    fn refresh_bodies(&mut self) {
        self.app
            .world_mut()
            .run_system_cached(crate::step::gather_bodies)
            .expect("the gather system runs on the simulation's world");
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
        let threads = self.app.world().resource::<StepParams>().threads;
        let _warm = crate::workers::KeepWarm::start(threads, self.particle_count());
        for _ in 0..steps {
            self.run_step(StepMode::Advance);
        }
        self.sync_components();
    }

    /// One pass of the step schedule; after an advancing step the particles' components lag
    /// behind the solver view until [`Simulation::sync_components`].
    fn run_step(&mut self, mode: StepMode) {
        self.finish_plugins();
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

    /// Evaluate the current state (forces and measurement, nothing moves) and return the sample.
    pub fn evaluate(&mut self) -> Sample {
        self.step(StepMode::Evaluate);
        self.app.world().resource::<Sample>().clone()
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
        world.insert_resource(SolverBodies::default());
        let k = ck.cursor.phase;
        self.insert_phase(k, ck.cursor.step_in_phase);
        let world = self.app.world_mut();
        world
            .resource_mut::<NextState<ProcessPhase>>()
            .set(ck.state);
        world.run_schedule(StateTransition);
        // after the phase's `OnEnter` set-up, which the checkpoint's state replaces
        if let Some(f) = ck.filling {
            world.insert_resource(f);
        }
        self.summary = ck.summary;
        self.set_step_params(ck.cursor.phase);
        self.pending_cursor = Some(ck.cursor);
        self.refresh_bodies();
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
        let s = world.resource::<StepParams>().mass_scaling;
        crate::params::axial_period(
            m.contact_stiffness,
            info.mean_radius,
            m.density,
            s,
            d.geometry.top,
        )
    }
}
