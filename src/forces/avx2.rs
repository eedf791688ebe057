//! The pair loop four pairs at a time with AVX2 (x86-64, detected at run time): the geometry,
//! and for a spring–dashpot law and for the sintering law the forces and the history too.
//!
//! Every lane performs exactly the floating-point operations of the scalar path
//! (`scalar_geometry`, then the law through `lane_force`) in the same order — a difference, a minimum image by comparison, a sum of
//! squares, a square root, one division, products — and IEEE square root and division are
//! correctly rounded in any vector width. No multiply–add is fused (FMA is not enabled), so the
//! results are bitwise those of the scalar path (test `vector_and_scalar_pair_loops_agree_bitwise`).
//! The sintering law's one transcendental is `math::expm1_avx2`, the scalar law's
//! `math::expm1` lane by lane.
//!
//! The functions here carry no `target_feature` of their own: they are inlined into the pair
//! loop's AVX2 instance (`block_pass_avx2`), so that the loop, the law and the scatter of
//! forces are one function compiled for AVX2, and must only be called from there.

use super::Lanes;
use crate::contact::sintering::Sintering;
use crate::contact::{ContactState, SpringDashpot};
use crate::math::Vec3;
use std::arch::x86_64::*;

// the pairs are read as eight consecutive u32, (i, j) each
const _: () = assert!(
    std::mem::size_of::<(u32, u32)>() == 8
        && std::mem::offset_of!((u32, u32), 0) == 0
        && std::mem::offset_of!((u32, u32), 1) == 4
);

/// The first and second indices of the pairs `pairs[..L]`.
///
/// # Safety
/// `pairs` holds at least `L` pairs.
#[inline(always)]
pub(super) unsafe fn indices<const L: usize>(pairs: &[(u32, u32)]) -> ([usize; L], [usize; L]) {
    let (mut i, mut j) = ([0; L], [0; L]);
    for l in 0..L {
        // SAFETY: as the caller guarantees
        let (a, b) = unsafe { *pairs.get_unchecked(l) };
        (i[l], j[l]) = (a as usize, b as usize);
    }
    (i, j)
}

/// The vector `p[k]` as a row (x, y, z, 0): a masked load, which reads nothing past the third
/// component (so the last particle's row cannot fault).
///
/// # Safety
/// Called from a function compiled for AVX; `p[k]` is in bounds.
#[inline(always)]
pub(super) unsafe fn row(p: *const Vec3, k: usize) -> __m256d {
    // SAFETY: as the caller guarantees
    unsafe { _mm256_maskload_pd(p.add(k) as *const f64, _mm256_setr_epi64x(-1, -1, -1, 0)) }
}

/// The rows `a[ia[l]] − b[ib[l]]` of four lanes: the components' differences, each the scalar
/// path's subtraction. Two loads a pair and a transpose replace six element gathers, which
/// made this kernel twice as slow as the scalar one on a host whose gathers are slow (the
/// gather-data-sampling mitigation).
///
/// # Safety
/// As [`row`], for every index.
#[inline(always)]
unsafe fn rows4(a: *const Vec3, ia: [usize; 4], b: *const Vec3, ib: [usize; 4]) -> [__m256d; 4] {
    // SAFETY: as the caller guarantees
    unsafe {
        [
            _mm256_sub_pd(row(a, ia[0]), row(b, ib[0])),
            _mm256_sub_pd(row(a, ia[1]), row(b, ib[1])),
            _mm256_sub_pd(row(a, ia[2]), row(b, ib[2])),
            _mm256_sub_pd(row(a, ia[3]), row(b, ib[3])),
        ]
    }
}

/// Rows (x, y, z, ·) of four lanes → the x, y and z of the four lanes.
///
/// # Safety
/// Called from a function compiled for AVX.
#[inline(always)]
unsafe fn transpose3(r: [__m256d; 4]) -> [__m256d; 3] {
    // SAFETY: register shuffles
    unsafe {
        let t0 = _mm256_unpacklo_pd(r[0], r[1]); // x0 x1 z0 z1
        let t1 = _mm256_unpackhi_pd(r[0], r[1]); // y0 y1 · ·
        let t2 = _mm256_unpacklo_pd(r[2], r[3]); // x2 x3 z2 z3
        let t3 = _mm256_unpackhi_pd(r[2], r[3]); // y2 y3 · ·
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
        ]
    }
}

