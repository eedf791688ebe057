//! Contact detection: a cell list builds a Verlet list of candidate pairs within
//! `r_i + r_j + skin`; it is rebuilt only when some particle has moved more than half the skin
//! since the last build. Pairs are kept sorted by `(i, j)`, so that the force loop sums in an
//! order independent of how the cells were scanned, and contact history carries over a rebuild
//! row by row, without hashing.

use crate::contact::ContactState;
use crate::math::Vec3;
use bevy_ecs::prelude::*;

/// How distances are measured: plain space, or a periodic box (minimum image).
pub trait Space: Sync {
    /// Vector from `a` to `b`.
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3;
    /// `(size, size / 2)` of a periodic box whose minimum image [`Space::delta`] takes
    /// ([`PeriodicSpace::image`]); `None` when `delta` is the plain difference.
    fn periodic_box(&self) -> Option<(Vec3, Vec3)>;
    /// A position moved less than a box length brought back into the space
    /// ([`PeriodicSpace::wrap`]; unchanged in free space).
    fn wrap(&self, x: Vec3) -> Vec3;
}

/// Non-periodic space (die and open containers).
#[derive(Debug, Clone, Copy)]
pub struct FreeSpace;

impl Space for FreeSpace {
    #[inline(always)]
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        b - a
    }
    #[inline(always)]
    fn periodic_box(&self) -> Option<(Vec3, Vec3)> {
        None
    }
    #[inline(always)]
    fn wrap(&self, x: Vec3) -> Vec3 {
        x
    }
}

/// Periodic box [0, l) with minimum-image distances.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct PeriodicSpace {
    /// Box size, m.
    pub size: Vec3,
    /// size / 2.
    pub half: Vec3,
}

impl PeriodicSpace {
    /// A periodic space of `size`.
    pub fn new(size: Vec3) -> Self {
        PeriodicSpace {
            size,
            half: size * 0.5,
        }
    }

    /// Minimum image of a separation `d` whose components lie within ±1.5 box lengths (true
    /// for positions kept in the box by [`PeriodicSpace::wrap`] and moved less than half a box
    /// since). Comparisons instead of `round`, which is a library call on baseline x86-64.
    #[inline(always)]
    pub fn image(&self, mut d: Vec3) -> Vec3 {
        for k in 0..3 {
            let x = d[k];
            d[k] = if x > self.half[k] {
                x - self.size[k]
            } else if x < -self.half[k] {
                x + self.size[k]
            } else {
                x
            };
        }
        d
    }

    /// Bring a position that left the box by less than a box length back into [0, l).
    #[inline(always)]
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for k in 0..3 {
            if x[k] >= self.size[k] {
                x[k] -= self.size[k];
            } else if x[k] < 0.0 {
                x[k] += self.size[k];
            }
        }
        x
    }
}

impl Space for PeriodicSpace {
    #[inline(always)]
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        self.image(b - a)
    }
    #[inline(always)]
    fn periodic_box(&self) -> Option<(Vec3, Vec3)> {
        Some((self.size, self.half))
    }
    #[inline(always)]
    fn wrap(&self, x: Vec3) -> Vec3 {
        PeriodicSpace::wrap(self, x)
    }
}

/// Candidate pairs with their contact history and last normal force.
#[derive(Resource, Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
pub struct ContactList {
    /// Pairs `(i, j)`, `i < j`, sorted.
    pub pairs: Vec<(u32, u32)>,
    /// History of each pair's contact.
    pub state: Vec<ContactState>,
    /// Normal force of each pair at the last evaluation, N (positive = repulsive).
    pub force: Vec<f64>,
    /// Pairs `row_start[i]..row_start[i + 1]` are particle i's pairs `(i, j)`, `j > i`
    /// (built with the list; rebuilt after a checkpoint is read).
    #[serde(skip)]
    pub row_start: Vec<u32>,
    /// The force loop's fixed blocks of particles (built by it when it needs them).
    #[serde(skip)]
    pub blocks: PairBlocks,
    /// √(m_i m_j / (m_i + m_j)) of each pair (unscaled masses), √kg.
    pub sqrt_reduced_mass: Vec<f64>,
    /// Number of particles the pairs were built for (every index is below it).
    pub built_for: usize,
    // scratch for rebuilds, kept to avoid re-allocation
    #[serde(skip)]
    new_pairs: Vec<(u32, u32)>,
    #[serde(skip)]
    new_state: Vec<ContactState>,
    #[serde(skip)]
    new_cursor: Vec<u32>,
    #[serde(skip)]
    new_row_start: Vec<u32>,
}

/// Whether some `x[i]` lies farther than `√limit` from `reference[i]` in `space` (monomorphised
/// per space, so the per-particle test has no branch on the container).
fn moved_beyond<S: Space>(
    space: &S,
    x: &[Vec3],
    reference: &[Vec3],
    limit: f64,
    threads: usize,
) -> bool {
    let moved = |(a, b): (&Vec3, &Vec3)| space.delta(b, a).norm_squared() > limit;
    if threads > 1 && x.len() >= PARALLEL_FROM {
        use rayon::prelude::*;
        x.par_iter().zip(reference).any(moved)
    } else {
        x.iter().zip(reference).any(moved)
    }
}

/// The cell grid of one rebuild, with positions and radii in cell order. Its axes, sizes and
/// coordinates (and the x, y, z of the scans' comments) are the grid's ([`grid_axes`]).
struct Grid<'a> {
    dims: [usize; 3],
    periodic: bool,
    /// Whether images come from the cell shifts (else the space's minimum image, pair by pair).
    shifts: bool,
    size: Vec3,
    start: &'a [u32],
    /// Particle indices, coordinates (one array per axis) and radii in cell order, each with
    /// [`SCAN_PAD`] entries past the last particle (read, never kept, by the vector scan).
    items: &'a [u32],
    x: [&'a [f64]; 3],
    r: &'a [f64],
    skin: f64,
    /// Scan with AVX2 (the machine has it and POPCNT; free-space distances).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    vector: bool,
}

/// A vector in the cell grid's axes: the grid's axis k is the physical axis 2 − k (its own
/// inverse). The cells' memory order runs fastest along the grid's last axis, so the grid's cells
/// follow the particles' numbering (`sim::spatial_order`: x fastest, then y, then z): the cells
/// scanned in order meet their particles' rows in about increasing order, and the rebuild's
/// scatter of the pairs into rows stays local. Distances are summed in the physical order (x,
/// y, z), so the list is the same pairs as a grid in the physical axes finds.
fn grid_axes(v: Vec3) -> Vec3 {
    Vec3::new(v.z, v.y, v.x)
}

/// Entries past the last particle in the arrays the cell scan reads.
const SCAN_PAD: usize = 4;

