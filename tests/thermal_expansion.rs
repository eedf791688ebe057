//! Thermal expansion against its closed forms: a particle's radius is `r₀ [1 + α (T − T₀)]`;
//! two spheres that just touch, heated without load below the sintering onset (quasi-statically:
//! from the ramp's steady state, each moving out at `ṙ`), end with their centres
//! `2 r₀ (1 + α ΔT)` apart and no force between them; a compact heated in a die that expands less gains radial
//! stress, and loses it on cooling.

mod common;
use common::*;
use sinterdem::process::StepMode;

const R: f64 = 1.0e-5;
const ALPHA: f64 = 1.5e-5;

#[test]
fn two_touching_spheres_heated_without_load_end_two_expanded_radii_apart() {
    let (t0, t1, duration): (f64, f64, f64) = (293.15, 893.15, 2.0e-3);
    let dt: f64 = 2.0e-7;
    let text = format!(
        "Pipeline(name: \"pair\", initial_temperature: {t0}, \
         material: Material(name: \"m\", density: 5910.0, contact_stiffness: 1.0e5, \
         damping_ratio: 0.3, thermal_expansion: {ALPHA}, sintering_onset: 1000.0), \
         powder: Particles([(-{R}, 0.0, 0.0, {R}, -{v:e}, 0.0, 0.0), ({R}, 0.0, 0.0, {R}, {v:e}, 0.0, 0.0)]), \
         container: Open, integrator: Integrator(time_step: Fixed({dt:e}), mass_scaling: 1.0e6), \
         phases: [Heating(duration: {duration:e}, temperature: {t1})])",
        v = R * ALPHA * (t1 - t0) / duration,
    );
    let mut sim = sim_from(&text);
    sim.begin_phase(0);
    let steps = (duration / dt).round() as u64;
    for _ in 0..steps {
        sim.step(StepMode::Advance);
    }
    sim.step(StepMode::Evaluate);
    let b = bodies(&sim);
    let s = 1.0 + ALPHA * (t1 - t0);
    for r in &b.r {
        assert!(
            (r / (R * s) - 1.0).abs() < 1e-12,
            "radius {r:e}, r₀ (1 + α ΔT) = {:e}",
            R * s
        );
    }
    // the spheres moved apart as the radii grew, by 2 r₀ α ΔT, touching without force
    let d = (b.x[1] - b.x[0]).norm();
    assert!(
        (d / (2.0 * R * s) - 1.0).abs() < 1e-9,
        "centres {d:e} apart, 2 r₀ (1 + α ΔT) = {:e}",
        2.0 * R * s
    );
    let f = contacts(&sim).force.first().copied().unwrap_or(0.0);
    assert!(f.abs() < 1e-12, "a force of {f:e} N between the spheres");
}

/// The small die pressed to 30 MPa, then heated to 893 K (below the sintering onset) and
/// cooled back, with powder expansion α and die expansion `die_alpha`: σ_rr at the end of the
/// compaction, of the heating and of the cooling, Pa (compression negative).
fn radial_stresses(die_alpha: f64) -> [f64; 3] {
    let out = run_into(
        &format!("thermal-{die_alpha}"),
        "small_die.ron",
        &[
            &format!("material.thermal_expansion={ALPHA}"),
            &format!("container=Die(diameter: 100.0e-6, thermal_expansion: {die_alpha})"),
            "phases=[Filling(method: Pour), Compaction(duration: 20.0, pressure: 30.0e6), \
             Heating(duration: 10.0, temperature: 893.15), Cooling(duration: 10.0, temperature: 293.15)]",
            "record.plots=false",
        ],
    );
    let text = std::fs::read_to_string(out.join("small_die.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let end = |phase: &str| {
        let r = rows.iter().rfind(|r| r[col("phase")] == phase).unwrap();
        r[col("stress_radial")].parse::<f64>().unwrap()
    };
    [end("compaction"), end("heating"), end("cooling")]
}

#[test]
fn a_compact_heated_in_a_die_that_expands_less_gains_radial_stress_and_loses_it_on_cooling() {
    let [pressed, hot, cooled] = radial_stresses(0.0);
    assert!(
        hot < 1.05 * pressed,
        "heated in a rigid die: σ_rr {:.2} MPa after {:.2} MPa",
        hot / 1e6,
        pressed / 1e6
    );
    assert!(
        cooled > 0.9 * hot,
        "cooled: σ_rr {:.2} MPa after {:.2} MPa",
        cooled / 1e6,
        hot / 1e6
    );
    // a die that expands as the powder does leaves the radial stress where it was
    let [pressed_m, hot_m, _] = radial_stresses(ALPHA);
    assert!(
        (hot_m - pressed_m).abs() < 0.5 * (hot - pressed).abs(),
        "a matched die: σ_rr {:.2} → {:.2} MPa; a rigid one {:.2} → {:.2} MPa",
        pressed_m / 1e6,
        hot_m / 1e6,
        pressed / 1e6,
        hot / 1e6
    );
}
