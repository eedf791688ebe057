//! Helpers shared by the integration tests.
#![allow(dead_code)]

use sinterdem::Simulation;
use sinterdem::config::parse_pipeline;
use sinterdem::forces::SolverBodies;
use sinterdem::neighbour::ContactList;
use std::path::Path;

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

/// Run `tests/pipelines/FILE` with `overrides` through the command's own path (recorders,
/// plots, report) into a fresh scratch directory named after `tag`; returns the directory.
pub fn run_into(tag: &str, file: &str, overrides: &[&str]) -> std::path::PathBuf {
    let out = std::env::temp_dir().join(format!("sinterdem-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/pipelines")
        .join(file);
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = sinterdem::config::load_pipeline(&path, &o).unwrap_or_else(|e| panic!("{e}"));
    let opts = sinterdem::run::RunOptions {
        out_dir: out.clone(),
        quiet: true,
        ..Default::default()
    };
    sinterdem::run::run_pipeline(&loaded, &opts, &mut ()).unwrap_or_else(|e| panic!("{e}"));
    out
}
