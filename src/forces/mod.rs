//! The force loop: particle–particle contacts (generic over the contact law and the space)
//! and particle–wall contacts of the die.

use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::contact::{ContactLaw, ContactState, PairGeometry};
use crate::math::Vec3;
use crate::neighbour::Space;
use crate::neighbour::{ContactList, PairBlocks};

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod walls;

pub use walls::{
    DieGeometry, NearWalls, WallKind, WallTally, die_wall_contacts, die_wall_forces,
    list_near_walls,
};

/// Structure-of-arrays view of the particles that the solver advances (Avian's "solver
/// bodies"): filled from the ECS components, written back to them at observation points (see
/// [`crate::components`]).
#[derive(bevy_ecs::prelude::Resource, Debug, Default, Clone)]
pub struct SolverBodies {
    /// Positions, m.
    pub x: Vec<Vec3>,
    /// Velocities, m/s.
    pub v: Vec<Vec3>,
    /// Forces accumulated in this step, N.
    pub f: Vec<Vec3>,
    /// Radii, m.
    pub r: Vec<f64>,
    /// Physical masses, kg.
    pub m: Vec<f64>,
}

impl SolverBodies {
    /// The solver view of a packing of spheres of `density` (kg/m³), with zero forces.
    pub fn from_packing(particles: &[crate::powder::ParticleInit], density: f64) -> Self {
        let volume = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        SolverBodies {
            x: particles.iter().map(|q| q.position).collect(),
            v: particles.iter().map(|q| q.velocity).collect(),
            f: vec![Vec3::zeros(); particles.len()],
            r: particles.iter().map(|q| q.radius).collect(),
            m: particles
                .iter()
                .map(|q| density * volume(q.radius))
                .collect(),
        }
    }
}

/// Counts from one pass of the pair loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairTally {
    /// Pairs touching or bonded.
    pub contacts: usize,
    /// Largest overlap relative to the smaller radius (only when evaluating, `COMMIT = false`).
    pub max_relative_overlap: f64,
}

impl PairTally {
    /// The tally of two parts of a pass (no order changes a count or a maximum).
    fn merge(self, other: PairTally) -> PairTally {
        PairTally {
            contacts: self.contacts + other.contacts,
            max_relative_overlap: self.max_relative_overlap.max(other.max_relative_overlap),
        }
    }
}

/// Which implementation computes the pair loop's geometry. All give bitwise the same
/// results (test `vector_and_scalar_pair_loops_agree_bitwise`), so the choice changes only the
/// speed: [`PairKernel::detect`] takes the one measured fastest on this machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairKernel {
    /// One pair at a time, on any machine.
    Scalar,
    /// Four pairs at a time with AVX2 square roots and divisions (x86-64).
    Avx2,
    /// A spring–dashpot law eight pairs at a time with AVX-512F, the rest as `Avx2` (x86-64).
    Avx512,
}

static KERNEL_TIMES: std::sync::OnceLock<Vec<(PairKernel, f64)>> = std::sync::OnceLock::new();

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
fn calibration_packing() -> (SolverBodies, ContactList) {
    use rand::RngExt;
    let mut g = crate::powder::rng(1);
    let mut next = move || g.random::<f64>() - 0.5;
    let (r, a) = (10e-6, 19e-6);
    let mut particles = Vec::with_capacity(4096);
    for k in 0..4096usize {
        let (x, y, z) = (k % 16, (k / 16) % 16, k / 256);
        let at = Vec3::new(x as f64, y as f64, z as f64) * a;
        particles.push(crate::powder::ParticleInit {
            position: at + Vec3::new(next(), next(), next()) * 1e-6,
            radius: r,
            velocity: Vec3::new(next(), next(), next()) * 1e-2,
        });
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

/// The constants of one pass of the pair loop.
#[derive(Debug, Clone, Copy)]
pub struct PairStep {
    /// Mass scaling factor S (the dashpots use the scaled masses).
    pub mass_scaling: f64,
    /// Step over which the contacts' history advances, s.
    pub dt: f64,
    /// Leave the pairs across blocks to [`PairBlocks::add_pending`] (see [`pair_forces`]).
    pub defer_cross: bool,
    /// Implementation of the geometry (one this machine cannot run falls back to
    /// [`PairKernel::Scalar`]).
    pub kernel: PairKernel,
    /// Read and commit the contacts' history. Without it the law sees every contact in the
    /// default state and nothing is written to `ContactList::state`: for a law without
    /// [`ContactLaw::HISTORY`] when no contact has a permanent overlap or bond, the same forces
    /// (see [`crate::params::StepParams::history`]).
    pub history: bool,
    /// Threads the pass runs on (the same forces for any count).
    pub threads: usize,
}

/// Geometry of [`LANES`] consecutive candidate pairs, one array per quantity: the unit normal
/// from i to j, the overlap `r_i + r_j − d`, the approach rate and the radii; `within[l]` is
/// all ones when pair l touches, else 0 (and then the lane's other values are stale: they are
/// read only under the mask).
#[derive(Debug, Default, Clone, Copy)]
#[repr(C, align(32))]
struct Lanes {
    n: [[f64; LANES]; 3],
    overlap: [f64; LANES],
    rate: [f64; LANES],
    ri: [f64; LANES],
    rj: [f64; LANES],
    within: [u64; LANES],
}

/// `x` where `mask` is all ones, +0 where it is 0 (a select without a branch).
#[inline(always)]
fn masked(x: f64, mask: u64) -> f64 {
    f64::from_bits(x.to_bits() & mask)
}

/// Pairs per group of the vector kernel.
const LANES: usize = 4;

/// Geometry of one candidate pair into lane 0 of `g` (`within` is 0 when apart, and then
/// nothing else is computed).
#[inline(always)]
fn scalar_geometry<S: Space>(
    space: &S,
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    (i, j): (usize, usize),
    g: &mut Lanes,
) {
    // SAFETY: the Verlet list was built for `x.len()` particles (checked by the caller) from
    // indices 0..n only, so i, j < n for every slice indexed here.
    let (xi, xj, ri, rj) = unsafe {
        (
            x.get_unchecked(i),
            x.get_unchecked(j),
            *r.get_unchecked(i),
            *r.get_unchecked(j),
        )
    };
    let d = space.delta(xi, xj);
    let sum = ri + rj;
    let dist2 = d.norm_squared();
    if dist2 >= sum * sum {
        g.within[0] = 0;
        return;
    }
    let dist = dist2.sqrt();
    let nv = d * (1.0 / dist);
    // SAFETY: as above
    let (vi, vj) = unsafe { (v.get_unchecked(i), v.get_unchecked(j)) };
    g.within[0] = !0;
    for k in 0..3 {
        g.n[k][0] = nv[k];
    }
    g.overlap[0] = sum - dist;
    g.rate[0] = (vi - vj).dot(&nv);
    g.ri[0] = ri;
    g.rj[0] = rj;
}

/// What one block's pass needs besides its own slices.
struct PairInput<'a, L, S> {
    law: &'a L,
    space: &'a S,
    x: &'a [Vec3],
    v: &'a [Vec3],
    r: &'a [f64],
    sqrt_s: f64,
    dt: f64,
    kernel: PairKernel,
    history: bool,
}

/// The slices of a run of consecutive blocks `first..first + count`.
struct BlockRun<'a> {
    first: usize,
    count: usize,
    slices: PairSlices<'a>,
    f: &'a mut [Vec3],
    /// Where the run's cross pairs go, in pair order (see [`PairBlocks::slot_place`]).
    places: &'a [u32],
    cross: SharedForces,
}

