//! Measurement: the macroscopic state of the specimen — stresses by two-level averaging
//! (eq. 19–26), density, coordination, energies, punch stress.

use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::forces::{DieGeometry, SolverBodies, die_wall_contacts};
use crate::math::{Mat3, Vec3};
use crate::neighbour::{ContactList, Space};
use bevy_ecs::prelude::*;

/// One `/process` sample (`docs/model.md`, Recordings), SI units, tension positive.
#[derive(Resource, Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sample {
    /// Process time, s.
    pub time: f64,
    /// Step.
    pub step: u64,
    /// Lower-case phase name.
    pub phase: crate::phases::ProcessPhase,
    /// Temperature, K.
    pub temperature: f64,
    /// Applied pressure, Pa.
    pub pressure: f64,
    /// Measured punch force / die area, Pa (0 outside a die).
    pub punch_stress: f64,
    /// Specimen height (top punch position), m (0 outside a die).
    pub height: f64,
    /// Σ V_p / V.
    pub relative_density: f64,
    /// Specimen stress by eq. 25 (branch vectors), Pa.
    pub stress: Mat3,
    /// Specimen stress by eq. 24 (volume average of particle stresses), Pa.
    pub stress_by_particles: Mat3,
    /// Principal stresses, ascending, Pa.
    pub principal_stress: [f64; 3],
    /// Mean particle–particle contacts per particle.
    pub coordination: f64,
    /// Particle pairs touching or bonded.
    pub contacts: usize,
    /// Translational kinetic energy of the simulated (mass-scaled) system, J.
    pub kinetic_energy: f64,
    /// Rotational kinetic energy ½ Σ I S ω² of the simulated system, `I = 2/5 m r²`, J.
    pub rotational_energy: f64,
    /// Elastic energy stored in the contact springs, J.
    pub elastic_energy: f64,
    /// Total normal force on the die wall over its contact area π D H, Pa (compression positive).
    pub wall_traction: f64,
    /// Force of the particles on the bottom punch (or the floor) over the die area, Pa (0
    /// without a die).
    pub bottom_punch_stress: f64,
    /// [`asymmetry`] of the specimen stress `stress`.
    pub stress_asymmetry: f64,
    /// The particles' extent along z, `max(z + r) − min(z − r)`, m.
    pub specimen_height: f64,
    /// The particles' extent across the axis, `2 max(ρ + r)` with ρ the distance from the die's
    /// axis (without a die: from the vertical through the particles' centroid), m.
    pub specimen_diameter: f64,
    /// Solid fraction of the specimen's core ([`Extent::core_density`]); in a periodic box the
    /// relative density (the whole box is its core).
    pub core_density: f64,
    /// Largest overlap relative to the smaller radius.
    pub max_relative_overlap: f64,
    /// Stress, density and coordination fields over layers and rings.
    pub fields: Fields,
    /// What plugins measured at this sample, by column name, in the order they added it
    /// (see [`crate::record`]); empty without such plugins.
    pub extra: Vec<(String, f64)>,
}

/// One cell of a stress field: a layer (slab along z) or a ring (equal-area annulus of the die).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FieldCell {
    /// Volume-weighted stress of the particles' parts in the cell (eq. 24 over the cell):
    /// `(1/V_cell) Σ w_p V_p σ_p`, `w_p` the part of particle p's volume in it, Pa.
    pub stress: Mat3,
    /// Σ w_p V_p / V_cell.
    pub relative_density: f64,
    /// Particle–particle contacts per particle in the cell, `Σ w_p z_p / Σ w_p`.
    pub coordination: f64,
    /// Cell volume, m³.
    pub volume: f64,
}

impl FieldCell {
    /// Axial stress σ_zz, Pa.
    pub fn axial(&self) -> f64 {
        self.stress[(2, 2)]
    }
    /// In-plane mean stress (σ_xx + σ_yy)/2, Pa.
    pub fn radial(&self) -> f64 {
        0.5 * (self.stress[(0, 0)] + self.stress[(1, 1)])
    }
}

