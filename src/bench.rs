//! `sinterdem bench`: the kernel's cost per particle-step, and run time against error.
//!
//! * `sinterdem bench FILE.ron [--steps M]` times M steps of the first phase after 100 untimed
//!   ones and prints nanoseconds per particle-step (on the `--threads` pool, default 1).
//! * `sinterdem bench FILE.ron --vary PATH=V1,V2,…` runs every variant, measures its wall time
//!   and its error against the most accurate variant (the one with the most particle-steps):
//!   the largest absolute difference of the relative-density curve, and the root-mean-square
//!   difference of the axial and radial stress curves over the largest applied pressure, at the
//!   process times both record. It prints a table and writes `NAME_bench.csv` and, with the
//!   `plots` feature, `NAME_bench.{png,svg}` (error against wall time).

use crate::config::{LoadedPipeline, parse_pipeline};
use crate::error::Error;
use crate::measure::Sample;
use crate::params::Execution;
use crate::sim::Simulation;
use crate::step::StepSet;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Result of a kernel timing.
#[derive(Debug, Clone)]
pub struct KernelTiming {
    /// Particles.
    pub particles: usize,
    /// Timed steps.
    pub steps: u64,
    /// Wall seconds of the timed steps.
    pub seconds: f64,
    /// Nanoseconds per particle-step.
    pub ns_per_particle_step: f64,
    /// Particle–particle contacts at the end.
    pub contacts: usize,
    /// Candidate pairs in the Verlet list at the end.
    pub candidates: usize,
    /// Verlet-list builds during the timed steps.
    pub rebuilds: u64,
    /// Peak resident memory of the process per particle, bytes (Linux `VmHWM`), if known.
    pub bytes_per_particle: Option<f64>,
    /// Wall seconds of the timed steps spent in each stage of the step, in step order.
    /// (In the order of [`StepSet::ALL`].)
    pub stages: [f64; StepSet::COUNT],
}

impl KernelTiming {
    /// "contact forces 55.0 %, neighbours 21.3 %, …": the stages' shares of the timed steps' wall
    /// time in step order, then the time outside the step schedule ("between steps"); shares
    /// below 0.05 % left out.
    pub fn stage_shares(&self) -> String {
        let staged: f64 = self.stages.iter().sum();
        let between = (self.seconds - staged).max(0.0);
        let total = self.seconds.max(staged);
        StepSet::ALL
            .iter()
            .zip(self.stages)
            .map(|(set, t)| (set.name(), t))
            .chain([("between steps", between)])
            .filter(|s| s.1 >= 5e-4 * total)
            .map(|(name, t)| format!("{name} {:.1} %", 100.0 * t / total))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Peak resident memory of this process, bytes (Linux `VmHWM`).
pub fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

/// How long a cache line takes to go from one core to another and back, ns: two threads hand
/// a flag to each other [`ROUND_TRIPS`] times in batches of a hundred, and this is the median
/// batch's time per round trip. Each side spins, and yields its core after a thousand spins
/// (so that on a loaded machine the other can run). `None` with a single logical core
/// ([`cores`]), or when the round trips take more than a second (a machine busy with other
/// work: then the time says nothing about the cores).
///
/// The two-thread speed-up depends on it more than on anything in the code: on this
/// project's VMs the host places the two virtual cores near each other (about 100 ns) or far
/// apart (400–500 ns), for minutes at a time, and two threads then give about 1.9× or 1.7×
/// at 10⁴ particles (`docs/performance.md`, Threads). Benchmarks print it beside
/// a thread comparison so that a figure says which state the host was in.
pub fn core_round_trip() -> Option<f64> {
    use std::sync::atomic::{AtomicU32, Ordering};
    use std::time::{Duration, Instant};
    const BATCH: u32 = 100;
    if cores() < 2 {
        return None;
    }
    let flag = AtomicU32::new(0);
    let limit = Duration::from_secs(1);
    let batches = ROUND_TRIPS / BATCH;
    // wait until `flag` holds `value`: false after the time limit
    let wait = |value: u32, start: Instant| {
        let mut spins = 0u32;
        while flag.load(Ordering::Acquire) != value {
            spins += 1;
            if spins < 1000 {
                std::hint::spin_loop();
            } else if start.elapsed() > limit {
                return false;
            } else {
                spins = 0;
                std::thread::yield_now();
            }
        }
        true
    };
    std::thread::scope(|scope| {
        let answer = scope.spawn(|| {
            let start = Instant::now();
            // the k-th ping is 2k + 1, its answer 2k + 2
            for k in 0..ROUND_TRIPS {
                if !wait(2 * k + 1, start) {
                    return;
                }
                flag.store(2 * k + 2, Ordering::Release);
            }
        });
        let start = Instant::now();
        let mut times = Vec::with_capacity(batches as usize);
        let mut value = 0;
        'batches: for _ in 0..batches {
            let t = Instant::now();
            for _ in 0..BATCH {
                flag.store(value + 1, Ordering::Release);
                if !wait(value + 2, start) {
                    break 'batches;
                }
                value += 2;
            }
            times.push(t.elapsed().as_secs_f64() * 1e9 / BATCH as f64);
        }
        // the answering thread stops at its count or its time limit
        let _ = answer.join();
        if times.len() < batches as usize {
            return None;
        }
        times.sort_by(f64::total_cmp);
        Some(times[times.len() / 2])
    })
}

/// The logical cores this process may run on.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Round trips timed by [`core_round_trip`] (about 2–10 ms on this project's hosts).
pub const ROUND_TRIPS: u32 = 20_000;

/// The processor this runs on, as the system names it (Linux `/proc/cpuinfo`), and its logical
/// cores: benchmark figures differ by a factor of two between the kinds of host this project
/// has run on, so a figure should say where it was measured.
pub fn processor() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_string())
        })
        .unwrap_or_else(|| "unknown processor".to_string());
    let cores = cores();
    format!(
        "{model}, {cores} logical core{}",
        if cores == 1 { "" } else { "s" }
    )
}

