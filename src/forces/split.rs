//! The work of two threads that share the force loop: a single block split pair by pair, and
//! the rows split at one moving row when each thread keeps its side of the particles
//! ([`SplitRows`]: the split, its ghosts and the forces that cross it).

use super::*;
use crate::contact::ContactLaw;
use crate::math::Vec3;
use crate::neighbour::PairBlocks;
use crate::neighbour::Space;

/// The only block's pass split between two rayon tasks at a row `s`, each pair's force on j
/// kept in `out` by pair and added to the particles in pair order ([`scatter_rows`]). Every
/// particle's force gets the same terms in the same order as in one pass into a
/// [`BlockSink`], so the result is bitwise the same whatever the thread count:
/// - a particle below `s` gets terms only from the rows before `s` (a pair's j is above its
///   row): the first task computes those rows and adds them, all but their pairs with j ≥ s;
/// - a particle from `s` on gets first the terms of those *crossing* pairs (rows before `s`,
///   in row order; rows are sorted by j, so they are each row's last pairs), then those of the
///   rows from `s` on: the second task computes its rows, waits until the first has computed
///   its own (a flag; the first is usually done by then), adds the crossing pairs and then its
///   rows.
///
/// The two tasks write disjoint particles, so the adding runs on both threads. For a single
/// block with more than one thread (`PairBlocks::SPLIT_FROM`), which the blocks cannot share.
pub(super) fn split_block<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    slices: PairSlices,
    row_start: &[u32],
    f: &mut [Vec3],
    out: &mut Vec<Vec3>,
    split: &mut SplitRows,
) -> PairTally {
    use std::sync::atomic::{AtomicBool, Ordering};
    let pairs = slices.pairs;
    let n = pairs.len();
    let rows = f.len();
    assert!(row_start.len() == rows + 1 && row_start[rows] as usize == n);
    if out.len() < n {
        out.resize(n, Vec3::zeros());
    }
    let out = &mut out[..n];
    let split_row = split.row;
    assert!(split_row <= rows);
    let mid = row_start[split_row] as usize;
    let (a, b) = slices.split_at(mid);
    let (out_a, out_b) = out.split_at_mut(mid);
    let (f_a, f_b) = f.split_at_mut(split_row);
    // the first task's pair forces, which the second reads once `computed` is set
    let shared_a = SharedForces::over(out_a);
    let computed = AtomicBool::new(false);
    let (crossing_pairs, crossing_to, targets) =
        (&split.crossing, &split.crossing_to, &split.targets);
    let mut sums = std::mem::take(&mut split.sums);
    let shared_sums = SharedForces::over(&mut sums);
    let start = std::time::Instant::now();
    let ((ta, time_a), (tb, time_b)) = rayon::join(
        || {
            // SAFETY: the only writer of the first task's pair forces and of the sums, before
            // `computed`
            let (own, sums) = unsafe { (shared_a.slice_mut(), shared_sums.slice_mut()) };
            let t = block_pass::<L, S, _, COMMIT>(inp, a, PairForces { out: &mut *own });
            SplitRows::sum_crossing(crossing_pairs, crossing_to, own, 0, sums);
            computed.store(true, Ordering::Release);
            let time = start.elapsed();
            // SAFETY: from here on the pair forces are only read, here and by the second task
            let own = unsafe { shared_a.slice() };
            f_a.fill(Vec3::zeros());
            scatter_rows(
                pairs,
                row_start,
                own,
                0,
                0..split_row,
                0,
                f_a,
                LaterBlocks::none(),
            );
            (t, time)
        },
        || {
            let t = block_pass::<L, S, _, COMMIT>(inp, b, PairForces { out: &mut *out_b });
            let time = start.elapsed();
            wait_for(&computed);
            // SAFETY: the first task wrote the sums before setting `computed` (the acquire
            // above sees them) and no longer touches them
            let sums = unsafe { shared_sums.slice() };
            f_b.fill(Vec3::zeros());
            for (&j, &sum) in targets.iter().zip(sums) {
                f_b[j as usize - split_row] += sum;
            }
            scatter_rows(
                pairs,
                row_start,
                out_b,
                mid,
                split_row..rows,
                split_row,
                f_b,
                LaterBlocks::none(),
            );
            (t, time)
        },
    );
    split.sums = sums;
    split.timed(time_a, time_b, pairs, row_start);
    ta.merge(tb)
}

