//! Recorders as plugins: each output is a plugin whose systems run on the [`Record`] schedule,
//! which the run driver runs at every record tick. See [`RecordPlugin`].
//!
//! | plugin | writes | on |
//! |---|---|---|
//! | [`RecorderPlugin`]`<`[`csv::CsvRecorder`]`>` | `NAME.csv`, the `/process` series as columns | `record.csv` |
//! | [`RecorderPlugin`]`<McapSink>` | `NAME.mcap`: `/process`, `/phase`, `/particles` | `record.mcap` (feature `mcap`) |
//! | [`RecorderPlugin`]`<RerunSink>` | `NAME.rrd`: series, tensor, phases, particles | `record.rerun` (feature `rerun`) |
//! | [`packing::PackingPlugin`] | `NAME_packing.csv` (and per phase) | `record.packing` |
//! | `plots::PlotsPlugin` | `NAME_*.{png,svg}` at the end of the run | `record.plots` (feature `plots`) |
//!
//! A recorder that is off is not added, so it has no systems. A tick is one [`RecordEvent`] in
//! the [`RecordTick`] resource; the schedule runs its sets in order:
//!
//! 1. [`RecordSet::Mirror`] — on a live sample, the contacts mirrored as entities
//!    ([`crate::contact::entities`]) and, when due, the particle snapshot.
//! 2. [`RecordSet::Measure`] — any column a plugin measures into [`Sample::extra`] from the
//!    world (run such systems with [`live_sample`]).
//! 3. [`RecordSet::Write`] — every recorder writes what the tick carries.
//!
//! A recorder sees the world like any other system: the [`Sample`] resource, the particle
//! components and the contacts' entities. A failed write is kept in [`RecordErrors`], which the
//! driver turns into a run error after the tick.
//!
//! Adding a recorder: implement [`Recorder`] (it is called at the record cadence only, so it is
//! a trait object's cost at most) and add `RecorderPlugin::new(sink)` to the simulation's app.

pub mod csv;
#[cfg(feature = "mcap")]
pub mod mcap;
pub mod packing;
#[cfg(feature = "rerun")]
pub mod rerun;
#[cfg(feature = "vtk")]
pub mod vtk;

use crate::components::{ParticleIndex, ParticleStress, Position, Radius};
use crate::math::Vec3;
use crate::measure::Sample;
use crate::phases::ProcessPhase;
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use std::io;
use std::sync::Mutex;

/// The schedule of one record tick.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Record;

/// The stages of a record tick, in this order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordSet {
    /// Mirror the solver's state into the ECS: contacts as entities, the particle snapshot.
    Mirror,
    /// Measure what a live sample adds ([`Sample::extra`] columns), from the mirrored state.
    Measure,
    /// Write the tick to every recorder.
    Write,
}

/// What a record tick carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecordEvent {
    /// A phase starts at process time `time` (s), step `step`.
    PhaseStarted {
        /// The phase.
        phase: ProcessPhase,
        /// Process time, s.
        time: f64,
        /// Step.
        step: u64,
    },
    /// The [`Sample`] resource holds a new `/process` sample; `particles`: a particle snapshot
    /// is due too. `replay`: the sample was recorded before a checkpoint and is written again
    /// into the recordings of a resumed run (it is not measured again).
    Sample {
        /// A particle snapshot is due.
        particles: bool,
        /// A sample from before the checkpoint.
        replay: bool,
    },
    /// A phase ended (its last sample was recorded); `index` is its place in the pipeline.
    PhaseEnded {
        /// The phase.
        phase: ProcessPhase,
        /// Its index in the pipeline.
        index: usize,
    },
    /// The run ended, normally or not: flush and close. The particle components are current.
    Finished,
}

/// The tick being recorded.
#[derive(Resource, Debug, Clone, Copy)]
pub struct RecordTick(pub RecordEvent);

/// Whether the tick is a live sample (measured now, not replayed): the run condition of
/// systems that add to a sample ([`Sample::extra`]) or mirror the state.
pub fn live_sample(tick: Res<RecordTick>) -> bool {
    matches!(tick.0, RecordEvent::Sample { replay: false, .. })
}

