//! `sinterdem._native`: the engine behind the Python package (`python/sinterdem/__init__.py`
//! builds the documented API on these functions).
//!
//! A pipeline crosses as its file path and its `--set` overrides, so a run in a worker process
//! (a sweep on a process pool or a Dask cluster) loads exactly what the caller checked. A run
//! releases the GIL; every few hundred steps it takes it back for a moment to let Python's
//! signal handlers run, and a KeyboardInterrupt stops it cleanly (recordings closed).

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use sinterdem::components::{
    AngularVelocity, MaterialId, ParticleIndex, Position, Radius, Velocity,
};
use sinterdem::phases::ProcessPhase;
use sinterdem::record::{ParticleSnapshot, Recorder, RecorderPlugin};
use sinterdem::sim::{PhaseSummary, Progress};
use sinterdem::{Error, LoadedPipeline, Simulation};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

create_exception!(
    _native,
    InputError,
    PyException,
    "Bad input: the message names the file, line, column and field (also attributes `file`, \
     `line`, `column`, `field`, `reason`)."
);
create_exception!(
    _native,
    RunError,
    PyException,
    "A run that failed: a numerical blow-up (step, time, particle in the message) or an I/O \
     error; the recordings hold what was done."
);

/// The Python exception of an engine error.
fn to_py(e: &Error) -> PyErr {
    match e {
        Error::Input(i) => {
            let err = InputError::new_err(e.to_string());
            Python::attach(|py| {
                let v = err.value(py);
                let _ = v.setattr("file", i.file.display().to_string());
                let _ = v.setattr("line", i.line);
                let _ = v.setattr("column", i.column);
                let _ = v.setattr("field", i.field.clone());
                let _ = v.setattr("reason", i.message.clone());
            });
            err
        }
        Error::Interrupted { signal: 2, message } => PyKeyboardInterrupt::new_err(message.clone()),
        _ => RunError::new_err(e.to_string()),
    }
}

fn load(path: &str, overrides: Vec<String>) -> PyResult<LoadedPipeline> {
    sinterdem::load_pipeline(std::path::Path::new(path), &overrides)
        .map_err(|e| to_py(&Error::Input(e)))
}

/// The pipeline text with the overrides applied (RON).
#[pyfunction]
fn pipeline_text(path: &str, overrides: Vec<String>) -> PyResult<String> {
    Ok(load(path, overrides)?.source.to_string())
}

/// The pipeline's name (the stem of its recordings) and seed, without building the run.
#[pyfunction]
fn pipeline_info<'py>(
    py: Python<'py>,
    path: &str,
    overrides: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = load(path, overrides)?.pipeline;
    let d = PyDict::new(py);
    d.set_item("name", p.name)?;
    d.set_item("seed", p.seed)?;
    Ok(d)
}

/// The resolved run, as `sinterdem check` prints it: name, particles, materials, and per phase
/// its time step, critical and stable steps, mass scaling, duration and steps.
#[pyfunction]
fn check<'py>(py: Python<'py>, path: &str, overrides: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    let loaded = load(path, overrides)?;
    let mut sim = Simulation::new(&loaded).map_err(|e| to_py(&e))?;
    let d = PyDict::new(py);
    let p = &loaded.pipeline;
    d.set_item("name", &p.name)?;
    d.set_item("description", &p.description)?;
    d.set_item("particles", sim.particle_count())?;
    let names: Vec<&str> = p.materials().iter().map(|m| m.name.as_str()).collect();
    d.set_item("materials", names)?;
    let phases = PyList::empty(py);
    for plan in &sim.plans {
        let ph = PyDict::new(py);
        ph.set_item("name", plan.name.name())?;
        ph.set_item("dt", plan.dt)?;
        ph.set_item("critical_dt", plan.critical_dt)?;
        ph.set_item("stable_dt", plan.stable_dt)?;
        ph.set_item("mass_scaling", plan.mass_scaling)?;
        ph.set_item("duration", plan.duration)?;
        ph.set_item("steps", plan.steps)?;
        phases.append(ph)?;
    }
    d.set_item("phases", phases)?;
    Ok(d)
}