/// Advance `steps` steps; returns their wall seconds and the seconds of each stage of the step
/// (in the order of [`crate::step::StepSet::ALL`]).
fn timed_advance(sim: &mut Simulation, steps: u64) -> (f64, [f64; StepSet::COUNT]) {
    crate::step::clock_stages(&mut sim.app);
    let t = Instant::now();
    sim.advance(steps);
    let seconds = t.elapsed().as_secs_f64();
    let stages = sim.app.world().resource::<crate::step::StageTimes>();
    (seconds, stages.seconds)
}

/// Time `steps` steps of the first phase after `warm` untimed ones, run as `execution` says.
pub fn kernel(
    loaded: &LoadedPipeline,
    steps: u64,
    warm: u64,
    execution: Execution,
) -> Result<KernelTiming, Error> {
    let mut sim = Simulation::new(loaded)?;
    sim.set_execution(execution);
    let n = sim.particle_count();
    sim.begin_phase(0);
    sim.advance(warm);
    let builds0 = sim
        .app
        .world()
        .resource::<crate::neighbour::VerletList>()
        .builds;
    let (seconds, stages) = timed_advance(&mut sim, steps);
    let contacts = sim
        .app
        .world()
        .resource::<crate::step::StepTally>()
        .pairs
        .contacts;
    let candidates = sim
        .app
        .world()
        .resource::<crate::neighbour::ContactList>()
        .pairs
        .len();
    let rebuilds = sim
        .app
        .world()
        .resource::<crate::neighbour::VerletList>()
        .builds
        - builds0;
    Ok(KernelTiming {
        particles: n,
        steps,
        seconds,
        ns_per_particle_step: seconds * 1e9 / (n as f64 * steps as f64),
        contacts,
        candidates,
        rebuilds,
        bytes_per_particle: peak_memory().map(|m| m as f64 / n as f64),
        stages,
    })
}

