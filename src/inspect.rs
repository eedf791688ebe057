//! `sinterdem inspect RECORDING.mcap`: a summary of a recording — phases with their times,
//! samples, particle count, final density, final and peak stresses.

use crate::error::InputError;
use sinterdem_mcap::mcap;
use sinterdem_mcap::serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// Read `path` and describe it. A truncated file is read up to where it breaks.
pub fn inspect(path: &Path) -> Result<String, InputError> {
    let bad = |m: String| InputError::new(path, 0, 0, "", m);
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read the recording: {e}")))?;
    let stream =
        mcap::MessageStream::new(&bytes).map_err(|e| bad(format!("not an MCAP file: {e}")))?;
    let mut phases: Vec<(String, f64, u64)> = Vec::new();
    let mut samples: Vec<Value> = Vec::new();
    let mut snapshots = 0usize;
    let mut particles = 0u32;
    let mut truncated = None;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                truncated = Some(e.to_string());
                break;
            }
        };
        match m.channel.topic.as_str() {
            "/phase" | "/process" => {
                let v: Value = sinterdem_mcap::serde_json::from_slice(&m.data)
                    .map_err(|e| bad(format!("a {} message is not JSON: {e}", m.channel.topic)))?;
                if m.channel.topic == "/phase" {
                    phases.push((
                        v["name"].as_str().unwrap_or("?").to_string(),
                        v["time"].as_f64().unwrap_or(0.0),
                        v["step"].as_u64().unwrap_or(0),
                    ));
                } else {
                    samples.push(v);
                }
            }
            "/particles" => {
                snapshots += 1;
                if m.data.len() >= 36 {
                    particles = u32::from_le_bytes(m.data[32..36].try_into().expect("4 bytes"));
                }
            }
            _ => {}
        }
    }
    let mut s = String::new();
    let _ = writeln!(s, "recording  {}", path.display());
    if let Some(e) = truncated {
        let _ = writeln!(
            s,
            "warning    the file is truncated ({e}); read up to there"
        );
    }
    let _ = writeln!(
        s,
        "samples    {} /process, {snapshots} /particles snapshots of {particles} particles",
        samples.len()
    );
    let _ = writeln!(
        s,
        "{:<4} {:<11} {:>12} {:>10}",
        "#", "phase", "start [s]", "step"
    );
    for (k, (name, t, step)) in phases.iter().enumerate() {
        let _ = writeln!(s, "{:<4} {:<11} {:>12.3} {:>10}", k + 1, name, t, step);
    }
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    if let Some(last) = samples.last() {
        let _ = writeln!(
            s,
            "final      t = {:.1} s, relative density {:.4}, height {:.2} µm, punch stress {:.3} MPa",
            num(last, "time"),
            num(last, "relative_density"),
            num(last, "height") * 1e6,
            num(last, "punch_stress") * 1e-6
        );
        let p = &last["principal_stress"];
        let _ = writeln!(
            s,
            "           σ_zz {:.3} MPa, σ_rr {:.3} MPa, principal {:.3} / {:.3} / {:.3} MPa",
            num(last, "stress_axial") * 1e-6,
            num(last, "stress_radial") * 1e-6,
            p[0].as_f64().unwrap_or(f64::NAN) * 1e-6,
            p[1].as_f64().unwrap_or(f64::NAN) * 1e-6,
            p[2].as_f64().unwrap_or(f64::NAN) * 1e-6
        );
        let peak = |k: &str| {
            samples
                .iter()
                .map(|v| num(v, k))
                .filter(|x| x.is_finite())
                .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a })
        };
        let dens = samples
            .iter()
            .map(|v| num(v, "relative_density"))
            .fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "peak       σ_zz {:.3} MPa, σ_rr {:.3} MPa, punch stress {:.3} MPa, relative density {:.4}",
            peak("stress_axial") * 1e-6,
            peak("stress_radial") * 1e-6,
            peak("punch_stress") * 1e-6,
            dens
        );
    }
    Ok(s)
}
