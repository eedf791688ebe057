//! `NAME.csv`: the `/process` series as columns, written row by row as the run goes.

use super::Recorder;
use crate::math::row_major;
use crate::measure::Sample;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Column names, in order (SPEC §4, plus the eq. 24 tensor, axial/radial stresses and energies).
pub const COLUMNS: &[&str] = &[
    "time",
    "step",
    "phase",
    "temperature",
    "pressure",
    "punch_stress",
    "height",
    "relative_density",
    "stress_xx",
    "stress_xy",
    "stress_xz",
    "stress_yx",
    "stress_yy",
    "stress_yz",
    "stress_zx",
    "stress_zy",
    "stress_zz",
    "principal_1",
    "principal_2",
    "principal_3",
    "coordination",
    "contacts",
    "kinetic_energy",
    "stress_axial",
    "stress_radial",
    "wall_traction",
    "elastic_energy",
    "max_relative_overlap",
    "particle_stress_xx",
    "particle_stress_yy",
    "particle_stress_zz",
];

/// Writes the CSV file.
pub struct CsvRecorder {
    out: BufWriter<File>,
}

impl CsvRecorder {
    /// Create `path` and write the header.
    pub fn create(path: &Path) -> io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "{}", COLUMNS.join(","))?;
        out.flush()?;
        Ok(CsvRecorder { out })
    }
}

/// One CSV row for `s` (numbers in Rust's shortest round-trip form).
pub fn row(s: &Sample) -> String {
    let mut cells: Vec<String> = vec![
        s.time.to_string(),
        s.step.to_string(),
        s.phase.to_string(),
        s.temperature.to_string(),
        s.pressure.to_string(),
        s.punch_stress.to_string(),
        s.height.to_string(),
        s.relative_density.to_string(),
    ];
    cells.extend(row_major(&s.stress).iter().map(|v| v.to_string()));
    cells.extend(s.principal_stress.iter().map(|v| v.to_string()));
    cells.push(s.coordination.to_string());
    cells.push(s.contacts.to_string());
    cells.push(s.kinetic_energy.to_string());
    cells.push(s.axial().to_string());
    cells.push(s.radial().to_string());
    cells.push(s.wall_traction.to_string());
    cells.push(s.elastic_energy.to_string());
    cells.push(s.max_relative_overlap.to_string());
    for k in 0..3 {
        cells.push(s.stress_by_particles[(k, k)].to_string());
    }
    cells.join(",")
}

impl Recorder for CsvRecorder {
    fn phase_started(&mut self, _name: &str, _time: f64, _step: u64) -> io::Result<()> {
        Ok(())
    }
    fn process(&mut self, sample: &Sample) -> io::Result<()> {
        writeln!(self.out, "{}", row(sample))?;
        self.out.flush()
    }
    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}