/// Wait until the other task sets `flag` (an acquire load, which sees what it wrote before;
/// [`crate::workers::wait_until`]).
pub(super) fn wait_for(flag: &std::sync::atomic::AtomicBool) {
    crate::workers::wait_until(|| {
        flag.load(std::sync::atomic::Ordering::Acquire)
            .then_some(())
    });
}

/// Where two threads split the force loop's rows — [`split_block`] a single block,
/// [`owned_halves`] the blocks, the split falling inside one of them — and the crossing pairs:
/// those of the split block's rows before the split with j at or above it and below the
/// block's end, in pair order (built with the blocks, once per rebuild of the list). The split
/// moves towards the share of the pairs at which both tasks finish computing together: the
/// second adds its rows only after the first has computed, and the cost of a pair differs
/// between the two halves of a scene and between the laws. Any split gives the same result;
/// only the time waited depends on it.
#[derive(Debug, Clone)]
pub struct SplitRows {
    /// The first row of the second task.
    pub row: usize,
    /// The crossing pairs, by index, in pair order.
    pub crossing: Vec<u32>,
    /// The particles the crossing pairs reach, each once, in increasing order.
    pub targets: Vec<u32>,
    /// Each crossing pair's particle, as its index in `targets`.
    pub crossing_to: Vec<u32>,
    /// The sum of each target's crossing forces in pair order (scratch of the force loop):
    /// the first task adds them up, the second reads one force a target instead of one a
    /// pair (see [`SplitRows::sum_crossing`]).
    pub(super) sums: Vec<Vec3>,
    /// Rows per block (the split falls in block `row / size`; its crossing pairs have j below
    /// the block's end).
    pub size: usize,
    /// The pairs of the split block's rows before `row` that cross to a later block (j at or
    /// past the block's end): the first of the block's cross slots.
    pub cross_before: usize,
    /// The runs `(from, to)` of particles from `row` on that have a cross slot written by the
    /// first task (a pair from a row before `row`), in increasing order.
    pub dependent: Vec<(u32, u32)>,
    /// The particles from `row` on with cross slots of rows before `row`, each with the
    /// number of those slots, which come first among its slots (slots are numbered in pair
    /// order), in increasing order: the first task sums those slots of each
    /// (`PairBlocks::sum_first_slots`), so that the second reads one force a particle and
    /// none of the slots (`PairBlocks::add_cross_begun`).
    pub begun: Vec<(u32, u32)>,
    /// The sums of `begun` (scratch of the force loop).
    pub(super) begun_sums: Vec<Vec3>,
    /// The runs `(from, to)` of particles from `row` on that a row before `row` pairs with (the
    /// first task's ghosts: their positions and velocities are what it needs of the second
    /// task's), in increasing order, at most [`MAX_GHOST_RUNS`] of them.
    /// The second thread updates them first, so that the first can fetch them while the second
    /// still updates the rest (`step::update_owned_halves`).
    pub ghosts: Vec<(u32, u32)>,
    /// The share of the pairs the first task is to compute.
    pub share: f64,
    /// The two tasks' computing times (s) since the share last moved, and the splits timed.
    pub(super) timed: [f64; 2],
    pub(super) splits: u32,
    /// Scratch of [`SplitRows::build`]: which particles from `row` on are ghosts.
    pub(super) marked: Vec<bool>,
    /// Scratch of [`SplitRows::build`]: each particle's index in `targets`, or its count of
    /// `begun` slots.
    pub(super) target_of: Vec<u32>,
    /// Built for the current list (cleared whenever the blocks are indexed again).
    pub built: bool,
}

/// The most runs of [`SplitRows::ghosts`] (a periodic box cut in two has two faces; the
/// integration keeps their pieces on the stack).
pub const MAX_GHOST_RUNS: usize = 4;