/// One thread count's share of [`kernel_interleaved`].
#[derive(Debug, Clone)]
pub struct ThreadTiming {
    /// Threads of the pool.
    pub threads: usize,
    /// Wall seconds summed over this count's bursts.
    pub seconds: f64,
    /// Nanoseconds per particle-step over all its bursts.
    pub ns_per_particle_step: f64,
    /// Nanoseconds per particle-step of its fastest burst.
    pub fastest_burst_ns: f64,
    /// Nanoseconds per particle-step in each stage of the step, over all its bursts.
    pub stages: [f64; StepSet::COUNT],
    /// The median over the rounds of the first count's burst time over this count's in the
    /// same round: bursts next to each other see the same state of a shared machine, so this
    /// holds still where the totals drift with the host's speed.
    pub median_burst_speedup: f64,
    /// The lower and upper quartiles of those rounds' speed-ups: how far the host's state
    /// scattered them.
    pub burst_speedup_quartiles: (f64, f64),
}

/// The lower quartile, the median and the upper quartile of `sorted` (ascending, not empty),
/// each the entry at that fraction of the length (rounded down), as the median of an even
/// count is taken as its upper middle entry.
pub fn quartiles(sorted: &[f64]) -> (f64, f64, f64) {
    let at = |q: usize| sorted[(sorted.len() * q / 4).min(sorted.len() - 1)];
    (at(1), at(2), at(3))
}

/// Time `steps` steps of the first phase (after `warm` untimed ones) once for each entry of
/// `threads`, in bursts of `burst` steps that take turns: burst 1 with the first count, burst 1
/// with the second, …, then burst 2 with each. All counts advance the same simulation (its
/// states are bitwise the same for any thread count), so each sees the same mix of packing
/// states, and a machine whose speed drifts over seconds (a shared VM) slows every count alike.
/// The counts share the current rayon pool (each burst's [`Execution::threads`] limits how
/// many of its threads the steps use); a count above its size is refused. `kernel` forces the
/// pair kernel (`None`: the fastest).
pub fn kernel_interleaved(
    loaded: &LoadedPipeline,
    steps: u64,
    warm: u64,
    threads: &[usize],
    burst: u64,
    kernel: Option<crate::forces::PairKernel>,
) -> Result<Vec<ThreadTiming>, Error> {
    let pool = rayon::current_num_threads();
    if let Some(&t) = threads.iter().find(|&&t| t == 0 || t > pool) {
        return Err(crate::InputError::new(
            &loaded.path,
            0,
            0,
            "--compare-threads",
            format!("{t} threads: give counts from 1 to {pool} (the pool's size)"),
        )
        .into());
    }
    let mut sim = Simulation::new(loaded)?;
    sim.set_execution(Execution {
        kernel,
        threads: threads.first().copied(),
    });
    let n = sim.particle_count().max(1) as f64;
    sim.begin_phase(0);
    sim.advance(warm);
    let burst = burst.max(1);
    let mut out: Vec<ThreadTiming> = threads
        .iter()
        .map(|&t| ThreadTiming {
            threads: t,
            seconds: 0.0,
            ns_per_particle_step: 0.0,
            fastest_burst_ns: f64::INFINITY,
            stages: [0.0; StepSet::COUNT],
            median_burst_speedup: 1.0,
            burst_speedup_quartiles: (1.0, 1.0),
        })
        .collect();
    // each count's burst times over the first count's, round by round
    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); threads.len()];
    let mut done = 0;
    while done < steps {
        let m = burst.min(steps - done);
        let mut first = 0.0;
        for (k, o) in out.iter_mut().enumerate() {
            sim.set_execution(Execution {
                kernel,
                threads: Some(o.threads),
            });
            let (s, staged) = timed_advance(&mut sim, m);
            if k == 0 {
                first = s;
            }
            ratios[k].push(first / s.max(1e-12));
            o.seconds += s;
            o.fastest_burst_ns = o.fastest_burst_ns.min(s * 1e9 / (n * m as f64));
            for (a, b) in o.stages.iter_mut().zip(staged) {
                *a += b;
            }
        }
        done += m;
    }
    let per = 1e9 / (n * steps.max(1) as f64);
    for (o, mut r) in out.iter_mut().zip(ratios) {
        r.sort_by(f64::total_cmp);
        let (low, median, high) = quartiles(&r);
        o.median_burst_speedup = median;
        o.burst_speedup_quartiles = (low, high);
        o.ns_per_particle_step = o.seconds * per;
        o.stages.iter_mut().for_each(|t| *t *= per);
    }
    Ok(out)
}

