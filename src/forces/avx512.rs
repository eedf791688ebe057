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

use super::avx2::Group;
use crate::contact::{ContactState, SpringDashpot};
use crate::math::Vec3;
use std::arch::x86_64::*;

/// Pairs per group.
pub(super) const LANES: usize = 8;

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
/// holds at least eight pairs whose indices are below `x.len()`, `v.len()` and `r.len()`, and
/// `3 × x.len()` fits an `i32`.
#[inline(always)]
unsafe fn geometry8(
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    pairs: &[(u32, u32)],
    periodic: Option<(Vec3, Vec3)>,
) -> Geometry8 {
    debug_assert!(pairs.len() >= LANES);
    // SAFETY: the caller guarantees the instructions and in-range indices; the load reads 8
    // pairs
    unsafe {
        // (i0 j0 … i7 j7) → (i0 … i7 | j0 … j7)
        let p = _mm512_loadu_si512(pairs.as_ptr() as *const _);
        let order = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 1, 3, 5, 7, 9, 11, 13, 15);
        let p = _mm512_permutexvar_epi32(order, p);
        let i = _mm512_castsi512_si256(p);
        let j = _mm512_extracti64x4_epi64::<1>(p);
        // a Vec3 is three consecutive f64: element index 3i + k
        let i3 = _mm256_add_epi32(_mm256_slli_epi32::<1>(i), i);
        let j3 = _mm256_add_epi32(_mm256_slli_epi32::<1>(j), j);
        let xp = x.as_ptr() as *const f64;
        let vp = v.as_ptr() as *const f64;
        let mut d = [_mm512_setzero_pd(); 3];
        let mut w = [_mm512_setzero_pd(); 3];
        for k in 0..3 {
            let xi = _mm512_i32gather_pd::<8>(i3, xp.add(k) as _);
            let xj = _mm512_i32gather_pd::<8>(j3, xp.add(k) as _);
            let mut dk = _mm512_sub_pd(xj, xi);
            if let Some((size, half)) = periodic {
                // x > h ? x − L : (x < −h ? x + L : x), as `PeriodicSpace::image`
                let l = _mm512_set1_pd(size[k]);
                let gt = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(dk, _mm512_set1_pd(half[k]));
                let lt = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(dk, _mm512_set1_pd(-half[k]));
                let t = _mm512_mask_blend_pd(lt, dk, _mm512_add_pd(dk, l));
                dk = _mm512_mask_blend_pd(gt, t, _mm512_sub_pd(dk, l));
            }
            d[k] = dk;
            let vi = _mm512_i32gather_pd::<8>(i3, vp.add(k) as _);
            let vj = _mm512_i32gather_pd::<8>(j3, vp.add(k) as _);
            w[k] = _mm512_sub_pd(vi, vj);
        }
        let ri = _mm512_i32gather_pd::<8>(i, r.as_ptr() as _);
        let rj = _mm512_i32gather_pd::<8>(j, r.as_ptr() as _);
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
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn spring_dashpot<const COMMIT: bool>(
    law: &SpringDashpot,
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    periodic: Option<(Vec3, Vec3)>,
    sqrt_s: f64,
    history: bool,
    q: Group,
    fv: &mut [[f64; LANES]; 3],
) -> (u32, [f64; LANES]) {
    debug_assert!(q.state.len() >= LANES && q.root_m.len() >= LANES && q.force.len() >= LANES);
    // SAFETY: as the caller guarantees
    unsafe {
        let g = geometry8(x, v, r, q.pairs, periodic);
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