/// The paper's "averaging over representative volume elements defined for any point": the
/// specimen cut into `layers` slabs of equal height along z and (in a die) `rings` annuli of
/// equal area. A particle is shared between the cells it crosses by the parts of its volume
/// in each: exactly between layers (the spherical caps cut by the planes between them), and
/// between rings as if the cylinder between two rings were a plane across it (its radius is
/// many particle radii); the first cell takes what lies before it and the last what lies
/// beyond, so the weights of a particle sum to one and, since the cells tile the specimen,
/// `Σ V_cell σ_cell = V σ̄` (eq. 24) exactly. (Counted whole at its centre instead, a particle
/// leaves a ring narrower than itself nearly empty: the outer ring of a die, where the wall
/// layers the centres.)
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fields {
    /// Layers from the bottom up.
    pub layers: Vec<FieldCell>,
    /// Rings from the axis out (die only).
    pub rings: Vec<FieldCell>,
}

/// Geometry of the field cells.
#[derive(Debug, Clone, Copy)]
pub enum FieldGeometry {
    /// A die of `radius` and height `height`.
    Die { radius: f64, height: f64 },
    /// A periodic box (layers only).
    Box { size: Vec3 },
    /// A free compact (no die): the cylinder of its [`Extent`] about the vertical through
    /// `axis`; particles whose centres lie outside it (loose ones) are in no cell.
    Compact { axis: (f64, f64), extent: Extent },
    /// No fields.
    None,
}

/// Average particle stresses, volumes and contact counts over layers and rings.
pub fn fields(
    geometry: FieldGeometry,
    layers: usize,
    rings: usize,
    bodies: &SolverBodies,
    res: &StressResult,
) -> Fields {
    let (height, z0, ring_radius, cross_section) = match geometry {
        FieldGeometry::Die { radius, height } => (
            height,
            0.0,
            Some(radius),
            std::f64::consts::PI * radius * radius,
        ),
        FieldGeometry::Compact { extent: e, .. } if e.hi > e.lo && e.reach > 0.0 => (
            e.hi - e.lo,
            e.lo,
            Some(e.reach),
            std::f64::consts::PI * e.reach * e.reach,
        ),
        FieldGeometry::Box { size } => (size.z, 0.0, None, size.x * size.y),
        FieldGeometry::Compact { .. } | FieldGeometry::None => return Fields::default(),
    };
    let axis = match geometry {
        FieldGeometry::Compact { axis, .. } => axis,
        _ => (0.0, 0.0),
    };
    let inside = |x: &Vec3| match geometry {
        FieldGeometry::Compact { extent, .. } => extent.holds(x, axis),
        _ => true,
    };
    let mut out = Fields {
        layers: vec![
            FieldCell {
                volume: cross_section * height / layers as f64,
                ..Default::default()
            };
            layers
        ],
        rings: match ring_radius {
            Some(_) => vec![
                FieldCell {
                    volume: cross_section * height / rings as f64,
                    ..Default::default()
                };
                rings
            ],
            None => Vec::new(),
        },
    };
    // Σ w_p of each cell (for the coordination)
    let mut weight_l = vec![0.0f64; layers];
    let mut weight_r = vec![0.0f64; out.rings.len()];
    let dz = height / layers as f64;
    for (k, x) in bodies.x.iter().enumerate() {
        if !inside(x) {
            continue;
        }
        let r = bodies.r[k];
        let vp = sphere_volume(r);
        let add = |cell: &mut FieldCell, sum: &mut f64, w: f64| {
            cell.stress += res.particle[k] * (w * vp);
            cell.relative_density += w * vp;
            cell.coordination += w * res.contact_count[k] as f64;
            *sum += w;
        };
        let z = match geometry {
            FieldGeometry::Box { size } => (x.z - z0).rem_euclid(size.z),
            _ => x.z - z0,
        };
        // the part of the sphere below the plane between layers m − 1 and m (0 below the
        // first layer, 1 above the last)
        let below = |m: usize| match m {
            0 => 0.0,
            m if m >= layers => 1.0,
            m => inside_fraction(m as f64 * dz - z, r),
        };
        let cell = |c: f64| ((c / dz).floor().max(0.0) as usize).min(layers - 1);
        share(cell(z - r), cell(z + r), below, |l, w| {
            add(&mut out.layers[l], &mut weight_l[l], w)
        });
        if let Some(radius) = ring_radius {
            let n = rings as f64;
            let rho = radial(x, axis);
            // ring j spans ρ²/R² in [j/n, (j+1)/n]; the part of the sphere within the
            // cylinder of ring j's inner radius (0 for the first, 1 beyond the last)
            let within = |j: usize| match j {
                0 => 0.0,
                j if j >= rings => 1.0,
                j => inside_fraction(radius * (j as f64 / n).sqrt() - rho, r),
            };
            let ring = |q: f64| {
                let q = q.max(0.0) / radius;
                ((q * q * n).floor() as usize).min(rings - 1)
            };
            share(ring(rho - r), ring(rho + r), within, |j, w| {
                add(&mut out.rings[j], &mut weight_r[j], w)
            });
        }
    }
    for (cells, weights) in [(&mut out.layers, &weight_l), (&mut out.rings, &weight_r)] {
        for (c, &w) in cells.iter_mut().zip(weights) {
            c.stress /= c.volume;
            c.relative_density /= c.volume;
            c.coordination = if w > 0.0 { c.coordination / w } else { 0.0 };
        }
    }
    out
}

