//! ParaView output of sinterdem runs: one `.vtu` file (VTK XML unstructured grid, binary data
//! base64-encoded inline, through `vtkio`) per particle snapshot, and a `.pvd` collection that
//! lists them with their process times, so that ParaView plays the run as a time series.
//!
//! Each snapshot is a grid of vertex cells, one per particle, with the point arrays `radius`
//! (m), `velocity` (m/s), `angular_velocity` (rad/s), `stress` (the particle stress tensor,
//! 9 components row-major, Pa, tension positive), `mean_stress` (Pa), `material` (id) and
//! `contacts` (particle–particle contacts). The `.pvd` is written again after every snapshot,
//! so that a run stopped part way leaves a readable series.

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// One snapshot's particles, by particle index (every slice of one length).
pub struct Particles<'a> {
    /// Positions, m.
    pub positions: &'a [[f64; 3]],
    /// Radii, m.
    pub radii: &'a [f64],
    /// Velocities, m/s.
    pub velocities: &'a [[f64; 3]],
    /// Angular velocities, rad/s.
    pub angular_velocities: &'a [[f64; 3]],
    /// Particle stress tensors, row-major, Pa.
    pub stress: &'a [[f64; 9]],
    /// Mean stresses, Pa.
    pub mean_stress: &'a [f64],
    /// Material ids.
    pub material: &'a [u32],
    /// Particle–particle contacts of each particle.
    pub contacts: &'a [u32],
}

/// A `.pvd` series being written into a directory.
pub struct VtkSeries {
    dir: PathBuf,
    name: String,
    entries: Vec<(f64, String)>,
}

fn io_err(e: impl std::fmt::Display) -> io::Error {
    io::Error::other(e.to_string())
}

impl VtkSeries {
    /// A series `dir/NAME.pvd` with its snapshots in `dir/NAME_vtk/` (created).
    pub fn create(dir: &Path, name: &str) -> io::Result<Self> {
        std::fs::create_dir_all(dir.join(format!("{name}_vtk")))?;
        let s = VtkSeries {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            entries: Vec::new(),
        };
        s.write_collection()?;
        Ok(s)
    }

    /// The collection file's path.
    pub fn collection_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.name))
    }

    /// Write one snapshot at process time `time` (s).
    pub fn snapshot(&mut self, time: f64, p: &Particles) -> io::Result<()> {
        let n = p.positions.len();
        let lens = [
            p.radii.len(),
            p.velocities.len(),
            p.angular_velocities.len(),
            p.stress.len(),
            p.mean_stress.len(),
            p.material.len(),
            p.contacts.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(io::Error::other("a snapshot's arrays differ in length"));
        }
        let flat3 = |v: &[[f64; 3]]| -> Vec<f64> { v.iter().flatten().copied().collect() };
        let points: Vec<f64> = flat3(p.positions);
        let piece = UnstructuredGridPiece {
            points: points.into(),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: (0..n as u64).collect(),
                    offsets: (1..=n as u64).collect(),
                },
                types: vec![CellType::Vertex; n],
            },
            data: Attributes {
                point: vec![
                    Attribute::scalars("radius", 1).with_data(p.radii.to_vec()),
                    Attribute::vectors("velocity").with_data(flat3(p.velocities)),
                    Attribute::vectors("angular_velocity").with_data(flat3(p.angular_velocities)),
                    Attribute::tensors("stress")
                        .with_data(p.stress.iter().flatten().copied().collect::<Vec<f64>>()),
                    Attribute::scalars("mean_stress", 1).with_data(p.mean_stress.to_vec()),
                    Attribute::scalars("material", 1).with_data(p.material.to_vec()),
                    Attribute::scalars("contacts", 1).with_data(p.contacts.to_vec()),
                ],
                cell: vec![],
            },
        };
        let k = self.entries.len();
        let file = format!("{}_vtk/{}_{k:05}.vtu", self.name, self.name);
        let vtk = Vtk {
            version: Version::new_xml(1, 0),
            byte_order: ByteOrder::LittleEndian,
            title: format!("{} at t = {time} s", self.name),
            file_path: None,
            data: DataSet::inline(piece),
        };
        vtk.export(self.dir.join(&file)).map_err(io_err)?;
        self.entries.push((time, file));
        self.write_collection()
    }

    /// Snapshots written so far.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no snapshot was written.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    fn write_collection(&self) -> io::Result<()> {
        let mut text = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            text +=
                &format!("    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n");
        }
        text += "  </Collection>\n</VTKFile>\n";
        let path = self.collection_path();
        let tmp = path.with_extension("pvd.part");
        let mut out = std::fs::File::create(&tmp)?;
        out.write_all(text.as_bytes())?;
        out.flush()?;
        std::fs::rename(tmp, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_snapshot_reads_back_with_its_points_and_arrays() {
        let dir = std::env::temp_dir().join(format!("sinterdem-vtk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut series = VtkSeries::create(&dir, "t").unwrap();
        let particles = Particles {
            positions: &[[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]],
            radii: &[0.5, 0.25],
            velocities: &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            angular_velocities: &[[0.0; 3], [0.0, 0.0, 2.0]],
            stress: &[[1.0; 9], [2.0; 9]],
            mean_stress: &[1.0, 2.0],
            material: &[0, 1],
            contacts: &[1, 1],
        };
        series.snapshot(0.5, &particles).unwrap();
        series.snapshot(1.5, &particles).unwrap();
        let pvd = std::fs::read_to_string(series.collection_path()).unwrap();
        assert_eq!(pvd.matches("<DataSet").count(), 2);
        let back = Vtk::import(dir.join("t_vtk/t_00001.vtu")).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = back.data else {
            panic!("an unstructured grid")
        };
        let piece = pieces[0].load_piece_data(None).unwrap();
        assert_eq!(piece.num_points(), 2);
        let names: Vec<&str> = piece.data.point.iter().map(|a| a.name()).collect();
        assert_eq!(
            names,
            [
                "radius",
                "velocity",
                "angular_velocity",
                "stress",
                "mean_stress",
                "material",
                "contacts"
            ]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
