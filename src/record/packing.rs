//! `NAME_packing.csv`: the particles at the end of the run (and, with `record.packing_phases`,
//! at the end of each phase), to start other runs from. See [`PackingPlugin`].
//!
//! The file is a packing file as `powder: File(...)` reads it (see [`crate::powder`]): a
//! comment line, the header `x,y,z,r,vx,vy,vz,wx,wy,wz` (and `material`, the material id, for a
//! mixed powder) and one row a particle in the solver's order, in m, m/s and rad/s. Numbers are written in Rust's shortest round-trip form, so a packing read back
//! gives every position, radius, velocity and angular velocity to the last bit: fill once, then run many variants
//! from the same packing.

use super::{Record, RecordErrors, RecordEvent, RecordSet, RecordTick};
use crate::components::{AngularVelocity, MaterialId, ParticleIndex, Position, Radius, Velocity};
use crate::math::Vec3;
use crate::measure::Sample;
use crate::phases::ProcessPhase;
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes the packings of a run.
pub struct PackingPlugin {
    /// Output directory.
    pub dir: PathBuf,
    /// Pipeline name (the file stem).
    pub name: String,
    /// Also at the end of each phase.
    pub each_phase: bool,
}

/// Where and when packings are written.
#[derive(Resource, Debug, Clone)]
pub struct PackingRecorder {
    /// Output directory.
    pub dir: PathBuf,
    /// Pipeline name.
    pub name: String,
    /// Also at the end of each phase.
    pub each_phase: bool,
    /// Files written so far.
    pub written: Vec<PathBuf>,
    /// How many phases of each kind have ended (for the names of repeated kinds).
    ended: Vec<(ProcessPhase, usize)>,
}

impl Plugin for PackingPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(PackingRecorder {
            dir: self.dir.clone(),
            name: self.name.clone(),
            each_phase: self.each_phase,
            written: Vec::new(),
            ended: Vec::new(),
        });
        app.add_systems(Record, write_packing.in_set(RecordSet::Write));
    }
}

/// One particle of a packing file: position, radius, velocity, angular velocity, material id.
pub type PackedParticle = (Vec3, f64, Vec3, Vec3, u16);

/// The rows of a packing file: `x,y,z,r,vx,vy,vz,wx,wy,wz`, and `material` when a particle is
/// not of the first material, one particle a row, in index order.
pub fn packing_csv(comment: &str, particles: &[PackedParticle]) -> String {
    let mixed = particles.iter().any(|p| p.4 != 0);
    let mut s = format!("# {comment}\nx,y,z,r,vx,vy,vz,wx,wy,wz");
    s.push_str(if mixed { ",material\n" } else { "\n" });
    for (x, r, v, w, m) in particles {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}",
            x.x, x.y, x.z, r, v.x, v.y, v.z, w.x, w.y, w.z
        ));
        if mixed {
            s.push_str(&format!(",{m}"));
        }
        s.push('\n');
    }
    s
}

fn write_file(path: &Path, text: &str) -> io::Result<()> {
    let mut out = BufWriter::new(std::fs::File::create(path)?);
    out.write_all(text.as_bytes())?;
    out.flush()
}

fn write_packing(
    mut rec: ResMut<PackingRecorder>,
    tick: Res<RecordTick>,
    sample: Res<Sample>,
    q: Query<(
        &ParticleIndex,
        &Position,
        &Radius,
        &Velocity,
        &AngularVelocity,
        &MaterialId,
    )>,
    mut errors: ResMut<RecordErrors>,
) {
    let stem = match tick.0 {
        RecordEvent::PhaseEnded { phase, .. } if rec.each_phase => {
            let count = match rec.ended.iter_mut().find(|(p, _)| *p == phase) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    rec.ended.push((phase, 1));
                    1
                }
            };
            if count == 1 {
                format!("{}_packing_{}", rec.name, phase.name())
            } else {
                format!("{}_packing_{}_{count}", rec.name, phase.name())
            }
        }
        RecordEvent::Finished => format!("{}_packing", rec.name),
        _ => return,
    };
    let zero = Vec3::zeros();
    let mut particles = vec![(zero, 0.0, zero, zero, 0); q.iter().len()];
    for (i, x, r, v, w, m) in &q {
        particles[i.0 as usize] = (x.0, r.0, v.0, w.0, m.0);
    }
    let comment = format!(
        "sinterdem packing of {}: {} particles, phase {}, process time {} s, step {}",
        rec.name,
        particles.len(),
        sample.phase,
        sample.time,
        sample.step
    );
    let path = rec.dir.join(format!("{stem}.csv"));
    match write_file(&path, &packing_csv(&comment, &particles)) {
        Ok(()) => rec.written.push(path),
        Err(e) => errors
            .0
            .push(io::Error::other(format!("{}: {e}", path.display()))),
    }
}
