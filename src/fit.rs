//! Calibration to a measured curve: `sinterdem fit PIPELINE --data measured.csv --param
//! PATH=LOW..HIGH [--param …]` finds the values of one or two uncertain parameters (an
//! activation energy, a diffusion value, a contact stiffness) at which the run's relative
//! density curve comes closest to a measured one.
//!
//! The cost is the mean squared difference between the measured densities and the run's,
//! linearly interpolated at the measured times. The search is Nelder & Mead's simplex (1965;
//! `argmin`'s `NelderMead`), derivative-free as a noisy simulation needs, on the parameters
//! scaled to `[0, 1]` over their ranges; a point outside its range is evaluated at the range's
//! edge and charged a penalty that grows with the distance, so the simplex comes back inside.
//! It starts at the pipeline's own values (their range's middle if the pipeline's value lies
//! outside it or is not a number).

use crate::config::{LoadedPipeline, parse_pipeline};
use crate::error::{Error, InputError, RunError};
use crate::measure::Sample;
use crate::record::{Recorder, RecorderPlugin};
use crate::sim::Simulation;
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// One parameter to fit: a pipeline path and its range.
#[derive(Debug, Clone, PartialEq)]
pub struct FitParam {
    /// The field, as `--set` names it (e.g. `material.boundary_diffusion.activation_energy`).
    pub path: String,
    /// Lower end of the range.
    pub low: f64,
    /// Upper end of the range.
    pub high: f64,
}

impl FitParam {
    /// `PATH=LOW..HIGH`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (path, range) = text
            .split_once('=')
            .ok_or_else(|| format!("--param {text}: expected PATH=LOW..HIGH"))?;
        let (low, high) = range
            .split_once("..")
            .ok_or_else(|| format!("--param {text}: expected a range LOW..HIGH"))?;
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--param {text}: {s:?} is not a finite number"))
        };
        let (low, high) = (num(low)?, num(high)?);
        if low >= high {
            return Err(format!(
                "--param {text}: the range's low end must be below its high end"
            ));
        }
        Ok(FitParam {
            path: path.trim().to_string(),
            low,
            high,
        })
    }

    fn value(&self, x: f64) -> f64 {
        self.low + (self.high - self.low) * x.clamp(0.0, 1.0)
    }
}

/// A measured density curve: `time` (s) and `relative_density`.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Process times, s.
    pub time: Vec<f64>,
    /// Relative densities.
    pub density: Vec<f64>,
}

impl Curve {
    /// Read a CSV with a header naming `time` and `relative_density` (other columns ignored,
    /// `#` lines are comments).
    pub fn read(path: &Path) -> Result<Self, InputError> {
        let bad = |line: usize, msg: String| InputError::new(path, line, 1, "--data", msg);
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad(0, format!("cannot read the measured curve: {e}")))?;
        let mut columns: Option<(usize, usize)> = None;
        let mut curve = Curve {
            time: Vec::new(),
            density: Vec::new(),
        };
        for (n, line) in text.lines().enumerate() {
            let t = line.trim();
            if t.is_empty() || t.starts_with('#') {
                continue;
            }
            let cells: Vec<&str> = t.split(',').map(str::trim).collect();
            let Some((ct, cd)) = columns else {
                let find = |name: &str| cells.iter().position(|c| *c == name);
                match (find("time"), find("relative_density")) {
                    (Some(a), Some(b)) => columns = Some((a, b)),
                    _ => {
                        return Err(bad(
                            n + 1,
                            "the header must name the columns time and relative_density".into(),
                        ));
                    }
                }
                continue;
            };
            let get = |k: usize| -> Result<f64, InputError> {
                cells
                    .get(k)
                    .and_then(|c| c.parse::<f64>().ok())
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        bad(
                            n + 1,
                            format!("row {t:?}: not a number in column {}", k + 1),
                        )
                    })
            };
            curve.time.push(get(ct)?);
            curve.density.push(get(cd)?);
        }
        if curve.time.len() < 2 {
            return Err(bad(1, "the measured curve needs at least two rows".into()));
        }
        if curve.time.windows(2).any(|w| w[1] < w[0]) {
            return Err(bad(1, "the measured times must not decrease".into()));
        }
        Ok(curve)
    }

    /// The curve's density at time `t` by linear interpolation (held at its ends).
    pub fn at(&self, t: f64) -> f64 {
        let k = self.time.partition_point(|&x| x < t);
        if k == 0 {
            return self.density[0];
        }
        if k >= self.time.len() {
            return *self.density.last().expect("a curve has points");
        }
        let (t0, t1) = (self.time[k - 1], self.time[k]);
        let (d0, d1) = (self.density[k - 1], self.density[k]);
        if t1 == t0 {
            d1
        } else {
            d0 + (d1 - d0) * (t - t0) / (t1 - t0)
        }
    }

    /// Mean squared difference from `measured` at its times.
    pub fn distance(&self, measured: &Curve) -> f64 {
        let n = measured.time.len() as f64;
        measured
            .time
            .iter()
            .zip(&measured.density)
            .map(|(&t, &d)| (self.at(t) - d).powi(2))
            .sum::<f64>()
            / n
    }
}

/// Collects the run's density curve (the timed phases' samples).
struct CurveSink(Arc<Mutex<Curve>>);

