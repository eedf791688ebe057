//! The `sinterdem` command line (`docs/model.md`, Command line).

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sinterdem::config::{LoadedPipeline, default_pipeline, load_pipeline};
use sinterdem::error::Error;
use sinterdem::forces::PairKernel;
use sinterdem::phases::ProcessPhase;
use sinterdem::run::{RunOptions, check_report, run_pipeline_partial, summary_table};
use sinterdem::sim::{PhaseSummary, Progress};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "sinterdem",
    version,
    about = "DEM simulation of powder compaction and sintering"
)]
struct Cli {
    /// Threads of the force loop (default 1). Results are bitwise the same for any count.
    #[arg(long, global = true, value_parser = at_least_one::<usize>)]
    threads: Option<usize>,
    /// Pair kernel of the force loop: scalar, avx2, avx512 (default: the fastest this machine
    /// runs, measured at start; AVX2 unless another is 10 % faster). Results are bitwise the
    /// same for any kernel.
    #[arg(long, global = true, value_parser = parse_kernel)]
    kernel: Option<PairKernel>,
    #[command(subcommand)]
    command: Option<Command>,
}

/// A count that must be at least 1 (`--threads`, `--steps`): 0 is refused rather than taken
/// for 1 or for nothing.
fn at_least_one<T>(s: &str) -> Result<T, String>
where
    T: std::str::FromStr + Default + PartialEq,
    T::Err: std::fmt::Display,
{
    match s.parse::<T>() {
        Ok(n) if n == T::default() => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// `--kernel`'s value: a pair kernel by its name.
fn parse_kernel(name: &str) -> Result<PairKernel, String> {
    PairKernel::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = PairKernel::ALL.iter().map(|k| k.name()).collect();
        format!(
            "no pair kernel is named {name:?}; the kernels are {}",
            names.join(", ")
        )
    })
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a pipeline (no FILE: the embedded NiAl hot-pressing pipeline).
    Run {
        /// Pipeline file (RON).
        file: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "recordings")]
        out: PathBuf,
        /// Override a field: PATH=VALUE (e.g. integrator.mass_scaling=1e11).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// No progress bar and no summary table.
        #[arg(long, short)]
        quiet: bool,
        /// Continue a run from a checkpoint (OUT/NAME.checkpoint, written every
        /// record.checkpoint_every and on SIGINT/SIGTERM) of the same pipeline.
        #[arg(long, value_name = "CHECKPOINT")]
        resume: Option<PathBuf>,
    },
    /// Summarise a recording: phases, samples, final density, stresses.
    #[cfg(feature = "mcap")]
    Inspect {
        /// The `.mcap` recording.
        recording: PathBuf,
    },
    /// Time the kernel (ns per particle-step), or run variants and compare run time with error.
    Bench {
        /// Pipeline file (RON; no FILE: the embedded NiAl pipeline).
        file: Option<PathBuf>,
        /// PATH=V1,V2,… (or V1;V2;… when values hold commas): one variant per value, each
        /// compared with the most accurate.
        #[arg(long)]
        vary: Option<String>,
        /// Time the kernel with each of these thread counts in turn, in interleaved bursts of 50
        /// steps (fair on a machine whose speed drifts), and print each one's speed-up over the
        /// first.
        #[arg(
            long,
            value_delimiter = ',',
            value_name = "T1,T2,…",
            conflicts_with = "vary"
        )]
        compare_threads: Vec<usize>,
        /// Timed steps of the kernel benchmark (default: the first phase's steps).
        #[arg(long, value_parser = at_least_one::<u64>)]
        steps: Option<u64>,
        /// Override a field: PATH=VALUE.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Output directory for the CSV and the plot of a `--vary` run.
        #[arg(long, default_value = "recordings")]
        out: PathBuf,
        /// With `--vary`: also run the pipeline's own value (else the costliest) with each of
        /// these seeds (A..B or A,B,C; at least two) and report the seed-to-seed spread beside
        /// the variants' errors.
        #[arg(long, value_parser = sinterdem::ensemble::parse_seeds, requires = "vary")]
        seeds: Option<std::vec::Vec<u64>>,
    },
    /// Fit one or two parameters to a measured density curve (columns time, relative_density):
    /// writes OUT/NAME_fitted.ron and a plot of the measured against the simulated curve.
    Fit {
        /// Pipeline file (RON).
        file: PathBuf,
        /// The measured curve (CSV with the columns time, s, and relative_density).
        #[arg(long, value_name = "CSV")]
        data: PathBuf,
        /// A parameter and its range: PATH=LOW..HIGH (e.g.
        /// material.boundary_diffusion.activation_energy=2.0e5..4.0e5); once or twice.
        #[arg(long = "param", value_name = "PATH=LOW..HIGH", required = true)]
        param: Vec<String>,
        /// Override a field: PATH=VALUE.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Iterations of the simplex search at most.
        #[arg(long, default_value_t = 40)]
        max_iterations: u64,
        /// Output directory.
        #[arg(long, default_value = "recordings")]
        out: PathBuf,
    },
    /// Run a pipeline for several seeds side by side and summarise the seed-to-seed spread:
    /// OUT/NAME_ensemble.csv (mean, min, max, standard deviation of density and stresses) and
    /// the band plots OUT/NAME_ensemble.{png,svg}; each seed's recordings in
    /// OUT/NAME_ensemble/seed_K/.
    Ensemble {
        /// Pipeline file (RON; no FILE: the embedded NiAl pipeline).
        file: Option<PathBuf>,
        /// The seeds: A..B (inclusive) or A,B,C.
        #[arg(long, value_parser = sinterdem::ensemble::parse_seeds)]
        seeds: std::vec::Vec<u64>,
        /// Seeds run at a time, one thread each (default: the machine's cores).
        #[arg(long, value_parser = at_least_one::<usize>)]
        jobs: Option<usize>,
        /// Override a field: PATH=VALUE.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "recordings")]
        out: PathBuf,
    },
    /// Validate a pipeline and print the resolved run.
    Check {
        /// Pipeline file (RON).
        file: Option<PathBuf>,
        /// Override a field: PATH=VALUE.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
    },
}

