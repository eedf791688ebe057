//! `sinterdem ensemble`: seeds side by side, each run the same bits as `sinterdem run --set
//! seed=K`, and the mean and spread of their curves.

mod common;
use common::*;
use std::process::Command;

/// The short small die: a 5 s compaction and a 2 s unloading after the fill.
const SHORT: [&str; 4] = [
    "phases.1.duration=5.0",
    "phases.2.duration=0.0",
    "phases.3.duration=2.0",
    "record.plots=false",
];

#[test]
fn each_seed_of_an_ensemble_is_the_run_of_that_seed_and_the_spread_brackets_the_mean() {
    let out = Scratch::new("ensemble-seeds");
    let loaded = test_pipeline("small_die.ron", &SHORT);
    let e = sinterdem::ensemble::run(&loaded, &[3, 4], 2, &out, &|_, _| {}).unwrap();
    assert_eq!(e.runs.len(), 2);
    // seed 4 alone, as `sinterdem run --set seed=4` runs it
    let mut o: Vec<&str> = SHORT.to_vec();
    o.push("seed=4");
    let single = run_into("ensemble-single", "small_die.ron", &o);
    let text = std::fs::read_to_string(single.join("small_die.csv")).unwrap();
    let column = |t: &str, name: &str| -> Vec<String> {
        let mut lines = t.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| *h == name).unwrap();
        lines
            .map(|l| l.split(',').nth(k).unwrap().to_string())
            .collect()
    };
    let ensemble_csv =
        std::fs::read_to_string(out.join("small_die_ensemble/seed_4/small_die.csv")).unwrap();
    assert_eq!(
        column(&ensemble_csv, "relative_density"),
        column(&text, "relative_density")
    );
    // the packings differ, the statistics bracket their mean
    let last = e.samples.last().unwrap();
    let rho = last.spread[0];
    assert!(rho.min < rho.max, "two seeds give two packings");
    assert!(rho.min <= rho.mean && rho.mean <= rho.max);
    let timed = e.runs[0]
        .iter()
        .filter(|s| s.phase != sinterdem::phases::ProcessPhase::Filling)
        .count();
    assert_eq!(e.samples.len(), timed);
}

/// `sinterdem COMMAND small_die.ron ARGS… --out OUT` with the short phases; its stdout (the
/// command must succeed).
fn short_small_die(command: &str, args: &[&str], out: &std::path::Path) -> String {
    let pipeline = project("tests/pipelines/small_die.ron");
    let mut all = vec![command.to_string(), pipeline.display().to_string()];
    all.extend(args.iter().map(|a| a.to_string()));
    all.extend(["--out".to_string(), out.display().to_string()]);
    for s in SHORT {
        all.extend(["--set".to_string(), s.to_string()]);
    }
    let run = Command::new(env!("CARGO_BIN_EXE_sinterdem"))
        .args(&all)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    stdout
}

#[test]
fn the_ensemble_command_writes_the_spread_csv_and_prints_the_phase_table() {
    let out = Scratch::new("ensemble-cli");
    let pipeline = project("tests/pipelines/small_die.ron");
    let stdout = short_small_die("ensemble", &["--seeds", "1..2", "--jobs", "2"], &out);
    assert!(
        stdout.contains("2 seeds; at the end of each phase"),
        "{stdout}"
    );
    assert!(stdout.contains("unloading"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("small_die_ensemble.csv")).unwrap();
    assert!(csv.starts_with("time,phase,relative_density_mean,relative_density_min"));
    assert!(csv.lines().count() > 5);
    let (code, _, err) = {
        let o = Command::new(env!("CARGO_BIN_EXE_sinterdem"))
            .args([
                "ensemble",
                &pipeline.display().to_string(),
                "--seeds",
                "5..2",
            ])
            .output()
            .unwrap();
        (
            o.status.code().unwrap_or(-1),
            (),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--seeds"), "{err}");
}

#[test]
fn bench_vary_with_seeds_reports_the_seed_to_seed_spread_beside_the_errors() {
    let out = Scratch::new("bench-seeds");
    let stdout = short_small_die(
        "bench",
        &[
            "--vary",
            "integrator.mass_scaling=1.0e12,3.0e12",
            "--seeds",
            "7,8",
        ],
        &out,
    );
    // the pipeline's own mass scaling (1.0e12) with its seed 7 and with seed 8
    let line = stdout
        .lines()
        .find(|l| {
            l.starts_with("seed-to-seed spread (integrator.mass_scaling=1.0e12, seeds [7, 8]")
        })
        .unwrap_or_else(|| panic!("{stdout}"));
    let density: f64 = line
        .split("density ")
        .nth(1)
        .and_then(|t| t.split(',').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(density > 0.0, "two packings differ: {line}");
    assert!(stdout.contains("errors below the spread"), "{stdout}");
}