/// The pair arrays of one pass: a block's rows, or a part of them.
struct PairSlices<'a> {
    pairs: &'a [(u32, u32)],
    state: &'a mut [ContactState],
    force: &'a mut [f64],
    sqrt_reduced_mass: &'a [f64],
}

impl<'a> PairSlices<'a> {
    /// The pairs before `mid`, and those from `mid` on.
    fn split_at(self, mid: usize) -> (PairSlices<'a>, PairSlices<'a>) {
        let (pairs_a, pairs_b) = self.pairs.split_at(mid);
        let (state_a, state_b) = self.state.split_at_mut(mid);
        let (force_a, force_b) = self.force.split_at_mut(mid);
        let (rm_a, rm_b) = self.sqrt_reduced_mass.split_at(mid);
        (
            PairSlices {
                pairs: pairs_a,
                state: state_a,
                force: force_a,
                sqrt_reduced_mass: rm_a,
            },
            PairSlices {
                pairs: pairs_b,
                state: state_b,
                force: force_b,
                sqrt_reduced_mass: rm_b,
            },
        )
    }
}

/// An array of forces that parallel tasks share through a raw pointer, in one of these ways:
/// - the cross pairs' forces (`PairBlocks::cross_force`), written by the blocks in parallel:
///   every place is written by exactly one cross pair, since the block index's `slot_place` is
///   a permutation of the places, so no two tasks touch one element, and the array is read only
///   after they have joined;
/// - the first task's pair forces in [`split_block`] and [`owned_halves`], written by it alone
///   and then, once its flag says so, only read, by both tasks;
/// - in [`owned_halves`], the cross pairs' forces read by each task for its own particles
///   ([`PairBlocks::add_cross_from`]) once every place of those particles has been written
///   (by itself; the first task's places of the second's particles are summed by the first,
///   [`SplitRows::begun`]), while other places may still be written;
/// - a task's sums for the other ([`SplitRows::targets`], [`SplitRows::begun`]), written by it
///   alone and then, once its flag says so, only read by the other.
#[derive(Clone, Copy)]
pub(crate) struct SharedForces {
    pub(crate) ptr: *mut Vec3,
    pub(crate) len: usize,
}

// SAFETY: the tasks that share a `SharedForces` access it in one of the ways above
unsafe impl Send for SharedForces {}
unsafe impl Sync for SharedForces {}

impl SharedForces {
    /// The array `v`, to be shared as above while `v` stays alive and unmoved.
    fn over(v: &mut [Vec3]) -> Self {
        SharedForces {
            ptr: v.as_mut_ptr(),
            len: v.len(),
        }
    }

    /// # Safety
    /// No other access while the slice lives.
    #[allow(clippy::mut_from_ref)]
    unsafe fn slice_mut(&self) -> &mut [Vec3] {
        // SAFETY: as the caller guarantees; ptr and len come from one live slice
        unsafe { std::slice::from_raw_parts_mut(self.ptr, self.len) }
    }

    /// # Safety
    /// No writer while the slice lives.
    unsafe fn slice(&self) -> &[Vec3] {
        // SAFETY: as the caller guarantees
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

/// Where a pass's pair forces go, pair by pair in pair order.
trait PairSink {
    /// The force `fv` on j of the pass's pair `p`, `(i, j)`.
    fn add(&mut self, p: usize, i: usize, j: usize, fv: Vec3);
}

/// Where one block's pair forces go: `f[i] −= F`, and `f[j] += F` when j is in the block, else
/// F goes to the place of the pair's cross slot (the next slot, in pair order).
struct BlockSink<'a> {
    f: &'a mut [Vec3],
    places: &'a [u32],
    cross: SharedForces,
    next_cross: usize,
    base: usize,
    end: usize,
}

impl PairSink for BlockSink<'_> {
    #[inline(always)]
    fn add(&mut self, _p: usize, i: usize, j: usize, fv: Vec3) {
        // SAFETY: i lies in the block (its rows) and j > i; j < end is in it too; the block
        // index gave every pair with j ≥ end a slot, whose place is below the array's length
        // and written by this pair only (see `SharedForces`)
        unsafe {
            *self.f.get_unchecked_mut(i - self.base) -= fv;
            if j < self.end {
                *self.f.get_unchecked_mut(j - self.base) += fv;
            } else {
                let k = *self.places.get_unchecked(self.next_cross) as usize;
                debug_assert!(k < self.cross.len);
                self.cross.ptr.add(k).write(fv);
                self.next_cross += 1;
            }
        }
    }
}

/// Each pair's force on j kept by pair (`out[p]`), for [`split_block`] to add to the particles
/// afterwards.
struct PairForces<'a> {
    out: &'a mut [Vec3],
}

impl PairSink for PairForces<'_> {
    #[inline(always)]
    fn add(&mut self, p: usize, _i: usize, _j: usize, fv: Vec3) {
        self.out[p] = fv;
    }
}

