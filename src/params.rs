//! The parameters every stage of a step reads ([`StepParams`], built once per phase), how the
//! steps are executed ([`Execution`]: the pair kernel and the thread count), and the time scales
//! derived from the material: the critical and stable time steps, the specimen's natural
//! period, the fill's time scales. Every stage and every plan takes them from here.

use crate::config::{Material, TimeStep};
use crate::forces::PairKernel;
use crate::measure::sphere_volume;
use bevy_ecs::prelude::*;

/// What a step runs with, the same for every stage: built by the simulation when a phase
/// begins (and when a run resumes in it, or the execution changes), from the phase's plan.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct StepParams {
    /// Time step, s.
    pub dt: f64,
    /// Mass scaling S (inertia m·S, gravity on m).
    pub mass_scaling: f64,
    /// Gravity along −z on the unscaled mass, m/s² (`None`: off).
    pub gravity: Option<f64>,
    /// The pair kernel of the force loop.
    pub kernel: PairKernel,
    /// Threads the step's parallel sections use (at most the rayon pool's).
    pub threads: usize,
    /// Whether the force loop reads and commits the contacts' history.
    ///
    /// It is on unless the simulation turned it off for a phase (at the phase's start, and
    /// again when a run resumes in it): in a phase from which on no step can use a law with
    /// [`crate::contact::ContactLaw::HISTORY`] (by the phases' forced laws and temperature
    /// profiles) and in which no contact has a permanent overlap or a bond. The forces are then
    /// those of the default state, which is what the compaction law reads anyway, and the pair
    /// loop neither reads nor writes the 24 B of history a pair (a cold compaction, the kernel
    /// benchmark). A law with the flag always commits its history.
    pub history: bool,
}

impl StepParams {
    /// The parameters of a step of `dt` at mass scaling `mass_scaling` with `gravity`, executed
    /// as `execution` says, with the history on.
    pub fn new(dt: f64, mass_scaling: f64, gravity: Option<f64>, execution: &Execution) -> Self {
        StepParams {
            dt,
            mass_scaling,
            gravity,
            kernel: execution.kernel(),
            threads: execution.threads(),
            history: true,
        }
    }

    /// √S (the dashpots' √(m S) from the unscaled √m).
    pub fn sqrt_mass_scaling(&self) -> f64 {
        self.mass_scaling.sqrt()
    }

    /// Whether the integration takes four particles at a time (where the pair kernel is a
    /// vector one; one at a time with the scalar kernel; the same bits either way).
    pub fn vector_update(&self) -> bool {
        self.kernel != PairKernel::Scalar
    }
}

impl Default for StepParams {
    fn default() -> Self {
        StepParams::new(0.0, 1.0, None, &Execution::default())
    }
}

/// How the steps are executed, which never changes a result: the pair kernel (`None`: the one
/// this machine runs fastest, [`PairKernel::fastest`]) and the most threads to use (`None`: the
/// current rayon pool's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Execution {
    /// A forced pair kernel.
    pub kernel: Option<PairKernel>,
    /// A limit on the threads.
    pub threads: Option<usize>,
}

impl Execution {
    /// The kernel to use.
    pub fn kernel(&self) -> PairKernel {
        self.kernel.unwrap_or_else(PairKernel::fastest)
    }

    /// The threads to use: the current rayon pool's, at most the limit.
    pub fn threads(&self) -> usize {
        let pool = rayon::current_num_threads();
        self.threads.map_or(pool, |n| n.clamp(1, pool))
    }
}

/// Constrained modulus `M = 3 Z φ k_n / (10 π r̄)` of a random packing of linear springs with
/// coordination `z`, solid fraction `phi`, contact stiffness `k` (N/m) and mean radius `r` (m),
/// Pa.
pub fn packing_modulus(z: f64, phi: f64, k: f64, r: f64) -> f64 {
    3.0 * z * phi * k / (10.0 * std::f64::consts::PI * r)
}

