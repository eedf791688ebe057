//! The force loop: particle–particle contacts (generic over the contact law and the space)
//! and particle–wall contacts of the die.

use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::contact::{ContactLaw, ContactState, PairGeometry};
use crate::math::Vec3;
use crate::neighbour::Space;
use crate::neighbour::{ContactList, PairBlocks};

/// Structure-of-arrays view of the particles that the solver advances (Avian's "solver
/// bodies"): filled from the ECS components, written back to them at observation points (see
/// [`crate::components`]).
#[derive(bevy_ecs::prelude::Resource, Debug, Default, Clone)]
pub struct SolverBodies {
    /// Positions, m.
    pub x: Vec<Vec3>,
    /// Velocities, m/s.
    pub v: Vec<Vec3>,
    /// Forces accumulated in this step, N.
    pub f: Vec<Vec3>,
    /// Radii, m.
    pub r: Vec<f64>,
    /// Physical masses, kg.
    pub m: Vec<f64>,
}

/// Counts from one pass of the pair loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairTally {
    /// Pairs touching or bonded.
    pub contacts: usize,
    /// Largest overlap relative to the smaller radius (only when evaluating, `COMMIT = false`).
    pub max_relative_overlap: f64,
}

/// One candidate pair: `None` when apart (its history is reset when committing), else the unit
/// normal from i to j, the normal force and the overlap over the smaller radius.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    x: &[Vec3],
    v: &[Vec3],
    r: &[f64],
    (i, j): (usize, usize),
    s: &mut ContactState,
    root_m: f64,
    sqrt_s: f64,
    dt: f64,
) -> Option<(Vec3, f64, f64)> {
    // SAFETY: the Verlet list was built for `x.len()` particles (checked by the caller) from
    // indices 0..n only, so i, j < n for every slice indexed here.
    let (xi, xj, ri, rj) = unsafe {
        (
            x.get_unchecked(i),
            x.get_unchecked(j),
            *r.get_unchecked(i),
            *r.get_unchecked(j),
        )
    };
    let d = space.delta(xi, xj);
    let sum = ri + rj;
    let dist2 = d.norm_squared();
    if dist2 >= sum * sum {
        // apart: no force, and a neck or history is lost
        if COMMIT && s.touching {
            *s = ContactState::default();
        }
        return None;
    }
    let dist = dist2.sqrt();
    let nv = d * (1.0 / dist);
    // SAFETY: as above
    let (vi, vj) = unsafe { (v.get_unchecked(i), v.get_unchecked(j)) };
    let g = PairGeometry {
        overlap: sum - dist,
        approach_rate: (vi - vj).dot(&nv),
        r_star: ri * rj / sum,
        r_min: ri.min(rj),
        sqrt_reduced_mass: root_m * sqrt_s,
        dt,
    };
    let fn_ = law.normal_force::<COMMIT>(&g, s);
    Some((nv, fn_, if COMMIT { 0.0 } else { g.overlap / g.r_min }))
}

/// What one block's pass needs besides its own slices.
struct PairInput<'a, L, S> {
    law: &'a L,
    space: &'a S,
    x: &'a [Vec3],
    v: &'a [Vec3],
    r: &'a [f64],
    sqrt_s: f64,
    dt: f64,
}

/// The slices of a run of consecutive blocks `first..first + count`.
struct BlockRun<'a> {
    first: usize,
    count: usize,
    pairs: &'a [(u32, u32)],
    state: &'a mut [ContactState],
    force: &'a mut [f64],
    sqrt_reduced_mass: &'a [f64],
    f: &'a mut [Vec3],
    cross: &'a mut [Vec3],
}

/// The pairs of one block, in pair order: `f[i] −= F`, and `f[j] += F` when j is in the block,
/// else F goes to the pair's cross slot.
#[inline(always)]
fn block_pass<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    base: usize,
    end: usize,
    run: BlockRun,
) -> PairTally {
    let mut t = PairTally::default();
    let mut c = 0;
    let BlockRun {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
        f,
        cross,
        ..
    } = run;
    for (((&(i, j), s), fk), &root_m) in pairs
        .iter()
        .zip(state.iter_mut())
        .zip(force.iter_mut())
        .zip(sqrt_reduced_mass)
    {
        let (i, j) = (i as usize, j as usize);
        let fv = match pair::<L, S, COMMIT>(
            inp.law,
            inp.space,
            inp.x,
            inp.v,
            inp.r,
            (i, j),
            s,
            root_m,
            inp.sqrt_s,
            inp.dt,
        ) {
            None => {
                *fk = 0.0;
                Vec3::zeros()
            }
            Some((nv, fn_, ov)) => {
                *fk = fn_;
                t.contacts += 1;
                t.max_relative_overlap = t.max_relative_overlap.max(ov);
                nv * fn_
            }
        };
        // SAFETY: i lies in the block (its rows) and j > i; j < end is in it too
        unsafe {
            *f.get_unchecked_mut(i - base) -= fv;
            if j < end {
                *f.get_unchecked_mut(j - base) += fv;
            } else {
                *cross.get_unchecked_mut(c) = fv;
                c += 1;
            }
        }
    }
    t
}

