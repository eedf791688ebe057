//! Rerun (`.rrd`) recordings of sinterdem runs (the `sinterdem` repository's `docs/model.md`, Recordings), for the Rerun viewer 0.36.
//!
//! Timelines `process_time` (seconds) and `step`; no wall-clock time anywhere, and every row
//! and chunk id from a counter, so the same run gives the same bytes: the file is written with
//! the SDK's own encoder (`re_log_encoding`), not through a `RecordingStream`, whose batcher
//! flushes on a timer and which stamps the store and its rows with the wall clock. The footer
//! (the chunk index the viewer loads lazily from) is built here with the SDK's manifest builder,
//! its schema's columns in name order (the SDK's own footer lists them in hash-map order). Rows are
//! batched per entity into chunks of [`ROWS_PER_CHUNK`] (and what is left at [`RerunRecorder::finish`]).
//! Entities:
//!
//! | entity | archetype | content |
//! |---|---|---|
//! | `specimen` | Transform3D (static) | a scale of 10⁶: the scene is drawn in µm |
//! | `specimen/particles` | Points3D | centres (m), radii (m), colour by particle mean stress |
//! | `specimen/die` | Cylinders3D | the die wall, wireframe, until an ejection clears it |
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

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use rerun::external::re_build_info::CrateVersion;
use rerun::external::re_log_encoding::{
    Encoder, EncodingOptions, MessageHeader, RawRrdManifest, RrdFooter, RrdManifestBuilder,
    StreamHeader, ToTransport,
};
use rerun::external::re_log_types::external::re_tuid::Tuid;
use rerun::external::re_log_types::{
    EntityPath, SetStoreInfo, StoreId, StoreInfo, StoreKind, StoreSource, TimeCell, TimePoint,
};
use rerun::log::{Chunk, ChunkId, LogMsg, RowId};

/// Errors of the recorder.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// Rows of one entity gathered into a chunk before it is written.
pub const ROWS_PER_CHUNK: usize = 256;

/// The time part of every id (a fixed instant; the counter orders them).
const ID_NANOS: u64 = 1;

/// The queued rows of one entity: its path and each row's id, time and components.
type Pending = (
    EntityPath,
    Vec<(RowId, TimePoint, Vec<rerun::SerializedComponentBatch>)>,
);