/// Period `4H/c` of the lowest axial mode of a dense specimen (`Z = 6`, `φ = 0.6`,
/// `c = √(M/(φ ρ S))`) of height `h` (m): contact stiffness `k` (N/m), mean radius `r` (m),
/// density `rho` (kg/m³), mass scaling `s`.
pub fn axial_period(k: f64, r: f64, rho: f64, s: f64, h: f64) -> f64 {
    let m_dense = packing_modulus(6.0, 0.6, k, r);
    let c = (m_dense / (0.6 * rho * s)).sqrt();
    4.0 * h / c
}

/// The fill's time scales from the material and the particles (`crate::phases::filling`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FillScales {
    /// Terminal speed v_t = 0.02 r_min / t_n, m/s.
    pub terminal_speed: f64,
    /// Contact period t_n = √(m_max S / k_n), s.
    pub contact_period: f64,
}

impl FillScales {
    /// The scales for radii `r_min`..`r_max` of a material of `density` and `stiffness` at
    /// mass scaling `mass_scaling`.
    pub fn new(r_min: f64, r_max: f64, density: f64, stiffness: f64, mass_scaling: f64) -> Self {
        let m_max = density * sphere_volume(r_max);
        let t_n = (m_max * mass_scaling / stiffness).sqrt();
        FillScales {
            terminal_speed: 0.02 * r_min / t_n,
            contact_period: t_n,
        }
    }
}

/// Critical time step of the mass-scaled system, s: the undamped pair limit `2/ω`,
/// `ω = √(k_n / m*)`, for two of the lightest particles (`m* = m_min S / 2`), reduced for the
/// dashpot by `√(1 + ζ²) − ζ`. Dense packings with many contacts need a smaller step: see
/// [`stable_time_step`], the limit that holds for any packing.
pub fn critical_time_step(m_min: f64, material: &Material, mass_scaling: f64) -> f64 {
    let reduced = 0.5 * m_min * mass_scaling;
    let omega = (material.contact_stiffness / reduced).sqrt();
    let z = material.damping_ratio;
    2.0 / omega * ((1.0 + z * z).sqrt() - z)
}

/// The time step chosen by `time_step` at mass scaling `mass_scaling`, with the pair critical
/// step, or an error naming the stable limit.
pub fn choose_time_step(
    time_step: &TimeStep,
    mass_scaling: f64,
    m_min: f64,
    material: &Material,
) -> Result<(f64, f64), String> {
    let critical = critical_time_step(m_min, material, mass_scaling);
    let stable = stable_time_step(m_min, material, mass_scaling);
    let dt = match *time_step {
        TimeStep::Auto { safety } => safety * critical,
        TimeStep::Fixed(dt) if dt <= stable => dt,
        TimeStep::Fixed(dt) => {
            return Err(format!(
                "the fixed time step {dt:.3e} s is above the stable limit {stable:.3e} s of this \
                 system (mass scaling {:.3e}; the pair critical step is {critical:.3e} s); use at \
                 most {stable:.3e} s or Auto(safety: …)",
                mass_scaling
            ));
        }
    };
    // zero (an underflow), subnormal, infinite or NaN: no clock can advance by it
    if !dt.is_normal() {
        return Err(format!(
            "the time step comes out as {dt:.3e} s (the pair critical step is {critical:.3e} s \
             at mass scaling {mass_scaling:.3e}): check the material's density and stiffness \
             and the safety factor"
        ));
    }
    Ok((dt, critical))
}

/// Most coordinated sphere assumed by [`stable_time_step`] (the kissing number of equal spheres).
pub const MAX_COORDINATION: f64 = 12.0;

/// Time step below which central differences are stable for any packing, s: Gershgorin's bound
/// `ω_max² ≤ 2 Z_max k_n / (m_min S)` on the stiffness of spheres with at most
/// [`MAX_COORDINATION`] contacts, `dt = 2/ω_max`, reduced for the dashpot like
/// [`critical_time_step`]. It is 0.29 of the pair critical step, so `Auto(safety: 0.29)` or less
/// is always inside it.
pub fn stable_time_step(m_min: f64, material: &Material, mass_scaling: f64) -> f64 {
    let omega =
        (2.0 * MAX_COORDINATION * material.contact_stiffness / (m_min * mass_scaling)).sqrt();
    let z = material.damping_ratio;
    2.0 / omega * ((1.0 + z * z).sqrt() - z)
}
