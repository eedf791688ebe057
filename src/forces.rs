//! The force loop: particle–particle contacts (generic over the contact law and the space)
//! and particle–wall contacts of the die.

use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::contact::{ContactLaw, ContactState, PairGeometry};
use crate::math::Vec3;
use crate::neighbour::ContactList;
use crate::neighbour::Space;

/// Structure-of-arrays view of the particles that the force loop reads (Avian's "solver
/// bodies"): copied from the ECS components at the start of every step.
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

/// Candidate pairs per parallel task: big enough that a task outweighs its scheduling.
pub const PAIRS_PER_TASK: usize = 4096;

/// Particles per parallel task of the force gather.
pub const PARTICLES_PER_TASK: usize = 1024;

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

/// Particle–particle forces of every candidate pair, added into `f`.
///
/// With more than one rayon thread the pairs are evaluated in parallel tasks of
/// [`PAIRS_PER_TASK`] pairs that only write their own pair's force vector; then every particle
/// gathers, in parallel, the forces of its pairs in pair order — first the pairs `(a, p)`,
/// `a < p`, then its own row `(p, b)` — which are the operations of the serial loop in the
/// serial loop's order, so the result is bitwise the same for any number of threads.
#[inline(never)]
pub fn pair_forces<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    contacts: &mut ContactList,
    mass_scaling: f64,
    dt: f64,
) -> PairTally {
    let n = bodies.x.len();
    assert!(
        contacts.built_for == n && bodies.v.len() == n && bodies.r.len() == n && f.len() == n,
        "the contact list and the solver view disagree on the particle count"
    );
    let (x, v, r) = (&bodies.x[..], &bodies.v[..], &bodies.r[..]);
    let sqrt_s = mass_scaling.sqrt();
    let parallel = rayon::current_num_threads() > 1 && contacts.pairs.len() >= 2 * PAIRS_PER_TASK;
    if parallel && (contacts.col_start.len() != n + 1 || contacts.row_start.len() != n + 1) {
        contacts.index_rows_and_columns(n);
    }
    let ContactList {
        pairs,
        state,
        force,
        pair_force,
        sqrt_reduced_mass,
        row_start,
        col_start,
        col_pairs,
        ..
    } = contacts;
    let add = |t: PairTally, u: PairTally| PairTally {
        contacts: t.contacts + u.contacts,
        max_relative_overlap: t.max_relative_overlap.max(u.max_relative_overlap),
    };
    if parallel {
        use rayon::prelude::*;
        pair_force.resize(pairs.len(), Vec3::zeros());
        let tally = pairs
            .par_chunks(PAIRS_PER_TASK)
            .zip(state.par_chunks_mut(PAIRS_PER_TASK))
            .zip(force.par_chunks_mut(PAIRS_PER_TASK))
            .zip(pair_force.par_chunks_mut(PAIRS_PER_TASK))
            .zip(sqrt_reduced_mass.par_chunks(PAIRS_PER_TASK))
            .map(|((((p, st), fo), pf), rm)| {
                let mut t = PairTally::default();
                for k in 0..p.len() {
                    let (i, j) = (p[k].0 as usize, p[k].1 as usize);
                    match pair::<L, S, COMMIT>(
                        law,
                        space,
                        x,
                        v,
                        r,
                        (i, j),
                        &mut st[k],
                        rm[k],
                        sqrt_s,
                        dt,
                    ) {
                        None => {
                            fo[k] = 0.0;
                            pf[k] = Vec3::repeat(f64::NAN);
                        }
                        Some((nv, fn_, ov)) => {
                            fo[k] = fn_;
                            pf[k] = nv * fn_;
                            t.contacts += 1;
                            t.max_relative_overlap = t.max_relative_overlap.max(ov);
                        }
                    }
                }
                t
            })
            .reduce(PairTally::default, add);
        let pair_force = &pair_force[..];
        f.par_chunks_mut(PARTICLES_PER_TASK)
            .enumerate()
            .for_each(|(c, chunk)| {
                for (q, fp) in chunk.iter_mut().enumerate() {
                    let p = c * PARTICLES_PER_TASK + q;
                    for &k in &col_pairs[col_start[p] as usize..col_start[p + 1] as usize] {
                        let fv = pair_force[k as usize];
                        if !fv.x.is_nan() {
                            *fp += fv;
                        }
                    }
                    for fv in &pair_force[row_start[p] as usize..row_start[p + 1] as usize] {
                        if !fv.x.is_nan() {
                            *fp -= *fv;
                        }
                    }
                }
            });
        return tally;
    }
    let mut tally = PairTally::default();
    for (((&(i, j), s), fk), root_m) in pairs
        .iter()
        .zip(state.iter_mut())
        .zip(force.iter_mut())
        .zip(sqrt_reduced_mass.iter())
    {
        let (i, j) = (i as usize, j as usize);
        match pair::<L, S, COMMIT>(law, space, x, v, r, (i, j), s, *root_m, sqrt_s, dt) {
            None => *fk = 0.0,
            Some((nv, fn_, ov)) => {
                *fk = fn_;
                let fv = nv * fn_;
                // SAFETY: as in `pair`
                unsafe {
                    *f.get_unchecked_mut(i) -= fv;
                    *f.get_unchecked_mut(j) += fv;
                }
                tally = add(
                    tally,
                    PairTally {
                        contacts: 1,
                        max_relative_overlap: ov,
                    },
                );
            }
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
