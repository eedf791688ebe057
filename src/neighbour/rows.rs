//! The rows of a rebuilt list: each sorted by `j`, finished in parallel chunks, with the pairs'
//! root reduced masses and default states.

use super::*;
use crate::contact::ContactState;

/// Sort one row of pairs `(i, j)` (the same i) by j. A row of at most eight pairs (rows
/// average about five) goes through a sorting network on `(j, i)` packed in a u64, without a
/// branch on the data: an insertion sort's comparisons mispredict. Longer rows take the
/// standard sort. The pairs of a row are distinct, so either gives the same order.
#[inline]
pub(super) fn sort_row(row: &mut [(u32, u32)]) {
    let n = row.len();
    if n < 2 {
        return;
    }
    if n > 8 {
        return row.sort_unstable_by_key(|q| q.1);
    }
    // padding sorts last
    let mut k = [u64::MAX; 8];
    for (a, &(i, j)) in k.iter_mut().zip(row.iter()) {
        *a = ((j as u64) << 32) | i as u64;
    }
    macro_rules! exchange {
        ($($a:literal $b:literal),*) => {$({
            let (x, y) = (k[$a], k[$b]);
            k[$a] = x.min(y);
            k[$b] = x.max(y);
        })*};
    }
    if n <= 4 {
        exchange!(0 1, 2 3, 0 2, 1 3, 1 2);
    } else {
        // a network of 19 exchanges in six layers for eight
        exchange!(0 2, 1 3, 4 6, 5 7, 0 4, 1 5, 2 6, 3 7, 0 1, 2 3, 4 5, 6 7, 2 4, 3 5, 1 4, 3 6,
            1 2, 3 4, 5 6);
    }
    for (q, a) in row.iter_mut().zip(k) {
        *q = (a as u32, (a >> 32) as u32);
    }
}

/// `out[p]` := √(m_i m_j / (m_i + m_j)) of each pair `(i, j)`; with `vector` four pairs at a
/// time with AVX2 (the caller checked the machine has it): the same correctly rounded
/// operations, so the same bits. A pass of its own keeps the divisions and square roots from
/// waiting on the row sorting's branches.
pub(super) fn root_reduced_masses(pairs: &[(u32, u32)], m: &[f64], out: &mut [f64], vector: bool) {
    assert_eq!(pairs.len(), out.len());
    let root = |&(i, j): &(u32, u32)| {
        let (a, b) = (m[i as usize], m[j as usize]);
        (a * b / (a + b)).sqrt()
    };
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if vector {
        // SAFETY: the caller checked AVX2
        done = unsafe { root_reduced_masses_avx2(pairs, m, out) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = vector;
    for (o, q) in out[done..].iter_mut().zip(&pairs[done..]) {
        *o = root(q);
    }
}

/// [`root_reduced_masses`] for the pairs in whole groups of four; returns how many it did.
///
/// # Safety
/// The machine has AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn root_reduced_masses_avx2(
    pairs: &[(u32, u32)],
    m: &[f64],
    out: &mut [f64],
) -> usize {
    use std::arch::x86_64::*;
    let groups = pairs.len().min(out.len()) / 4;
    for (q, o) in pairs
        .chunks_exact(4)
        .zip(out.chunks_exact_mut(4))
        .take(groups)
    {
        let mass = |k: usize| m[k];
        let a = _mm256_setr_pd(
            mass(q[0].0 as usize),
            mass(q[1].0 as usize),
            mass(q[2].0 as usize),
            mass(q[3].0 as usize),
        );
        let b = _mm256_setr_pd(
            mass(q[0].1 as usize),
            mass(q[1].1 as usize),
            mass(q[2].1 as usize),
            mass(q[3].1 as usize),
        );
        let r = _mm256_sqrt_pd(_mm256_div_pd(_mm256_mul_pd(a, b), _mm256_add_pd(a, b)));
        // SAFETY: `o` holds four f64
        unsafe { _mm256_storeu_pd(o.as_mut_ptr(), r) };
    }
    4 * groups
}

/// `v` at length `len`, keeping what it holds (the caller overwrites every entry) and filling
/// only room it did not have with `fill`: a rebuild reuses the last-but-one list's arrays
/// without writing each entry twice.
pub(super) fn reuse<T: Clone>(v: &mut Vec<T>, len: usize, fill: T) {
    v.truncate(len);
    v.resize(len, fill);
}

/// `len` contacts in the default state, allocated zeroed (the default state is all zero bits:
/// 0.0 and false) instead of written: a large array comes straight from the system as pages it
/// backs only when written, so a list whose force loop never writes its history (without
/// `carry_history` in [`VerletList::rebuild`]) costs neither the fill nor the resident memory.
pub(super) fn default_states(len: usize) -> Vec<ContactState> {
    let Ok(layout) = std::alloc::Layout::array::<ContactState>(len) else {
        panic!("{len} contact states overflow the address space");
    };
    if layout.size() == 0 {
        return Vec::new();
    }
    // SAFETY: the layout has a non-zero size
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<ContactState>();
    if ptr.is_null() {
        std::alloc::handle_alloc_error(layout);
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of `len` states
    // (capacity `len`), and zero bytes are a valid `ContactState` (two 0.0 and two false, the
    // default state; test `default_states_are_the_default_state`) for every one of them
    unsafe { Vec::from_raw_parts(ptr, len, len) }
}

/// The pair-indexed arrays of a run of rows.
pub(super) struct RowPart<'a> {
    pub(super) pairs: &'a mut [(u32, u32)],
    pub(super) state: &'a mut [ContactState],
    pub(super) sqrt_reduced_mass: &'a mut [f64],
}

impl<'a> RowPart<'a> {
    /// The pairs before `at` and those from it on.
    pub(super) fn split_at(self, at: usize) -> (RowPart<'a>, RowPart<'a>) {
        let (pa, pb) = self.pairs.split_at_mut(at);
        let (sa, sb) = self.state.split_at_mut(at);
        let (ra, rb) = self.sqrt_reduced_mass.split_at_mut(at);
        let a = RowPart {
            pairs: pa,
            state: sa,
            sqrt_reduced_mass: ra,
        };
        let b = RowPart {
            pairs: pb,
            state: sb,
            sqrt_reduced_mass: rb,
        };
        (a, b)
    }
}

/// Call `work` on chunks of about [`REBUILD_CHUNK`] rows of `range` with their pairs, halving
/// into `rayon::join` tasks while `parallel` (the rows are independent, so the result does not
/// depend on the chunks).
pub(super) fn row_chunks(
    rows: &[u32],
    range: std::ops::Range<usize>,
    part: RowPart,
    parallel: bool,
    work: &(impl Fn(std::ops::Range<usize>, RowPart) + Sync),
) {
    if range.len() <= REBUILD_CHUNK || !parallel {
        return work(range, part);
    }
    let mid = range.start + range.len() / 2;
    let (a, b) = part.split_at((rows[mid] - rows[range.start]) as usize);
    rayon::join(
        || row_chunks(rows, range.start..mid, a, true, work),
        || row_chunks(rows, mid..range.end, b, true, work),
    );
}