/// Give each of the cells `first..=last` that a sphere crosses its part `w = F(c + 1) − F(c)`,
/// `F(c)` being the part of the sphere before cell c's lower boundary (0 for the first cell, 1
/// past the last), by `add(c, w)`, skipping cells it does not reach.
fn share(
    first: usize,
    last: usize,
    before: impl Fn(usize) -> f64,
    mut add: impl FnMut(usize, f64),
) {
    for c in first..=last {
        let w = before(c + 1) - before(c);
        if w > 0.0 {
            add(c, w);
        }
    }
}

impl Sample {
    /// Axial stress σ_zz, Pa.
    pub fn axial(&self) -> f64 {
        self.stress[(2, 2)]
    }
    /// Radial stress (σ_xx + σ_yy)/2, Pa.
    pub fn radial(&self) -> f64 {
        0.5 * (self.stress[(0, 0)] + self.stress[(1, 1)])
    }
    /// The specimen's height for people: between the punches in a die, else its own extent, m.
    pub fn shown_height(&self) -> f64 {
        if self.height > 0.0 {
            self.height
        } else {
            self.specimen_height
        }
    }
}

/// Particle and specimen stresses of one state.
pub struct StressResult {
    /// σ_p of each particle (eq. 23), Pa.
    pub particle: Vec<Mat3>,
    /// Σ_c L^c ⊗ F^c over all contacts (eq. 25 times V), N m.
    pub branch_sum: Mat3,
    /// Σ_p V_p σ_p (eq. 24 times V), N m.
    pub particle_sum: Mat3,
    /// Elastic energy, J.
    pub elastic_energy: f64,
    /// Total normal force on the die wall, N.
    pub die_force: f64,
    /// Particle–particle contacts of each particle.
    pub contact_count: Vec<u32>,
}

/// The normal stiffness the elastic energy `½ k (u − u₀)²` takes: one for every contact, or
/// each pair's materials' ([`crate::materials`]).
#[derive(Debug, Clone, Copy)]
pub enum Stiffness<'a> {
    /// k_n of every contact, N/m.
    Uniform(f64),
    /// By the particles' material ids.
    ByMaterial {
        /// The run's materials.
        materials: &'a crate::materials::Materials,
        /// Each particle's material id.
        material: &'a [u16],
    },
}

impl Stiffness<'_> {
    /// k_n of the pair of particles `i` and `j`, N/m.
    fn pair(&self, i: usize, j: usize) -> f64 {
        match self {
            Stiffness::Uniform(k) => *k,
            Stiffness::ByMaterial {
                materials,
                material,
            } => {
                materials
                    .pair(material[i] as usize, material[j] as usize)
                    .contact_stiffness
            }
        }
    }
    /// k_n of particle `i` against a wall, N/m.
    fn wall(&self, i: usize) -> f64 {
        match self {
            Stiffness::Uniform(k) => *k,
            Stiffness::ByMaterial {
                materials,
                material,
            } => materials.list[material[i] as usize].contact_stiffness,
        }
    }
}

