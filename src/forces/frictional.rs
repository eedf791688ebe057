//! The pair pass of a step with tangential contact forces (friction, rolling resistance): every
//! pair's force vector and the torques on its two particles, then each particle's sums.
//!
//! The pass has two stages, both safe code on disjoint slices:
//! 1. pairs in fixed chunks, in parallel: each pair's [`PairOut`] (and its history);
//! 2. particles in fixed chunks, in parallel: each particle's force and torque summed from its
//!    column (the pairs `(k, i)`, in order of k, [`Columns`]) and then its row (the pairs
//!    `(i, j)`, in order).
//!
//! On one thread a single pass over the pairs adds each pair's force and torques to its two
//! particles at once: in pair order, which gives every particle the same terms in the same
//! order. So the result is bitwise the same for any number of threads. An evaluating pass keeps
//! every pair's [`PairOut`] on either path, for the stresses.
//!
//! The frictionless steps keep the normal-force loop of [`super::pair_forces`] (bitwise and in
//! speed what it was): this pass runs only when a material's particle friction, rolling
//! resistance or neck viscosity is above zero, when its particles expand with the temperature,
//! or when the powder mixes materials (each pair then takes its materials' law, [`ByMaterial`]).

use super::{PairStep, PairTally, SolverBodies};
use crate::contact::friction::{ContactKinematics, Friction};
use crate::contact::{AnyLaw, ContactLaw, ContactState, PairGeometry};
use crate::math::Vec3;
use crate::measure::moment_of_inertia;
use crate::neighbour::{ContactList, Space};

/// Pairs (and particles) a task of the pass takes at a time: fixed, so that which task sums
/// what does not depend on the thread count.
const CHUNK: usize = 2048;

/// The law and tangential model of each pair: one for every pair ([`Uniform`]), or by the
/// materials of its two particles ([`ByMaterial`]).
pub trait PairLaws: Sync {
    /// The law type.
    type Law: ContactLaw;
    /// The law and tangential model of the pair of particles `i` and `j`.
    fn of(&self, i: usize, j: usize) -> (&Self::Law, &Friction);
}

/// One law and tangential model for every pair.
#[derive(Debug, Clone, Copy)]
pub struct Uniform<'a, L> {
    /// The law.
    pub law: &'a L,
    /// The tangential model.
    pub friction: &'a Friction,
}

impl<L: ContactLaw> PairLaws for Uniform<'_, L> {
    type Law = L;
    #[inline(always)]
    fn of(&self, _: usize, _: usize) -> (&L, &Friction) {
        (self.law, self.friction)
    }
}

/// The laws of a mixed powder: the pair of particles i and j takes
/// `laws[m_i * count + m_j]` ([`crate::materials::MaterialLaws`]).
#[derive(Debug, Clone, Copy)]
pub struct ByMaterial<'a> {
    /// The law of each pair of materials.
    pub laws: &'a [AnyLaw],
    /// The tangential model of each pair of materials.
    pub friction: &'a [Friction],
    /// Each particle's material id.
    pub material: &'a [u16],
    /// The number of materials.
    pub count: usize,
}

impl PairLaws for ByMaterial<'_> {
    type Law = AnyLaw;
    #[inline(always)]
    fn of(&self, i: usize, j: usize) -> (&AnyLaw, &Friction) {
        let t = self.material[i] as usize * self.count + self.material[j] as usize;
        (&self.laws[t], &self.friction[t])
    }
}

/// One pair's contribution: the force on j (i receives its opposite) and the torques on i and j.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairOut {
    /// Force on j, N.
    pub force: Vec3,
    /// Torque on i, N m.
    pub torque_i: Vec3,
    /// Torque on j, N m.
    pub torque_j: Vec3,
}

/// The pairs of each particle as the second of the pair, `(k, i)` with k < i, in order of k:
/// `pair[start[i]..start[i + 1]]` (indices into the contact list).
#[derive(Debug, Default, Clone)]
pub struct Columns {
    /// Built for the current list (cleared by a rebuild).
    pub built: bool,
    start: Vec<u32>,
    pair: Vec<u32>,
}

