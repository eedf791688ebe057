//! The spring–dashpot pair loop eight pairs at a time with AVX-512 (x86-64, detected at run
//! time): the same lane arithmetic as `avx2.rs` in registers twice as wide, with the pairs'
//! "touching" and "bonded" flags in mask registers.
//!
//! Every lane performs exactly the floating-point operations of the scalar path in the same
//! order (see `avx2.rs`); a select by a mask register is the same bits as the AVX2 blend, and a
//! zero-masked move the same as the AND with the lane mask (+0 where the mask is clear). No
//! multiply–add is fused, so the results are bitwise those of the scalar and AVX2 kernels
//! (test `vector_and_scalar_pair_loops_agree_bitwise`).
//!
//! The functions here carry no `target_feature` of their own: they are inlined into the pair
//! loop's AVX-512 instance (`block_pass_avx512`) and must only be called from there.

use super::avx2::{Group, Particles, indices, row};
use crate::contact::{ContactState, SpringDashpot};
use crate::math::Vec3;
use std::arch::x86_64::*;

/// Pairs per group.
pub(super) const LANES: usize = 8;

/// The rows `a[ia[l]] − b[ib[l]]` (x, y, z, 0) of eight lanes, lane l and lane l + 4 in the
/// low and high halves of register l (see `avx2::rows4`).
///
/// # Safety
/// As `avx2::row`, for every index.
#[inline(always)]
unsafe fn rows8(
    a: *const Vec3,
    ia: [usize; LANES],
    b: *const Vec3,
    ib: [usize; LANES],
) -> [__m512d; 4] {
    // SAFETY: as the caller guarantees
    unsafe {
        [
            two(a, ia, b, ib, 0),
            two(a, ia, b, ib, 1),
            two(a, ia, b, ib, 2),
            two(a, ia, b, ib, 3),
        ]
    }
}

/// Lanes l and l + 4 of [`rows8`].
///
/// # Safety
/// As [`rows8`].
#[inline(always)]
unsafe fn two(
    a: *const Vec3,
    ia: [usize; LANES],
    b: *const Vec3,
    ib: [usize; LANES],
    l: usize,
) -> __m512d {
    // SAFETY: as the caller guarantees
    unsafe {
        let low = _mm256_sub_pd(row(a, ia[l]), row(b, ib[l]));
        let high = _mm256_sub_pd(row(a, ia[l + 4]), row(b, ib[l + 4]));
        _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(low), high)
    }
}

/// The rows of [`rows8`] → the x, y and z of the eight lanes.
///
/// # Safety
/// Called from a function compiled for AVX-512F.
#[inline(always)]
unsafe fn transpose3(r: [__m512d; 4]) -> [__m512d; 3] {
    // SAFETY: register shuffles
    unsafe {
        let t0 = _mm512_unpacklo_pd(r[0], r[1]); // x0 x1 z0 z1 | x4 x5 z4 z5
        let t1 = _mm512_unpackhi_pd(r[0], r[1]); // y0 y1 · · | y4 y5 · ·
        let t2 = _mm512_unpacklo_pd(r[2], r[3]); // x2 x3 z2 z3 | x6 x7 z6 z7
        let t3 = _mm512_unpackhi_pd(r[2], r[3]); // y2 y3 · · | y6 y7 · ·
        let low = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
        let high = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
        [
            _mm512_permutex2var_pd(t0, low, t2),
            _mm512_permutex2var_pd(t1, low, t3),
            _mm512_permutex2var_pd(t0, high, t2),
        ]
    }
}

/// Geometry of eight pairs in registers.
struct Geometry8 {
    n: [__m512d; 3],
    overlap: __m512d,
    rate: __m512d,
    ri: __m512d,
    rj: __m512d,
    within: __mmask8,
}