/// Compute per-particle stresses (eq. 23) and both specimen sums (eq. 24, 25) from the pair
/// forces of the last evaluation and the die wall contacts (which enter through `s^c`).
///
/// For a pair, the contact point lies mid-way through the overlap; the force on `i` is
/// `F = −f n` (n from i to j, f > 0 repulsive), `s_i = n (r_i − u/2)`, `s_j = −n (r_j − u/2)`,
/// so `s_i ⊗ F_i + s_j ⊗ F_j = L ⊗ F_i` with the branch vector `L = x_j − x_i` (eq. 26):
/// compression is negative.
///
/// With tangential forces (`vectors`: each pair's force on j of the last evaluating pass,
/// [`crate::forces::frictional::PairOut`]) the whole force vector enters; the tensors are then
/// not symmetric in general (see [`asymmetry`]).
pub fn stresses<S: Space>(
    space: &S,
    bodies: &SolverBodies,
    contacts: &ContactList,
    walls: WallContacts,
    mass_scaling: f64,
    stiffness: Stiffness,
) -> StressResult {
    let vectors = (contacts.pair_out.len() == contacts.pairs.len()
        && !contacts.tangential.is_empty())
    .then_some(&contacts.pair_out[..]);
    let n = bodies.x.len();
    let mut particle = vec![Mat3::zeros(); n];
    let mut contact_count = vec![0u32; n];
    let mut branch_sum = Mat3::zeros();
    let mut elastic = 0.0;
    for (p, ((&(i, j), &f), st)) in contacts
        .pairs
        .iter()
        .zip(&contacts.force)
        .zip(&contacts.state)
        .enumerate()
    {
        let (i, j) = (i as usize, j as usize);
        let d = space.delta(&bodies.x[i], &bodies.x[j]);
        let dist = d.norm();
        let u = bodies.r[i] + bodies.r[j] - dist;
        if u <= 0.0 || dist == 0.0 {
            continue;
        }
        let nv = d / dist;
        contact_count[i] += 1;
        contact_count[j] += 1;
        let fi = match vectors {
            Some(out) => -out[p].force,
            None => -nv * f,
        };
        let si = nv * (bodies.r[i] - 0.5 * u);
        let sj = -nv * (bodies.r[j] - 0.5 * u);
        particle[i] += si * fi.transpose();
        particle[j] += sj * (-fi).transpose();
        branch_sum += d * fi.transpose();
        let e = u - st.rest_overlap;
        elastic += 0.5 * stiffness.pair(i, j) * e * e;
    }
    let mut die_force = 0.0;
    let listed = matches!(walls, WallContacts::Listed(_));
    let mut wall = |i: usize, wall: crate::forces::WallKind, s: Vec3, fv: Vec3, u: f64| {
        let c = s * fv.transpose();
        particle[i] += c;
        branch_sum += c;
        elastic += 0.5 * stiffness.wall(i) * u * u;
        if wall == crate::forces::WallKind::Die {
            die_force += if listed {
                // the normal part of a force with a tangential one
                fv.dot(&s).abs() / s.norm()
            } else {
                fv.norm()
            };
        }
    };
    match walls {
        WallContacts::None => {}
        WallContacts::Die(g, law) => die_wall_contacts(g, law, bodies, mass_scaling, &mut wall),
        WallContacts::Floor(law) => {
            crate::forces::floor_contacts_of(law, bodies, 0..n, mass_scaling, &mut wall)
        }
        WallContacts::Listed(list) => {
            for c in list {
                wall(c.particle as usize, c.wall, c.lever, c.force, c.overlap);
            }
        }
    }
    let mut particle_sum = Mat3::zeros();
    for (k, p) in particle.iter_mut().enumerate() {
        let vp = sphere_volume(bodies.r[k]);
        particle_sum += *p;
        *p /= vp;
    }
    StressResult {
        particle,
        branch_sum,
        particle_sum,
        elastic_energy: elastic,
        die_force,
        contact_count,
    }
}

/// Where a specimen's particles reach: `max(z + r)`, `min(z − r)` and `max(ρ + r)`, ρ the
/// distance from the vertical through the axis, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    /// Lowest point, m.
    pub lo: f64,
    /// Highest point, m.
    pub hi: f64,
    /// Largest distance from the axis, m.
    pub reach: f64,
}

