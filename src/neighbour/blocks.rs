//! The force loop's fixed blocks of particles and the index of the pairs that cross them.

use crate::math::Vec3;

/// [`ContactList::index_blocks`] into `bl` of the list `pairs` with rows `rows`, without a split
/// (`bl.split` is cleared).
pub(super) fn index_blocks_of(bl: &mut PairBlocks, pairs: &[(u32, u32)], rows: &[u32], n: usize) {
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
    pub(super) cursor: Vec<u32>,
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