impl Default for SplitRows {
    fn default() -> Self {
        SplitRows {
            row: 0,
            crossing: Vec::new(),
            targets: Vec::new(),
            crossing_to: Vec::new(),
            sums: Vec::new(),
            size: 0,
            cross_before: 0,
            dependent: Vec::new(),
            begun: Vec::new(),
            begun_sums: Vec::new(),
            ghosts: Vec::new(),
            share: 0.5,
            timed: [0.0; 2],
            splits: 0,
            marked: Vec::new(),
            target_of: Vec::new(),
            built: false,
        }
    }
}

impl SplitRows {
    /// Splits timed before the share moves: the sum over many steps, so that a step the host
    /// slowed for one task moves it little.
    pub(super) const TIMED: u32 = 64;

    /// Split the rows `row_start` (pair p lies in row i when `row_start[i] ≤ p <
    /// row_start[i + 1]`) of `pairs` (keeping the list's room).
    /// The rows come in blocks of `size` (the whole list for a single block).
    pub fn build(&mut self, pairs: &[(u32, u32)], row_start: &[u32], size: usize) {
        self.clear();
        self.built = true;
        let rows = row_start.len().saturating_sub(1);
        self.size = size.clamp(1, rows.max(1));
        if rows == 0 {
            return;
        }
        self.row = self.row_for(pairs.len(), row_start);
        let limit = self.row as u32;
        let lo = self.row / self.size * self.size;
        let hi = (lo + self.size).min(rows) as u32;
        for h in lo..self.row {
            let (a, b) = (row_start[h] as usize, row_start[h + 1] as usize);
            // rows are sorted by j: a row's crossing pairs are its last but those past the
            // block
            if a < b && pairs[b - 1].1 >= limit {
                let from = a + pairs[a..b].partition_point(|q| q.1 < limit);
                let to = from + pairs[from..b].partition_point(|q| q.1 < hi);
                self.crossing.extend(from as u32..to as u32);
                self.cross_before += b - to;
            }
        }
        self.index_targets(pairs, hi as usize);
        if self.size < rows {
            self.mark_ghosts_and_dependent(pairs, row_start);
        }
    }

    /// Whether the split is built and falls inside the `particles` rows (a list without pairs
    /// puts it at the end).
    pub fn falls_inside(&self, particles: usize) -> bool {
        self.built && (1..particles).contains(&self.row)
    }

    /// No split (row 0) until the next [`SplitRows::build`]: the list it was made for is gone.
    /// The share stays.
    pub fn clear(&mut self) {
        self.crossing.clear();
        self.targets.clear();
        self.crossing_to.clear();
        self.dependent.clear();
        self.begun.clear();
        self.ghosts.clear();
        self.row = 0;
        self.cross_before = 0;
        self.built = false;
    }

    /// [`SplitRows::targets`] and [`SplitRows::crossing_to`] of the crossing pairs, whose j lie
    /// in `row..end`.
    pub(super) fn index_targets(&mut self, pairs: &[(u32, u32)], end: usize) {
        const FREE: u32 = u32::MAX;
        const REACHED: u32 = u32::MAX - 1;
        let s = self.row;
        self.target_of.clear();
        self.target_of.resize(end - s, FREE);
        for &p in &self.crossing {
            self.target_of[pairs[p as usize].1 as usize - s] = REACHED;
        }
        for (k, t) in self.target_of.iter_mut().enumerate() {
            if *t == REACHED {
                *t = self.targets.len() as u32;
                self.targets.push((s + k) as u32);
            }
        }
        let target_of = &self.target_of;
        self.crossing_to.extend(
            self.crossing
                .iter()
                .map(|&p| target_of[pairs[p as usize].1 as usize - s]),
        );
        self.sums.resize(self.targets.len(), Vec3::zeros());
    }

