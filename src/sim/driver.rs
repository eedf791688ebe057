//! The run driver: a short loop over the phases, each entered through its state, stepped until
//! its end condition ([`crate::phases::PhaseCheck`]) holds, sampled on the record cadence, and
//! closed with its last sample and summary. Recorders are plugins on the [`Record`] schedule,
//! which the driver runs at every record tick ([`Simulation::tick`]).
//!
//! Between steps the driver keeps the safe points: every [`SAFE_POINT_EVERY`] steps it stops on
//! a signal (writing a checkpoint), writes a periodic checkpoint, and watches for energy growth;
//! after every step, for a non-finite position; at every sample, for a particle outside the
//! container or an overlap beyond the radius.

use super::{PhasePlan, PhaseSummary, Progress, RunSummary, Simulation, cadence_warnings};
use crate::checkpoint::{self, RunCursor};
use crate::config::Cadence;
use crate::container::{Walls, outside};
use crate::error::{Error, RunError};
use crate::forces::SolverBodies;
use crate::measure::Sample;
use crate::params::StepParams;
use crate::phases::{PhaseCheck, PhaseClock, ProcessPhase};
use crate::process::{Process, StepMode};
use crate::record::{Record, RecordErrors, RecordEvent, RecordTick};
use crate::step::{MaterialRes, StepTally};
use bevy_state::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

/// Steps between two safe points (signal, checkpoint and energy-growth checks).
pub const SAFE_POINT_EVERY: u64 = 32;

/// Steps between two progress reports.
pub const PROGRESS_EVERY: u64 = 256;

/// `next` (a record time) moved past `now` by steps of `every`: by repeated addition, as the
/// recordings' cadence always was, and straight to after `now` when that would take more than
/// a thousand additions (a step longer than the cadence, or an `every` too small to move `next`
/// in floating point), so that the loop always ends.
fn advance_past(next: &mut f64, every: f64, now: f64) {
    for _ in 0..1000 {
        if *next > now {
            return;
        }
        *next += every;
    }
    if *next <= now {
        *next = (now + every).max(now.next_up());
    }
}

impl Simulation {
    /// Run every phase, writing to the recorder plugins the app has; returns the summary. The
    /// recorders are closed whether the run succeeds or not.
    pub fn run(&mut self, progress: &mut dyn Progress) -> Result<RunSummary, Error> {
        self.finish_plugins();
        let result = {
            // the other threads poll for work through the run instead of sleeping between the
            // parallel sections of each step
            let threads = self.app.world().resource::<StepParams>().threads;
            let _warm = crate::workers::KeepWarm::start(threads, self.particle_count());
            self.run_phases(progress)
        };
        self.sync_components();
        let closed = self.tick(RecordEvent::Finished);
        let summary = result?;
        closed?;
        Ok(summary)
    }

    /// Run the [`Record`] schedule for `event`: every recorder plugin writes it.
    pub fn tick(&mut self, event: RecordEvent) -> Result<(), RunError> {
        let world = self.app.world_mut();
        world.insert_resource(RecordTick(event));
        world.run_schedule(Record);
        let errors = std::mem::take(&mut world.resource_mut::<RecordErrors>().0);
        match errors.into_iter().next() {
            None => Ok(()),
            Some(e) => Err(RunError {
                message: format!("cannot write a recording: {e}"),
            }),
        }
    }

    /// Record `sample` (set as the [`Sample`] resource) and keep it in the summary, with what
    /// the tick's measuring systems added to it.
    fn record(&mut self, sample: Sample, particles: bool) -> Result<(), Error> {
        self.app.world_mut().insert_resource(sample);
        self.tick(RecordEvent::Sample {
            particles,
            replay: false,
        })?;
        let sample = self.app.world().resource::<Sample>().clone();
        self.summary.samples.push(sample);
        Ok(())
    }

