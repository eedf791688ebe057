//! The cell grid of a rebuild: its dimensions and axes, the particles in cell order, and the
//! scan of each cell's half stencil for candidate pairs (four candidates at a time with AVX2).

use super::*;
use crate::math::Vec3;

/// The cell grid of one rebuild, with positions and radii in cell order. Its axes, sizes and
/// coordinates (and the x, y, z of the scans' comments) are the grid's ([`grid_axes`]).
pub(super) struct Grid<'a> {
    pub(super) dims: [usize; 3],
    pub(super) periodic: bool,
    /// Whether images come from the cell shifts (else the space's minimum image, pair by pair).
    pub(super) shifts: bool,
    pub(super) size: Vec3,
    pub(super) start: &'a [u32],
    /// Particle indices, coordinates (one array per axis) and radii in cell order, each with
    /// [`SCAN_PAD`] entries past the last particle (read, never kept, by the vector scan).
    pub(super) items: &'a [u32],
    pub(super) x: [&'a [f64]; 3],
    pub(super) r: &'a [f64],
    pub(super) skin: f64,
    /// Scan with AVX2 (the machine has it and POPCNT; free-space distances).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub(super) vector: bool,
}

/// A vector in the cell grid's axes: the grid's axis k is the physical axis 2 − k (its own
/// inverse). The cells' memory order runs fastest along the grid's last axis, so the grid's cells
/// follow the particles' numbering (`sim::setup::spatial_order`: x fastest, then y, then z): the cells
/// scanned in order meet their particles' rows in about increasing order, and the rebuild's
/// scatter of the pairs into rows stays local. Distances are summed in the physical order (x,
/// y, z), so the list is the same pairs as a grid in the physical axes finds.
pub(super) fn grid_axes(v: Vec3) -> Vec3 {
    Vec3::new(v.z, v.y, v.x)
}

/// Entries past the last particle in the arrays the cell scan reads.
pub(super) const SCAN_PAD: usize = 4;

impl Grid<'_> {
    /// The neighbour cells of cell `c` with a larger index, each once, with the shift that
    /// brings the cell's particles to their image next to `c` (a half stencil: every pair of
    /// neighbouring cells is visited once, from its lower cell). Every periodic axis has at
    /// least three cells (see [`Grid::scan`]), so a neighbour cell has a single image.
    #[inline]
    pub(super) fn upper_neighbours(
        &self,
        c: usize,
        at: [usize; 3],
        out: &mut [(usize, Vec3); 26],
    ) -> usize {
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
    pub(super) fn scan<S: Space>(
        &self,
        space: &S,
        cells: std::ops::Range<usize>,
        out: &mut Vec<(u32, u32)>,
    ) {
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
    pub(super) fn cell_at(&self, c: usize) -> [usize; 3] {
        let [_, dy, dz] = self.dims;
        [c / (dy * dz), (c / dz) % dy, c % dz]
    }

    /// `at`, the coordinates of a cell, moved on to the next cell in memory order (no division
    /// per cell); the coordinates it had.
    #[inline(always)]
    pub(super) fn advance(&self, at: &mut [usize; 3]) -> [usize; 3] {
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
    pub(super) fn trim(&self, out: &mut Vec<(u32, u32)>) {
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
    pub(super) fn runs(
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
    pub(super) fn scan_in<S: Space>(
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
    pub(super) fn each_cell(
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
    pub(super) fn visit<S: Space>(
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
    pub(super) unsafe fn scan_avx2(
        &self,
        cells: std::ops::Range<usize>,
        out: &mut Vec<(u32, u32)>,
    ) {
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
pub(super) static COMPRESS: [[u32; 8]; 16] = {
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

/// `v` := `of(j)` for the particles `j` of `items` (in cell order), then [`SCAN_PAD`] zeros;
/// with `parallel` in rayon tasks (the same values).
pub(super) fn in_cell_order(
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
