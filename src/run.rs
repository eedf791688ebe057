//! The `run` and `check` commands as library functions (the binary is a thin shell over them).

use crate::config::LoadedPipeline;
use crate::error::{Error, InputError};
use crate::record::RecorderPlugin;
use crate::record::csv::CsvRecorder;
use crate::sim::{PhaseSummary, Progress, RunSummary, Simulation, cadence_warnings};
use crate::units::{duration, mpa, um};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of `sinterdem run`.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output directory (default `recordings/`).
    pub out_dir: PathBuf,
    /// No progress and no table.
    pub quiet: bool,
    /// Continue from this checkpoint (`--resume`).
    pub resume: Option<PathBuf>,
    /// The pair kernel and the threads (`--kernel`, `--threads`).
    pub execution: crate::params::Execution,
}

/// Where a pipeline's checkpoints are written.
pub fn checkpoint_path(loaded: &LoadedPipeline, out_dir: &Path) -> PathBuf {
    out_dir.join(format!("{}.checkpoint", loaded.pipeline.name))
}

/// Add the recorder plugins the pipeline asks for to `sim`, writing into `out_dir`: MCAP,
/// Rerun, CSV, packings and plots (see [`crate::record`]); a recorder that is off is not added.
pub fn add_recorders(sim: &mut Simulation, out_dir: &Path) -> Result<(), Error> {
    let loaded = sim.loaded().clone();
    let p = &loaded.pipeline;
    std::fs::create_dir_all(out_dir).map_err(|e| {
        InputError::new(
            out_dir,
            0,
            0,
            "--out",
            format!("cannot create the output directory: {e}"),
        )
    })?;
    let cannot = |path: &Path, e: std::io::Error| {
        InputError::new(path, 0, 0, "--out", format!("cannot write: {e}"))
    };
    if p.record.mcap {
        #[cfg(feature = "mcap")]
        {
            let path = out_dir.join(format!("{}.mcap", p.name));
            let sink =
                crate::record::mcap::McapSink::create(&path).map_err(|e| cannot(&path, e))?;
            sim.add_plugins(RecorderPlugin::new(sink));
        }
        #[cfg(not(feature = "mcap"))]
        eprintln!("note: this build has no MCAP recorder (feature `mcap`); skipping NAME.mcap");
    }
    if p.record.rerun {
        #[cfg(feature = "rerun")]
        {
            let path = out_dir.join(format!("{}.rrd", p.name));
            let reference = p
                .phases
                .iter()
                .filter_map(|ph| ph.spec().and_then(|s| s.pressure))
                .fold(p.initial_pressure, f64::max);
            let die = match p.container {
                crate::config::Container::Die { diameter, .. } => Some(diameter / 2.0),
                _ => None,
            };
            // the recording id: the name and a digest of the whole pipeline (FNV-1a of its
            // resolved form), so the same pipeline records the same file and two variants of
            // it opened together stay two recordings in the viewer
            let digest = format!("{p:?}")
                .bytes()
                .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
                    (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
                });
            let id = format!("{}-{digest:016x}", p.name);
            let sink = crate::record::rerun::RerunSink::create(&path, &p.name, &id, reference, die)
                .map_err(|e| cannot(&path, e))?;
            sim.add_plugins(RecorderPlugin::new(sink));
        }
        #[cfg(not(feature = "rerun"))]
        eprintln!("note: this build has no Rerun recorder (feature `rerun`); skipping NAME.rrd");
    }
    if p.record.csv {
        let path = out_dir.join(format!("{}.csv", p.name));
        let csv = CsvRecorder::create(&path).map_err(|e| cannot(&path, e))?;
        sim.add_plugins(RecorderPlugin::new(csv));
    }
    if p.record.vtk {
        #[cfg(feature = "vtk")]
        {
            let sink = crate::record::vtk::VtkSink::create(out_dir, &p.name)
                .map_err(|e| cannot(&out_dir.join(format!("{}.pvd", p.name)), e))?;
            sim.add_plugins(RecorderPlugin::new(sink));
        }
        #[cfg(not(feature = "vtk"))]
        eprintln!("note: this build has no ParaView recorder (feature `vtk`); skipping NAME.pvd");
    }
    if p.record.packing {
        sim.add_plugins(crate::record::packing::PackingPlugin {
            dir: out_dir.to_path_buf(),
            name: p.name.clone(),
            each_phase: p.record.packing_phases,
        });
    }
    #[cfg(feature = "plots")]
    if p.record.plots {
        sim.add_plugins(crate::plots::PlotsPlugin {
            dir: out_dir.to_path_buf(),
            name: p.name.clone(),
        });
    }
    Ok(())
}