impl Grid<'_> {
    /// The neighbour cells of cell `c` with a larger index, each once, with the shift that
    /// brings the cell's particles to their image next to `c` (a half stencil: every pair of
    /// neighbouring cells is visited once, from its lower cell). Every periodic axis has at
    /// least three cells (see [`Grid::scan`]), so a neighbour cell has a single image.
    #[inline]
    fn upper_neighbours(&self, c: usize, at: [usize; 3], out: &mut [(usize, Vec3); 26]) -> usize {
        let [_, dy, dz] = self.dims;
        // per axis: the neighbouring coordinates and their shifts, without duplicates
        let axis = |k: usize| {
            let d = self.dims[k] as isize;
            let mut q = [(0usize, 0.0f64); 3];
            let mut m = 0;
            for o in [-1isize, 0, 1] {
                let v = at[k] as isize + o;
                let (v, shift) = if v < 0 {
                    (v + d, -self.size[k])
                } else if v >= d {
                    (v - d, self.size[k])
                } else {
                    (v, 0.0)
                };
                if (self.periodic || shift == 0.0) && !q[..m].iter().any(|e| e.0 == v as usize) {
                    q[m] = (v as usize, if self.shifts { shift } else { 0.0 });
                    m += 1;
                }
            }
            (q, m)
        };
        let ((qx, mx), (qy, my), (qz, mz)) = (axis(0), axis(1), axis(2));
        let mut m = 0;
        for &(x, sx) in &qx[..mx] {
            for &(y, sy) in &qy[..my] {
                for &(z, sz) in &qz[..mz] {
                    let cc = (x * dy + y) * dz + z;
                    if cc > c {
                        out[m] = (cc, Vec3::new(sx, sy, sz));
                        m += 1;
                    }
                }
            }
        }
        m
    }

    /// The candidate pairs of particle indices whose lower cell lies in `cells`, each pair's
    /// two indices in either order (the rows order them). A periodic box with an axis of fewer than three cells takes minimum images pair by pair
    /// (`S = PeriodicSpace`); otherwise the images come from the cell shifts (`S = FreeSpace`).
    ///
    /// Neighbour cells that follow each other in memory with the same shift (a column along
    /// z) are scanned as one run of particles, and a candidate is appended without a branch:
    /// with about three particles per cell, loop exits and the rare hits would otherwise
    /// mispredict once per cell.
    fn scan<S: Space>(&self, space: &S, cells: std::ops::Range<usize>, out: &mut Vec<(u32, u32)>) {
        #[cfg(target_arch = "x86_64")]
        if self.vector {
            // SAFETY: `vector` is set only on a machine with AVX2 and POPCNT, and only for free-space
            // distances (the cell shifts give the images)
            unsafe { self.scan_avx2(cells, out) };
            return self.trim(out);
        }
        self.scan_in(space, cells, out);
        self.trim(out);
    }

    /// The cell coordinates of cell `c`.
    fn cell_at(&self, c: usize) -> [usize; 3] {
        let [_, dy, dz] = self.dims;
        [c / (dy * dz), (c / dz) % dy, c % dz]
    }

    /// `at`, the coordinates of a cell, moved on to the next cell in memory order (no division
    /// per cell); the coordinates it had.
    #[inline(always)]
    fn advance(&self, at: &mut [usize; 3]) -> [usize; 3] {
        let here = *at;
        at[2] += 1;
        if at[2] == self.dims[2] {
            at[2] = 0;
            at[1] += 1;
            if at[1] == self.dims[1] {
                at[1] = 0;
                at[0] += 1;
            }
        }
        here
    }

    /// The buffer is kept for the next rebuild: cap the slack its growth by doubling left.
    fn trim(&self, out: &mut Vec<(u32, u32)>) {
        if out.capacity() > out.len() + out.len() / 8 + 64 {
            out.shrink_to(out.len() + out.len() / 16 + 64);
        }
    }

    /// The runs of particles `(b0, b1, shift)` of cell `c`'s upper neighbour cells, merged
    /// while they are contiguous in the cell order and share a shift, and which of them (if
    /// any) starts right after the cell itself without a shift (the next cell along z).
    ///
    /// A cell whose 26 neighbours are all inside the grid (none an image through a face of
    /// the box; in free space the side below along x may be missing) has the same five runs of cells everywhere: the next cell along z, and
    /// the columns of three along z at y + 1 and at x + 1, y − 1 … y + 1, all without a shift.
    /// Consecutive cells hold consecutive particles, so those runs are read from `start`
    /// directly (the same particles as the general path's merged runs).
    #[inline(always)]
    fn runs(
        &self,
        c: usize,
        at: [usize; 3],
        near: &mut [(usize, Vec3); 26],
        runs: &mut [(usize, usize, Vec3); 27],
    ) -> (usize, Option<usize>) {
        let [dx, dy, dz] = self.dims;
        // (in a periodic box the cell below along x must not be an image through the face:
        // that image would have a larger index and belong to the half stencil)
        if at[0] + 2 <= dx
            && (at[0] >= 1 || !self.periodic)
            && (1..dy - 1).contains(&at[1])
            && (1..dz - 1).contains(&at[2])
        {
            let column = |first: usize| {
                (
                    self.start[first - 1] as usize,
                    self.start[first + 2] as usize,
                    Vec3::zeros(),
                )
            };
            let (next, yz) = (c + 1, c + dz);
            let xy = c + dy * dz;
            runs[0] = (
                self.start[next] as usize,
                self.start[next + 1] as usize,
                Vec3::zeros(),
            );
            runs[1] = column(yz);
            runs[2] = column(xy - dz);
            runs[3] = column(xy);
            runs[4] = column(xy + dz);
            return (5, Some(0));
        }
        let m = self.upper_neighbours(c, at, near);
        let mut k = 0;
        for &(cc, shift) in &near[..m] {
            let (b0, b1) = (self.start[cc] as usize, self.start[cc + 1] as usize);
            if k > 0 && runs[k - 1].1 == b0 && runs[k - 1].2 == shift {
                runs[k - 1].1 = b1;
            } else if b0 < b1 {
                runs[k] = (b0, b1, shift);
                k += 1;
            }
        }
        let a1 = self.start[c + 1] as usize;
        let next = runs[..k]
            .iter()
            .position(|&(b0, _, shift)| b0 == a1 && shift == Vec3::zeros());
        (k, next)
    }

    /// The scan one candidate at a time: each particle of the cell against its own cell's
    /// later particles and the runs of the upper neighbour cells.
    fn scan_in<S: Space>(
        &self,
        space: &S,
        cells: std::ops::Range<usize>,
        out: &mut Vec<(u32, u32)>,
    ) {
        out.clear();
        self.each_cell(cells, |a0, a1, runs, next| {
            for a in a0..a1 {
                let (cut_a, ia) = (self.r[a] + self.skin, self.items[a]);
                // the own cell's later particles, and the next cell along z when it follows
                // without a shift
                let x_a = Vec3::new(self.x[0][a], self.x[1][a], self.x[2][a]);
                let own_end = next.map_or(a1, |q| runs[q].1);
                self.visit(space, &x_a, cut_a, ia, a + 1, own_end, out);
                for (q, &(b0, b1, shift)) in runs.iter().enumerate() {
                    if Some(q) != next {
                        let xa = x_a - shift;
                        self.visit(space, &xa, cut_a, ia, b0, b1, out);
                    }
                }
            }
        });
    }

    /// `visit(a0, a1, runs, next)` for each non-empty cell of `cells`: its particles
    /// `a0..a1` in the cell order, the runs of its upper neighbour cells and which of them
    /// continues the cell itself ([`Grid::runs`]). Inlined into each scan, so a scan compiled
    /// for AVX2 has its loop compiled so too.
    #[inline(always)]
    fn each_cell(
        &self,
        cells: std::ops::Range<usize>,
        mut visit: impl FnMut(usize, usize, &[(usize, usize, Vec3)], Option<usize>),
    ) {
        let mut near = [(0usize, Vec3::zeros()); 26];
        let mut runs = [(0usize, 0usize, Vec3::zeros()); 27];
        let mut at = self.cell_at(cells.start);
        for c in cells {
            let here = self.advance(&mut at);
            let (a0, a1) = (self.start[c] as usize, self.start[c + 1] as usize);
            if a0 == a1 {
                continue;
            }
            let (k, next) = self.runs(c, here, &mut near, &mut runs);
            visit(a0, a1, &runs[..k], next);
        }
    }

    /// The candidates `(min, max)` of particle `ia` at `xa` (cut `r_a + skin`) among the
    /// particles `b0..b1` of the cell order, appended to `out` without a branch per candidate.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn visit<S: Space>(
        &self,
        space: &S,
        xa: &Vec3,
        cut_a: f64,
        ia: u32,
        b0: usize,
        b1: usize,
        out: &mut Vec<(u32, u32)>,
    ) {
        out.reserve(b1 - b0);
        let (buf, mut len) = (out.as_mut_ptr(), out.len());
        for b in b0..b1 {
            let xb = Vec3::new(self.x[0][b], self.x[1][b], self.x[2][b]);
            let d = space.delta(xa, &xb);
            let cut = cut_a + self.r[b];
            let ib = self.items[b];
            // SAFETY: `len` stays below the capacity reserved for this run
            unsafe { buf.add(len).write((ia.min(ib), ia.max(ib))) };
            // summed in the physical axes' order x, y, z (`grid_axes`)
            let d2 = d.z * d.z + d.y * d.y + d.x * d.x;
            len += (d2 < cut * cut) as usize;
        }
        // SAFETY: the first `len` entries are written
        unsafe { out.set_len(len) };
    }

    /// [`Grid::scan`] with AVX2, in free space (the cell shifts give the images): a cell's
    /// particles four at a time, one per lane, against each candidate of the own cell and the
    /// neighbour runs in turn (its coordinates broadcast). Every lane does the scalar scan's
    /// arithmetic for its pair — `x_b − (x_a − shift)`, the squares summed in the same order,
    /// `(r_a + skin) + r_b` — so the pairs are the same. The hits of one candidate, as pairs
    /// (lane's particle, candidate), are packed to the front by a permutation from [`COMPRESS`]
    /// and appended without a branch. A loop over a run of candidates exits once per group of
    /// four particles of the cell, not once per particle.
    ///
    /// # Safety
    /// The machine has AVX2 and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt")]
    unsafe fn scan_avx2(&self, cells: std::ops::Range<usize>, out: &mut Vec<(u32, u32)>) {
        use std::arch::x86_64::*;
        out.clear();
        let lane = _mm256_setr_epi64x(0, 1, 2, 3);
        let skin = _mm256_set1_pd(self.skin);
        debug_assert!(
            self.items.len() == self.r.len() && self.x.iter().all(|x| x.len() == self.r.len())
        );
        self.each_cell(cells, |a0, a1, runs, next| {
            let own_end = next.map_or(a1, |q| runs[q].1);
            let others: usize = runs
                .iter()
                .enumerate()
                .filter(|&(q, _)| Some(q) != next)
                .map(|(_, &(b0, b1, _))| b1 - b0)
                .sum();
            let mut g = a0;
            while g < a1 {
                // room for every candidate's four-pair store
                out.reserve(4 * (own_end - g + others) + SCAN_PAD);
                // SAFETY: AVX2 as the caller guarantees; the loads of lanes g..g + 4 and of
                // the candidates read below `a1 + SCAN_PAD ≤ len` (SCAN_PAD entries past the
                // last particle); a candidate's store writes four pairs at `len`, which grows
                // by at most four a candidate, within the room reserved above
                unsafe {
                    let (buf, mut len) = (out.as_mut_ptr(), out.len());
                    // lanes past the cell's last particle get a cut of NaN, which no
                    // distance is below
                    let valid = _mm256_cmpgt_epi64(_mm256_set1_epi64x((a1 - g) as i64), lane);
                    let xa = [0, 1, 2].map(|d| _mm256_loadu_pd(self.x[d].as_ptr().add(g)));
                    let cut_a = _mm256_blendv_pd(
                        _mm256_set1_pd(f64::NAN),
                        _mm256_add_pd(_mm256_loadu_pd(self.r.as_ptr().add(g)), skin),
                        _mm256_castsi256_pd(valid),
                    );
                    // the lanes' particles in the even u32 of four pairs (a, b)
                    let ia = _mm256_cvtepu32_epi64(_mm_loadu_si128(
                        self.items.as_ptr().add(g) as *const __m128i
                    ));
                    // the hits of lanes `mask` with candidate b, seen from lanes at `xa`
                    let mut test = |xa: &[__m256d; 3], b: usize, mask: Option<__m256i>| {
                        let d = [0, 1, 2].map(|d| {
                            _mm256_sub_pd(_mm256_broadcast_sd(&*self.x[d].as_ptr().add(b)), xa[d])
                        });
                        let cut =
                            _mm256_add_pd(cut_a, _mm256_broadcast_sd(&*self.r.as_ptr().add(b)));
                        // summed in the physical axes' order x, y, z (`grid_axes`)
                        let d2 = _mm256_add_pd(
                            _mm256_add_pd(_mm256_mul_pd(d[2], d[2]), _mm256_mul_pd(d[1], d[1])),
                            _mm256_mul_pd(d[0], d[0]),
                        );
                        let mut hit = _mm256_cmp_pd::<_CMP_LT_OQ>(d2, _mm256_mul_pd(cut, cut));
                        if let Some(mask) = mask {
                            hit = _mm256_and_pd(hit, _mm256_castsi256_pd(mask));
                        }
                        let m = _mm256_movemask_pd(hit) as usize;
                        let ib = _mm256_set1_epi32(*self.items.get_unchecked(b) as i32);
                        let pairs = _mm256_blend_epi32::<0b1010_1010>(ia, ib);
                        let packed = _mm256_permutevar8x32_epi32(
                            pairs,
                            _mm256_loadu_si256(COMPRESS[m].as_ptr() as *const __m256i),
                        );
                        _mm256_storeu_si256(buf.add(len) as *mut __m256i, packed);
                        len += m.count_ones() as usize;
                    };
                    // the own cell's later particles (lane l pairs with b when g + l < b),
                    // then the next cell along z when it follows without a shift
                    for b in g + 1..own_end {
                        let later = _mm256_cmpgt_epi64(_mm256_set1_epi64x((b - g) as i64), lane);
                        test(&xa, b, Some(later));
                    }
                    for (q, &(b0, b1, shift)) in runs.iter().enumerate() {
                        if Some(q) != next {
                            let xs =
                                [0, 1, 2].map(|d| _mm256_sub_pd(xa[d], _mm256_set1_pd(shift[d])));
                            for b in b0..b1 {
                                test(&xs, b, None);
                            }
                        }
                    }
                    out.set_len(len);
                }
                g += 4;
            }
        });
    }
}

