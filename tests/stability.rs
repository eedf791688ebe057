//! Numerical stability: an undamped elastic scene conserves energy below the stable limit, a
//! fixed step above it is refused, and outputs never hold a non-finite number.

mod common;
use common::*;
use sinterdem::process::StepMode;

/// A cubic cluster of 27 touching spheres in a periodic box with small random velocities,
/// undamped: kinetic + elastic energy is conserved by the central-difference scheme.
fn cluster(zeta: f64, safety: f64) -> String {
    cluster_with(
        zeta,
        &format!("Auto(safety: {safety})"),
        "293.15",
        "Compaction(duration: 1.0, contact: \"kelvin_voigt\")",
    )
}

/// The same cluster at 1400 °C under the sintering law: driving force, Maxwell viscosity, necks.
fn sintering_cluster(time_step: &str) -> String {
    cluster_with(
        0.1,
        time_step,
        "1673.15",
        "Sintering(duration: 1.0, contact: \"sintering\")",
    )
}

fn cluster_with(zeta: f64, time_step: &str, temperature: &str, phase: &str) -> String {
    let r = 1.0e-5;
    let a = 1.98 * r; // slight overlaps
    let mut rows = Vec::new();
    let mut g = sinterdem::powder::rng(11);
    use rand::RngExt;
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let v: Vec<f64> = (0..3).map(|_| 0.01 * (g.random::<f64>() - 0.5)).collect();
                rows.push(format!(
                    "({:e}, {:e}, {:e}, {r:e}, {:e}, {:e}, {:e})",
                    (i as f64 + 0.5) * a,
                    (j as f64 + 0.5) * a,
                    (k as f64 + 0.5) * a,
                    v[0],
                    v[1],
                    v[2]
                ));
            }
        }
    }
    let l = 3.0 * a;
    format!(
        "Pipeline(name: \"cluster\", initial_temperature: {temperature}, material: {}, \
         powder: Particles([{}]), container: PeriodicBox(size: ({l:e}, {l:e}, {l:e})), \
         integrator: Integrator(time_step: {time_step}, mass_scaling: 1.0), \
         phases: [{phase}], record: Record(every: 1.0e-3, csv: false, plots: false))",
        material(zeta),
        rows.join(", ")
    )
}

#[test]
fn an_undamped_elastic_scene_conserves_energy_over_a_hundred_thousand_steps() {
    // central differences keep a shadow energy: the sampled energy oscillates by O((ω_max Δt)²)
    // without drifting (5 % at safety 0.1, 0.5 % at 0.05 for this 12-contact cluster); at
    // safety 0.025 it stays within 1e-3
    let mut sim = sim_from(&cluster(0.0, 0.025));
    sim.begin_phase(0);
    let e0 = {
        let s = sim.evaluate();
        s.kinetic_energy + s.elastic_energy
    };
    assert!(e0 > 0.0);
    let mut worst: f64 = 0.0;
    for n in 1..=100_000 {
        sim.step(StepMode::Advance);
        if n % 5000 == 0 {
            let s = sim.evaluate();
            worst = worst.max(((s.kinetic_energy + s.elastic_energy) / e0 - 1.0).abs());
        }
    }
    assert!(worst < 1e-3, "relative energy drift {worst}");
}

#[test]
fn steps_below_the_stable_limit_stay_bounded_and_above_it_are_refused() {
    // Auto(safety: 0.29) is the documented limit (stable_time_step); below it, bounded
    for safety in [0.05, 0.1, 0.2, 0.28] {
        let mut sim = sim_from(&cluster(0.1, safety));
        sim.begin_phase(0);
        let e0 = {
            let s = sim.evaluate();
            s.kinetic_energy + s.elastic_energy
        };
        for _ in 0..20_000 {
            sim.step(StepMode::Advance);
        }
        let s = sim.evaluate();
        assert!(
            s.kinetic_energy.is_finite() && s.kinetic_energy + s.elastic_energy <= e0 * 1.001,
            "safety {safety}: energy grew"
        );
    }
    // a fixed step of 1.5× the stable limit is refused with the limit in the message
    let text = cluster(0.1, 0.2);
    let m_min = 5910.0 * 4.0 / 3.0 * std::f64::consts::PI * 1.0e-15;
    let m = sinterdem::config::parse_pipeline(&text, std::path::Path::new("t.ron"), &[])
        .unwrap()
        .pipeline
        .materials()[0]
        .clone();
    let stable = sinterdem::params::stable_time_step(m_min, &m, 1.0);
    let fixed = text.replace("Auto(safety: 0.2)", &format!("Fixed({:e})", 1.5 * stable));
    let err = sinterdem::config::parse_pipeline(&fixed, std::path::Path::new("t.ron"), &[])
        .and_then(|l| {
            sinterdem::Simulation::new(&l)
                .map(|_| ())
                .map_err(|e| match e {
                    sinterdem::Error::Input(i) => i,
                    other => panic!("{other}"),
                })
        })
        .unwrap_err();
    assert!(err.message.contains("stable limit"), "{err}");
}

