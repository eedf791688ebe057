//! The phase plans: each phase's time step, mass scaling and step count, resolved from the
//! pipeline and the specimen before the run, with the quantities derived from the material
//! (critical and stable time steps, the specimen's natural period, the fill's time scales).

use super::setup::{Specimen, field_error};
use crate::config::Container;
use crate::config::LoadedPipeline;
use crate::container::Walls;
use crate::error::Error;
use crate::measure::sphere_volume;
use crate::params::{FillScales, choose_time_step};
use crate::phases::ProcessPhase;

/// The plan of one phase, resolved before the run.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PhasePlan {
    /// The phase kind (printed as its lower-case name).
    pub name: ProcessPhase,
    /// Time step, s.
    pub dt: f64,
    /// Critical time step of a pair, s.
    pub critical_dt: f64,
    /// Stable limit for any packing, s (a `Fixed` step above it is refused).
    pub stable_dt: f64,
    /// Mass scaling.
    pub mass_scaling: f64,
    /// Steps (for filling: the budget).
    pub steps: u64,
    /// Duration, s (filling: its own clock's budget).
    pub duration: f64,
}

/// The most steps a phase may take (at a microsecond a step, about 30 years): a duration
/// beyond it is refused as bad input, where the step count would otherwise overflow and the
/// step be stretched to fit.
pub const MAX_PHASE_STEPS: f64 = 1e15;

/// The plan of every phase of `loaded`'s pipeline on `specimen`.
pub fn plan_phases(loaded: &LoadedPipeline, specimen: &Specimen) -> Result<Vec<PhasePlan>, Error> {
    let p = &loaded.pipeline;
    let field_err = |field: &str, msg: String| field_error(loaded, field, msg);
    let Specimen {
        walls,
        solid_volume: vs,
        r_min,
        r_max,
        mean_radius,
        filling,
        ..
    } = specimen;
    let (vs, r_min, r_max, mean_radius) = (*vs, *r_min, *r_max, *mean_radius);
    // phase plans
    // the time step from the stiffest contact and the lightest particle; time scales from the
    // bulk of the powder (both the material itself with one)
    let table = crate::materials::Materials::new(p.materials());
    let governing = table.governing();
    let bulk = table.bulk(&specimen.solid_volumes);
    let m_min = match p.materials() {
        [one] => one.density * sphere_volume(r_min),
        all => specimen
            .particles
            .iter()
            .map(|q| all[q.material as usize].density * sphere_volume(q.radius))
            .fold(f64::INFINITY, f64::min),
    };
    // the specimen's lowest natural period at S = 1, for Auto mass scaling: the axial mode
    // of the die column at a packed height (solid fraction 0.6), or across the box
    let period_at_one = {
        let height = match (&walls, &p.container) {
            (Walls::Die(d), _) => {
                let packed = vs / (d.area() * 0.6);
                if filling.is_some() {
                    packed.min(d.geometry.top)
                } else {
                    d.geometry.top
                }
            }
            (_, Container::PeriodicBox { size }) => size.2,
            _ => 0.0,
        };
        crate::params::axial_period(
            bulk.contact_stiffness,
            mean_radius,
            bulk.density,
            1.0,
            height,
        )
    };
    let mut plans = Vec::new();
    for (k, ph) in p.phases.iter().enumerate() {
        let (integ, field) = match ph.integrator() {
            Some(i) => (i, format!("phases.{k}.integrator.time_step")),
            None => (p.integrator, "integrator.time_step".to_string()),
        };
        let phase_duration = ph.spec().map_or(0.0, |s| s.duration);
        let mass_scaling = integ.mass_scaling.resolve(phase_duration, period_at_one);
        let (dt, critical) = choose_time_step(&integ.time_step, mass_scaling, m_min, &governing)
            .map_err(|m| field_err(&field, m))?;
        let (steps, duration, dt) = match ph.spec() {
            Some(s) if s.duration > 0.0 => {
                let steps = (s.duration / dt - 1e-9).ceil().max(1.0);
                if steps > MAX_PHASE_STEPS {
                    return Err(field_err(
                        &format!("phases.{k}.duration"),
                        format!(
                            "{:.3e} s at a time step of {dt:.3e} s would take {steps:.1e} \
                             steps, more than the {MAX_PHASE_STEPS:.0e} a phase may take; \
                             shorten the phase, lengthen the step or raise the mass scaling",
                            s.duration
                        ),
                    )
                    .into());
                }
                let steps = steps as u64;
                let dt = s.duration / steps as f64;
                if !dt.is_normal() {
                    // a duration of a few subnormal seconds, taken in one step that small
                    return Err(field_err(
                        &format!("phases.{k}.duration"),
                        format!(
                            "{:.3e} s is too short to take a step of: its step would be \
                             {dt:.3e} s, below the smallest normal float",
                            s.duration
                        ),
                    )
                    .into());
                }
                (steps, s.duration, dt)
            }
            Some(_) => (0, 0.0, dt),
            None => {
                // filling budget: see phases::filling
                let scales = FillScales::new(
                    r_min,
                    r_max,
                    bulk.density,
                    bulk.contact_stiffness,
                    mass_scaling,
                );
                let (t_n, v_t) = (scales.contact_period, scales.terminal_speed);
                let height = match &walls {
                    Walls::Die(d) => d.geometry.top,
                    Walls::Periodic(b) => b.size.max(),
                    Walls::Open | Walls::Floor(_) => 0.0,
                };
                let budget = 40.0 * height / v_t;
                let steps = (budget / dt).ceil();
                // a NaN count (an open container's zero height at no speed) is refused too
                if steps.is_nan() || steps > MAX_PHASE_STEPS {
                    return Err(field_err(
                        &format!("phases.{k}"),
                        format!(
                            "the fill's step budget comes out as {steps:.1e} steps (the time \
                             to settle from a height of {height:.3e} m at a contact period of \
                             {t_n:.3e} s, at a time step of {dt:.3e} s), more than the \
                             {MAX_PHASE_STEPS:.0e} a phase may take; check \
                             material.contact_stiffness, material.density, powder.radius \
                             and the filling's mass scaling"
                        ),
                    )
                    .into());
                }
                (steps as u64, budget, dt)
            }
        };
        plans.push(PhasePlan {
            name: ph.kind(),
            dt,
            critical_dt: critical,
            stable_dt: crate::params::stable_time_step(m_min, &governing, mass_scaling),
            mass_scaling,
            steps,
            duration,
        });
    }
    Ok(plans)
}

/// What a phase's record cadence costs when it is finer than the phase's time step: the
/// `/process` sample (the stress homogenisation) and, with a Rerun or MCAP recorder, the
/// particle snapshot are then taken at every step. It runs, so it is a warning, not an error
/// (`sinterdem check` prints it before the run, the run's summary after).
pub fn cadence_warnings(
    plan: &PhasePlan,
    every: f64,
    particles_every: f64,
    snapshots: bool,
) -> Vec<String> {
    let mut w = Vec::new();
    if !plan.name.is_timed() || plan.steps == 0 {
        return w;
    }
    let dt = plan.dt;
    if every < dt {
        w.push(format!(
            "record.every ({every:.3e} s) is shorter than the time step ({dt:.3e} s): every step \
             is sampled and its stresses averaged"
        ));
    }
    if snapshots && particles_every < dt {
        w.push(format!(
            "record.particles_every ({particles_every:.3e} s) is shorter than the time step \
             ({dt:.3e} s): every particle is recorded at every step"
        ));
    }
    w
}
