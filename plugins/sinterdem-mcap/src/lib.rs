//! MCAP recordings of sinterdem runs (the `sinterdem` repository's `docs/model.md`, Recordings).
//!
//! Topics:
//! * `/process` — JSON (with a JSON schema), one message per `/process` sample;
//! * `/phase` — JSON, one message per phase start;
//! * `/particles` — ROS 2 `sensor_msgs/msg/PointCloud2` in CDR, fields `x, y, z` (m), `radius`
//!   (m) and `mean_stress` (Pa) as float32, so that Foxglove's 3D panel and Rerun's MCAP importer
//!   show the particles as points.
//!
//! The file is chunked (zstd) with a summary section and message indices; every chunk is
//! finished when a phase ends, so a killed run leaves a file readable up to its last chunk.
//! Message times (`log_time`, `publish_time`) are the process time in nanoseconds, so the same
//! run gives the same file.

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

pub use mcap;
pub use mcap::McapError;
pub use serde_json;

/// JSON schema of `/process` messages.
pub const PROCESS_SCHEMA: &str = r#"{
  "title": "sinterdem.Process",
  "type": "object",
  "properties": {
    "time": {"type": "number", "description": "process time, s"},
    "step": {"type": "integer"},
    "phase": {"type": "string"},
    "temperature": {"type": "number", "description": "K"},
    "pressure": {"type": "number", "description": "applied pressure, Pa"},
    "punch_stress": {"type": "number", "description": "punch force / die area, Pa"},
    "height": {"type": "number", "description": "m"},
    "relative_density": {"type": "number"},
    "stress": {"type": "array", "items": {"type": "number"}, "description": "row-major 3x3, Pa, tension positive"},
    "principal_stress": {"type": "array", "items": {"type": "number"}, "description": "ascending, Pa"},
    "coordination": {"type": "number"},
    "contacts": {"type": "integer"},
    "kinetic_energy": {"type": "number", "description": "J, translational, mass-scaled system"},
    "rotational_energy": {"type": "number", "description": "J, mass-scaled system"},
    "stress_axial": {"type": "number"},
    "stress_radial": {"type": "number"},
    "wall_traction": {"type": "number", "description": "die-wall normal force / wall area, Pa"},
    "elastic_energy": {"type": "number", "description": "J"},
    "max_relative_overlap": {"type": "number"},
    "particle_stress": {"type": "array", "items": {"type": "number"}, "description": "diagonal of the eq. 24 average, Pa"},
    "bottom_punch_stress": {"type": "number", "description": "bottom punch (or floor) force / die area, Pa"},
    "stress_asymmetry": {"type": "number", "description": "norm of the antisymmetric part over the norm of the stress"},
    "specimen_height": {"type": "number", "description": "the particles' extent along z, m"},
    "specimen_diameter": {"type": "number", "description": "the particles' extent across the axis, m"},
    "core_density": {"type": "number", "description": "solid fraction of the specimen's core (a coaxial cylinder of 0.6 of its radius and height)"},
    "fields": {"type": "object"},
    "extra": {"type": "object", "additionalProperties": {"type": "number"}, "description": "what plugins measured, by column name (present when some plugin adds a column)"}
  }
}"#;

/// JSON schema of `/phase` messages.
pub const PHASE_SCHEMA: &str = r#"{
  "title": "sinterdem.Phase",
  "type": "object",
  "properties": {
    "name": {"type": "string"},
    "time": {"type": "number", "description": "process time at the phase start, s"},
    "step": {"type": "integer"},
    "index": {"type": "integer"}
  }
}"#;

/// ROS 2 message definition of `sensor_msgs/msg/PointCloud2` with its dependencies.
pub const POINTCLOUD2_SCHEMA: &str = "\
std_msgs/Header header
uint32 height
uint32 width
sensor_msgs/PointField[] fields
bool is_bigendian
uint32 point_step
uint32 row_step
uint8[] data
bool is_dense
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: sensor_msgs/PointField
uint8 INT8=1
uint8 UINT8=2
uint8 INT16=3
uint8 UINT16=4
uint8 INT32=5
uint8 UINT32=6
uint8 FLOAT32=7
uint8 FLOAT64=8
string name
uint32 offset
uint8 datatype
uint32 count
";

/// An open MCAP recording.
pub struct McapRecorder {
    writer: Writer<BufWriter<File>>,
    process: u16,
    phase: u16,
    particles: u16,
    sequence: u32,
    phases: u32,
}

fn nanos(time: f64) -> u64 {
    (time.max(0.0) * 1e9).round() as u64
}

impl McapRecorder {
    /// Create `path` with its schemas and channels.
    pub fn create(path: &Path) -> Result<Self, McapError> {
        let file = BufWriter::new(File::create(path)?);
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .profile("")
            .create(file)?;
        let meta = BTreeMap::new();
        let s_process =
            writer.add_schema("sinterdem.Process", "jsonschema", PROCESS_SCHEMA.as_bytes())?;
        let s_phase =
            writer.add_schema("sinterdem.Phase", "jsonschema", PHASE_SCHEMA.as_bytes())?;
        let s_points = writer.add_schema(
            "sensor_msgs/msg/PointCloud2",
            "ros2msg",
            POINTCLOUD2_SCHEMA.as_bytes(),
        )?;
        let process = writer.add_channel(s_process, "/process", "json", &meta)?;
        let phase = writer.add_channel(s_phase, "/phase", "json", &meta)?;
        let particles = writer.add_channel(s_points, "/particles", "cdr", &meta)?;
        Ok(McapRecorder {
            writer,
            process,
            phase,
            particles,
            sequence: 0,
            phases: 0,
        })
    }

