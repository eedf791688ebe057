//! Contacts as entities: at every live record tick (and on demand, [`mirror_contacts`]) each
//! touching or bonded pair is an entity with a [`Contact`] component between its two particle
//! entities, mirrored from the solver's contact list the way particles are mirrored from the
//! solver view. See [`ContactEntitiesPlugin`].
//!
//! The force loop keeps its structure-of-arrays list ([`crate::neighbour::ContactList`]); these
//! entities are what other systems and plugins query (a mean neck radius, a contact-force
//! network). Entities are reused from tick to tick: the first `n` hold the `n` contacts of this
//! tick in the list's order (pairs `(i, j)`, `i < j`, sorted), extra ones are despawned.

use super::sintering::Sintering;
use super::{ContactLaw, LawContext};
use crate::container::Walls;
use crate::forces::SolverBodies;
use crate::math::Vec3;
use crate::neighbour::{ContactList, FreeSpace, Space};
use crate::process::Process;
use crate::record::{Record, RecordSet, live_sample};
use crate::step::MaterialRes;
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

/// One particle–particle contact, between the particle entities `particles` (the solver
/// indices `indices`, `i < j`).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The two particles' entities.
    pub particles: [Entity; 2],
    /// The two particles' solver indices.
    pub indices: [u32; 2],
    /// Overlap u = r_i + r_j − |x_j − x_i|, m (negative for a bond under tension).
    pub overlap: f64,
    /// Force on the first particle from the second, N (`−f n`, n from i to j, f > 0 repulsive).
    pub force: Vec3,
    /// Unit normal from the first particle to the second.
    pub normal: Vec3,
    /// Neck radius of the sintering law, `a = √(4 R* u)` floored at `a_min` and capped at the
    /// equilibrium `a_eq = r_min sin(Ψ/2)` (eq. 17 of the model; `docs/model.md`), m: the
    /// contact radius of the neck the overlap stands for, whichever law acts now.
    pub neck_radius: f64,
    /// The neck reached its equilibrium size and is an elastic bond.
    pub bonded: bool,
}

/// The particle entities by solver index (set when the particles are spawned).
#[derive(Resource, Debug, Clone, Default)]
pub struct ParticleEntities(pub Vec<Entity>);

/// The entities that hold the contacts of the last mirror, in order.
#[derive(Resource, Debug, Clone, Default)]
pub struct ContactEntities(pub Vec<Entity>);

/// Mirrors the contacts into entities at every live record tick.
pub struct ContactEntitiesPlugin;

impl Plugin for ContactEntitiesPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<ContactEntities>()
            .init_resource::<ParticleEntities>();
        app.add_systems(
            Record,
            mirror_contacts
                .run_if(live_sample)
                .in_set(RecordSet::Mirror),
        );
    }
}

/// Write the touching and bonded pairs of the contact list into [`Contact`] entities, from the
/// solver view's positions and the forces of the last evaluation. Run it on the simulation's
/// world (`world.run_system_cached(mirror_contacts)`) to see the contacts between records.
#[allow(clippy::too_many_arguments)]
pub fn mirror_contacts(
    mut commands: Commands,
    bodies: Res<SolverBodies>,
    list: Res<ContactList>,
    walls: Res<Walls>,
    material: Res<MaterialRes>,
    process: Res<Process>,
    particles: Res<ParticleEntities>,
    mut pool: ResMut<ContactEntities>,
    mut q: Query<&mut Contact>,
) {
    let law = Sintering::new(&LawContext {
        material: &material.0,
        temperature: process.temperature,
    });
    let found = match &*walls {
        Walls::Periodic(p) => touching(p, &bodies, &list, &law, &particles.0),
        _ => touching(&FreeSpace, &bodies, &list, &law, &particles.0),
    };
    while pool.0.len() > found.len() {
        let e = pool.0.pop().expect("the pool is longer than the contacts");
        commands.entity(e).despawn();
    }
    for (k, c) in found.into_iter().enumerate() {
        match pool.0.get(k).and_then(|&e| q.get_mut(e).ok()) {
            Some(mut slot) => *slot = c,
            None => {
                let e = commands.spawn(c).id();
                pool.0.push(e);
            }
        }
    }
}

/// The touching and bonded pairs of `list` as contacts.
fn touching<S: Space>(
    space: &S,
    b: &SolverBodies,
    list: &ContactList,
    law: &Sintering,
    entities: &[Entity],
) -> Vec<Contact> {
    let mut out = Vec::new();
    for ((&(i, j), &f), st) in list.pairs.iter().zip(&list.force).zip(&list.state) {
        let (a, c) = (i as usize, j as usize);
        if a >= b.x.len() || c >= b.x.len() {
            continue;
        }
        let d = space.delta(&b.x[a], &b.x[c]);
        let dist = d.norm();
        let u = b.r[a] + b.r[c] - dist;
        if !(u > 0.0 || st.bonded) || dist == 0.0 {
            continue;
        }
        let n = d / dist;
        let r_star = b.r[a] * b.r[c] / (b.r[a] + b.r[c]);
        out.push(Contact {
            particles: [
                entities.get(a).copied().unwrap_or(Entity::PLACEHOLDER),
                entities.get(c).copied().unwrap_or(Entity::PLACEHOLDER),
            ],
            indices: [i, j],
            overlap: u,
            force: -n * f,
            normal: n,
            neck_radius: law.neck_radius(u, r_star, b.r[a].min(b.r[c])),
            bonded: st.bonded,
        });
    }
    out
}