impl Extent {
    /// The extent of the particles about the vertical through `axis` (x, y); with `body` (each
    /// particle's particle–particle contacts, some of them non-zero) of the particles that touch
    /// another only: a loose particle that has left a free compact is not part of it. Zeros
    /// without particles.
    pub fn of(bodies: &SolverBodies, axis: (f64, f64), body: Option<&[u32]>) -> Self {
        let (mut lo, mut hi, mut reach) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for (k, (x, &r)) in bodies.x.iter().zip(&bodies.r).enumerate() {
            if body.is_some_and(|c| c[k] == 0) {
                continue;
            }
            lo = lo.min(x.z - r);
            hi = hi.max(x.z + r);
            reach = reach.max(radial(x, axis) + r);
        }
        if lo > hi {
            return Extent {
                lo: 0.0,
                hi: 0.0,
                reach: 0.0,
            };
        }
        Extent { lo, hi, reach }
    }

    /// Whether the centre `x` lies within the extent about the vertical through `axis`.
    pub fn holds(&self, x: &Vec3, axis: (f64, f64)) -> bool {
        x.z >= self.lo && x.z <= self.hi && radial(x, axis) <= self.reach
    }

    /// Height `hi − lo` and diameter `2 reach`, m.
    pub fn size(&self) -> (f64, f64) {
        (self.hi - self.lo, 2.0 * self.reach)
    }

    /// The solid volume of the particles whose centres lie within the extent (the rattlers
    /// inside a compact count, particles that left it do not), m³.
    pub fn solid_volume(&self, bodies: &SolverBodies, axis: (f64, f64)) -> f64 {
        bodies
            .x
            .iter()
            .zip(&bodies.r)
            .filter(|(x, _)| self.holds(x, axis))
            .map(|(_, &r)| sphere_volume(r))
            .sum()
    }

    /// Solid fraction of the specimen's core: the coaxial cylinder of [`CORE_FRACTION`] of the
    /// extent's radius and height about its mid-height, each sphere counted by the part of its
    /// volume within the core's end planes and within its mantle (the mantle taken as a plane
    /// across a sphere, its radius being many particle radii). Away from the free surface and
    /// the punches, it is the density a section through a compact's middle shows, and it
    /// follows a free compact's densification where the extent does not (a surface particle
    /// held by one neck stays where it was). 0 for an empty extent.
    pub fn core_density(&self, bodies: &SolverBodies, axis: (f64, f64)) -> f64 {
        let radius = CORE_FRACTION * self.reach;
        let (mid, half) = (
            0.5 * (self.lo + self.hi),
            0.5 * CORE_FRACTION * (self.hi - self.lo),
        );
        if radius <= 0.0 || half <= 0.0 {
            return 0.0;
        }
        let solid: f64 = bodies
            .x
            .iter()
            .zip(&bodies.r)
            .map(|(x, &r)| {
                let axial = inside_fraction(half - (x.z - mid).abs(), r);
                if axial == 0.0 {
                    return 0.0;
                }
                axial * inside_fraction(radius - radial(x, axis), r) * sphere_volume(r)
            })
            .sum();
        solid / (std::f64::consts::PI * radius * radius * 2.0 * half)
    }
}

/// The core of a specimen: a coaxial cylinder of this fraction of its radius and of its height,
/// about its mid-height.
pub const CORE_FRACTION: f64 = 0.6;

/// Fraction of a sphere's volume on the inner side of a plane at signed distance `h` from its
/// centre (`h > 0`: the centre is inside), `1 − (r − h)² (2r + h) / (4 r³)` for |h| < r (the
/// spherical cap's volume `π (r − h)² (2r + h) / 3` over the sphere's).
#[inline]
pub fn inside_fraction(h: f64, r: f64) -> f64 {
    if h >= r {
        1.0
    } else if h <= -r {
        0.0
    } else {
        1.0 - (r - h) * (r - h) * (2.0 * r + h) / (4.0 * r * r * r)
    }
}

/// Distance of `x` from the vertical through `axis` (x, y), m.
fn radial(x: &Vec3, axis: (f64, f64)) -> f64 {
    ((x.x - axis.0).powi(2) + (x.y - axis.1).powi(2)).sqrt()
}