/// The law's force on pair `p` from lane `l` of its geometry (zero when apart, and then a
/// committing pass drops the pair's history), as a vector on j.
#[inline(always)]
fn lane_force<L: ContactLaw, S, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    g: &Lanes,
    l: usize,
    s: &mut ContactState,
    root_m: f64,
    force: &mut f64,
    t: &mut PairTally,
) -> Vec3 {
    let mask = g.within[l];
    let within = mask != 0;
    let (ri, rj) = (g.ri[l], g.rj[l]);
    let geom = PairGeometry {
        overlap: g.overlap[l],
        approach_rate: g.rate[l],
        r_star: ri * rj / (ri + rj),
        r_min: ri.min(rj),
        sqrt_reduced_mass: root_m * inp.sqrt_s,
        dt: inp.dt,
    };
    let history = inp.history;
    if L::BRANCHLESS {
        // the law on every lane, the result kept by a select
        let mut after = if history { *s } else { ContactState::default() };
        let fn_ = masked(inp.law.normal_force::<COMMIT>(&geom, &mut after), mask);
        if !COMMIT {
            *force = fn_;
        }
        if COMMIT && history {
            // apart: the history is lost — the default state, which is the only state with
            // `touching` false (so this is what the branching path below leaves too)
            s.prev_overlap = masked(after.prev_overlap, mask);
            s.rest_overlap = masked(after.rest_overlap, mask);
            s.bonded = within & after.bonded;
            s.touching = within & after.touching;
        } else if !COMMIT {
            let ov = masked(geom.overlap / geom.r_min, mask);
            t.max_relative_overlap = t.max_relative_overlap.max(ov);
        }
        t.contacts += within as usize;
        return Vec3::new(
            masked(g.n[0][l], mask) * fn_,
            masked(g.n[1][l], mask) * fn_,
            masked(g.n[2][l], mask) * fn_,
        );
    }
    if within {
        let mut blank = ContactState::default();
        let fn_ = inp
            .law
            .normal_force::<COMMIT>(&geom, if history { s } else { &mut blank });
        if !COMMIT {
            *force = fn_;
            t.max_relative_overlap = t.max_relative_overlap.max(geom.overlap / geom.r_min);
        }
        t.contacts += 1;
        Vec3::new(g.n[0][l], g.n[1][l], g.n[2][l]) * fn_
    } else {
        // apart: no force, and a neck or history is lost
        if COMMIT && history && s.touching {
            *s = ContactState::default();
        }
        if !COMMIT {
            *force = 0.0;
        }
        Vec3::zeros()
    }
}

/// The pairs of one block, in pair order, into a [`BlockSink`]. With `VECTOR` each group of
/// [`LANES`] pairs comes from the AVX2 kernel (the caller checked that the machine has it):
/// the whole force for a spring–dashpot law and for the sintering law, the geometry for any
/// other; the last pairs from the scalar one. With `WIDE` too, a spring–dashpot law's groups
/// of eight come first from the AVX-512 kernel.
#[inline(always)]
fn block_pass_in<
    L: ContactLaw,
    S: Space,
    K: PairSink,
    const COMMIT: bool,
    const VECTOR: bool,
    const WIDE: bool,
>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    sink: K,
) -> PairTally {
    // a local the loop keeps in registers (the parameter's memory is the caller's)
    let mut sink = sink;
    let mut t = PairTally::default();
    let PairSlices {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
    } = slices;
    let n = pairs.len();
    assert!(state.len() == n && force.len() == n && sqrt_reduced_mass.len() == n);
    let mut g = Lanes::default();
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if VECTOR {
        let periodic = inp.space.periodic_box();
        // groups of `$width` pairs through `$call`, a kernel of that width called with the
        // group `$q` and its force vectors `$fv`
        macro_rules! groups {
            ($width:expr, $q:ident, $fv:ident => $call:expr) => {
                let mut $fv = [[0.0; $width]; 3];
                while done + $width <= n {
                    let $q = avx2::Group {
                        pairs: &pairs[done..],
                        state: &mut state[done..],
                        root_m: &sqrt_reduced_mass[done..],
                        force: &mut force[done..],
                    };
                    // SAFETY: the caller checked the kernel's instructions; indices are below
                    // n, and each slice holds the group's pairs from `done`
                    let (touching, ratio) = unsafe { $call };
                    t.contacts += touching as usize;
                    for l in 0..$width {
                        if !COMMIT {
                            t.max_relative_overlap = t.max_relative_overlap.max(ratio[l]);
                        }
                        let (i, j) = (pairs[done + l].0 as usize, pairs[done + l].1 as usize);
                        sink.add(done + l, i, j, Vec3::new($fv[0][l], $fv[1][l], $fv[2][l]));
                    }
                    done += $width;
                }
            };
        }
        let p = avx2::Particles {
            x: inp.x,
            v: inp.v,
            r: inp.r,
            periodic,
        };
        let (sqrt_s, history) = (inp.sqrt_s, inp.history);
        if let Some(law) = inp.law.spring_dashpot() {
            if WIDE {
                groups!(avx512::LANES, q, fv => avx512::spring_dashpot::<COMMIT>(
                    &law, p, sqrt_s, history, q, &mut fv
                ));
            }
            groups!(LANES, q, fv => avx2::spring_dashpot::<COMMIT>(
                &law, p, sqrt_s, history, q, &mut fv
            ));
        } else if let Some(law) = inp.law.sintering() {
            groups!(LANES, q, fv => avx2::sintering::<COMMIT>(
                &law, p, inp.dt, history, q, &mut fv
            ));
        }
    }
    // the other laws, and the last pairs: a group of four from the vector geometry while one
    // is left (with `VECTOR`), else one pair from the scalar geometry
    while done < n {
        let lanes = if cfg!(target_arch = "x86_64") && VECTOR && done + LANES <= n {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the caller checked AVX2; indices are below n
            unsafe {
                let periodic = inp.space.periodic_box();
                avx2::geometry(inp.x, inp.v, inp.r, &pairs[done..], periodic, &mut g);
            }
            LANES
        } else {
            let ij = (pairs[done].0 as usize, pairs[done].1 as usize);
            scalar_geometry(inp.space, inp.x, inp.v, inp.r, ij, &mut g);
            1
        };
        for l in 0..lanes {
            let p = done + l;
            let fv = lane_force::<L, S, COMMIT>(
                inp,
                &g,
                l,
                &mut state[p],
                sqrt_reduced_mass[p],
                &mut force[p],
                &mut t,
            );
            sink.add(p, pairs[p].0 as usize, pairs[p].1 as usize, fv);
        }
        done += lanes;
    }
    t
}

/// [`block_pass_in`] with the AVX2 geometry, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn block_pass_avx2<L: ContactLaw, S: Space, K: PairSink, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    sink: K,
) -> PairTally {
    block_pass_in::<L, S, K, COMMIT, true, false>(inp, slices, sink)
}

/// [`block_pass_in`] with the AVX-512 and AVX2 kernels, compiled for both.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f")]
fn block_pass_avx512<L: ContactLaw, S: Space, K: PairSink, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    sink: K,
) -> PairTally {
    block_pass_in::<L, S, K, COMMIT, true, true>(inp, slices, sink)
}

/// A pass over `slices` with the kernel of `inp`, into `sink`.
fn block_pass<L: ContactLaw, S: Space, K: PairSink, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    sink: K,
) -> PairTally {
    #[cfg(target_arch = "x86_64")]
    match inp.kernel {
        // SAFETY: `pair_forces` keeps a vector kernel only on a machine that has its
        // instructions (`runs_here`)
        PairKernel::Avx512 => {
            return unsafe { block_pass_avx512::<L, S, K, COMMIT>(inp, slices, sink) };
        }
        PairKernel::Avx2 => {
            return unsafe { block_pass_avx2::<L, S, K, COMMIT>(inp, slices, sink) };
        }
        PairKernel::Scalar => {}
    }
    block_pass_in::<L, S, K, COMMIT, false, false>(inp, slices, sink)
}