/// For each 4-bit mask of hits, the permutation of eight u32 (four pairs) that moves the hit
/// pairs to the front in order.
#[cfg(target_arch = "x86_64")]
static COMPRESS: [[u32; 8]; 16] = {
    let mut t = [[0u32; 8]; 16];
    let mut m = 0;
    while m < 16 {
        let (mut k, mut l) = (0, 0);
        while l < 4 {
            if m & (1 << l) != 0 {
                t[m][2 * k] = 2 * l as u32;
                t[m][2 * k + 1] = 2 * l as u32 + 1;
                k += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// Sort one row of pairs `(i, j)` (the same i) by j. A row of at most eight pairs (rows
/// average about five) goes through a sorting network on `(j, i)` packed in a u64, without a
/// branch on the data: an insertion sort's comparisons mispredict. Longer rows take the
/// standard sort. The pairs of a row are distinct, so either gives the same order.
#[inline]
fn sort_row(row: &mut [(u32, u32)]) {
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
fn root_reduced_masses(pairs: &[(u32, u32)], m: &[f64], out: &mut [f64], vector: bool) {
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
unsafe fn root_reduced_masses_avx2(pairs: &[(u32, u32)], m: &[f64], out: &mut [f64]) -> usize {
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

/// `v` := `of(j)` for the particles `j` of `items` (in cell order), then [`SCAN_PAD`] zeros;
/// with `parallel` in rayon tasks (the same values).
fn in_cell_order(
    v: &mut Vec<f64>,
    items: &[u32],
    parallel: bool,
    of: impl Fn(usize) -> f64 + Sync,
) {
    v.clear();
    if parallel {
        use rayon::prelude::*;
        v.par_extend(items.par_iter().map(|&j| of(j as usize)));
    } else {
        v.extend(items.iter().map(|&j| of(j as usize)));
    }
    v.extend([0.0; SCAN_PAD]);
}

/// The most cells a grid over `particles` particles gets: about 8 a particle, so that a stray
/// particle, or a region much larger than its particles, cannot blow up memory.
pub(crate) fn max_grid_cells(particles: usize) -> f64 {
    (8 * particles).max(27) as f64
}

/// The cells along each axis of a grid over a box of extent `ext` (finite) whose cells are at
/// least `cell` (> 0) wide: `cell`, grown by half until the grid has at most `max_cells` cells
/// (the Verlet list's cell list and the loose cloud's; a grid only finds neighbours, so a
/// coarser one finds the same pairs).
pub(crate) fn grid_dims(ext: &Vec3, mut cell: f64, max_cells: f64) -> [usize; 3] {
    let cells_for = |c: f64| {
        (0..3)
            .map(|k| (ext[k] / c).floor().max(1.0))
            .product::<f64>()
    };
    while cells_for(cell) > max_cells {
        cell *= 1.5;
    }
    [0, 1, 2].map(|k| ((ext[k] / cell).floor() as usize).max(1))
}

/// `v` at length `len`, keeping what it holds (the caller overwrites every entry) and filling
/// only room it did not have with `fill`: a rebuild reuses the last-but-one list's arrays
/// without writing each entry twice.
fn reuse<T: Clone>(v: &mut Vec<T>, len: usize, fill: T) {
    v.truncate(len);
    v.resize(len, fill);
}

/// `len` contacts in the default state, allocated zeroed (the default state is all zero bits:
/// 0.0 and false) instead of written: a large array comes straight from the system as pages it
/// backs only when written, so a list whose force loop never writes its history (without
/// `carry_history` in [`VerletList::rebuild`]) costs neither the fill nor the resident memory.
fn default_states(len: usize) -> Vec<ContactState> {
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
struct RowPart<'a> {
    pairs: &'a mut [(u32, u32)],
    state: &'a mut [ContactState],
    sqrt_reduced_mass: &'a mut [f64],
}

impl<'a> RowPart<'a> {
    /// The pairs before `at` and those from it on.
    fn split_at(self, at: usize) -> (RowPart<'a>, RowPart<'a>) {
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
fn row_chunks(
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

/// The particle count from which a rebuild's serial parts run in two halves with threads (the
/// integration's and the displacement check's threshold too).
pub const PARALLEL_FROM: usize = 8192;

/// Particles per task of a Verlet rebuild.
pub const REBUILD_CHUNK: usize = 512;

/// The Verlet list's bookkeeping.
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct VerletList {
    /// Skin distance, m.
    pub skin: f64,
    /// Positions at the last build.
    pub reference: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
    /// Force a rebuild at the next check (after particles were moved by hand).
    pub dirty: bool,
    /// The product of the affine contractions since the last build (1 at a build; see
    /// [`VerletList::contract`]).
    pub contraction: f64,
    /// The largest radius at the last build, m.
    pub r_max: f64,
    /// The largest squared displacement from `reference` (m²), measured by the last
    /// integration; `None` when unknown (the check then measures it).
    #[serde(skip)]
    pub moved: Option<f64>,
    #[serde(skip)]
    cell_start: Vec<u32>,
    #[serde(skip)]
    cell_items: Vec<u32>,
    #[serde(skip)]
    cell_of: Vec<u32>,
    #[serde(skip)]
    cell_fill: Vec<u32>,
    #[serde(skip)]
    chunk_pairs: Vec<Vec<(u32, u32)>>,
    /// With threads, each chunk's pairs whose row is in the second half (the rest stay in
    /// `chunk_pairs`), so that each half's counting sort reads its own pairs only.
    #[serde(skip)]
    chunk_high: Vec<Vec<(u32, u32)>>,
    /// Scan the cells one candidate at a time even on a machine with AVX2 (the same list;
    /// for tests and comparisons).
    #[serde(skip)]
    pub scalar_scan: bool,
    #[serde(skip)]
    cell_x: [Vec<f64>; 3],
    #[serde(skip)]
    cell_r: Vec<f64>,
}

impl VerletList {
    /// A list with `skin` (m), built on first use.
    pub fn new(skin: f64) -> Self {
        VerletList {
            skin,
            reference: Vec::new(),
            builds: 0,
            dirty: true,
            contraction: 1.0,
            r_max: 0.0,
            moved: None,
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            cell_of: Vec::new(),
            cell_fill: Vec::new(),
            chunk_pairs: Vec::new(),
            chunk_high: Vec::new(),
            scalar_scan: false,
            cell_x: [Vec::new(), Vec::new(), Vec::new()],
            cell_r: Vec::new(),
        }
    }

    /// Whether some particle moved more than half the skin since the last build (through a
    /// periodic face, by its minimum image): from the displacement the last integration
    /// measured, else by measuring it (on `threads` threads).
    pub fn needs_rebuild(
        &self,
        x: &[Vec3],
        periodic: Option<&PeriodicSpace>,
        threads: usize,
    ) -> bool {
        if self.dirty || self.reference.len() != x.len() {
            return true;
        }
        let limit = self.allowed_displacement().powi(2);
        if let Some(moved) = self.moved {
            return moved > limit;
        }
        match periodic {
            Some(p) => moved_beyond(p, x, &self.reference, limit, threads),
            None => moved_beyond(&FreeSpace, x, &self.reference, limit, threads),
        }
    }

    /// How far (m) every particle may move from its reference before a pair outside the list
    /// could touch: half the skin, less what the affine contractions since the build took from
    /// it. A pair left out was at least `c + skin` apart (c = r_i + r_j ≤ 2 r_max); contracted
    /// by the factor F it is `F (c + skin)` apart in the moving frame, so it stays apart while
    /// the particles moved less than `(F skin − (1 − F) 2 r_max) / 2` each (0: rebuild).
    pub fn allowed_displacement(&self) -> f64 {
        let f = self.contraction;
        (0.5 * (f * self.skin - (1.0 - f) * 2.0 * self.r_max)).max(0.0)
    }

    /// The particles and the box were contracted affinely about the origin by `factor` (< 1,
    /// every position multiplied by it): the references follow, so displacements stay measured
    /// in the contracting frame, and the shrinking distances are charged to the skin
    /// ([`VerletList::allowed_displacement`]) instead of forcing a rebuild every step.
    pub fn contract(&mut self, factor: f64) {
        for r in &mut self.reference {
            *r *= factor;
        }
        self.contraction *= factor;
        // |F x − F x₀| = F |x − x₀|: the last measured displacement scales too
        if let Some(m) = &mut self.moved {
            *m *= factor * factor;
        }
    }

    /// Rebuild the candidate pairs from positions `x`, radii `r` and masses `m`, carrying the
    /// history of surviving pairs over with `carry_history` (else every pair gets the default
    /// state, in a zeroed array that is never written: for a force loop that runs without it,
    /// `crate::params::StepParams::history`).
    /// `periodic` is the box size for a periodic container. The passes run on `threads`
    /// threads; the list is the same for any count.
    #[allow(clippy::too_many_arguments)]
    pub fn rebuild(
        &mut self,
        x: &[Vec3],
        r: &[f64],
        m: &[f64],
        periodic: Option<Vec3>,
        contacts: &mut ContactList,
        carry_history: bool,
        threads: usize,
    ) {
        let n = x.len();
        self.builds += 1;
        self.dirty = false;
        self.contraction = 1.0;
        self.moved = Some(0.0);
        if n == 0 {
            self.reference.clear();
            contacts.pairs.clear();
            contacts.state.clear();
            contacts.force.clear();
            contacts.sqrt_reduced_mass.clear();
            contacts.row_start.clear();
            contacts.row_start.push(0);
            contacts.blocks.built_for = None;
            contacts.built_for = 0;
            return;
        }
        let r_max = r.iter().cloned().fold(0.0, f64::max);
        self.r_max = r_max;
        let reach = 2.0 * r_max + self.skin;
        // grid
        let (lo, ext) = match periodic {
            Some(l) => (Vec3::zeros(), l),
            None => {
                let mut lo = x[0];
                let mut hi = x[0];
                for p in x {
                    lo = lo.inf(p);
                    hi = hi.sup(p);
                }
                (lo, (hi - lo).add_scalar(1e-12 + reach * 1e-9))
            }
        };
        // from here on in the grid's axes (`grid_axes`)
        let (lo, ext) = (grid_axes(lo), grid_axes(ext));
        let dims = grid_dims(&ext, reach, max_grid_cells(n));
        let ncell = dims[0] * dims[1] * dims[2];
        let scale: [f64; 3] = [0, 1, 2].map(|k| dims[k] as f64 / ext[k]);
        let coord = |p: &Vec3, k: usize| -> usize {
            let mut y = grid_axes(*p)[k] - lo[k];
            if periodic.is_some() && !(0.0..ext[k]).contains(&y) {
                // positions are kept in the box; this is for a caller that did not
                y = y.rem_euclid(ext[k]);
            }
            // a negative float casts to 0, so the clamp covers both ends
            ((y * scale[k]) as usize).min(dims[k] - 1)
        };
        // the rows in two halves with threads: each half's counting sort below takes its own
        // pairs, which each scan task sets apart, and each half is finished by the thread that
        // placed it; with two threads that own halves of the force loop's rows, at their split
        // (the last list's: the same particles, the next split near it), so that a thread
        // writes the pairs it then computes
        let owned = contacts.blocks.split.row;
        let split = if crate::workers::owns_halves(threads, n) && (1..n).contains(&owned) {
            owned
        } else if threads > 1 && n >= PARALLEL_FROM {
            n / 2
        } else {
            n
        };
        // cells scanned in chunks of about REBUILD_CHUNK particles, in parallel tasks joined in
        // order: the list is the same for any number of threads
        let cells_per_chunk = (ncell * REBUILD_CHUNK).div_ceil(n).max(1);
        let chunks = ncell.div_ceil(cells_per_chunk);
        // with two threads the passes after the scan in two halves at `split`, the first on
        // this thread (rayon's first task), and with several chunks of cells those up to the
        // scan too: the cells follow the particles' numbering, so each thread reads mostly the
        // particles it updates and the cells it then scans
        let two_halves = split < n && threads == 2;
        let halves = two_halves && chunks > 1;
        let parallel = threads > 1 && n >= PARALLEL_FROM;
        let cell_id =
            |p: &Vec3| ((coord(p, 0) * dims[1] + coord(p, 1)) * dims[2] + coord(p, 2)) as u32;
        // the positions the next displacement checks measure from (read in the integration by
        // the thread that updates the particle), and the particles' cells
        if halves {
            reuse(&mut self.reference, n, Vec3::zeros());
            reuse(&mut self.cell_of, n, 0);
            let (ra, rb) = self.reference.split_at_mut(split);
            let (ca, cb) = self.cell_of.split_at_mut(split);
            let half = |reference: &mut [Vec3], cells: &mut [u32], x: &[Vec3]| {
                reference.copy_from_slice(x);
                cells.iter_mut().zip(x).for_each(|(c, p)| *c = cell_id(p));
            };
            rayon::join(|| half(ra, ca, &x[..split]), || half(rb, cb, &x[split..]));
        } else {
            self.reference.clear();
            self.reference.extend_from_slice(x);
            if parallel {
                use rayon::prelude::*;
                x.par_iter()
                    .map(cell_id)
                    .collect_into_vec(&mut self.cell_of);
            } else {
                self.cell_of.clear();
                self.cell_of.extend(x.iter().map(cell_id));
            }
        }
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        // SCAN_PAD entries past the last particle, read (never kept) by the vector scan
        self.cell_items.clear();
        self.cell_items.resize(n + SCAN_PAD, 0);
        self.cell_fill.clear();
        self.cell_fill.extend_from_slice(&self.cell_start[..ncell]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.cell_items[self.cell_fill[c as usize] as usize] = i as u32;
            self.cell_fill[c as usize] += 1;
        }
        // coordinates and radii in cell order: the scan reads each neighbour cell
        // contiguously, and the vector scan four candidates with one load per quantity
        let items = &self.cell_items[..n];
        // the scan's halves: chunks before `first_high` on this thread
        let first_high = if halves {
            (self.cell_of[split] as usize / cells_per_chunk).clamp(1, chunks - 1)
        } else {
            chunks
        };
        if halves {
            // the four arrays in one pass a half, each half the items of its scan's cells
            let at = self.cell_start[first_high * cells_per_chunk] as usize;
            let [cx, cy, cz] = &mut self.cell_x;
            let cr = &mut self.cell_r;
            for v in [&mut *cx, &mut *cy, &mut *cz, &mut *cr] {
                reuse(v, n + SCAN_PAD, 0.0);
                v[n..].fill(0.0);
            }
            let fill =
                |items: &[u32], cx: &mut [f64], cy: &mut [f64], cz: &mut [f64], cr: &mut [f64]| {
                    for (k, &j) in items.iter().enumerate() {
                        let (p, j) = (grid_axes(x[j as usize]), j as usize);
                        (cx[k], cy[k], cz[k], cr[k]) = (p[0], p[1], p[2], r[j]);
                    }
                };
            let (xa, xb) = cx.split_at_mut(at);
            let (ya, yb) = cy.split_at_mut(at);
            let (za, zb) = cz.split_at_mut(at);
            let (ra, rb) = cr.split_at_mut(at);
            rayon::join(
                || fill(&items[..at], xa, ya, za, ra),
                || fill(&items[at..], xb, yb, zb, rb),
            );
        } else {
            for (k, v) in self.cell_x.iter_mut().enumerate() {
                in_cell_order(v, items, parallel, |j| grid_axes(x[j])[k]);
            }
            in_cell_order(&mut self.cell_r, items, parallel, |j| r[j]);
        }
        let shifts = periodic.is_none() || dims.iter().all(|&d| d >= 3);
        #[cfg(target_arch = "x86_64")]
        let vector = shifts
            && !self.scalar_scan
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("popcnt");
        #[cfg(not(target_arch = "x86_64"))]
        let vector = false;
        let grid = Grid {
            dims,
            periodic: periodic.is_some(),
            shifts,
            size: ext,
            start: &self.cell_start,
            items: &self.cell_items,
            x: [&self.cell_x[0], &self.cell_x[1], &self.cell_x[2]],
            r: &self.cell_r,
            skin: self.skin,
            vector,
        };
        let mut chunk_pairs = std::mem::take(&mut self.chunk_pairs);
        let mut chunk_high = std::mem::take(&mut self.chunk_high);
        chunk_pairs.resize_with(chunks.max(chunk_pairs.len()), Vec::new);
        chunk_high.resize_with(chunks.max(chunk_high.len()), Vec::new);
        let scan = |c: usize, out: &mut Vec<(u32, u32)>, high: &mut Vec<(u32, u32)>| {
            let cells = c * cells_per_chunk..ncell.min((c + 1) * cells_per_chunk);
            match &periodic {
                Some(l) if !grid.shifts => {
                    grid.scan(&PeriodicSpace::new(grid_axes(*l)), cells, out)
                }
                _ => grid.scan(&FreeSpace, cells, out),
            }
            high.clear();
            if split < n {
                // in scan order on both sides
                out.retain(|&(a, b)| {
                    let low = (a.min(b) as usize) < split;
                    if !low {
                        high.push((a, b));
                    }
                    low
                });
            }
        };
        if halves {
            let (pa, pb) = chunk_pairs[..chunks].split_at_mut(first_high);
            let (ha, hb) = chunk_high[..chunks].split_at_mut(first_high);
            let run = |from: usize, pairs: &mut [Vec<(u32, u32)>], high: &mut [Vec<(u32, u32)>]| {
                for (c, (out, high)) in pairs.iter_mut().zip(high).enumerate() {
                    scan(from + c, out, high);
                }
            };
            rayon::join(|| run(0, pa, ha), || run(first_high, pb, hb));
        } else if threads > 1 && chunks > 1 {
            use rayon::prelude::*;
            chunk_pairs[..chunks]
                .par_iter_mut()
                .zip(chunk_high[..chunks].par_iter_mut())
                .enumerate()
                .for_each(|(c, (out, high))| scan(c, out, high));
        } else {
            for (c, (out, high)) in chunk_pairs[..chunks]
                .iter_mut()
                .zip(&mut chunk_high[..chunks])
                .enumerate()
            {
                scan(c, out, high);
            }
        }
        // group the pairs by row i, the smaller index (a counting sort; with threads the rows in
        // two halves, each half reading the pairs its scan tasks set apart for it: a row keeps
        // its pairs in scan order, so the list is the same either way)
        let (scanned, scanned_high) = (&chunk_pairs[..chunks], &chunk_high[..chunks]);
        let mut rows = std::mem::take(&mut contacts.new_row_start);
        // with threads each half of the rows is counted, summed, copied to its cursors and
        // placed by one thread: the arrays of a half stay in its core's cache from the counting
        // to the placing (far apart cores pay about 450 ns for each line the other one wrote)
        reuse(&mut rows, n + 1, 0);
        rows[0] = 0;
        let cursor = &mut contacts.new_cursor;
        reuse(cursor, n, 0);
        {
            // row i's count at counts[i - first], then the sums of the counts up to each row
            // of the half (every pair of `scanned` has its row among them)
            let count = |first: usize, counts: &mut [u32], scanned: &[Vec<(u32, u32)>]| {
                counts.fill(0);
                for out in scanned {
                    for &(a, b) in out {
                        counts[a.min(b) as usize - first] += 1;
                    }
                }
                for k in 1..counts.len() {
                    counts[k] += counts[k - 1];
                }
            };
            let (low, high) = rows[1..].split_at_mut(split);
            if split < n {
                rayon::join(
                    || count(0, low, scanned),
                    || count(split, high, scanned_high),
                );
            } else {
                count(0, low, scanned);
            }
        }
        // the first half's pairs; the second half's rows start there
        let at = rows[split];
        let total = at as usize + if split < n { rows[n] as usize } else { 0 };
        // every entry is written below (and in `finish`): only new room is initialised
        reuse(&mut contacts.new_pairs, total, (0, 0));
        {
            // rows first..first + cursor.len(), whose pairs start at `at` in the list, into `to`
            let place = |first: usize,
                         cursor: &mut [u32],
                         at: u32,
                         to: &mut [(u32, u32)],
                         scanned: &[Vec<(u32, u32)>]| {
                for out in scanned {
                    for &(a, b) in out {
                        let (i, j) = (a.min(b), a.max(b));
                        let c = &mut cursor[i as usize - first];
                        to[(*c - at) as usize] = (i, j);
                        *c += 1;
                    }
                }
            };
            let (c_low, c_high) = cursor.split_at_mut(split);
            let (p_low, p_high) = contacts.new_pairs.split_at_mut(at as usize);
            let (r_low, r_high) = rows.split_at_mut(split + 1);
            let r_low = &*r_low;
            if split < n {
                rayon::join(
                    || {
                        c_low.copy_from_slice(&r_low[..split]);
                        place(0, c_low, 0, p_low, scanned)
                    },
                    || {
                        // the second half's sums from the first half's total
                        for r in r_high.iter_mut() {
                            *r += at;
                        }
                        c_high[0] = at;
                        c_high[1..].copy_from_slice(&r_high[..n - split - 1]);
                        place(split, c_high, at, p_high, scanned_high)
                    },
                );
            } else {
                c_low.copy_from_slice(&r_low[..split]);
                place(0, c_low, 0, p_low, scanned);
            }
        }
        self.chunk_pairs = chunk_pairs;
        self.chunk_high = chunk_high;
        let old_n = contacts.built_for;
        if contacts.row_start.len() != old_n + 1
            || contacts.row_start[old_n] as usize != contacts.pairs.len()
        {
            contacts.index_rows(old_n);
        }
        let total = contacts.new_pairs.len();
        if carry_history {
            reuse(&mut contacts.new_state, total, ContactState::default());
        } else {
            contacts.new_state = default_states(total);
        }
        reuse(&mut contacts.sqrt_reduced_mass, total, 0.0);
        let (old_rows, old_pairs, old_state) =
            (&contacts.row_start, &contacts.pairs, &contacts.state);
        // row by row, in parallel chunks of rows: sort the row by j (the force loop's summation
        // order does not depend on the scan), carry the history of surviving pairs over (rows
        // are a few pairs long; not when the force loop runs without it: then every state is
        // the default, allocated so) and store √(m_i m_j / (m_i + m_j)) in a pass of its own
        #[cfg(target_arch = "x86_64")]
        let vector = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let vector = false;
        let finish = |range: std::ops::Range<usize>, rp: RowPart| {
            let base = rows[range.start] as usize;
            for p in range {
                let new = rows[p] as usize - base..rows[p + 1] as usize - base;
                sort_row(&mut rp.pairs[new.clone()]);
                if !carry_history {
                    continue;
                }
                let (old, first) = if p < old_n {
                    let first = old_rows[p] as usize;
                    (&old_pairs[first..old_rows[p + 1] as usize], first)
                } else {
                    (&[][..], 0)
                };
                // both rows sorted by j: walk the old one along the new one
                let mut k = 0;
                for (&(_, j), s) in rp.pairs[new.clone()].iter().zip(&mut rp.state[new.clone()]) {
                    while k < old.len() && old[k].1 < j {
                        k += 1;
                    }
                    *s = if k < old.len() && old[k].1 == j {
                        old_state[first + k]
                    } else {
                        ContactState::default()
                    };
                }
            }
            root_reduced_masses(rp.pairs, m, rp.sqrt_reduced_mass, vector);
        };
        let part = RowPart {
            pairs: &mut contacts.new_pairs,
            state: &mut contacts.new_state,
            sqrt_reduced_mass: &mut contacts.sqrt_reduced_mass,
        };
        if two_halves {
            // each half by the thread that placed it (rayon's first task on this thread)
            let (a, b) = part.split_at(rows[split] as usize);
            rayon::join(|| finish(0..split, a), || finish(split..n, b));
        } else {
            row_chunks(&rows, 0..n, part, threads > 1, &finish);
        }
        contacts.new_row_start = std::mem::replace(&mut contacts.row_start, rows);
        std::mem::swap(&mut contacts.pairs, &mut contacts.new_pairs);
        std::mem::swap(&mut contacts.state, &mut contacts.new_state);
        if !carry_history {
            // the last list's states: the next list without the history allocates its own
            contacts.new_state = Vec::new();
        }
        // the pairs' forces zeroed, each half by the thread that computes it
        if two_halves {
            reuse(&mut contacts.force, contacts.pairs.len(), 0.0);
            let (a, b) = contacts
                .force
                .split_at_mut(contacts.row_start[split] as usize);
            rayon::join(|| a.fill(0.0), || b.fill(0.0));
        } else {
            contacts.force.clear();
            contacts.force.resize(contacts.pairs.len(), 0.0);
        }
        // the blocks are indexed by the force loop when it needs them
        contacts.blocks.built_for = None;
        contacts.built_for = n;
    }
}

impl ContactList {
    /// Build the row index of the pairs (grouped by row) for `n` particles.
    pub fn index_rows(&mut self, n: usize) {
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        for &(i, _) in &self.pairs {
            self.row_start[i as usize + 1] += 1;
        }
        for p in 0..n {
            self.row_start[p + 1] += self.row_start[p];
        }
    }

    /// Index the pairs by the fixed blocks of [`PairBlocks`] for `n` particles; with
    /// `split_in_two`, also split the rows between two threads
    /// ([`crate::forces::SplitRows::build`]) while one thread indexes: the two read the
    /// list only, and each is otherwise a serial pass of the first step after a rebuild.
    pub fn index_blocks(&mut self, n: usize, split_in_two: bool) {
        if self.row_start.len() != n + 1 || self.row_start[n] as usize != self.pairs.len() {
            self.index_rows(n);
        }
        let (pairs, rows) = (&self.pairs, &self.row_start);
        if split_in_two {
            let mut split = std::mem::take(&mut self.blocks.split);
            let size = PairBlocks::size_for(n);
            rayon::join(
                || index_blocks_of(&mut self.blocks, pairs, rows, n),
                || split.build(pairs, rows, size),
            );
            self.blocks.split = split;
        } else {
            index_blocks_of(&mut self.blocks, pairs, rows, n);
        }
    }
}

/// [`ContactList::index_blocks`] into `bl` of the list `pairs` with rows `rows`, without a split
/// (`bl.split` is cleared).
fn index_blocks_of(bl: &mut PairBlocks, pairs: &[(u32, u32)], rows: &[u32], n: usize) {
    let size = PairBlocks::size_for(n);
    let count = n.div_ceil(size);
    bl.size = size;
    bl.pair_start.clear();
    bl.pair_start
        .extend((0..=count).map(|b| rows[(b * size).min(n)]));
    // cross pairs get slots in pair order; each particle's slots in increasing order
    // the j of block b's cross pairs, in pair order
    let cross_of = |b: usize| {
        let end = ((b + 1) * size) as u32;
        pairs[rows[b * size] as usize..rows[((b + 1) * size).min(n)] as usize]
            .iter()
            .filter(move |p| p.1 >= end)
            .map(|p| p.1 as usize)
    };
    bl.cross_start.clear();
    bl.cross_start.push(0);
    bl.col_start.clear();
    bl.col_start.resize(n + 1, 0);
    for b in 0..count {
        let mut slots = *bl.cross_start.last().unwrap();
        for j in cross_of(b) {
            bl.col_start[j + 1] += 1;
            slots += 1;
        }
        bl.cross_start.push(slots);
    }
    for p in 0..n {
        bl.col_start[p + 1] += bl.col_start[p];
    }
    let slots = bl.cross_start[count] as usize;
    bl.slot_place.clear();
    bl.slot_place.resize(slots, 0);
    bl.cursor.clear();
    bl.cursor.extend_from_slice(&bl.col_start[..n]);
    bl.owner.clear();
    bl.owner.resize(slots, 0);
    for (slot, j) in (0..count).flat_map(cross_of).enumerate() {
        let c = &mut bl.cursor[j];
        bl.slot_place[slot] = *c;
        bl.owner[*c as usize] = j as u32;
        *c += 1;
    }
    bl.cross_force.clear();
    bl.cross_force.resize(slots, Vec3::zeros());
    // the split of the rows between two threads is made when two threads take the force loop
    // (`SplitRows::built`)
    bl.split.clear();
    bl.built_for = Some(n);
}

/// Fixed blocks of consecutive particles for the force loop, so that its result does not depend
/// on the number of threads: a block's rows of pairs are one task, which adds the forces of the
/// pairs inside the block directly and stores those of its *cross* pairs `(i, j)`, j in a later
/// block, in a slot; then every particle adds the slots of its cross pairs in slot order. The
/// block size depends on the particle count only.
#[derive(Debug, Default, Clone)]
pub struct PairBlocks {
    /// The particle count the index was built for (`None`: stale).
    pub built_for: Option<usize>,
    /// Particles per block.
    pub size: usize,
    /// Pairs `pair_start[b]..pair_start[b + 1]` are block b's rows.
    pub pair_start: Vec<u32>,
    /// Slots `cross_start[b]..cross_start[b + 1]` are block b's cross pairs, in pair order.
    pub cross_start: Vec<u32>,
    /// `cross_force[col_start[p]..col_start[p + 1]]`: the forces of the cross pairs `(a, p)`,
    /// in slot order.
    pub col_start: Vec<u32>,
    /// The place in `cross_force` of each slot (a permutation: particle by particle, each
    /// particle's slots in slot order).
    pub slot_place: Vec<u32>,
    /// Force on j of each cross pair, N, by place (scratch of the force loop).
    pub cross_force: Vec<Vec3>,
    /// The particle of each place (the j of its cross pair).
    pub owner: Vec<u32>,
    /// The force loop left the cross pairs' forces to be added (see [`PairBlocks::add_pending`]).
    pub pending: bool,
    /// Force on j of each pair, N, when the force loop splits a single block between threads
    /// (scratch, see [`PairBlocks::SPLIT_FROM`]).
    pub pair_force: Vec<Vec3>,
    /// Where two threads split a single block (see [`PairBlocks::SPLIT_FROM`]).
    pub split: crate::forces::SplitRows,
    cursor: Vec<u32>,
}

impl PairBlocks {
    /// Add to `f`, the forces of particles `first..first + f.len()`, the forces of their cross
    /// pairs: each particle's summed from zero in slot order, then added to it.
    #[inline]
    pub fn add_cross(&self, first: usize, f: &mut [Vec3]) {
        let cross = crate::forces::SharedForces {
            ptr: self.cross_force.as_ptr().cast_mut(),
            len: self.cross_force.len(),
        };
        // SAFETY: the array, read only through a shared borrow for the call
        unsafe { self.add_cross_begun(cross, first, f, &[], &[]) }
    }

    /// [`PairBlocks::add_cross`] with the cross forces read through `cross` (the force loop's
    /// shared array, while other tasks may write other places).
    ///
    /// # Safety
    /// Every place of these particles has been written, and is not being written.
    pub(crate) unsafe fn add_cross_from(
        &self,
        cross: crate::forces::SharedForces,
        first: usize,
        f: &mut [Vec3],
    ) {
        // SAFETY: as the caller guarantees
        unsafe { self.add_cross_begun(cross, first, f, &[], &[]) }
    }

    /// [`PairBlocks::add_cross_from`] where each particle p of `begun` (`(p, c)`, in
    /// increasing order, within `first..first + f.len()`) starts from the sum of its first c
    /// slots, `sums` ([`PairBlocks::sum_first_slots`]), instead of reading them: the same bits.
    /// One pass over the particles' places, a particle at a time (most particles have none).
    ///
    /// # Safety
    /// Every place of these particles but the first c of `begun`'s has been written, and is not
    /// being written.
    pub(crate) unsafe fn add_cross_begun(
        &self,
        cross: crate::forces::SharedForces,
        first: usize,
        f: &mut [Vec3],
        begun: &[(u32, u32)],
        sums: &[Vec3],
    ) {
        let places = self.col_start[first] as usize..self.col_start[first + f.len()] as usize;
        assert!(places.end <= cross.len && places.end <= self.owner.len());
        assert_eq!(begun.len(), sums.len());
        let mut next = 0;
        let mut k = places.start;
        while k < places.end {
            let p = self.owner[k] as usize;
            let end = self.col_start[p + 1] as usize;
            assert!(end <= places.end);
            let mut acc = Vec3::zeros();
            if let Some(&(q, c)) = begun.get(next)
                && q as usize == p
            {
                acc = sums[next];
                k += c as usize;
                next += 1;
                assert!(k <= end, "no more first slots than slots");
            }
            while k < end {
                // SAFETY: within the array (checked above), written, and not being written
                acc += unsafe { cross.ptr.add(k).read() };
                k += 1;
            }
            f[p - first] += acc;
        }
        assert_eq!(
            next,
            begun.len(),
            "every particle of `begun` has places here"
        );
    }

    /// Into `sums`, the sum from zero in slot order of the first c slots of each particle p
    /// of `begun` (`(p, c)`).
    ///
    /// # Safety
    /// Those slots have been written, and are not being written.
    pub(crate) unsafe fn sum_first_slots(
        &self,
        cross: crate::forces::SharedForces,
        begun: &[(u32, u32)],
        sums: &mut [Vec3],
    ) {
        assert_eq!(begun.len(), sums.len());
        for (&(p, c), sum) in begun.iter().zip(sums) {
            let from = self.col_start[p as usize] as usize;
            let slots = from..from + c as usize;
            assert!(slots.end <= (self.col_start[p as usize + 1] as usize).min(cross.len));
            let mut acc = Vec3::zeros();
            for k in slots {
                // SAFETY: within the array (checked above), written, and not being written
                acc += unsafe { cross.ptr.add(k).read() };
            }
            *sum = acc;
        }
    }

    /// [`PairBlocks::add_cross`] if the force loop left the cross pairs pending (else nothing).
    #[inline]
    pub fn add_pending(&self, first: usize, f: &mut [Vec3]) {
        if self.pending {
            self.add_cross(first, f);
        }
    }

    /// The fewest particles of a block when there are several.
    pub const MIN_SIZE: usize = 4096;

    /// The particle count from which the force loop has more than one block.
    pub const SEVERAL_FROM: usize = 2 * Self::MIN_SIZE;

    /// The particle count from which the force loop shares a single block's pairs between two
    /// threads when it has more than one: each half's pair forces are kept by pair and added
    /// to the particles in pair order afterwards, so the result is bitwise that of one thread.
    pub const SPLIT_FROM: usize = 1024;

    /// The block size up to which the force loop keeps four blocks (from 4 · 4096 particles
    /// on): more blocks would only serve more than four threads, and each face between blocks
    /// costs its cross pairs (four blocks instead of thirteen at 5·10⁴ make a step 1.04–1.07×
    /// faster with one thread and 1.04–1.09× with two).
    pub const FOUR_UP_TO: usize = 12_500;

    /// Particles per block for `n` particles: one block below [`PairBlocks::SEVERAL_FROM`]
    /// particles; else at least [`PairBlocks::MIN_SIZE`], and a quarter of the particles until
    /// a quarter is [`PairBlocks::FOUR_UP_TO`] (5·10⁴ particles); then blocks of that size up to
    /// sixteen of them (2·10⁵), and 1/16 of the particles from there (enough blocks to share
    /// among sixteen threads). A block's cross pairs cost a slot of 24 B and a second visit
    /// each, and are about a layer of particles' pairs at each of its two faces: thicker blocks
    /// have fewer (blocks of 4096 instead of 1024 at 10⁴ make a step 1.06× faster with one
    /// thread and two; two threads split at one moving row whatever the blocks,
    /// `forces::owned_halves`).
    pub fn size_for(n: usize) -> usize {
        if n < Self::SEVERAL_FROM {
            n.max(1)
        } else {
            n.div_ceil(16)
                .max(n.div_ceil(4).min(Self::FOUR_UP_TO))
                .max(Self::MIN_SIZE)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(x: &[Vec3], r: &[f64], skin: f64, l: Option<Vec3>) -> Vec<(u32, u32)> {
        let mut out = vec![];
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let d = match l {
                    Some(l) => PeriodicSpace::new(l).delta(&x[i], &x[j]),
                    None => x[j] - x[i],
                };
                if d.norm() < r[i] + r[j] + skin {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    #[test]
    fn rows_of_any_length_are_sorted_by_j_as_the_standard_sort_sorts_them() {
        // every permutation of rows up to eight pairs (the networks' sizes), and shuffled rows
        // up to twelve
        let mut seed = 12345u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as u32
        };
        fn permutations(
            k: usize,
            row: &mut Vec<(u32, u32)>,
            check: &mut impl FnMut(&[(u32, u32)]),
        ) {
            if k == row.len() {
                return check(row);
            }
            for m in k..row.len() {
                row.swap(k, m);
                permutations(k + 1, row, check);
                row.swap(k, m);
            }
        }
        let mut check = |row: &[(u32, u32)]| {
            let mut ours = row.to_vec();
            sort_row(&mut ours);
            let mut standard = row.to_vec();
            standard.sort_by_key(|q| q.1);
            assert_eq!(ours, standard, "{row:?}");
        };
        for len in 0..=8 {
            let mut row: Vec<(u32, u32)> = (0..len).map(|k| (7, 8 + 3 * k as u32)).collect();
            permutations(0, &mut row, &mut check);
        }
        for len in 0..=12 {
            for _ in 0..200 {
                let i = next() % 1000;
                let mut js: Vec<u32> = (0..len).map(|_| i + 1 + next() % 5000).collect();
                js.sort_unstable();
                js.dedup();
                let mut row: Vec<(u32, u32)> = js.iter().map(|&j| (i, j)).collect();
                for k in (1..row.len()).rev() {
                    row.swap(k, next() as usize % (k + 1));
                }
                check(&row);
            }
        }
    }

    #[test]
    fn root_reduced_masses_four_at_a_time_are_the_scalar_ones_bitwise() {
        let m: Vec<f64> = (0..97)
            .map(|k| 1e-12 * (1.0 + (k as f64 * 0.37).sin().abs()))
            .collect();
        let pairs: Vec<(u32, u32)> = (0..95u32).flat_map(|i| [(i, i + 1), (i, i + 2)]).collect();
        for len in [0, 1, 3, 4, 5, 8, 11, pairs.len()] {
            let (mut vector, mut scalar) = (vec![0.0; len], vec![0.0; len]);
            root_reduced_masses(
                &pairs[..len],
                &m,
                &mut vector,
                cfg!(target_arch = "x86_64") && std::arch::is_x86_feature_detected!("avx2"),
            );
            root_reduced_masses(&pairs[..len], &m, &mut scalar, false);
            for (p, (&a, &b)) in vector.iter().zip(&scalar).enumerate() {
                let (mi, mj) = (m[pairs[p].0 as usize], m[pairs[p].1 as usize]);
                assert_eq!(a.to_bits(), b.to_bits());
                assert!((b * b - mi * mj / (mi + mj)).abs() < 1e-15 * mi);
            }
        }
    }

    #[test]
    fn a_particle_started_from_the_sum_of_its_first_cross_slots_gets_the_whole_sum_bitwise() {
        use rand::RngExt;
        let mut g = crate::powder::rng(7);
        let counts = [0u32, 3, 1, 4, 0, 2, 5];
        let mut col_start = vec![0u32];
        let mut owner = Vec::new();
        for (p, &c) in counts.iter().enumerate() {
            col_start.push(col_start[p] + c);
            owner.extend(std::iter::repeat_n(p as u32, c as usize));
        }
        let mut draw = || Vec3::from_fn(|_, _| g.random_range(-1.0..1.0) * 1e-3);
        let cross_force: Vec<Vec3> = owner.iter().map(|_| draw()).collect();
        let start: Vec<Vec3> = counts.iter().map(|_| draw()).collect();
        let blocks = PairBlocks {
            col_start: col_start.clone(),
            owner,
            cross_force,
            ..Default::default()
        };
        // each particle's slots summed from zero in slot order, then added to it
        let expected: Vec<Vec3> = (0..counts.len())
            .map(|p| {
                let slots = col_start[p] as usize..col_start[p + 1] as usize;
                if slots.is_empty() {
                    return start[p];
                }
                let sum = blocks.cross_force[slots]
                    .iter()
                    .fold(Vec3::zeros(), |acc, c| acc + c);
                start[p] + sum
            })
            .collect();
        let bits = |v: &[Vec3]| -> Vec<[u64; 3]> {
            v.iter()
                .map(|f| [f.x.to_bits(), f.y.to_bits(), f.z.to_bits()])
                .collect()
        };
        let mut whole = start.clone();
        blocks.add_cross(0, &mut whole);
        assert_eq!(bits(&whole), bits(&expected));
        let cross = crate::forces::SharedForces {
            ptr: blocks.cross_force.as_ptr().cast_mut(),
            len: blocks.cross_force.len(),
        };
        // some of a particle's slots, all of them, one; then particles from 2 on only
        for (first, begun) in [
            (0, vec![(1u32, 2u32), (3, 4), (5, 1), (6, 3)]),
            (2, vec![(2, 1), (6, 5)]),
        ] {
            let mut sums = vec![Vec3::zeros(); begun.len()];
            let mut from_sums = start[first..].to_vec();
            // SAFETY: the array is borrowed, read only, for the whole test
            unsafe {
                blocks.sum_first_slots(cross, &begun, &mut sums);
                blocks.add_cross_begun(cross, first, &mut from_sums, &begun, &sums);
            }
            assert_eq!(bits(&from_sums), bits(&expected[first..]), "from {first}");
        }
    }

    #[test]
    fn force_loop_blocks_are_four_until_they_hold_12500_particles_and_at_most_sixteen() {
        let blocks = |n: usize| n.div_ceil(PairBlocks::size_for(n));
        assert_eq!(blocks(1751), 1);
        assert_eq!(blocks(8191), 1);
        assert_eq!(blocks(10_000), 3); // blocks of 4096
        assert_eq!(blocks(16_384), 4);
        assert_eq!(blocks(50_000), 4);
        assert_eq!(blocks(100_000), 8); // blocks of 12500
        assert_eq!(blocks(200_000), 16);
        assert_eq!(blocks(1_000_000), 16);
        for n in [8192, 9999, 30_001, 77_777, 333_333] {
            let size = PairBlocks::size_for(n);
            assert!(
                (2..=16).contains(&blocks(n)) && size >= PairBlocks::MIN_SIZE,
                "{n}"
            );
        }
    }

    #[test]
    fn cell_list_finds_the_same_pairs_as_brute_force() {
        let mut g = crate::powder::rng(5);
        use rand::RngExt;
        let n = 400;
        // 8 × 6 × 3 cells, then periodic axes of two cells and of one (the half stencil must
        // still visit every pair of cells once)
        for l in [
            // about 15 particles a cell: several groups of four in the vector scan
            Vec3::new(7.0, 7.0, 7.0),
            Vec3::new(20.0, 14.0, 9.0),
            Vec3::new(20.0, 14.0, 5.0),
            Vec3::new(20.0, 4.0, 5.0),
        ] {
            let x: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        g.random::<f64>() * l.x,
                        g.random::<f64>() * l.y,
                        g.random::<f64>() * l.z,
                    )
                })
                .collect();
            let r: Vec<f64> = (0..n).map(|_| 0.5 + 0.5 * g.random::<f64>()).collect();
            for periodic in [None, Some(l)] {
                // the vector scan where the machine has it, and the scalar one
                for scalar_scan in [false, true] {
                    let mut v = VerletList::new(0.3);
                    v.scalar_scan = scalar_scan;
                    let mut c = ContactList::default();
                    v.rebuild(
                        &x,
                        &r,
                        &r,
                        periodic,
                        &mut c,
                        true,
                        rayon::current_num_threads(),
                    );
                    assert_eq!(
                        c.pairs,
                        brute(&x, &r, 0.3, periodic),
                        "box {l:?}, periodic: {}, scalar scan: {scalar_scan}",
                        periodic.is_some()
                    );
                }
            }
        }
    }

    #[test]
    fn default_states_are_the_default_state() {
        // below and above the size the allocator takes straight from the system
        for len in [0, 3, 1 << 20] {
            let s = default_states(len);
            assert_eq!(s.len(), len);
            assert!(
                s.iter().all(|s| *s == ContactState::default()),
                "{len} states"
            );
        }
    }

    #[test]
    fn rebuild_keeps_the_history_of_surviving_pairs() {
        let x = vec![
            Vec3::zeros(),
            Vec3::new(1.9, 0.0, 0.0),
            Vec3::new(10.0, 0.0, 0.0),
        ];
        let r = vec![1.0; 3];
        let mut v = VerletList::new(0.2);
        let mut c = ContactList::default();
        v.rebuild(&x, &r, &r, None, &mut c, true, 1);
        assert_eq!(c.pairs, vec![(0, 1)]);
        c.state[0].rest_overlap = 0.05;
        let x2 = vec![
            Vec3::zeros(),
            Vec3::new(1.9, 0.0, 0.0),
            Vec3::new(3.5, 0.0, 0.0),
        ];
        v.rebuild(&x2, &r, &r, None, &mut c, true, 1);
        assert_eq!(c.pairs, vec![(0, 1), (1, 2)]);
        assert_eq!(c.state[0].rest_overlap, 0.05);
        assert_eq!(c.state[1], ContactState::default());
        // without carrying the history every pair starts from the default state
        v.rebuild(&x2, &r, &r, None, &mut c, false, 1);
        assert_eq!(c.pairs, vec![(0, 1), (1, 2)]);
        assert!(c.state.iter().all(|s| *s == ContactState::default()));
    }
}
