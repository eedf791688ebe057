//! The force loop: particle–particle contacts (generic over the contact law and the space)
//! and particle–wall contacts of the die.
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | the solver view, the pass's constants and [`pair_forces`], which picks the path |
//! | `kernel.rs` | [`PairKernel`]: which kernel runs, the fastest timed at start |
//! | `block.rs` | a block's pass over its pairs, and the run of blocks on any number of threads |
//! | `split.rs` | two threads sharing a single block, or owning halves of the rows ([`SplitRows`]) |
//! | `avx2.rs`, `avx512.rs` | the vector kernels (bitwise the scalar one) |
//! | `walls.rs` | the die wall and punch contacts |

use crate::contact::ContactLaw;
use crate::math::Vec3;
use crate::neighbour::ContactList;
use crate::neighbour::Space;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod block;
pub mod frictional;
mod kernel;
mod split;
mod wall_friction;
mod walls;

pub(crate) use block::SharedForces;
use block::*;
pub use kernel::PairKernel;
use split::*;
pub use split::{MAX_GHOST_RUNS, SplitRows};

pub use wall_friction::{
    WallContact, WallMaterials, WallSet, WallSprings, WallStep, floor_contacts_of,
    frictional_wall_forces,
};
pub use walls::{
    DieGeometry, NearWalls, WallKind, WallLaws, WallLawsByMaterial, WallTally, die_wall_contacts,
    die_wall_forces, list_near_walls,
};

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
    /// Angular velocities, rad/s.
    pub w: Vec<Vec3>,
    /// Torques accumulated in this step, N m: one per particle in a step with tangential
    /// contact forces, empty in a step without (the angular velocities then stay as they are).
    pub t: Vec<Vec3>,
    /// Radii at the reference temperature, m, and the radii's rates of change, m/s: one per
    /// particle in a run whose particles expand ([`crate::thermal`]), empty otherwise.
    pub r0: Vec<f64>,
    /// See [`SolverBodies::r0`].
    pub rdot: Vec<f64>,
    /// Material ids ([`crate::materials`]): one per particle in a powder that mixes materials,
    /// empty when every particle is of the first material.
    pub material: Vec<u16>,
}

impl SolverBodies {
    /// The highest point of any particle, `max(z + r)` (0 without particles), m.
    pub fn highest_point(&self) -> f64 {
        self.x
            .iter()
            .zip(&self.r)
            .map(|(x, r)| x.z + r)
            .fold(0.0, f64::max)
    }

    /// The solver view of a packing of spheres of `density` (kg/m³), with zero forces.
    pub fn from_packing(particles: &[crate::powder::ParticleInit], density: f64) -> Self {
        let volume = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        SolverBodies {
            x: particles.iter().map(|q| q.position).collect(),
            v: particles.iter().map(|q| q.velocity).collect(),
            f: vec![Vec3::zeros(); particles.len()],
            r: particles.iter().map(|q| q.radius).collect(),
            m: particles
                .iter()
                .map(|q| density * volume(q.radius))
                .collect(),
            w: particles.iter().map(|q| q.angular_velocity).collect(),
            t: Vec::new(),
            r0: Vec::new(),
            rdot: Vec::new(),
            material: Vec::new(),
        }
    }
}

/// Counts from one pass of the pair loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairTally {
    /// Pairs touching or bonded.
    pub contacts: usize,
    /// Largest overlap relative to the smaller radius (only when evaluating, `COMMIT = false`).
    pub max_relative_overlap: f64,
}

impl PairTally {
    /// The tally of two parts of a pass (no order changes a count or a maximum).
    pub(crate) fn merge(self, other: PairTally) -> PairTally {
        PairTally {
            contacts: self.contacts + other.contacts,
            max_relative_overlap: self.max_relative_overlap.max(other.max_relative_overlap),
        }
    }
}

