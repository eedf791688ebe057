//! The die wall pass visits only the particles near a wall (`NearWalls`): the forces and sums
//! are then those of a pass over every particle, bit for bit, and the list is made again before
//! a particle it left out can reach a wall — when the punch travels, when particles move, at a
//! Verlet build, and when the bound is unknown.

mod common;

use sinterdem::config::Material;
use sinterdem::contact::kelvin_voigt::KelvinVoigt;
use sinterdem::contact::{ContactLaw, LawContext};
use sinterdem::forces::{DieGeometry, NearWalls, SolverBodies, die_wall_forces, list_near_walls};
use sinterdem::math::Vec3;
use sinterdem::neighbour::VerletList;

const SKIN: f64 = 2.8e-6;

/// The 1751-particle benchmark packing in a die of its width: many particles touch the
/// cylinder and both punches, most touch none.
fn packing_in_a_die() -> (SolverBodies, DieGeometry) {
    let path = common::project("bench/data/dense_1751.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let side = sinterdem::powder::periodic_side(&text).unwrap();
    let p = sinterdem::powder::parse_packing_csv(&text, &path).unwrap();
    let mut bodies = SolverBodies::from_packing(&p, 5910.0);
    for x in bodies.x.iter_mut() {
        *x -= Vec3::new(0.5 * side, 0.5 * side, 0.0);
    }
    let die = DieGeometry {
        radius: 0.5 * side,
        top: side,
        top_velocity: -1e-3,
    };
    (bodies, die)
}

fn law() -> KelvinVoigt {
    let m: Material = ron::from_str(&common::material(0.2)).unwrap();
    KelvinVoigt::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    })
}

fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|a| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()])
        .collect()
}

/// The particles touching a wall now, as the contact code finds them (increasing, each once).
fn touching(die: &DieGeometry, bodies: &SolverBodies) -> Vec<u32> {
    let mut t: Vec<u32> = vec![];
    sinterdem::forces::die_wall_contacts(die, &law(), bodies, 1.0, |i, _, _, _, _| {
        t.push(i as u32)
    });
    t.dedup();
    t
}

#[test]
fn the_pass_over_the_particles_near_a_wall_gives_the_forces_and_sums_of_the_pass_over_all() {
    let (bodies, die) = packing_in_a_die();
    let kv = law();
    let n = bodies.x.len();
    let all: Vec<u32> = (0..n as u32).collect();
    let mut near = vec![];
    list_near_walls(&die, &bodies, SKIN, &mut near);
    let contacts = touching(&die, &bodies);
    assert!(
        contacts.len() > 300 && near.len() > contacts.len() && near.len() < n * 3 / 4,
        "{} touching, {} near, of {n}",
        contacts.len(),
        near.len()
    );
    assert!(near.windows(2).all(|w| w[0] < w[1]), "increasing indices");
    let pass = |visited: &[u32]| {
        let mut f: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(1e-3 * i as f64, -2e-3, 0.5))
            .collect();
        let t = die_wall_forces(&die, &kv, &bodies, visited, &mut f, 3.0, &mut vec![], 1);
        (f, t)
    };
    let (f_all, t_all) = pass(&all);
    for (visited, what) in [(&near, "near a wall"), (&contacts, "touching")] {
        let (f, t) = pass(visited);
        assert!(bits(&f) == bits(&f_all), "forces, the particles {what}");
        assert_eq!(t.contacts, t_all.contacts, "{what}");
        assert_eq!(t.top_contacts, t_all.top_contacts, "{what}");
        for (a, b) in [
            (t.top_force, t_all.top_force),
            (t.bottom_force, t_all.bottom_force),
            (t.die_force, t_all.die_force),
            (t.max_relative_overlap, t_all.max_relative_overlap),
        ] {
            assert_eq!(a.to_bits(), b.to_bits(), "the sums, the particles {what}");
        }
    }
    // the largest overlap over the radius, every contact's division taken (the pass divides
    // only where the largest can grow)
    let mut largest = 0.0f64;
    sinterdem::forces::die_wall_contacts(&die, &kv, &bodies, 3.0, |i, _, _, _, u| {
        largest = largest.max(u / bodies.r[i]);
    });
    assert!(largest > 0.0);
    assert_eq!(t_all.max_relative_overlap.to_bits(), largest.to_bits());
    // a list that leaves out a touching particle loses its force (the test can fail)
    let (f_short, _) = pass(&contacts[1..]);
    assert!(bits(&f_short) != bits(&f_all));
}

