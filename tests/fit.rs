//! Calibration: a density curve the program produced with a known activation energy is fitted
//! back from a start 20 % away, within 2 %.

mod common;
use sinterdem::fit::{Curve, FitParam, fit, simulate};

#[test]
fn a_curve_made_with_a_known_activation_energy_is_fitted_back_within_two_per_cent() {
    let q = 3.0e5;
    let path = "material.boundary_diffusion.activation_energy";
    let truth = common::test_pipeline(
        "small_fit.ron",
        &["powder.count=150", "phases.3.duration=30.0"],
    );
    let param = FitParam::parse(&format!("{path}=2.0e5..4.0e5")).unwrap();
    let (_, measured) = simulate(&truth, std::slice::from_ref(&param), &[q]).unwrap();
    assert!(
        measured.time.len() > 5,
        "a measured curve of {} points",
        measured.time.len()
    );
    // the pipeline to fit starts 20 % away
    let start = common::test_pipeline(
        "small_fit.ron",
        &[
            "powder.count=150",
            "phases.3.duration=30.0",
            &format!("{path}={:e}", 1.2 * q),
        ],
    );
    let mut runs = 0;
    let result = fit(
        &start,
        std::slice::from_ref(&param),
        &measured,
        12,
        |_, _, _| runs += 1,
    )
    .unwrap();
    let fitted = result.values[0];
    assert!(
        (fitted / q - 1.0).abs() < 0.02,
        "fitted {fitted:e}, made with {q:e} ({runs} runs)"
    );
    assert!(result.rms < 0.01, "rms density difference {}", result.rms);
    // the fitted pipeline carries the value
    assert!(
        result
            .pipeline
            .source
            .contains(&format!("activation_energy: {fitted:e}"))
    );
}

#[test]
fn a_measured_curve_without_its_columns_is_refused_naming_the_file() {
    let dir = common::Scratch::new("fit-curve");
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t,rho\n0,0.5\n1,0.6\n").unwrap();
    let e = Curve::read(&bad).unwrap_err().to_string();
    assert!(
        e.contains("bad.csv") && e.contains("relative_density"),
        "{e}"
    );
    assert!(FitParam::parse("material.x=3..1").is_err());
    assert!(FitParam::parse("material.x").is_err());
}