/// Geometry of four pairs in registers (see [`super::Lanes`] for the quantities).
struct Geometry4 {
    n: [__m256d; 3],
    overlap: __m256d,
    rate: __m256d,
    ri: __m256d,
    rj: __m256d,
    within: __m256d,
}

/// Geometry of the four pairs `pairs[..4]`, every lane evaluated without a branch. `periodic`
/// is the box `(size, half size)` of a periodic space (minimum image), `None` for free space.
///
/// # Safety
/// Called from a function compiled for AVX2 on a machine that has it; `pairs` holds at least
/// four pairs whose indices are below `x.len()`, `v.len()` and `r.len()`.
#[inline(always)]
unsafe fn geometry4(
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    pairs: &[(u32, u32)],
    periodic: Option<(Vec3, Vec3)>,
) -> Geometry4 {
    debug_assert!(pairs.len() >= 4);
    // SAFETY: the caller guarantees AVX2 and in-range indices; the loads read 4 pairs
    unsafe {
        let (i, j) = indices::<4>(pairs);
        let (xp, vp) = (x.as_ptr(), v.as_ptr());
        // x_j − x_i and v_i − v_j pair by pair in rows (x, y, z, 0), then by components
        let mut d = transpose3(rows4(xp, j, xp, i));
        if let Some((size, half)) = periodic {
            for (k, dk) in d.iter_mut().enumerate() {
                // x > h ? x − L : (x < −h ? x + L : x), as `PeriodicSpace::image`
                let l = _mm256_set1_pd(size[k]);
                let gt = _mm256_cmp_pd::<_CMP_GT_OQ>(*dk, _mm256_set1_pd(half[k]));
                let lt = _mm256_cmp_pd::<_CMP_LT_OQ>(*dk, _mm256_set1_pd(-half[k]));
                let t = _mm256_blendv_pd(*dk, _mm256_add_pd(*dk, l), lt);
                *dk = _mm256_blendv_pd(t, _mm256_sub_pd(*dk, l), gt);
            }
        }
        let w = transpose3(rows4(vp, i, vp, j));
        let rp = r.as_ptr();
        let ri = _mm256_setr_pd(*rp.add(i[0]), *rp.add(i[1]), *rp.add(i[2]), *rp.add(i[3]));
        let rj = _mm256_setr_pd(*rp.add(j[0]), *rp.add(j[1]), *rp.add(j[2]), *rp.add(j[3]));
        let sum = _mm256_add_pd(ri, rj);
        let dist2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
            _mm256_mul_pd(d[2], d[2]),
        );
        // not (dist² ≥ (r_i + r_j)²), true for NaN as in the scalar test
        let within = _mm256_cmp_pd::<_CMP_NGE_UQ>(dist2, _mm256_mul_pd(sum, sum));
        let dist = _mm256_sqrt_pd(dist2);
        let inv = _mm256_div_pd(_mm256_set1_pd(1.0), dist);
        let n = [
            _mm256_mul_pd(d[0], inv),
            _mm256_mul_pd(d[1], inv),
            _mm256_mul_pd(d[2], inv),
        ];
        let rate = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(w[0], n[0]), _mm256_mul_pd(w[1], n[1])),
            _mm256_mul_pd(w[2], n[2]),
        );
        Geometry4 {
            n,
            overlap: _mm256_sub_pd(sum, dist),
            rate,
            ri,
            rj,
            within,
        }
    }
}

/// Geometry of the four pairs `pairs[..4]` into `out`.
///
/// # Safety
/// As [`geometry4`].
#[inline(always)]
pub(super) unsafe fn geometry(
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    pairs: &[(u32, u32)],
    periodic: Option<(Vec3, Vec3)>,
    out: &mut Lanes,
) {
    // SAFETY: as the caller guarantees
    unsafe {
        let g = geometry4(x, v, r, pairs, periodic);
        for k in 0..3 {
            _mm256_storeu_pd(out.n[k].as_mut_ptr(), g.n[k]);
        }
        _mm256_storeu_pd(out.overlap.as_mut_ptr(), g.overlap);
        _mm256_storeu_pd(out.rate.as_mut_ptr(), g.rate);
        _mm256_storeu_pd(out.ri.as_mut_ptr(), g.ri);
        _mm256_storeu_pd(out.rj.as_mut_ptr(), g.rj);
        _mm256_storeu_si256(
            out.within.as_mut_ptr() as *mut __m256i,
            _mm256_castpd_si256(g.within),
        );
    }
}

