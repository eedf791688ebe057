//! Whole processes in a small die: the punch follows the applied pressure, particles stay in
//! the die, density rises while sintering, and the same pipeline gives the same state.

mod common;

use sinterdem::Simulation;
use sinterdem::config::{LoadedPipeline, load_pipeline};
use sinterdem::contact::LawChoice;
use sinterdem::forces::SolverBodies;
use sinterdem::measure::Sample;
use sinterdem::neighbour::ContactList;
use sinterdem::process::{Process, StepMode};
use sinterdem::sim::RunSummary;

fn load(name: &str) -> LoadedPipeline {
    load_pipeline(&common::project("tests/pipelines").join(name), &[]).unwrap()
}

fn run(loaded: &LoadedPipeline) -> (Simulation, RunSummary) {
    let mut sim = Simulation::new(loaded).unwrap();
    let summary = sim.run(&mut ()).unwrap();
    (sim, summary)
}

fn phase_samples<'a>(s: &'a RunSummary, phase: &str) -> Vec<&'a Sample> {
    s.samples
        .iter()
        .filter(|x| x.phase.name() == phase)
        .collect()
}

#[test]
fn punch_stress_matches_applied_pressure_at_hold_and_particles_stay_in_the_die() {
    let (mut sim, summary) = run(&load("small_die.ron"));
    let hold = &summary.phases[2];
    assert_eq!(hold.name.name(), "compaction");
    let s = &hold.last;
    assert!(
        (s.punch_stress / 30e6 - 1.0).abs() < 0.01,
        "punch stress {} at the hold",
        s.punch_stress
    );
    // the specimen stress is in equilibrium with the punch (eq. 25)
    assert!(
        (-s.axial() / s.punch_stress - 1.0).abs() < 0.01,
        "σ_zz {} vs punch {}",
        s.axial(),
        s.punch_stress
    );
    // radial stress against the die-wall traction
    assert!(
        (-s.radial() / s.wall_traction - 1.0).abs() < 0.03,
        "σ_rr {} vs wall {}",
        s.radial(),
        s.wall_traction
    );
    // the punch settles at the hold instead of ringing: the kinetic energy decays over the
    // hold, and in its second half every sample stays within 0.5 % of the applied pressure
    let hold_start = summary.phases[1].last.time;
    let hold: Vec<_> = summary
        .samples
        .iter()
        .filter(|x| x.phase.name() == "compaction" && x.time > hold_start)
        .collect();
    let (first, last) = (hold.first().unwrap(), hold.last().unwrap());
    assert!(
        last.kinetic_energy < 0.1 * first.kinetic_energy,
        "KE {} → {}",
        first.kinetic_energy,
        last.kinetic_energy
    );
    for x in hold.iter().filter(|x| x.time > hold_start + 5.0) {
        assert!(
            (x.punch_stress / 30e6 - 1.0).abs() < 0.005,
            "t = {}: {}",
            x.time,
            x.punch_stress
        );
    }
    sim.step(StepMode::Evaluate);
    let walls = sim
        .app
        .world()
        .resource::<sinterdem::container::Walls>()
        .clone();
    let b = sim.app.world().resource::<SolverBodies>();
    for (i, (x, r)) in b.x.iter().zip(&b.r).enumerate() {
        assert!(
            !sinterdem::container::outside(&walls, x, 0.05 * r),
            "particle {i} left the die: {x:?}"
        );
    }
    // unloading ends near zero stress
    assert!(summary.phases[3].last.punch_stress.abs() < 0.05 * 30e6);
}

#[test]
fn same_pipeline_and_seed_give_an_identical_state() {
    let loaded = load("small_die.ron");
    let hash = |sim: &mut Simulation| {
        sim.step(StepMode::Evaluate);
        let b = sim.app.world().resource::<SolverBodies>();
        let mut h: u64 = 0xcbf29ce484222325;
        for x in &b.x {
            for k in 0..3 {
                h = (h ^ x[k].to_bits()).wrapping_mul(0x100000001b3);
            }
        }
        h
    };
    let (mut a, sa) = run(&loaded);
    let (mut b, sb) = run(&loaded);
    assert_eq!(hash(&mut a), hash(&mut b));
    assert_eq!(sa.samples, sb.samples);
}

#[test]
fn density_rises_while_sintering_and_the_punch_follows_the_pressure() {
    let loaded = load("small_hot_press.ron");
    let mut sim = Simulation::new(&loaded).unwrap();
    // the run starts below the sintering onset (the law choice itself is checked below)
    let mut below = 0;
    let summary = sim.run(&mut ()).unwrap();
    for s in &summary.samples {
        if s.temperature < loaded.pipeline.materials()[0].sintering_onset {
            below += 1;
        }
    }
    assert!(below > 0);
    let hold = phase_samples(&summary, "sintering");
    assert!(hold.len() > 10);
    for w in hold.windows(2) {
        assert!(
            w[1].relative_density >= w[0].relative_density - 1e-6,
            "density fell: {} → {}",
            w[0].relative_density,
            w[1].relative_density
        );
    }
    // the worst sample of the hold depends on the packing's realization: over seeds 1–6 it is
    // 1.0–2.7 % (2.7 % is this pipeline's seed, five seconds into the hold); the bug of a
    // lighter phase that scaled the velocities up swung it between 0.15 and 3.9 times the
    // pressure (`extreme_scenes.rs`)
    for s in &hold {
        assert!(
            (s.punch_stress / 30e6 - 1.0).abs() < 0.03,
            "punch stress {} at t = {}",
            s.punch_stress,
            s.time
        );
    }
    let green = summary.phases[1].last.relative_density;
    let sintered = summary.phases[3].last.relative_density;
    assert!(
        sintered > green + 0.02,
        "green {green}, sintered {sintered}"
    );
}