    /// Sum the crossing pairs' forces on each target, in pair order from zero, into `sums`:
    /// `out[p − first]` is pair p's force on j. Each sum is bitwise the one a particle's force
    /// reaches after its crossing terms when it starts from zero and adds them one by one (its
    /// first terms, [`split_block`]), so the second task adds one force a target.
    pub(super) fn sum_crossing(
        crossing: &[u32],
        crossing_to: &[u32],
        out: &[Vec3],
        first: usize,
        sums: &mut [Vec3],
    ) {
        sums.fill(Vec3::zeros());
        for (&p, &t) in crossing.iter().zip(crossing_to) {
            sums[t as usize] += out[p as usize - first];
        }
    }

    /// [`SplitRows::dependent`]: the particles from the split on with a cross slot of a row
    /// before it (j at or past the end of the row's block and at or past the split), and
    /// [`SplitRows::ghosts`]: those any row before it pairs with, each in runs; runs fewer than
    /// a few particles apart are made one (a particle in a run without a slot of the first
    /// task is only added later than it could be; a ghost run's gaps are fetched for nothing).
    pub(super) fn mark_ghosts_and_dependent(&mut self, pairs: &[(u32, u32)], row_start: &[u32]) {
        let (rows, s) = (row_start.len() - 1, self.row);
        self.marked.clear();
        self.marked.resize(rows - s, false);
        let begun = &mut self.target_of;
        begun.clear();
        begun.resize(rows - s, 0);
        for h in 0..s {
            let end = ((h / self.size + 1) * self.size).max(s) as u32;
            let (a, b) = (row_start[h] as usize, row_start[h + 1] as usize);
            // most rows reach no particle from the split on (their last pair, the largest j)
            if a == b || (pairs[b - 1].1 as usize) < s {
                continue;
            }
            // rows are sorted by j
            let ghost = a + pairs[a..b].partition_point(|q| (q.1 as usize) < s);
            let from = ghost + pairs[ghost..b].partition_point(|q| q.1 < end);
            for q in &pairs[ghost..b] {
                self.marked[q.1 as usize - s] = true;
            }
            // the dependent pairs: those with a cross slot
            for q in &pairs[from..b] {
                begun[q.1 as usize - s] += 1;
            }
        }
        // the runs of the particles `marked` (increasing)
        fn runs(marked: impl Iterator<Item = usize>, out: &mut Vec<(u32, u32)>) {
            const GAP: usize = 16;
            let mut run: Option<(usize, usize)> = None;
            for k in marked {
                run = match run {
                    Some((first, last)) if k <= last + GAP => Some((first, k)),
                    Some((first, last)) => {
                        out.push((first as u32, last as u32 + 1));
                        Some((k, k))
                    }
                    None => Some((k, k)),
                };
            }
            if let Some((first, last)) = run {
                out.push((first as u32, last as u32 + 1));
            }
        }
        self.begun.extend(
            (self.target_of.iter().enumerate())
                .filter(|c| *c.1 > 0)
                .map(|(k, &c)| ((s + k) as u32, c)),
        );
        self.begun_sums.resize(self.begun.len(), Vec3::zeros());
        runs(self.begun.iter().map(|e| e.0 as usize), &mut self.dependent);
        let ghosts = self.marked.iter().enumerate().filter(|m| *m.1);
        runs(ghosts.map(|(k, _)| s + k), &mut self.ghosts);
        // at most `MAX_GHOST_RUNS`: the closest runs joined
        while self.ghosts.len() > MAX_GHOST_RUNS {
            let k = (1..self.ghosts.len())
                .min_by_key(|&k| self.ghosts[k].0 - self.ghosts[k - 1].1)
                .expect("more than one run");
            self.ghosts[k - 1].1 = self.ghosts[k].1;
            self.ghosts.remove(k);
        }
    }

