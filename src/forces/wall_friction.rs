//! Particle–wall contacts with the tangential model: the die wall, both punches and the floor
//! of an open container, each a body of infinite mass (`docs/model.md`, Walls and Tangential
//! contact). The normal force is the compaction law's, as in the frictionless pass
//! ([`super::die_wall_contacts`]); on it the tangential spring, its dashpot and Coulomb's limit
//! with `wall_friction`, and the rolling resistance ([`crate::contact::friction`]).
//!
//! The tangential springs live in [`WallSprings`]: one entry a wall contact, sorted by particle
//! and wall, rebuilt from the contacts of each committed step (a contact that comes apart
//! loses its spring). The pass is serial and visits contacts in particle order: its sums are
//! the same for any thread count.

use super::walls::{WallLaws, WallLawsByMaterial, die_wall_contacts_of};
use super::{DieGeometry, SolverBodies, WallKind, WallTally};
use crate::contact::friction::{ContactKinematics, Friction, TangentialSpring};
use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::math::Vec3;
use crate::measure::moment_of_inertia;

/// The tangential springs of the wall contacts: `(particle, wall, ξ)`, sorted by particle and
/// then wall (die, bottom, top; the floor is a bottom); and the contacts of the last
/// evaluating pass, for the stresses.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallSprings {
    /// `(particle, wall, ξ)` of the contacts of the last committed step.
    pub springs: Vec<(u32, u8, Vec3)>,
    /// The contacts of the last evaluating pass (not committed): particle, wall, the vector
    /// from the centre to the contact point, the whole force on the particle, the overlap.
    #[serde(skip)]
    pub evaluated: Vec<WallContact>,
    /// The springs being made by a committing pass (scratch, swapped with `springs`).
    #[serde(skip)]
    next: Vec<(u32, u8, Vec3)>,
}

/// One wall contact of an evaluating pass (see [`WallSprings::evaluated`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContact {
    /// Particle.
    pub particle: u32,
    /// Wall.
    pub wall: WallKind,
    /// From the particle's centre to the contact point, m.
    pub lever: Vec3,
    /// Normal and tangential force on the particle, N.
    pub force: Vec3,
    /// Overlap, m.
    pub overlap: f64,
}

fn wall_code(w: WallKind) -> u8 {
    match w {
        WallKind::Die => 0,
        WallKind::Bottom => 1,
        WallKind::Top => 2,
    }
}

/// The walls a pass visits: a die, or the floor of an open container.
#[derive(Debug, Clone, Copy)]
pub enum WallSet<'a> {
    /// The die wall and both punches.
    Die(&'a DieGeometry),
    /// A rigid plate at z = 0.
    Floor,
}

/// The normal contact of every particle `indices` with the floor z = 0 (as the bottom punch of
/// [`die_wall_contacts_of`]): `visit(i, wall, s, force_on_particle, u)`.
pub fn floor_contacts_of(
    laws: &impl WallLaws,
    bodies: &SolverBodies,
    indices: impl IntoIterator<Item = usize>,
    mass_scaling: f64,
    mut visit: impl FnMut(usize, WallKind, Vec3, Vec3, f64),
) {
    for i in indices {
        let law = laws.law(i);
        let (x, v, r) = (&bodies.x[i], &bodies.v[i], bodies.r[i]);
        if x.z < r {
            let u = r - x.z;
            let c = law.damping(bodies.m[i] * mass_scaling);
            let f = (law.stiffness * u - c * v.z).max(0.0);
            visit(
                i,
                WallKind::Bottom,
                Vec3::new(0.0, 0.0, -(r - 0.5 * u)),
                Vec3::new(0.0, 0.0, f),
                u,
            );
        }
    }
}

/// Each material's wall law and wall friction, and each particle's material id (a mixed
/// powder).
#[derive(Debug, Clone, Copy)]
pub struct WallMaterials<'a> {
    /// The compaction law of each material's wall contacts.
    pub laws: &'a [KelvinVoigt],
    /// The wall friction of each material.
    pub friction: &'a [Friction],
    /// Each particle's material id.
    pub material: &'a [u16],
}

/// What a frictional wall pass needs besides the particles.
#[derive(Debug, Clone, Copy)]
pub struct WallStep<'a> {
    /// The compaction law of the wall contacts.
    pub law: &'a KelvinVoigt,
    /// The particle–wall friction.
    pub friction: Friction,
    /// In a mixed powder, each particle's own law and friction instead of `law` and
    /// `friction`.
    pub materials: Option<WallMaterials<'a>>,
    /// Mass scaling S.
    pub mass_scaling: f64,
    /// Time step, s.
    pub dt: f64,
    /// Advance the springs (an advancing step); else only evaluate.
    pub commit: bool,
}

