//! Particle–wall contacts of the die (`docs/model.md`, Walls: the compaction law with the wall as a body of
//! infinite mass), and the list of the particles near a wall that the force pass visits.

use super::SolverBodies;
use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::math::Vec3;
use crate::neighbour::VerletList;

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

/// The compaction law of each particle's wall contacts: one for every particle (a
/// [`KelvinVoigt`]), or its material's ([`WallLawsByMaterial`]).
pub trait WallLaws {
    /// The law of particle `i`'s wall contacts.
    fn law(&self, i: usize) -> &KelvinVoigt;
}

impl WallLaws for KelvinVoigt {
    #[inline(always)]
    fn law(&self, _: usize) -> &KelvinVoigt {
        self
    }
}

/// The wall laws of a mixed powder: particle i takes `laws[material[i]]`.
#[derive(Debug, Clone, Copy)]
pub struct WallLawsByMaterial<'a> {
    /// The law of each material.
    pub laws: &'a [KelvinVoigt],
    /// Each particle's material id.
    pub material: &'a [u16],
}

impl WallLaws for WallLawsByMaterial<'_> {
    #[inline(always)]
    fn law(&self, i: usize) -> &KelvinVoigt {
        &self.laws[self.material[i] as usize]
    }
}

/// Visit every particle–wall contact of the die: `visit(i, wall, s, force_on_particle, u)`,
/// where `s` is the vector from the centre to the contact point (for eq. 23) and `u` the
/// overlap, m. Wall contacts always use
/// the compaction law (`docs/model.md`, Walls) with the wall as a body of infinite mass.
#[inline]
pub fn die_wall_contacts(
    die: &DieGeometry,
    law: &KelvinVoigt,
    bodies: &SolverBodies,
    mass_scaling: f64,
    visit: impl FnMut(usize, WallKind, Vec3, Vec3, f64),
) {
    die_wall_contacts_of(die, law, bodies, 0..bodies.x.len(), mass_scaling, visit);
}

