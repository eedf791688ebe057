//! `NAME.mcap` through the MCAP recorder plugin (`plugins/sinterdem-mcap`).

use super::{ParticleSnapshot, Recorder};
use crate::math::row_major;
use crate::measure::{FieldCell, Sample};
use crate::phases::ProcessPhase;
use sinterdem_mcap::McapRecorder;
use sinterdem_mcap::serde_json::{self, Value, json};
use std::io;
use std::path::Path;

/// Writes `/process`, `/phase` and `/particles` to an MCAP file.
pub struct McapSink {
    inner: Option<McapRecorder>,
}

fn io_err(e: sinterdem_mcap::McapError) -> io::Error {
    io::Error::other(e.to_string())
}

impl McapSink {
    /// Create `path`.
    pub fn create(path: &Path) -> io::Result<Self> {
        Ok(McapSink {
            inner: Some(McapRecorder::create(path).map_err(io_err)?),
        })
    }

    fn rec(&mut self) -> io::Result<&mut McapRecorder> {
        self.inner
            .as_mut()
            .ok_or_else(|| io::Error::other("the MCAP recording is closed"))
    }
}

fn cells(c: &[FieldCell]) -> Value {
    Value::Array(
        c.iter()
            .map(|c| {
                json!({"axial": c.axial(), "radial": c.radial(), "relative_density": c.relative_density,
                       "coordination": c.coordination, "stress": row_major(&c.stress)})
            })
            .collect(),
    )
}

/// The `/process` message of a sample (`docs/model.md`, Recordings), with an `extra` object of
/// the columns plugins added when there are any.
pub fn process_json(s: &Sample) -> Value {
    let mut v = json!({
        "time": s.time,
        "step": s.step,
        "phase": s.phase,
        "temperature": s.temperature,
        "pressure": s.pressure,
        "punch_stress": s.punch_stress,
        "height": s.height,
        "relative_density": s.relative_density,
        "stress": row_major(&s.stress),
        "principal_stress": s.principal_stress,
        "coordination": s.coordination,
        "contacts": s.contacts,
        "kinetic_energy": s.kinetic_energy,
        "rotational_energy": s.rotational_energy,
        "bottom_punch_stress": s.bottom_punch_stress,
        "stress_asymmetry": s.stress_asymmetry,
        "specimen_height": s.specimen_height,
        "specimen_diameter": s.specimen_diameter,
        "core_density": s.core_density,
        "stress_axial": s.axial(),
        "stress_radial": s.radial(),
        "wall_traction": s.wall_traction,
        "elastic_energy": s.elastic_energy,
        "max_relative_overlap": s.max_relative_overlap,
        "particle_stress": [
            s.stress_by_particles[(0, 0)],
            s.stress_by_particles[(1, 1)],
            s.stress_by_particles[(2, 2)]
        ],
        "fields": {"layers": cells(&s.fields.layers), "rings": cells(&s.fields.rings)},
    });
    if !s.extra.is_empty() {
        let extra: serde_json::Map<String, Value> = s
            .extra
            .iter()
            .map(|(name, x)| (name.clone(), json!(x)))
            .collect();
        v["extra"] = Value::Object(extra);
    }
    v
}

impl Recorder for McapSink {
    const SNAPSHOTS: bool = true;
    fn phase_started(&mut self, phase: ProcessPhase, time: f64, step: u64) -> io::Result<()> {
        self.rec()?.phase(phase.name(), time, step).map_err(io_err)
    }
    fn process(&mut self, sample: &Sample) -> io::Result<()> {
        let v = process_json(sample);
        self.rec()?.process(sample.time, &v).map_err(io_err)
    }
    fn particles(&mut self, snap: &ParticleSnapshot) -> io::Result<()> {
        let pos: Vec<[f64; 3]> = snap.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
        self.rec()?
            .particles(snap.time, &pos, snap.radii, snap.mean_stress, snap.material)
            .map_err(io_err)
    }
    fn finish(&mut self) -> io::Result<()> {
        match self.inner.take() {
            Some(mut r) => r.finish().map_err(io_err),
            None => Ok(()),
        }
    }
}
