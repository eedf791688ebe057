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

/// Raises the interrupt flag once the run is `after` progress steps into the sintering hold.
struct StopInHold {
    flag: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    after: u64,
    first: Option<u64>,
}

impl sinterdem::sim::Progress for StopInHold {
    fn update(&mut self, phase: sinterdem::phases::ProcessPhase, _: f64, done: u64, _: u64) {
        if phase == sinterdem::phases::ProcessPhase::Sintering {
            let first = *self.first.get_or_insert(done);
            if done >= first + self.after {
                self.flag.store(2, std::sync::atomic::Ordering::Relaxed);
            }
        }
    }
}

/// The small hot press with the plugin into `out`, from `resume` if given, stopped in the
/// hold if `stop` is.
fn hot_press_with_necks(
    out: &std::path::Path,
    resume: Option<&std::path::Path>,
    stop: Option<&mut StopInHold>,
) -> Result<sinterdem::sim::RunSummary, sinterdem::Error> {
    let overrides = ["record.plots=false".to_string()];
    let loaded = sinterdem::load_pipeline(&small_hot_press(), &overrides).unwrap();
    let mut sim = Simulation::new(&loaded).unwrap();
    if let Some(ck) = resume {
        let checkpoint = sinterdem::checkpoint::read(ck).unwrap();
        sim.restore(checkpoint, ck).unwrap();
    }
    sinterdem::run::add_recorders(&mut sim, out).unwrap();
    sim.add_plugins(sinterdem_necks::MeanNeckRadiusPlugin);
    sim.checkpoint_path = Some(out.join("small_hot_press.checkpoint"));
    match stop {
        Some(s) => {
            sim.interrupt = Some(s.flag.clone());
            sim.run(s)
        }
        None => sim.run(&mut ()),
    }
}

#[test]
fn a_resumed_run_writes_the_plugins_column_as_the_uninterrupted_run_does() {
    let dir = |tag: &str| {
        let d = std::env::temp_dir().join(format!("sinterdem-necks-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    let (full, first, second) = (dir("full"), dir("first"), dir("second"));
    hot_press_with_necks(&full, None, None).unwrap();
    let mut stop = StopInHold {
        flag: Default::default(),
        after: 3000,
        first: None,
    };
    let stopped = hot_press_with_necks(&first, None, Some(&mut stop));
    assert!(matches!(stopped, Err(sinterdem::Error::Interrupted { .. })));
    let ck = first.join("small_hot_press.checkpoint");
    hot_press_with_necks(&second, Some(&ck), None).unwrap();
    let csv = |d: &std::path::Path| std::fs::read_to_string(d.join("small_hot_press.csv")).unwrap();
    // the samples before the checkpoint come back with their column from the checkpoint
    assert_eq!(csv(&full), csv(&second));
    for d in [full, first, second] {
        let _ = std::fs::remove_dir_all(d);
    }
}