/// The only block's pass split between two rayon tasks at a row `s`, each pair's force on j
/// kept in `out` by pair and added to the particles in pair order ([`scatter_rows`]). Every
/// particle's force gets the same terms in the same order as in one pass into a
/// [`BlockSink`], so the result is bitwise the same whatever the thread count:
/// - a particle below `s` gets terms only from the rows before `s` (a pair's j is above its
///   row): the first task computes those rows and adds them, all but their pairs with j ≥ s;
/// - a particle from `s` on gets first the terms of those *crossing* pairs (rows before `s`,
///   in row order; rows are sorted by j, so they are each row's last pairs), then those of the
///   rows from `s` on: the second task computes its rows, waits until the first has computed
///   its own (a flag; the first is usually done by then), adds the crossing pairs and then its
///   rows.
///
/// The two tasks write disjoint particles, so the adding runs on both threads. For a single
/// block with more than one thread (`PairBlocks::SPLIT_FROM`), which the blocks cannot share.
fn split_block<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    row_start: &[u32],
    f: &mut [Vec3],
    out: &mut Vec<Vec3>,
    split: &mut SplitRows,
) -> PairTally {
    use std::sync::atomic::{AtomicBool, Ordering};
    let pairs = slices.pairs;
    let n = pairs.len();
    let rows = f.len();
    assert!(row_start.len() == rows + 1 && row_start[rows] as usize == n);
    if out.len() < n {
        out.resize(n, Vec3::zeros());
    }
    let out = &mut out[..n];
    let split_row = split.row;
    assert!(split_row <= rows);
    let mid = row_start[split_row] as usize;
    let (a, b) = slices.split_at(mid);
    let (out_a, out_b) = out.split_at_mut(mid);
    let (f_a, f_b) = f.split_at_mut(split_row);
    // the first task's pair forces, which the second reads once `computed` is set
    let shared_a = SharedForces::over(out_a);
    let computed = AtomicBool::new(false);
    let (crossing_pairs, crossing_to, targets) =
        (&split.crossing, &split.crossing_to, &split.targets);
    let mut sums = std::mem::take(&mut split.sums);
    let shared_sums = SharedForces::over(&mut sums);
    let start = std::time::Instant::now();
    let ((ta, time_a), (tb, time_b)) = rayon::join(
        || {
            // SAFETY: the only writer of the first task's pair forces and of the sums, before
            // `computed`
            let (own, sums) = unsafe { (shared_a.slice_mut(), shared_sums.slice_mut()) };
            let t = block_pass::<L, S, _, COMMIT>(inp, a, PairForces { out: &mut *own });
            SplitRows::sum_crossing(crossing_pairs, crossing_to, own, 0, sums);
            computed.store(true, Ordering::Release);
            let time = start.elapsed();
            // SAFETY: from here on the pair forces are only read, here and by the second task
            let own = unsafe { shared_a.slice() };
            f_a.fill(Vec3::zeros());
            scatter_rows(
                pairs,
                row_start,
                own,
                0,
                0..split_row,
                0,
                f_a,
                LaterBlocks::none(),
            );
            (t, time)
        },
        || {
            let t = block_pass::<L, S, _, COMMIT>(inp, b, PairForces { out: &mut *out_b });
            let time = start.elapsed();
            wait_for(&computed);
            // SAFETY: the first task wrote the sums before setting `computed` (the acquire
            // above sees them) and no longer touches them
            let sums = unsafe { shared_sums.slice() };
            f_b.fill(Vec3::zeros());
            for (&j, &sum) in targets.iter().zip(sums) {
                f_b[j as usize - split_row] += sum;
            }
            scatter_rows(
                pairs,
                row_start,
                out_b,
                mid,
                split_row..rows,
                split_row,
                f_b,
                LaterBlocks::none(),
            );
            (t, time)
        },
    );
    split.sums = sums;
    split.timed(time_a, time_b, pairs, row_start);
    ta.merge(tb)
}

/// Wait until the other task sets `flag` (an acquire load, which sees what it wrote before;
/// [`crate::workers::wait_until`]).
fn wait_for(flag: &std::sync::atomic::AtomicBool) {
    crate::workers::wait_until(|| {
        flag.load(std::sync::atomic::Ordering::Acquire)
            .then_some(())
    });
}

/// Where two threads split the force loop's rows — [`split_block`] a single block,
/// [`owned_halves`] the blocks, the split falling inside one of them — and the crossing pairs:
/// those of the split block's rows before the split with j at or above it and below the
/// block's end, in pair order (built with the blocks, once per rebuild of the list). The split
/// moves towards the share of the pairs at which both tasks finish computing together: the
/// second adds its rows only after the first has computed, and the cost of a pair differs
/// between the two halves of a scene and between the laws. Any split gives the same result;
/// only the time waited depends on it.
#[derive(Debug, Clone)]
pub struct SplitRows {
    /// The first row of the second task.
    pub row: usize,
    /// The crossing pairs, by index, in pair order.
    pub crossing: Vec<u32>,
    /// The particles the crossing pairs reach, each once, in increasing order.
    pub targets: Vec<u32>,
    /// Each crossing pair's particle, as its index in `targets`.
    pub crossing_to: Vec<u32>,
    /// The sum of each target's crossing forces in pair order (scratch of the force loop):
    /// the first task adds them up, the second reads one force a target instead of one a
    /// pair (see [`SplitRows::sum_crossing`]).
    sums: Vec<Vec3>,
    /// Rows per block (the split falls in block `row / size`; its crossing pairs have j below
    /// the block's end).
    pub size: usize,
    /// The pairs of the split block's rows before `row` that cross to a later block (j at or
    /// past the block's end): the first of the block's cross slots.
    pub cross_before: usize,
    /// The runs `(from, to)` of particles from `row` on that have a cross slot written by the
    /// first task (a pair from a row before `row`), in increasing order.
    pub dependent: Vec<(u32, u32)>,
    /// The particles from `row` on with cross slots of rows before `row`, each with the
    /// number of those slots, which come first among its slots (slots are numbered in pair
    /// order), in increasing order: the first task sums those slots of each
    /// (`PairBlocks::sum_first_slots`), so that the second reads one force a particle and
    /// none of the slots (`PairBlocks::add_cross_begun`).
    pub begun: Vec<(u32, u32)>,
    /// The sums of `begun` (scratch of the force loop).
    begun_sums: Vec<Vec3>,
    /// The runs `(from, to)` of particles from `row` on that a row before `row` pairs with (the
    /// first task's ghosts: their positions and velocities are what it needs of the second
    /// task's), in increasing order, at most [`MAX_GHOST_RUNS`] of them.
    /// The second thread updates them first, so that the first can fetch them while the second
    /// still updates the rest (`step::update_owned_halves`).
    pub ghosts: Vec<(u32, u32)>,
    /// The share of the pairs the first task is to compute.
    pub share: f64,
    /// The two tasks' computing times (s) since the share last moved, and the splits timed.
    timed: [f64; 2],
    splits: u32,
    /// Scratch of [`SplitRows::build`]: which particles from `row` on are ghosts.
    marked: Vec<bool>,
    /// Scratch of [`SplitRows::build`]: each particle's index in `targets`, or its count of
    /// `begun` slots.
    target_of: Vec<u32>,
    /// Built for the current list (cleared whenever the blocks are indexed again).
    pub built: bool,
}

