//! Engineering units for people: µm, MPa, °C.

/// Metres as micrometres.
pub fn um(m: f64) -> String {
    format!("{:.2} µm", m * 1e6)
}
/// Pascals as megapascals.
pub fn mpa(pa: f64) -> String {
    format!("{:.3} MPa", pa * 1e-6)
}
/// Seconds as a short duration: seconds, minutes from 2 min, hours from 2 h, days from 2 days,
/// years from 2 years, in powers of ten from 10⁴ years (a run estimate of 10¹⁴ particle-steps
/// is years, not 3·10⁷ minutes).
pub fn duration(s: f64) -> String {
    const YEAR: f64 = 365.25 * 86400.0;
    if s >= 1e4 * YEAR {
        format!("{:.2e} years", s / YEAR)
    } else if s >= 2.0 * YEAR {
        format!("{:.1} years", s / YEAR)
    } else if s >= 2.0 * 86400.0 {
        format!("{:.1} days", s / 86400.0)
    } else if s >= 7200.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s >= 120.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{s:.3} s")
    }
}

#[cfg(test)]
mod tests {
    use super::duration;

    #[test]
    fn a_duration_is_printed_in_the_largest_unit_it_holds_twice() {
        assert_eq!(duration(60.0), "60.000 s");
        assert_eq!(duration(1650.0), "27.5 min");
        assert_eq!(duration(3.0 * 3600.0), "3.0 h");
        assert_eq!(duration(3.0 * 86400.0), "3.0 days");
        // 1.98e9 s / (365.25 × 86400 s) = 62.74 years
        assert_eq!(duration(1.98e9), "62.7 years");
        assert_eq!(duration(1e4 * 365.25 * 86400.0), "1.00e4 years");
    }
}
