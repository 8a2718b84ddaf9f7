//! Angle wrapping in degrees, shared by the simulation (`sim`: headings, turns),
//! the dataset generator (the compass feature) and the metrics (`eval`: circular
//! yaw error).
//!
//! Owns: the two wrapping conventions — headings in [0, 360) and differences in
//! [-180, 180). Must not: import anything else of the crate; it is pure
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
}
