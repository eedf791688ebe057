//! The contact list: candidate pairs in rows `(i, j)`, `i < j`, sorted, with each pair's
//! contact history, last normal force and root reduced mass.

use super::*;
use crate::contact::ContactState;
use crate::math::Vec3;
use bevy_ecs::prelude::*;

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
    /// Tangential spring ξ of each pair, m (`crate::contact::friction`): one a pair in a run
    /// with tangential forces, carried over a rebuild as the history is; empty otherwise.
    pub tangential: Vec<Vec3>,
    /// Each pair's force and torques of the last pass with tangential forces (scratch).
    #[serde(skip)]
    pub pair_out: Vec<crate::forces::frictional::PairOut>,
    /// Each particle's pairs as the second of the pair (built by the pass with tangential
    /// forces when it needs them).
    #[serde(skip)]
    pub columns: crate::forces::frictional::Columns,
    /// Number of particles the pairs were built for (every index is below it).
    pub built_for: usize,
    // scratch for rebuilds, kept to avoid re-allocation
    #[serde(skip)]
    pub(super) new_pairs: Vec<(u32, u32)>,
    #[serde(skip)]
    pub(super) new_state: Vec<ContactState>,
    #[serde(skip)]
    pub(super) new_cursor: Vec<u32>,
    #[serde(skip)]
    pub(super) new_row_start: Vec<u32>,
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