/// One particle snapshot, owned.
struct Snap {
    time: f64,
    step: u64,
    positions: Vec<f64>,
    radii: Vec<f64>,
    velocities: Vec<f64>,
    angular_velocities: Vec<f64>,
    stress: Vec<f64>,
    material: Vec<u16>,
}

/// A recorder that keeps the particle snapshots in memory for the Python side.
struct Memory(Arc<Mutex<Vec<Snap>>>);

fn flat3(v: &[sinterdem::math::Vec3]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

impl Recorder for Memory {
    const SNAPSHOTS: bool = true;
    fn process(&mut self, _sample: &sinterdem::measure::Sample) -> std::io::Result<()> {
        Ok(())
    }
    fn particles(&mut self, s: &ParticleSnapshot) -> std::io::Result<()> {
        let snap = Snap {
            time: s.time,
            step: s.step,
            positions: flat3(s.positions),
            radii: s.radii.to_vec(),
            velocities: flat3(s.velocities),
            angular_velocities: flat3(s.angular_velocities),
            // row-major, as the CSV's stress_xx, stress_xy, …
            stress: s
                .stress
                .iter()
                .flat_map(|m| (0..9).map(move |k| m[(k / 3, k % 3)]))
                .collect(),
            material: s.material.to_vec(),
        };
        self.0
            .lock()
            .map_err(|_| std::io::Error::other("snapshot store poisoned"))?
            .push(snap);
        Ok(())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Progress on stderr (when asked) and a look at Python's signals every half second.
struct PyProgress {
    show: bool,
    interrupt: Arc<AtomicUsize>,
    last: Instant,
}

impl Progress for PyProgress {
    fn update(&mut self, phase: ProcessPhase, time: f64, done: u64, total: u64) {
        if self.last.elapsed().as_secs_f64() < 0.5 {
            return;
        }
        self.last = Instant::now();
        let stop = Python::attach(|py| py.check_signals().is_err());
        if stop {
            self.interrupt.store(2, Ordering::SeqCst);
        }
        if self.show {
            let pct = if total > 0 {
                100.0 * done as f64 / total as f64
            } else {
                0.0
            };
            eprint!("\r{:<11} {pct:5.1} %  t = {time:.3} s   ", phase.name());
        }
    }
    fn phase_done(&mut self, s: &PhaseSummary) {
        if self.show {
            eprintln!(
                "\r{:<11} done: {} steps, relative density {:.4}, {:.1} s",
                s.name.name(),
                s.steps,
                s.last.relative_density,
                s.wall_seconds
            );
        }
    }
}

/// What a run leaves for Python (plain data: it crosses from the detached thread).
struct Outcome {
    phases: Vec<PhaseSummary>,
    snapshots: Vec<Snap>,
    last: Option<Snap>,
    error: Option<Error>,
}

fn bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let raw: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PyBytes::new(py, &raw)
}

fn snap_dict<'py>(py: Python<'py>, s: &Snap) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("time", s.time)?;
    d.set_item("step", s.step)?;
    d.set_item("positions", bytes(py, &s.positions))?;
    d.set_item("radii", bytes(py, &s.radii))?;
    d.set_item("velocities", bytes(py, &s.velocities))?;
    d.set_item("angular_velocities", bytes(py, &s.angular_velocities))?;
    d.set_item("stress", bytes(py, &s.stress))?;
    d.set_item("material", s.material.clone())?;
    Ok(d)
}