impl Recorder for CurveSink {
    fn process(&mut self, s: &Sample) -> std::io::Result<()> {
        if s.phase.is_timed() {
            let mut c = self.0.lock().expect("not poisoned");
            c.time.push(s.time);
            c.density.push(s.relative_density);
        }
        Ok(())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The density curve of `loaded` run with `values` for `params` (no files written).
pub fn simulate(
    loaded: &LoadedPipeline,
    params: &[FitParam],
    values: &[f64],
) -> Result<(LoadedPipeline, Curve), Error> {
    let overrides: Vec<String> = params
        .iter()
        .zip(values)
        .map(|(p, v)| format!("{}={v:e}", p.path))
        .collect();
    let variant = parse_pipeline(&loaded.source, &loaded.path, &overrides)?;
    let mut sim = Simulation::new(&variant)?;
    let curve = Arc::new(Mutex::new(Curve {
        time: Vec::new(),
        density: Vec::new(),
    }));
    sim.add_plugins(RecorderPlugin::new(CurveSink(curve.clone())));
    sim.run(&mut ())?;
    let c = curve.lock().expect("not poisoned").clone();
    Ok((variant, c))
}

/// What a fit found.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The fitted values, in the order of the parameters.
    pub values: Vec<f64>,
    /// Root mean squared difference of the densities at the fitted values.
    pub rms: f64,
    /// Runs made.
    pub evaluations: usize,
    /// The pipeline at the fitted values (its source has them written in).
    pub pipeline: LoadedPipeline,
    /// The run's curve at the fitted values.
    pub simulated: Curve,
}

struct Problem<'a, R> {
    loaded: &'a LoadedPipeline,
    params: &'a [FitParam],
    measured: &'a Curve,
    report: &'a Mutex<R>,
    evaluations: &'a Mutex<usize>,
    error: &'a Mutex<Option<Error>>,
}

impl<R: FnMut(usize, &[f64], f64) + Send> CostFunction for Problem<'_, R> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let values: Vec<f64> = self
            .params
            .iter()
            .zip(x)
            .map(|(p, &x)| p.value(x))
            .collect();
        let outside: f64 = x.iter().map(|&x| (x - x.clamp(0.0, 1.0)).powi(2)).sum();
        let cost = match simulate(self.loaded, self.params, &values) {
            Ok((_, curve)) if !curve.time.is_empty() => curve.distance(self.measured),
            Ok(_) => f64::INFINITY,
            Err(e) => {
                // a variant that fails (a blow-up) is a bad point, not the end of the search
                self.error.lock().expect("not poisoned").get_or_insert(e);
                f64::INFINITY
            }
        };
        let mut k = self.evaluations.lock().expect("not poisoned");
        *k += 1;
        (self.report.lock().expect("not poisoned"))(*k, &values, cost.sqrt());
        Ok(cost + outside)
    }
}

/// Fit `params` of `loaded` to `measured`, calling `report(evaluation, values, rms)` after each
/// run; at most `max_iterations` simplex iterations.
pub fn fit<R: FnMut(usize, &[f64], f64) + Send>(
    loaded: &LoadedPipeline,
    params: &[FitParam],
    measured: &Curve,
    max_iterations: u64,
    report: R,
) -> Result<FitResult, Error> {
    if params.is_empty() || params.len() > 2 {
        return Err(Error::Input(InputError::new(
            &loaded.path,
            0,
            0,
            "--param",
            "fit takes one or two --param PATH=LOW..HIGH".into(),
        )));
    }
    // the start: the pipeline's own values, scaled
    let start: Vec<f64> = params
        .iter()
        .map(|p| {
            crate::ron_edit::value_at(&loaded.source, &p.path)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .filter(|v| (p.low..=p.high).contains(v))
                .map_or(0.5, |v| (v - p.low) / (p.high - p.low))
        })
        .collect();
    // the simplex: the start and a step of a tenth of each range
    let mut simplex = vec![start.clone()];
    for k in 0..start.len() {
        let mut p = start.clone();
        p[k] += if p[k] <= 0.9 { 0.1 } else { -0.1 };
        simplex.push(p);
    }
    let (report, evaluations, error) = (Mutex::new(report), Mutex::new(0), Mutex::new(None));
    let problem = Problem {
        loaded,
        params,
        measured,
        report: &report,
        evaluations: &evaluations,
        error: &error,
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-10)
        .map_err(|e| {
            Error::Run(RunError {
                message: format!("the fit's search failed: {e}"),
            })
        })?;
    let result = Executor::new(problem, solver)
        .configure(|state| state.max_iters(max_iterations))
        .run()
        .map_err(|e| {
            Error::Run(RunError {
                message: format!("the fit's search failed: {e}"),
            })
        })?;
    let best = result.state().get_best_param().cloned().unwrap_or(start);
    let values: Vec<f64> = params.iter().zip(&best).map(|(p, &x)| p.value(x)).collect();
    let evaluations = *evaluations.lock().expect("not poisoned");
    let (pipeline, simulated) = match simulate(loaded, params, &values) {
        Ok(r) => r,
        Err(e) => return Err(error.lock().expect("not poisoned").take().unwrap_or(e)),
    };
    let rms = simulated.distance(measured).sqrt();
    Ok(FitResult {
        values,
        rms,
        evaluations,
        pipeline,
        simulated,
    })
}