#[test]
fn recordings_never_hold_a_non_finite_number() {
    // (the whole small hot-pressing process: it also shows that the energy-growth check never
    // fires in a stable run)
    let out = common::Scratch::new("finite");
    let path = common::project("tests/pipelines/small_hot_press.ron");
    let loaded = sinterdem::config::load_pipeline(&path, &[]).unwrap();
    sinterdem::run::run_pipeline(
        &loaded,
        &sinterdem::run::RunOptions {
            out_dir: out.to_path_buf(),
            quiet: true,
            ..Default::default()
        },
        &mut (),
    )
    .unwrap();
    let csv = std::fs::read_to_string(out.join("small_hot_press.csv")).unwrap();
    for (k, line) in csv.lines().enumerate().skip(1) {
        for cell in line.split(',').skip(3) {
            let v: f64 = cell.parse().unwrap_or_else(|_| panic!("row {k}: {cell:?}"));
            assert!(v.is_finite(), "row {k} holds {cell}");
        }
    }
}

#[test]
fn an_unwritable_output_directory_is_refused_before_the_run() {
    let dir = common::Scratch::new("blocker");
    let blocker = dir.join("blocker");
    std::fs::write(&blocker, "a file, not a directory").unwrap();
    let pipeline = common::project("tests/pipelines/small_die.ron");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sinterdem"))
        .args(["run", pipeline.to_str().unwrap(), "--quiet", "--out"])
        .arg(blocker.join("sub"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("output directory"));
}

/// The pair critical step and the stable limit of the clusters above (S = 1).
fn limits() -> (f64, f64) {
    let m =
        sinterdem::config::parse_pipeline(&cluster(0.1, 0.2), std::path::Path::new("t.ron"), &[])
            .unwrap()
            .pipeline
            .materials()[0]
            .clone();
    let m_min = 5910.0 * 4.0 / 3.0 * std::f64::consts::PI * 1.0e-15;
    (
        sinterdem::params::critical_time_step(m_min, &m, 1.0),
        sinterdem::params::stable_time_step(m_min, &m, 1.0),
    )
}

/// Run a cluster's single phase for `steps` steps through the run loop (health and
/// energy-growth checks included), with the time step forced to `dt` if given.
fn run_steps(
    text: &str,
    steps: u64,
    dt: Option<f64>,
) -> Result<sinterdem::measure::Sample, sinterdem::Error> {
    let mut sim = sim_from(text);
    if let Some(dt) = dt {
        sim.plans[0].dt = dt;
    }
    sim.plans[0].steps = steps;
    sim.plans[0].duration = steps as f64 * sim.plans[0].dt;
    let s = sim.run(&mut ())?;
    Ok(s.phases[0].last.clone())
}

#[test]
fn a_sintering_scene_swept_from_five_percent_to_one_and_a_half_critical_steps_is_bounded_or_refused()
 {
    let (critical, stable) = limits();
    for factor in [0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 1.5] {
        let dt = factor * critical;
        let text = sintering_cluster(&format!("Fixed({dt:e})"));
        if dt <= stable {
            let last = run_steps(&text, 20_000, None)
                .unwrap_or_else(|e| panic!("{factor} × critical: {e}"));
            assert!(last.kinetic_energy.is_finite() && last.max_relative_overlap < 0.5);
            assert!(last.contacts > 0, "the sintering cluster holds together");
        } else {
            let loaded =
                sinterdem::config::parse_pipeline(&text, std::path::Path::new("t.ron"), &[])
                    .unwrap();
            let err = sinterdem::Simulation::new(&loaded).err().expect("refused");
            assert_eq!(err.exit_code(), 2);
            assert!(err.to_string().contains("stable limit"), "{err}");
        }
    }
}

#[test]
fn a_step_forced_above_the_limit_stops_the_run_on_energy_growth_with_step_time_and_particle() {
    let (critical, _) = limits();
    for text in [cluster(0.1, 0.2), sintering_cluster("Auto(safety: 0.2)")] {
        let err = run_steps(&text, 20_000, Some(1.5 * critical)).unwrap_err();
        assert_eq!(err.exit_code(), 1, "{err}");
        let msg = err.to_string();
        assert!(msg.contains("numerical instability"), "{msg}");
        assert!(msg.contains("energy growth"), "{msg}");
        assert!(
            msg.contains("at step") && msg.contains("process time") && msg.contains("particle"),
            "{msg}"
        );
        assert!(msg.contains("reduce the time step"), "{msg}");
    }
}