    /// The run's cursor: a fresh one, or a resumed run's, after the recordings were given what
    /// was recorded before its checkpoint.
    fn start_or_resume(&mut self) -> Result<(RunCursor, bool), Error> {
        let Some(c) = self.pending_cursor.take() else {
            self.summary = RunSummary::default();
            return Ok((RunCursor::default(), false));
        };
        let live = self.app.world().resource::<Sample>().clone();
        for (j, &(time, step, first)) in c.phase_starts.iter().enumerate() {
            let last = c
                .phase_starts
                .get(j + 1)
                .map_or(self.summary.samples.len(), |n| n.2);
            let phase = self.plans[j].name;
            self.tick(RecordEvent::PhaseStarted { phase, time, step })?;
            for k in first..last {
                let sample = self.summary.samples[k].clone();
                self.app.world_mut().insert_resource(sample);
                self.tick(RecordEvent::Sample {
                    particles: false,
                    replay: true,
                })?;
            }
        }
        self.app.world_mut().insert_resource(live);
        Ok((c, true))
    }

    fn run_phases(&mut self, progress: &mut dyn Progress) -> Result<RunSummary, Error> {
        let (mut c, resumed) = self.start_or_resume()?;
        let first = c.phase;
        for k in first..self.pipeline.phases.len() {
            let wall = Instant::now();
            if !(resumed && k == first) {
                self.start_phase(k, &mut c)?;
            }
            self.step_phase(k, &mut c, wall, progress)?;
            self.end_phase(k, &mut c, wall, progress)?;
        }
        let world = self.app.world_mut();
        world
            .resource_mut::<NextState<ProcessPhase>>()
            .set(ProcessPhase::Finished);
        world.run_schedule(StateTransition);
        Ok(self.summary.clone())
    }

    /// Enter phase `k` and start its records.
    fn start_phase(&mut self, k: usize, c: &mut RunCursor) -> Result<(), Error> {
        let plan = self.plans[k].clone();
        self.begin_phase(k);
        let p = self.app.world().resource::<Process>();
        let (time, step) = (p.time, p.step);
        c.phase = k;
        c.step_in_phase = 0;
        c.energies.clear();
        c.last_recorded_step = u64::MAX;
        c.warnings.clear();
        let record = &self.pipeline.record;
        c.warnings.extend(cadence_warnings(
            &plan,
            record.every,
            record.particles_every,
            record.rerun || record.mcap,
        ));
        c.wall_seconds = 0.0;
        c.phase_start = (time, step);
        c.phase_starts
            .push((time, step, self.summary.samples.len()));
        self.tick(RecordEvent::PhaseStarted {
            phase: plan.name,
            time,
            step,
        })?;
        // a new mass scaling changes every kinetic energy at once: the growth check compares
        // with the state at the phase's start under the new S
        c.fast_ratio = self.fastest_particle().0;
        Ok(())
    }

    /// Step phase `k` until its end condition holds, sampling on the record cadence if it is
    /// timed.
    fn step_phase(
        &mut self,
        k: usize,
        c: &mut RunCursor,
        wall: Instant,
        progress: &mut dyn Progress,
    ) -> Result<(), Error> {
        let plan = self.plans[k].clone();
        let timed = plan.name.is_timed();
        let total_steps: u64 = self
            .plans
            .iter()
            .filter(|p| p.name.is_timed())
            .map(|p| p.steps)
            .sum();
        while !self.app.world().resource::<PhaseClock>().over {
            let s = c.step_in_phase;
            if s.is_multiple_of(SAFE_POINT_EVERY) {
                self.safe_point(c, wall)?;
            }
            if timed {
                self.record_if_due(c, &plan)?;
            }
            self.advance_checked()?;
            c.step_in_phase += 1;
            if timed {
                c.steps_done += 1;
            }
            let world = self.app.world_mut();
            world.resource_mut::<PhaseClock>().steps = c.step_in_phase;
            world.run_schedule(PhaseCheck);
            if s.is_multiple_of(PROGRESS_EVERY) {
                let p = self.app.world().resource::<Process>();
                if timed {
                    progress.update(plan.name, p.time, c.steps_done, total_steps);
                } else {
                    progress.update(plan.name, p.filling_time, s, plan.steps);
                }
            }
        }
        let warnings =
            std::mem::take(&mut self.app.world_mut().resource_mut::<PhaseClock>().warnings);
        c.warnings.extend(warnings);
        Ok(())
    }