/// The particles' lowest and highest points, `min(z − r)` and `max(z + r)`, m (zeros without
/// particles).
pub fn z_extent(bodies: &SolverBodies) -> (f64, f64) {
    if bodies.x.is_empty() {
        return (0.0, 0.0);
    }
    bodies
        .x
        .iter()
        .zip(&bodies.r)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (x, &r)| {
            (lo.min(x.z - r), hi.max(x.z + r))
        })
}

/// The vertical through the particles' centroid, (x, y), m; with `body` (as in
/// [`Extent::of`]) through the centroid of the particles that touch another.
pub fn centroid_axis(bodies: &SolverBodies, body: Option<&[u32]>) -> (f64, f64) {
    let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
    for (k, x) in bodies.x.iter().enumerate() {
        if body.is_some_and(|c| c[k] == 0) {
            continue;
        }
        (n, sx, sy) = (n + 1, sx + x.x, sy + x.y);
    }
    let n = n.max(1) as f64;
    (sx / n, sy / n)
}

/// The wall contacts a stress measurement adds.
#[derive(Debug, Clone, Copy)]
pub enum WallContacts<'a> {
    /// None (periodic box, open space).
    None,
    /// The die's, frictionless (computed again from the positions).
    Die(&'a DieGeometry, &'a KelvinVoigt),
    /// The floor's, frictionless (computed again).
    Floor(&'a KelvinVoigt),
    /// As the last evaluating pass with tangential forces listed them.
    Listed(&'a [crate::forces::WallContact]),
}

/// How far a stress tensor is from symmetric: `‖(σ − σᵀ)/2‖ / ‖σ‖` (Frobenius norms; 0 for a
/// zero tensor). Without tangential forces every contact's term is symmetric and this is 0; with
/// them it measures how far the particles are from rotational equilibrium (Bagi 1996, where a
/// static packing has a symmetric average stress).
pub fn asymmetry(s: &Mat3) -> f64 {
    let size = s.norm();
    if size == 0.0 {
        return 0.0;
    }
    (0.5 * (s - s.transpose())).norm() / size
}

/// Volume of a sphere of radius `r`, m³.
#[inline]
pub fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Kinetic energy ½ Σ m S v², J, with the velocities at the time of the positions: the
/// central-difference scheme keeps half-step velocities, so `v_n = v_{n−1/2} + F_n/(m S) Δt/2`.
pub fn kinetic_energy(bodies: &SolverBodies, mass_scaling: f64) -> f64 {
    kinetic_energy_at(bodies, mass_scaling, 0.0)
}

/// Rotational kinetic energy ½ Σ I S ω², `I = 2/5 m r²` (a solid sphere), J, with the
/// half-step correction over `dt` as [`kinetic_energy_at`] (from the torques of the step, when
/// it has them).
pub fn rotational_energy_at(bodies: &SolverBodies, mass_scaling: f64, dt: f64) -> f64 {
    let mut e = 0.0;
    for (k, ((m, r), w)) in bodies.m.iter().zip(&bodies.r).zip(&bodies.w).enumerate() {
        let inertia = moment_of_inertia(*m, *r) * mass_scaling;
        let wn = match bodies.t.get(k) {
            Some(t) => w + t * (0.5 * dt / inertia),
            None => *w,
        };
        e += inertia * wn.norm_squared();
    }
    0.5 * e
}

/// Moment of inertia of a solid sphere, `2/5 m r²`, kg m².
#[inline]
pub fn moment_of_inertia(m: f64, r: f64) -> f64 {
    0.4 * m * r * r
}

/// [`kinetic_energy`] with the half-step correction over `dt` (0: the stored velocities).
pub fn kinetic_energy_at(bodies: &SolverBodies, mass_scaling: f64, dt: f64) -> f64 {
    let mut e = 0.0;
    for ((m, v), f) in bodies.m.iter().zip(&bodies.v).zip(&bodies.f) {
        let inertia = m * mass_scaling;
        let vn = v + f * (0.5 * dt / inertia);
        e += inertia * vn.norm_squared();
    }
    0.5 * e
}