/// The most runs of [`SplitRows::ghosts`] (a periodic box cut in two has two faces; the
/// integration keeps their pieces on the stack).
pub const MAX_GHOST_RUNS: usize = 4;

impl Default for SplitRows {
    fn default() -> Self {
        SplitRows {
            row: 0,
            crossing: Vec::new(),
            targets: Vec::new(),
            crossing_to: Vec::new(),
            sums: Vec::new(),
            size: 0,
            cross_before: 0,
            dependent: Vec::new(),
            begun: Vec::new(),
            begun_sums: Vec::new(),
            ghosts: Vec::new(),
            share: 0.5,
            timed: [0.0; 2],
            splits: 0,
            marked: Vec::new(),
            target_of: Vec::new(),
            built: false,
        }
    }
}

impl SplitRows {
    /// Splits timed before the share moves: the sum over many steps, so that a step the host
    /// slowed for one task moves it little.
    const TIMED: u32 = 64;

    /// Split the rows `row_start` (pair p lies in row i when `row_start[i] ≤ p <
    /// row_start[i + 1]`) of `pairs` (keeping the list's room).
    /// The rows come in blocks of `size` (the whole list for a single block).
    pub fn build(&mut self, pairs: &[(u32, u32)], row_start: &[u32], size: usize) {
        self.clear();
        self.built = true;
        let rows = row_start.len().saturating_sub(1);
        self.size = size.clamp(1, rows.max(1));
        if rows == 0 {
            return;
        }
        self.row = self.row_for(pairs.len(), row_start);
        let limit = self.row as u32;
        let lo = self.row / self.size * self.size;
        let hi = (lo + self.size).min(rows) as u32;
        for h in lo..self.row {
            let (a, b) = (row_start[h] as usize, row_start[h + 1] as usize);
            // rows are sorted by j: a row's crossing pairs are its last but those past the
            // block
            if a < b && pairs[b - 1].1 >= limit {
                let from = a + pairs[a..b].partition_point(|q| q.1 < limit);
                let to = from + pairs[from..b].partition_point(|q| q.1 < hi);
                self.crossing.extend(from as u32..to as u32);
                self.cross_before += b - to;
            }
        }
        self.index_targets(pairs, hi as usize);
        if self.size < rows {
            self.mark_ghosts_and_dependent(pairs, row_start);
        }
    }

    /// Whether the split is built and falls inside the `particles` rows (a list without pairs
    /// puts it at the end).
    pub fn falls_inside(&self, particles: usize) -> bool {
        self.built && (1..particles).contains(&self.row)
    }

    /// No split (row 0) until the next [`SplitRows::build`]: the list it was made for is gone.
    /// The share stays.
    pub fn clear(&mut self) {
        self.crossing.clear();
        self.targets.clear();
        self.crossing_to.clear();
        self.dependent.clear();
        self.begun.clear();
        self.ghosts.clear();
        self.row = 0;
        self.cross_before = 0;
        self.built = false;
    }

    /// [`SplitRows::targets`] and [`SplitRows::crossing_to`] of the crossing pairs, whose j lie
    /// in `row..end`.
    fn index_targets(&mut self, pairs: &[(u32, u32)], end: usize) {
        const FREE: u32 = u32::MAX;
        const REACHED: u32 = u32::MAX - 1;
        let s = self.row;
        self.target_of.clear();
        self.target_of.resize(end - s, FREE);
        for &p in &self.crossing {
            self.target_of[pairs[p as usize].1 as usize - s] = REACHED;
        }
        for (k, t) in self.target_of.iter_mut().enumerate() {
            if *t == REACHED {
                *t = self.targets.len() as u32;
                self.targets.push((s + k) as u32);
            }
        }
        let target_of = &self.target_of;
        self.crossing_to.extend(
            self.crossing
                .iter()
                .map(|&p| target_of[pairs[p as usize].1 as usize - s]),
        );
        self.sums.resize(self.targets.len(), Vec3::zeros());
    }

    /// Sum the crossing pairs' forces on each target, in pair order from zero, into `sums`:
    /// `out[p − first]` is pair p's force on j. Each sum is bitwise the one a particle's force
    /// reaches after its crossing terms when it starts from zero and adds them one by one (its
    /// first terms, [`split_block`]), so the second task adds one force a target.
    fn sum_crossing(
        crossing: &[u32],
        crossing_to: &[u32],
        out: &[Vec3],
        first: usize,
        sums: &mut [Vec3],
    ) {
        sums.fill(Vec3::zeros());
        for (&p, &t) in crossing.iter().zip(crossing_to) {
            sums[t as usize] += out[p as usize - first];
        }
    }

    /// [`SplitRows::dependent`]: the particles from the split on with a cross slot of a row
    /// before it (j at or past the end of the row's block and at or past the split), and
    /// [`SplitRows::ghosts`]: those any row before it pairs with, each in runs; runs fewer than
    /// a few particles apart are made one (a particle in a run without a slot of the first
    /// task is only added later than it could be; a ghost run's gaps are fetched for nothing).
    fn mark_ghosts_and_dependent(&mut self, pairs: &[(u32, u32)], row_start: &[u32]) {
        let (rows, s) = (row_start.len() - 1, self.row);
        self.marked.clear();
        self.marked.resize(rows - s, false);
        let begun = &mut self.target_of;
        begun.clear();
        begun.resize(rows - s, 0);
        for h in 0..s {
            let end = ((h / self.size + 1) * self.size).max(s) as u32;
            let (a, b) = (row_start[h] as usize, row_start[h + 1] as usize);
            // most rows reach no particle from the split on (their last pair, the largest j)
            if a == b || (pairs[b - 1].1 as usize) < s {
                continue;
            }
            // rows are sorted by j
            let ghost = a + pairs[a..b].partition_point(|q| (q.1 as usize) < s);
            let from = ghost + pairs[ghost..b].partition_point(|q| q.1 < end);
            for q in &pairs[ghost..b] {
                self.marked[q.1 as usize - s] = true;
            }
            // the dependent pairs: those with a cross slot
            for q in &pairs[from..b] {
                begun[q.1 as usize - s] += 1;
            }
        }
        // the runs of the particles `marked` (increasing)
        fn runs(marked: impl Iterator<Item = usize>, out: &mut Vec<(u32, u32)>) {
            const GAP: usize = 16;
            let mut run: Option<(usize, usize)> = None;
            for k in marked {
                run = match run {
                    Some((first, last)) if k <= last + GAP => Some((first, k)),
                    Some((first, last)) => {
                        out.push((first as u32, last as u32 + 1));
                        Some((k, k))
                    }
                    None => Some((k, k)),
                };
            }
            if let Some((first, last)) = run {
                out.push((first as u32, last as u32 + 1));
            }
        }
        self.begun.extend(
            (self.target_of.iter().enumerate())
                .filter(|c| *c.1 > 0)
                .map(|(k, &c)| ((s + k) as u32, c)),
        );
        self.begun_sums.resize(self.begun.len(), Vec3::zeros());
        runs(self.begun.iter().map(|e| e.0 as usize), &mut self.dependent);
        let ghosts = self.marked.iter().enumerate().filter(|m| *m.1);
        runs(ghosts.map(|(k, _)| s + k), &mut self.ghosts);
        // at most `MAX_GHOST_RUNS`: the closest runs joined
        while self.ghosts.len() > MAX_GHOST_RUNS {
            let k = (1..self.ghosts.len())
                .min_by_key(|&k| self.ghosts[k].0 - self.ghosts[k - 1].1)
                .expect("more than one run");
            self.ghosts[k - 1].1 = self.ghosts[k].1;
            self.ghosts.remove(k);
        }
    }

