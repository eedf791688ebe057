//! Tests on recorded outputs, the user's own workflow: run a short pipeline, read the MCAP back
//! with the mcap crate and check the physics; compare the `/process` series with the golden
//! file `tests/golden/small_die_process.csv`. The golden file pins the exact numerics: a change
//! that alters round-off (a reordered sum, a different but equivalent formula) changes a granular
//! trajectory, so such a change must re-bless it deliberately with
//! `SINTERDEM_BLESS=1 cargo test --release --test recordings` and say so in its commit.
#![cfg(feature = "mcap")]

mod common;
use std::path::Path;

fn run_small_die(tag: &str) -> common::Scratch {
    common::run_into(
        &format!("rec-{tag}"),
        "small_die.ron",
        &["record.mcap=true", "record.rerun=false"],
    )
}

fn messages(path: &Path) -> Vec<(String, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.data.to_vec())
        })
        .collect()
}

#[test]
fn mcap_recording_holds_phases_in_order_and_the_physics_of_the_run() {
    let out = run_small_die("physics");
    let msgs = messages(&out.join("small_die.mcap"));
    let json = |d: &[u8]| serde_json::from_slice::<serde_json::Value>(d).unwrap();
    let phases: Vec<String> = msgs
        .iter()
        .filter(|m| m.0 == "/phase")
        .map(|m| json(&m.1)["name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(phases, ["filling", "compaction", "compaction", "unloading"]);
    let process: Vec<serde_json::Value> = msgs
        .iter()
        .filter(|m| m.0 == "/process")
        .map(|m| json(&m.1))
        .collect();
    let loading: Vec<&serde_json::Value> = process
        .iter()
        .filter(|p| p["phase"] == "compaction" && p["time"].as_f64().unwrap() <= 20.0 + 1e-9)
        .collect();
    let first = loading.first().unwrap()["relative_density"]
        .as_f64()
        .unwrap();
    let last = loading.last().unwrap()["relative_density"]
        .as_f64()
        .unwrap();
    assert!(
        last > first + 0.005,
        "density should rise under load: {first} → {last}"
    );
    let hold_end = process
        .iter()
        .rfind(|p| p["phase"] == "compaction")
        .unwrap();
    let stress_zz = hold_end["stress"][8].as_f64().unwrap();
    assert!(
        (-stress_zz / 30e6 - 1.0).abs() < 0.01,
        "σ_zz {stress_zz} at the hold"
    );
    let p = hold_end["principal_stress"].as_array().unwrap();
    assert!(p[0].as_f64() <= p[1].as_f64() && p[1].as_f64() <= p[2].as_f64());
    // particles: a point cloud with one point per particle
    let cloud = msgs.iter().find(|m| m.0 == "/particles").unwrap();
    // CDR: encapsulation (4), stamp (8), frame_id "specimen" (4 + 9, padded to 4), height (4)
    let width = u32::from_le_bytes(cloud.1[32..36].try_into().unwrap());
    assert_eq!(width, 300);
    // the CSV and the MCAP hold the same samples
    let csv = std::fs::read_to_string(out.join("small_die.csv")).unwrap();
    assert_eq!(csv.lines().count() - 1, process.len());
}

#[test]
fn process_series_matches_the_golden_recording() {
    let out = run_small_die("golden");
    let csv = std::fs::read_to_string(out.join("small_die.csv")).unwrap();
    let golden_path = common::project("tests/golden/small_die_process.csv");
    let columns = [
        "time",
        "step",
        "relative_density",
        "punch_stress",
        "height",
        "stress_zz",
        "stress_radial",
        "coordination",
    ];
    let select = |text: &str| -> Vec<Vec<String>> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let idx: Vec<usize> = columns
            .iter()
            .map(|c| header.iter().position(|h| h == c).unwrap())
            .collect();
        lines
            .map(|l| {
                let cells: Vec<&str> = l.split(',').collect();
                idx.iter().map(|&i| cells[i].to_string()).collect()
            })
            .collect()
    };
    let rows = select(&csv);
    if std::env::var_os("SINTERDEM_BLESS").is_some() {
        let mut text = columns.join(",") + "\n";
        for r in &rows {
            text += &(r.join(",") + "\n");
        }
        std::fs::write(&golden_path, text).unwrap();
    }
    let golden = select(
        &std::fs::read_to_string(&golden_path).expect("golden file (SINTERDEM_BLESS=1 writes it)"),
    );
    assert_eq!(rows.len(), golden.len(), "number of samples");
    for (k, (a, b)) in rows.iter().zip(&golden).enumerate() {
        for (c, (x, y)) in a.iter().zip(b).enumerate() {
            let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
            let scale = y.abs().max(if columns[c] == "height" { 1e-6 } else { 1.0 });
            assert!(
                (x - y).abs() <= 1e-6 * scale,
                "row {k}, {}: {x} vs golden {y}",
                columns[c]
            );
        }
    }
}

/// A measurement plugin of the test's own: twice the relative density, as a column.
struct TwiceDensity;

impl bevy_app::Plugin for TwiceDensity {
    fn build(&self, app: &mut bevy_app::App) {
        use bevy_ecs::prelude::*;
        use sinterdem::record::{Record, RecordSet, live_sample};
        fn twice(mut s: ResMut<sinterdem::measure::Sample>) {
            let v = 2.0 * s.relative_density;
            s.extra.push(("twice_density".into(), v));
        }
        app.add_systems(Record, twice.run_if(live_sample).in_set(RecordSet::Measure));
    }
}

#[test]
fn a_plugins_column_reaches_the_csv_and_the_mcap_process_messages() {
    let out = common::Scratch::new("rec-extra");
    let mut sim = common::test_sim(
        "small_die.ron",
        &[
            "record.mcap=true",
            "record.rerun=false",
            "record.plots=false",
        ],
    );
    sinterdem::run::add_recorders(&mut sim, &out).unwrap();
    sim.add_plugins(TwiceDensity);
    let summary = sim.run(&mut ()).unwrap();
    let json = |d: &[u8]| serde_json::from_slice::<serde_json::Value>(d).unwrap();
    let process: Vec<serde_json::Value> = messages(&out.join("small_die.mcap"))
        .iter()
        .filter(|m| m.0 == "/process")
        .map(|m| json(&m.1))
        .collect();
    assert_eq!(process.len(), summary.samples.len());
    for (m, s) in process.iter().zip(&summary.samples) {
        let v = m["extra"]["twice_density"].as_f64().unwrap();
        // serde_json's reader rounds the last bit its own way (no `float_roundtrip`)
        let x = 2.0 * s.relative_density;
        assert!((v - x).abs() <= 2.0 * f64::EPSILON * x, "{v} against {x}");
        assert_eq!(s.extra, vec![("twice_density".to_string(), x)]);
    }
    let csv = std::fs::read_to_string(out.join("small_die.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"twice_density"));
}

#[test]
fn without_plugins_the_mcap_process_messages_carry_no_extra_object() {
    let out = run_small_die("no-extra");
    let msgs = messages(&out.join("small_die.mcap"));
    let m = msgs.iter().find(|m| m.0 == "/process").unwrap();
    let v = serde_json::from_slice::<serde_json::Value>(&m.1).unwrap();
    assert!(v.get("extra").is_none(), "{v}");
}

#[test]
fn the_mcap_schema_its_messages_and_the_csv_columns_list_the_same_quantities() {
    let out = run_small_die("schema");
    let bytes = std::fs::read(out.join("small_die.mcap")).unwrap();
    let mut schema_keys: Vec<String> = Vec::new();
    let mut message_keys: Vec<String> = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/process" {
            continue;
        }
        if schema_keys.is_empty() {
            let schema = m.channel.schema.as_ref().expect("a schema");
            let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            schema_keys = s["properties"]
                .as_object()
                .unwrap()
                .keys()
                .cloned()
                .collect();
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        message_keys = v.as_object().unwrap().keys().cloned().collect();
    }
    // `extra` is in the messages only when a plugin adds a column
    let optional = ["extra"];
    for k in &message_keys {
        assert!(
            schema_keys.contains(k),
            "the schema leaves out the messages' `{k}`"
        );
    }
    for k in &schema_keys {
        assert!(
            message_keys.contains(k) || optional.contains(&k.as_str()),
            "the messages lack the schema's `{k}`"
        );
    }
    // every fixed CSV column is a message quantity (tensors and triples as arrays)
    let as_message = |c: &str| -> String {
        if c.starts_with("stress_") && c.len() == "stress_xx".len() && c != "stress_axial" {
            "stress".into()
        } else if c.starts_with("principal_") {
            "principal_stress".into()
        } else if c.starts_with("particle_stress_") {
            "particle_stress".into()
        } else {
            c.to_string()
        }
    };
    let mapped: Vec<String> = sinterdem::record::csv::COLUMNS
        .iter()
        .map(|c| as_message(c))
        .collect();
    for m in &mapped {
        assert!(
            message_keys.contains(m),
            "the MCAP messages lack the CSV's `{m}`"
        );
    }
    for k in &message_keys {
        assert!(
            mapped.contains(k) || k == "fields",
            "the CSV has no column for the messages' `{k}`"
        );
    }
}

#[test]
#[cfg(feature = "vtk")]
fn the_paraview_series_has_a_file_for_each_particle_snapshot() {
    let out = common::run_into(
        "rec-vtk",
        "small_die.ron",
        &[
            "record.mcap=true",
            "record.vtk=true",
            "record.particles_every=10.0",
        ],
    );
    let pvd = std::fs::read_to_string(out.join("small_die.pvd")).unwrap();
    let files: Vec<&str> = pvd
        .lines()
        .filter_map(|l| l.split("file=\"").nth(1))
        .map(|f| f.trim_end_matches("\"/>"))
        .collect();
    let snapshots = messages(&out.join("small_die.mcap"))
        .iter()
        .filter(|m| m.0 == "/particles")
        .count();
    assert!(snapshots > 2, "{snapshots} snapshots");
    assert_eq!(files.len(), snapshots);
    for f in files {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(text.contains("NumberOfPoints=\"300\""), "{f}");
        for a in [
            "radius",
            "velocity",
            "angular_velocity",
            "stress",
            "mean_stress",
            "material",
            "contacts",
        ] {
            assert!(text.contains(&format!("Name=\"{a}\"")), "{f} lacks {a}");
        }
    }
}

#[test]
#[cfg(feature = "rerun")]
fn two_runs_of_a_pipeline_write_byte_identical_rerun_recordings() {
    let run = |tag: &str| {
        let out = common::run_into(
            tag,
            "small_die.ron",
            &[
                "record.mcap=false",
                "record.rerun=true",
                "record.particles_every=10.0",
            ],
        );
        std::fs::read(out.join("small_die.rrd")).unwrap()
    };
    let (a, b) = (run("rec-rrd-a"), run("rec-rrd-b"));
    assert!(a.len() > 10_000, "{} bytes", a.len());
    assert!(
        a == b,
        "the recordings differ ({} and {} bytes)",
        a.len(),
        b.len()
    );
}
