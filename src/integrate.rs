//! The central-difference update of the particles (eq. 1, 2): `v ← v + F/(m S) Δt`,
//! `x ← x + v Δt`, with the displacement since the Verlet list was built measured on the way
//! and positions brought back into a periodic box.
//!
//! [`update_range`] runs it on a run of particles: four at a time with AVX2 where the pair
//! kernel is a vector one ([`crate::forces::PairKernel`]), the rest one at a time. Every lane
//! does the scalar update's operations in the same order (no fused multiply–add), so both give
//! the same bits (test `vector_and_scalar_updates_agree_bitwise`).

use crate::math::Vec3;
use crate::neighbour::Space;

/// The constants of one update.
#[derive(Debug, Clone, Copy)]
pub struct Update {
    /// Time step Δt, s.
    pub dt: f64,
    /// Mass scaling factor S.
    pub mass_scaling: f64,
    /// Four particles at a time with AVX2 (ignored where the machine lacks it).
    pub vector: bool,
}

/// One particle's update in `space` (eq. 1, 2): whether its new position is finite, and its
/// squared displacement from `reference` (0 without one) before the position is brought back
/// into a periodic box.
#[inline(always)]
pub fn update_one<S: Space>(
    space: &S,
    u: &Update,
    x: &mut Vec3,
    v: &mut Vec3,
    f: &Vec3,
    m: f64,
    reference: Option<&Vec3>,
) -> (bool, f64) {
    *v += f * (u.dt / (m * u.mass_scaling));
    *x += *v * u.dt;
    let moved = reference.map_or(0.0, |r| space.delta(r, x).norm_squared());
    let finite = x.x.is_finite() && x.y.is_finite() && x.z.is_finite();
    // a periodic box keeps positions inside [0, l) (minimum images stay valid)
    *x = space.wrap(*x);
    (finite, moved)
}

/// A run of particles to update: positions, velocities, forces and masses, and the positions
/// at the last Verlet build when the displacement is measured, all of one length.
pub struct Run<'a> {
    x: &'a mut [Vec3],
    v: &'a mut [Vec3],
    f: &'a [Vec3],
    m: &'a [f64],
    reference: Option<&'a [Vec3]>,
}

impl<'a> Run<'a> {
    /// The run of these slices.
    ///
    /// # Panics
    /// If their lengths differ.
    pub fn new(
        x: &'a mut [Vec3],
        v: &'a mut [Vec3],
        f: &'a [Vec3],
        m: &'a [f64],
        reference: Option<&'a [Vec3]>,
    ) -> Self {
        let n = x.len();
        assert!(v.len() == n && f.len() == n && m.len() == n);
        assert!(reference.is_none_or(|r| r.len() == n));
        Run {
            x,
            v,
            f,
            m,
            reference,
        }
    }
}

/// [`update_one`] for every particle of the run: the index in the run of the first particle
/// with a non-finite position, and the largest squared displacement (a NaN one is left out:
/// the non-finite check reports it).
pub fn update_range<S: Space>(space: &S, u: &Update, mut run: Run) -> (Option<usize>, f64) {
    let (mut done, mut bad, mut most) = (0, None, 0.0f64);
    #[cfg(target_arch = "x86_64")]
    if u.vector && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is checked above; the slices have one length (`Run::new`)
        (done, bad, most) = unsafe { update_avx2(space.periodic_box(), u, &mut run) };
    }
    let Run {
        x,
        v,
        f,
        m,
        reference,
    } = run;
    for i in done..x.len() {
        let (finite, moved) = update_one(
            space,
            u,
            &mut x[i],
            &mut v[i],
            &f[i],
            m[i],
            reference.map(|r| &r[i]),
        );
        if !finite && bad.is_none() {
            bad = Some(i);
        }
        most = most.max(moved);
    }
    (bad, most)
}

