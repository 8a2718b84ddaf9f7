//! Angle wrapping in degrees, shared by the simulation (`sim`: headings, turns),
//! the dataset generator (the compass feature) and the metrics (`eval`: circular
//! yaw error).
//!
//! Owns: the two wrapping conventions — headings in [0, 360) and differences in
//! [-180, 180) — and the angle from a (sine, cosine) pair, the decoding of the
//! `sin_cos` yaw encoding. Must not: import anything else of the crate; it is pure
//! arithmetic at the bottom of the module graph.

/// Wrap an angle in degrees to [0, 360).
pub fn wrap_deg_360(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w >= 360.0 {
        0.0
    } else {
        w
    }
}

/// Wrap an angle difference in degrees to [-180, 180).
pub fn wrap_deg_180(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

/// The heading in [0, 360) whose sine and cosine are proportional to `(s, c)`:
/// `atan2(s, c)` in degrees. The pair need not have unit length (two separately
/// fitted models predict it); only its direction counts. `(0, 0)` gives 0.
pub fn deg_from_sin_cos(s: f64, c: f64) -> f64 {
    wrap_deg_360(s.atan2(c).to_degrees())
}

/// The circular mean of headings in degrees: atan2(Σ sin, Σ cos), in (−180, 180]
/// (0 for none, or when they cancel out exactly).
pub fn circular_mean_deg(headings: impl IntoIterator<Item = f64>) -> f64 {
    let (s, c) = headings.into_iter().fold((0.0, 0.0), |(s, c), a: f64| (s + a.to_radians().sin(), c + a.to_radians().cos()));
    s.atan2(c).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps() {
        assert_eq!(wrap_deg_360(-5.0), 355.0);
        assert_eq!(wrap_deg_360(725.0), 5.0);
        assert_eq!(wrap_deg_180(190.0), -170.0);
        assert_eq!(wrap_deg_180(-190.0), 170.0);
        assert_eq!(wrap_deg_180(180.0), -180.0);
    }

    #[test]
    fn sin_cos_round_trips_every_heading() {
        // Every tenth of a degree, and the values next to the wrap point.
        for k in 0..3600 {
            let a = k as f64 / 10.0;
            let r = a.to_radians();
            let back = deg_from_sin_cos(r.sin(), r.cos());
            assert!(wrap_deg_180(back - a).abs() < 1e-9, "{a} -> {back}");
            assert!((0.0..360.0).contains(&back), "{back}");
            // Only the direction counts: a scaled pair decodes to the same angle.
            assert!(wrap_deg_180(deg_from_sin_cos(3.0 * r.sin(), 3.0 * r.cos()) - a).abs() < 1e-9);
        }
        assert_eq!(deg_from_sin_cos(0.0, 1.0), 0.0);
        assert_eq!(deg_from_sin_cos(1.0, 0.0), 90.0);
        assert_eq!(deg_from_sin_cos(-1e-300, 1.0), 0.0, "just below 0 wraps to 360 - ε, which is 360 in f64 and so 0");
        assert_eq!(deg_from_sin_cos(0.0, 0.0), 0.0);
    }

    #[test]
    fn circular_mean_averages_across_the_wrap() {
        assert!(circular_mean_deg([350.0, 10.0]).abs() < 1e-12, "not 180");
        assert!((circular_mean_deg([80.0, 100.0]) - 90.0).abs() < 1e-12);
        assert!((circular_mean_deg([170.0, 200.0]) - 185.0 + 360.0).abs() < 1e-9, "in (-180, 180]");
        assert_eq!(circular_mean_deg([]), 0.0);
    }
}