/// Run the blocks of `run`, halving it into two `rayon::join` tasks while `parallel`.
fn block_runs<L: ContactLaw, S: Space, const COMMIT: bool>(
    inp: &PairInput<L, S>,
    blocks: &PairBlocks,
    n: usize,
    run: BlockRun,
    parallel: bool,
) -> PairTally {
    let size = blocks.size;
    if run.count == 1 {
        let base = run.first * size;
        return block_pass::<L, S, COMMIT>(inp, base, (base + size).min(n), run);
    }
    let half = run.count / 2;
    let mid = run.first + half;
    let p0 = blocks.pair_start[run.first] as usize;
    let (pm, c0, cm) = (
        blocks.pair_start[mid] as usize - p0,
        blocks.cross_start[run.first] as usize,
        blocks.cross_start[mid] as usize,
    );
    let (pairs_a, pairs_b) = run.pairs.split_at(pm);
    let (state_a, state_b) = run.state.split_at_mut(pm);
    let (force_a, force_b) = run.force.split_at_mut(pm);
    let (rm_a, rm_b) = run.sqrt_reduced_mass.split_at(pm);
    let (f_a, f_b) = run.f.split_at_mut(half * size);
    let (cross_a, cross_b) = run.cross.split_at_mut(cm - c0);
    let a = BlockRun {
        first: run.first,
        count: half,
        pairs: pairs_a,
        state: state_a,
        force: force_a,
        sqrt_reduced_mass: rm_a,
        f: f_a,
        cross: cross_a,
    };
    let b = BlockRun {
        first: mid,
        count: run.count - half,
        pairs: pairs_b,
        state: state_b,
        force: force_b,
        sqrt_reduced_mass: rm_b,
        f: f_b,
        cross: cross_b,
    };
    let (ta, tb) = if parallel {
        rayon::join(
            || block_runs::<L, S, COMMIT>(inp, blocks, n, a, true),
            || block_runs::<L, S, COMMIT>(inp, blocks, n, b, true),
        )
    } else {
        (
            block_runs::<L, S, COMMIT>(inp, blocks, n, a, false),
            block_runs::<L, S, COMMIT>(inp, blocks, n, b, false),
        )
    };
    PairTally {
        contacts: ta.contacts + tb.contacts,
        max_relative_overlap: ta.max_relative_overlap.max(tb.max_relative_overlap),
    }
}

/// Particle–particle forces of every candidate pair, added into `f`.
///
/// The particles are cut into the fixed blocks of [`PairBlocks`] (their size depends on the
/// particle count only). Each block's rows of pairs are one task, in parallel with more than
/// one rayon thread; then every particle adds, in slot order, the forces of its pairs with
/// earlier blocks. Every particle's sum has the same terms in the same order for any number of
/// threads, so the result is bitwise the same. With `defer_cross` that last pass is left to
/// whoever calls [`PairBlocks::add_pending`] (the integration, which visits the particles
/// anyway: one parallel pass a step less).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub fn pair_forces<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    contacts: &mut ContactList,
    mass_scaling: f64,
    dt: f64,
    defer_cross: bool,
) -> PairTally {
    let n = bodies.x.len();
    assert!(
        contacts.built_for == n && bodies.v.len() == n && bodies.r.len() == n && f.len() == n,
        "the contact list and the solver view disagree on the particle count"
    );
    if n == 0 {
        return PairTally::default();
    }
    if contacts.blocks.built_for != Some(n) {
        contacts.index_blocks(n);
    }
    let inp = PairInput {
        law,
        space,
        x: &bodies.x,
        v: &bodies.v,
        r: &bodies.r,
        sqrt_s: mass_scaling.sqrt(),
        dt,
    };
    let ContactList {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
        blocks,
        ..
    } = contacts;
    let mut cross = std::mem::take(&mut blocks.cross_force);
    let count = blocks.pair_start.len() - 1;
    let parallel = rayon::current_num_threads() > 1 && count > 1;
    let run = BlockRun {
        first: 0,
        count,
        pairs,
        state,
        force,
        sqrt_reduced_mass,
        f,
        cross: &mut cross,
    };
    let tally = block_runs::<L, S, COMMIT>(&inp, blocks, n, run, parallel);
    blocks.cross_force = cross;
    let has_cross = !blocks.cross_force.is_empty();
    blocks.pending = defer_cross && has_cross;
    if has_cross && !defer_cross {
        // the cross pairs, per particle in slot order (a single block has none: no pass)
        let add = |(b, chunk): (usize, &mut [Vec3])| blocks.add_cross(b * blocks.size, chunk);
        if parallel {
            use rayon::prelude::*;
            f.par_chunks_mut(blocks.size).enumerate().for_each(add);
        } else {
            f.chunks_mut(blocks.size).enumerate().for_each(add);
        }
    }
    tally
}

