//! Contact detection: a cell list builds a Verlet list of candidate pairs within
//! `r_i + r_j + skin`; it is rebuilt only when some particle has moved more than half the skin
//! since the last build. Pairs are kept sorted by `(i, j)` so that contact history carries over
//! a rebuild by a merge, without hashing.

use crate::contact::ContactState;
use crate::math::Vec3;
use bevy_ecs::prelude::*;

/// How distances are measured: plain space, or a periodic box (minimum image).
pub trait Space: Sync {
    /// Vector from `a` to `b`.
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3;
}

/// Non-periodic space (die and open containers).
#[derive(Debug, Clone, Copy)]
pub struct FreeSpace;

impl Space for FreeSpace {
    #[inline(always)]
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        b - a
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
    /// Force on j of each pair at the last parallel evaluation (scratch; NaN when apart).
    #[serde(skip)]
    pub pair_force: Vec<Vec3>,
    /// Pairs `row_start[i]..row_start[i + 1]` are particle i's pairs `(i, j)`, `j > i`
    /// (built by the parallel force pass when it needs them; empty otherwise).
    #[serde(skip)]
    pub row_start: Vec<u32>,
    /// `col_pairs[col_start[j]..col_start[j + 1]]` are the indices of the pairs `(a, j)`, in
    /// increasing order.
    #[serde(skip)]
    pub col_start: Vec<u32>,
    /// See `col_start`.
    #[serde(skip)]
    pub col_pairs: Vec<u32>,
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
}