    /// Sample and record if the record cadence is due at this step.
    fn record_if_due(&mut self, c: &mut RunCursor, plan: &PhasePlan) -> Result<(), Error> {
        let time = self.app.world().resource::<Process>().time;
        if time + 0.5 * plan.dt < c.next_record {
            return Ok(());
        }
        let sample = self.evaluate();
        self.health(Some(&sample))?;
        c.energies.push((
            sample.kinetic_energy + sample.rotational_energy,
            sample.elastic_energy,
        ));
        let particles = time + 0.5 * plan.dt >= c.next_particles;
        if particles {
            advance_past(
                &mut c.next_particles,
                self.pipeline.record.particles_every,
                time + 0.5 * plan.dt,
            );
        }
        c.last_recorded_step = sample.step;
        self.record(sample, particles)?;
        advance_past(
            &mut c.next_record,
            self.pipeline.record.every,
            time + 0.5 * plan.dt,
        );
        Ok(())
    }

    /// The phase's last sample, its quasi-static checks and its summary.
    fn end_phase(
        &mut self,
        k: usize,
        c: &mut RunCursor,
        wall: Instant,
        progress: &mut dyn Progress,
    ) -> Result<(), Error> {
        let plan = self.plans[k].clone();
        let (t_start, step_start) = c.phase_start;
        let sample = self.evaluate();
        self.health(Some(&sample))?;
        if sample.step != c.last_recorded_step {
            c.energies.push((
                sample.kinetic_energy + sample.rotational_energy,
                sample.elastic_energy,
            ));
            let time = sample.time;
            // the next records past this one by half the next phase's step, as that phase's
            // steps test them: not at its first step (this same state), and not half of this
            // phase's step late (which would hide the start of a phase after one of long steps)
            let next_dt = self.plans.get(k + 1).map_or(plan.dt, |p| p.dt);
            let particles =
                time + 0.5 * plan.dt >= c.next_particles || k + 1 == self.pipeline.phases.len();
            if particles {
                advance_past(
                    &mut c.next_particles,
                    self.pipeline.record.particles_every,
                    time + 0.5 * next_dt,
                );
            }
            self.record(sample.clone(), particles)?;
            advance_past(
                &mut c.next_record,
                self.pipeline.record.every,
                time + 0.5 * next_dt,
            );
        }
        self.tick(RecordEvent::PhaseEnded {
            phase: plan.name,
            index: k,
        })?;
        let energies = &c.energies;
        let mut warnings = std::mem::take(&mut c.warnings);
        let max_ratio = energy_ratio(energies);
        let process = self.app.world().resource::<Process>().clone();
        let duration = if plan.name.is_timed() {
            process.time - t_start
        } else {
            process.filling_time
        };
        let period_ratio = self.column_period() / plan.duration.max(f64::MIN_POSITIVE);
        // a phase whose packing carries next to nothing of the run's largest elastic energy is
        // unloaded (a compact ejected and at rest): its kinetic over elastic energy means
        // nothing
        let run_elastic = self
            .summary
            .samples
            .iter()
            .map(|s| s.elastic_energy)
            .fold(0.0, f64::max);
        let phase_elastic = energies.iter().map(|e| e.1).fold(0.0, f64::max);
        let unloaded = phase_elastic < 1e-5 * run_elastic;
        if plan.name.is_timed() && plan.duration > 0.0 && !unloaded {
            // calibrated on the NiAl mass-scaling study (docs/performance.md): at a typical
            // ratio of 1e-2 the stresses differ from a run with 10× less mass scaling by
            // ≤ 1.2 % of the load; the warning starts at three times that
            let typical = median_energy_ratio(energies);
            if typical > 3e-2 {
                warnings.push(format!(
                    "not quasi-static: the kinetic energy is typically {:.1e} of the elastic energy; lower the mass scaling",
                    typical
                ));
            }
            let ramps = process.phase.as_ref().is_some_and(|p| {
                p.temperature.0 != p.temperature.1 || p.pressure.0 != p.pressure.1
            });
            if ramps && period_ratio > 0.05 && self.app.world().resource::<Walls>().is_die() {
                warnings.push(format!(
                    "not quasi-static: the specimen's natural period is {:.1} % of the phase duration; lower the mass scaling",
                    100.0 * period_ratio
                ));
            }
        }
        let ps = PhaseSummary {
            name: plan.name,
            duration,
            steps: process.step - step_start,
            plan: plan.clone(),
            last: sample,
            max_energy_ratio: max_ratio,
            unloaded,
            period_ratio,
            wall_seconds: c.wall_seconds + wall.elapsed().as_secs_f64(),
            warnings,
        };
        progress.phase_done(&ps);
        self.summary.phases.push(ps);
        Ok(())
    }

