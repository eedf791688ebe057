//! Extreme scenes: each runs to a correct, finite end or is refused with a clear message.

mod common;

use sinterdem::Simulation;
use sinterdem::config::load_pipeline;

fn run(file: &str, overrides: &[&str]) -> Result<sinterdem::sim::RunSummary, sinterdem::Error> {
    let path = common::project("tests/pipelines").join(file);
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = load_pipeline(&path, &o).map_err(sinterdem::Error::from)?;
    let mut sim = Simulation::new(&loaded)?;
    sim.run(&mut ())
}

fn finite(s: &sinterdem::sim::RunSummary) -> bool {
    s.samples.iter().all(|x| {
        [
            x.relative_density,
            x.punch_stress,
            x.height,
            x.kinetic_energy,
            x.elastic_energy,
        ]
        .iter()
        .chain(x.stress.iter())
        .all(|v| v.is_finite())
    })
}

#[test]
fn one_and_two_particles_in_the_die_are_pressed_to_the_applied_pressure() {
    for count in ["1", "2"] {
        let s = run(
            "small_die.ron",
            &[&format!("powder.count={count}"), "container.diameter=30e-6"],
        )
        .unwrap();
        assert!(finite(&s));
        let hold = &s.phases[2].last;
        assert!(
            (hold.punch_stress / 30e6 - 1.0).abs() < 0.01,
            "{count} particles: {}",
            hold.punch_stress
        );
    }
}

#[test]
fn ten_and_a_tenth_of_the_nominal_pressure_end_at_their_pressure() {
    for p in [3.0e6, 300.0e6] {
        let s = run("small_die.ron", &[&format!("phases.1.pressure={p:e}")]).unwrap();
        assert!(finite(&s));
        let hold = &s.phases[2].last;
        assert!(
            (hold.punch_stress / p - 1.0).abs() < 0.01,
            "{p}: {}",
            hold.punch_stress
        );
        assert!(
            hold.max_relative_overlap < 0.5,
            "{p}: overlap {}",
            hold.max_relative_overlap
        );
    }
}

#[test]
fn a_radius_ratio_of_ten_to_one_fills_and_compacts() {
    let s = run(
        "small_die.ron",
        &[
            "powder.radius=Sieve([(1.0e-6, 0.2), (10.0e-6, 0.8)])",
            "powder.count=600",
        ],
    )
    .unwrap();
    assert!(finite(&s));
    assert!((s.phases[2].last.punch_stress / 30e6 - 1.0).abs() < 0.01);
}

#[test]
fn sintering_near_the_melting_point_stays_finite_and_densifies_faster() {
    let nominal = run("small_hot_press.ron", &[]).unwrap();
    let hot = run("small_hot_press.ron", &["phases.2.temperature=1900.0"]).unwrap();
    assert!(finite(&hot));
    let d = |s: &sinterdem::sim::RunSummary| s.phases[3].last.relative_density;
    assert!(
        d(&hot) > d(&nominal),
        "1900 K {} vs 1673 K {}",
        d(&hot),
        d(&nominal)
    );
}

#[test]
fn a_powder_that_barely_fits_is_placed_and_one_that_does_not_is_refused() {
    // one 10 µm sphere in a die 1 % wider than it
    assert!(
        run(
            "small_die.ron",
            &[
                "container.diameter=20.2e-6",
                "powder.count=1",
                "powder.radius=Constant(10.0e-6)"
            ]
        )
        .is_ok()
    );
    match run("small_die.ron", &["container.diameter=19e-6"]) {
        Err(sinterdem::Error::Input(e)) => assert!(e.message.contains("cannot fit"), "{e}"),
        other => panic!("expected a refusal, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn a_pour_without_gravity_is_refused_and_a_contraction_without_gravity_fills() {
    match run(
        "small_die.ron",
        &["phases.0=Filling(method: Pour, gravity: false)"],
    ) {
        Err(sinterdem::Error::Input(e)) => {
            assert_eq!(e.field, "phases.0.gravity");
            assert!(e.message.contains("never settles"), "{e}");
        }
        other => panic!("expected a refusal, got {:?}", other.map(|_| ())),
    }
    let s = run(
        "small_die.ron",
        &["phases.0=Filling(method: Contract(target_density: 0.5), gravity: false)"],
    )
    .unwrap();
    assert!(finite(&s));
    assert!(s.phases[0].last.relative_density > 0.49);
}

#[test]
fn a_neck_radius_at_its_floor_stays_finite() {
    // a_min → 0 makes the neck's viscosity η ∝ a⁴ vanish at first touch; the exact Maxwell
    // update stays finite and the specimen still densifies
    let s = run(
        "small_hot_press.ron",
        &[
            "material.min_neck_radius=1e-6",
            "record.csv=false",
            "record.plots=false",
        ],
    )
    .unwrap();
    assert!(finite(&s));
    let d = |k: usize| s.phases[k].last.relative_density;
    assert!(d(3) > d(1), "sintering densifies: {} → {}", d(1), d(3));
}

/// A hold with 10⁴× less mass scaling than the heating before it. Keeping the particles'
/// momentum there multiplied their velocities by 10⁴, and the servo's integral term did the
/// same: the punch stress swung between 0.15 and 3.9 times the pressure, and a 10 s hold after
/// the NiAl heating blew apart in five steps.
#[test]
fn a_short_hold_with_far_less_mass_scaling_than_the_heating_stays_at_the_pressure() {
    let s = run(
        "small_hot_press.ron",
        &[
            "phases.3.integrator.mass_scaling=1e10",
            "phases.3.duration=2.0",
            "record.every=0.05",
        ],
    )
    .unwrap();
    assert!(finite(&s));
    let hold: Vec<_> = s
        .samples
        .iter()
        .filter(|x| x.phase.name() == "sintering")
        .collect();
    assert!(hold.len() >= 30, "{} samples in the hold", hold.len());
    for x in &hold {
        assert!(
            (x.punch_stress / 30e6 - 1.0).abs() < 0.02,
            "t = {} s: punch stress {} Pa",
            x.time,
            x.punch_stress
        );
        assert!(
            x.max_relative_overlap < 0.15,
            "t = {} s: overlap {}",
            x.time,
            x.max_relative_overlap
        );
    }
}

/// A hold of a single step at S = 1 between a heating and a cooling at S = 1e14. The punch left
/// the hold at the hold's speed, and the cooling's first step met it with its own wall damping
/// (∝ √S): a force of about 4e5 N on the punch's particles, which threw them out of the die.
#[test]
fn a_hold_of_one_light_step_between_heavy_phases_does_not_throw_the_punch() {
    let s = run(
        "small_hot_press.ron",
        &[
            "phases.3.integrator.mass_scaling=1.0",
            "phases.3.duration=1e-9",
        ],
    )
    .unwrap();
    assert!(finite(&s));
    assert_eq!(s.phases[3].steps, 1);
    let cooling = &s.phases[4].last;
    assert!(
        (cooling.punch_stress / 30e6 - 1.0).abs() < 0.02,
        "end of cooling: {}",
        cooling.punch_stress
    );
}