/// The constants of one pass of the pair loop.
#[derive(Debug, Clone, Copy)]
pub struct PairStep {
    /// Mass scaling factor S (the dashpots use the scaled masses).
    pub mass_scaling: f64,
    /// Step over which the contacts' history advances, s.
    pub dt: f64,
    /// Leave the pairs across blocks to [`PairBlocks::add_pending`] (see [`pair_forces`]).
    pub defer_cross: bool,
    /// Implementation of the geometry (one this machine cannot run falls back to
    /// [`PairKernel::Scalar`]).
    pub kernel: PairKernel,
    /// Read and commit the contacts' history. Without it the law sees every contact in the
    /// default state and nothing is written to `ContactList::state`: for a law without
    /// [`ContactLaw::HISTORY`] when no contact has a permanent overlap or bond, the same forces
    /// (see [`crate::params::StepParams::history`]).
    pub history: bool,
    /// Threads the pass runs on (the same forces for any count).
    pub threads: usize,
}

/// Particle–particle forces of every candidate pair, written into `f` (its previous contents
/// are replaced: each block zeroes its particles' forces before its pass).
///
/// The particles are cut into the fixed blocks of [`PairBlocks`] (their size depends on the
/// particle count only). Each block's rows of pairs are one task, in parallel with more than
/// one rayon thread; then every particle adds, in slot order, the forces of its pairs with
/// earlier blocks. Every particle's sum has the same terms in the same order for any number of
/// threads, so the result is bitwise the same. With `defer_cross` that last pass is left to
/// whoever calls [`PairBlocks::add_pending`] (the integration, which visits the particles
/// anyway: one parallel pass a step less).
#[inline(never)]
pub fn pair_forces<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    contacts: &mut ContactList,
    step: &PairStep,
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
        // with two threads that own halves of the blocks, their split is made alongside
        contacts.index_blocks(n, crate::workers::owns_halves(step.threads, n));
    }
    let inp = PairInput {
        law,
        space,
        x: &bodies.x,
        v: &bodies.v,
        r: &bodies.r,
        sqrt_s: step.mass_scaling.sqrt(),
        dt: step.dt,
        history: step.history,
        // a kernel is used only on a machine that has its instructions (`block_pass` relies on
        // it)
        kernel: if step.kernel.runs_here() {
            step.kernel
        } else {
            PairKernel::Scalar
        },
    };
    let defer_cross = step.defer_cross;
    let ContactList {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
        blocks,
        row_start,
        ..
    } = contacts;
    let mut cross = std::mem::take(&mut blocks.cross_force);
    let count = blocks.pair_start.len() - 1;
    let parallel = step.threads > 1 && count > 1;
    let slices = PairSlices {
        pairs,
        state,
        force,
        sqrt_reduced_mass,
    };
    if count == 1 && crate::workers::shares_one_block(step.threads, n) {
        if !blocks.split.built {
            blocks.split.build(slices.pairs, row_start, n);
        }
        blocks.cross_force = cross;
        let mut out = std::mem::take(&mut blocks.pair_force);
        let tally =
            split_block::<L, S, COMMIT>(&inp, slices, row_start, f, &mut out, &mut blocks.split);
        blocks.pair_force = out;
        blocks.pending = false;
        return tally;
    }
    let run = BlockRun {
        first: 0,
        count,
        slices,
        f,
        places: &blocks.slot_place,
        cross: SharedForces::over(&mut cross),
    };
    let owned = parallel && crate::workers::owns_halves(step.threads, n);
    if owned && !blocks.split.built {
        blocks.split.build(run.slices.pairs, row_start, blocks.size);
    }
    if owned && blocks.split.falls_inside(n) {
        let mut out = std::mem::take(&mut blocks.pair_force);
        let mut split = std::mem::take(&mut blocks.split);
        let t = owned_halves::<L, S, COMMIT>(&inp, blocks, n, run, row_start, &mut out, &mut split);
        blocks.pair_force = out;
        blocks.split = split;
        blocks.cross_force = cross;
        blocks.pending = false;
        return t;
    }
    let tally = block_runs::<L, S, COMMIT>(&inp, blocks, n, run, parallel);
    blocks.cross_force = cross;
    let has_cross = !blocks.cross_force.is_empty();
    blocks.pending = defer_cross && has_cross;
    if has_cross && !defer_cross {
        // the cross pairs, per particle in slot order (a single block has none: no pass); the
        // tasks that wrote them have joined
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