    /// Stop with [`Error::Interrupted`] if a signal arrived.
    fn check_interrupt(&self) -> Result<(), Error> {
        let Some(flag) = &self.interrupt else {
            return Ok(());
        };
        let signal = flag.load(std::sync::atomic::Ordering::Relaxed);
        if signal == 0 {
            return Ok(());
        }
        let p = self.app.world().resource::<Process>();
        let name = if signal == 15 { "SIGTERM" } else { "SIGINT" };
        Err(Error::Interrupted {
            signal: signal as i32,
            message: format!(
                "interrupted by {name} at step {}, process time {:.3} s, in phase {} ({}); recordings are closed and hold the run up to here",
                p.step,
                p.time,
                p.phase.as_ref().map_or(0, |ph| ph.index + 1),
                p.phase.as_ref().map_or(ProcessPhase::Setup, |ph| ph.name),
            ),
        })
    }

    /// One advancing step, failing on a non-finite position.
    fn advance_checked(&mut self) -> Result<(), RunError> {
        self.run_step(StepMode::Advance);
        if self
            .app
            .world()
            .resource::<StepTally>()
            .non_finite
            .is_some()
        {
            self.health(None)?;
        }
        Ok(())
    }

    /// Check for a numerical blow-up: non-finite values, particles outside the container.
    pub fn health(&mut self, sample: Option<&Sample>) -> Result<(), RunError> {
        let world = self.app.world_mut();
        let process = world.resource::<Process>().clone();
        let where_ = |i: usize| {
            format!(
                "at step {}, process time {:.6} s (phase {}), particle {i}",
                process.step,
                process.time,
                process
                    .phase
                    .as_ref()
                    .map_or(ProcessPhase::Setup, |p| p.name)
            )
        };
        if let Some(i) = world.resource::<StepTally>().non_finite {
            return Err(RunError {
                message: format!(
                    "numerical instability: non-finite position {}; reduce the time step \
                     (integrator.time_step) or increase the mass scaling",
                    where_(i)
                ),
            });
        }
        if let Some(s) = sample {
            let values = [
                s.kinetic_energy,
                s.rotational_energy,
                s.relative_density,
                s.punch_stress,
                s.stress.norm(),
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(RunError {
                    message: format!(
                        "numerical instability: non-finite measurement {}",
                        where_(0)
                    ),
                });
            }
            let walls = world.resource::<Walls>().clone();
            let bodies = world.resource::<SolverBodies>();
            if let Some(i) = bodies
                .x
                .iter()
                .zip(&bodies.r)
                .position(|(x, r)| outside(&walls, x, *r))
            {
                return Err(RunError {
                    message: format!(
                        "numerical instability: a particle left the container {}; reduce the time \
                         step or the loading rate",
                        where_(i)
                    ),
                });
            }
            if s.max_relative_overlap > 1.0 {
                return Err(RunError {
                    message: format!(
                        "numerical instability: an overlap exceeds the particle radius {}",
                        where_(0)
                    ),
                });
            }
        }
        Ok(())
    }

    /// Between two steps: stop on a signal (writing a checkpoint), write a periodic checkpoint,
    /// and watch for energy growth.
    fn safe_point(&mut self, c: &mut RunCursor, phase_wall: Instant) -> Result<(), Error> {
        if let Err(e) = self.check_interrupt() {
            let Error::Interrupted { signal, message } = e else {
                return Err(e);
            };
            let message = match self.write_checkpoint(c, phase_wall) {
                Some(Ok(path)) => format!(
                    "{message}; checkpoint written: continue with `{}`",
                    continue_command(&self.loaded, &path)
                ),
                Some(Err(w)) => format!("{message}; the checkpoint could not be written: {w}"),
                None => message,
            };
            return Err(Error::Interrupted { signal, message });
        }
        let step = self.app.world().resource::<Process>().step;
        let due = match self.pipeline.record.checkpoint_every {
            Some(Cadence::Steps(n)) => step >= c.last_checkpoint_step + n,
            Some(Cadence::Minutes(m)) => self.last_checkpoint.elapsed().as_secs_f64() >= 60.0 * m,
            None => false,
        };
        if due
            && step > 0
            && let Some(Err(e)) = self.write_checkpoint(c, phase_wall)
        {
            return Err(RunError {
                message: format!("cannot write the checkpoint: {e}"),
            }
            .into());
        }
        self.energy_check(c)?;
        Ok(())
    }