/// Whether the tick carries a live particle snapshot.
pub fn snapshot_due(tick: Res<RecordTick>) -> bool {
    matches!(
        tick.0,
        RecordEvent::Sample {
            particles: true,
            replay: false
        }
    )
}

/// Write failures of the current tick, in the order the recorders ran.
#[derive(Resource, Debug, Default)]
pub struct RecordErrors(pub Vec<io::Error>);

/// The particles at one instant.
#[derive(Debug, Clone, Copy)]
pub struct ParticleSnapshot<'a> {
    /// Process time, s.
    pub time: f64,
    /// Step.
    pub step: u64,
    /// Positions, m.
    pub positions: &'a [Vec3],
    /// Radii, m.
    pub radii: &'a [f64],
    /// Mean stress tr(σ_p)/3 of each particle, Pa.
    pub mean_stress: &'a [f64],
    /// Velocities, m/s.
    pub velocities: &'a [Vec3],
    /// Angular velocities, rad/s.
    pub angular_velocities: &'a [Vec3],
    /// Particle stress tensors σ_p (eq. 23), Pa.
    pub stress: &'a [crate::math::Mat3],
    /// Material ids.
    pub material: &'a [u16],
    /// Particle–particle contacts (touching or bonded) of each particle.
    pub contacts: &'a [u32],
}

/// The particle snapshot of the current tick, by particle index (gathered from the components
/// by [`gather_snapshot`] when a recorder wants snapshots and one is due).
#[derive(Resource, Debug, Default, Clone)]
pub struct Snapshot {
    /// Process time, s.
    pub time: f64,
    /// Step.
    pub step: u64,
    /// Positions, m.
    pub positions: Vec<Vec3>,
    /// Radii, m.
    pub radii: Vec<f64>,
    /// Mean stress tr(σ_p)/3, Pa.
    pub mean_stress: Vec<f64>,
    /// Velocities, m/s.
    pub velocities: Vec<Vec3>,
    /// Angular velocities, rad/s.
    pub angular_velocities: Vec<Vec3>,
    /// Particle stress tensors, Pa.
    pub stress: Vec<crate::math::Mat3>,
    /// Material ids.
    pub material: Vec<u16>,
    /// Particle–particle contacts of each particle.
    pub contacts: Vec<u32>,
}

impl Snapshot {
    /// The borrowed view recorders take.
    pub fn view(&self) -> ParticleSnapshot<'_> {
        ParticleSnapshot {
            time: self.time,
            step: self.step,
            positions: &self.positions,
            radii: &self.radii,
            mean_stress: &self.mean_stress,
            velocities: &self.velocities,
            angular_velocities: &self.angular_velocities,
            stress: &self.stress,
            material: &self.material,
            contacts: &self.contacts,
        }
    }
}

/// A sink for recordings.
pub trait Recorder: Send + Sync + 'static {
    /// Whether the recorder takes particle snapshots (a snapshot is then gathered when due).
    const SNAPSHOTS: bool = false;
    /// A phase starts at process time `time`.
    fn phase_started(&mut self, _phase: ProcessPhase, _time: f64, _step: u64) -> io::Result<()> {
        Ok(())
    }
    /// One `/process` sample.
    fn process(&mut self, sample: &Sample) -> io::Result<()>;
    /// One particle snapshot.
    fn particles(&mut self, _snapshot: &ParticleSnapshot) -> io::Result<()> {
        Ok(())
    }
    /// The run ended (normally or not): flush and close.
    fn finish(&mut self) -> io::Result<()>;
}

/// The core of recording: the [`Record`] schedule, its sets, the tick's resources and the
/// contacts' mirror. Recorders come as their own plugins.
pub struct RecordPlugin;

impl Plugin for RecordPlugin {
    fn build(&self, app: &mut App) {
        app.add_schedule(crate::step::serial_schedule(Record));
        app.configure_sets(
            Record,
            (RecordSet::Mirror, RecordSet::Measure, RecordSet::Write).chain(),
        );
        app.insert_resource(RecordTick(RecordEvent::Finished))
            .init_resource::<RecordErrors>();
        app.add_plugins(crate::contact::entities::ContactEntitiesPlugin);
    }
}