/// A Verlet list as a run leaves it after a build at the particles' positions.
fn built(bodies: &SolverBodies) -> VerletList {
    let mut v = VerletList::new(SKIN);
    v.reference = bodies.x.clone();
    v.builds = 1;
    v.moved = Some(0.0);
    v
}

#[test]
fn the_list_follows_a_punch_that_travels_further_than_the_skin() {
    let (bodies, mut die) = packing_in_a_die();
    let verlet = built(&bodies);
    let mut near = NearWalls::default();
    let start = die.top;
    // the punch comes down by 30 skins in steps of a twentieth of the skin
    for step in 0..600 {
        die.top = start - step as f64 * SKIN / 20.0;
        let list = near.update(&die, &bodies, &verlet).to_vec();
        let missing: Vec<u32> = touching(&die, &bodies)
            .into_iter()
            .filter(|i| list.binary_search(i).is_err())
            .collect();
        assert!(
            missing.is_empty(),
            "step {step}: {missing:?} touch but are not listed"
        );
    }
    // listed again about every 0.9 skin of travel (18 steps), not at every step
    assert!(
        (30..=40).contains(&near.listings),
        "{} listings",
        near.listings
    );
}

#[test]
fn the_list_follows_particles_that_move_towards_the_die_wall() {
    let (mut bodies, die) = packing_in_a_die();
    let mut verlet = built(&bodies);
    let mut near = NearWalls::default();
    near.update(&die, &bodies, &verlet);
    let first = near.listings;
    // every particle drifts outwards, as the integration would report it, by up to 1.2 skins
    for step in 1..=120u64 {
        let reference = verlet.reference.clone();
        let mut most = 0.0f64;
        for (x, x0) in bodies.x.iter_mut().zip(&reference) {
            let out = Vec3::new(x0.x, x0.y, 0.0).normalize();
            *x = x0 + out * (step as f64 * SKIN / 100.0);
            most = most.max((*x - x0).norm_squared());
        }
        verlet.moved = Some(most);
        let list = near.update(&die, &bodies, &verlet).to_vec();
        for i in touching(&die, &bodies) {
            assert!(list.binary_search(&i).is_ok(), "step {step}: particle {i}");
        }
        // the list holds while the drift stays below 0.9 skin; a listing made after a drift d₀
        // counts it again (d + d₀), so from there on every pass lists (a run's Verlet list is
        // built again at half a skin, before that)
        assert_eq!(
            near.listings - first,
            step.saturating_sub(89),
            "step {step}"
        );
    }
}

#[test]
fn the_list_is_made_again_at_a_verlet_build_and_when_the_displacements_are_unknown() {
    let (bodies, die) = packing_in_a_die();
    let mut verlet = built(&bodies);
    let mut near = NearWalls::default();
    near.update(&die, &bodies, &verlet);
    near.update(&die, &bodies, &verlet);
    assert_eq!(near.listings, 1, "nothing moved: the list holds");
    verlet.builds += 1;
    near.update(&die, &bodies, &verlet);
    assert_eq!(near.listings, 2, "a Verlet build");
    verlet.moved = None;
    near.update(&die, &bodies, &verlet);
    near.update(&die, &bodies, &verlet);
    assert_eq!(
        near.listings, 4,
        "particles moved by hand: listed at every pass"
    );
    verlet.moved = Some(0.0);
    verlet.contraction = 0.99;
    near.update(&die, &bodies, &verlet);
    near.update(&die, &bodies, &verlet);
    assert_eq!(
        near.listings, 6,
        "an affine contraction: listed at every pass"
    );
}
