//! A plugin from outside the `sinterdem` crate: each live record tick it measures the mean neck
//! radius of the particle contacts and adds it to the sample as the column `mean_neck_radius`
//! (m), which the CSV recorder writes after its own columns. See [`MeanNeckRadiusPlugin`].
//!
//! It uses only the public extension points: the [`Record`] schedule's
//! [`RecordSet::Measure`] set (after the contacts are mirrored as [`Contact`] entities), the
//! [`live_sample`] run condition and [`Sample::extra`].
//!
//! ```no_run
//! use sinterdem::{Simulation, load_pipeline};
//! let loaded = load_pipeline("pipelines/nial_hot_pressing.ron".as_ref(), &[]).unwrap();
//! let mut sim = Simulation::new(&loaded).unwrap();
//! sinterdem::run::add_recorders(&mut sim, "recordings".as_ref()).unwrap();
//! sim.add_plugins(sinterdem_necks::MeanNeckRadiusPlugin);
//! sim.run(&mut ()).unwrap();
//! ```

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use sinterdem::contact::entities::Contact;
use sinterdem::measure::Sample;
use sinterdem::record::{Record, RecordSet, live_sample};

/// The column's name.
pub const COLUMN: &str = "mean_neck_radius";

/// Adds [`mean_neck_radius`] to every live record tick.
pub struct MeanNeckRadiusPlugin;

impl Plugin for MeanNeckRadiusPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            Record,
            mean_neck_radius
                .run_if(live_sample)
                .in_set(RecordSet::Measure),
        );
    }
}

/// The mean of [`Contact::neck_radius`] over the contacts (0 without contacts), m, as the
/// sample's `mean_neck_radius` column.
pub fn mean_neck_radius(contacts: Query<&Contact>, mut sample: ResMut<Sample>) {
    let (sum, n) = contacts
        .iter()
        .fold((0.0, 0usize), |(s, n), c| (s + c.neck_radius, n + 1));
    let mean = if n > 0 { sum / n as f64 } else { 0.0 };
    sample.extra.push((COLUMN.to_string(), mean));
}