    /// Write the current state to the checkpoint file, if there is one.
    fn write_checkpoint(
        &mut self,
        c: &mut RunCursor,
        phase_wall: Instant,
    ) -> Option<std::io::Result<PathBuf>> {
        let path = self.checkpoint_path.clone()?;
        c.last_checkpoint_step = self.app.world().resource::<Process>().step;
        let mut cursor = c.clone();
        cursor.wall_seconds += phase_wall.elapsed().as_secs_f64();
        let ck = self.capture(cursor);
        self.last_checkpoint = Instant::now();
        Some(checkpoint::write(&path, &ck).map(|_| path))
    }

    /// The largest `m S v² / (k_n (r/2)²)` over the particles (in the solver view), and its
    /// particle.
    fn fastest_particle(&mut self) -> (f64, usize) {
        let world = self.app.world();
        let s = world.resource::<StepParams>().mass_scaling;
        let k = world.resource::<MaterialRes>().0.contact_stiffness;
        let b = world.resource::<SolverBodies>();
        let (mut worst, mut at) = (0.0f64, 0usize);
        for (i, ((v, m), r)) in b.v.iter().zip(&b.m).zip(&b.r).enumerate() {
            let ratio = m * s * v.norm_squared() / (k * 0.25 * r * r);
            if ratio > worst {
                (worst, at) = (ratio, i);
            }
        }
        (worst, at)
    }

    /// Energy growth: stop when a particle's kinetic energy exceeds the elastic energy of an
    /// overlap of half its radius, `½ m S v² > ½ k_n (r/2)²` (a quasi-static process never comes
    /// near it), while growing fourfold or more since the last check.
    fn energy_check(&mut self, c: &mut RunCursor) -> Result<(), RunError> {
        let (worst, at) = self.fastest_particle();
        let process = self.app.world().resource::<Process>();
        let before = std::mem::replace(&mut c.fast_ratio, worst);
        if worst > 1.0 && worst > 4.0 * before {
            return Err(RunError {
                message: format!(
                    "numerical instability: energy growth at step {}, process time {:.4e} s \
                     (phase {}), particle {at}: its kinetic energy reached {worst:.1} × the \
                     elastic energy of an overlap of half its radius{}; reduce the time step \
                     (integrator.time_step: Auto(safety: …)) or increase the mass scaling",
                    process.step,
                    process.time,
                    process
                        .phase
                        .as_ref()
                        .map_or(ProcessPhase::Setup, |p| p.name),
                    if before > 0.0 {
                        let growth = worst / before;
                        if growth < 1e3 {
                            format!(", {growth:.0}× more than {SAFE_POINT_EVERY} steps before")
                        } else {
                            format!(", {growth:.1e}× more than {SAFE_POINT_EVERY} steps before")
                        }
                    } else {
                        String::new()
                    },
                ),
            });
        }
        Ok(())
    }
}

/// Median kinetic / elastic energy ratio of the loaded samples (bursts of rearrangement in a
/// frictionless packing are dynamic by nature; a quasi-static run keeps the typical ratio small).
fn median_energy_ratio(energies: &[(f64, f64)]) -> f64 {
    let mut r = loaded_energy_ratios(energies);
    if r.is_empty() {
        return 0.0;
    }
    r.sort_by(|a, b| a.total_cmp(b));
    r[r.len() / 2]
}

/// Kinetic / elastic energy of the samples whose elastic energy is at least 1 % of the
/// phase's largest (the ratio means nothing in an unloaded packing).
fn loaded_energy_ratios(energies: &[(f64, f64)]) -> Vec<f64> {
    let e_max = energies.iter().map(|e| e.1).fold(0.0, f64::max);
    energies
        .iter()
        .filter(|e| e.1 > 0.01 * e_max && e.1 > 0.0)
        .map(|e| e.0 / e.1)
        .collect()
}