/// The particles of `sim` at its end, by index.
fn end_state(sim: &mut Simulation) -> Snap {
    sim.sync_components();
    let world = sim.app.world_mut();
    let mut rows: Vec<_> = world
        .query::<(
            &ParticleIndex,
            &Position,
            &Radius,
            &Velocity,
            &AngularVelocity,
            &MaterialId,
        )>()
        .iter(world)
        .map(|(i, x, r, v, w, m)| (i.0, x.0, r.0, v.0, w.0, m.0))
        .collect();
    rows.sort_by_key(|r| r.0);
    let process = world.resource::<sinterdem::process::Process>();
    Snap {
        time: process.time,
        step: process.step,
        positions: rows.iter().flat_map(|r| [r.1.x, r.1.y, r.1.z]).collect(),
        radii: rows.iter().map(|r| r.2).collect(),
        velocities: rows.iter().flat_map(|r| [r.3.x, r.3.y, r.3.z]).collect(),
        angular_velocities: rows.iter().flat_map(|r| [r.4.x, r.4.y, r.4.z]).collect(),
        stress: Vec::new(),
        material: rows.iter().map(|r| r.5).collect(),
    }
}

/// Run the pipeline as `sinterdem run` does, writing into `out` on `threads` threads: the
/// recordings' paths, the per-phase summary, the particle snapshots and the end state.
#[pyfunction]
fn run<'py>(
    py: Python<'py>,
    path: &str,
    overrides: Vec<String>,
    out: PathBuf,
    threads: usize,
    progress: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let loaded = load(path, overrides)?;
    let name = loaded.pipeline.name.clone();
    let interrupt = Arc::new(AtomicUsize::new(0));
    let flag = Arc::clone(&interrupt);
    let opts = sinterdem::run::RunOptions {
        out_dir: out.clone(),
        quiet: true,
        resume: None,
        execution: sinterdem::params::Execution {
            threads: Some(threads.max(1)),
            ..Default::default()
        },
    };
    let outcome = py.detach(move || {
        let mut sim = match Simulation::new(&loaded) {
            Ok(s) => s,
            Err(e) => {
                return Outcome {
                    phases: Vec::new(),
                    snapshots: Vec::new(),
                    last: None,
                    error: Some(e),
                };
            }
        };
        let store = Arc::new(Mutex::new(Vec::new()));
        sim.add_plugins(RecorderPlugin::new(Memory(Arc::clone(&store))));
        let mut bar = PyProgress {
            show: progress,
            interrupt: Arc::clone(&flag),
            last: Instant::now(),
        };
        let (mut sim, summary, error) =
            sinterdem::run::run_simulation(sim, &opts, Some(flag), &mut bar);
        let last = end_state(&mut sim);
        drop(sim);
        let snapshots = std::mem::take(&mut *store.lock().unwrap_or_else(|e| e.into_inner()));
        Outcome {
            phases: summary.phases,
            snapshots,
            last: Some(last),
            error,
        }
    });
    if let Some(e) = &outcome.error {
        return Err(to_py(e));
    }
    let d = PyDict::new(py);
    d.set_item("name", name)?;
    d.set_item("out", out.display().to_string())?;
    let phases = PyList::empty(py);
    for p in &outcome.phases {
        let ph = PyDict::new(py);
        ph.set_item("name", p.name.name())?;
        ph.set_item("duration", p.duration)?;
        ph.set_item("steps", p.steps)?;
        ph.set_item("dt", p.plan.dt)?;
        ph.set_item("mass_scaling", p.plan.mass_scaling)?;
        ph.set_item("relative_density", p.last.relative_density)?;
        ph.set_item("punch_stress", p.last.punch_stress)?;
        ph.set_item("height", p.last.height)?;
        ph.set_item("max_energy_ratio", p.max_energy_ratio)?;
        ph.set_item("unloaded", p.unloaded)?;
        ph.set_item("period_ratio", p.period_ratio)?;
        ph.set_item("wall_seconds", p.wall_seconds)?;
        ph.set_item("warnings", p.warnings.clone())?;
        phases.append(ph)?;
    }
    d.set_item("phases", phases)?;
    let snaps = PyList::empty(py);
    for s in &outcome.snapshots {
        snaps.append(snap_dict(py, s)?)?;
    }
    d.set_item("snapshots", snaps)?;
    if let Some(last) = &outcome.last {
        d.set_item("final", snap_dict(py, last)?)?;
    }
    Ok(d)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("RunError", m.py().get_type::<RunError>())?;
    m.add_function(wrap_pyfunction!(pipeline_text, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline_info, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    Ok(())
}