/// The first `4 ⌊n/4⌋` particles of [`update_range`], four at a time: how many, the first
/// non-finite one among them, the largest squared displacement.
///
/// Four particles are twelve doubles, three registers per array, the components in the
/// pattern `[x₀ y₀ z₀ x₁] [y₁ z₁ x₂ y₂] [z₂ x₃ y₃ z₃]`; the four particles' `Δt/(m S)` and the
/// box's size and half size are spread over the same pattern. The squared displacements are
/// summed per particle as `(dx² + dy²) + dz²` after one transpose.
///
/// # Safety
/// The machine has AVX2; the run's slices have one length (as [`Run::new`] checks).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn update_avx2(
    periodic: Option<(Vec3, Vec3)>,
    u: &Update,
    run: &mut Run,
) -> (usize, Option<usize>, f64) {
    // SAFETY (for each call): as this function's
    unsafe {
        match (periodic, run.reference.is_some()) {
            (Some(b), true) => groups::<true, true>(b, u, run),
            (Some(b), false) => groups::<true, false>(b, u, run),
            (None, true) => groups::<false, true>(Default::default(), u, run),
            (None, false) => groups::<false, false>(Default::default(), u, run),
        }
    }
}

/// The loop of [`update_avx2`], compiled into it (inlined, so with AVX2) once per kind of
/// space and with or without a reference.
///
/// # Safety
/// As [`update_avx2`]; the run has a reference when `MEASURED`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn groups<const PERIODIC: bool, const MEASURED: bool>(
    (size, half): (Vec3, Vec3),
    u: &Update,
    run: &mut Run,
) -> (usize, Option<usize>, f64) {
    use std::arch::x86_64::*;
    let groups = run.x.len() / 4;
    let m = run.m;
    // SAFETY: AVX2 as the caller guarantees; group g reads and writes the doubles
    // 12 g .. 12 g + 12 of x, v, f (and reference), and the masses 4 g .. 4 g + 4, all within
    // the slices (4 g + 4 ≤ len); Vec3 is three contiguous f64
    unsafe {
        let (xp, vp) = (
            run.x.as_mut_ptr() as *mut f64,
            run.v.as_mut_ptr() as *mut f64,
        );
        let fp = run.f.as_ptr() as *const f64;
        let rp = run.reference.unwrap_or(&[]).as_ptr() as *const f64;
        let (l, h, minus_h) = (spread(size), spread(half), spread(-half));
        let (dt, s) = (_mm256_set1_pd(u.dt), _mm256_set1_pd(u.mass_scaling));
        let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
        let inf = _mm256_set1_pd(f64::INFINITY);
        let zero = _mm256_setzero_pd();
        let mut most = zero;
        let mut bad = None;
        for g in 0..groups {
            let at = 12 * g;
            // Δt/(m S) of the four particles, spread over the pattern
            let k = _mm256_div_pd(dt, _mm256_mul_pd(_mm256_loadu_pd(m.as_ptr().add(4 * g)), s));
            let kk = [
                _mm256_permute4x64_pd::<0b01_00_00_00>(k),
                _mm256_permute4x64_pd::<0b10_10_01_01>(k),
                _mm256_permute4x64_pd::<0b11_11_11_10>(k),
            ];
            let mut xs = [zero; 3];
            let mut finite = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
            let mut d2 = [zero; 3];
            for r in 0..3 {
                let o = at + 4 * r;
                let fv = _mm256_loadu_pd(fp.add(o));
                let vv = _mm256_add_pd(_mm256_loadu_pd(vp.add(o)), _mm256_mul_pd(fv, kk[r]));
                let xv = _mm256_add_pd(_mm256_loadu_pd(xp.add(o)), _mm256_mul_pd(vv, dt));
                _mm256_storeu_pd(vp.add(o), vv);
                if MEASURED {
                    let mut d = _mm256_sub_pd(xv, _mm256_loadu_pd(rp.add(o)));
                    if PERIODIC {
                        // d > h → d − l, d < −h → d + l (exclusive: both on the same d)
                        let above = _mm256_cmp_pd::<_CMP_GT_OQ>(d, h[r]);
                        let below = _mm256_cmp_pd::<_CMP_LT_OQ>(d, minus_h[r]);
                        let down = _mm256_blendv_pd(d, _mm256_sub_pd(d, l[r]), above);
                        d = _mm256_blendv_pd(down, _mm256_add_pd(d, l[r]), below);
                    }
                    d2[r] = _mm256_mul_pd(d, d);
                }
                finite = _mm256_and_pd(
                    finite,
                    _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(xv, abs), inf),
                );
                xs[r] = xv;
            }
            if MEASURED {
                // per particle (dx² + dy²) + dz²: the squares transposed into x, y, z of the
                // four particles
                let [q0, q1, q2] = d2;
                let dx = _mm256_permute4x64_pd::<0b01_10_11_00>(_mm256_blend_pd::<0b0010>(
                    _mm256_blend_pd::<0b0100>(q0, q1),
                    q2,
                ));
                let dy = _mm256_permute4x64_pd::<0b10_11_00_01>(_mm256_blend_pd::<0b0100>(
                    _mm256_blend_pd::<0b1001>(q0, q1),
                    q2,
                ));
                let dz = _mm256_permute4x64_pd::<0b11_00_01_10>(_mm256_blend_pd::<0b1001>(
                    _mm256_blend_pd::<0b0010>(q0, q1),
                    q2,
                ));
                // max_pd returns its second operand if either is NaN: a NaN square is left out
                most = _mm256_max_pd(_mm256_add_pd(_mm256_add_pd(dx, dy), dz), most);
            }
            if bad.is_none() && _mm256_movemask_pd(finite) != 0b1111 {
                // which of the four (rare: the run stops at the end of this step)
                let mut lanes = [0.0; 12];
                for (r, xv) in xs.iter().enumerate() {
                    _mm256_storeu_pd(lanes.as_mut_ptr().add(4 * r), *xv);
                }
                bad = (0..4)
                    .find(|&q| !lanes[3 * q..3 * q + 3].iter().all(|c| c.is_finite()))
                    .map(|q| 4 * g + q);
            }
            for (r, xv) in xs.iter().enumerate() {
                let mut xv = *xv;
                if PERIODIC {
                    // x ≥ l → x − l, x < 0 → x + l (exclusive: both on the same x)
                    let out = _mm256_cmp_pd::<_CMP_GE_OQ>(xv, l[r]);
                    let neg = _mm256_cmp_pd::<_CMP_LT_OQ>(xv, zero);
                    let down = _mm256_blendv_pd(xv, _mm256_sub_pd(xv, l[r]), out);
                    xv = _mm256_blendv_pd(down, _mm256_add_pd(xv, l[r]), neg);
                }
                _mm256_storeu_pd(xp.add(at + 4 * r), xv);
            }
        }
        let mut lanes = [0.0; 4];
        _mm256_storeu_pd(lanes.as_mut_ptr(), most);
        let most = lanes.iter().fold(0.0f64, |a, &b| a.max(b));
        (4 * groups, bad, most)
    }
}