/// Geometry of the eight pairs `pairs[..8]`, every lane evaluated without a branch; `periodic`
/// as in `avx2::geometry4`.
///
/// # Safety
/// Called from a function compiled for AVX-512F and AVX2 on a machine that has them; `pairs`
/// holds at least eight pairs whose indices are below `x.len()`, `v.len()` and `r.len()`.
#[inline(always)]
unsafe fn geometry8(
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    pairs: &[(u32, u32)],
    periodic: Option<(Vec3, Vec3)>,
) -> Geometry8 {
    debug_assert!(pairs.len() >= LANES);
    // SAFETY: the caller guarantees the instructions and in-range indices; the loads read 8
    // pairs
    unsafe {
        let (i, j) = indices::<LANES>(pairs);
        let (xp, vp) = (x.as_ptr(), v.as_ptr());
        // x_j − x_i and v_i − v_j pair by pair in rows (x, y, z, 0), then by components
        let mut d = transpose3(rows8(xp, j, xp, i));
        if let Some((size, half)) = periodic {
            for (k, dk) in d.iter_mut().enumerate() {
                // x > h ? x − L : (x < −h ? x + L : x), as `PeriodicSpace::image`
                let l = _mm512_set1_pd(size[k]);
                let gt = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(*dk, _mm512_set1_pd(half[k]));
                let lt = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(*dk, _mm512_set1_pd(-half[k]));
                let t = _mm512_mask_blend_pd(lt, *dk, _mm512_add_pd(*dk, l));
                *dk = _mm512_mask_blend_pd(gt, t, _mm512_sub_pd(*dk, l));
            }
        }
        let w = transpose3(rows8(vp, i, vp, j));
        let rp = r.as_ptr();
        let ri = _mm512_setr_pd(
            *rp.add(i[0]),
            *rp.add(i[1]),
            *rp.add(i[2]),
            *rp.add(i[3]),
            *rp.add(i[4]),
            *rp.add(i[5]),
            *rp.add(i[6]),
            *rp.add(i[7]),
        );
        let rj = _mm512_setr_pd(
            *rp.add(j[0]),
            *rp.add(j[1]),
            *rp.add(j[2]),
            *rp.add(j[3]),
            *rp.add(j[4]),
            *rp.add(j[5]),
            *rp.add(j[6]),
            *rp.add(j[7]),
        );
        let sum = _mm512_add_pd(ri, rj);
        let dist2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(d[0], d[0]), _mm512_mul_pd(d[1], d[1])),
            _mm512_mul_pd(d[2], d[2]),
        );
        // not (dist² ≥ (r_i + r_j)²), true for NaN as in the scalar test
        let within = _mm512_cmp_pd_mask::<_CMP_NGE_UQ>(dist2, _mm512_mul_pd(sum, sum));
        let dist = _mm512_sqrt_pd(dist2);
        let inv = _mm512_div_pd(_mm512_set1_pd(1.0), dist);
        let n = [
            _mm512_mul_pd(d[0], inv),
            _mm512_mul_pd(d[1], inv),
            _mm512_mul_pd(d[2], inv),
        ];
        let rate = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(w[0], n[0]), _mm512_mul_pd(w[1], n[1])),
            _mm512_mul_pd(w[2], n[2]),
        );
        Geometry8 {
            n,
            overlap: _mm512_sub_pd(sum, dist),
            rate,
            ri,
            rj,
            within,
        }
    }
}

/// Forces of eight pairs under a [`SpringDashpot`] law: `avx2::spring_dashpot` eight lanes
/// wide, with the same reads and writes (the force vectors on j into `fv`, component k of
/// lane l in `fv[k][l]`) and the same result.
///
/// # Safety
/// As [`geometry8`]; every slice of `q` holds at least eight pairs.
#[inline(always)]
pub(super) unsafe fn spring_dashpot<const COMMIT: bool>(
    law: &SpringDashpot,
    p: Particles,
    sqrt_s: f64,
    history: bool,
    q: Group,
    fv: &mut [[f64; LANES]; 3],
) -> (u32, [f64; LANES]) {
    debug_assert!(q.state.len() >= LANES && q.root_m.len() >= LANES && q.force.len() >= LANES);
    // SAFETY: as the caller guarantees
    unsafe {
        let g = geometry8(p.x, p.v, p.r, q.pairs, p.periodic);
        let s = q.state;
        // without the history every contact is in the default state: no permanent overlap,
        // no bond
        let (rest, bonded) = if history {
            let rest = _mm512_setr_pd(
                s[0].rest_overlap,
                s[1].rest_overlap,
                s[2].rest_overlap,
                s[3].rest_overlap,
                s[4].rest_overlap,
                s[5].rest_overlap,
                s[6].rest_overlap,
                s[7].rest_overlap,
            );
            let mut bonded: __mmask8 = 0;
            for (l, st) in s[..LANES].iter().enumerate() {
                bonded |= (st.bonded as __mmask8) << l;
            }
            (rest, bonded)
        } else {
            (_mm512_setzero_pd(), 0)
        };
        let elastic = _mm512_mul_pd(
            _mm512_set1_pd(law.stiffness),
            _mm512_sub_pd(g.overlap, rest),
        );
        let srm = _mm512_mul_pd(_mm512_loadu_pd(q.root_m.as_ptr()), _mm512_set1_pd(sqrt_s));
        let c = _mm512_mul_pd(_mm512_set1_pd(law.damping_per_root_mass), srm);
        // max(x, 0) returns 0 for a NaN x, as `f64::max` does
        let viscous = _mm512_max_pd(
            _mm512_add_pd(elastic, _mm512_mul_pd(c, g.rate)),
            _mm512_setzero_pd(),
        );
        let fn_ = _mm512_maskz_mov_pd(g.within, _mm512_mask_blend_pd(bonded, viscous, elastic));
        if !COMMIT {
            _mm512_storeu_pd(q.force.as_mut_ptr(), fn_);
        }
        for (out, nk) in fv.iter_mut().zip(g.n) {
            let nk = _mm512_maskz_mov_pd(g.within, nk);
            _mm512_storeu_pd(out.as_mut_ptr(), _mm512_mul_pd(nk, fn_));
        }
        let bits = g.within as u32;
        let mut ratio = [0.0; LANES];
        if COMMIT && history {
            let mut prev = [0.0; LANES];
            let mut kept = [0.0; LANES];
            _mm512_storeu_pd(prev.as_mut_ptr(), _mm512_maskz_mov_pd(g.within, g.overlap));
            _mm512_storeu_pd(kept.as_mut_ptr(), _mm512_maskz_mov_pd(g.within, rest));
            for l in 0..LANES {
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
            let ov = _mm512_div_pd(g.overlap, _mm512_min_pd(g.ri, g.rj));
            _mm512_storeu_pd(ratio.as_mut_ptr(), _mm512_maskz_mov_pd(g.within, ov));
        }
        (bits.count_ones(), ratio)
    }
}
