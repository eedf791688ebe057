//! Recorders are plugins on the `Record` schedule: one that is off is not added and has no
//! system; one that is on writes what the ticks carry.

mod common;
use sinterdem::record::Record;

fn record_systems(overrides: &[&str]) -> usize {
    let out = common::Scratch::new(&format!("recorder-plugins-{}", overrides.len()));
    let mut sim = common::test_sim("small_die.ron", overrides);
    sinterdem::run::add_recorders(&mut sim, &out).unwrap();
    sim.finish_plugins();
    sim.app.get_schedule(Record).unwrap().systems_len()
}

#[test]
fn a_recorder_that_is_off_has_no_systems() {
    let off = [
        "record.csv=false",
        "record.mcap=false",
        "record.rerun=false",
        "record.plots=false",
    ];
    // the contacts' mirror alone
    let none = record_systems(&off);
    assert_eq!(none, 1);
    // the CSV recorder adds its one writer
    assert_eq!(record_systems(&off[1..]), none + 1);
    // a packing recorder too
    let mut with_packing = off.to_vec();
    with_packing.push("record.packing=true");
    assert_eq!(record_systems(&with_packing), none + 1);
}