/// Build and run a pipeline, writing its recordings to `opts.out_dir`.
pub fn run_pipeline(
    loaded: &LoadedPipeline,
    opts: &RunOptions,
    progress: &mut dyn Progress,
) -> Result<RunSummary, Error> {
    let (summary, error) = run_pipeline_partial(loaded, opts, None, progress);
    match error {
        None => Ok(summary),
        Some(e) => Err(e),
    }
}

/// Like [`run_pipeline`], but a failed or interrupted run still returns what it did.
pub fn run_pipeline_partial(
    loaded: &LoadedPipeline,
    opts: &RunOptions,
    interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
    progress: &mut dyn Progress,
) -> (RunSummary, Option<Error>) {
    let sim = match Simulation::new(loaded) {
        Ok(s) => s,
        Err(e) => return (RunSummary::default(), Some(e)),
    };
    let (_, summary, error) = run_simulation(sim, opts, interrupt, progress);
    (summary, error)
}

/// [`run_pipeline_partial`] of a simulation the caller built and may have extended (a recorder
/// or a measurement of its own, [`Simulation::add_plugins`]): the pipeline's recorders are
/// added, the run goes as `sinterdem run`'s, the report is written, and the simulation comes
/// back with its end state.
pub fn run_simulation(
    mut sim: Simulation,
    opts: &RunOptions,
    interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
    progress: &mut dyn Progress,
) -> (Simulation, RunSummary, Option<Error>) {
    let loaded = sim.loaded().clone();
    sim.set_execution(opts.execution);
    if let Some(from) = &opts.resume
        && let Err(e) = crate::checkpoint::read(from).and_then(|ck| sim.restore(ck, from))
    {
        return (sim, RunSummary::default(), Some(e.into()));
    }
    if let Err(e) = add_recorders(&mut sim, &opts.out_dir) {
        return (sim, RunSummary::default(), Some(e));
    }
    sim.interrupt = interrupt;
    sim.checkpoint_path = Some(checkpoint_path(&loaded, &opts.out_dir));
    let (summary, error) = match sim.run(progress) {
        Ok(s) => (s, None),
        Err(e) => (sim.summary.clone(), Some(e)),
    };
    // plots and report: a problem here is a warning, never a failed run
    #[cfg_attr(not(feature = "plots"), allow(unused_mut))]
    let mut plots = Vec::new();
    #[cfg(feature = "plots")]
    if let Some(rec) = sim.app.world().get_resource::<crate::plots::PlotRecorder>() {
        plots = rec.files.clone();
    }
    let n = sim.particle_count();
    let msg = error.as_ref().map(|e| e.to_string());
    if let Err(e) = crate::report::write_report(
        &opts.out_dir,
        &loaded,
        n,
        &sim.plans,
        &summary,
        msg.as_deref(),
        &plots,
    ) {
        eprintln!("warning: the report was not written: {e}");
    }
    (sim, summary, error)
}