impl Columns {
    /// Index the columns of `pairs` (sorted by `(i, j)`) for `n` particles.
    pub fn build(&mut self, pairs: &[(u32, u32)], n: usize) {
        self.start.clear();
        self.start.resize(n + 1, 0);
        for &(_, j) in pairs {
            self.start[j as usize + 1] += 1;
        }
        for p in 0..n {
            self.start[p + 1] += self.start[p];
        }
        self.pair.clear();
        self.pair.resize(pairs.len(), 0);
        let mut next: Vec<u32> = self.start[..n].to_vec();
        // pairs sorted by i: each column receives its pairs in order of k
        for (p, &(_, j)) in pairs.iter().enumerate() {
            let c = &mut next[j as usize];
            self.pair[*c as usize] = p as u32;
            *c += 1;
        }
        self.built = true;
    }

    /// The pairs `(k, i)` of particle `i`.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.pair[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// Forces and torques of every candidate pair with the pairs' `laws`, written into `f` and
/// `t` (their contents are replaced). See the module doc for the order of the sums.
#[inline(never)]
pub fn frictional_pair_forces<M: PairLaws, S: Space, const COMMIT: bool>(
    laws: &M,
    space: &S,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    t: &mut [Vec3],
    contacts: &mut ContactList,
    step: &PairStep,
) -> PairTally {
    let n = bodies.x.len();
    assert!(
        contacts.built_for == n
            && bodies.v.len() == n
            && bodies.w.len() == n
            && f.len() == n
            && t.len() == n,
        "the contact list and the solver view disagree on the particle count"
    );
    let np = contacts.pairs.len();
    if contacts.tangential.len() != np {
        // the first step with friction, or a list read from a checkpoint of a frictionless run
        contacts.tangential.clear();
        contacts.tangential.resize(np, Vec3::zeros());
    }
    if contacts.state.len() != np {
        contacts.state.clear();
        contacts.state.resize(np, ContactState::default());
    }
    contacts.pair_out.resize(np, PairOut::default());
    if contacts.row_start.len() != n + 1 || contacts.row_start[n] as usize != np {
        contacts.index_rows(n);
    }
    // the columns serve the parallel sums only
    if step.threads > 1 && !contacts.columns.built {
        contacts.columns.build(&contacts.pairs, n);
    }
    // the integration adds nothing the normal-force loop left
    contacts.blocks.pending = false;
    let sqrt_s = step.mass_scaling.sqrt();
    let ContactList {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
        tangential,
        pair_out,
        row_start,
        columns,
        ..
    } = contacts;
    let (pairs, root_m) = (&pairs[..], &sqrt_reduced_mass[..]);
    if step.threads <= 1 {
        // one pass in pair order: every particle's sum has the terms of its column (pairs
        // (k, i) in order of k) and then of its row, as the parallel sums below
        f.fill(Vec3::zeros());
        t.fill(Vec3::zeros());
        let mut tally = PairTally::default();
        for p in 0..pairs.len() {
            let o = pair_contact::<M, S, COMMIT>(
                laws,
                space,
                bodies,
                pairs[p],
                root_m[p] * sqrt_s,
                step,
                &mut state[p],
                &mut tangential[p],
                &mut force[p],
                &mut tally,
            );
            let (i, j) = (pairs[p].0 as usize, pairs[p].1 as usize);
            f[i] -= o.force;
            f[j] += o.force;
            t[i] += o.torque_i;
            t[j] += o.torque_j;
            if !COMMIT {
                // the stresses of an evaluation read the pairs' whole forces
                pair_out[p] = o;
            }
        }
        return tally;
    }
    let pass = |k: usize,
                out: &mut [PairOut],
                state: &mut [ContactState],
                spring: &mut [Vec3],
                force: &mut [f64]|
     -> PairTally {
        let mut tally = PairTally::default();
        let first = k * CHUNK;
        for q in 0..out.len() {
            let p = first + q;
            out[q] = pair_contact::<M, S, COMMIT>(
                laws,
                space,
                bodies,
                pairs[p],
                root_m[p] * sqrt_s,
                step,
                &mut state[q],
                &mut spring[q],
                &mut force[q],
                &mut tally,
            );
        }
        tally
    };
    use rayon::prelude::*;
    let tally = pair_out
        .par_chunks_mut(CHUNK)
        .zip(state.par_chunks_mut(CHUNK))
        .zip(tangential.par_chunks_mut(CHUNK))
        .zip(force.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(k, (((o, s), sp), fo))| pass(k, o, s, sp, fo))
        .reduce(PairTally::default, PairTally::merge);
    let (out, rows, columns) = (&pair_out[..], &row_start[..], &*columns);
    let sum = |k: usize, f: &mut [Vec3], t: &mut [Vec3]| {
        for q in 0..f.len() {
            let i = k * CHUNK + q;
            let (mut fi, mut ti) = (Vec3::zeros(), Vec3::zeros());
            for &p in columns.of(i) {
                let o = &out[p as usize];
                fi += o.force;
                ti += o.torque_j;
            }
            for o in &out[rows[i] as usize..rows[i + 1] as usize] {
                fi -= o.force;
                ti += o.torque_i;
            }
            f[q] = fi;
            t[q] = ti;
        }
    };
    f.par_chunks_mut(CHUNK)
        .zip(t.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(k, (f, t))| sum(k, f, t));
    tally
}

/// One pair's force and torques (zero when apart; a committing pass then drops the pair's
/// history and spring). The lever arms and slip velocity follow
/// [`crate::contact::friction`]'s conventions.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_contact<M: PairLaws, S: Space, const COMMIT: bool>(
    laws: &M,
    space: &S,
    b: &SolverBodies,
    (i, j): (u32, u32),
    sqrt_reduced_mass: f64,
    step: &PairStep,
    s: &mut ContactState,
    spring: &mut Vec3,
    force: &mut f64,
    tally: &mut PairTally,
) -> PairOut {
    let (i, j) = (i as usize, j as usize);
    let (ri, rj) = (b.r[i], b.r[j]);
    let d = space.delta(&b.x[i], &b.x[j]);
    let sum = ri + rj;
    let dist2 = d.norm_squared();
    if dist2 >= sum * sum {
        if COMMIT {
            if s.touching {
                *s = ContactState::default();
            }
            *spring = Vec3::zeros();
        } else {
            *force = 0.0;
        }
        return PairOut::default();
    }
    let (law, friction) = laws.of(i, j);
    let dist = dist2.sqrt();
    let n = d * (1.0 / dist);
    let overlap = sum - dist;
    let (vi, vj, wi, wj) = (b.v[i], b.v[j], b.w[i], b.w[j]);
    // radii that grow (thermal expansion) close the pair too
    let growth = if b.rdot.is_empty() {
        0.0
    } else {
        b.rdot[i] + b.rdot[j]
    };
    let g = PairGeometry {
        overlap,
        approach_rate: (vi - vj).dot(&n) + growth,
        r_star: ri * rj / sum,
        r_min: ri.min(rj),
        sqrt_reduced_mass,
        dt: step.dt,
    };
    let (ai, aj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
    let vc = vi - vj + (wi * ai + wj * aj).cross(&n);
    let reduced_inertia = if friction.rolling > 0.0 {
        let inertia_i = moment_of_inertia(b.m[i], ri) * step.mass_scaling;
        let inertia_j = moment_of_inertia(b.m[j], rj) * step.mass_scaling;
        inertia_i * inertia_j / (inertia_i + inertia_j)
    } else {
        0.0
    };
    let k = ContactKinematics {
        normal: n,
        slip: vc - n * vc.dot(&n),
        relative_spin: wi - wj,
        reduced_inertia,
    };
    let mut blank = ContactState::default();
    let state = if step.history { s } else { &mut blank };
    let c = if COMMIT {
        law.contact_force::<true>(&g, &k, friction, state, spring)
    } else {
        let mut trial = *spring;
        let c = law.contact_force::<false>(&g, &k, friction, state, &mut trial);
        *force = c.normal;
        tally.max_relative_overlap = tally.max_relative_overlap.max(overlap / g.r_min);
        c
    };
    tally.contacts += 1;
    let ft = c.tangential.force;
    PairOut {
        force: n * c.normal - ft,
        torque_i: (n * ai).cross(&ft) + c.tangential.rolling_torque,
        torque_j: (n * aj).cross(&ft) - c.tangential.rolling_torque,
    }
}
