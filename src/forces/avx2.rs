//! The pair loop's geometry four pairs at a time with AVX2 (x86-64, detected at run time).
//!
//! Every lane performs exactly the floating-point operations of the scalar path
//! ([`super::pair`]) in the same order — a difference, a minimum image by comparison, a sum of
//! squares, a square root, one division, products — and IEEE square root and division are
//! correctly rounded in any vector width. No multiply–add is fused (FMA is not enabled), so the
//! results are bitwise those of the scalar path (test `avx2_and_scalar_pair_loops_agree_bitwise`).

use super::Lanes;
use crate::math::Vec3;
use std::arch::x86_64::*;

/// Geometry of the four pairs `pairs[..4]`, every lane evaluated without a branch. `periodic`
/// is the box `(size, half size)` of a periodic space (minimum image), `None` for free space.
///
/// # Safety
/// The machine has AVX2; `pairs` holds at least four pairs whose indices are below `x.len()`,
/// `v.len()` and `r.len()`, and `3 × x.len()` fits an `i32`.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn geometry(
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    pairs: &[(u32, u32)],
    periodic: Option<(Vec3, Vec3)>,
    out: &mut Lanes,
) {
    debug_assert!(pairs.len() >= 4);
    // SAFETY: the caller guarantees AVX2 and in-range indices; the loads read 4 pairs
    unsafe {
        // (i0 j0 i1 j1 i2 j2 i3 j3) → (i0 i1 i2 i3 | j0 j1 j2 j3)
        let p = _mm256_loadu_si256(pairs.as_ptr() as *const __m256i);
        let p = _mm256_permutevar8x32_epi32(p, _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7));
        let i = _mm256_castsi256_si128(p);
        let j = _mm256_extracti128_si256::<1>(p);
        // a Vec3 is three consecutive f64: element index 3i + k
        let i3 = _mm_add_epi32(_mm_slli_epi32::<1>(i), i);
        let j3 = _mm_add_epi32(_mm_slli_epi32::<1>(j), j);
        let xp = x.as_ptr() as *const f64;
        let vp = v.as_ptr() as *const f64;
        let mut d = [_mm256_setzero_pd(); 3];
        let mut w = [_mm256_setzero_pd(); 3];
        for k in 0..3 {
            let xi = _mm256_i32gather_pd::<8>(xp.add(k), i3);
            let xj = _mm256_i32gather_pd::<8>(xp.add(k), j3);
            let mut dk = _mm256_sub_pd(xj, xi);
            if let Some((size, half)) = periodic {
                // x > h ? x − L : (x < −h ? x + L : x), as `PeriodicSpace::image`
                let l = _mm256_set1_pd(size[k]);
                let gt = _mm256_cmp_pd::<_CMP_GT_OQ>(dk, _mm256_set1_pd(half[k]));
                let lt = _mm256_cmp_pd::<_CMP_LT_OQ>(dk, _mm256_set1_pd(-half[k]));
                let t = _mm256_blendv_pd(dk, _mm256_add_pd(dk, l), lt);
                dk = _mm256_blendv_pd(t, _mm256_sub_pd(dk, l), gt);
            }
            d[k] = dk;
            let vi = _mm256_i32gather_pd::<8>(vp.add(k), i3);
            let vj = _mm256_i32gather_pd::<8>(vp.add(k), j3);
            w[k] = _mm256_sub_pd(vi, vj);
        }
        let ri = _mm256_i32gather_pd::<8>(r.as_ptr(), i);
        let rj = _mm256_i32gather_pd::<8>(r.as_ptr(), j);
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
        for k in 0..3 {
            _mm256_storeu_pd(out.n[k].as_mut_ptr(), n[k]);
        }
        _mm256_storeu_pd(out.overlap.as_mut_ptr(), _mm256_sub_pd(sum, dist));
        _mm256_storeu_pd(out.rate.as_mut_ptr(), rate);
        _mm256_storeu_pd(out.ri.as_mut_ptr(), ri);
        _mm256_storeu_pd(out.rj.as_mut_ptr(), rj);
        _mm256_storeu_si256(
            out.within.as_mut_ptr() as *mut __m256i,
            _mm256_castpd_si256(within),
        );
    }
}
