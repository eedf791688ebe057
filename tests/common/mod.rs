//! Helpers shared by the integration tests.
#![allow(dead_code)]

use sinterdem::Simulation;
use sinterdem::config::parse_pipeline;
use sinterdem::forces::SolverBodies;
use sinterdem::neighbour::ContactList;
use std::path::{Path, PathBuf};

/// `rel` inside the project. The directory is read when the test runs (cargo sets
/// `CARGO_MANIFEST_DIR` for it), not when it is compiled: a test binary built from one clone and
/// reused from a build cache by another must read the other's files.
pub fn project(rel: impl AsRef<Path>) -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
        .join(rel)
}

/// A simulation from RON text.
pub fn sim_from(text: &str) -> Simulation {
    let loaded = parse_pipeline(text, Path::new("test.ron"), &[]).unwrap_or_else(|e| panic!("{e}"));
    Simulation::new(&loaded).unwrap_or_else(|e| panic!("{e}"))
}

/// The solver's view of the particles (as of the last step's start).
pub fn bodies(sim: &Simulation) -> &SolverBodies {
    sim.app.world().resource::<SolverBodies>()
}

/// The contact list.
pub fn contacts(sim: &Simulation) -> &ContactList {
    sim.app.world().resource::<ContactList>()
}

/// NiAl-like material block with a given damping ratio.
pub fn material(zeta: f64) -> String {
    format!(
        "Material(name: \"test\", density: 5910.0, contact_stiffness: 1.0e5, damping_ratio: {zeta}, \
         surface_energy: 1.57, dihedral_angle: 129.0, atomic_volume: 1.2e-29, \
         boundary_diffusion: Arrhenius(value: 1.85e-20, at: 1673.15, activation_energy: 3.0e5), \
         sintering_onset: 1000.0, min_neck_radius: 0.01)"
    )
}

/// A test's scratch directory, `sinterdem-TAG-PID` under the system's temporary directory,
/// created empty. It is removed when it goes out of scope in a test that passes, and kept (and
/// named on stderr) when the test fails, to look at what the run wrote.
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("sinterdem-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        Scratch(dir)
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("scratch directory kept: {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Run `tests/pipelines/FILE` with `overrides` through the command's own path (recorders,
/// plots, report) into a fresh scratch directory named after `tag`; returns the directory.
pub fn run_into(tag: &str, file: &str, overrides: &[&str]) -> Scratch {
    let out = Scratch::new(tag);
    let path = project("tests/pipelines").join(file);
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = sinterdem::config::load_pipeline(&path, &o).unwrap_or_else(|e| panic!("{e}"));
    let opts = sinterdem::run::RunOptions {
        out_dir: out.to_path_buf(),
        quiet: true,
        ..Default::default()
    };
    sinterdem::run::run_pipeline(&loaded, &opts, &mut ()).unwrap_or_else(|e| panic!("{e}"));
    out
}

/// `file` of `tests/pipelines/` loaded with `overrides` and no periodic checkpoint.
pub fn test_pipeline(file: &str, overrides: &[&str]) -> sinterdem::LoadedPipeline {
    let mut o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    o.push("record.checkpoint_every=None".to_string());
    sinterdem::load_pipeline(&project("tests/pipelines").join(file), &o)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A simulation of `file` of `tests/pipelines/` with `overrides`.
pub fn test_sim(file: &str, overrides: &[&str]) -> Simulation {
    Simulation::new(&test_pipeline(file, overrides)).unwrap_or_else(|e| panic!("{e}"))
}