#[test]
fn below_the_sintering_onset_no_contact_uses_the_sintering_law() {
    let loaded = load("small_hot_press.ron");
    let mut sim = Simulation::new(&loaded).unwrap();
    let onset = loaded.pipeline.materials()[0].sintering_onset;
    for k in 0..3 {
        sim.begin_phase(k);
        let steps = if k == 0 { 2000 } else { sim.plans[k].steps };
        for _ in 0..steps {
            sim.step(StepMode::Advance);
            let p = sim.app.world().resource::<Process>();
            if p.temperature < onset {
                assert_eq!(p.law, LawChoice::KelvinVoigt, "T = {}", p.temperature);
                let c = sim.app.world().resource::<ContactList>();
                assert!(c.state.iter().all(|s| s.rest_overlap == 0.0 && !s.bonded));
            } else {
                assert_eq!(p.law, LawChoice::Sintering);
            }
        }
    }
}

#[test]
fn auto_mass_scaling_gives_each_phase_the_same_period_fraction_of_its_duration() {
    let path = common::project("tests/pipelines/small_die.ron");
    let auto = |f: f64| {
        let loaded = load_pipeline(
            &path,
            &[format!(
                "integrator.mass_scaling=Auto(period_fraction: {f})"
            )],
        )
        .unwrap();
        Simulation::new(&loaded).unwrap().plans
    };
    let plans = auto(0.004);
    // phases: filling, compaction 20 s, compaction 10 s, unloading 10 s
    assert_eq!(plans[0].mass_scaling, 1.0, "the fill does not depend on S");
    let ratio = plans[1].mass_scaling / plans[2].mass_scaling;
    assert!((ratio - 4.0).abs() < 1e-9, "S ∝ duration²: {ratio}");
    assert_eq!(plans[2].mass_scaling, plans[3].mass_scaling);
    // the same number of steps in every phase: Δt ∝ √S ∝ duration
    assert!(plans[1].steps.abs_diff(plans[2].steps) <= 1);
    // ten times the period fraction is a hundred times the mass scaling
    let coarse = auto(0.04);
    let r = coarse[1].mass_scaling / plans[1].mass_scaling;
    assert!((r - 100.0).abs() < 1e-6, "{r}");
    // and the run presses to the applied pressure
    let loaded = load_pipeline(
        &path,
        &["integrator.mass_scaling=Auto(period_fraction: 0.004)".to_string()],
    )
    .unwrap();
    let (_, summary) = run(&loaded);
    let hold = &summary.phases[2].last;
    assert!(
        (hold.punch_stress / 30e6 - 1.0).abs() < 0.02,
        "{}",
        hold.punch_stress
    );
}

/// Reported: two sintering spheres stacked in a narrow die, overlapping by 50 nm, the pressure
/// ramped from 0: the compressed new neck kicked the pair off the bottom punch, the punch rose
/// with it, and the CSV's density — taken from the punch height as if the powder sat on the
/// bottom punch — fell as the pair floated, though the pair itself did not change.
#[test]
fn a_pair_kicked_off_the_bottom_punch_keeps_its_density_instead_of_reading_the_punch_height() {
    let loaded = common::test_pipeline("lifted_pair.ron", &[]);
    let opts = sinterdem::run::RunOptions {
        out_dir: common::Scratch::new("lifted").to_path_buf(),
        quiet: true,
        ..Default::default()
    };
    let s = sinterdem::run::run_pipeline(&loaded, &opts, &mut ()).unwrap();
    let first = s.samples.first().unwrap();
    let last = s.samples.last().unwrap();
    assert_eq!(
        last.bottom_punch_stress, 0.0,
        "the pair left the bottom punch"
    );
    assert!(
        last.height > last.specimen_height + 1e-6,
        "the punch at {:e} m above a {:e} m specimen",
        last.height,
        last.specimen_height
    );
    // the density of the pair itself: it sinters, so it may only grow, and only a little
    assert!(
        last.relative_density >= first.relative_density
            && last.relative_density < 1.02 * first.relative_density,
        "density {} → {}",
        first.relative_density,
        last.relative_density
    );
    let warned = s.phases[0]
        .warnings
        .iter()
        .any(|w| w.contains("left the bottom punch"));
    assert!(warned, "no warning in {:?}", s.phases[0].warnings);
}