/// The per-phase summary table.
pub fn summary_table(phases: &[PhaseSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<11} {:>10} {:>9} {:>10} {:>9} {:>9} {:>13} {:>11} {:>9} {:>8}",
        "phase",
        "duration",
        "steps",
        "dt [s]",
        "S",
        "rel.dens",
        "punch stress",
        "height",
        "KE/E_el",
        "wall"
    );
    for p in phases {
        let _ = writeln!(
            s,
            "{:<11} {:>10} {:>9} {:>10.3e} {:>9.1e} {:>9.4} {:>13} {:>11} {:>9} {:>7.1}s",
            p.name,
            duration(p.duration),
            p.steps,
            p.plan.dt,
            p.plan.mass_scaling,
            p.last.relative_density,
            mpa(p.last.punch_stress),
            um(p.last.shown_height()),
            if p.unloaded {
                "-".to_string()
            } else {
                format!("{:.1e}", p.max_energy_ratio)
            },
            p.wall_seconds
        );
        for w in &p.warnings {
            let _ = writeln!(s, "  warning ({}): {w}", p.name);
        }
    }
    s
}

/// What `sinterdem check` prints: the resolved run.
pub fn check_report(
    loaded: &LoadedPipeline,
    execution: crate::params::Execution,
) -> Result<String, Error> {
    let mut sim = Simulation::new(loaded)?;
    sim.set_execution(execution);
    let p = &loaded.pipeline;
    let n = sim.particle_count();
    let mut s = String::new();
    let _ = writeln!(s, "pipeline   {} ({})", p.name, loaded.path.display());
    if !p.description.is_empty() {
        let _ = writeln!(s, "           {}", p.description);
    }
    let _ = writeln!(s, "particles  {n}");
    let _ = writeln!(s, "material   {}", p.materials_summary());
    let _ = writeln!(
        s,
        "{:<11} {:>12} {:>12} {:>12} {:>9} {:>10} {:>12}",
        "phase", "dt [s]", "critical [s]", "stable [s]", "S", "duration", "steps"
    );
    // a fill stops once settled: its step count is a budget, not a cost
    let (mut timed, mut fill) = (0u64, 0u64);
    for plan in &sim.plans {
        let _ = writeln!(
            s,
            "{:<11} {:>12.4e} {:>12.4e} {:>12.4e} {:>9.1e} {:>10} {:>12}{}",
            plan.name,
            plan.dt,
            plan.critical_dt,
            plan.stable_dt,
            plan.mass_scaling,
            duration(plan.duration),
            plan.steps,
            if !plan.name.is_timed() {
                " (budget)"
            } else {
                ""
            }
        );
        if !plan.name.is_timed() {
            fill += plan.steps;
        } else {
            timed += plan.steps;
        }
        let snapshots = p.record.rerun || p.record.mcap;
        for w in cadence_warnings(plan, p.record.every, p.record.particles_every, snapshots) {
            let _ = writeln!(s, "  warning ({}): {w}", plan.name);
        }
    }
    // estimated run time from a short measured burst of steps, after a few that build the
    // first neighbour list (which once made the burst 4× the run's own cost per step)
    sim.begin_phase(0);
    for _ in 0..5 {
        sim.step(crate::process::StepMode::Advance);
    }
    let t = std::time::Instant::now();
    let burst = 20;
    for _ in 0..burst {
        sim.step(crate::process::StepMode::Advance);
    }
    let per_step = t.elapsed().as_secs_f64() / burst as f64;
    let particle_steps = |steps: u64| steps as f64 * n as f64;
    let ns = per_step / n as f64 * 1e9;
    if fill > 0 {
        // the burst ran on the loose powder, which has hardly any contacts yet
        let _ = write!(
            s,
            "estimated  {:.3e} particle-steps after the fill, at least about {} of wall time (at \
             {ns:.0} ns per particle-step on the loose powder; a dense packing costs more a \
             step), plus the fill: it stops once settled, within at most {:.3e} particle-steps \
             (about {})",
            particle_steps(timed),
            duration(per_step * timed as f64),
            particle_steps(fill),
            duration(per_step * fill as f64)
        );
    } else {
        let _ = write!(
            s,
            "estimated  {:.3e} particle-steps, about {} of wall time (at {ns:.0} ns per \
             particle-step)",
            particle_steps(timed),
            duration(per_step * timed as f64)
        );
    }
    let _ = writeln!(s);
    Ok(s)
}
