//! Small linear-algebra vocabulary shared by the engine (nalgebra types).

/// A 3-vector in metres, m/s or newtons (SI).
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3×3 tensor (stresses in Pa).
pub type Mat3 = nalgebra::Matrix3<f64>;

/// Eigenvalues of the symmetric part of `m`, ascending (principal stresses).
pub fn principal_values(m: &Mat3) -> [f64; 3] {
    let sym = (m + m.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(sym);
    let mut v = [eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]];
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

/// Row-major copy of a 3×3 matrix.
pub fn row_major(m: &Mat3) -> [f64; 9] {
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[3 * r + c] = m[(r, c)];
        }
    }
    out
}

/// ln 2 split for the argument reduction of [`expm1`]: `LN2_HI` has 32 trailing zero bits,
/// so `k · LN2_HI` is exact for |k| < 2²⁰ (fdlibm's constants, by their bits).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// ln 2 − `LN2_HI`.
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1 / ln 2.
const INV_LN2: f64 = std::f64::consts::LOG2_E;
/// 1/n! for n = 2 … 13: the Taylor coefficients of eˣ − 1 − x after x.
const EXPM1_TAYLOR: [f64; 12] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];
/// The series Σ c_m r^m of [`EXPM1_TAYLOR`] (c_m the coefficient of r^m) by Estrin's scheme:
/// pairs `c_2m + r c_2m+1`, then pairs of pairs with r², then with r⁴ and r⁸ (`splat` makes a
/// coefficient a `T`). The terms stay independent until the last sums, so the longest chain is
/// five dependent steps instead of Horner's eleven multiply–add pairs (Horner's series was
/// about a fifth of the NiAl run's thermal phases, where the four pairs' vector kernel waits
/// on it). `fma(a, b, x)` is `a + x · b` without fusing and `mul` a product, for a
/// scalar and for four lanes alike, so both give the same bits.
#[inline(always)]
fn estrin<T: Copy>(
    r: T,
    splat: impl Fn(f64) -> T,
    fma: impl Fn(T, T, T) -> T,
    mul: impl Fn(T, T) -> T,
) -> T {
    let c = |m: usize| splat(EXPM1_TAYLOR[m]);
    let r2 = mul(r, r);
    let r4 = mul(r2, r2);
    let r8 = mul(r4, r4);
    let pair = |m: usize| fma(c(m), c(m + 1), r);
    let (p01, p23, p45, p67, p89, p1011) = (pair(0), pair(2), pair(4), pair(6), pair(8), pair(10));
    let p03 = fma(p01, p23, r2);
    let p47 = fma(p45, p67, r2);
    let p811 = fma(p89, p1011, r2);
    let p07 = fma(p03, p47, r4);
    fma(p07, p811, r8)
}

/// The first four terms of the series of [`estrin`], `c₀ + r (c₁ + r (c₂ + r c₃))`: for
/// |r| < [`EXPM1_SHORT`] the omitted terms (below r⁴/720 ≈ 1.3·10⁻¹⁵) reach eʳ − 1 through
/// r² q only, 10⁻¹⁸ of it at most.
#[inline(always)]
fn short_series<T: Copy>(r: T, splat: impl Fn(f64) -> T, fma: impl Fn(T, T, T) -> T) -> T {
    let c = |m: usize| splat(EXPM1_TAYLOR[m]);
    fma(c(0), fma(c(1), fma(c(2), c(3), r), r), r)
}

/// |x| below which [`expm1`] takes [`short_series`] instead of the whole one (2⁻¹⁰). In the NiAl
/// run about half the sintering contacts have |x| = dt k / η this small (a large neck's η).
const EXPM1_SHORT: f64 = 1.0 / 1024.0;

/// Below this eˣ − 1 is −1 to the last bit (e⁻⁶⁰ ≈ 9·10⁻²⁷).
const EXPM1_LOW: f64 = -60.0;
/// Above this [`expm1`] returns +∞ (2^k must stay a normal double).
const EXPM1_HIGH: f64 = 709.0;

/// eˣ − 1 to within two units in the last place (test `expm1_is_within_two_ulp_of_the_library`),
/// with plain IEEE operations only, in an order that [`expm1_avx2`] repeats lane by lane: the
/// sintering law's exact Maxwell update (eq. 15) gives the same bits in the scalar and the
/// vector pair loop and on every machine (the C library picks its `expm1` by processor).
///
/// x = k ln 2 + r with |r| ≤ ln 2 / 2; eʳ − 1 by its Taylor series to r¹³ (by [`estrin`], or to r⁵
/// by [`short_series`] for |x| < 2⁻¹⁰; truncation below
/// 10⁻¹⁷ relative); then eˣ − 1 = (2^k − 1) + 2^k (eʳ − 1). ±0 and NaN are returned as given,
/// −1 below −60, +∞ above 709 (where eˣ − 1 is within a factor 2.2 of overflowing).
#[inline(always)]
pub fn expm1(x: f64) -> f64 {
    // NaN stays NaN (and is returned as given below)
    let t = x.clamp(EXPM1_LOW, EXPM1_HIGH);
    let k = (t * INV_LN2).round_ties_even();
    let r = (t - k * LN2_HI) - k * LN2_LO;
    let fma = |a: f64, b: f64, x: f64| a + x * b;
    let q = if t.abs() < EXPM1_SHORT {
        // k = 0 and r = t here
        short_series(r, |c| c, fma)
    } else {
        estrin(r, |c| c, fma, |a, b| a * b)
    };
    let p = r + (r * r) * q;
    // 2^k from its exponent bits (k is an integer in −87 … 1023 here)
    let scale = f64::from_bits((((k + 1023.0) + 4503599627370496.0).to_bits()) << 52);
    let e = (scale - 1.0) + scale * p;
    if x.is_nan() || x == 0.0 {
        x
    } else if x > EXPM1_HIGH {
        f64::INFINITY
    } else {
        e
    }
}