/// Which wall a particle touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallKind {
    /// The cylindrical die wall.
    Die,
    /// The fixed bottom punch (z = 0).
    Bottom,
    /// The moving top punch.
    Top,
}

/// The die geometry a wall contact needs.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct DieGeometry {
    /// Die radius, m.
    pub radius: f64,
    /// Height of the top punch, m (bottom punch at 0).
    pub top: f64,
    /// Velocity of the top punch, m/s.
    pub top_velocity: f64,
}

/// Visit every particle–wall contact of the die: `visit(i, wall, s, force_on_particle)`, where
/// `s` is the vector from the centre to the contact point (for eq. 23). Wall contacts always use
/// the compaction law (SPEC §1) with the wall as a body of infinite mass.
#[inline]
pub fn die_wall_contacts(
    die: &DieGeometry,
    law: &KelvinVoigt,
    bodies: &SolverBodies,
    mass_scaling: f64,
    mut visit: impl FnMut(usize, WallKind, Vec3, Vec3),
) {
    let k = law.stiffness;
    for i in 0..bodies.x.len() {
        let (x, v, r) = (&bodies.x[i], &bodies.v[i], bodies.r[i]);
        // the dashpot (a square root) only for particles that touch a wall
        let c = || law.damping(bodies.m[i] * mass_scaling);
        // cylinder: outward normal (x, y)/ρ
        let rho2 = x.x * x.x + x.y * x.y;
        let reach = die.radius - r;
        if rho2 > reach * reach {
            let rho = rho2.sqrt();
            let n = if rho > 0.0 {
                Vec3::new(x.x / rho, x.y / rho, 0.0)
            } else {
                Vec3::x()
            };
            let u = rho + r - die.radius;
            let f = (k * u + c() * v.dot(&n)).max(0.0);
            visit(i, WallKind::Die, n * (r - 0.5 * u), -n * f);
        }
        if x.z < r {
            let u = r - x.z;
            let f = (k * u - c() * v.z).max(0.0);
            visit(
                i,
                WallKind::Bottom,
                Vec3::new(0.0, 0.0, -(r - 0.5 * u)),
                Vec3::new(0.0, 0.0, f),
            );
        }
        if x.z + r > die.top {
            let u = x.z + r - die.top;
            let f = (k * u + c() * (v.z - die.top_velocity)).max(0.0);
            visit(
                i,
                WallKind::Top,
                Vec3::new(0.0, 0.0, r - 0.5 * u),
                Vec3::new(0.0, 0.0, -f),
            );
        }
    }
}

/// Sums over the die wall contacts of one pass.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallTally {
    /// Force the particles exert on the top punch, upwards, N.
    pub top_force: f64,
    /// Force the particles exert on the bottom punch, downwards, N.
    pub bottom_force: f64,
    /// Total normal force on the die wall, N.
    pub die_force: f64,
    /// Number of particles touching the top punch.
    pub top_contacts: usize,
    /// Number of wall contacts.
    pub contacts: usize,
    /// Largest wall overlap relative to the radius.
    pub max_relative_overlap: f64,
}

/// Add the die wall forces into `f` and return their sums.
pub fn die_wall_forces(
    die: &DieGeometry,
    law: &KelvinVoigt,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    mass_scaling: f64,
) -> WallTally {
    let mut t = WallTally::default();
    die_wall_contacts(die, law, bodies, mass_scaling, |i, wall, s, fv| {
        f[i] += fv;
        t.contacts += 1;
        let r = bodies.r[i];
        t.max_relative_overlap = t.max_relative_overlap.max((r - s.norm()) * 2.0 / r);
        match wall {
            WallKind::Top => {
                t.top_force -= fv.z;
                t.top_contacts += 1;
            }
            WallKind::Bottom => t.bottom_force += fv.z,
            WallKind::Die => t.die_force += fv.norm(),
        }
    });
    t
}
