//! Filling: a poured die ends settled with the punch touching the fill; `Contract` reaches its
//! target density in a die and in a periodic box.

mod common;
use common::*;
use sinterdem::Simulation;
use sinterdem::config::load_pipeline;

#[test]
fn contract_reaches_the_target_density_in_a_periodic_box() {
    let text = format!(
        "Pipeline(name: \"contract_box\", seed: 2, material: {}, \
         powder: Powder(count: 300, radius: Uniform(min: 6.0e-6, max: 10.0e-6)), \
         container: PeriodicBox(size: (1.4e-4, 1.4e-4, 1.4e-4)), \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e12), \
         phases: [Filling(method: Contract(target_density: 0.6)), Compaction(duration: 0.0)])",
        material(0.3)
    );
    let mut sim = sim_from(&text);
    let summary = sim.run(&mut [], &mut ()).unwrap();
    let s = &summary.phases[0].last;
    assert!(
        (s.relative_density - 0.6).abs() < 1e-9,
        "{}",
        s.relative_density
    );
    assert!(
        summary.phases[0].warnings.is_empty(),
        "{:?}",
        summary.phases[0].warnings
    );
    assert_eq!(s.kinetic_energy, 0.0, "a settled packing is at rest");
}

#[test]
fn contract_and_pour_fill_the_die() {
    let path = common::project("tests/pipelines/small_die.ron");
    for (method, check_target) in [("Contract(target_density: 0.5)", true), ("Pour", false)] {
        let loaded = load_pipeline(
            &path,
            &[
                format!("phases.0.method={method}"),
                "phases.1.duration=0.0".into(),
            ],
        )
        .unwrap();
        let mut sim = Simulation::new(&loaded).unwrap();
        let summary = sim.run(&mut [], &mut ()).unwrap();
        let s = &summary.phases[0].last;
        if check_target {
            assert!(
                (s.relative_density - 0.5).abs() < 1e-9,
                "{}",
                s.relative_density
            );
        } else {
            // a frictionless pour settles between random loose and random close packing
            assert!(
                s.relative_density > 0.5 && s.relative_density < 0.66,
                "{}",
                s.relative_density
            );
            assert!(
                s.punch_stress.abs() < 1e-3 * 30e6,
                "the punch only touches the fill"
            );
        }
        assert!(
            summary.phases[0].warnings.is_empty(),
            "{method}: {:?}",
            summary.phases[0].warnings
        );
    }
}
