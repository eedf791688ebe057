//! Engineering units for people: µm, MPa, °C.

/// Metres as micrometres.
pub fn um(m: f64) -> String {
    format!("{:.2} µm", m * 1e6)
}
/// Pascals as megapascals.
pub fn mpa(pa: f64) -> String {
    format!("{:.3} MPa", pa * 1e-6)
}
/// Seconds as a short duration.
pub fn duration(s: f64) -> String {
    if s >= 120.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{s:.3} s")
    }
}
