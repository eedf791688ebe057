//! Hostile input: every pipeline under `tests/malformed/` is refused with exit code 2 and a
//! message naming the file, a line and column, and (where the first line says which) the field.
//! No input may make the program panic.

mod common;

use std::process::Command;

#[test]
fn every_malformed_pipeline_exits_2_naming_file_line_column_and_field() {
    let dir = common::project("tests/malformed");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 30,
        "only {} malformed pipelines",
        files.len()
    );
    let mut failures = Vec::new();
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        let first = String::from_utf8_lossy(&bytes)
            .lines()
            .next()
            .unwrap_or("")
            .to_string();
        let expect = first
            .strip_prefix("// expect field:")
            .map(|s| s.trim().to_string())
            .unwrap_or_default();
        let out = Command::new(env!("CARGO_BIN_EXE_sinterdem"))
            .arg("check")
            .arg(f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let name = f.file_name().unwrap().to_string_lossy();
        let located = err.lines().any(|l| {
            // "error: PATH:LINE:COL: …" with LINE ≥ 1, PATH the pipeline or its packing file
            let Some(rest) = l.strip_prefix("error: ") else {
                return false;
            };
            let mut parts = rest.split(':');
            let path = parts.next().unwrap_or("");
            let line: usize = parts
                .next()
                .and_then(|x| x.trim().parse().ok())
                .unwrap_or(0);
            let col: usize = parts
                .next()
                .and_then(|x| x.trim().parse().ok())
                .unwrap_or(0);
            (path.ends_with(&*name) || path.ends_with(".csv")) && line >= 1 && col >= 1
        });
        if out.status.code() != Some(2)
            || !located
            || (!expect.is_empty() && !err.contains(&expect))
            || err.contains("panicked")
        {
            failures.push(format!(
                "{name}: exit {:?}, expected field {expect:?}: {err}",
                out.status.code()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} malformed pipelines were not refused as documented:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
