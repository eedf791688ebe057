//! `NAME.pvd` and `NAME_vtk/NAME_*.vtu` through the ParaView recorder plugin
//! (`plugins/sinterdem-vtk`): every particle snapshot as a time step.

use super::{ParticleSnapshot, Recorder};
use crate::math::row_major;
use crate::measure::Sample;
use sinterdem_vtk::{Particles, VtkSeries};
use std::io;
use std::path::Path;

/// Writes the snapshots as a ParaView series.
pub struct VtkSink {
    series: VtkSeries,
}

impl VtkSink {
    /// A series `dir/NAME.pvd`.
    pub fn create(dir: &Path, name: &str) -> io::Result<Self> {
        Ok(VtkSink {
            series: VtkSeries::create(dir, name)?,
        })
    }
}

impl Recorder for VtkSink {
    const SNAPSHOTS: bool = true;

    fn process(&mut self, _sample: &Sample) -> io::Result<()> {
        Ok(())
    }

    fn particles(&mut self, s: &ParticleSnapshot) -> io::Result<()> {
        let triple = |v: &[crate::math::Vec3]| -> Vec<[f64; 3]> {
            v.iter().map(|x| [x.x, x.y, x.z]).collect()
        };
        let stress: Vec<[f64; 9]> = s.stress.iter().map(row_major).collect();
        let material: Vec<u32> = s.material.iter().map(|&m| m as u32).collect();
        self.series.snapshot(
            s.time,
            &Particles {
                positions: &triple(s.positions),
                radii: s.radii,
                velocities: &triple(s.velocities),
                angular_velocities: &triple(s.angular_velocities),
                stress: &stress,
                mean_stress: s.mean_stress,
                material: &material,
                contacts: s.contacts,
            },
        )
    }

    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}