    /// Count a split of `pairs` whose tasks computed for `a` and `b` (from the start of the
    /// join); every [`SplitRows::TIMED`] splits move the share halfway to where both would
    /// have taken the same time (by each task's time per pair), within 0.2–0.8, and split
    /// again if the row moves.
    pub fn timed(
        &mut self,
        a: std::time::Duration,
        b: std::time::Duration,
        pairs: &[(u32, u32)],
        row_start: &[u32],
    ) {
        self.timed[0] += a.as_secs_f64();
        self.timed[1] += b.as_secs_f64();
        self.splits += 1;
        if self.splits < Self::TIMED {
            return;
        }
        let [ta, tb] = std::mem::take(&mut self.timed);
        self.splits = 0;
        let n = pairs.len();
        let taken = row_start
            .get(self.row)
            .map_or(0.0, |&m| m as f64 / n.max(1) as f64);
        if !(taken > 0.0 && taken < 1.0 && ta > 0.0 && tb > 0.0) {
            return;
        }
        let (per_a, per_b) = (ta / taken, tb / (1.0 - taken));
        let even = per_b / (per_a + per_b);
        self.share = (self.share + 0.5 * (even - self.share)).clamp(0.2, 0.8);
        if self.row_for(n, row_start) != self.row {
            self.build(pairs, row_start, self.size);
        }
    }

    /// The row at which the first task's share of `pairs` pairs ends: the row holding the
    /// pair at that share (`row_start[0] = 0`, so there is one).
    fn row_for(&self, pairs: usize, row_start: &[u32]) -> usize {
        let target = (pairs as f64 * self.share) as usize;
        row_start.partition_point(|&s| (s as usize) <= target) - 1
    }
}

/// Where [`scatter_rows`] puts the forces of the pairs that cross to a later block: j at or
/// past `end` takes the next of `places` in `cross` (see [`BlockSink`]).
struct LaterBlocks<'a> {
    end: usize,
    places: &'a [u32],
    cross: SharedForces,
}

impl LaterBlocks<'_> {
    /// None: a single block, whose pairs all stay in it.
    fn none() -> Self {
        LaterBlocks {
            end: usize::MAX,
            places: &[],
            cross: SharedForces {
                ptr: std::ptr::null_mut(),
                len: 0,
            },
        }
    }
}

/// Add the pair forces of `rows` to the particles, pair by pair in pair order (`f[i] −= F`,
/// `f[j] += F`): `out[p − first]` is pair p's force on j, `f[k − base]` particle k's force,
/// and the pairs whose j lies past `f` (crossing to the particles of the other task of
/// [`split_block`]) are left out of the adding to j; those whose j lies in a later block go to
/// its cross slots (`later`). Each row's `f[i]` is carried in a register through the row, the
/// same subtractions in the same order (the pairs that add to `f[i]` as their j all lie in
/// earlier rows).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scatter_rows(
    pairs: &[(u32, u32)],
    row_start: &[u32],
    out: &[Vec3],
    first: usize,
    rows: std::ops::Range<usize>,
    base: usize,
    f: &mut [Vec3],
    later: LaterBlocks,
) {
    let end = base + f.len();
    let mut next = 0;
    assert!(rows.end < row_start.len() && rows.start >= base && rows.end <= end);
    assert!(
        rows.is_empty()
            || (row_start[rows.start] as usize >= first
                && row_start[rows.end] as usize - first <= out.len()
                && row_start[rows.end] as usize <= pairs.len())
    );
    for i in rows {
        // SAFETY: base ≤ i < rows.end ≤ end; the row's pairs lie within `pairs` and `out`
        // (checked above: rows are increasing); j > i ≥ base, and j < end is checked
        unsafe {
            let (a, b) = (
                *row_start.get_unchecked(i) as usize,
                *row_start.get_unchecked(i + 1) as usize,
            );
            let mut acc = *f.get_unchecked(i - base);
            for p in a..b {
                let fv = *out.get_unchecked(p - first);
                let j = pairs.get_unchecked(p).1 as usize;
                acc -= fv;
                if j < end {
                    *f.get_unchecked_mut(j - base) += fv;
                } else if j >= later.end {
                    let k = later.places[next] as usize;
                    assert!(k < later.cross.len);
                    later.cross.ptr.add(k).write(fv);
                    next += 1;
                }
            }
            *f.get_unchecked_mut(i - base) = acc;
        }
    }
}

