//! Die-wall friction in cold compaction against Janssen's estimate: the bottom punch carries
//! less than the top one, the more so the higher the wall friction μ_w or the taller the
//! specimen, and the measured ratio follows `exp(−4 μ_w K H / D)` with the measured
//! `K = σ_rr / σ_zz` of the specimen. Janssen assumes the wall friction fully mobilised over the
//! whole wall; the particles, which also roll, mobilise part of it: the measured log-ratio is
//! 67–85 % of Janssen's on the 300-particle die (docs/validation.md, Die-wall friction).

mod common;

/// The bottom-over-top punch stress at the end of the 30 MPa compaction of the small die with
/// particle friction 0.3, wall friction `mu_w` and die diameter `d` (m), and Janssen's estimate.
fn ratios(mu_w: f64, d: f64) -> (f64, f64) {
    let tag = format!("janssen-{mu_w}-{d}");
    let out = common::run_into(
        &tag,
        "small_die.ron",
        &[
            "material.friction=0.3",
            &format!("material.wall_friction={mu_w}"),
            &format!("container=Die(diameter: {d:e})"),
            "phases.2.duration=0.0",
            "phases.3.duration=0.0",
            "record.plots=false",
        ],
    );
    let text = std::fs::read_to_string(out.join("small_die.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let last = lines
        .rfind(|l| l.split(',').nth(col("phase")) == Some("compaction"))
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect::<Vec<_>>();
    let get = |name: &str| last[col(name)].parse::<f64>().unwrap();
    let ratio = get("bottom_punch_stress") / get("punch_stress");
    let k = get("stress_radial") / get("stress_axial");
    let janssen = (-4.0 * mu_w * k * get("height") / d).exp();
    (ratio, janssen)
}

#[test]
fn die_wall_friction_lowers_the_bottom_punch_stress_as_janssen_estimates() {
    let (low, janssen_low) = ratios(0.1, 100e-6);
    let (high, janssen_high) = ratios(0.3, 100e-6);
    let (tall, janssen_tall) = ratios(0.3, 80e-6);
    assert!(
        low < 0.95,
        "μ_w = 0.1: the bottom punch carries {low} of the top's"
    );
    assert!(
        high < low,
        "more wall friction, less on the bottom: {high} vs {low}"
    );
    assert!(
        tall < high,
        "a taller specimen, less on the bottom: {tall} vs {high}"
    );
    for (r, j, what) in [
        (low, janssen_low, "μ_w 0.1"),
        (high, janssen_high, "μ_w 0.3"),
        (tall, janssen_tall, "μ_w 0.3, D 80 µm"),
    ] {
        let mobilised = r.ln() / j.ln();
        assert!(
            (0.45..=1.0).contains(&mobilised),
            "{what}: ratio {r:.3}, Janssen {j:.3}: ln ratio / ln Janssen = {mobilised:.2}"
        );
    }
}

#[test]
fn without_wall_friction_both_punches_carry_the_same_stress() {
    let (ratio, janssen) = ratios(0.0, 100e-6);
    assert_eq!(janssen, 1.0);
    assert!(
        (ratio - 1.0).abs() < 0.05,
        "the bottom punch carries {ratio} of the top's"
    );
}