    /// Count a split of `pairs` whose tasks computed for `a` and `b` (from the start of the
    /// join); every [`SplitRows::TIMED`] splits move the share halfway to where both would
    /// have taken the same time (by each task's time per pair), within 0.2–0.8, and split
    /// again if the row moves.
    pub fn timed(
        &mut self,
        a: std::time::Duration,
        b: std::time::Duration,
        pairs: &[(u32, u32)],
        row_start: &[u32],
    ) {
        self.timed[0] += a.as_secs_f64();
        self.timed[1] += b.as_secs_f64();
        self.splits += 1;
        if self.splits < Self::TIMED {
            return;
        }
        let [ta, tb] = std::mem::take(&mut self.timed);
        self.splits = 0;
        let n = pairs.len();
        let taken = row_start
            .get(self.row)
            .map_or(0.0, |&m| m as f64 / n.max(1) as f64);
        if !(taken > 0.0 && taken < 1.0 && ta > 0.0 && tb > 0.0) {
            return;
        }
        let (per_a, per_b) = (ta / taken, tb / (1.0 - taken));
        let even = per_b / (per_a + per_b);
        self.share = (self.share + 0.5 * (even - self.share)).clamp(0.2, 0.8);
        if self.row_for(n, row_start) != self.row {
            self.build(pairs, row_start, self.size);
        }
    }

    /// The row at which the first task's share of `pairs` pairs ends: the row holding the
    /// pair at that share (`row_start[0] = 0`, so there is one).
    pub(super) fn row_for(&self, pairs: usize, row_start: &[u32]) -> usize {
        let target = (pairs as f64 * self.share) as usize;
        row_start.partition_point(|&s| (s as usize) <= target) - 1
    }
}

/// Where [`scatter_rows`] puts the forces of the pairs that cross to a later block: j at or
/// past `end` takes the next of `places` in `cross` (see [`BlockSink`]).
pub(super) struct LaterBlocks<'a> {
    pub(super) end: usize,
    pub(super) places: &'a [u32],
    pub(super) cross: SharedForces,
}

impl LaterBlocks<'_> {
    /// None: a single block, whose pairs all stay in it.
    pub(super) fn none() -> Self {
        LaterBlocks {
            end: usize::MAX,
            places: &[],
            cross: SharedForces {
                ptr: std::ptr::null_mut(),
                len: 0,
            },
        }
    }
}

/// Add the pair forces of `rows` to the particles, pair by pair in pair order (`f[i] −= F`,
/// `f[j] += F`): `out[p − first]` is pair p's force on j, `f[k − base]` particle k's force,
/// and the pairs whose j lies past `f` (crossing to the particles of the other task of
/// [`split_block`]) are left out of the adding to j; those whose j lies in a later block go to
/// its cross slots (`later`). Each row's `f[i]` is carried in a register through the row, the
/// same subtractions in the same order (the pairs that add to `f[i]` as their j all lie in
/// earlier rows).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn scatter_rows(
    pairs: &[(u32, u32)],
    row_start: &[u32],
    out: &[Vec3],
    first: usize,
    rows: std::ops::Range<usize>,
    base: usize,
    f: &mut [Vec3],
    later: LaterBlocks,
) {
    let end = base + f.len();
    let mut next = 0;
    assert!(rows.end < row_start.len() && rows.start >= base && rows.end <= end);
    assert!(
        rows.is_empty()
            || (row_start[rows.start] as usize >= first
                && row_start[rows.end] as usize - first <= out.len()
                && row_start[rows.end] as usize <= pairs.len())
    );
    for i in rows {
        // SAFETY: base ≤ i < rows.end ≤ end; the row's pairs lie within `pairs` and `out`
        // (checked above: rows are increasing); j > i ≥ base, and j < end is checked
        unsafe {
            let (a, b) = (
                *row_start.get_unchecked(i) as usize,
                *row_start.get_unchecked(i + 1) as usize,
            );
            let mut acc = *f.get_unchecked(i - base);
            for p in a..b {
                let fv = *out.get_unchecked(p - first);
                let j = pairs.get_unchecked(p).1 as usize;
                acc -= fv;
                if j < end {
                    *f.get_unchecked_mut(j - base) += fv;
                } else if j >= later.end {
                    let k = later.places[next] as usize;
                    assert!(k < later.cross.len);
                    later.cross.ptr.add(k).write(fv);
                    next += 1;
                }
            }
            *f.get_unchecked_mut(i - base) = acc;
        }
    }
}