/// The particles a group of pairs reads (indexed by the pairs), and the space: `periodic` as
/// in [`geometry4`].
#[derive(Clone, Copy)]
pub(super) struct Particles<'a> {
    pub x: &'a [Vec3],
    pub v: &'a [Vec3],
    pub r: &'a [f64],
    pub periodic: Option<(Vec3, Vec3)>,
}

/// The slices of a group of consecutive pairs (four here, eight in `avx512.rs`) that a
/// `spring_dashpot` kernel reads and writes.
pub(super) struct Group<'a> {
    pub pairs: &'a [(u32, u32)],
    pub state: &'a mut [ContactState],
    pub root_m: &'a [f64],
    pub force: &'a mut [f64],
}

/// The history of four contacts in registers: previous overlap, permanent overlap, and the
/// "bonded" and "touching" flags as all-ones lanes; the default state (all zero) without
/// `history`. A kernel that does not read a quantity leaves its loads to be dropped.
struct History4 {
    prev: __m256d,
    rest: __m256d,
    bonded: __m256d,
    touching: __m256d,
}

/// [`History4`] of `s[..4]`.
///
/// # Safety
/// Called from a function compiled for AVX; `s` holds at least four contacts.
#[inline(always)]
unsafe fn history4(s: &[ContactState], history: bool) -> History4 {
    // SAFETY: register set-ups, AVX as the caller guarantees
    unsafe {
        if !history {
            let zero = _mm256_setzero_pd();
            return History4 {
                prev: zero,
                rest: zero,
                bonded: zero,
                touching: zero,
            };
        }
        let flag = |f: [bool; 4]| {
            _mm256_castsi256_pd(_mm256_setr_epi64x(
                -(f[0] as i64),
                -(f[1] as i64),
                -(f[2] as i64),
                -(f[3] as i64),
            ))
        };
        History4 {
            prev: _mm256_setr_pd(
                s[0].prev_overlap,
                s[1].prev_overlap,
                s[2].prev_overlap,
                s[3].prev_overlap,
            ),
            rest: _mm256_setr_pd(
                s[0].rest_overlap,
                s[1].rest_overlap,
                s[2].rest_overlap,
                s[3].rest_overlap,
            ),
            bonded: flag([s[0].bonded, s[1].bonded, s[2].bonded, s[3].bonded]),
            touching: flag([s[0].touching, s[1].touching, s[2].touching, s[3].touching]),
        }
    }
}

