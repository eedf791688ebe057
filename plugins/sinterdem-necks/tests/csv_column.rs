//! The plugin adds its column to the CSV without any change to `sinterdem` itself, and the
//! column holds the mean neck radius of the contacts the sample counts.

use sinterdem::Simulation;
use sinterdem::contact::entities::Contact;
use std::path::PathBuf;

fn small_hot_press() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/pipelines/small_hot_press.ron")
}

#[test]
fn the_csv_gains_a_mean_neck_radius_column_that_grows_while_sintering() {
    let out = std::env::temp_dir().join(format!("sinterdem-necks-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let overrides = [
        "record.plots=false".to_string(),
        "record.checkpoint_every=None".to_string(),
    ];
    let loaded = sinterdem::load_pipeline(&small_hot_press(), &overrides).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    sinterdem::run::add_recorders(&mut sim, &out).unwrap();
    sim.add_plugins(sinterdem_necks::MeanNeckRadiusPlugin);
    let summary = sim.run(&mut ()).unwrap();

    let text = std::fs::read_to_string(out.join("small_hot_press.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&sinterdem_necks::COLUMN), "{header:?}");
    let col = header.len() - 1;
    let phase = header.iter().position(|h| *h == "phase").unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), summary.samples.len());
    let necks = |name: &str| -> Vec<f64> {
        rows.iter()
            .filter(|r| r[phase] == name)
            .map(|r| r[col].parse().unwrap())
            .collect()
    };
    // necks grow under the sintering law: the hold ends with larger necks than it starts with
    let hold = necks("sintering");
    assert!(hold.len() > 2, "{hold:?}");
    assert!(hold[hold.len() - 1] > hold[0], "{hold:?}");
    for (row, s) in rows.iter().zip(&summary.samples) {
        let v: f64 = row[col].parse().unwrap();
        assert!(v > 0.0 && v < 10e-6, "{v}");
        assert_eq!(s.extra, vec![(sinterdem_necks::COLUMN.to_string(), v)]);
    }
    // the last sample's column is the mean over the contacts the ECS holds now, which are the
    // contacts the sample counted
    let world = sim.app.world_mut();
    let necks: Vec<f64> = world
        .query::<&Contact>()
        .iter(world)
        .map(|c| c.neck_radius)
        .collect();
    let last = summary.samples.last().unwrap();
    assert_eq!(necks.len(), last.contacts);
    let mean = necks.iter().sum::<f64>() / necks.len() as f64;
    assert_eq!(mean, last.extra[0].1);
    let _ = std::fs::remove_dir_all(&out);
}
