//! Results people can look at: plots (PNG and SVG) and the run report beside the recordings.
#![cfg(feature = "plots")]

mod common;

fn run(tag: &str, overrides: &[&str]) -> common::Scratch {
    common::run_into(&format!("report-{tag}"), "small_die.ron", overrides)
}

#[test]
fn a_run_leaves_labelled_plots_and_a_report_beside_its_recordings() {
    let out = run("plots", &[]);
    for fig in ["profile", "density", "axial", "principal", "fields"] {
        let png = std::fs::read(out.join(format!("small_die_{fig}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{fig}.png is a PNG");
        assert!(png.len() > 10_000, "{fig}.png has content");
        let svg = std::fs::read_to_string(out.join(format!("small_die_{fig}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{fig}.svg");
        // the PNG's header (IHDR: width, height, 8-bit RGB) has the figure's size, the SVG's
        let be = |k: usize| u32::from_be_bytes(png[k..k + 4].try_into().unwrap());
        let size = format!("<svg width=\"{}\" height=\"{}\"", be(16), be(20));
        assert!(
            svg.starts_with(&size),
            "{fig}: {size} against {}",
            svg.lines().next().unwrap_or_default()
        );
        assert_eq!((png[24], png[25]), (8, 2), "{fig}.png is 8-bit RGB");
    }
    let axial = std::fs::read_to_string(out.join("small_die_axial.svg")).unwrap();
    for label in [
        "process time [min]",
        "compression [MPa]",
        "compaction",
        "unloading",
    ] {
        assert!(
            axial.contains(label),
            "the axial-stress plot shows {label:?}"
        );
    }
    let report = std::fs::read_to_string(out.join("small_die.md")).unwrap();
    for needle in [
        "# Run report: small_die",
        "completed all 4 phases",
        "| compaction |",
        "![small_die_axial.png](small_die_axial.png)",
        "```ron",
        "critical step",
    ] {
        assert!(report.contains(needle), "report lacks {needle:?}");
    }
}

#[test]
fn plots_false_turns_the_plots_off() {
    let out = run("noplots", &["record.plots=false"]);
    assert!(!out.join("small_die_axial.png").exists());
    assert!(out.join("small_die.md").exists());
}

#[test]
fn a_run_with_a_sintering_hold_draws_the_fields_at_the_end_of_the_hold_too() {
    let out = common::run_into(
        "report-hold",
        "small_hot_press.ron",
        &[
            "phases.2.duration=20.0",
            "phases.3.duration=20.0",
            "phases.4.duration=0.0",
            "phases.5.duration=0.0",
        ],
    );
    let hold = std::fs::read_to_string(out.join("small_hot_press_fields_sintering.svg")).unwrap();
    assert!(
        hold.contains("at the end of the hold"),
        "the title says when"
    );
    assert!(out.join("small_hot_press_fields.png").is_file());
    // a run without a hold has no such plot
    let cold = run("no-hold", &[]);
    assert!(!cold.join("small_die_fields_sintering.png").exists());
}