/// Two threads, each keeping its particles from step to step: the first the rows before
/// `split.row`, the second those from it on. The block the split falls in is shared as
/// [`split_block`] shares a single block (its first part's pair forces computed first, so the
/// second waits for nothing); the others run whole, each on the thread whose side it lies.
/// Then each thread adds its particles' cross slots: the first's were all written by itself
/// (a pair's j is above its row), the second's partly by the first (`split.dependent`). Those
/// the first wrote come first among a particle's slots, and the first sums them itself
/// (`split.begun`), once written: after its blocks before the split block when its part of
/// that block has no cross pairs (the usual case), else after all its pairs. The second adds
/// its dependent particles last, each from that sum on, and reads none of the first's slots:
/// those lines stay in the first's cache (at 10⁴ particles 1859 slots, 44 kB a step, that far
/// apart cores passed to and fro at about 450 ns a line).
pub(super) fn owned_halves<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    blocks: &PairBlocks,
    n: usize,
    run: BlockRun,
    row_start: &[u32],
    out: &mut Vec<Vec3>,
    split: &mut SplitRows,
) -> PairTally {
    use std::sync::atomic::{AtomicBool, Ordering};
    let size = blocks.size;
    let count = run.count;
    let s = split.row;
    assert!(s > 0 && s < n && split.size == size && run.first == 0);
    let b = s / size;
    let (lo, hi) = (b * size, ((b + 1) * size).min(n));
    let p_lo = blocks.pair_start[b] as usize;
    let p_s = row_start[s] as usize;
    let p_hi = blocks.pair_start[b + 1] as usize;
    let c_lo = blocks.cross_start[b] as usize;
    let c_s = c_lo + split.cross_before;
    let c_hi = blocks.cross_start[b + 1] as usize;
    let places = run.places;
    assert!(c_s <= c_hi && c_hi <= places.len() && p_lo <= p_s && p_s <= p_hi);
    let pairs = run.slices.pairs;
    let (head, rest) = run.slices.split_at(p_lo);
    let (part_a, rest) = rest.split_at(p_s - p_lo);
    let (part_b, tail) = rest.split_at(p_hi - p_s);
    let (f_a, f_b) = run.f.split_at_mut(s);
    if out.len() < p_hi - p_lo {
        out.resize(p_hi - p_lo, Vec3::zeros());
    }
    let (out_a, out_b) = out[..p_hi - p_lo].split_at_mut(p_s - p_lo);
    let shared_a = SharedForces::over(out_a);
    // the first task's part of the split block computed (and the crossing sums); the sums of
    // the slots it writes for the second task's particles made
    let computed = AtomicBool::new(false);
    let begun_ready = AtomicBool::new(false);
    let cross = run.cross;
    let (crossing_pairs, crossing_to, targets) =
        (&split.crossing, &split.crossing_to, &split.targets);
    let mut sums = std::mem::take(&mut split.sums);
    let shared_sums = SharedForces::over(&mut sums);
    let (dependent, begun) = (&split.dependent, &split.begun);
    let mut begun_sums = std::mem::take(&mut split.begun_sums);
    let shared_begun = SharedForces::over(&mut begun_sums);
    // the first task's sums of the slots it writes for the second's particles
    let sum_begun = || {
        // SAFETY: every slot of `begun` this task writes is written, and the slots are read
        // only (the second task reads none of them); the only writer of the sums, before
        // `begun_ready`
        unsafe { blocks.sum_first_slots(cross, begun, shared_begun.slice_mut()) };
        begun_ready.store(true, Ordering::Release);
    };
    let start = std::time::Instant::now();
    let task_a = || {
        let (f_head, f_pa) = f_a.split_at_mut(lo);
        // SAFETY: the only writer of the first part's pair forces and of the sums, before
        // `computed`
        let (own, sums) = unsafe { (shared_a.slice_mut(), shared_sums.slice_mut()) };
        let mut t = block_pass::<L, S, _, COMMIT>(inp, part_a, PairForces { out: &mut *own });
        SplitRows::sum_crossing(crossing_pairs, crossing_to, own, p_lo, sums);
        computed.store(true, Ordering::Release);
        if b > 0 {
            let head = BlockRun {
                first: 0,
                count: b,
                slices: head,
                f: &mut *f_head,
                places: &places[..c_lo],
                cross,
            };
            t = t.merge(block_runs::<L, S, COMMIT>(inp, blocks, n, head, false));
        }
        // with no cross pairs of the split block's first part (`cross_before`, the usual
        // case), every slot this task writes is written
        if split.cross_before == 0 {
            sum_begun();
        }
        // SAFETY: from here on the first part's pair forces are only read
        let own = unsafe { shared_a.slice() };
        f_pa.fill(Vec3::zeros());
        let later = LaterBlocks {
            end: hi,
            places: &places[c_lo..c_s],
            cross,
        };
        scatter_rows(pairs, row_start, own, p_lo, lo..s, lo, f_pa, later);
        if split.cross_before > 0 {
            sum_begun();
        }
        // SAFETY: the places of particles below s are written by this task's pairs only,
        // all of them done
        unsafe { blocks.add_cross_from(cross, 0, f_a) };
        (t, start.elapsed())
    };
    let task_b = || {
        let (f_pb, f_tail) = f_b.split_at_mut(hi - s);
        let mut t = block_pass::<L, S, _, COMMIT>(inp, part_b, PairForces { out: out_b });
        if b + 1 < count {
            let tail = BlockRun {
                first: b + 1,
                count: count - b - 1,
                slices: tail,
                f: &mut *f_tail,
                places: &places[c_hi..],
                cross,
            };
            t = t.merge(block_runs::<L, S, COMMIT>(inp, blocks, n, tail, false));
        }
        let wait = |flag: &AtomicBool| {
            let from = start.elapsed();
            wait_for(flag);
            start.elapsed() - from
        };
        let mut waited = wait(&computed);
        // SAFETY: the first task wrote the sums before setting `computed` and no longer
        // touches them
        let sums = unsafe { shared_sums.slice() };
        f_pb.fill(Vec3::zeros());
        for (&j, &sum) in targets.iter().zip(sums) {
            f_pb[j as usize - s] += sum;
        }
        let later = LaterBlocks {
            end: hi,
            places: &places[c_s..c_hi],
            cross,
        };
        scatter_rows(pairs, row_start, out_b, p_s, s..hi, s, f_pb, later);
        // the particles whose cross slots this task wrote alone, then, once the first task
        // has summed the slots it wrote, the others
        let mut from = s;
        for &(d0, d1) in dependent {
            let (d0, d1) = (d0 as usize, d1 as usize);
            // SAFETY: no dependent particle in from..d0: every slot written here, done
            unsafe { blocks.add_cross_from(cross, from, &mut f_b[from - s..d0 - s]) };
            from = d1;
        }
        // SAFETY: as above
        unsafe { blocks.add_cross_from(cross, from, &mut f_b[from - s..]) };
        waited += wait(&begun_ready);
        // SAFETY: the first task wrote the sums before `begun_ready` and no longer touches them
        let sums = unsafe { shared_begun.slice() };
        let mut next = 0;
        for &(d0, d1) in dependent {
            let (d0, d1) = (d0 as usize, d1 as usize);
            let k = next + begun[next..].partition_point(|e| (e.0 as usize) < d1);
            // SAFETY: this task's slots are written; those of the first task are the first
            // slots of the particles of `begun`, which it summed
            unsafe {
                blocks.add_cross_begun(
                    cross,
                    d0,
                    &mut f_b[d0 - s..d1 - s],
                    &begun[next..k],
                    &sums[next..k],
                )
            };
            next = k;
        }
        (t, start.elapsed() - waited)
    };
    let ((ta, time_a), (tb, time_b)) = rayon::join(task_a, task_b);
    split.sums = sums;
    split.begun_sums = begun_sums;
    split.timed(time_a, time_b, pairs, row_start);
    ta.merge(tb)
}
