//! `record.packing` writes the particles to a packing file that reads back to the last bit, at
//! the end of the run and, with `record.packing_phases`, of each phase; a later run starts from
//! it with `powder: File(...)`.

mod common;
use sinterdem::Simulation;
use sinterdem::components::{ParticleIndex, Position, Radius, Velocity};
use sinterdem::config::parse_pipeline;
use sinterdem::math::Vec3;
use sinterdem::powder::read_packing_csv;

/// The particles of `sim` by index: position, radius, velocity.
fn particles(sim: &mut Simulation) -> Vec<(Vec3, f64, Vec3)> {
    sim.sync_components();
    let world = sim.app.world_mut();
    let mut out: Vec<(u32, (Vec3, f64, Vec3))> = world
        .query::<(&ParticleIndex, &Position, &Radius, &Velocity)>()
        .iter(world)
        .map(|(i, x, r, v)| (i.0, (x.0, r.0, v.0)))
        .collect();
    out.sort_by_key(|p| p.0);
    out.into_iter().map(|p| p.1).collect()
}

/// The small die recording its packings at the end of each phase and of the run into `out`.
fn with_packings(out: &std::path::Path, overrides: &[&str]) -> Simulation {
    let mut o = vec![
        "record.packing=true",
        "record.packing_phases=true",
        "record.plots=false",
    ];
    o.extend_from_slice(overrides);
    let mut sim = common::test_sim("small_die.ron", &o);
    sinterdem::run::add_recorders(&mut sim, out).unwrap();
    sim
}

fn bits(v: &Vec3) -> [u64; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

#[test]
fn a_written_packing_reads_back_every_position_radius_and_velocity_to_the_last_bit() {
    let out = common::Scratch::new("packing-bits");
    let mut sim = with_packings(&out, &[]);
    sim.run(&mut ()).unwrap();
    let expected = particles(&mut sim);
    let read = read_packing_csv(&out.join("small_die_packing.csv")).unwrap();
    assert_eq!(read.len(), expected.len());
    let mut moving = 0;
    for (q, (x, r, v)) in read.iter().zip(&expected) {
        assert_eq!(bits(&q.position), bits(x));
        assert_eq!(q.radius.to_bits(), r.to_bits());
        assert_eq!(bits(&q.velocity), bits(v));
        moving += (v.norm() > 0.0) as usize;
    }
    // the velocities are the run's, not zeros
    assert!(moving > 0);
    // one file a phase: the second compaction is named as the second of its kind
    for stem in ["filling", "compaction", "compaction_2", "unloading"] {
        let f = out.join(format!("small_die_packing_{stem}.csv"));
        assert!(f.is_file(), "{}", f.display());
    }
    // the last phase's packing is the run's final state
    let last = std::fs::read_to_string(out.join("small_die_packing_unloading.csv")).unwrap();
    let end = std::fs::read_to_string(out.join("small_die_packing.csv")).unwrap();
    let rows = |s: &str| s.lines().skip(1).map(str::to_string).collect::<Vec<_>>();
    assert_eq!(rows(&last), rows(&end));
}

#[test]
fn a_run_starts_from_the_packing_a_fill_wrote() {
    let out = common::Scratch::new("packing-reuse");
    let path = common::project("tests/pipelines/small_die.ron");
    let mut sim = with_packings(&out, &["record.csv=false"]);
    let first = sim.run(&mut ()).unwrap();
    let fill = out.join("small_die_packing_filling.csv");
    // the settled packing is at rest
    let packed = read_packing_csv(&fill).unwrap();
    assert!(packed.iter().all(|q| q.velocity == Vec3::zeros()));
    // a compaction that starts from it, without a fill of its own
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace(
            "powder: Powder(count: 300, radius: Uniform(min: 6.0e-6, max: 10.0e-6)),",
            &format!("powder: File({:?}),", fill.display().to_string()),
        )
        .replace("        Filling(method: Pour),\n", "");
    let loaded = parse_pipeline(&text, &out.join("from_packing.ron"), &[]).unwrap();
    let mut again = Simulation::new(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let mut radii: Vec<u64> = particles(&mut again)
        .iter()
        .map(|p| p.1.to_bits())
        .collect();
    let mut written: Vec<u64> = packed.iter().map(|q| q.radius.to_bits()).collect();
    radii.sort();
    written.sort();
    assert_eq!(radii, written);
    let second = again.run(&mut ()).unwrap();
    // the same powder pressed the same way: the same density to within the packing's
    // rearrangement (the runs differ in their first punch position and their settling)
    let d1 = first.phases[1].last.relative_density;
    let d2 = second.phases[0].last.relative_density;
    assert!((d1 - d2).abs() < 0.02, "{d1} against {d2}");
}