/// One variant of a `--vary` run.
#[derive(Debug, Clone)]
pub struct VariantResult {
    /// The value given to the varied path.
    pub value: String,
    /// Wall seconds.
    pub seconds: f64,
    /// Σ steps × particles.
    pub particle_steps: f64,
    /// Max |ρ − ρ_ref|.
    pub density_error: f64,
    /// RMS(σ_zz − σ_zz,ref) / p_max.
    pub axial_error: f64,
    /// RMS(σ_rr − σ_rr,ref) / p_max.
    pub radial_error: f64,
    /// (density, axial, radial) errors against the next more expensive variant (`None` for the
    /// most expensive): with variants a factor apart, the error of one step of refinement.
    pub step_errors: Option<(f64, f64, f64)>,
    /// The samples.
    pub samples: Vec<Sample>,
    /// Why the variant's run failed (then it has no errors).
    pub failure: Option<String>,
}

fn key(s: &Sample) -> (crate::phases::ProcessPhase, i64) {
    (s.phase, (s.time * 1e6).round() as i64)
}

/// Errors of `samples` against `reference` at the process times both record.
pub fn errors(samples: &[Sample], reference: &[Sample]) -> (f64, f64, f64) {
    let p_max = reference
        .iter()
        .map(|s| s.pressure.abs())
        .fold(0.0, f64::max)
        .max(1.0);
    let mut k = 0;
    let (mut dens, mut ax, mut rad, mut n) = (0.0f64, 0.0, 0.0, 0usize);
    for s in samples.iter().filter(|s| s.phase.is_timed()) {
        while k < reference.len() && key(&reference[k]) != key(s) && reference[k].time <= s.time {
            k += 1;
        }
        let Some(r) = reference.get(k) else { break };
        if key(r) != key(s) {
            continue;
        }
        dens = dens.max((s.relative_density - r.relative_density).abs());
        ax += (s.axial() - r.axial()).powi(2);
        rad += (s.radial() - r.radial()).powi(2);
        n += 1;
    }
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    (
        dens,
        (ax / n as f64).sqrt() / p_max,
        (rad / n as f64).sqrt() / p_max,
    )
}

