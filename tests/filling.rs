//! Filling: a poured die ends settled with the punch touching the fill; `Contract` reaches its
//! target density in a die and in a periodic box.

mod common;
use common::*;
use sinterdem::Simulation;
use sinterdem::config::load_pipeline;

/// 300 spheres in a periodic box contracted to a solid fraction of 0.6.
fn contract_box() -> Simulation {
    sim_from(&format!(
        "Pipeline(name: \"contract_box\", seed: 2, material: {}, \
         powder: Powder(count: 300, radius: Uniform(min: 6.0e-6, max: 10.0e-6)), \
         container: PeriodicBox(size: (1.4e-4, 1.4e-4, 1.4e-4)), \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e12), \
         phases: [Filling(method: Contract(target_density: 0.6)), Compaction(duration: 0.0)])",
        material(0.3)
    ))
}

#[test]
fn contract_reaches_the_target_density_in_a_periodic_box() {
    let mut sim = contract_box();
    let summary = sim.run(&mut ()).unwrap();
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
        let summary = sim.run(&mut ()).unwrap();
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

#[test]
fn contracting_a_periodic_box_keeps_every_contact_in_the_list_without_a_rebuild_per_step() {
    use sinterdem::container::Walls;
    use sinterdem::neighbour::VerletList;
    let mut sim = contract_box();
    sim.begin_phase(0);
    let size = |sim: &Simulation| match sim.app.world().resource::<Walls>() {
        Walls::Periodic(p) => p.size,
        _ => unreachable!("a periodic box"),
    };
    let start = size(&sim);
    let builds = |sim: &Simulation| sim.app.world().resource::<VerletList>().builds;
    let (b0, mut steps, mut touching) = (builds(&sim), 0u64, 0usize);
    // until the box stops shrinking (the target density reached)
    let mut last = start.x * 2.0;
    while size(&sim).x < last && steps < 200_000 {
        last = size(&sim).x;
        sim.advance(50);
        steps += 50;
        // every pair that touches now is a candidate of the list
        let b = bodies(&sim);
        let l = size(&sim);
        let listed: std::collections::HashSet<(u32, u32)> =
            contacts(&sim).pairs.iter().copied().collect();
        for i in 0..b.x.len() {
            for j in i + 1..b.x.len() {
                let mut d = b.x[j] - b.x[i];
                for k in 0..3 {
                    d[k] -= l[k] * (d[k] / l[k]).round();
                }
                if d.norm() < b.r[i] + b.r[j] {
                    touching += 1;
                    assert!(
                        listed.contains(&(i as u32, j as u32)),
                        "pair ({i}, {j}) at step {steps}"
                    );
                }
            }
        }
    }
    let rebuilds = builds(&sim) - b0;
    assert!(
        size(&sim).x < 0.8 * start.x,
        "the box contracted: {:?}",
        size(&sim)
    );
    assert!(touching > 0, "contacts formed while contracting");
    eprintln!("{rebuilds} rebuilds in {steps} steps, {touching} touching pairs checked");
    assert!(
        rebuilds * 10 < steps,
        "{rebuilds} rebuilds in {steps} steps of contraction"
    );
}
