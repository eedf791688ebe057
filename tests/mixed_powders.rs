//! Mixed powders: several materials in one pipeline, each particle with its material id, pairs
//! of unlike materials with combined properties (`docs/model.md`, Mixed powders).

mod common;
use common::*;
use sinterdem::components::{Mass, MaterialId, ParticleIndex, Radius};
use sinterdem::config::parse_pipeline;
use sinterdem::measure::sphere_volume;
use sinterdem::process::StepMode;
use std::path::Path;

/// A NiAl-like material `name` with contact stiffness `k` (N/m), density `rho` and sintering
/// onset `onset` (K), with a fast constant diffusion.
fn material(name: &str, k: f64, rho: f64, onset: f64) -> String {
    format!(
        "Material(name: {name:?}, density: {rho}, contact_stiffness: {k:e}, damping_ratio: 0.1, \
         surface_energy: 1.57, dihedral_angle: 129.0, atomic_volume: 1.2e-29, \
         boundary_diffusion: Constant(1.0e-15), sintering_onset: {onset}, min_neck_radius: 0.01)"
    )
}

/// A pipeline of the two materials `NiAl` (k = 1e5 N/m, onset 1000 K) and `Al2O3` (k = 3e5
/// N/m, onset 1800 K) at 1673.15 K on the packing `packing`, open space, one `phase`.
fn two_material_pipeline(packing: &Path, phase: &str) -> String {
    format!(
        "Pipeline(name: \"mixed\", initial_temperature: 1673.15, \
         materials: [{}, {}], powder: File({packing:?}), container: Open, \
         integrator: Integrator(time_step: Auto(safety: 0.2), mass_scaling: 1.0e8), \
         phases: [{phase}])",
        material("NiAl", 1e5, 5910.0, 1000.0),
        material("Al2O3", 3e5, 3950.0, 1800.0),
    )
}

/// Write a packing file of particles `(x, y, z, r, material)` into `dir`.
fn packing(dir: &Path, particles: &[(f64, f64, f64, f64, u16)]) -> std::path::PathBuf {
    let mut text = String::from("x,y,z,r,material\n");
    for (x, y, z, r, m) in particles {
        text.push_str(&format!("{x:e},{y:e},{z:e},{r:e},{m}\n"));
    }
    let path = dir.join("pairs.csv");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_mixture_holds_each_component_at_its_volume_fraction_and_each_particle_its_own_density() {
    let mut sim = test_sim("small_mixture.ron", &[]);
    let world = sim.app.world_mut();
    let mut volume = [0.0f64; 2];
    for (m, r, mass) in world.query::<(&MaterialId, &Radius, &Mass)>().iter(world) {
        let v = sphere_volume(r.0);
        volume[m.0 as usize] += v;
        let rho = [5910.0, 3950.0][m.0 as usize];
        assert!((mass.0 / (rho * v) - 1.0).abs() < 1e-12);
    }
    let largest = sphere_volume(10e-6);
    let total = volume[0] + volume[1];
    assert!(
        (volume[1] - 0.2 * total).abs() < largest,
        "alumina holds {:.4} of the volume",
        volume[1] / total
    );
}

#[test]
fn an_unlike_pair_presses_with_the_harmonic_mean_of_the_two_stiffnesses() {
    let dir = Scratch::new("mixed-stiffness");
    let (r, u) = (5e-6, 1e-8);
    let x = r - u / 2.0;
    // a NiAl–alumina pair at rest, evaluated below both onsets (the elastic law)
    let path = packing(&dir, &[(-x, 0.0, 0.0, r, 0), (x, 0.0, 0.0, r, 1)]);
    let text = two_material_pipeline(&path, "Compaction(duration: 1.0e-9)").replace(
        "initial_temperature: 1673.15",
        "initial_temperature: 293.15",
    );
    let loaded = parse_pipeline(&text, Path::new("mixed.ron"), &[]).unwrap();
    let mut sim = sinterdem::Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    sim.step(StepMode::Evaluate);
    let force = contacts(&sim).force[0];
    let harmonic = 2.0 * 1e5 * 3e5 / (1e5 + 3e5);
    assert!(
        (force / (harmonic * u) - 1.0).abs() < 1e-9,
        "force {force} N, harmonic spring {} N",
        harmonic * u
    );
}

#[test]
fn a_pair_sinters_only_where_both_materials_are_above_their_onset() {
    let dir = Scratch::new("mixed-sinter");
    let (r, u0) = (5e-6, 2e-9);
    let x = r - u0 / 2.0;
    // two pairs far apart: NiAl–NiAl and NiAl–alumina, at 1400 °C (alumina's onset is 1800 K)
    let path = packing(
        &dir,
        &[
            (-x, 0.0, 0.0, r, 0),
            (x, 0.0, 0.0, r, 0),
            (-x, 50e-6, 0.0, r, 0),
            (x, 50e-6, 0.0, r, 1),
        ],
    );
    let text = two_material_pipeline(&path, "Sintering(duration: 0.5)");
    let loaded = parse_pipeline(&text, Path::new("mixed.ron"), &[]).unwrap();
    let mut sim = sinterdem::Simulation::new(&loaded).unwrap();
    sim.begin_phase(0);
    for _ in 0..sim.plans[0].steps {
        sim.step(StepMode::Advance);
    }
    sim.step(StepMode::Evaluate);
    let b = bodies(&sim);
    let overlap = |i: usize, j: usize| 2.0 * r - (b.x[j] - b.x[i]).norm();
    // the like pair's neck grows: the driving force pulls the spheres together
    assert!(
        overlap(0, 1) > 20.0 * u0,
        "NiAl–NiAl overlap {:.3e} m",
        overlap(0, 1)
    );
    // the unlike pair never sinters: its elastic contact only pushes apart
    assert!(
        overlap(2, 3) <= u0,
        "NiAl–alumina overlap {:.3e} m",
        overlap(2, 3)
    );
    let bonded: Vec<bool> = contacts(&sim).state.iter().map(|s| s.bonded).collect();
    assert!(!bonded.iter().all(|&b| b), "{bonded:?}");
}

#[test]
fn a_mixed_run_gives_the_same_bits_on_one_and_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = test_sim(
                "small_mixture.ron",
                &[
                    "phases.2.duration=20.0",
                    "phases.3.duration=20.0",
                    "phases.4.duration=0.0",
                    "phases.5.duration=0.0",
                ],
            );
            let mut execution = sim.execution();
            execution.threads = Some(threads);
            sim.set_execution(execution);
            sim.run(&mut ()).unwrap();
            let stress = sim.evaluate().stress;
            let b = bodies(&sim);
            b.x.iter()
                .chain(&b.v)
                .chain(&b.w)
                .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                .chain(stress.iter().map(|s| s.to_bits()))
                .collect::<Vec<u64>>()
        })
    };
    assert!(run(1) == run(2), "one and two threads differ");
}

