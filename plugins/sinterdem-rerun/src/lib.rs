//! Rerun (`.rrd`) recordings of sinterdem runs (the `sinterdem` repository's `docs/model.md`, Recordings), for the Rerun viewer 0.36.
//!
//! Timelines `process_time` (seconds) and `step`; wall-clock `log_time` is disabled so the same
//! run gives the same recording. Entities:
//!
//! | entity | archetype | content |
//! |---|---|---|
//! | `specimen` | Transform3D (static) | a scale of 10⁶: the scene is drawn in µm |
//! | `specimen/particles` | Points3D | centres (m), radii (m), colour by particle mean stress |
//! | `specimen/die` | Cylinders3D (static) | the die wall, wireframe |
//! | `specimen/punch` | Cylinders3D | the top punch at its current height |
//! | `process/temperature`, `process/pressure`, `process/relative_density`, `process/contacts`, … | Scalars | the `/process` series |
//! | `stress/axial`, `stress/radial`, `stress/principal/{1,2,3}` | Scalars | Pa, tension positive |
//! | `stress/tensor` | Tensor 3×3 | the specimen stress (eq. 25) |
//! | `phase` | TextLog | one entry per phase start |
//!
//! Colour scale of the particles: the mean stress `σ_m = tr σ_p / 3` over a reference stress
//! `σ_ref` (the pipeline's largest applied pressure): `t = clamp(−σ_m / (2 σ_ref), 0, 1)` runs
//! from dark blue (unloaded) through teal and green to yellow (compression of twice the applied
//! pressure or more); particles in tension are grey.

use std::path::Path;

/// Errors of the recorder.
pub type Error = Box<dyn std::error::Error + Send + Sync>;
use rerun::{RecordingStream, RecordingStreamBuilder};

/// An open Rerun recording.
pub struct RerunRecorder {
    rec: RecordingStream,
    reference_stress: f64,
    die_radius: Option<f64>,
}

/// Colour of a particle with mean stress `sigma` (Pa) on the scale above.
pub fn stress_colour(sigma: f64, reference: f64) -> [u8; 4] {
    if sigma > 0.0 {
        return [150, 150, 150, 255];
    }
    let t = (-sigma / (2.0 * reference)).clamp(0.0, 1.0);
    // viridis at 0, 1/3, 2/3, 1
    const STOPS: [[f64; 3]; 4] = [
        [68.0, 1.0, 84.0],
        [49.0, 104.0, 142.0],
        [53.0, 183.0, 121.0],
        [253.0, 231.0, 37.0],
    ];
    let x = t * 3.0;
    let k = (x.floor() as usize).min(2);
    let f = x - k as f64;
    let mut c = [0u8; 4];
    for i in 0..3 {
        c[i] = (STOPS[k][i] + (STOPS[k + 1][i] - STOPS[k][i]) * f).round() as u8;
    }
    c[3] = 255;
    c
}

impl RerunRecorder {
    /// Create the file `path` of the recording `name` under the application id `application`
    /// (a blueprint of that id lays it out); `reference_stress` (Pa) scales the particle
    /// colours; a die of `die_radius` (m) is drawn if given.
    pub fn create(
        path: &Path,
        application: &str,
        name: &str,
        reference_stress: f64,
        die_radius: Option<f64>,
    ) -> Result<Self, Error> {
        let app = rerun::ApplicationId::try_from(application.to_string())
            .map_err(|e| format!("application id: {e:?}"))?;
        let rec = RecordingStreamBuilder::new(app)
            .recording_name(name)
            .save(path)?;
        rec.set_log_time_enabled(false);
        // the specimen drawn in micrometres (its data stays in metres): a scene some 200 µm
        // across is then of the size the viewer's camera and clipping planes expect
        rec.log_static("specimen", &rerun::Transform3D::from_scale(1.0e6_f32))?;
        Ok(RerunRecorder {
            rec,
            reference_stress: reference_stress.max(1.0),
            die_radius,
        })
    }

    /// Set both timelines for what follows.
    pub fn set_time(&self, step: u64, time: f64) {
        self.rec.set_time_sequence("step", step as i64);
        self.rec.set_duration_secs("process_time", time);
    }

    /// The die wall, static, from z = 0 to `height` (m).
    pub fn die(&self, height: f64) -> Result<(), Error> {
        let Some(r) = self.die_radius else {
            return Ok(());
        };
        Ok(self.rec.log_static(
            "specimen/die",
            &rerun::Cylinders3D::from_lengths_and_radii([height as f32], [r as f32])
                .with_centers([[0.0, 0.0, (height / 2.0) as f32]])
                .with_fill_mode(rerun::components::FillMode::MajorWireframe),
        )?)
    }

    /// The top punch at height `z` (m).
    pub fn punch(&self, z: f64) -> Result<(), Error> {
        let Some(r) = self.die_radius else {
            return Ok(());
        };
        let thickness = 0.02 * r;
        Ok(self.rec.log(
            "specimen/punch",
            &rerun::Cylinders3D::from_lengths_and_radii([thickness as f32], [r as f32])
                .with_centers([[0.0, 0.0, (z + thickness / 2.0) as f32]]),
        )?)
    }

    /// One scalar of the process series at `path`.
    pub fn scalar(&self, path: &str, value: f64) -> Result<(), Error> {
        Ok(self.rec.log(path, &rerun::Scalars::single(value))?)
    }

    /// The specimen stress tensor (row-major, Pa) at `stress/tensor`.
    pub fn tensor(&self, stress: [f64; 9]) -> Result<(), Error> {
        let data = rerun::TensorData::new(
            vec![3u64, 3],
            rerun::TensorBuffer::F64(stress.to_vec().into()),
        );
        Ok(self.rec.log("stress/tensor", &rerun::Tensor::new(data))?)
    }

    /// A phase change as a text log entry.
    pub fn phase(&self, text: &str) -> Result<(), Error> {
        Ok(self.rec.log(
            "phase",
            &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::INFO),
        )?)
    }

    /// The particles: centres and radii (m), mean stresses (Pa).
    pub fn particles(
        &self,
        positions: &[[f64; 3]],
        radii: &[f64],
        mean_stress: &[f64],
        material: &[u16],
    ) -> Result<(), Error> {
        let pts = positions
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]);
        let colours = mean_stress.iter().map(|&s| {
            let c = stress_colour(s, self.reference_stress);
            rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
        });
        Ok(self.rec.log(
            "specimen/particles",
            &rerun::Points3D::new(pts)
                .with_radii(radii.iter().map(|&r| r as f32))
                .with_colors(colours)
                // the material id as the class (the viewer's selection panel shows it)
                .with_class_ids(material.iter().copied()),
        )?)
    }

    /// Flush everything written so far to the file.
    pub fn flush(&self) -> Result<(), Error> {
        Ok(self.rec.flush_blocking()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_scale_runs_from_dark_blue_to_yellow_and_greys_tension() {
        assert_eq!(stress_colour(0.0, 1e6), [68, 1, 84, 255]);
        assert_eq!(stress_colour(-2e6, 1e6), [253, 231, 37, 255]);
        assert_eq!(stress_colour(-10e6, 1e6), [253, 231, 37, 255]);
        assert_eq!(stress_colour(1e5, 1e6), [150, 150, 150, 255]);
    }
}