/// Two threads, each keeping its particles from step to step: the first the rows before
/// `split.row`, the second those from it on. The block the split falls in is shared as
/// [`split_block`] shares a single block (its first part's pair forces computed first, so the
/// second waits for nothing); the others run whole, each on the thread whose side it lies.
/// Then each thread adds its particles' cross slots: the first's were all written by itself
/// (a pair's j is above its row), the second's partly by the first (`split.dependent`). Those
/// the first wrote come first among a particle's slots, and the first sums them itself
/// (`split.begun`), once written: after its blocks before the split block when its part of
/// that block has no cross pairs (the usual case), else after all its pairs. The second adds
/// its dependent particles last, each from that sum on, and reads none of the first's slots:
/// those lines stay in the first's cache (at 10⁴ particles 1859 slots, 44 kB a step, that far
/// apart cores passed to and fro at about 450 ns a line).
fn owned_halves<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    blocks: &PairBlocks,
    n: usize,
    run: BlockRun,
    row_start: &[u32],
    out: &mut Vec<Vec3>,
    split: &mut SplitRows,
) -> PairTally {
    use std::sync::atomic::{AtomicBool, Ordering};
    let size = blocks.size;
    let count = run.count;
    let s = split.row;
    assert!(s > 0 && s < n && split.size == size && run.first == 0);
    let b = s / size;
    let (lo, hi) = (b * size, ((b + 1) * size).min(n));
    let p_lo = blocks.pair_start[b] as usize;
    let p_s = row_start[s] as usize;
    let p_hi = blocks.pair_start[b + 1] as usize;
    let c_lo = blocks.cross_start[b] as usize;
    let c_s = c_lo + split.cross_before;
    let c_hi = blocks.cross_start[b + 1] as usize;
    let places = run.places;
    assert!(c_s <= c_hi && c_hi <= places.len() && p_lo <= p_s && p_s <= p_hi);
    let pairs = run.slices.pairs;
    let (head, rest) = run.slices.split_at(p_lo);
    let (part_a, rest) = rest.split_at(p_s - p_lo);
    let (part_b, tail) = rest.split_at(p_hi - p_s);
    let (f_a, f_b) = run.f.split_at_mut(s);
    if out.len() < p_hi - p_lo {
        out.resize(p_hi - p_lo, Vec3::zeros());
    }
    let (out_a, out_b) = out[..p_hi - p_lo].split_at_mut(p_s - p_lo);
    let shared_a = SharedForces::over(out_a);
    // the first task's part of the split block computed (and the crossing sums); the sums of
    // the slots it writes for the second task's particles made
    let computed = AtomicBool::new(false);
    let begun_ready = AtomicBool::new(false);
    let cross = run.cross;
    let (crossing_pairs, crossing_to, targets) =
        (&split.crossing, &split.crossing_to, &split.targets);
    let mut sums = std::mem::take(&mut split.sums);
    let shared_sums = SharedForces::over(&mut sums);
    let (dependent, begun) = (&split.dependent, &split.begun);
    let mut begun_sums = std::mem::take(&mut split.begun_sums);
    let shared_begun = SharedForces::over(&mut begun_sums);
    // the first task's sums of the slots it writes for the second's particles
    let sum_begun = || {
        // SAFETY: every slot of `begun` this task writes is written, and the slots are read
        // only (the second task reads none of them); the only writer of the sums, before
        // `begun_ready`
        unsafe { blocks.sum_first_slots(cross, begun, shared_begun.slice_mut()) };
        begun_ready.store(true, Ordering::Release);
    };
    let start = std::time::Instant::now();
    let task_a = || {
        let (f_head, f_pa) = f_a.split_at_mut(lo);
        // SAFETY: the only writer of the first part's pair forces and of the sums, before
        // `computed`
        let (own, sums) = unsafe { (shared_a.slice_mut(), shared_sums.slice_mut()) };
        let mut t = block_pass::<L, S, _, COMMIT>(inp, part_a, PairForces { out: &mut *own });
        SplitRows::sum_crossing(crossing_pairs, crossing_to, own, p_lo, sums);
        computed.store(true, Ordering::Release);
        if b > 0 {
            let head = BlockRun {
                first: 0,
                count: b,
                slices: head,
                f: &mut *f_head,
                places: &places[..c_lo],
                cross,
            };
            t = t.merge(block_runs::<L, S, COMMIT>(inp, blocks, n, head, false));
        }
        // with no cross pairs of the split block's first part (`cross_before`, the usual
        // case), every slot this task writes is written
        if split.cross_before == 0 {
            sum_begun();
        }
        // SAFETY: from here on the first part's pair forces are only read
        let own = unsafe { shared_a.slice() };
        f_pa.fill(Vec3::zeros());
        let later = LaterBlocks {
            end: hi,
            places: &places[c_lo..c_s],
            cross,
        };
        scatter_rows(pairs, row_start, own, p_lo, lo..s, lo, f_pa, later);
        if split.cross_before > 0 {
            sum_begun();
        }
        // SAFETY: the places of particles below s are written by this task's pairs only,
        // all of them done
        unsafe { blocks.add_cross_from(cross, 0, f_a) };
        (t, start.elapsed())
    };
    let task_b = || {
        let (f_pb, f_tail) = f_b.split_at_mut(hi - s);
        let mut t = block_pass::<L, S, _, COMMIT>(inp, part_b, PairForces { out: out_b });
        if b + 1 < count {
            let tail = BlockRun {
                first: b + 1,
                count: count - b - 1,
                slices: tail,
                f: &mut *f_tail,
                places: &places[c_hi..],
                cross,
            };
            t = t.merge(block_runs::<L, S, COMMIT>(inp, blocks, n, tail, false));
        }
        let wait = |flag: &AtomicBool| {
            let from = start.elapsed();
            wait_for(flag);
            start.elapsed() - from
        };
        let mut waited = wait(&computed);
        // SAFETY: the first task wrote the sums before setting `computed` and no longer
        // touches them
        let sums = unsafe { shared_sums.slice() };
        f_pb.fill(Vec3::zeros());
        for (&j, &sum) in targets.iter().zip(sums) {
            f_pb[j as usize - s] += sum;
        }
        let later = LaterBlocks {
            end: hi,
            places: &places[c_s..c_hi],
            cross,
        };
        scatter_rows(pairs, row_start, out_b, p_s, s..hi, s, f_pb, later);
        // the particles whose cross slots this task wrote alone, then, once the first task
        // has summed the slots it wrote, the others
        let mut from = s;
        for &(d0, d1) in dependent {
            let (d0, d1) = (d0 as usize, d1 as usize);
            // SAFETY: no dependent particle in from..d0: every slot written here, done
            unsafe { blocks.add_cross_from(cross, from, &mut f_b[from - s..d0 - s]) };
            from = d1;
        }
        // SAFETY: as above
        unsafe { blocks.add_cross_from(cross, from, &mut f_b[from - s..]) };
        waited += wait(&begun_ready);
        // SAFETY: the first task wrote the sums before `begun_ready` and no longer touches them
        let sums = unsafe { shared_begun.slice() };
        let mut next = 0;
        for &(d0, d1) in dependent {
            let (d0, d1) = (d0 as usize, d1 as usize);
            let k = next + begun[next..].partition_point(|e| (e.0 as usize) < d1);
            // SAFETY: this task's slots are written; those of the first task are the first
            // slots of the particles of `begun`, which it summed
            unsafe {
                blocks.add_cross_begun(
                    cross,
                    d0,
                    &mut f_b[d0 - s..d1 - s],
                    &begun[next..k],
                    &sums[next..k],
                )
            };
            next = k;
        }
        (t, start.elapsed() - waited)
    };
    let ((ta, time_a), (tb, time_b)) = rayon::join(task_a, task_b);
    split.sums = sums;
    split.begun_sums = begun_sums;
    split.timed(time_a, time_b, pairs, row_start);
    ta.merge(tb)
}

