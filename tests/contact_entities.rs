//! Contacts are visible in the ECS: at every live record tick (and on demand) each touching or
//! bonded pair is a `Contact` entity between its two particle entities, with the overlap, force
//! vector, neck radius and bond state of the solver's contact list.

mod common;
use sinterdem::components::ParticleIndex;
use sinterdem::contact::entities::{Contact, mirror_contacts};
use sinterdem::neighbour::ContactList;
use sinterdem::process::StepMode;

#[test]
fn each_touching_pair_is_a_contact_entity_between_its_particles_with_the_solvers_force() {
    let mut sim = common::test_sim("small_die.ron", &[]);
    let summary = sim.run(&mut ()).unwrap();
    let last = summary.samples.last().unwrap();
    let world = sim.app.world_mut();
    let contacts: Vec<Contact> = world.query::<&Contact>().iter(world).copied().collect();
    // the entities of the last record are the contacts its sample counted
    assert_eq!(contacts.len(), last.contacts);
    assert!(contacts.len() > 300, "{}", contacts.len());
    let list = world.resource::<ContactList>().clone();
    for c in &contacts {
        for (e, i) in c.particles.iter().zip(c.indices) {
            assert_eq!(world.get::<ParticleIndex>(*e).unwrap().0, i);
        }
        let k = list
            .pairs
            .binary_search(&(c.indices[0], c.indices[1]))
            .unwrap();
        // f times a unit normal: the same magnitude to round-off
        let f = list.force[k].abs();
        assert!(
            (c.force.norm() - f).abs() <= 1e-14 * f,
            "{} against {f}",
            c.force.norm()
        );
        // repulsive: the force on the first particle points away from the second
        if list.force[k] > 0.0 {
            assert!(c.force.dot(&c.normal) < 0.0);
        }
        assert!(c.overlap > 0.0 || c.bonded);
        assert!(c.neck_radius > 0.0);
    }
}

#[test]
fn contacts_are_mirrored_on_demand_between_records() {
    let mut sim = common::test_sim("small_die.ron", &[]);
    sim.begin_phase(0);
    sim.advance(3000);
    let sample = sim.evaluate();
    sim.app
        .world_mut()
        .run_system_cached(mirror_contacts)
        .unwrap();
    let world = sim.app.world_mut();
    let n = world.query::<&Contact>().iter(world).len();
    assert_eq!(n, sample.contacts);
    // the mirror reuses its entities: a second one changes nothing
    sim.app
        .world_mut()
        .run_system_cached(mirror_contacts)
        .unwrap();
    let world = sim.app.world_mut();
    assert_eq!(world.query::<&Contact>().iter(world).len(), n);
    sim.step(StepMode::Evaluate);
}
