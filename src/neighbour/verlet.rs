//! The Verlet list: when to rebuild (a particle moved half the skin) and the rebuild itself,
//! which finds the candidate pairs through the cell grid and carries the contacts' history over
//! row by row.

use super::*;
use crate::contact::ContactState;
use crate::math::Vec3;
use bevy_ecs::prelude::*;

/// Whether some `x[i]` lies farther than `√limit` from `reference[i]` in `space` (monomorphised
/// per space, so the per-particle test has no branch on the container).
pub(super) fn moved_beyond<S: Space>(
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
    /// How much the radii grew since the last build (thermal expansion), at most, m.
    #[serde(default)]
    pub growth: f64,
    /// The largest squared displacement from `reference` (m²), measured by the last
    /// integration; `None` when unknown (the check then measures it).
    #[serde(skip)]
    pub moved: Option<f64>,
    #[serde(skip)]
    pub(super) cell_start: Vec<u32>,
    #[serde(skip)]
    pub(super) cell_items: Vec<u32>,
    #[serde(skip)]
    pub(super) cell_of: Vec<u32>,
    #[serde(skip)]
    pub(super) cell_fill: Vec<u32>,
    #[serde(skip)]
    pub(super) chunk_pairs: Vec<Vec<(u32, u32)>>,
    /// With threads, each chunk's pairs whose row is in the second half (the rest stay in
    /// `chunk_pairs`), so that each half's counting sort reads its own pairs only.
    #[serde(skip)]
    pub(super) chunk_high: Vec<Vec<(u32, u32)>>,
    /// Scan the cells one candidate at a time even on a machine with AVX2 (the same list;
    /// for tests and comparisons).
    #[serde(skip)]
    pub scalar_scan: bool,
    #[serde(skip)]
    pub(super) cell_x: [Vec<f64>; 3],
    #[serde(skip)]
    pub(super) cell_r: Vec<f64>,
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
            growth: 0.0,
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
    /// Radii that grew since the build by up to `growth` (thermal expansion) take that from
    /// it too: a pair's gap shrinks by both radii's growth.
    pub fn allowed_displacement(&self) -> f64 {
        let f = self.contraction;
        (0.5 * (f * self.skin - (1.0 - f) * 2.0 * self.r_max) - self.growth).max(0.0)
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
        self.growth = 0.0;
        self.moved = Some(0.0);
        if n == 0 {
            self.reference.clear();
            contacts.pairs.clear();
            contacts.state.clear();
            contacts.force.clear();
            contacts.sqrt_reduced_mass.clear();
            contacts.row_start.clear();
            contacts.row_start.push(0);
            contacts.tangential.clear();
            contacts.columns.built = false;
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
        if !contacts.tangential.is_empty() {
            carry_springs(contacts, old_n);
        }
        // the blocks and columns are indexed by the force loops when they need them
        contacts.blocks.built_for = None;
        contacts.columns.built = false;
        contacts.built_for = n;
    }
}

/// Carry the tangential springs of the pairs that survived a rebuild over to the new list (the
/// old list's pairs and rows are in `new_pairs` and `new_row_start` after the swap; `old_n`
/// particles), row by row as the history is; a new pair's spring is zero.
fn carry_springs(contacts: &mut ContactList, old_n: usize) {
    let old = std::mem::take(&mut contacts.tangential);
    let (old_pairs, old_rows) = (&contacts.new_pairs, &contacts.new_row_start);
    let mut springs = vec![Vec3::zeros(); contacts.pairs.len()];
    if old.len() == old_pairs.len() && old_rows.len() == old_n + 1 {
        let rows = &contacts.row_start;
        for p in 0..rows.len() - 1 {
            if p >= old_n {
                break;
            }
            let first = old_rows[p] as usize;
            let before = &old_pairs[first..old_rows[p + 1] as usize];
            let mut k = 0;
            let range = rows[p] as usize..rows[p + 1] as usize;
            for (&(_, j), spring) in contacts.pairs[range.clone()]
                .iter()
                .zip(&mut springs[range])
            {
                while k < before.len() && before[k].1 < j {
                    k += 1;
                }
                if k < before.len() && before[k].1 == j {
                    *spring = old[first + k];
                }
            }
        }
    }
    contacts.tangential = springs;
}