    fn write(&mut self, channel: u16, time: f64, data: &[u8]) -> Result<(), McapError> {
        self.sequence += 1;
        let t = nanos(time);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: t,
                publish_time: t,
            },
            data,
        )
    }

    /// A phase starts: one `/phase` message; the previous phase's chunk is closed.
    pub fn phase(&mut self, name: &str, time: f64, step: u64) -> Result<(), McapError> {
        if self.phases > 0 {
            self.writer.flush()?;
        }
        let msg =
            serde_json::json!({"name": name, "time": time, "step": step, "index": self.phases});
        self.phases += 1;
        self.write(self.phase, time, msg.to_string().as_bytes())
    }

    /// One `/process` sample (a JSON object following [`PROCESS_SCHEMA`]).
    pub fn process(&mut self, time: f64, sample: &serde_json::Value) -> Result<(), McapError> {
        self.write(self.process, time, sample.to_string().as_bytes())
    }

    /// One `/particles` snapshot as a PointCloud2.
    pub fn particles(
        &mut self,
        time: f64,
        positions: &[[f64; 3]],
        radii: &[f64],
        mean_stress: &[f64],
        material: &[u16],
    ) -> Result<(), McapError> {
        let data = pointcloud2_cdr(time, positions, radii, mean_stress, material);
        self.write(self.particles, time, &data)
    }

    /// Close the current chunk (the file stays readable up to here if the run dies).
    pub fn flush(&mut self) -> Result<(), McapError> {
        self.writer.flush()
    }

    /// Write the summary section and close the file.
    pub fn finish(&mut self) -> Result<(), McapError> {
        self.writer.finish().map(|_| ())
    }
}

/// Little-endian CDR writer with alignment relative to the start of the payload.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        // encapsulation: CDR little-endian, options 0
        Cdr(vec![0x00, 0x01, 0x00, 0x00])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
}

/// Encode a `sensor_msgs/msg/PointCloud2` with float32 fields x, y, z, radius, mean_stress.
pub fn pointcloud2_cdr(
    time: f64,
    positions: &[[f64; 3]],
    radii: &[f64],
    mean_stress: &[f64],
    material: &[u16],
) -> Vec<u8> {
    let n = positions.len();
    let mut c = Cdr::new();
    let t = nanos(time);
    c.i32((t / 1_000_000_000) as i32);
    c.u32((t % 1_000_000_000) as u32);
    c.string("specimen");
    c.u32(1); // height
    c.u32(n as u32); // width
    // FLOAT32 (7) but for the material id, UINT32 (6)
    let fields = [
        ("x", 7),
        ("y", 7),
        ("z", 7),
        ("radius", 7),
        ("mean_stress", 7),
        ("material", 6),
    ];
    c.u32(fields.len() as u32);
    for (k, (name, datatype)) in fields.iter().enumerate() {
        c.string(name);
        c.u32(4 * k as u32);
        c.u8(*datatype);
        c.u32(1);
    }
    c.u8(0); // is_bigendian
    let point_step = 4 * fields.len() as u32;
    c.u32(point_step);
    c.u32(point_step * n as u32);
    c.u32(point_step * n as u32);
    for k in 0..n {
        let p = positions[k];
        for v in [p[0], p[1], p[2], radii[k], mean_stress[k]] {
            c.0.extend_from_slice(&(v as f32).to_le_bytes());
        }
        let m = material.get(k).copied().unwrap_or(0);
        c.0.extend_from_slice(&u32::from(m).to_le_bytes());
    }
    c.u8(1); // is_dense
    c.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pointcloud2_layout_has_aligned_fields_and_the_points() {
        let data = pointcloud2_cdr(
            1.5,
            &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
            &[0.5, 0.25],
            &[-1.0, -2.0],
            &[0, 3],
        );
        // header: encapsulation, sec, nanosec
        assert_eq!(&data[..4], &[0, 1, 0, 0]);
        assert_eq!(i32::from_le_bytes(data[4..8].try_into().unwrap()), 1);
        assert_eq!(
            u32::from_le_bytes(data[8..12].try_into().unwrap()),
            500_000_000
        );
        // the last point's mean stress and material id end the data before is_dense
        let end = data.len() - 1;
        assert_eq!(
            f32::from_le_bytes(data[end - 8..end - 4].try_into().unwrap()),
            -2.0
        );
        assert_eq!(
            u32::from_le_bytes(data[end - 4..end].try_into().unwrap()),
            3
        );
        assert_eq!(data[end], 1);
    }

    #[test]
    fn a_recording_reads_back_with_its_topics() {
        let path = std::env::temp_dir().join(format!("sinterdem-mcap-{}.mcap", std::process::id()));
        let mut r = McapRecorder::create(&path).unwrap();
        r.phase("compaction", 0.0, 0).unwrap();
        r.process(0.0, &serde_json::json!({"time": 0.0, "step": 0}))
            .unwrap();
        r.particles(0.0, &[[0.0; 3]], &[1.0], &[0.0], &[0]).unwrap();
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let topics: Vec<String> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().channel.topic.clone())
            .collect();
        assert_eq!(topics, ["/phase", "/process", "/particles"]);
        let _ = std::fs::remove_file(path);
    }
}