/// A recorder as a plugin: the sink becomes a resource and one system writes every tick to it.
/// One sink of each type (the plugin is unique per `R`).
pub struct RecorderPlugin<R: Recorder> {
    sink: Mutex<Option<R>>,
}

impl<R: Recorder> RecorderPlugin<R> {
    /// The plugin of an opened sink.
    pub fn new(sink: R) -> Self {
        RecorderPlugin {
            sink: Mutex::new(Some(sink)),
        }
    }
}

/// A recorder's sink, as a resource.
#[derive(Resource)]
pub struct Sink<R: Recorder>(pub R);

impl<R: Recorder> Plugin for RecorderPlugin<R> {
    fn build(&self, app: &mut App) {
        let sink = self
            .sink
            .lock()
            .ok()
            .and_then(|mut s| s.take())
            .expect("a recorder plugin is added once");
        app.insert_resource(Sink(sink));
        if R::SNAPSHOTS && !app.is_plugin_added::<SnapshotPlugin>() {
            app.add_plugins(SnapshotPlugin);
        }
        app.add_systems(Record, write_tick::<R>.in_set(RecordSet::Write));
    }
}

/// Write the tick to the sink `R`.
fn write_tick<R: Recorder>(
    mut sink: ResMut<Sink<R>>,
    tick: Res<RecordTick>,
    sample: Res<Sample>,
    snapshot: Option<Res<Snapshot>>,
    mut errors: ResMut<RecordErrors>,
) {
    let r = &mut sink.0;
    let result = match tick.0 {
        RecordEvent::PhaseStarted { phase, time, step } => r.phase_started(phase, time, step),
        RecordEvent::Sample { particles, replay } => {
            r.process(&sample)
                .and_then(|_| match (&snapshot, particles && !replay) {
                    (Some(s), true) if R::SNAPSHOTS => r.particles(&s.view()),
                    _ => Ok(()),
                })
        }
        RecordEvent::PhaseEnded { .. } => Ok(()),
        RecordEvent::Finished => r.finish(),
    };
    if let Err(e) = result {
        errors.0.push(e);
    }
}

/// Gathers the particle snapshot when one is due (added with the first recorder that takes
/// snapshots).
pub struct SnapshotPlugin;

impl Plugin for SnapshotPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Snapshot>();
        app.add_systems(
            Record,
            gather_snapshot
                .run_if(snapshot_due)
                .in_set(RecordSet::Mirror),
        );
    }
}

/// Fill [`Snapshot`] from the particles' components, by particle index.
pub fn gather_snapshot(
    mut snap: ResMut<Snapshot>,
    sample: Res<Sample>,
    q: Query<(&ParticleIndex, &Position, &Radius, &ParticleStress)>,
    motion: Query<(
        &ParticleIndex,
        &crate::components::Velocity,
        &crate::components::AngularVelocity,
        &crate::components::MaterialId,
    )>,
    contacts: Query<&crate::contact::entities::Contact>,
) {
    let n = q.iter().len();
    let s = &mut *snap;
    s.time = sample.time;
    s.step = sample.step;
    s.positions.resize(n, Vec3::zeros());
    s.radii.resize(n, 0.0);
    s.mean_stress.resize(n, 0.0);
    s.stress.resize(n, crate::math::Mat3::zeros());
    for (i, x, r, p) in &q {
        let i = i.0 as usize;
        s.positions[i] = x.0;
        s.radii[i] = r.0;
        s.mean_stress[i] = p.0.trace() / 3.0;
        s.stress[i] = p.0;
    }
    s.velocities.resize(n, Vec3::zeros());
    s.angular_velocities.resize(n, Vec3::zeros());
    s.material.resize(n, 0);
    for (i, v, w, m) in &motion {
        let i = i.0 as usize;
        s.velocities[i] = v.0;
        s.angular_velocities[i] = w.0;
        s.material[i] = m.0;
    }
    // the contacts the mirror made at this tick
    s.contacts.clear();
    s.contacts.resize(n, 0);
    for c in &contacts {
        for &i in &c.indices {
            if let Some(k) = s.contacts.get_mut(i as usize) {
                *k += 1;
            }
        }
    }
}
