//! `NAME.rrd` through the Rerun recorder plugin (`plugins/sinterdem-rerun`).

use super::{ParticleSnapshot, Recorder};
use crate::math::row_major;
use crate::measure::Sample;
use crate::phases::ProcessPhase;
use sinterdem_rerun::RerunRecorder;
use std::io;
use std::path::Path;

/// Logs the process series, the stress tensor, phases and particle snapshots to Rerun.
pub struct RerunSink {
    inner: Option<RerunRecorder>,
    die_logged: bool,
}

fn io_err(e: sinterdem_rerun::Error) -> io::Error {
    io::Error::other(e.to_string())
}

impl RerunSink {
    /// Create `path` of the recording `name` with the recording id `id`; `reference_stress`
    /// (Pa) scales the particle colours.
    pub fn create(
        path: &Path,
        name: &str,
        id: &str,
        reference_stress: f64,
        die_radius: Option<f64>,
    ) -> io::Result<Self> {
        // one application id for every run, so that one blueprint (`sinterdem.rbl`) lays out
        // any recording
        let rec = RerunRecorder::create(path, "sinterdem", name, id, reference_stress, die_radius)
            .map_err(io_err)?;
        Ok(RerunSink {
            inner: Some(rec),
            die_logged: false,
        })
    }

    fn rec(&mut self) -> io::Result<&mut RerunRecorder> {
        self.inner
            .as_mut()
            .ok_or_else(|| io::Error::other("the Rerun recording is closed"))
    }
}

impl Recorder for RerunSink {
    const SNAPSHOTS: bool = true;
    fn phase_started(&mut self, name: ProcessPhase, time: f64, step: u64) -> io::Result<()> {
        let r = self.rec()?;
        r.set_time(step, time);
        if name == ProcessPhase::Ejection {
            r.remove_die().map_err(io_err)?;
        }
        r.phase(&format!("{name} starts at {time:.1} s (step {step})"))
            .map_err(io_err)
    }

    fn process(&mut self, s: &Sample) -> io::Result<()> {
        if !self.die_logged && s.height > 0.0 {
            self.rec()?.die(s.height).map_err(io_err)?;
            self.die_logged = true;
        }
        let r = self.rec()?;
        r.set_time(s.step, s.time);
        let series = [
            ("process/temperature", s.temperature),
            ("process/pressure", s.pressure),
            ("process/punch_stress", s.punch_stress),
            ("process/height", s.height),
            ("process/relative_density", s.relative_density),
            ("process/coordination", s.coordination),
            ("process/contacts", s.contacts as f64),
            ("process/wall_traction", s.wall_traction),
            ("process/elastic_energy", s.elastic_energy),
            ("process/kinetic_energy", s.kinetic_energy),
            ("process/rotational_energy", s.rotational_energy),
            ("stress/axial", s.axial()),
            ("stress/radial", s.radial()),
            ("stress/principal/1", s.principal_stress[0]),
            ("stress/principal/2", s.principal_stress[1]),
            ("stress/principal/3", s.principal_stress[2]),
        ];
        for (path, v) in series {
            r.scalar(path, v).map_err(io_err)?;
        }
        r.tensor(row_major(&s.stress)).map_err(io_err)?;
        if s.height > 0.0 {
            r.punch(s.height).map_err(io_err)?;
        }
        Ok(())
    }

    fn particles(&mut self, snap: &ParticleSnapshot) -> io::Result<()> {
        let r = self.rec()?;
        r.set_time(snap.step, snap.time);
        let pos: Vec<[f64; 3]> = snap.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
        r.particles(&pos, snap.radii, snap.mean_stress, snap.material)
            .map_err(io_err)
    }

    fn finish(&mut self) -> io::Result<()> {
        match self.inner.take() {
            Some(r) => r.finish().map_err(io_err),
            None => Ok(()),
        }
    }
}
