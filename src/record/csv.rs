//! `NAME.csv`: the `/process` series as columns, written row by row as the run goes.

use super::Recorder;
use crate::math::row_major;
use crate::measure::Sample;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Column names, in order (the `/process` fields of `docs/model.md`, Recordings, plus the eq. 24
/// tensor's diagonal, the axial and radial stresses and the energies).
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
    "rotational_energy",
    "bottom_punch_stress",
    "stress_asymmetry",
    "specimen_height",
    "specimen_diameter",
    "core_density",
];

/// Writes the CSV file. The header is written with the first sample, since the field columns
/// (`layer{k}_…` from the bottom, `ring{j}_…` from the axis, 0-based; each `_axial`, `_radial`,
/// `_density`, `_coordination`) depend on the container and the `record` settings, and the
/// columns plugins add ([`Sample::extra`]) come last, named as the first sample names them (a
/// later sample without one of them leaves its cell empty).
pub struct CsvRecorder {
    out: BufWriter<File>,
    header_written: bool,
    /// The header's count of layer and of ring cells (a sample with fewer — a compact ejected
    /// from its die has none — leaves theirs empty, so every row has the header's width).
    cells: (usize, usize),
    extra: Vec<String>,
}

impl CsvRecorder {
    /// Create `path`.
    pub fn create(path: &Path) -> io::Result<Self> {
        let out = BufWriter::new(File::create(path)?);
        Ok(CsvRecorder {
            out,
            header_written: false,
            cells: (0, 0),
            extra: Vec::new(),
        })
    }

    fn write_header(&mut self, sample: Option<&Sample>) -> io::Result<()> {
        let mut cols: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
        if let Some(s) = sample {
            for (kind, cells) in [("layer", &s.fields.layers), ("ring", &s.fields.rings)] {
                for k in 0..cells.len() {
                    for q in ["axial", "radial", "density", "coordination"] {
                        cols.push(format!("{kind}{k}_{q}"));
                    }
                }
            }
            self.cells = (s.fields.layers.len(), s.fields.rings.len());
            self.extra = s.extra.iter().map(|(name, _)| name.clone()).collect();
            cols.extend(self.extra.iter().cloned());
        }
        writeln!(self.out, "{}", cols.join(","))?;
        self.header_written = true;
        Ok(())
    }
}

/// One CSV row for `s` (numbers in Rust's shortest round-trip form) under a header of
/// `layers` layer and `rings` ring cells: those `s` lacks are empty.
pub fn row(s: &Sample, (layers, rings): (usize, usize)) -> String {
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
    cells.push(s.rotational_energy.to_string());
    cells.push(s.bottom_punch_stress.to_string());
    cells.push(s.stress_asymmetry.to_string());
    cells.push(s.specimen_height.to_string());
    cells.push(s.specimen_diameter.to_string());
    cells.push(s.core_density.to_string());
    for (have, want) in [(&s.fields.layers, layers), (&s.fields.rings, rings)] {
        for k in 0..want {
            match have.get(k) {
                Some(c) => {
                    cells.push(c.axial().to_string());
                    cells.push(c.radial().to_string());
                    cells.push(c.relative_density.to_string());
                    cells.push(c.coordination.to_string());
                }
                None => cells.extend(std::iter::repeat_n(String::new(), 4)),
            }
        }
    }
    cells.join(",")
}

/// The cells of the columns `names` that plugins added, from `s`'s [`Sample::extra`] (empty
/// where it has none of that name).
fn extra_cells(s: &Sample, names: &[String]) -> String {
    let mut out = String::new();
    for name in names {
        out.push(',');
        if let Some((_, v)) = s.extra.iter().find(|(n, _)| n == name) {
            out.push_str(&v.to_string());
        }
    }
    out
}

impl Recorder for CsvRecorder {
    fn process(&mut self, sample: &Sample) -> io::Result<()> {
        if !self.header_written {
            self.write_header(Some(sample))?;
        }
        writeln!(
            self.out,
            "{}{}",
            row(sample, self.cells),
            extra_cells(sample, &self.extra)
        )?;
        self.out.flush()
    }
    fn finish(&mut self) -> io::Result<()> {
        if !self.header_written {
            self.write_header(None)?;
        }
        self.out.flush()
    }
}