#[test]
fn a_mixed_packing_reads_back_with_its_material_ids() {
    let out = run_into(
        "mixed-packing",
        "small_mixture.ron",
        &[
            "record.packing=true",
            "record.plots=false",
            "phases.2.duration=0.0",
            "phases.3.duration=0.0",
            "phases.4.duration=0.0",
        ],
    );
    let read = sinterdem::powder::read_packing_csv(&out.join("small_mixture_packing.csv")).unwrap();
    let mut sim = test_sim("small_mixture.ron", &[]);
    let world = sim.app.world_mut();
    let mut ids: Vec<(u32, u16)> = world
        .query::<(&ParticleIndex, &MaterialId)>()
        .iter(world)
        .map(|(i, m)| (i.0, m.0))
        .collect();
    ids.sort();
    assert_eq!(read.len(), ids.len());
    assert!(ids.iter().any(|p| p.1 == 1));
    for (q, (_, m)) in read.iter().zip(&ids) {
        assert_eq!(q.material, *m);
    }
}

#[test]
fn a_mixture_naming_an_unknown_material_is_refused_at_its_line() {
    let text = std::fs::read_to_string(project("tests/pipelines/small_mixture.ron"))
        .unwrap()
        .replace("(material: \"Al2O3\"", "(material: \"alumina\"");
    let e = parse_pipeline(&text, Path::new("small_mixture.ron"), &[]).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("powder.components.1.material"), "{msg}");
    assert!(msg.contains("alumina"), "{msg}");
    let line = text
        .lines()
        .position(|l| l.contains("\"alumina\""))
        .unwrap()
        + 1;
    assert!(msg.contains(&format!(":{line}:")), "{msg}");
}

#[test]
fn a_pipeline_with_both_material_and_materials_is_refused() {
    let text = std::fs::read_to_string(project("tests/pipelines/small_mixture.ron"))
        .unwrap()
        .replace(
            "    materials: [",
            &format!(
                "    material: {},\n    materials: [",
                material("x", 1e5, 5910.0, 1000.0)
            ),
        );
    let e = parse_pipeline(&text, Path::new("small_mixture.ron"), &[]).unwrap_err();
    assert!(e.to_string().contains("one of the two"), "{e}");
}
