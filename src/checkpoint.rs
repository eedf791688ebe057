//! Checkpoint and resume: the full state of a run in one file, `NAME.checkpoint`.
//!
//! A checkpoint holds everything the next step depends on — every particle (position, velocity,
//! last force, radius, mass, external force), the contact list with each contact's history
//! (previous and permanent overlap, bond, touching), the Verlet list's reference positions, the
//! container (die with its punch position, velocity and servo integral; or the periodic box),
//! the process clock and profiles, the filling state, the phase, and the run loop's own cursor
//! (where the next record and particle snapshot fall, the phase's energy samples and warnings)
//! together with every `/process` sample recorded so far. The random generator is only drawn
//! from while the powder is generated, before the first step, so its state after setup is fully
//! determined by the pipeline's `seed`, which the checkpoint also keeps.
//!
//! Checkpoints are written at safe points between two steps — every `record.checkpoint_every`
//! and whenever SIGINT or SIGTERM stops a run — to a temporary file renamed over the previous
//! one, so a crash while writing leaves the last complete checkpoint in place. Resuming rebuilds
//! the simulation from the pipeline, replaces its state with the checkpoint's and continues:
//! every later step computes exactly what the uninterrupted run computes, so the resumed run's
//! `/process` samples equal the uninterrupted run's bit for bit. The resumed recordings start
//! with the `/process` samples and phase markers recorded before the checkpoint (replayed from
//! it); particle snapshots taken before the checkpoint stay in the first run's recordings.
//!
//! The pipeline may differ from the one that wrote the checkpoint only in its `record` block;
//! anything else is refused (the state would not belong to it). The particles' material ids are
//! the pipeline's powder's, made again with it.

use crate::components::*;
use crate::config::{Pipeline, Record};
use crate::container::Walls;
use crate::error::InputError;
use crate::math::Vec3;
use crate::neighbour::{ContactList, VerletList};
use crate::phases::ProcessPhase;
use crate::phases::filling::FillingState;
use crate::process::Process;
use crate::sim::RunSummary;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 16] = b"SINTERDEM-CKPT2\n";

/// One particle's state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SavedParticle {
    /// Solver index.
    pub index: u32,
    /// Position, m.
    pub x: Vec3,
    /// Velocity, m/s.
    pub v: Vec3,
    /// Angular velocity, rad/s.
    pub w: Vec3,
    /// Force of the last step, N.
    pub f: Vec3,
    /// Radius, m.
    pub r: f64,
    /// Radius at the reference temperature, m.
    pub r0: f64,
    /// Unscaled mass, kg.
    pub m: f64,
    /// Applied external force, N.
    pub external: Option<Vec3>,
}

/// Where the run loop stands (everything it keeps between two steps).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunCursor {
    /// Index of the phase in progress.
    pub phase: usize,
    /// Next iteration of the phase's step loop.
    pub step_in_phase: u64,
    /// Steps done in the pressing phases (for progress).
    pub steps_done: u64,
    /// Process time of the next `/process` sample, s.
    pub next_record: f64,
    /// Process time of the next particle snapshot, s.
    pub next_particles: f64,
    /// (kinetic, elastic) energy of the phase's samples.
    pub energies: Vec<(f64, f64)>,
    /// Step of the phase's last sample.
    pub last_recorded_step: u64,
    /// The phase's warnings so far.
    pub warnings: Vec<String>,
    /// Wall-clock seconds the phase has run before this part of the run.
    pub wall_seconds: f64,
    /// Process time and step at the phase's start.
    pub phase_start: (f64, u64),
    /// For each phase begun: (process time, step, index of its first sample in the summary).
    pub phase_starts: Vec<(f64, u64, usize)>,
    /// Largest kinetic energy of a particle over the elastic energy of an overlap of half its
    /// radius, at the last stability check (energy-growth detection).
    pub fast_ratio: f64,
    /// Step of the last checkpoint written.
    pub last_checkpoint_step: u64,
}

impl Default for RunCursor {
    fn default() -> Self {
        RunCursor {
            phase: 0,
            step_in_phase: 0,
            steps_done: 0,
            next_record: 0.0,
            next_particles: 0.0,
            energies: Vec::new(),
            last_recorded_step: u64::MAX,
            warnings: Vec::new(),
            wall_seconds: 0.0,
            phase_start: (0.0, 0),
            phase_starts: Vec::new(),
            fast_ratio: 0.0,
            last_checkpoint_step: 0,
        }
    }
}