/// Run every variant of `path` = each of `values` and compare them.
pub fn vary(
    loaded: &LoadedPipeline,
    path: &str,
    values: &[String],
    execution: Execution,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<VariantResult>, Error> {
    let mut out = Vec::new();
    for v in values {
        progress(&format!("running {path}={v}"));
        let overrides = vec![
            format!("{path}={v}"),
            "record.csv=false".to_string(),
            "record.mcap=false".to_string(),
            "record.rerun=false".to_string(),
        ];
        let variant = parse_pipeline(&loaded.source, &loaded.path, &overrides)?;
        let t = Instant::now();
        let mut sim = Simulation::new(&variant)?;
        sim.set_execution(execution);
        let n = sim.particle_count() as f64;
        // a variant that blows up is a result of the study, not the end of it
        let (summary, failure) = match sim.run(&mut ()) {
            Ok(s) => (s, None),
            Err(e @ Error::Run(_)) => {
                progress(&format!("  failed: {e}"));
                (sim.summary.clone(), Some(e.to_string()))
            }
            Err(e) => return Err(e),
        };
        let seconds = t.elapsed().as_secs_f64();
        // every step actually taken, the fill's included
        let steps = sim.app.world().resource::<crate::process::Process>().step;
        out.push(VariantResult {
            value: v.clone(),
            seconds,
            particle_steps: steps as f64 * n,
            density_error: 0.0,
            axial_error: 0.0,
            radial_error: 0.0,
            step_errors: None,
            samples: summary.samples,
            failure,
        });
    }
    let ok: Vec<usize> = (0..out.len())
        .filter(|&k| out[k].failure.is_none())
        .collect();
    let Some(&reference) = ok
        .iter()
        .max_by(|&&a, &&b| out[a].particle_steps.total_cmp(&out[b].particle_steps))
    else {
        return Ok(out);
    };
    let ref_samples = out[reference].samples.clone();
    for &k in &ok {
        let r = &mut out[k];
        let (d, a, rr) = errors(&r.samples, &ref_samples);
        r.density_error = d;
        r.axial_error = a;
        r.radial_error = rr;
    }
    // each variant against the cheapest variant that costs more
    let costs: Vec<f64> = out.iter().map(|r| r.particle_steps).collect();
    for &k in &ok {
        let next = ok
            .iter()
            .copied()
            .filter(|&j| costs[j] > costs[k])
            .min_by(|&a, &b| costs[a].total_cmp(&costs[b]));
        if let Some(j) = next {
            out[k].step_errors = Some(errors(&out[k].samples, &out[j].samples));
        }
    }
    Ok(out)
}

/// The seed-to-seed spread of a `--vary` study: the variant `path = value` run with each of
/// `seeds`, and each run's errors ([`errors`]) against the first seed's. A granular packing is
/// chaotic, so two seeds differ by more than the discretisation does below some setting: an
/// error under this floor is noise, not a measurable difference.
#[derive(Debug, Clone)]
pub struct SeedSpread {
    /// The varied path's value the seeds ran at.
    pub value: String,
    /// The seeds; the first is the reference.
    pub seeds: Vec<u64>,
    /// (density, axial, radial) errors of each later seed against the first.
    pub errors: Vec<(f64, f64, f64)>,
}

impl SeedSpread {
    /// The largest error of each kind over the seeds: the floor.
    pub fn floor(&self) -> (f64, f64, f64) {
        self.errors.iter().fold((0.0, 0.0, 0.0), |a, e| {
            (a.0.max(e.0), a.1.max(e.1), a.2.max(e.2))
        })
    }

    /// The lines printed below the table: the floor, and which variants' errors lie under it.
    pub fn report(&self, path: &str, results: &[VariantResult]) -> String {
        let (d, a, r) = self.floor();
        let mut s = format!(
            "seed-to-seed spread ({path}={}, seeds {:?}, largest against seed {}): density {d:.2e}, axial {:.3}%, radial {:.3}%\n",
            self.value,
            self.seeds,
            self.seeds[0],
            100.0 * a,
            100.0 * r
        );
        let under = |f: &dyn Fn(&VariantResult) -> f64, floor: f64| -> String {
            let v: Vec<&str> = results
                .iter()
                .filter(|x| x.failure.is_none() && f(x) > 0.0 && f(x) <= floor)
                .map(|x| x.value.as_str())
                .collect();
            if v.is_empty() {
                "none".into()
            } else {
                v.join(", ")
            }
        };
        let _ = writeln!(
            s,
            "errors below the spread (not distinguishable from another packing): density: {}; axial: {}; radial: {}",
            under(&|x| x.density_error, d),
            under(&|x| x.axial_error, a),
            under(&|x| x.radial_error, r)
        );
        s
    }
}

/// Run `path = value` for every seed of `seeds` (at least two) and measure their spread.
pub fn seed_spread(
    loaded: &LoadedPipeline,
    path: &str,
    value: &str,
    seeds: &[u64],
    execution: Execution,
    progress: &mut dyn FnMut(&str),
) -> Result<SeedSpread, Error> {
    let mut runs = Vec::with_capacity(seeds.len());
    for seed in seeds {
        progress(&format!("running {path}={value} with seed {seed}"));
        let overrides = vec![
            format!("{path}={value}"),
            format!("seed={seed}"),
            "record.csv=false".to_string(),
            "record.mcap=false".to_string(),
            "record.rerun=false".to_string(),
        ];
        let variant = parse_pipeline(&loaded.source, &loaded.path, &overrides)?;
        let mut sim = Simulation::new(&variant)?;
        sim.set_execution(execution);
        runs.push(sim.run(&mut ())?.samples);
    }
    let errors = runs[1..].iter().map(|r| errors(r, &runs[0])).collect();
    Ok(SeedSpread {
        value: value.to_string(),
        seeds: seeds.to_vec(),
        errors,
    })
}

/// The table `sinterdem bench --vary` prints; the pipeline's own value (`default`) is marked
/// with a `*`.
pub fn table(path: &str, results: &[VariantResult], default: Option<&str>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>9} {:>14} {:>11} {:>10} {:>10}   {:>11} {:>10} {:>10}",
        path.rsplit('.').next().unwrap_or(path),
        "wall [s]",
        "particle-steps",
        "density err",
        "axial err",
        "radial err",
        "vs next: ρ",
        "axial",
        "radial"
    );
    for r in results {
        let value = if is_default(&r.value, default) {
            format!("{} *", r.value)
        } else {
            r.value.clone()
        };
        if let Some(f) = &r.failure {
            let _ = writeln!(
                s,
                "{:<28} {:>9.2} {:>14.3e}   failed: {}",
                value,
                r.seconds,
                r.particle_steps,
                f.chars().take(90).collect::<String>()
            );
            continue;
        }
        let next = match r.step_errors {
            Some((d, a, rr)) => format!("{:>11.2e} {:>9.3}% {:>9.3}%", d, 100.0 * a, 100.0 * rr),
            None => format!("{:>11} {:>10} {:>10}", "—", "—", "—"),
        };
        let _ = writeln!(
            s,
            "{:<28} {:>9.2} {:>14.3e} {:>11.2e} {:>9.3}% {:>9.3}%   {next}",
            value,
            r.seconds,
            r.particle_steps,
            r.density_error,
            100.0 * r.axial_error,
            100.0 * r.radial_error
        );
    }
    if results.iter().any(|r| is_default(&r.value, default)) {
        let _ = writeln!(s, "* the pipeline's own {path}");
    }
    s
}

