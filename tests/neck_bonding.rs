//! `material.bond_on_cooling`: a sintered neck stays a solid bridge when the temperature falls
//! below the onset (`src/contact/bonding.rs`); without it the paper's model lets the compressed
//! Maxwell spring push a free pair apart once the driving force stops.

mod common;
use common::*;
use sinterdem::process::StepMode;

/// Two free 5 µm spheres sintered at 1400 °C for 0.05 s (a neck well short of equilibrium),
/// cooled to 900 K (below the 1000 K onset) and held: the overlap at the last step above the
/// onset and at the end of the run, and whether the neck was bonded then.
fn pair(bond: bool) -> (f64, f64, bool) {
    let (r, u0) = (5.0e-6, 2.0e-9);
    let x = r - u0 / 2.0;
    let text = format!(
        "Pipeline(name: \"cooled_pair\", initial_temperature: 1673.15, \
         material: Material(name: \"t\", density: 5910.0, contact_stiffness: 1.0e5, \
           damping_ratio: 0.1, surface_energy: 1.57, dihedral_angle: 129.0, \
           atomic_volume: 1.2e-29, boundary_diffusion: Constant(1.0e-15), \
           sintering_onset: 1000.0, min_neck_radius: 0.01, bond_on_cooling: {bond}), \
         powder: Particles([(-{x:e}, 0.0, 0.0, {r:e}), ({x:e}, 0.0, 0.0, {r:e})]), \
         container: Open, \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e8), \
         phases: [Sintering(duration: 0.05), Cooling(duration: 0.02, temperature: 900.0), \
                  Compaction(duration: 0.02)])"
    );
    let mut sim = sim_from(&text);
    let overlap = |sim: &sinterdem::Simulation| {
        let b = bodies(sim);
        2.0 * r - (b.x[1] - b.x[0]).norm()
    };
    let mut hot = (0.0, false);
    for k in 0..3 {
        sim.begin_phase(k);
        for _ in 0..sim.plans[k].steps {
            let t = sim
                .app
                .world()
                .resource::<sinterdem::process::Process>()
                .temperature;
            if t >= 1000.0 {
                hot = (
                    overlap(&sim),
                    contacts(&sim).state.first().is_some_and(|s| s.bonded),
                );
            }
            sim.step(StepMode::Advance);
        }
    }
    (hot.0, overlap(&sim), hot.1)
}

#[test]
fn a_cooled_neck_with_bond_on_cooling_keeps_its_overlap_and_without_it_springs_apart() {
    let (hot, bonded_end, was_bonded) = pair(true);
    assert!(
        !was_bonded,
        "the neck must be short of equilibrium before cooling"
    );
    assert!(hot > 5.0 * 2.0e-9, "the pair sintered: overlap {hot:.3e} m");
    // the bond holds the sintered shape (the force is continuous at the switch)
    assert!(
        (bonded_end / hot - 1.0).abs() < 0.05,
        "bonded: {hot:.4e} m hot, {bonded_end:.4e} m cold"
    );
    // the paper's model: the driving force stops, the compressed spring pushes the pair apart
    let (hot_free, free_end, _) = pair(false);
    assert_eq!(
        hot_free.to_bits(),
        hot.to_bits(),
        "the same hold either way"
    );
    assert!(
        free_end < 0.5 * hot,
        "unbonded: {hot:.4e} m hot, {free_end:.4e} m cold"
    );
}

#[test]
fn a_loose_particle_that_left_a_free_compact_is_not_part_of_its_extent() {
    let r = 5.0e-6;
    let x = r - 1.0e-9;
    // a touching pair on the floor, and a particle that drifted 100 µm away
    let text = format!(
        "Pipeline(name: \"loose\", material: {}, \
         powder: Particles([(-{x:e}, 0.0, {r:e}, {r:e}), ({x:e}, 0.0, {r:e}, {r:e}), \
                            (1.0e-4, 0.0, {r:e}, {r:e})]), \
         container: Open(floor: true), \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e8), \
         phases: [Compaction(duration: 1.0e-6)])",
        material(0.1)
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let s = sim.evaluate();
    // the pair's extent: two diameters across, one high
    assert!(
        (s.specimen_diameter / (4.0 * r) - 1.0).abs() < 1e-3,
        "{}",
        s.specimen_diameter
    );
    assert!(
        (s.specimen_height / (2.0 * r) - 1.0).abs() < 1e-3,
        "{}",
        s.specimen_height
    );
}
