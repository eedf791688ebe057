//! The command line (`docs/model.md`, Command line): exit codes, error messages naming file, line, column and field,
//! `check`, `--set`, and the cold-compaction pipeline's recorded output.

mod common;

use common::Scratch;
use std::path::{Path, PathBuf};
use std::process::Command;

fn sinterdem(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sinterdem"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scratch(name: &str) -> Scratch {
    Scratch::new(&format!("test-{name}"))
}

/// `small_die.ron` with `from` replaced by `to`, as `bad.ron` in a scratch directory.
fn pipeline_with(name: &str, from: &str, to: &str) -> (Scratch, PathBuf) {
    let src = std::fs::read_to_string(common::project("tests/pipelines/small_die.ron")).unwrap();
    assert!(src.contains(from), "{from}");
    let dir = scratch(name);
    let path = dir.join("bad.ron");
    std::fs::write(&path, src.replacen(from, to, 1)).unwrap();
    (dir, path)
}

fn line_of(path: &Path, needle: &str) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .position(|l| l.contains(needle))
        .unwrap()
        + 1
}

#[test]
fn misspelt_field_exits_2_naming_line_and_field() {
    let (_dir, p) = pipeline_with("misspelt", "contact_stiffness:", "contact_stifness:");
    let (code, _, err) = sinterdem(&[
        "run",
        p.to_str().unwrap(),
        "--quiet",
        "--out",
        scratch("o1").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    let line = line_of(&p, "contact_stifness");
    assert!(err.contains(&format!("bad.ron:{line}:")), "{err}");
    assert!(err.contains("contact_stifness"), "{err}");
}

#[test]
fn negative_size_exits_2_naming_the_field_and_its_line() {
    let (_dir, p) = pipeline_with(
        "negative",
        "Die(diameter: 100.0e-6)",
        "Die(diameter: -100.0e-6)",
    );
    let (code, _, err) = sinterdem(&["check", p.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    let line = line_of(&p, "diameter: -100");
    assert!(
        err.contains(&format!("bad.ron:{line}:")) && err.contains("container.diameter"),
        "{err}"
    );
}

#[test]
fn wrong_type_missing_field_and_unknown_phase_exit_2() {
    for (from, to, needle) in [
        ("count: 300", "count: \"many\"", "count"),
        ("density: 5910.0, ", "", "density"),
        ("Unloading(duration", "Unloadin(duration", "Unloadin"),
    ] {
        let (_dir, p) = pipeline_with("types", from, to);
        let (code, _, err) = sinterdem(&["check", p.to_str().unwrap()]);
        assert_eq!(code, 2, "{from}: {err}");
        assert!(
            err.contains("bad.ron:") && err.contains(needle),
            "{from}: {err}"
        );
    }
}

#[test]
fn unknown_contact_law_lists_the_registered_names() {
    let (_dir, p) = pipeline_with(
        "law",
        "Compaction(duration: 10.0)",
        "Compaction(duration: 10.0, contact: \"hertz\")",
    );
    let (code, _, err) = sinterdem(&["check", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("kelvin_voigt")
            && err.contains("sintering")
            && err.contains("phases.2.contact"),
        "{err}"
    );
}

#[test]
fn fixed_step_above_the_stable_limit_is_refused_with_the_limit() {
    let (_dir, p) = pipeline_with(
        "dt",
        "time_step: Auto(safety: 0.2)",
        "time_step: Fixed(1.0)",
    );
    let (code, _, err) = sinterdem(&["check", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("stable limit") && err.contains("integrator.time_step"),
        "{err}"
    );
}

#[test]
fn bad_set_path_and_missing_file_exit_2() {
    let (code, _, err) = sinterdem(&["check", "--set", "integrator.mass_scalin=1e11"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = sinterdem(&["check", "/nonexistent/pipeline.ron"]);
    assert_eq!(code, 2);
    // a value left open once swallowed the next override, whose field the error then named
    let (code, _, err) = sinterdem(&[
        "check",
        "--set",
        "integrator.mass_scaling=[",
        "--set",
        "record.every=5.0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("integrator.mass_scaling") && err.contains("not one whole value"),
        "{err}"
    );
}

#[test]
fn zero_threads_or_zero_timed_steps_exit_2_instead_of_running_one_or_timing_none() {
    let bench = common::project("pipelines/bench_dense_1751.ron");
    let bench = bench.to_str().unwrap();
    for args in [
        vec!["check", "--threads", "0"],
        vec!["bench", bench, "--steps", "0"],
    ] {
        let (code, _, err) = sinterdem(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("must be at least 1"), "{args:?}: {err}");
    }
}

#[test]
fn check_prints_the_time_steps_of_every_phase() {
    let (code, out, err) = sinterdem(&["check", "--set", "powder.count=200"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("critical") && out.contains("sintering") && out.contains("particles  200"),
        "{out}"
    );
    // the fill's step count is a budget: the estimate keeps it apart
    let estimate = out.lines().find(|l| l.starts_with("estimated")).unwrap();
    assert!(
        estimate.contains("after the fill") && estimate.contains("within at most"),
        "{estimate}"
    );
}

#[test]
fn check_warns_when_the_record_cadence_is_finer_than_the_time_step() {
    let (code, out, err) = sinterdem(&["check", "--set", "powder.count=200"]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("warning"), "{out}");
    let (code, out, err) = sinterdem(&[
        "check",
        "--set",
        "powder.count=200",
        "--set",
        "record.every=1e-30",
    ]);
    assert_eq!(code, 0, "{err}");
    let warned: Vec<&str> = out
        .lines()
        .filter(|l| l.contains("warning") && l.contains("record.every (1.000e-30 s)"))
        .collect();
    // every phase but the filling, which takes no samples on the cadence
    for phase in ["compaction", "heating", "sintering", "cooling", "unloading"] {
        assert_eq!(
            warned
                .iter()
                .filter(|l| l.contains(&format!("({phase})")))
                .count(),
            1,
            "{phase}: {out}"
        );
    }
    assert_eq!(warned.len(), 5, "{out}");
}

#[test]
fn cold_compaction_pipeline_reaches_30_mpa_at_the_end_of_compaction() {
    let out = scratch("cold");
    let pipeline = common::project("pipelines/cold_compaction.ron");
    let (code, _, err) = sinterdem(&[
        "run",
        pipeline.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(out.join("cold_compaction.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let last_compaction = rows
        .iter()
        .rfind(|r| r[col("phase")] == "compaction")
        .unwrap();
    let punch: f64 = last_compaction[col("punch_stress")].parse().unwrap();
    assert!((punch / 30e6 - 1.0).abs() < 0.01, "punch stress {punch}");
    let phases: Vec<&str> = rows.iter().map(|r| r[col("phase")]).collect();
    assert_eq!(phases.first(), Some(&"filling"));
    assert_eq!(phases.last(), Some(&"unloading"));
}

#[cfg(unix)]
#[test]
fn output_into_a_closed_pipe_ends_quietly_without_a_panic() {
    // `sinterdem check … | head -0`: the reading end is closed before the command writes
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let pipeline = common::project("tests/pipelines/small_die.ron");
    let out = Command::new(env!("CARGO_BIN_EXE_sinterdem"))
        .arg("check")
        .arg(&pipeline)
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(out.status.signal(), Some(13), "ended by SIGPIPE: {err}");
}

#[test]
fn bench_prints_time_by_stage_and_the_processor_and_compares_thread_counts() {
    let pipeline = common::project("pipelines/bench_dense_1751.ron");
    let p = pipeline.to_str().unwrap();
    let (code, out, err) = sinterdem(&["bench", p, "--steps", "40"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ns per particle-step (1 thread)"), "{out}");
    assert!(
        out.contains("time by stage: prepare") && out.contains("contact forces"),
        "{out}"
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let processor = out.lines().find(|l| l.starts_with("  processor: "));
    assert!(
        processor.is_some_and(|l| l.ends_with(&format!(
            ", {cores} logical core{}",
            if cores == 1 { "" } else { "s" }
        ))),
        "{out}"
    );
    // one thread: no core-to-core timing
    assert!(!out.contains("core-to-core"), "{out}");
    let (code, out, err) = sinterdem(&["bench", p, "--steps", "60", "--compare-threads", "1,2"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().filter(|l| l.contains("speed-up")).collect();
    assert!(
        lines.len() >= 3
            && lines[0].contains("1 thread:")
            // the first count against itself: every round's ratio is 1
            && lines[0].contains(
                "speed-up 1.00 (median of the rounds' bursts: 1.00, middle half 1.00–1.00)"
            )
            && lines[1].contains("2 threads:"),
        "{out}"
    );
    assert!(out.contains("contact forces"), "{out}");
    // how far apart the host put the two cores, timed before and after the comparison ("not
    // timed" on a machine too busy to answer within a second)
    assert_eq!(
        out.lines()
            .any(|l| l.starts_with("  core-to-core round trip: ")
                && l.contains(" before, ")
                && l.contains(" after (")),
        cores > 1,
        "{out}"
    );
    let (code, _, err) = sinterdem(&["bench", p, "--steps", "10", "--compare-threads", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--compare-threads"), "{err}");
}

#[test]
fn every_pair_kernel_gives_the_same_contacts_and_an_unknown_one_exits_2() {
    let pipeline = common::project("pipelines/bench_dense_1751.ron");
    let p = pipeline.to_str().unwrap();
    // "…, 6899 contacts (9396 candidate pairs), …, pair kernel avx2"
    let contacts = |out: &str| {
        let line = out.lines().next().unwrap_or_default();
        let at = line
            .find(" contacts (")
            .expect("the bench line counts the contacts");
        let start = line[..at].rfind(' ').map_or(0, |k| k + 1);
        (
            line[start..at].to_string(),
            line.rsplit("pair kernel ").next().map(str::to_string),
        )
    };
    let (code, out, err) = sinterdem(&["bench", p, "--steps", "30"]);
    assert_eq!(code, 0, "{err}");
    // the start-up timings, printed where there is more than one kernel to choose from
    assert_eq!(
        out.contains("pair kernels timed at start (a pass over 4096 spheres): scalar "),
        sinterdem::forces::PairKernel::available().len() > 1,
        "{out}"
    );
    let (auto, chosen) = contacts(&out);
    let chosen = chosen.expect("the bench line names the pair kernel");
    assert!(
        sinterdem::forces::PairKernel::from_name(&chosen)
            .is_some_and(|k| sinterdem::forces::PairKernel::available().contains(&k)),
        "{out}"
    );
    for kernel in sinterdem::forces::PairKernel::available() {
        let (code, out, err) = sinterdem(&["--kernel", kernel.name(), "bench", p, "--steps", "30"]);
        assert_eq!(code, 0, "{err}");
        let (n, named) = contacts(&out);
        assert_eq!(n, auto, "{} kernel: {out}", kernel.name());
        assert_eq!(named.as_deref(), Some(kernel.name()), "{out}");
        assert!(
            !out.contains("timed at start"),
            "a forced kernel is not timed: {out}"
        );
    }
    let (code, _, err) = sinterdem(&["--kernel", "avx9", "bench", p, "--steps", "10"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--kernel") && err.contains("avx2"), "{err}");
}

#[test]
fn vary_stars_the_pipelines_own_value_and_writes_each_variants_errors_against_the_costliest() {
    let dir = scratch("vary");
    let file = common::project("tests/pipelines/small_die.ron");
    // the pipeline states `Auto(safety: 0.2)`: the same value spaced otherwise is its own
    let (code, out, err) = sinterdem(&[
        "bench",
        file.to_str().unwrap(),
        "--vary",
        "integrator.time_step=Auto(safety:0.2);Auto(safety: 0.3)",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let row = |value: &str| {
        out.lines()
            .find(|l| l.starts_with(value))
            .map(str::to_owned)
    };
    assert!(row("Auto(safety:0.2) *").is_some(), "{out}");
    assert!(
        row("Auto(safety: 0.3) ").is_some_and(|l| !l.contains('*')),
        "{out}"
    );
    assert!(
        out.contains("* the pipeline's own integrator.time_step"),
        "{out}"
    );
    let csv = std::fs::read_to_string(dir.join("small_die_bench.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    // columns after the quoted value: wall, particle-steps, density, axial, radial errors
    let number = |r: &[&str], k: usize| r[k].parse::<f64>().unwrap();
    let (reference, coarse) = (&rows[0], &rows[1]);
    assert!(
        number(reference, 3) > number(coarse, 3),
        "the smaller safety takes more steps"
    );
    assert_eq!([4, 5, 6].map(|k| number(reference, k)), [0.0; 3]);
    for k in 4..=6 {
        let e = number(coarse, k);
        assert!(e > 0.0 && e < 1.0, "error column {k}: {e}");
    }
    #[cfg(feature = "plots")]
    assert!(
        std::fs::metadata(dir.join("small_die_bench.png"))
            .unwrap()
            .len()
            > 10_000
    );
}