/// [`expm1`] of four lanes, each with its operations in its order (so the same bits).
///
/// # Safety
/// Called from a function compiled for AVX2 on a machine that has it.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub unsafe fn expm1_avx2(x: std::arch::x86_64::__m256d) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: register arithmetic, AVX2 as the caller guarantees
    unsafe {
        let set = _mm256_set1_pd;
        let low = _mm256_cmp_pd::<_CMP_LT_OQ>(x, set(EXPM1_LOW));
        let high = _mm256_cmp_pd::<_CMP_GT_OQ>(x, set(EXPM1_HIGH));
        let t = _mm256_blendv_pd(
            _mm256_blendv_pd(x, set(EXPM1_LOW), low),
            set(EXPM1_HIGH),
            high,
        );
        let k = _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
            _mm256_mul_pd(t, set(INV_LN2)),
        );
        let r = _mm256_sub_pd(
            _mm256_sub_pd(t, _mm256_mul_pd(k, set(LN2_HI))),
            _mm256_mul_pd(k, set(LN2_LO)),
        );
        let fma = |a, b, x| _mm256_add_pd(a, _mm256_mul_pd(x, b));
        // the lanes' choice of series as the scalar one makes it; the whole series only when
        // some lane needs it
        let short = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(set(-0.0), t), set(EXPM1_SHORT));
        let mut q = short_series(r, |c| set(c), fma);
        if _mm256_movemask_pd(short) != 0b1111 {
            let whole = estrin(r, |c| set(c), fma, |a, b| _mm256_mul_pd(a, b));
            q = _mm256_blendv_pd(whole, q, short);
        }
        let p = _mm256_add_pd(r, _mm256_mul_pd(_mm256_mul_pd(r, r), q));
        let biased = _mm256_add_pd(_mm256_add_pd(k, set(1023.0)), set(4503599627370496.0));
        let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(_mm256_castpd_si256(biased)));
        let e = _mm256_add_pd(_mm256_sub_pd(scale, set(1.0)), _mm256_mul_pd(scale, p));
        let e = _mm256_blendv_pd(e, set(f64::INFINITY), high);
        // NaN (unordered with itself) and ±0 as given
        let keep = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_UNORD_Q>(x, x),
            _mm256_cmp_pd::<_CMP_EQ_OQ>(x, _mm256_setzero_pd()),
        );
        _mm256_blendv_pd(e, x, keep)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite doubles of one sign.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// Arguments across the range the laws use and beyond: ±0, tiny, subnormal, around the
    /// reduction's breakpoints k ln 2 ± ln 2 / 2, up to the ends of the range.
    fn arguments() -> Vec<f64> {
        use rand::RngExt;
        let mut g = crate::powder::rng(5);
        let mut xs = vec![
            0.0, -0.0, 1e-310, -1e-310, 5e-324, 1e-300, -1e-20, 1e-17, -60.0,
        ];
        xs.extend([-61.0, -1e3, 709.0, 700.0, -0.5 * std::f64::consts::LN_2]);
        // both sides of the short series' bound, and a sweep below it
        for b in [EXPM1_SHORT, -EXPM1_SHORT] {
            xs.extend([b, b.next_up(), b.next_down()]);
        }
        for _ in 0..20_000 {
            xs.push((g.random::<f64>() * 2.0 - 1.0) * EXPM1_SHORT);
        }
        for k in -90..=90 {
            let at = (k as f64 + 0.5) * std::f64::consts::LN_2;
            xs.extend([
                at,
                at.next_up(),
                at.next_down(),
                k as f64 * std::f64::consts::LN_2,
            ]);
        }
        for _ in 0..200_000 {
            let e: f64 = g.random::<f64>() * 60.0 - 50.0;
            let sign = if g.random::<bool>() { 1.0 } else { -1.0 };
            xs.push(sign * 10f64.powf(e).min(700.0));
        }
        xs
    }

    #[test]
    fn expm1_is_within_two_ulp_of_the_library() {
        let mut worst = (0, 0.0);
        for x in arguments() {
            let (a, b) = (expm1(x), x.exp_m1());
            assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "sign at {x:e}");
            let d = ulps(a, b);
            if d > worst.0 {
                worst = (d, x);
            }
        }
        assert!(worst.0 <= 2, "{} ulp at x = {:e}", worst.0, worst.1);
        assert_eq!(expm1(-1e3), -1.0);
        assert_eq!(expm1(800.0), f64::INFINITY);
        assert!(expm1(f64::NAN).is_nan());
        assert_eq!(expm1(f64::NEG_INFINITY), -1.0);
        assert_eq!(expm1(-0.0).to_bits(), (-0.0f64).to_bits());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn vector_and_scalar_expm1_agree_bitwise() {
        use std::arch::x86_64::*;
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: only the scalar expm1 runs");
            return;
        }
        #[target_feature(enable = "avx2")]
        fn four(x: &[f64]) -> [f64; 4] {
            let mut out = [0.0; 4];
            // SAFETY: AVX2 is enabled here and checked by the caller; x holds four values
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), expm1_avx2(_mm256_loadu_pd(x.as_ptr()))) };
            out
        }
        let mut xs = arguments();
        xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 709.5]);
        xs.truncate(xs.len() / 4 * 4);
        for group in xs.chunks(4) {
            // SAFETY: AVX2 is checked above
            let v = unsafe { four(group) };
            for (x, got) in group.iter().zip(v) {
                assert_eq!(got.to_bits(), expm1(*x).to_bits(), "at x = {x:e}");
            }
        }
    }
}