/// Whether some `x[i]` lies farther than `√limit` from `reference[i]` in `space` (monomorphised
/// per space, so the per-particle test has no branch on the container).
fn moved_beyond<S: Space>(space: &S, x: &[Vec3], reference: &[Vec3], limit: f64) -> bool {
    let moved = |(a, b): (&Vec3, &Vec3)| space.delta(b, a).norm_squared() > limit;
    if rayon::current_num_threads() > 1 && x.len() >= 8192 {
        use rayon::prelude::*;
        x.par_iter().zip(reference).any(moved)
    } else {
        x.iter().zip(reference).any(moved)
    }
}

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
    #[serde(skip)]
    cell_x: Vec<Vec3>,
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
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            cell_of: Vec::new(),
            cell_fill: Vec::new(),
            chunk_pairs: Vec::new(),
            cell_x: Vec::new(),
            cell_r: Vec::new(),
        }
    }

    /// Whether some particle moved more than half the skin since the last build (through a
    /// periodic face, by its minimum image).
    pub fn needs_rebuild(&self, x: &[Vec3], periodic: Option<&PeriodicSpace>) -> bool {
        if self.dirty || self.reference.len() != x.len() {
            return true;
        }
        let limit = 0.25 * self.skin * self.skin;
        match periodic {
            Some(p) => moved_beyond(p, x, &self.reference, limit),
            None => moved_beyond(&FreeSpace, x, &self.reference, limit),
        }
    }

    /// Rebuild the candidate pairs from positions `x`, radii `r` and masses `m`, carrying
    /// history over.
    /// `periodic` is the box size for a periodic container.
    pub fn rebuild(
        &mut self,
        x: &[Vec3],
        r: &[f64],
        m: &[f64],
        periodic: Option<Vec3>,
        contacts: &mut ContactList,
    ) {
        let n = x.len();
        self.builds += 1;
        self.dirty = false;
        self.reference.clear();
        self.reference.extend_from_slice(x);
        contacts.new_pairs.clear();
        if n == 0 {
            contacts.pairs.clear();
            contacts.state.clear();
            contacts.force.clear();
            contacts.sqrt_reduced_mass.clear();
            contacts.row_start.clear();
            contacts.row_start.push(0);
            contacts.col_start.clear();
            contacts.col_start.push(0);
            contacts.col_pairs.clear();
            contacts.built_for = 0;
            return;
        }
        let r_max = r.iter().cloned().fold(0.0, f64::max);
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
        // cap the grid at ~8 cells per particle so a stray particle cannot blow up memory
        let max_cells = (8 * n).max(27) as f64;
        let mut cell = reach;
        let cells_for = |c: f64| {
            (0..3)
                .map(|k| (ext[k] / c).floor().max(1.0))
                .product::<f64>()
        };
        while cells_for(cell) > max_cells {
            cell *= 1.5;
        }
        let dims: [usize; 3] = [0, 1, 2].map(|k| ((ext[k] / cell).floor() as usize).max(1));
        let ncell = dims[0] * dims[1] * dims[2];
        let scale: [f64; 3] = [0, 1, 2].map(|k| dims[k] as f64 / ext[k]);
        let coord = |p: &Vec3, k: usize| -> usize {
            let mut y = p[k] - lo[k];
            if periodic.is_some() && !(0.0..ext[k]).contains(&y) {
                // positions are kept in the box; this is for a caller that did not
                y = y.rem_euclid(ext[k]);
            }
            // a negative float casts to 0, so the clamp covers both ends
            ((y * scale[k]) as usize).min(dims[k] - 1)
        };
        self.cell_of.clear();
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for p in x {
            let c = (coord(p, 0) * dims[1] + coord(p, 1)) * dims[2] + coord(p, 2);
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        self.cell_fill.clear();
        self.cell_fill.extend_from_slice(&self.cell_start[..ncell]);
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.cell_items[self.cell_fill[c as usize] as usize] = i as u32;
            self.cell_fill[c as usize] += 1;
        }
        // neighbour cell offsets along each axis, without duplicates when an axis is short
        let offsets = |k: usize, c: usize| -> ([usize; 3], usize) {
            let d = dims[k];
            let mut out = [0usize; 3];
            let mut m = 0;
            for o in [-1isize, 0, 1] {
                let q = c as isize + o;
                let q = if periodic.is_some() {
                    q.rem_euclid(d as isize)
                } else if q < 0 || q >= d as isize {
                    continue;
                } else {
                    q
                } as usize;
                if !out[..m].contains(&q) {
                    out[m] = q;
                    m += 1;
                }
            }
            (out, m)
        };
        // positions and radii in cell order: the scan reads each neighbour cell contiguously
        self.cell_x.clear();
        self.cell_x
            .extend(self.cell_items.iter().map(|&j| x[j as usize]));
        self.cell_r.clear();
        self.cell_r
            .extend(self.cell_items.iter().map(|&j| r[j as usize]));
        let space = periodic.map(PeriodicSpace::new);
        let (cell_start, cell_items, skin) = (&self.cell_start, &self.cell_items, self.skin);
        let (cell_x, cell_r) = (&self.cell_x, &self.cell_r);
        // the pairs (i, j > i) of the particles i in `range`, each row sorted by j
        let scan = |range: std::ops::Range<usize>, out: &mut Vec<(u32, u32)>| {
            out.clear();
            for i in range {
                let seg = out.len();
                let p = &x[i];
                let cut_i = r[i] + skin;
                let c = [coord(p, 0), coord(p, 1), coord(p, 2)];
                let (ox, mx) = offsets(0, c[0]);
                let (oy, my) = offsets(1, c[1]);
                let (oz, mz) = offsets(2, c[2]);
                for &cx in &ox[..mx] {
                    for &cy in &oy[..my] {
                        for &cz in &oz[..mz] {
                            let cc = (cx * dims[1] + cy) * dims[2] + cz;
                            let (a, b) = (cell_start[cc] as usize, cell_start[cc + 1] as usize);
                            for ((&j, xj), rj) in cell_items[a..b]
                                .iter()
                                .zip(&cell_x[a..b])
                                .zip(&cell_r[a..b])
                            {
                                if (j as usize) <= i {
                                    continue;
                                }
                                let d = match &space {
                                    Some(s) => s.delta(p, xj),
                                    None => xj - p,
                                };
                                let cut = cut_i + rj;
                                if d.norm_squared() < cut * cut {
                                    out.push((i as u32, j));
                                }
                            }
                        }
                    }
                }
                out[seg..].sort_unstable();
            }
        };
        // chunks of particles scanned in parallel tasks and joined in order: the list is the
        // same for any number of threads
        let chunks = n.div_ceil(REBUILD_CHUNK);
        let mut chunk_pairs = std::mem::take(&mut self.chunk_pairs);
        chunk_pairs.resize_with(chunks.max(chunk_pairs.len()), Vec::new);
        if rayon::current_num_threads() > 1 && chunks > 1 {
            use rayon::prelude::*;
            chunk_pairs[..chunks]
                .par_iter_mut()
                .enumerate()
                .for_each(|(c, out)| scan(c * REBUILD_CHUNK..n.min((c + 1) * REBUILD_CHUNK), out));
            for out in &chunk_pairs[..chunks] {
                contacts.new_pairs.extend_from_slice(out);
            }
        } else {
            scan(0..n, &mut contacts.new_pairs);
        }
        self.chunk_pairs = chunk_pairs;
        // carry history over by merging the two sorted lists
        contacts.new_state.clear();
        let mut k = 0;
        for &pair in &contacts.new_pairs {
            while k < contacts.pairs.len() && contacts.pairs[k] < pair {
                k += 1;
            }
            if k < contacts.pairs.len() && contacts.pairs[k] == pair {
                contacts.new_state.push(contacts.state[k]);
            } else {
                contacts.new_state.push(ContactState::default());
            }
        }
        std::mem::swap(&mut contacts.pairs, &mut contacts.new_pairs);
        std::mem::swap(&mut contacts.state, &mut contacts.new_state);
        contacts.force.clear();
        contacts.force.resize(contacts.pairs.len(), 0.0);
        contacts.sqrt_reduced_mass.clear();
        contacts
            .sqrt_reduced_mass
            .extend(contacts.pairs.iter().map(|&(i, j)| {
                let (a, b) = (m[i as usize], m[j as usize]);
                (a * b / (a + b)).sqrt()
            }));
        // the row and column indices are built by the parallel force pass when it needs them
        contacts.row_start.clear();
        contacts.built_for = n;
    }
}

