//! Faults: a run stopped by SIGTERM or SIGINT closes its recordings and exits with 128 + the
//! signal; a killed one (SIGKILL) leaves an MCAP readable up to its last completed chunk.
#![cfg(all(unix, feature = "mcap"))]

mod common;

use common::Scratch;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn start(tag: &str) -> (Child, Scratch) {
    let out = Scratch::new(&format!("fault-{tag}"));
    (spawn_run(&out, &[]), out)
}

/// `sinterdem run` of the small hot press with a sintering hold that never ends, into `out`.
fn spawn_run(out: &Path, extra: &[&std::ffi::OsStr]) -> Child {
    let pipeline = common::project("tests/pipelines/small_hot_press.ron");
    Command::new(env!("CARGO_BIN_EXE_sinterdem"))
        .arg("run")
        .arg(pipeline)
        .args(["--quiet", "--out"])
        .arg(out)
        .args([
            "--set",
            "record.mcap=true",
            "--set",
            "phases.3.duration=1e6",
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for_sintering(out: &Path) {
    // wait until the CSV shows the long sintering phase, so the run is well under way
    for _ in 0..600 {
        if let Ok(csv) = std::fs::read_to_string(out.join("small_hot_press.csv"))
            && csv.contains(",sintering,")
        {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the run never reached sintering");
}

fn signal(child: &Child, sig: &str) {
    let status = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

fn topics(bytes: &[u8]) -> (Vec<String>, bool) {
    let mut out = Vec::new();
    let mut clean = true;
    match mcap::MessageStream::new(bytes) {
        Ok(stream) => {
            for m in stream {
                match m {
                    Ok(m) => out.push(m.channel.topic.clone()),
                    Err(_) => {
                        clean = false;
                        break;
                    }
                }
            }
        }
        Err(_) => clean = false,
    }
    (out, clean)
}

#[test]
fn sigterm_closes_the_recordings_and_exits_143() {
    let (child, out) = start("term");
    wait_for_sintering(&out);
    signal(&child, "-TERM");
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(143), "{stderr}");
    assert!(
        stderr.contains("interrupted by SIGTERM at step"),
        "{stderr}"
    );
    let bytes = std::fs::read(out.join("small_hot_press.mcap")).unwrap();
    let (t, clean) = topics(&bytes);
    assert!(clean, "the closed MCAP reads to its end");
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "the MCAP has its summary section"
    );
    assert!(t.iter().filter(|t| *t == "/phase").count() >= 4);
    let csv = std::fs::read_to_string(out.join("small_hot_press.csv")).unwrap();
    assert!(csv.lines().count() > 10);
}

#[test]
fn sigint_exits_130_leaving_a_checkpoint_that_resumes_the_run() {
    let (child, out) = start("int");
    wait_for_sintering(&out);
    signal(&child, "-INT");
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("checkpoint written"), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let checkpoint = out.join("small_hot_press.checkpoint");
    assert!(checkpoint.is_file());
    let rows = |dir: &Path| {
        std::fs::read_to_string(dir.join("small_hot_press.csv"))
            .map(|s| s.lines().count())
            .unwrap_or(0)
    };
    let stopped_at = rows(&out);
    // the resumed run starts with the samples before the checkpoint and goes on
    let again = out.join("resumed");
    let child = spawn_run(&again, &["--resume".as_ref(), checkpoint.as_os_str()]);
    let mut went_on = false;
    for _ in 0..600 {
        if rows(&again) > stopped_at + 5 {
            went_on = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    signal(&child, "-TERM");
    let result = child.wait_with_output().unwrap();
    assert!(went_on, "{}", String::from_utf8_lossy(&result.stderr));
    assert_eq!(result.status.code(), Some(143));
}

#[test]
fn a_killed_run_leaves_an_mcap_readable_up_to_its_last_chunk() {
    let (mut child, out) = start("kill");
    wait_for_sintering(&out);
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, "-KILL");
    let _ = child.wait();
    let bytes = std::fs::read(out.join("small_hot_press.mcap")).unwrap();
    let (t, _) = topics(&bytes);
    // every phase before sintering closed a chunk: its messages are readable
    let phases = t.iter().filter(|t| *t == "/phase").count();
    assert!(
        phases >= 3,
        "phases readable: {phases} ({} messages)",
        t.len()
    );
    assert!(t.iter().any(|t| t == "/process"));
}