fn load(file: &Option<PathBuf>, set: &[String]) -> Result<LoadedPipeline, Error> {
    Ok(match file {
        Some(f) => load_pipeline(f, set)?,
        None => default_pipeline(set)?,
    })
}

struct Bar {
    bar: Option<ProgressBar>,
    start: std::time::Instant,
}

impl Progress for Bar {
    fn update(&mut self, phase: ProcessPhase, time: f64, done: u64, total: u64) {
        if let Some(b) = &self.bar {
            if !phase.is_timed() {
                b.set_message(format!("filling (settling), step {done}"));
            } else {
                b.set_length(total);
                b.set_position(done);
                let rate = done as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
                b.set_message(format!("{phase}, t = {time:.1} s, {rate:.0} steps/s"));
            }
        }
    }
    fn phase_done(&mut self, s: &PhaseSummary) {
        if let Some(b) = &self.bar {
            b.println(format!(
                "{:<11} done: relative density {:.4}, punch stress {:.2} MPa",
                s.name,
                s.last.relative_density,
                s.last.punch_stress * 1e-6
            ));
        }
    }
}

/// Fix glibc's mmap threshold at its default 128 KiB. glibc raises the threshold each time a
/// mapped block is freed (up to 32 MiB): after the packing's text is freed, the next buffers of
/// up to 32 MiB (positions, velocities, forces of 10⁶ particles) would come from the heap, and
/// heap memory freed between live blocks is not given back — the peak resident memory then
/// depended on the order of allocations (978 or 1025 bytes per particle at 9·10⁵ particles for
/// the same buffers; 961 with the threshold fixed).
fn fix_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; it is called before any thread starts
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}

/// A command whose output goes to a pipe that closed (`sinterdem bench … | head -1`) ends
/// quietly, as Unix tools do, instead of panicking at its next `println!` (Rust ignores SIGPIPE
/// and reports the broken pipe as an error).
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: restores a signal's default disposition before any thread starts
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    default_sigpipe();
    fix_mmap_threshold();
    let cli = Cli::parse();
    if let Some(Err(e)) = cli.kernel.map(PairKernel::runnable) {
        eprintln!("error: --kernel: {e}");
        return ExitCode::from(2);
    }
    // the whole command runs on a worker of the pool, so that the step's serial parts and its
    // parallel force loop share the same threads instead of competing for the cores
    // one thread by default (on 2 cores two threads pay from about 10^3 particles on: see
    // docs/performance.md); results are bitwise the same for any count
    // (a thread comparison needs a pool as large as its largest count)
    let compared = match &cli.command {
        Some(Command::Bench {
            compare_threads, ..
        }) => compare_threads.iter().copied().max(),
        _ => None,
    };
    let threads = cli.threads.or(compared).unwrap_or(1).max(1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads);
    match pool.build() {
        Ok(pool) => pool.install(|| command(cli)),
        Err(e) => {
            eprintln!("error: cannot start the thread pool: {e}");
            ExitCode::from(2)
        }
    }
}

