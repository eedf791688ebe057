//! Results people can look at: plots (PNG and SVG) and the run report beside the recordings.
#![cfg(feature = "plots")]

use sinterdem::config::load_pipeline;
use sinterdem::run::{RunOptions, run_pipeline};
use std::path::Path;

fn run(tag: &str, overrides: &[&str]) -> std::path::PathBuf {
    let out = std::env::temp_dir().join(format!("sinterdem-report-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/pipelines/small_die.ron");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = load_pipeline(&path, &o).unwrap();
    run_pipeline(
        &loaded,
        &RunOptions {
            out_dir: out.clone(),
            quiet: true,
        },
        &mut (),
    )
    .unwrap();
    out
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
