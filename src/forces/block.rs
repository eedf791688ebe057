//! One block's pass over its rows of pairs: the geometry four pairs at a time (or one), the
//! law, the forces added or kept for later blocks; and the run of blocks on any number of
//! threads.

use super::*;
use crate::contact::{ContactLaw, ContactState, PairGeometry};
use crate::math::Vec3;
use crate::neighbour::PairBlocks;
use crate::neighbour::Space;

/// Geometry of [`LANES`] consecutive candidate pairs, one array per quantity: the unit normal
/// from i to j, the overlap `r_i + r_j − d`, the approach rate and the radii; `within[l]` is
/// all ones when pair l touches, else 0 (and then the lane's other values are stale: they are
/// read only under the mask).
#[derive(Debug, Default, Clone, Copy)]
#[repr(C, align(32))]
pub(super) struct Lanes {
    pub(super) n: [[f64; LANES]; 3],
    pub(super) overlap: [f64; LANES],
    pub(super) rate: [f64; LANES],
    pub(super) ri: [f64; LANES],
    pub(super) rj: [f64; LANES],
    pub(super) within: [u64; LANES],
}

/// `x` where `mask` is all ones, +0 where it is 0 (a select without a branch).
#[inline(always)]
pub(super) fn masked(x: f64, mask: u64) -> f64 {
    f64::from_bits(x.to_bits() & mask)
}

/// Pairs per group of the vector kernel.
pub(super) const LANES: usize = 4;

/// Geometry of one candidate pair into lane 0 of `g` (`within` is 0 when apart, and then
/// nothing else is computed).
#[inline(always)]
pub(super) fn scalar_geometry<S: Space>(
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
pub(super) struct PairInput<'a, L, S> {
    pub(super) law: &'a L,
    pub(super) space: &'a S,
    pub(super) x: &'a [Vec3],
    pub(super) v: &'a [Vec3],
    pub(super) r: &'a [f64],
    pub(super) sqrt_s: f64,
    pub(super) dt: f64,
    pub(super) kernel: PairKernel,
    pub(super) history: bool,
}

/// The slices of a run of consecutive blocks `first..first + count`.
pub(super) struct BlockRun<'a> {
    pub(super) first: usize,
    pub(super) count: usize,
    pub(super) slices: PairSlices<'a>,
    pub(super) f: &'a mut [Vec3],
    /// Where the run's cross pairs go, in pair order (see [`PairBlocks::slot_place`]).
    pub(super) places: &'a [u32],
    pub(super) cross: SharedForces,
}

/// The pair arrays of one pass: a block's rows, or a part of them.
pub(super) struct PairSlices<'a> {
    pub(super) pairs: &'a [(u32, u32)],
    pub(super) state: &'a mut [ContactState],
    pub(super) force: &'a mut [f64],
    pub(super) sqrt_reduced_mass: &'a [f64],
}

impl<'a> PairSlices<'a> {
    /// The pairs before `mid`, and those from `mid` on.
    pub(super) fn split_at(self, mid: usize) -> (PairSlices<'a>, PairSlices<'a>) {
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
    pub(super) fn over(v: &mut [Vec3]) -> Self {
        SharedForces {
            ptr: v.as_mut_ptr(),
            len: v.len(),
        }
    }

    /// # Safety
    /// No other access while the slice lives.
    #[allow(clippy::mut_from_ref)]
    pub(super) unsafe fn slice_mut(&self) -> &mut [Vec3] {
        // SAFETY: as the caller guarantees; ptr and len come from one live slice
        unsafe { std::slice::from_raw_parts_mut(self.ptr, self.len) }
    }

    /// # Safety
    /// No writer while the slice lives.
    pub(super) unsafe fn slice(&self) -> &[Vec3] {
        // SAFETY: as the caller guarantees
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

/// Where a pass's pair forces go, pair by pair in pair order.
pub(super) trait PairSink {
    /// The force `fv` on j of the pass's pair `p`, `(i, j)`.
    fn add(&mut self, p: usize, i: usize, j: usize, fv: Vec3);
}

/// Where one block's pair forces go: `f[i] −= F`, and `f[j] += F` when j is in the block, else
/// F goes to the place of the pair's cross slot (the next slot, in pair order).
pub(super) struct BlockSink<'a> {
    pub(super) f: &'a mut [Vec3],
    pub(super) places: &'a [u32],
    pub(super) cross: SharedForces,
    pub(super) next_cross: usize,
    pub(super) base: usize,
    pub(super) end: usize,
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
pub(super) struct PairForces<'a> {
    pub(super) out: &'a mut [Vec3],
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
pub(super) fn lane_force<L: ContactLaw, S, const COMMIT: bool>(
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
pub(super) fn block_pass_in<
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
pub(super) fn block_pass_avx2<L: ContactLaw, S: Space, K: PairSink, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    sink: K,
) -> PairTally {
    block_pass_in::<L, S, K, COMMIT, true, false>(inp, slices, sink)
}

/// [`block_pass_in`] with the AVX-512 and AVX2 kernels, compiled for both.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f")]
pub(super) fn block_pass_avx512<L: ContactLaw, S: Space, K: PairSink, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    sink: K,
) -> PairTally {
    block_pass_in::<L, S, K, COMMIT, true, true>(inp, slices, sink)
}

/// A pass over `slices` with the kernel of `inp`, into `sink`.
pub(super) fn block_pass<L: ContactLaw, S: Space, K: PairSink, const COMMIT: bool>(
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
        // SAFETY: as above, AVX2 is kept only where the machine has it
        PairKernel::Avx2 => {
            return unsafe { block_pass_avx2::<L, S, K, COMMIT>(inp, slices, sink) };
        }
        PairKernel::Scalar => {}
    }
    block_pass_in::<L, S, K, COMMIT, false, false>(inp, slices, sink)
}

/// Run the blocks of `run`, halving it into two `rayon::join` tasks while `parallel`.
pub(super) fn block_runs<L: ContactLaw, S: Space, const COMMIT: bool>(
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