/// A per-axis quantity in the pattern of a group's three registers.
///
/// # Safety
/// The machine has AVX.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn spread(q: Vec3) -> [std::arch::x86_64::__m256d; 3] {
    use std::arch::x86_64::_mm256_setr_pd;
    // SAFETY: AVX as the caller guarantees
    unsafe {
        [
            _mm256_setr_pd(q.x, q.y, q.z, q.x),
            _mm256_setr_pd(q.y, q.z, q.x, q.y),
            _mm256_setr_pd(q.z, q.x, q.y, q.z),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::{FreeSpace, PeriodicSpace};

    /// Positions, velocities, forces, masses and references.
    type State = (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, Vec<f64>, Vec<Vec3>);

    /// `n` particles around a box of `size`, some outside it, one with a NaN velocity, all with
    /// forces, masses and references.
    fn state(n: usize, size: Vec3) -> State {
        use rand::RngExt;
        let mut g = crate::powder::rng(11);
        let mut u = move || g.random::<f64>();
        let mut vec = |scale: Vec3, shift: f64| {
            (0..n)
                .map(|_| Vec3::new(u() - shift, u() - shift, u() - shift).component_mul(&scale))
                .collect::<Vec<_>>()
        };
        let x = vec(size * 1.2, 0.1);
        let mut v = vec(Vec3::repeat(3.0), 0.5);
        v[n / 2].y = f64::NAN;
        let f = vec(Vec3::repeat(1e-3), 0.5);
        let reference: Vec<Vec3> = x
            .iter()
            .zip(vec(size * 0.3, 0.5))
            .map(|(a, b)| a + b)
            .collect();
        let m = (0..n).map(|i| 1e-9 * (1.0 + (i % 7) as f64)).collect();
        (x, v, f, m, reference)
    }

    fn run<S: Space>(
        space: &S,
        vector: bool,
        measured: bool,
        n: usize,
        size: Vec3,
    ) -> (Vec<Vec3>, Vec<Vec3>, Option<usize>, f64) {
        let (mut x, mut v, f, m, reference) = state(n, size);
        let u = Update {
            dt: 1e-7,
            mass_scaling: 3.0,
            vector,
        };
        let run = Run::new(&mut x, &mut v, &f, &m, measured.then_some(&reference[..]));
        let (bad, most) = update_range(space, &u, run);
        (x, v, bad, most)
    }

    fn bits(v: &[Vec3]) -> Vec<u64> {
        v.iter()
            .flat_map(|p| p.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
            .collect()
    }

    #[test]
    fn the_vector_update_finds_the_largest_displacement_of_each_particle() {
        // one particle at a time far from its reference, by a different length on each axis:
        // a lane or component mixed up in the vector sums would give another largest value
        let size = Vec3::new(2e-4, 3e-4, 1.5e-4);
        let n = 16;
        for far in 0..n {
            let mut out = vec![];
            for vector in [false, true] {
                let (mut x, mut v, f, m, _) = state(n, size);
                v[n / 2].y = 0.0;
                let mut reference = x.clone();
                reference[far] -= Vec3::new(1e-5, 2e-5, 4e-5);
                let u = Update {
                    dt: 1e-7,
                    mass_scaling: 3.0,
                    vector,
                };
                let periodic = PeriodicSpace::new(size);
                let (mut x2, mut v2) = (x.clone(), v.clone());
                let p = update_range(
                    &periodic,
                    &u,
                    Run::new(&mut x2, &mut v2, &f, &m, Some(&reference)),
                );
                let q = update_range(
                    &FreeSpace,
                    &u,
                    Run::new(&mut x, &mut v, &f, &m, Some(&reference)),
                );
                out.push((p.1.to_bits(), q.1.to_bits()));
            }
            assert_eq!(out[0], out[1], "particle {far} displaced");
            assert!(
                f64::from_bits(out[0].1) > 2e-9,
                "its displacement is the largest"
            );
        }
    }

    #[test]
    fn vector_and_scalar_updates_agree_bitwise() {
        let size = Vec3::new(2e-4, 3e-4, 1.5e-4);
        // 4 groups and a rest of three; the NaN velocity in the third group
        let n = 19;
        for measured in [false, true] {
            let periodic = PeriodicSpace::new(size);
            let cases = [
                (
                    run(&periodic, false, measured, n, size),
                    run(&periodic, true, measured, n, size),
                ),
                (
                    run(&FreeSpace, false, measured, n, size),
                    run(&FreeSpace, true, measured, n, size),
                ),
            ];
            for (scalar, vector) in cases {
                assert_eq!(
                    bits(&scalar.0),
                    bits(&vector.0),
                    "positions, measured: {measured}"
                );
                assert_eq!(
                    bits(&scalar.1),
                    bits(&vector.1),
                    "velocities, measured: {measured}"
                );
                assert_eq!(scalar.2, Some(n / 2), "the NaN particle is reported");
                assert_eq!(scalar.2, vector.2);
                assert_eq!(
                    scalar.3.to_bits(),
                    vector.3.to_bits(),
                    "largest displacement"
                );
                assert!(!measured || scalar.3 > 0.0);
            }
        }
    }
}
