//! `sinterdem ensemble`: one pipeline over several seeds, run side by side on local threads,
//! and the mean and spread of its curves.
//!
//! A granular packing is chaotic: two seeds give two packings whose stresses differ by a few
//! per cent (`docs/performance.md`). The ensemble measures that floor. Every seed is a whole
//! run (`seed=K` set on the pipeline) on one thread, `jobs` of them at a time, each writing its
//! recordings into `OUT/NAME_ensemble/seed_K/`; a seed's run is the same bits as `sinterdem run
//! --set seed=K`. The samples of the timed phases line up across seeds (every seed records the
//! same samples, at times that differ only by the seeds' time steps); the filling, whose length
//! depends on the packing and whose samples all sit at process time 0, is left out of the
//! statistics.

use crate::config::{LoadedPipeline, parse_pipeline};
use crate::error::{Error, InputError};
use crate::measure::Sample;
use crate::phases::ProcessPhase;
use crate::run::RunOptions;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// How a sample gives a quantity.
pub type Quantity = fn(&Sample) -> f64;

/// A seed's samples, or why its run failed; `None` before it ran.
type SeedResult = Option<Result<Vec<Sample>, Error>>;

/// The quantities an ensemble summarises: CSV column name and how a sample gives it.
pub const QUANTITIES: [(&str, Quantity); 5] = [
    ("relative_density", |s| s.relative_density),
    ("punch_stress", |s| s.punch_stress),
    ("stress_axial", Sample::axial),
    ("stress_radial", Sample::radial),
    ("coordination", |s| s.coordination),
];

/// Mean, smallest, largest and standard deviation of one quantity at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Mean over the seeds.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Sample standard deviation (0 for one seed).
    pub std_dev: f64,
}

impl Spread {
    /// The spread of `values` (at least one).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = if values.len() > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        Spread {
            mean,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            std_dev: var.sqrt(),
        }
    }
}

/// One aligned sample of the ensemble.
#[derive(Debug, Clone)]
pub struct EnsembleSample {
    /// Mean process time over the seeds, s.
    pub time: f64,
    /// The phase.
    pub phase: ProcessPhase,
    /// Each of [`QUANTITIES`].
    pub spread: [Spread; QUANTITIES.len()],
}

/// What an ensemble gives.
#[derive(Debug, Clone)]
pub struct Ensemble {
    /// The seeds, in order.
    pub seeds: Vec<u64>,
    /// Every seed's samples.
    pub runs: Vec<Vec<Sample>>,
    /// The aligned statistics.
    pub samples: Vec<EnsembleSample>,
}

/// Parse `--seeds`: `A..B` (inclusive) or `A,B,C`.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("--seeds takes A..B or A,B,C (whole numbers), got {text:?}");
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if b < a {
            return Err(bad());
        }
        (a..=b).collect()
    } else {
        text.split(',')
            .map(|s| s.trim().parse().map_err(|_| bad()))
            .collect::<Result<_, _>>()?
    };
    if seeds.is_empty() || seeds.len() > 10_000 {
        return Err(bad());
    }
    Ok(seeds)
}

/// The statistics of `runs` (one sample list a seed): sample k of every seed together, the
/// filling left out, as many samples as the shortest run has.
pub fn align(runs: &[Vec<Sample>]) -> Vec<EnsembleSample> {
    let timed: Vec<Vec<&Sample>> = runs
        .iter()
        .map(|r| {
            r.iter()
                .filter(|s| s.phase != ProcessPhase::Filling)
                .collect()
        })
        .collect();
    let n = timed.iter().map(Vec::len).min().unwrap_or(0);
    (0..n)
        .map(|k| {
            let at: Vec<&Sample> = timed.iter().map(|r| r[k]).collect();
            let spread = QUANTITIES.map(|(_, f)| {
                let v: Vec<f64> = at.iter().map(|s| f(s)).collect();
                Spread::of(&v)
            });
            EnsembleSample {
                time: at.iter().map(|s| s.time).sum::<f64>() / at.len() as f64,
                phase: at[0].phase,
                spread,
            }
        })
        .collect()
}

/// Run `loaded` (as loaded, with its overrides) for every seed, `jobs` at a time, each on one thread, recordings under
/// `out/NAME_ensemble/seed_K/`; `done(seed, error)` is told as each one ends. The first error
/// stops the ensemble once the running seeds end.
pub fn run(
    loaded: &LoadedPipeline,
    seeds: &[u64],
    jobs: usize,
    out: &Path,
    done: &(dyn Fn(u64, Option<&Error>) + Sync),
) -> Result<Ensemble, Error> {
    let name = loaded.pipeline.name.clone();
    let base = out.join(format!("{name}_ensemble"));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<SeedResult>> = Mutex::new((0..seeds.len()).map(|_| None).collect());
    let worker = || {
        loop {
            let k = next.fetch_add(1, Ordering::SeqCst);
            if k >= seeds.len() {
                break;
            }
            let failed = results
                .lock()
                .map(|r| r.iter().flatten().any(|x| x.is_err()))
                .unwrap_or(true);
            if failed {
                break;
            }
            let seed = seeds[k];
            // the pipeline as loaded (its overrides applied), with the seed
            let set = [format!("seed={seed}"), "record.plots=false".to_string()];
            let result = parse_pipeline(&loaded.source, &loaded.path, &set)
                .map_err(Error::from)
                .and_then(|l| {
                    let opts = RunOptions {
                        out_dir: base.join(format!("seed_{seed}")),
                        quiet: true,
                        resume: None,
                        execution: crate::params::Execution {
                            threads: Some(1),
                            ..Default::default()
                        },
                    };
                    crate::run::run_pipeline(&l, &opts, &mut ()).map(|s| s.samples)
                });
            done(seed, result.as_ref().err());
            if let Ok(mut r) = results.lock() {
                r[k] = Some(result);
            }
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, seeds.len()) {
            scope.spawn(worker);
        }
    });
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut runs = Vec::with_capacity(seeds.len());
    for r in results {
        match r {
            Some(Ok(samples)) => runs.push(samples),
            Some(Err(e)) => return Err(e),
            None => {
                return Err(InputError::new(
                    &loaded.path,
                    0,
                    0,
                    "--seeds",
                    "a seed did not run (an earlier one failed)".into(),
                )
                .into());
            }
        }
    }
    let samples = align(&runs);
    Ok(Ensemble {
        seeds: seeds.to_vec(),
        runs,
        samples,
    })
}