/// The full state of a run between two steps.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Version of sinterdem that wrote it.
    pub version: String,
    /// The pipeline without its `record` block (see [`fingerprint`]).
    pub fingerprint: String,
    /// The pipeline's seed.
    pub seed: u64,
    /// Every particle, by solver index.
    pub particles: Vec<SavedParticle>,
    /// Contacts with their history.
    pub contacts: ContactList,
    /// Verlet list bookkeeping.
    pub verlet: VerletList,
    /// The container.
    pub walls: Walls,
    /// Clock, profiles, active phase.
    pub process: Process,
    /// Filling state, if a fill ran.
    pub filling: Option<FillingState>,
    /// The process phase (state machine).
    pub state: ProcessPhase,
    /// The run loop.
    pub cursor: RunCursor,
    /// What the run has done so far.
    pub summary: RunSummary,
}

/// The pipeline with its `record` block reset: two pipelines with the same fingerprint evolve
/// the same state.
pub fn fingerprint(p: &Pipeline) -> String {
    let mut q = p.clone();
    q.record = Record::default();
    // RON writes every pipeline it reads; the Debug form (shortest round-trip floats) is as
    // faithful, should it ever not: an empty fingerprint would match any pipeline
    ron::to_string(&q).unwrap_or_else(|_| format!("{q:?}"))
}

/// Write `ck` to `path` (through a temporary file renamed over it).
pub fn write(path: &Path, ck: &Checkpoint) -> std::io::Result<()> {
    let body = postcard::to_stdvec(ck).map_err(std::io::Error::other)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(MAGIC)?;
        f.write_all(&body)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Read a checkpoint; any problem is an input error naming `--resume`.
pub fn read(path: &Path) -> Result<Checkpoint, InputError> {
    let bad = |msg: String| InputError::new(path, 0, 0, "--resume", msg);
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read the checkpoint: {e}")))?;
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        let older = bytes.starts_with(b"SINTERDEM-CKPT");
        return Err(bad(if older {
            "the checkpoint is of an older format than this sinterdem reads (SINTERDEM-CKPT2)"
                .into()
        } else {
            "not a sinterdem checkpoint (the file does not start with SINTERDEM-CKPT2)".into()
        }));
    }
    let ck: Checkpoint = postcard::from_bytes(&bytes[MAGIC.len()..]).map_err(|e| {
        bad(format!(
            "the checkpoint is damaged or from another version: {e}"
        ))
    })?;
    if ck.version != env!("CARGO_PKG_VERSION") {
        return Err(bad(format!(
            "the checkpoint was written by sinterdem {}, this is {}",
            ck.version,
            env!("CARGO_PKG_VERSION")
        )));
    }
    Ok(ck)
}

/// Particle states of the world, by solver index.
pub(crate) fn save_particles(world: &mut bevy_ecs::world::World) -> Vec<SavedParticle> {
    let mut out: Vec<SavedParticle> = world
        .query::<(
            &ParticleIndex,
            &Position,
            &Velocity,
            &AngularVelocity,
            &Force,
            (&Radius, &ReferenceRadius),
            &Mass,
            Option<&ExternalForce>,
        )>()
        .iter(world)
        .map(|(i, x, v, w, f, (r, r0), m, e)| SavedParticle {
            index: i.0,
            x: x.0,
            v: v.0,
            w: w.0,
            f: f.0,
            r: r.0,
            r0: r0.0,
            m: m.0,
            external: e.map(|e| e.0),
        })
        .collect();
    out.sort_by_key(|p| p.index);
    out
}

/// Put saved particle states into the world (matched by solver index).
pub(crate) fn load_particles(
    world: &mut bevy_ecs::world::World,
    saved: &[SavedParticle],
) -> Result<(), String> {
    use bevy_ecs::prelude::*;
    let entities: Vec<(Entity, u32)> = world
        .query::<(Entity, &ParticleIndex)>()
        .iter(world)
        .map(|(e, i)| (e, i.0))
        .collect();
    if entities.len() != saved.len() {
        return Err(format!(
            "the checkpoint holds {} particles, the pipeline makes {}",
            saved.len(),
            entities.len()
        ));
    }
    for (e, i) in entities {
        let Some(p) = saved.get(i as usize).filter(|p| p.index == i) else {
            return Err(format!("particle {i} is missing from the checkpoint"));
        };
        let mut ent = world.entity_mut(e);
        ent.insert((
            Position(p.x),
            Velocity(p.v),
            AngularVelocity(p.w),
            Force(p.f),
            Radius(p.r),
            ReferenceRadius(p.r0),
            Mass(p.m),
        ));
        match p.external {
            Some(f) => {
                ent.insert(ExternalForce(f));
            }
            None => {
                ent.remove::<ExternalForce>();
            }
        }
    }
    Ok(())
}