/// Largest kinetic / elastic energy ratio among samples whose elastic energy is at least 1 % of
/// the phase's largest (the ratio means nothing in an unloaded packing).
fn energy_ratio(energies: &[(f64, f64)]) -> f64 {
    loaded_energy_ratios(energies)
        .into_iter()
        .fold(0.0, f64::max)
}

/// The command that continues the run of `loaded` from the checkpoint at `checkpoint`: the same
/// file, the same `--set` overrides, the output directory the checkpoint is in.
pub fn continue_command(
    loaded: &crate::config::LoadedPipeline,
    checkpoint: &std::path::Path,
) -> String {
    let quote = |s: &str| {
        if !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./=:+,".contains(c))
        {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', "'\\''"))
        }
    };
    let mut cmd = format!(
        "sinterdem run {}",
        quote(&loaded.path.display().to_string())
    );
    if let Some(dir) = checkpoint.parent().filter(|d| !d.as_os_str().is_empty()) {
        cmd += &format!(" --out {}", quote(&dir.display().to_string()));
    }
    for o in &loaded.overrides {
        cmd += &format!(" --set {}", quote(o));
    }
    cmd + &format!(" --resume {}", quote(&checkpoint.display().to_string()))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_continue_command_keeps_the_output_directory_and_the_overrides() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/pipelines/small_die.ron"
        ))
        .unwrap();
        let overrides = [
            "powder.count=200".to_string(),
            "phases.1.pressure=20.0e6".to_string(),
        ];
        let loaded = crate::config::parse_pipeline(
            &text,
            std::path::Path::new("my runs/small_die.ron"),
            &overrides,
        )
        .unwrap();
        let cmd =
            super::continue_command(&loaded, std::path::Path::new("out/small_die.checkpoint"));
        assert_eq!(
            cmd,
            "sinterdem run 'my runs/small_die.ron' --out out --set powder.count=200 \
             --set phases.1.pressure=20.0e6 --resume out/small_die.checkpoint"
        );
    }

    use super::advance_past;
    use crate::phases::ProcessPhase;
    use crate::sim::{PhasePlan, cadence_warnings};

    #[test]
    fn a_record_cadence_moves_past_the_clock_by_the_same_additions_as_before() {
        let (mut next, every, now) = (0.0, 0.1, 0.35);
        advance_past(&mut next, every, now);
        let mut by_hand: f64 = 0.0;
        while by_hand <= now {
            by_hand += every;
        }
        assert_eq!(next.to_bits(), by_hand.to_bits());
    }

    #[test]
    fn a_record_cadence_too_fine_for_the_clock_still_moves_past_it() {
        // 1e-9 s added to 1e12 s leaves it unchanged in f64: the loop used to spin for ever
        let mut next = 1e12;
        advance_past(&mut next, 1e-9, 1e12);
        assert!(next > 1e12, "{next}");
        // a step far longer than the cadence: just past the clock, not a million additions
        let mut next = 0.0;
        advance_past(&mut next, 1e-6, 1.0);
        assert!(next > 1.0 && next <= 1.0 + 1e-6, "{next}");
    }

    #[test]
    fn a_record_cadence_finer_than_the_time_step_is_a_warning_naming_its_field() {
        let plan = |name| PhasePlan {
            name,
            dt: 1e-3,
            critical_dt: 5e-3,
            stable_dt: 2e-3,
            mass_scaling: 1.0,
            steps: 1000,
            duration: 1.0,
        };
        assert!(cadence_warnings(&plan(ProcessPhase::Compaction), 1e-2, 1e-1, true).is_empty());
        let w = cadence_warnings(&plan(ProcessPhase::Compaction), 1e-4, 1e-1, true);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("record.every (1.000e-4 s)"), "{w:?}");
        let w = cadence_warnings(&plan(ProcessPhase::Sintering), 1e-4, 1e-4, true);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[1].starts_with("record.particles_every"), "{w:?}");
        // snapshots are taken only for a Rerun or MCAP recording
        assert_eq!(
            cadence_warnings(&plan(ProcessPhase::Sintering), 1e-4, 1e-4, false).len(),
            1
        );
        // the filling takes no samples on the cadence
        assert!(cadence_warnings(&plan(ProcessPhase::Filling), 1e-4, 1e-4, true).is_empty());
    }
}