/// Add the wall forces and torques of the particles `near` (increasing indices; every
/// particle that touches a wall must be listed) into `f` and `t`, and return the sums. With
/// `step.commit` the springs become this step's.
pub fn frictional_wall_forces(
    walls: WallSet,
    step: &WallStep,
    bodies: &SolverBodies,
    near: &[u32],
    f: &mut [Vec3],
    t: &mut [Vec3],
    springs: &mut WallSprings,
) -> WallTally {
    let mut tally = WallTally::default();
    let (mut top, mut bottom, mut die_force) = (0.0, 0.0, 0.0);
    let old = std::mem::take(&mut springs.springs);
    let mut evaluated = std::mem::take(&mut springs.evaluated);
    evaluated.clear();
    let mut next = std::mem::take(&mut springs.next);
    next.clear();
    let mut cursor = 0;
    let top_velocity = match walls {
        WallSet::Die(d) => d.top_velocity,
        WallSet::Floor => 0.0,
    };
    let mut contact = |i: usize, wall: WallKind, s: Vec3, fv: Vec3, u: f64| {
        let code = wall_code(wall);
        let key = (i as u32, code);
        while cursor < old.len() && (old[cursor].0, old[cursor].1) < key {
            cursor += 1;
        }
        let mut spring = match old.get(cursor) {
            Some(&(p, w, xi)) if (p, w) == key => xi,
            _ => Vec3::zeros(),
        };
        let (x_v, w, r, m) = (bodies.v[i], bodies.w[i], bodies.r[i], bodies.m[i]);
        let lever = s.norm();
        let n = s / lever;
        let normal = fv.norm();
        let wall_velocity = match wall {
            WallKind::Top => Vec3::new(0.0, 0.0, top_velocity),
            _ => Vec3::zeros(),
        };
        let vc = x_v + w.cross(&s) - wall_velocity;
        let inertia = moment_of_inertia(m, r) * step.mass_scaling;
        let k = ContactKinematics {
            normal: n,
            slip: vc - n * vc.dot(&n),
            relative_spin: w,
            reduced_inertia: inertia,
        };
        let (law, friction) = match &step.materials {
            Some(w) => {
                let a = w.material[i] as usize;
                (&w.laws[a], &w.friction[a])
            }
            None => (step.law, &step.friction),
        };
        let spring_law = TangentialSpring {
            stiffness: friction.stiffness_ratio * law.stiffness,
            damping: law.damping(m * step.mass_scaling),
        };
        let ft = if step.commit {
            friction.sliding::<true>(spring_law, normal, &k, step.dt, &mut spring)
        } else {
            friction.sliding::<false>(spring_law, normal, &k, step.dt, &mut spring)
        };
        let rolling = friction.rolling_torque(normal, r, &k, step.dt);
        f[i] += fv + ft;
        t[i] += s.cross(&ft) + rolling;
        tally.contacts += 1;
        tally.max_relative_overlap = tally.max_relative_overlap.max(u / r);
        match wall {
            WallKind::Top => {
                top -= fv.z;
                tally.top_contacts += 1;
            }
            WallKind::Bottom => bottom += fv.z,
            WallKind::Die => die_force += fv.norm(),
        }
        if step.commit {
            if spring != Vec3::zeros() {
                next.push((key.0, key.1, spring));
            }
        } else {
            evaluated.push(WallContact {
                particle: i as u32,
                wall,
                lever: s,
                force: fv + ft,
                overlap: u,
            });
        }
    };
    let indices = near.iter().map(|&i| i as usize);
    let s = step.mass_scaling;
    match (walls, &step.materials) {
        (WallSet::Die(die), None) => {
            die_wall_contacts_of(die, step.law, bodies, indices, s, &mut contact)
        }
        (WallSet::Die(die), Some(w)) => {
            let laws = WallLawsByMaterial {
                laws: w.laws,
                material: w.material,
            };
            die_wall_contacts_of(die, &laws, bodies, indices, s, &mut contact)
        }
        (WallSet::Floor, None) => floor_contacts_of(step.law, bodies, indices, s, &mut contact),
        (WallSet::Floor, Some(w)) => {
            let laws = WallLawsByMaterial {
                laws: w.laws,
                material: w.material,
            };
            floor_contacts_of(&laws, bodies, indices, s, &mut contact)
        }
    }
    (springs.springs, springs.next) = if step.commit {
        (next, old)
    } else {
        (old, next)
    };
    springs.evaluated = evaluated;
    WallTally {
        top_force: top,
        bottom_force: bottom,
        die_force,
        ..tally
    }
}
