//! Which pair kernel the force loop runs: scalar, AVX2 or AVX-512, each bitwise the scalar
//! one; the fastest is timed once per process on a small packing.

use super::*;
use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::math::Vec3;
use crate::neighbour::ContactList;

/// Which implementation computes the pair loop's geometry. All give bitwise the same
/// results (test `vector_and_scalar_pair_loops_agree_bitwise`), so the choice changes only the
/// speed: [`PairKernel::fastest`] is the one measured fastest on this machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairKernel {
    /// One pair at a time, on any machine.
    Scalar,
    /// Four pairs at a time with AVX2 square roots and divisions (x86-64).
    Avx2,
    /// A spring–dashpot law eight pairs at a time with AVX-512F, the rest as `Avx2` (x86-64).
    Avx512,
}

pub(super) static KERNEL_TIMES: std::sync::OnceLock<Vec<(PairKernel, f64)>> =
    std::sync::OnceLock::new();

impl PairKernel {
    /// Every kernel, from the one every machine runs to the widest.
    pub const ALL: [PairKernel; 3] = [PairKernel::Scalar, PairKernel::Avx2, PairKernel::Avx512];

    /// The kernel's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PairKernel::Scalar => "scalar",
            PairKernel::Avx2 => "avx2",
            PairKernel::Avx512 => "avx512",
        }
    }

    /// The kernel named `name` ([`PairKernel::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The kernels this machine runs.
    pub fn available() -> Vec<Self> {
        Self::ALL.into_iter().filter(|k| k.runs_here()).collect()
    }

    /// `kernel` if this machine runs it, else a message naming the kernels it runs.
    pub fn runnable(kernel: PairKernel) -> Result<PairKernel, String> {
        if kernel.runs_here() {
            return Ok(kernel);
        }
        Err(format!(
            "this machine cannot run the {} pair kernel; it runs {}",
            kernel.name(),
            Self::available()
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }

    /// The kernel this machine runs fastest: the [`PairKernel::preferred`] one after
    /// [`PairKernel::time_kernels`] (measured once per process, at the first call; a forced
    /// kernel is [`crate::params::Execution::kernel`]).
    pub fn fastest() -> Self {
        Self::preferred(Self::timed())
    }

    /// The timings behind [`PairKernel::fastest`] (measured at the first call of either).
    pub fn timed() -> &'static [(PairKernel, f64)] {
        KERNEL_TIMES.get_or_init(Self::time_kernels)
    }

    /// How much faster than the AVX2 kernel another must time to be taken instead of it.
    pub const MARGIN: f64 = 0.9;

    /// The kernel to use after `timings`: the fastest, unless the AVX2 kernel is within
    /// [`PairKernel::MARGIN`] of it (the scalar one if there are none). AVX2 is the fastest on
    /// this project's hosts so far; the ten-millisecond timing sees neither the lower clock
    /// that AVX-512 costs some processors over a whole run nor the host's swings of a few per
    /// cent, which made the start-up pick AVX-512 (about 25 % slower in the benchmark) or once
    /// the scalar kernel (twice as slow) on some of this project's hosts.
    pub fn preferred(timings: &[(PairKernel, f64)]) -> Self {
        let fastest = timings.iter().min_by(|a, b| a.1.total_cmp(&b.1));
        let avx2 = timings.iter().find(|t| t.0 == PairKernel::Avx2);
        match (fastest, avx2) {
            (Some(f), Some(a)) if f.1 >= Self::MARGIN * a.1 => PairKernel::Avx2,
            (Some(f), _) => f.0,
            (None, _) => PairKernel::Scalar,
        }
    }

    /// Time every kernel this machine runs on a small packing (4096 spheres on a jittered
    /// lattice, about 3 contacts each, 16 blocks) in five interleaved rounds: seconds a pass
    /// of the pair loop in each kernel's quickest round. Which is fastest depends on the
    /// processor and its microcode (AVX-512 may lower the clock: one of this project's hosts
    /// ran AVX2 faster than AVX-512, another the other way round). About 10 ms; a machine with one
    /// kernel is not timed (0 s).
    pub fn time_kernels() -> Vec<(PairKernel, f64)> {
        let kernels = Self::available();
        if kernels.len() == 1 {
            return vec![(kernels[0], 0.0)];
        }
        let (bodies, mut contacts) = calibration_packing();
        let law = KelvinVoigt::with(1e4, 0.2);
        let mut f = vec![Vec3::zeros(); bodies.x.len()];
        let mut best = vec![f64::INFINITY; kernels.len()];
        for _round in 0..5 {
            for (k, &kernel) in kernels.iter().enumerate() {
                let step = PairStep {
                    mass_scaling: 1.0,
                    dt: 1e-9,
                    defer_cross: false,
                    kernel,
                    history: false,
                    threads: 1,
                };
                let t = std::time::Instant::now();
                for _ in 0..4 {
                    pair_forces::<KelvinVoigt, crate::neighbour::FreeSpace, true>(
                        &law,
                        &crate::neighbour::FreeSpace,
                        &bodies,
                        &mut f,
                        &mut contacts,
                        &step,
                    );
                }
                best[k] = best[k].min(t.elapsed().as_secs_f64() / 4.0);
            }
        }
        kernels.into_iter().zip(best).collect()
    }

    /// Whether this machine has the instructions the kernel needs (detected at run time; the
    /// result is cached by the standard library).
    pub fn runs_here(self) -> bool {
        match self {
            PairKernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            PairKernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            PairKernel::Avx512 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("avx512f")
            }
            #[cfg(not(target_arch = "x86_64"))]
            PairKernel::Avx2 | PairKernel::Avx512 => false,
        }
    }
}

/// The packing [`PairKernel::time_kernels`] times: 16³ spheres of radius 10 µm on a cubic
/// lattice of spacing 19 µm, jittered by up to ±0.5 µm (the run generator, seed 1), with small
/// velocities and its Verlet list.
pub(super) fn calibration_packing() -> (SolverBodies, ContactList) {
    use rand::RngExt;
    let mut g = crate::powder::rng(1);
    let mut next = move || g.random::<f64>() - 0.5;
    let (r, a) = (10e-6, 19e-6);
    let mut particles = Vec::with_capacity(4096);
    for k in 0..4096usize {
        let (x, y, z) = (k % 16, (k / 16) % 16, k / 256);
        let at = Vec3::new(x as f64, y as f64, z as f64) * a;
        let position = at + Vec3::new(next(), next(), next()) * 1e-6;
        let velocity = Vec3::new(next(), next(), next()) * 1e-2;
        particles.push(crate::powder::ParticleInit::moving(position, r, velocity));
    }
    let bodies = SolverBodies::from_packing(&particles, 5910.0);
    let mut contacts = ContactList::default();
    crate::neighbour::VerletList::new(0.28 * r).rebuild(
        &bodies.x,
        &bodies.r,
        &bodies.m,
        None,
        &mut contacts,
        false,
        1,
    );
    (bodies, contacts)
}