impl ContactList {
    /// Build the row and column indices of the sorted pairs for `n` particles.
    pub fn index_rows_and_columns(&mut self, n: usize) {
        self.row_start.clear();
        self.row_start.resize(n + 1, 0);
        self.col_start.clear();
        self.col_start.resize(n + 1, 0);
        for &(i, j) in &self.pairs {
            self.row_start[i as usize + 1] += 1;
            self.col_start[j as usize + 1] += 1;
        }
        for p in 0..n {
            self.row_start[p + 1] += self.row_start[p];
            self.col_start[p + 1] += self.col_start[p];
        }
        self.col_pairs.clear();
        self.col_pairs.resize(self.pairs.len(), 0);
        // fill each column in pair order (a kept cursor vector: no allocation)
        let mut cursor = std::mem::take(&mut self.new_cursor);
        cursor.clear();
        cursor.extend_from_slice(&self.col_start[..n]);
        for (k, &(_, j)) in self.pairs.iter().enumerate() {
            let c = &mut cursor[j as usize];
            self.col_pairs[*c as usize] = k as u32;
            *c += 1;
        }
        self.new_cursor = cursor;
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
    fn cell_list_finds_the_same_pairs_as_brute_force() {
        let mut g = crate::powder::rng(5);
        use rand::RngExt;
        let n = 400;
        let l = Vec3::new(20.0, 14.0, 9.0);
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
            let mut v = VerletList::new(0.3);
            let mut c = ContactList::default();
            v.rebuild(&x, &r, &r, periodic, &mut c);
            assert_eq!(
                c.pairs,
                brute(&x, &r, 0.3, periodic),
                "periodic: {periodic:?}"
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
        v.rebuild(&x, &r, &r, None, &mut c);
        assert_eq!(c.pairs, vec![(0, 1)]);
        c.state[0].rest_overlap = 0.05;
        let x2 = vec![
            Vec3::zeros(),
            Vec3::new(1.9, 0.0, 0.0),
            Vec3::new(3.5, 0.0, 0.0),
        ];
        v.rebuild(&x2, &r, &r, None, &mut c);
        assert_eq!(c.pairs, vec![(0, 1), (1, 2)]);
        assert_eq!(c.state[0].rest_overlap, 0.05);
        assert_eq!(c.state[1], ContactState::default());
    }
}