/// Forces of four pairs under a [`SpringDashpot`] law, the law's arithmetic of
/// `KelvinVoigt::normal_force` lane by lane: `F = k (u − u₀)` for a bond, else
/// `max(k (u − u₀) + (c₀ (√m* √S)) u̇, 0)`; zero for a pair apart. Writes, when evaluating,
/// each pair's force (a committing step's pair forces are read by nothing); when committing
/// with `history`, each pair's history (`prev_overlap = u`, `touching`; the default state
/// when apart; without `history` the state is neither read nor written); and the force
/// vectors on j into `fv` (component k of lane l in `fv[k][l]`). Returns the number of
/// touching pairs and, when evaluating, each lane's overlap over the smaller radius (0 when
/// apart).
///
/// # Safety
/// As [`geometry4`]; every slice of `q` holds at least four pairs.
#[inline(always)]
pub(super) unsafe fn spring_dashpot<const COMMIT: bool>(
    law: &SpringDashpot,
    p: Particles,
    sqrt_s: f64,
    history: bool,
    q: Group,
    fv: &mut [[f64; 4]; 3],
) -> (u32, [f64; 4]) {
    debug_assert!(q.state.len() >= 4 && q.root_m.len() >= 4 && q.force.len() >= 4);
    // SAFETY: as the caller guarantees
    unsafe {
        let g = geometry4(p.x, p.v, p.r, q.pairs, p.periodic);
        let s = q.state;
        // without the history every contact is in the default state: no permanent overlap,
        // no bond
        let History4 { rest, bonded, .. } = history4(s, history);
        let elastic = _mm256_mul_pd(
            _mm256_set1_pd(law.stiffness),
            _mm256_sub_pd(g.overlap, rest),
        );
        let srm = _mm256_mul_pd(_mm256_loadu_pd(q.root_m.as_ptr()), _mm256_set1_pd(sqrt_s));
        let c = _mm256_mul_pd(_mm256_set1_pd(law.damping_per_root_mass), srm);
        // max(x, 0) returns 0 for a NaN x, as `f64::max` does
        let viscous = _mm256_max_pd(
            _mm256_add_pd(elastic, _mm256_mul_pd(c, g.rate)),
            _mm256_setzero_pd(),
        );
        let fn_ = _mm256_and_pd(_mm256_blendv_pd(viscous, elastic, bonded), g.within);
        if !COMMIT {
            _mm256_storeu_pd(q.force.as_mut_ptr(), fn_);
        }
        for (out, nk) in fv.iter_mut().zip(g.n) {
            let nk = _mm256_and_pd(nk, g.within);
            _mm256_storeu_pd(out.as_mut_ptr(), _mm256_mul_pd(nk, fn_));
        }
        let bits = _mm256_movemask_pd(g.within) as u32;
        let mut ratio = [0.0; 4];
        if COMMIT && history {
            let mut prev = [0.0; 4];
            let mut kept = [0.0; 4];
            _mm256_storeu_pd(prev.as_mut_ptr(), _mm256_and_pd(g.overlap, g.within));
            _mm256_storeu_pd(kept.as_mut_ptr(), _mm256_and_pd(rest, g.within));
            for l in 0..4 {
                let within = bits & (1 << l) != 0;
                s[l] = ContactState {
                    prev_overlap: prev[l],
                    rest_overlap: kept[l],
                    bonded: within & s[l].bonded,
                    touching: within,
                };
            }
        }
        if !COMMIT {
            let ov = _mm256_div_pd(g.overlap, _mm256_min_pd(g.ri, g.rj));
            _mm256_storeu_pd(ratio.as_mut_ptr(), _mm256_and_pd(ov, g.within));
        }
        (bits.count_ones(), ratio)
    }
}