/// A core-to-core round trip as printed: `bench::core_round_trip`'s ns, or "not timed".
fn round_trip(t: Option<f64>) -> String {
    t.map_or("not timed".to_string(), |t| format!("{t:.0} ns"))
}

/// The line that says how far apart the host placed the two cores (`timed`: one or more
/// [`round_trip`]s).
fn round_trip_line(timed: &str) -> String {
    format!(
        "  core-to-core round trip: {timed} (this project's hosts: about 100 ns with the cores near, 400–500 ns far apart, where two threads gain about 1.72× at 10⁴ particles instead of 1.9×)"
    )
}

/// The kernel benchmark's timed steps: `steps` if given, else the first phase's steps after the
/// 100 untimed ones.
fn kernel_steps(loaded: &LoadedPipeline, steps: Option<u64>) -> Result<u64, Error> {
    match steps {
        Some(m) => Ok(m),
        None => {
            let sim = sinterdem::Simulation::new(loaded)?;
            Ok(sim.plans[0].steps.saturating_sub(100).max(1))
        }
    }
}

fn command(cli: Cli) -> ExitCode {
    // the pool is as large as the thread count asked for: the steps use all of it
    let execution = sinterdem::params::Execution {
        kernel: cli.kernel,
        threads: None,
    };
    let command = cli.command.unwrap_or(Command::Run {
        file: None,
        out: PathBuf::from("recordings"),
        set: vec![],
        quiet: false,
        resume: None,
    });
    let result: Result<(), Error> = match command {
        Command::Run {
            file,
            out,
            set,
            quiet,
            resume,
        } => (|| {
            let loaded = load(&file, &set)?;
            let show = !quiet && std::io::stderr().is_terminal();
            let bar = show.then(|| {
                let b = ProgressBar::new(1);
                b.set_style(
                    ProgressStyle::with_template("{bar:30} {percent:>3}% {msg} ETA {eta}")
                        .expect("valid template"),
                );
                b
            });
            let mut progress = Bar {
                bar,
                start: std::time::Instant::now(),
            };
            let interrupt = sinterdem::interrupt::install().ok();
            let (summary, error) = run_pipeline_partial(
                &loaded,
                &RunOptions {
                    out_dir: out.clone(),
                    quiet,
                    resume,
                    execution,
                },
                interrupt,
                &mut progress,
            );
            if let Some(b) = &progress.bar {
                b.finish_and_clear();
            }
            if !quiet && !summary.phases.is_empty() {
                print!("{}", summary_table(&summary.phases));
            }
            if let Some(e) = error {
                return Err(e);
            }
            if !quiet {
                println!("recordings in {}", out.display());
            }
            Ok(())
        })(),
        #[cfg(feature = "mcap")]
        Command::Inspect { recording } => (|| {
            print!("{}", sinterdem::inspect::inspect(&recording)?);
            Ok(())
        })(),
        Command::Fit {
            file,
            data,
            param,
            set,
            max_iterations,
            out,
        } => (|| {
            let loaded = load_pipeline(&file, &set)?;
            let params = param
                .iter()
                .map(|p| sinterdem::fit::FitParam::parse(p))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|m| sinterdem::error::InputError::new(&file, 0, 0, "--param", m))?;
            let measured = sinterdem::fit::Curve::read(&data)?;
            let names: Vec<&str> = params.iter().map(|p| p.path.as_str()).collect();
            println!(
                "fitting {} to {} ({} points)",
                names.join(", "),
                data.display(),
                measured.time.len()
            );
            let result = sinterdem::fit::fit(
                &loaded,
                &params,
                &measured,
                max_iterations,
                |k: usize, values: &[f64], rms: f64| {
                    let shown: Vec<String> = values.iter().map(|v| format!("{v:.6e}")).collect();
                    println!(
                        "run {k:>3}: {} → rms density difference {rms:.3e}",
                        shown.join(", ")
                    );
                },
            )?;
            std::fs::create_dir_all(&out).map_err(|e| {
                sinterdem::error::InputError::new(
                    &out,
                    0,
                    0,
                    "--out",
                    format!("cannot create: {e}"),
                )
            })?;
            let name = &loaded.pipeline.name;
            let fitted = out.join(format!("{name}_fitted.ron"));
            std::fs::write(&fitted, &result.pipeline.source).map_err(|e| {
                sinterdem::error::InputError::new(
                    &fitted,
                    0,
                    0,
                    "--out",
                    format!("cannot write: {e}"),
                )
            })?;
            for (p, v) in params.iter().zip(&result.values) {
                println!(
                    "fitted {} = {v:.6e} (range {:e}..{:e})",
                    p.path, p.low, p.high
                );
            }
            println!(
                "rms density difference {:.3e} after {} runs; pipeline {}",
                result.rms,
                result.evaluations,
                fitted.display()
            );
            #[cfg(feature = "plots")]
            {
                use sinterdem::plots::{Chart, Series, write_figure};
                let minutes = |c: &sinterdem::fit::Curve| -> Vec<(f64, f64)> {
                    c.time
                        .iter()
                        .zip(&c.density)
                        .map(|(t, d)| (t / 60.0, *d))
                        .collect()
                };
                let chart = Chart {
                    title: format!("{name}: measured and fitted density"),
                    x_label: "process time [min]".into(),
                    y_label: "relative density".into(),
                    series: vec![
                        Series {
                            label: "measured".into(),
                            points: minutes(&measured),
                            colour: plotters::style::RGBColor(0, 0, 0),
                        },
                        Series {
                            label: "simulated, fitted".into(),
                            points: minutes(&result.simulated),
                            colour: plotters::style::RGBColor(213, 94, 0),
                        },
                    ],
                    ..Default::default()
                };
                match write_figure(
                    &out.join(format!("{name}_fit")),
                    &[chart],
                    (1, 1),
                    (900, 600),
                ) {
                    Ok(files) => println!("plot {}", files[0].display()),
                    Err(e) => eprintln!("warning: the fit's plot was not written: {e}"),
                }
            }
            Ok(())
        })(),
        Command::Bench {
            file,
            vary,
            compare_threads,
            steps,
            set,
            out,
            seeds,
        } => (|| {
            let loaded = load(&file, &set)?;
            match vary {
                None if !compare_threads.is_empty() => {
                    let steps = kernel_steps(&loaded, steps)?;
                    let trip_before = sinterdem::bench::core_round_trip();
                    let timings = sinterdem::bench::kernel_interleaved(
                        &loaded,
                        steps,
                        100,
                        &compare_threads,
                        50,
                        cli.kernel,
                    )?;
                    let trip_after = sinterdem::bench::core_round_trip();
                    let first = timings[0].ns_per_particle_step;
                    for t in &timings {
                        println!(
                            "{}: {} thread{}: {:.1} ns per particle-step over {steps} steps (fastest burst of 50: {:.1}), speed-up {:.2} (median of the rounds' bursts: {:.2}, middle half {:.2}–{:.2})",
                            loaded.pipeline.name,
                            t.threads,
                            if t.threads == 1 { "" } else { "s" },
                            t.ns_per_particle_step,
                            t.fastest_burst_ns,
                            first / t.ns_per_particle_step,
                            t.median_burst_speedup,
                            t.burst_speedup_quartiles.0,
                            t.burst_speedup_quartiles.1
                        );
                    }
                    // the stages that cost at least 1 % with one of the counts
                    let big = |k: usize| {
                        timings
                            .iter()
                            .any(|t| t.stages[k] >= 0.01 * t.ns_per_particle_step)
                    };
                    for (k, set) in sinterdem::step::StepSet::ALL
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| big(*k))
                    {
                        let ns: Vec<String> = timings
                            .iter()
                            .map(|t| format!("{:.1}", t.stages[k]))
                            .collect();
                        println!(
                            "  {:<15} {} ns (speed-up of the last count {:.2})",
                            set.name(),
                            ns.join(" / "),
                            timings[0].stages[k]
                                / timings.last().map_or(1.0, |t| t.stages[k]).max(1e-30)
                        );
                    }
                    println!("  processor: {}", sinterdem::bench::processor());
                    if sinterdem::bench::cores() > 1 {
                        let timed = format!(
                            "{} before, {} after",
                            round_trip(trip_before),
                            round_trip(trip_after)
                        );
                        println!("{}", round_trip_line(&timed));
                    }
                }
                None => {
                    let steps = kernel_steps(&loaded, steps)?;
                    let t = sinterdem::bench::kernel(&loaded, steps, 100, execution)?;
                    println!(
                        "{}: {} particles, {} steps in {:.3} s: {:.1} ns per particle-step ({} thread{}), {} contacts ({} candidate pairs), {} Verlet rebuilds, peak memory {} bytes per particle, pair kernel {}",
                        loaded.pipeline.name,
                        t.particles,
                        t.steps,
                        t.seconds,
                        t.ns_per_particle_step,
                        rayon::current_num_threads(),
                        if rayon::current_num_threads() == 1 {
                            ""
                        } else {
                            "s"
                        },
                        t.contacts,
                        t.candidates,
                        t.rebuilds,
                        t.bytes_per_particle
                            .map_or("?".to_string(), |b| format!("{b:.0}")),
                        execution.kernel().name()
                    );
                    println!("  time by stage: {}", t.stage_shares());
                    println!("  processor: {}", sinterdem::bench::processor());
                    if rayon::current_num_threads() > 1 && sinterdem::bench::cores() > 1 {
                        let timed = round_trip(sinterdem::bench::core_round_trip());
                        println!("{}", round_trip_line(&timed));
                    }
                    // a machine with one kernel has nothing to choose and times nothing
                    if cli.kernel.is_none() && PairKernel::timed().len() > 1 {
                        let timed: Vec<String> = PairKernel::timed()
                            .iter()
                            .map(|(k, s)| format!("{} {:.0} µs", k.name(), s * 1e6))
                            .collect();
                        println!(
                            "  pair kernels timed at start (a pass over 4096 spheres): {}",
                            timed.join(", ")
                        );
                    }
                }
                Some(v) => {
                    let (path, values) = v.split_once('=').ok_or_else(|| {
                        sinterdem::InputError::new(
                            &loaded.path,
                            0,
                            0,
                            "--vary",
                            "expected PATH=V1,V2,…".into(),
                        )
                    })?;
                    // values are split at `;` when there is one (so a value may hold commas, as an
                    // `Integrator(…)` does), else at `,`
                    let sep = if values.contains(';') { ';' } else { ',' };
                    let values: Vec<String> = values
                        .split(sep)
                        .map(|s| s.trim().to_string())
                        .filter(|s| !s.is_empty())
                        .collect();
                    let results =
                        sinterdem::bench::vary(&loaded, path, &values, execution, &mut |m| {
                            eprintln!("{m}")
                        })?;
                    let default = sinterdem::ron_edit::value_at(&loaded.source, path);
                    print!("{}", sinterdem::bench::table(path, &results, default));
                    if let Some(seeds) = seeds.filter(|s| s.len() >= 2) {
                        // the pipeline's own value when it is a variant, else the costliest
                        let own = results
                            .iter()
                            .find(|r| sinterdem::bench::is_default(&r.value, default));
                        let costliest = results
                            .iter()
                            .filter(|r| r.failure.is_none())
                            .max_by(|a, b| a.particle_steps.total_cmp(&b.particle_steps));
                        if let Some(at) = own.or(costliest) {
                            let spread = sinterdem::bench::seed_spread(
                                &loaded,
                                path,
                                &at.value,
                                &seeds,
                                execution,
                                &mut |m| eprintln!("{m}"),
                            )?;
                            print!("{}", spread.report(path, &results));
                        }
                    }
                    let files = sinterdem::bench::write(
                        &out,
                        &loaded.pipeline.name,
                        path,
                        &results,
                        default,
                    )
                    .map_err(|e| sinterdem::RunError {
                        message: format!("cannot write the bench results: {e}"),
                    })?;
                    for f in files {
                        println!("wrote {}", f.display());
                    }
                }
            }
            Ok(())
        })(),
        Command::Check { file, set } => (|| {
            let loaded = load(&file, &set)?;
            print!("{}", check_report(&loaded, execution)?);
            Ok(())
        })(),
        Command::Ensemble {
            file,
            seeds,
            jobs,
            set,
            out,
        } => (|| {
            let loaded = load(&file, &set)?;
            let jobs = jobs.unwrap_or_else(|| {
                std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
            });
            println!(
                "{}: {} seeds, {jobs} at a time",
                loaded.pipeline.name,
                seeds.len()
            );
            let e =
                sinterdem::ensemble::run(&loaded, &seeds, jobs, &out, &|seed, err| match err {
                    None => println!("seed {seed}: done"),
                    Some(e) => println!("seed {seed}: failed: {e}"),
                })?;
            print!("{}", sinterdem::ensemble::table(&e));
            let files =
                sinterdem::ensemble::write(&e, &loaded.pipeline.name, &out).map_err(|e| {
                    sinterdem::error::InputError::new(
                        &out,
                        0,
                        0,
                        "--out",
                        format!("cannot write: {e}"),
                    )
                })?;
            for f in files {
                println!("wrote {}", f.display());
            }
            Ok(())
        })(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