/// [`die_wall_contacts`] of the particles `indices`, in their order.
#[inline]
pub(super) fn die_wall_contacts_of(
    die: &DieGeometry,
    laws: &impl WallLaws,
    bodies: &SolverBodies,
    indices: impl IntoIterator<Item = usize>,
    mass_scaling: f64,
    mut visit: impl FnMut(usize, WallKind, Vec3, Vec3, f64),
) {
    for i in indices {
        let law = laws.law(i);
        let k = law.stiffness;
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
            visit(i, WallKind::Die, n * (r - 0.5 * u), -n * f, u);
        }
        if x.z < r {
            let u = r - x.z;
            let f = (k * u - c() * v.z).max(0.0);
            visit(
                i,
                WallKind::Bottom,
                Vec3::new(0.0, 0.0, -(r - 0.5 * u)),
                Vec3::new(0.0, 0.0, f),
                u,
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
                u,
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

/// The die wall pass of the particles `near` (increasing indices) in `first..first + f.len()`:
/// their forces added into `f`, each wall force given to `term` (the particle's place in `f`,
/// the wall, the force), and the counts and the largest overlap (which no order changes) as a
/// tally without sums.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn wall_pass(
    die: &DieGeometry,
    law: &KelvinVoigt,
    bodies: &SolverBodies,
    mass_scaling: f64,
    near: &[u32],
    first: usize,
    f: &mut [Vec3],
    mut term: impl FnMut(usize, WallKind, Vec3),
) -> WallTally {
    let mut t = WallTally::default();
    debug_assert!(
        near.iter()
            .all(|&i| (first..first + f.len()).contains(&(i as usize))),
        "the listed particles are the pass's"
    );
    die_wall_contacts_of(
        die,
        law,
        bodies,
        near.iter().map(|&i| i as usize),
        mass_scaling,
        |i, wall, _, fv, u| {
            f[i - first] += fv;
            t.contacts += 1;
            // the division only where u / r can exceed the largest so far: fl(u / r) > m needs
            // u > m r (1 − ε) in exact arithmetic, which u ≥ m r (1 − 2⁻⁵⁰) keeps (for m ≥ 0)
            let r = bodies.r[i];
            if u >= t.max_relative_overlap * r * (1.0 - f64::EPSILON * 4.0) {
                t.max_relative_overlap = t.max_relative_overlap.max(u / r);
            }
            t.top_contacts += (wall == WallKind::Top) as usize;
            term(i - first, wall, fv);
        },
    );
    t
}

/// Add the die wall forces into `f` and return their sums, visiting the particles `near`
/// (increasing indices; [`NearWalls::update`] lists them, [`list_near_walls`] with a margin of
/// 0 lists every particle that touches a wall now): a particle left out adds nothing. Every
/// particle that touches a wall must be in `near`; the forces and sums are then those of a pass
/// over every particle, bit for bit.
///
/// With more than one thread and from [`crate::neighbour::PairBlocks::SPLIT_FROM`] particles,
/// two tasks take half the particles each, and every particle's three terms of the sums
/// (`scratch`, kept for the next pass) are added afterwards in particle order: bitwise the sums
/// of one thread.
// the pass's inputs are the die, the law, the particles, the list, the output and the step's
// scaling and threads: a struct would only rename them
#[allow(clippy::too_many_arguments)]
pub fn die_wall_forces(
    die: &DieGeometry,
    law: &KelvinVoigt,
    bodies: &SolverBodies,
    near: &[u32],
    f: &mut [Vec3],
    mass_scaling: f64,
    scratch: &mut Vec<[f64; 3]>,
    threads: usize,
) -> WallTally {
    let n = bodies.x.len();
    assert_eq!(f.len(), n, "a force for every particle");
    if !crate::workers::shares_one_block(threads, n) {
        let (mut top, mut bottom, mut die_force) = (0.0, 0.0, 0.0);
        let t = wall_pass(
            die,
            law,
            bodies,
            mass_scaling,
            near,
            0,
            f,
            |_, wall, fv| match wall {
                WallKind::Top => top -= fv.z,
                WallKind::Bottom => bottom += fv.z,
                WallKind::Die => die_force += fv.norm(),
            },
        );
        return WallTally {
            top_force: top,
            bottom_force: bottom,
            die_force,
            ..t
        };
    }
    if scratch.len() < n {
        scratch.resize(n, [0.0; 3]);
    }
    let terms = &mut scratch[..n];
    let mid = n / 2;
    let (f_a, f_b) = f.split_at_mut(mid);
    let (terms_a, terms_b) = terms.split_at_mut(mid);
    let (near_a, near_b) = near.split_at(near.partition_point(|&i| (i as usize) < mid));
    // each half's terms of the sums by particle (0 for a wall not touched)
    let half = |first: usize, near: &[u32], f: &mut [Vec3], terms: &mut [[f64; 3]]| {
        terms.fill([0.0; 3]);
        wall_pass(
            die,
            law,
            bodies,
            mass_scaling,
            near,
            first,
            f,
            |k, wall, fv| match wall {
                WallKind::Top => terms[k][0] = fv.z,
                WallKind::Bottom => terms[k][1] = fv.z,
                WallKind::Die => terms[k][2] = fv.norm(),
            },
        )
    };
    let (ta, tb) = rayon::join(
        || half(0, near_a, f_a, terms_a),
        || half(mid, near_b, f_b, terms_b),
    );
    let mut t = WallTally {
        contacts: ta.contacts + tb.contacts,
        top_contacts: ta.top_contacts + tb.top_contacts,
        max_relative_overlap: ta.max_relative_overlap.max(tb.max_relative_overlap),
        ..WallTally::default()
    };
    // every particle's terms in particle order; a particle off a wall adds +0 (or subtracts
    // it), which leaves each sum as it is: they start at +0 and never turn −0, since a
    // wall force is `max(·, 0)` and the norm is not negative
    for term in terms.iter() {
        t.top_force -= term[0];
        t.bottom_force += term[1];
        t.die_force += term[2];
    }
    t
}

/// The particles whose gap to a wall of `die` is below `margin` (m), in increasing order, into
/// `out`: the die wall `R − ρ − r`, the bottom punch `z − r`, the top punch `top − z − r`. A
/// margin of 0 lists the particles that touch a wall (the tests of [`die_wall_contacts`]).
pub fn list_near_walls(die: &DieGeometry, bodies: &SolverBodies, margin: f64, out: &mut Vec<u32>) {
    out.clear();
    // made at Verlet builds and after the punch travelled most of the skin, not every step:
    // the plain filter is cheap enough
    out.extend(
        bodies
            .x
            .iter()
            .zip(&bodies.r)
            .enumerate()
            .filter(|&(_, (x, &r))| {
                // ρ > R − r − margin, as the die wall's test ρ² > (R − r)² is written
                let inner = die.radius - r - margin;
                (inner <= 0.0 || x.x * x.x + x.y * x.y > inner * inner)
                    || x.z < r + margin
                    || x.z + r > die.top - margin
            })
            .map(|(i, _)| i as u32),
    );
}

/// The particles that can touch a die wall before the next listing: a Verlet list for the
/// walls (a resource), so that the wall pass skips the particles deep inside the die (in the
/// NiAl run most of them; `docs/performance.md`, "What a scene skips").
///
/// A listing takes the particles within the Verlet skin `s` of a wall ([`list_near_walls`]). A
/// particle left out was at least `s` from every wall; since then it moved at most `d + d₀`
/// (`d`: the largest displacement from the Verlet list's references now, `d₀`: at the
/// listing) and the top punch `Δh`. So it cannot touch a wall while `d + d₀ + Δh < s`; the
/// list is made again when that sum reaches [`NearWalls::SAFETY`] of `s`, at every Verlet
/// build, and whenever the bound is unknown (particles moved by hand, an affine contraction,
/// another particle count or die).
#[derive(bevy_ecs::prelude::Resource, Debug, Default, Clone)]
pub struct NearWalls {
    list: Vec<u32>,
    at: Option<Listing>,
    /// Listings made so far.
    pub listings: u64,
}

/// What a listing of [`NearWalls`] was made for.
#[derive(Debug, Clone, Copy)]
struct Listing {
    build: u64,
    n: usize,
    radius: f64,
    margin: f64,
    top: f64,
    /// The largest displacement from the Verlet references at the listing, m.
    moved: f64,
}

impl NearWalls {
    /// The part of the margin the displacements and the punch's travel may use before the list
    /// is made again (the rest is far above any rounding of the gaps).
    pub const SAFETY: f64 = 0.9;

    /// The particles (increasing indices) that can touch a wall of `die` now: the last listing,
    /// or a new one when the last no longer bounds them (see [`NearWalls`]).
    pub fn update(
        &mut self,
        die: &DieGeometry,
        bodies: &SolverBodies,
        verlet: &VerletList,
    ) -> &[u32] {
        let n = bodies.x.len();
        let moved = verlet.moved.map(f64::sqrt).filter(|d| d.is_finite());
        let margin = verlet.skin;
        let holds = match (self.at, moved) {
            (Some(l), Some(d)) => {
                l.build == verlet.builds
                    && l.n == n
                    && l.margin == margin
                    && verlet.contraction == 1.0
                    // a die that expands or contracts moves its wall (thermal expansion), and
                    // radii that grew take from every gap
                    && d + l.moved + (die.top - l.top).abs() + (die.radius - l.radius).abs()
                        + verlet.growth
                        < Self::SAFETY * margin
            }
            _ => false,
        };
        if !holds {
            list_near_walls(die, bodies, margin, &mut self.list);
            self.listings += 1;
            self.at = moved.map(|d| Listing {
                build: verlet.builds,
                n,
                radius: die.radius,
                margin,
                top: die.top,
                moved: d,
            });
        }
        &self.list
    }
}