/// Run the blocks of `run`, halving it into two `rayon::join` tasks while `parallel`.
fn block_runs<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    blocks: &PairBlocks,
    n: usize,
    run: BlockRun,
    parallel: bool,
) -> PairTally {
    let size = blocks.size;
    if run.count == 1 {
        let BlockRun {
            first,
            slices,
            f,
            places,
            cross,
            ..
        } = run;
        f.fill(Vec3::zeros());
        let base = first * size;
        let sink = BlockSink {
            f,
            places,
            cross,
            next_cross: 0,
            base,
            end: (base + size).min(n),
        };
        return block_pass::<L, S, _, COMMIT>(inp, slices, sink);
    }
    // the halves as even in pairs as whole blocks allow (the first block of a periodic box holds
    // the pairs across the box's wrap as well), at least one block each
    let (start, stop) = (
        blocks.pair_start[run.first],
        blocks.pair_start[run.first + run.count],
    );
    let target = start + (stop - start) / 2;
    let ends = &blocks.pair_start[run.first + 1..run.first + run.count];
    // after k blocks the first half ends at or before the target, after k + 1 beyond it
    let k = ends.partition_point(|&e| e <= target);
    let half = if k == 0 {
        1
    } else if k == ends.len() || target - ends[k - 1] <= ends[k] - target {
        k
    } else {
        k + 1
    };
    let mid = run.first + half;
    let p0 = blocks.pair_start[run.first] as usize;
    let (pm, c0, cm) = (
        blocks.pair_start[mid] as usize - p0,
        blocks.cross_start[run.first] as usize,
        blocks.cross_start[mid] as usize,
    );
    let (slices_a, slices_b) = run.slices.split_at(pm);
    let (f_a, f_b) = run.f.split_at_mut(half * size);
    let (places_a, places_b) = run.places.split_at(cm - c0);
    let a = BlockRun {
        first: run.first,
        count: half,
        slices: slices_a,
        f: f_a,
        places: places_a,
        cross: run.cross,
    };
    let b = BlockRun {
        first: mid,
        count: run.count - half,
        slices: slices_b,
        f: f_b,
        places: places_b,
        cross: run.cross,
    };
    let (ta, tb) = if parallel {
        rayon::join(
            || block_runs::<L, S, COMMIT>(inp, blocks, n, a, true),
            || block_runs::<L, S, COMMIT>(inp, blocks, n, b, true),
        )
    } else {
        (
            block_runs::<L, S, COMMIT>(inp, blocks, n, a, false),
            block_runs::<L, S, COMMIT>(inp, blocks, n, b, false),
        )
    };
    ta.merge(tb)
}

/// Particle–particle forces of every candidate pair, written into `f` (its previous contents
/// are replaced: each block zeroes its particles' forces before its pass).
///
/// The particles are cut into the fixed blocks of [`PairBlocks`] (their size depends on the
/// particle count only). Each block's rows of pairs are one task, in parallel with more than
/// one rayon thread; then every particle adds, in slot order, the forces of its pairs with
/// earlier blocks. Every particle's sum has the same terms in the same order for any number of
/// threads, so the result is bitwise the same. With `defer_cross` that last pass is left to
/// whoever calls [`PairBlocks::add_pending`] (the integration, which visits the particles
/// anyway: one parallel pass a step less).
#[inline(never)]
pub fn pair_forces<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    contacts: &mut ContactList,
    step: &PairStep,
) -> PairTally {
    let n = bodies.x.len();
    assert!(
        contacts.built_for == n && bodies.v.len() == n && bodies.r.len() == n && f.len() == n,
        "the contact list and the solver view disagree on the particle count"
    );
    if n == 0 {
        return PairTally::default();
    }
    if contacts.blocks.built_for != Some(n) {
        // with two threads that own halves of the blocks, their split is made alongside
        contacts.index_blocks(n, crate::workers::owns_halves(step.threads, n));
    }
    let inp = PairInput {
        law,
        space,
        x: &bodies.x,
        v: &bodies.v,
        r: &bodies.r,
        sqrt_s: step.mass_scaling.sqrt(),
        dt: step.dt,
        history: step.history,
        // a kernel is used only on a machine that has its instructions (`block_pass` relies on
        // it)
        kernel: if step.kernel.runs_here() {
            step.kernel
        } else {
            PairKernel::Scalar
        },
    };
    let defer_cross = step.defer_cross;
    let ContactList {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
        blocks,
        row_start,
        ..
    } = contacts;
    let mut cross = std::mem::take(&mut blocks.cross_force);
    let count = blocks.pair_start.len() - 1;
    let parallel = step.threads > 1 && count > 1;
    let slices = PairSlices {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
    };
    if count == 1 && crate::workers::shares_one_block(step.threads, n) {
        if !blocks.split.built {
            blocks.split.build(slices.pairs, row_start, n);
        }
        blocks.cross_force = cross;
        let mut out = std::mem::take(&mut blocks.pair_force);
        let tally =
            split_block::<L, S, COMMIT>(&inp, slices, row_start, f, &mut out, &mut blocks.split);
        blocks.pair_force = out;
        blocks.pending = false;
        return tally;
    }
    let run = BlockRun {
        first: 0,
        count,
        slices,
        f,
        places: &blocks.slot_place,
        cross: SharedForces::over(&mut cross),
    };
    let owned = parallel && crate::workers::owns_halves(step.threads, n);
    if owned && !blocks.split.built {
        blocks.split.build(run.slices.pairs, row_start, blocks.size);
    }
    if owned && blocks.split.falls_inside(n) {
        let mut out = std::mem::take(&mut blocks.pair_force);
        let mut split = std::mem::take(&mut blocks.split);
        let t = owned_halves::<L, S, COMMIT>(&inp, blocks, n, run, row_start, &mut out, &mut split);
        blocks.pair_force = out;
        blocks.split = split;
        blocks.cross_force = cross;
        blocks.pending = false;
        return t;
    }
    let tally = block_runs::<L, S, COMMIT>(&inp, blocks, n, run, parallel);
    blocks.cross_force = cross;
    let has_cross = !blocks.cross_force.is_empty();
    blocks.pending = defer_cross && has_cross;
    if has_cross && !defer_cross {
        // the cross pairs, per particle in slot order (a single block has none: no pass); the
        // tasks that wrote them have joined
        let add = |(b, chunk): (usize, &mut [Vec3])| blocks.add_cross(b * blocks.size, chunk);
        if parallel {
            use rayon::prelude::*;
            f.par_chunks_mut(blocks.size).enumerate().for_each(add);
        } else {
            f.chunks_mut(blocks.size).enumerate().for_each(add);
        }
    }
    tally
}
