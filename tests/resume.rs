//! Checkpoint and resume: a run stopped anywhere and resumed from its checkpoint records exactly
//! what the uninterrupted run records, bit for bit.

use sinterdem::config::load_pipeline;
use sinterdem::run::{RunOptions, run_pipeline, run_pipeline_partial};
use sinterdem::sim::{Progress, RunSummary};
mod common;

use common::Scratch;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

fn pipeline(file: &str) -> PathBuf {
    common::project("tests/pipelines").join(file)
}

fn scratch(tag: &str) -> Scratch {
    Scratch::new(&format!("resume-{tag}"))
}

/// Raises SIGINT's flag once the run is `after` progress steps into phase `phase`.
struct StopIn {
    flag: Arc<AtomicUsize>,
    phase: &'static str,
    after: u64,
    first: Option<u64>,
}

impl Progress for StopIn {
    fn update(
        &mut self,
        phase: sinterdem::phases::ProcessPhase,
        _time: f64,
        done: u64,
        _total: u64,
    ) {
        if phase.name() == self.phase {
            let first = *self.first.get_or_insert(done);
            if done >= first + self.after {
                self.flag.store(2, Ordering::Relaxed);
            }
        }
    }
}

/// Run `file` with `overrides` into `out`, from `resume` if given.
fn run_with(
    file: &str,
    overrides: &[&str],
    out: &Path,
    resume: Option<PathBuf>,
) -> Result<RunSummary, sinterdem::Error> {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = load_pipeline(&pipeline(file), &o)?;
    let opts = RunOptions {
        out_dir: out.to_path_buf(),
        quiet: true,
        resume,
        ..Default::default()
    };
    run_pipeline(&loaded, &opts, &mut ())
}

fn uninterrupted(file: &str, tag: &str) -> (RunSummary, Scratch) {
    let out = scratch(tag);
    (run_with(file, &[], &out, None).unwrap(), out)
}

/// Stop `file` in `phase`, then resume it; returns the resumed summary and output directory.
fn stopped_and_resumed(
    file: &str,
    phase: &'static str,
    after: u64,
    tag: &str,
) -> (RunSummary, Scratch) {
    let loaded = load_pipeline(&pipeline(file), &[]).unwrap();
    let first = scratch(&format!("{tag}-first"));
    let flag = Arc::new(AtomicUsize::new(0));
    let mut stop = StopIn {
        flag: flag.clone(),
        phase,
        after,
        first: None,
    };
    let opts = RunOptions {
        out_dir: first.to_path_buf(),
        quiet: true,
        ..Default::default()
    };
    let (_, err) = run_pipeline_partial(&loaded, &opts, Some(flag), &mut stop);
    let err = err.expect("the run was interrupted").to_string();
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    assert!(err.contains("--resume"), "{err}");
    let checkpoint = first.join(format!("{}.checkpoint", loaded.pipeline.name));
    assert!(checkpoint.is_file(), "the interrupt wrote a checkpoint");
    let second = scratch(&format!("{tag}-second"));
    let opts = RunOptions {
        out_dir: second.to_path_buf(),
        quiet: true,
        resume: Some(checkpoint),
        ..Default::default()
    };
    (run_pipeline(&loaded, &opts, &mut ()).unwrap(), second)
}

fn assert_same_run(a: &RunSummary, b: &RunSummary) {
    assert_eq!(a.samples.len(), b.samples.len());
    for (x, y) in a.samples.iter().zip(&b.samples) {
        // bitwise: every number of every sample
        assert_eq!(
            format!("{x:?}"),
            format!("{y:?}"),
            "sample at step {}",
            x.step
        );
    }
    let names = |s: &RunSummary| {
        s.phases
            .iter()
            .map(|p| (p.name, p.steps))
            .collect::<Vec<_>>()
    };
    assert_eq!(names(a), names(b));
}

#[test]
fn a_run_resumed_in_the_sintering_hold_records_the_same_process_bit_for_bit() {
    let (full, full_out) = uninterrupted("small_hot_press.ron", "sinter-full");
    let (resumed, out) = stopped_and_resumed("small_hot_press.ron", "sintering", 3000, "sinter");
    assert_same_run(&full, &resumed);
    let csv = |d: &Path| std::fs::read(d.join("small_hot_press.csv")).unwrap();
    assert_eq!(
        csv(&full_out),
        csv(&out),
        "the CSV recordings are identical"
    );
}

#[test]
fn a_run_resumed_during_the_fill_records_the_same_process_bit_for_bit() {
    let (full, _) = uninterrupted("small_die.ron", "fill-full");
    let (resumed, _) = stopped_and_resumed("small_die.ron", "filling", 4000, "fill");
    assert_same_run(&full, &resumed);
}

#[test]
fn a_periodic_checkpoint_resumes_to_the_same_end() {
    let out = scratch("periodic");
    let every = ["record.checkpoint_every=Steps(5000)"];
    let full = run_with("small_die.ron", &every, &out, None).unwrap();
    let checkpoint = out.join("small_die.checkpoint");
    let ck = sinterdem::checkpoint::read(&checkpoint).unwrap();
    let total: u64 = full.phases.iter().map(|p| p.steps).sum();
    assert!(
        ck.process.step > total - 5000 - sinterdem::sim::SAFE_POINT_EVERY,
        "the last checkpoint is recent: step {} of {total}",
        ck.process.step
    );
    let again = run_with(
        "small_die.ron",
        &every,
        &scratch("periodic-again"),
        Some(checkpoint),
    );
    assert_same_run(&full, &again.unwrap());
}

#[test]
fn a_checkpoint_of_another_pipeline_is_refused() {
    let out = scratch("other");
    run_with(
        "small_die.ron",
        &["record.checkpoint_every=Steps(20000)"],
        &out,
        None,
    )
    .unwrap();
    let checkpoint = out.join("small_die.checkpoint");
    let err = run_with(
        "small_die.ron",
        &["seed=8"],
        &scratch("other-again"),
        Some(checkpoint),
    )
    .unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert!(err.to_string().contains("another pipeline"), "{err}");
}

#[test]
fn a_file_that_is_not_a_checkpoint_is_refused_with_exit_code_2() {
    let bogus = scratch("bogus");
    let file = bogus.join("x.checkpoint");
    std::fs::write(&file, "Pipeline(name: \"no\")").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sinterdem"))
        .args([
            "run",
            pipeline("small_die.ron").to_str().unwrap(),
            "--quiet",
        ])
        .arg("--out")
        .arg(&bogus)
        .arg("--resume")
        .arg(&file)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("not a sinterdem checkpoint"), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
}