/// Forces of four pairs under the [`Sintering`] law (eq. 11–18), lane by lane the arithmetic
/// of `Sintering::normal_force` as the scalar pair loop calls it (`lane_force`): an elastic
/// bond `k (u − u₀)`, else the Maxwell spring advanced over `dt` (the exact update through
/// [`crate::math::expm1_avx2`], the scalar law's `expm1` lane by lane) less the driving force
/// of the neck; zero for a pair apart. Writes, when evaluating, each pair's force; when
/// committing with `history`, each pair's history as the law does (a pair apart loses its
/// neck); and the force vectors on j into `fv`. Returns the number of touching pairs and,
/// when evaluating, each lane's overlap over the smaller radius (0 when apart).
///
/// # Safety
/// As [`geometry4`]; every slice of `q` holds at least four pairs.
#[inline(always)]
pub(super) unsafe fn sintering<const COMMIT: bool>(
    law: &Sintering,
    p: Particles,
    dt: f64,
    history: bool,
    q: Group,
    fv: &mut [[f64; 4]; 3],
) -> (u32, [f64; 4]) {
    debug_assert!(q.state.len() >= 4 && q.force.len() >= 4);
    // SAFETY: as the caller guarantees
    unsafe {
        let g = geometry4(p.x, p.v, p.r, q.pairs, p.periodic);
        let s = q.state;
        let set = _mm256_set1_pd;
        let zero = _mm256_setzero_pd();
        let History4 {
            prev: prev_in,
            rest,
            bonded,
            touching,
        } = history4(s, history);
        let u = g.overlap;
        let k = set(law.stiffness);
        let r_star = _mm256_div_pd(_mm256_mul_pd(g.ri, g.rj), _mm256_add_pd(g.ri, g.rj));
        let r_min = _mm256_min_pd(g.ri, g.rj);
        let bond = _mm256_mul_pd(k, _mm256_sub_pd(u, rest));
        // a contact new in this step starts as a neck of its current overlap
        let prev = _mm256_blendv_pd(u, prev_in, touching);
        // the neck: √(4 R* max(u, 0)), floored at a_min, capped at a_eq (max_pd gives its
        // second operand for a NaN u, as f64::max gives the other)
        let raw = _mm256_sqrt_pd(_mm256_mul_pd(
            _mm256_mul_pd(set(4.0), r_star),
            _mm256_max_pd(u, zero),
        ));
        let floor = _mm256_mul_pd(set(law.min_neck_fraction), r_star);
        let a_eq = _mm256_mul_pd(r_min, set(law.sin_half));
        let neck = _mm256_min_pd(_mm256_max_pd(raw, floor), a_eq);
        let a2 = _mm256_mul_pd(neck, neck);
        let eta = _mm256_mul_pd(_mm256_mul_pd(a2, a2), set(law.eta_per_a4));
        let spring_before = _mm256_mul_pd(k, _mm256_sub_pd(prev, rest));
        let du = _mm256_sub_pd(u, prev);
        let elastic = _mm256_add_pd(spring_before, _mm256_mul_pd(k, du));
        let negate = |a: __m256d| _mm256_xor_pd(a, set(-0.0));
        let spring = if dt > 0.0 {
            // the exact Maxwell update (eq. 15) where η is finite
            let finite =
                _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(set(-0.0), eta), set(f64::INFINITY));
            let em1 =
                crate::math::expm1_avx2(negate(_mm256_div_pd(_mm256_mul_pd(set(dt), k), eta)));
            let decay = _mm256_add_pd(set(1.0), em1);
            let flow = _mm256_mul_pd(_mm256_mul_pd(eta, _mm256_div_pd(du, set(dt))), negate(em1));
            let maxwell = _mm256_add_pd(_mm256_mul_pd(spring_before, decay), flow);
            _mm256_blendv_pd(elastic, maxwell, finite)
        } else {
            elastic
        };
        // the driving force of the neck (eq. 16) with r = 2 R*
        let drive = _mm256_mul_pd(
            set(law.pi_gamma),
            _mm256_add_pd(
                _mm256_mul_pd(_mm256_mul_pd(set(8.0), r_star), set(law.one_minus_cos_half)),
                _mm256_mul_pd(neck, set(law.sin_half)),
            ),
        );
        let total = _mm256_sub_pd(spring, drive);
        let force = _mm256_blendv_pd(total, bond, bonded);
        if !COMMIT {
            _mm256_storeu_pd(q.force.as_mut_ptr(), _mm256_and_pd(force, g.within));
        }
        for (out, nk) in fv.iter_mut().zip(g.n) {
            _mm256_storeu_pd(
                out.as_mut_ptr(),
                _mm256_and_pd(_mm256_mul_pd(nk, force), g.within),
            );
        }
        let bits = _mm256_movemask_pd(g.within) as u32;
        let mut ratio = [0.0; 4];
        if COMMIT && history {
            // the permanent overlap a step leaves: u − F_e / k, or at the equilibrium neck
            // u − F / k (the bond's force continuous)
            let eq = _mm256_cmp_pd::<_CMP_GE_OQ>(neck, a_eq);
            // one division: each lane divides the force it keeps, the same bits as dividing
            // both and choosing after
            let kept = _mm256_sub_pd(u, _mm256_div_pd(_mm256_blendv_pd(spring, total, eq), k));
            let (mut now, mut rest_after) = ([0.0; 4], [0.0; 4]);
            _mm256_storeu_pd(now.as_mut_ptr(), u);
            _mm256_storeu_pd(rest_after.as_mut_ptr(), kept);
            let equilibrium = _mm256_movemask_pd(eq) as u32;
            for l in 0..4 {
                let c = &mut s[l];
                if bits & (1 << l) != 0 {
                    c.prev_overlap = now[l];
                    if !c.bonded {
                        c.rest_overlap = rest_after[l];
                        c.touching = true;
                        c.bonded = equilibrium & (1 << l) != 0;
                    }
                } else if c.touching {
                    *c = ContactState::default();
                }
            }
        }
        if !COMMIT {
            let ov = _mm256_div_pd(u, r_min);
            _mm256_storeu_pd(ratio.as_mut_ptr(), _mm256_and_pd(ov, g.within));
        }
        (bits.count_ones(), ratio)
    }
}