/// `NAME_ensemble.csv`: `time, phase` and, for each quantity, its mean, min, max and standard
/// deviation over the seeds.
pub fn csv(e: &Ensemble) -> String {
    let mut s = String::from("time,phase");
    for (q, _) in QUANTITIES {
        let _ = write!(s, ",{q}_mean,{q}_min,{q}_max,{q}_std");
    }
    s.push('\n');
    for row in &e.samples {
        let _ = write!(s, "{},{}", row.time, row.phase.name());
        for sp in &row.spread {
            let _ = write!(s, ",{},{},{},{}", sp.mean, sp.min, sp.max, sp.std_dev);
        }
        s.push('\n');
    }
    s
}

/// The last sample of each timed phase (a phase may come twice), for the printed table.
pub fn phase_ends(e: &Ensemble) -> Vec<&EnsembleSample> {
    let mut out: Vec<&EnsembleSample> = Vec::new();
    for (k, s) in e.samples.iter().enumerate() {
        let last = e.samples.get(k + 1).is_none_or(|n| n.phase != s.phase);
        if last {
            out.push(s);
        }
    }
    out
}

/// The table printed at the end: per phase end, the density and the stresses as mean ± the
/// half-width of the min–max band.
pub fn table(e: &Ensemble) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} seeds; at the end of each phase, mean ± half the min–max spread:",
        e.seeds.len()
    );
    let _ = writeln!(
        s,
        "{:<11} {:>20} {:>22} {:>22}",
        "phase", "relative density", "axial stress [MPa]", "radial stress [MPa]"
    );
    for row in phase_ends(e) {
        let cell = |k: usize, scale: f64, digits: usize| {
            let sp = row.spread[k];
            format!(
                "{:.d$} ± {:.d$}",
                sp.mean * scale,
                0.5 * (sp.max - sp.min) * scale,
                d = digits
            )
        };
        let _ = writeln!(
            s,
            "{:<11} {:>20} {:>22} {:>22}",
            row.phase.name(),
            cell(0, 1.0, 4),
            cell(2, 1e-6, 3),
            cell(3, 1e-6, 3)
        );
    }
    s
}

/// Write the CSV and (with the `plots` feature) the band plots into `out`; the files written.
pub fn write(e: &Ensemble, name: &str, out: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out)?;
    let path = out.join(format!("{name}_ensemble.csv"));
    std::fs::write(&path, csv(e))?;
    #[allow(unused_mut)]
    let mut files = vec![path];
    #[cfg(feature = "plots")]
    {
        use crate::plots::{Chart, Series, write_figure};
        use plotters::style::RGBColor;
        let chart = |k: usize, label: &str, scale: f64| {
            let line = |label: &str, f: fn(&Spread) -> f64, colour| Series {
                label: label.into(),
                points: e
                    .samples
                    .iter()
                    .map(|s| (s.time / 60.0, f(&s.spread[k]) * scale))
                    .collect(),
                colour,
            };
            Chart {
                title: format!("{name}: {label}, {} seeds", e.seeds.len()),
                x_label: "process time [min]".into(),
                y_label: label.into(),
                series: vec![
                    line("mean", |s| s.mean, RGBColor(31, 119, 180)),
                    line("min", |s| s.min, RGBColor(150, 180, 210)),
                    line("max", |s| s.max, RGBColor(150, 180, 210)),
                ],
                ..Default::default()
            }
        };
        let charts = [
            chart(0, "relative density", 1.0),
            chart(2, "axial stress [MPa]", 1e-6),
            chart(3, "radial stress [MPa]", 1e-6),
        ];
        match write_figure(
            &out.join(format!("{name}_ensemble")),
            &charts,
            (3, 1),
            (900, 1200),
        ) {
            Ok(mut f) => files.append(&mut f),
            Err(m) => return Err(std::io::Error::other(m)),
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_a_range_or_a_list_and_nonsense_is_refused() {
        assert_eq!(parse_seeds("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("7, 3").unwrap(), vec![7, 3]);
        assert!(parse_seeds("4..1").is_err());
        assert!(parse_seeds("a..b").is_err());
        assert!(parse_seeds("").is_err());
    }

    #[test]
    fn a_spread_has_the_mean_the_extremes_and_the_sample_deviation() {
        let s = Spread::of(&[1.0, 2.0, 3.0]);
        assert_eq!((s.mean, s.min, s.max), (2.0, 1.0, 3.0));
        assert!((s.std_dev - 1.0).abs() < 1e-15);
        assert_eq!(Spread::of(&[5.0]).std_dev, 0.0);
    }
}