/// An open Rerun recording.
pub struct RerunRecorder {
    encoder: Encoder<BufWriter<File>>,
    /// Bytes written so far (the encoder counts them too, privately).
    written: u64,
    /// The footer's index of the chunks written.
    manifest: RrdManifestBuilder,
    store: StoreId,
    /// The counter of row and chunk ids.
    next_id: u64,
    /// The time of what is logged next.
    time: TimePoint,
    /// Rows not yet written, by entity path and whether static (a B-tree: written in the same
    /// order every run).
    pending: BTreeMap<(String, bool), Pending>,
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
    /// Create the file `path` of the recording `name` with the recording id `id` under the
    /// application id `application` (a blueprint of that id lays it out); `reference_stress`
    /// (Pa) scales the particle colours; a die of `die_radius` (m) is drawn if given.
    pub fn create(
        path: &Path,
        application: &str,
        name: &str,
        id: &str,
        reference_stress: f64,
        die_radius: Option<f64>,
    ) -> Result<Self, Error> {
        let app = rerun::ApplicationId::try_from(application.to_string())
            .map_err(|e| format!("application id: {e:?}"))?;
        let store = StoreId::new(StoreKind::Recording, app, id.to_string());
        let file = BufWriter::new(File::create(path)?);
        let mut encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            file,
        )?;
        // the footer is written by `finish`, in a fixed order
        encoder.do_not_emit_footer();
        let mut written = StreamHeader::ENCODED_SIZE_BYTES as u64;
        let info = StoreInfo::new(
            store.clone(),
            StoreSource::Other(format!("sinterdem {}", env!("CARGO_PKG_VERSION"))),
        );
        written += encoder.append(&LogMsg::SetStoreInfo(SetStoreInfo {
            row_id: Tuid::from_nanos_and_inc(ID_NANOS, 0),
            info,
        }))?;
        let mut rec = RerunRecorder {
            encoder,
            written,
            manifest: RrdManifestBuilder::default(),
            store,
            next_id: 1,
            time: TimePoint::default(),
            pending: BTreeMap::new(),
            reference_stress: reference_stress.max(1.0),
            die_radius,
        };
        // the recording's name, as the SDK's builder sends it (without a start time)
        rec.log_at(
            EntityPath::properties(),
            true,
            &rerun::RecordingInfo::new().with_name(name),
        )?;
        // the specimen drawn in micrometres (its data stays in metres): a scene some 200 µm
        // across is then of the size the viewer's camera and clipping planes expect
        rec.log_at(
            "specimen".into(),
            true,
            &rerun::Transform3D::from_scale(1.0e6_f32),
        )?;
        Ok(rec)
    }

    fn id(&mut self) -> Tuid {
        self.next_id += 1;
        Tuid::from_nanos_and_inc(ID_NANOS, self.next_id)
    }

    /// Queue one row of `archetype` at `path`, static or at the current time; an entity's
    /// rows are written as a chunk when it has [`ROWS_PER_CHUNK`] of them.
    fn log_at(
        &mut self,
        path: EntityPath,
        is_static: bool,
        archetype: &dyn rerun::AsComponents,
    ) -> Result<(), Error> {
        let row = RowId::from_tuid(self.id());
        let time = if is_static {
            TimePoint::default()
        } else {
            self.time.clone()
        };
        let key = (path.to_string(), is_static);
        let (_, rows) = self
            .pending
            .entry(key.clone())
            .or_insert_with(|| (path, Vec::new()));
        rows.push((row, time, archetype.as_serialized_batches()));
        if rows.len() >= ROWS_PER_CHUNK {
            self.write_chunk(&key)?;
        }
        Ok(())
    }

    fn write_chunk(&mut self, key: &(String, bool)) -> Result<(), Error> {
        let Some((path, rows)) = self.pending.remove(key) else {
            return Ok(());
        };
        let id = ChunkId::from_tuid(self.id());
        let mut builder = Chunk::builder_with_id(id, path);
        for (row, time, batches) in rows {
            builder = builder.with_serialized_batches(row, time, batches);
        }
        let chunk = builder.build()?;
        let msg = LogMsg::ArrowMsg(self.store.clone(), chunk.to_arrow_msg()?);
        // what the encoder's own footer would index: the message's span without its header
        // and its uncompressed size
        let uncompressed = msg
            .to_transport(EncodingOptions::PROTOBUF_COMPRESSED.compression)?
            .byte_size_uncompressed();
        let n = self.encoder.append(&msg)?;
        let header = MessageHeader::ENCODED_SIZE_BYTES as u64;
        let span = re_span::Span::from_start_len(self.written + header, n - header);
        self.written += n;
        self.manifest
            .append(&chunk.to_chunk_batch()?, span, uncompressed)?;
        Ok(())
    }

    fn log(&mut self, path: &str, archetype: &dyn rerun::AsComponents) -> Result<(), Error> {
        self.log_at(EntityPath::parse_forgiving(path), false, archetype)
    }

    /// Set both timelines for what follows.
    pub fn set_time(&mut self, step: u64, time: f64) {
        let nanos = std::time::Duration::try_from_secs_f64(time)
            .map_or(0, |d| d.as_nanos().min(i64::MAX as u128) as i64);
        self.time = TimePoint::default()
            .with_index(
                "step",
                TimeCell::from_sequence(step.min(i64::MAX as u64) as i64),
            )
            .with_index("process_time", TimeCell::from_duration_nanos(nanos));
    }

    /// The die wall from z = 0 to `height` (m), from now on (until [`Self::remove_die`]).
    pub fn die(&mut self, height: f64) -> Result<(), Error> {
        let Some(r) = self.die_radius else {
            return Ok(());
        };
        self.log_at(
            "specimen/die".into(),
            false,
            &rerun::Cylinders3D::from_lengths_and_radii([height as f32], [r as f32])
                .with_centers([[0.0, 0.0, (height / 2.0) as f32]])
                .with_fill_mode(rerun::components::FillMode::MajorWireframe),
        )
    }

    /// The die wall and the top punch are gone from now on (an ejection).
    pub fn remove_die(&mut self) -> Result<(), Error> {
        self.log("specimen/die", &rerun::Clear::flat())?;
        self.log("specimen/punch", &rerun::Clear::flat())
    }

    /// The top punch at height `z` (m).
    pub fn punch(&mut self, z: f64) -> Result<(), Error> {
        let Some(r) = self.die_radius else {
            return Ok(());
        };
        let thickness = 0.02 * r;
        self.log(
            "specimen/punch",
            &rerun::Cylinders3D::from_lengths_and_radii([thickness as f32], [r as f32])
                .with_centers([[0.0, 0.0, (z + thickness / 2.0) as f32]]),
        )
    }

    /// One scalar of the process series at `path`.
    pub fn scalar(&mut self, path: &str, value: f64) -> Result<(), Error> {
        self.log(path, &rerun::Scalars::single(value))
    }

    /// The specimen stress tensor (row-major, Pa) at `stress/tensor`.
    pub fn tensor(&mut self, stress: [f64; 9]) -> Result<(), Error> {
        let data = rerun::TensorData::new(
            vec![3u64, 3],
            rerun::TensorBuffer::F64(stress.to_vec().into()),
        );
        self.log("stress/tensor", &rerun::Tensor::new(data))
    }

    /// A phase change as a text log entry.
    pub fn phase(&mut self, text: &str) -> Result<(), Error> {
        self.log(
            "phase",
            &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::INFO),
        )
    }

    /// The particles: centres and radii (m), mean stresses (Pa).
    pub fn particles(
        &mut self,
        positions: &[[f64; 3]],
        radii: &[f64],
        mean_stress: &[f64],
        material: &[u16],
    ) -> Result<(), Error> {
        let pts = positions
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]);
        let reference = self.reference_stress;
        let colours = mean_stress.iter().map(|&s| {
            let c = stress_colour(s, reference);
            rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
        });
        self.log(
            "specimen/particles",
            &rerun::Points3D::new(pts)
                .with_radii(radii.iter().map(|&r| r as f32))
                .with_colors(colours)
                // the material id as the class (the viewer's selection panel shows it)
                .with_class_ids(material.iter().copied()),
        )
    }

    /// Write every queued row as chunks (in the entities' order).
    fn write_pending(&mut self) -> Result<(), Error> {
        let keys: Vec<(String, bool)> = self.pending.keys().cloned().collect();
        for key in &keys {
            self.write_chunk(key)?;
        }
        Ok(())
    }

    /// Write what is queued, the end-of-stream marker and the footer, and close the file.
    pub fn finish(mut self) -> Result<(), Error> {
        self.write_pending()?;
        let mut manifest = std::mem::take(&mut self.manifest).build(self.store.clone())?;
        let mut fields = manifest.sorbet_schema.fields().to_vec();
        fields.sort_by(|a, b| a.name().cmp(b.name()));
        manifest.sorbet_schema = rerun::external::arrow::datatypes::Schema::new_with_metadata(
            fields,
            manifest.sorbet_schema.metadata().clone(),
        );
        manifest.sorbet_schema_sha256 =
            RawRrdManifest::compute_sorbet_schema_sha256(&manifest.sorbet_schema)?;
        let footer = RrdFooter {
            manifests: [(self.store.clone(), manifest)].into_iter().collect(),
        };
        // SAFETY: not a memory-safety contract: the SDK marks a footer of one's own as unsafe
        // because a wrong one makes the file unreadable. This one is the SDK's builder's, fed
        // every chunk with the span and size its encoder's own footer records, its schema's
        // columns reordered (the viewer looks them up by name; `rerun rrd verify` checks it)
        unsafe { self.encoder.finish_with_custom_footer(&footer)? };
        use std::io::Write;
        self.encoder.into_inner()?.flush()?;
        Ok(())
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
