//! Sintered necks that stay solid bridges on cooling (`material.bond_on_cooling`).
//!
//! In the paper's model a neck that has not reached its equilibrium size is held together by
//! the sintering driving force alone: when the temperature falls below the onset the contact
//! returns to the compaction law, the driving force stops, and the compressed Maxwell spring
//! that balanced it pushes the spheres apart (eq. 11–18 with the law switch of `docs/model.md`).
//! In a die the punches hold the compact; a free compact (press-and-sinter) springs apart. A
//! neck is a solid bridge grown by diffusion, so with `bond_on_cooling` every neck becomes an
//! elastic bond at the first step below the onset, at its force: the rest overlap takes the
//! driving force in, `u₀ ← u₀ + F_sint(a) / k`, so `F = k (u − u₀)` equals the force of the last
//! sintering step and, bonded, carries tension. Off by default (the paper's model).

use super::sintering::Sintering;
use super::{ContactLaw, LawChoice, LawContext};
use crate::container::Walls;
use crate::forces::SolverBodies;
use crate::materials::Materials;
use crate::neighbour::{ContactList, FreeSpace, Space};
use crate::process::Process;
use bevy_ecs::prelude::*;

/// At the first advancing step at which a pair of materials with `bond_on_cooling` no longer
/// takes the sintering law after a step that did (its own onset: the higher of its two
/// materials'), bond its touching necks (see the module doc).
pub fn bond_necks_on_cooling(
    process: Res<Process>,
    materials: Res<Materials>,
    bodies: Res<SolverBodies>,
    walls: Res<Walls>,
    mut contacts: ResMut<ContactList>,
    (mut last, mut cooled): (Local<Vec<LawChoice>>, Local<Vec<bool>>),
) {
    if !materials.list.iter().any(|m| m.bond_on_cooling) {
        return;
    }
    let t = process.temperature;
    let law = |m| {
        process
            .forced_law()
            .unwrap_or_else(|| LawChoice::for_temperature(m, t))
    };
    let pairs = materials.pairs();
    if last.len() != pairs.len() {
        // the first step: nothing came before it
        *last = pairs.iter().map(law).collect();
        return;
    }
    cooled.clear();
    for (m, before) in pairs.iter().zip(last.iter_mut()) {
        let now = law(m);
        cooled.push(m.bond_on_cooling && *before == LawChoice::Sintering && now != *before);
        *before = now;
    }
    if !cooled.contains(&true) {
        return;
    }
    match &*walls {
        Walls::Periodic(p) => bond(p, &materials, &cooled, &bodies, &mut contacts, t),
        _ => bond(&FreeSpace, &materials, &cooled, &bodies, &mut contacts, t),
    };
}

/// Bond the touching, unbonded necks of `contacts` whose pair of materials `a * n + b` is
/// marked in `cooled`; the count.
pub fn bond<S: Space>(
    space: &S,
    materials: &Materials,
    cooled: &[bool],
    b: &SolverBodies,
    contacts: &mut ContactList,
    temperature: f64,
) -> usize {
    let ContactList { pairs, state, .. } = contacts;
    let n = materials.count();
    let mut bonded = 0;
    for (&(i, j), s) in pairs.iter().zip(state.iter_mut()) {
        if !s.touching || s.bonded {
            continue;
        }
        let (i, j) = (i as usize, j as usize);
        let id = |k: usize| b.material.get(k).map_or(0, |&m| m as usize);
        if !cooled[id(i) * n + id(j)] {
            continue;
        }
        let m = materials.pair(id(i), id(j));
        let (ri, rj) = (b.r[i], b.r[j]);
        let u = ri + rj - space.delta(&b.x[i], &b.x[j]).norm();
        if u <= 0.0 {
            continue;
        }
        let law = Sintering::new(&LawContext {
            material: m,
            temperature,
        });
        let r_star = ri * rj / (ri + rj);
        let neck = law.neck_radius(u, r_star, ri.min(rj));
        s.rest_overlap += law.driving_force(neck, r_star) / m.contact_stiffness;
        s.bonded = true;
        bonded += 1;
    }
    bonded
}