/// Whether `value` is the pipeline's own setting `default` (the same RON text but for
/// spaces).
pub fn is_default(value: &str, default: Option<&str>) -> bool {
    let bare = |s: &str| s.chars().filter(|c| !c.is_whitespace()).collect::<String>();
    default.is_some_and(|d| bare(d) == bare(value))
}

/// A variant's value as a plot labels it: the number of a one-field setting
/// (`Auto(period_fraction: 0.0126)` → `0.0126`), else the value.
pub fn short_label(value: &str) -> String {
    match value.rsplit_once(':') {
        Some((_, tail)) if !value.contains(',') => tail.trim().trim_end_matches(')').trim().into(),
        _ => value.trim().into(),
    }
}

/// Write `results` as CSV (and a plot with the `plots` feature) into `dir`. `default` is the
/// pipeline's own value of `path` (RON text), which the plot marks.
pub fn write(
    dir: &Path,
    name: &str,
    path: &str,
    results: &[VariantResult],
    default: Option<&str>,
) -> std::io::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut text = String::from(
        "variant,value,wall_seconds,particle_steps,density_error,axial_error,radial_error,\
         next_density_error,next_axial_error,next_radial_error,failure\n",
    );
    for r in results {
        let (nd, na, nr) = r.step_errors.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let _ = writeln!(
            text,
            "{path},\"{}\",{},{},{},{},{},{nd},{na},{nr},\"{}\"",
            r.value.replace('"', "\"\""),
            r.seconds,
            r.particle_steps,
            r.density_error,
            r.axial_error,
            r.radial_error,
            r.failure.as_deref().unwrap_or("").replace('"', "\"\"")
        );
    }
    let csv = dir.join(format!("{name}_bench.csv"));
    std::fs::write(&csv, text)?;
    #[allow(unused_mut)]
    let mut files = vec![csv];
    #[cfg(not(feature = "plots"))]
    let _ = default;
    #[cfg(feature = "plots")]
    {
        use crate::plots::{Chart, Mark, Series, write_figure};
        // in the order of cost (particle-steps, which do not scatter with the host's load as
        // the wall times do); the reference (error 0) has no point on a log scale
        let mut ok: Vec<&VariantResult> = results.iter().filter(|r| r.failure.is_none()).collect();
        ok.sort_by(|a, b| a.particle_steps.total_cmp(&b.particle_steps));
        let pts = |f: &dyn Fn(&VariantResult) -> f64| -> Vec<(f64, f64)> {
            ok.iter()
                .filter(|r| f(r) > 0.0 && f(r).is_finite())
                .map(|r| (r.seconds.log10(), f(r).log10()))
                .collect()
        };
        let most = ok.last().map(|r| r.particle_steps);
        let marks = ok
            .iter()
            .map(|r| {
                let strong = is_default(&r.value, default);
                let label = short_label(&r.value);
                let label = match (strong, Some(r.particle_steps) == most) {
                    (true, _) => format!("{label} (default)"),
                    (false, true) => format!("{label} (reference)"),
                    _ => label,
                };
                Mark {
                    label,
                    x: r.seconds.log10(),
                    strong,
                }
            })
            .collect();
        let chart = Chart {
            title: format!("Error against run time, varying {path}"),
            x_label: "log10 wall time [s]".into(),
            y_label: "log10 error".into(),
            series: vec![
                Series {
                    label: "density (max abs)".into(),
                    points: pts(&|r| r.density_error),
                    colour: plotters::style::RGBColor(44, 160, 44),
                },
                Series {
                    label: "axial stress (rms / p)".into(),
                    points: pts(&|r| r.axial_error),
                    colour: plotters::style::RGBColor(214, 39, 40),
                },
                Series {
                    label: "radial stress (rms / p)".into(),
                    points: pts(&|r| r.radial_error),
                    colour: plotters::style::RGBColor(31, 119, 180),
                },
            ],
            marks,
            dots: true,
            ..Default::default()
        };
        match write_figure(
            &dir.join(format!("{name}_bench")),
            &[chart],
            (1, 1),
            (1000, 600),
        ) {
            Ok(f) => files.extend(f),
            Err(e) => eprintln!("warning: the bench plot was not written: {e}"),
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time: f64, density: f64, axial: f64, pressure: f64) -> Sample {
        let mut s = Sample {
            time,
            phase: crate::phases::ProcessPhase::Compaction,
            relative_density: density,
            pressure,
            ..Default::default()
        };
        s.stress[(2, 2)] = axial;
        s
    }

    #[test]
    fn a_round_trip_between_two_cores_is_timed_only_when_there_are_two() {
        // on a machine busy with other tests the round trips may take longer than the timing's
        // second, and then nothing is timed; what is timed is a time per round trip
        if let Some(ns) = core_round_trip() {
            assert!(
                cores() >= 2,
                "{} core(s), yet a round trip of {ns} ns",
                cores()
            );
            // a cache line between two idle cores takes tens to hundreds of nanoseconds; on a
            // loaded machine a round trip waits for the other thread's turn, and 20 000 of
            // them within a second take at most 50 µs on average, the median batch at most
            // twice that
            assert!(ns > 1.0 && ns <= 2e9 / ROUND_TRIPS as f64, "{ns} ns");
        }
    }

    #[test]
    fn quartiles_are_the_entries_at_a_quarter_a_half_and_three_quarters_of_the_sorted_list() {
        let v: Vec<f64> = (1..=8).map(f64::from).collect();
        assert_eq!(quartiles(&v), (3.0, 5.0, 7.0));
        assert_eq!(quartiles(&[2.0]), (2.0, 2.0, 2.0));
        assert_eq!(quartiles(&[1.0, 2.0, 3.0]), (1.0, 2.0, 3.0));
    }

    #[test]
    fn the_pipelines_own_value_is_found_whatever_its_spacing_and_labelled_by_its_number() {
        let own = Some("Auto(period_fraction: 0.0126)");
        assert!(is_default("Auto(period_fraction:0.0126)", own));
        assert!(!is_default("Auto(period_fraction: 0.004)", own));
        assert!(!is_default("1e13", None));
        assert_eq!(short_label("Auto(period_fraction: 0.0126)"), "0.0126");
        assert_eq!(short_label(" 1e13 "), "1e13");
        assert_eq!(
            short_label("Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e12)"),
            "Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1e12)"
        );
    }

    #[test]
    fn errors_compare_the_samples_both_runs_record() {
        let reference: Vec<Sample> = (0..5).map(|k| sample(k as f64, 0.6, -1e6, 1e6)).collect();
        assert_eq!(errors(&reference, &reference), (0.0, 0.0, 0.0));
        // every other sample of a run whose density is 0.01 higher and axial stress 2 % off
        let other: Vec<Sample> = (0..5)
            .step_by(2)
            .map(|k| sample(k as f64, 0.61, -1.02e6, 1e6))
            .collect();
        let (d, a, r) = errors(&other, &reference);
        assert!(
            (d - 0.01).abs() < 1e-12 && (a - 0.02).abs() < 1e-12 && r == 0.0,
            "{d} {a} {r}"
        );
    }
}
