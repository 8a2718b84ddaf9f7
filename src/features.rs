//! Detections → one feature row, in the paper's encoding (§2.3): for each marker
//! id, whether it is present and its pixel centre and pixel area.
//!
//! Columns, in this order, for `id` = 0 … markers-1:
//! `m{id}_present` (0 or 1), `m{id}_cx`, `m{id}_cy` (pixel centre, OpenCV
//! pixel coordinates), `m{id}_area` (px²). An absent marker has present = 0 and
//! `absent_fill` in the other three. With `compass: true` one more column,
//! `compass_deg`, holds the heading measured by the drone's compass (true yaw plus
//! Gaussian noise, wrapped to [0, 360)) — off by default, as the paper's
//! regressors use marker features only.
//!
//! The marker id itself is implicit in the column position: this is how the
//! paper's "ArUco ID" feature reaches the models.

use serde::{Deserialize, Serialize};

use crate::check::{pos_of, Bound, Checker, ConfigError, Interval, Sp};
use crate::observe::Detection;

/// Encodes detections into fixed-width rows.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureEncoder {
    pub markers: usize,
    pub absent_fill: f64,
    pub compass: bool,
}

impl FeatureEncoder {
    pub fn new(cfg: &FeatureConfig) -> Self {
        FeatureEncoder { markers: cfg.markers, absent_fill: cfg.absent_fill, compass: cfg.compass }
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        4 * self.markers + self.compass as usize
    }

    /// Column names in order.
    pub fn names(&self) -> Vec<String> {
        let mut v = Vec::with_capacity(self.width());
        for id in 0..self.markers {
            v.push(format!("m{id}_present"));
            v.push(format!("m{id}_cx"));
            v.push(format!("m{id}_cy"));
            v.push(format!("m{id}_area"));
        }
        if self.compass {
            v.push("compass_deg".to_string());
        }
        v
    }

    /// Write the row for `dets` into `out` (length `width()`). Detections with an
    /// id outside `0..markers` are ignored; `compass_deg` is used only when the
    /// encoder has a compass column.
    pub fn encode(&self, dets: &[Detection], compass_deg: Option<f64>, out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.width());
        for id in 0..self.markers {
            out[4 * id] = 0.0;
            out[4 * id + 1] = self.absent_fill;
            out[4 * id + 2] = self.absent_fill;
            out[4 * id + 3] = self.absent_fill;
        }
        for d in dets {
            if d.id >= self.markers {
                continue;
            }
            let [cx, cy] = d.center();
            out[4 * d.id] = 1.0;
            out[4 * d.id + 1] = cx;
            out[4 * d.id + 2] = cy;
            out[4 * d.id + 3] = d.area();
        }
        if self.compass {
            out[4 * self.markers] = compass_deg.unwrap_or(self.absent_fill);
        }
    }
}

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones 2023, 7(1):3.
pub mod defaults {
    /// Value of `m{id}_cx`, `m{id}_cy`, `m{id}_area` for a marker not seen. The
    /// paper does not say; 0 is what a zero-initialised feature row holds.
    pub const ABSENT_FILL: f64 = 0.0;
    /// Compass noise (1σ) when `features.compass` is on.
    pub const COMPASS_NOISE_DEG: f64 = 2.0;
}

/// Feature encoding (§2.3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureConfig {
    /// `paper`: per marker id `m{id}_present, m{id}_cx, m{id}_cy, m{id}_area`.
    pub encoding: String,
    /// Number of marker ids (columns = 4 × markers).
    pub markers: usize,
    pub absent_fill: f64,
    pub compass: bool,
    pub compass_noise_deg: f64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            encoding: "paper".into(),
            markers: 27,
            absent_fill: defaults::ABSENT_FILL,
            compass: false,
            compass_noise_deg: defaults::COMPASS_NOISE_DEG,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFeatures {
    pub encoding: Option<Sp<String>>,
    pub markers: Option<Sp<i64>>,
    pub absent_fill: Option<Sp<f64>>,
    pub compass: Option<Sp<bool>>,
    pub compass_noise_deg: Option<Sp<f64>>,
}

pub fn check_features(raw: Option<&RawFeatures>, sim_markers: Option<usize>, ck: &Checker) -> Result<FeatureConfig, ConfigError> {
    use defaults as d;
    let empty = RawFeatures::default();
    let r = raw.unwrap_or(&empty);
    let encoding = ck.choice("features.encoding", &r.encoding, "paper", &["paper"])?.to_string();
    let default_markers = sim_markers.unwrap_or(27);
    let markers = ck.count_in("features.markers", &r.markers, default_markers, 1, 1000)?;
    if let (Some(m), Some(s)) = (sim_markers, r.markers.as_ref()) {
        if m != markers {
            return Err(ck.invalid(
                "features.markers",
                pos_of(s),
                markers,
                format!("must equal the number of markers in the simulated world ({m}), or be left out"),
            ));
        }
    }
    let absent_fill = ck.f64_in("features.absent_fill", &r.absent_fill, d::ABSENT_FILL, Interval::new(Bound::Open, Bound::Open))?;
    let compass = ck.bool_or(&r.compass, false);
    let compass_noise_deg = ck.f64_in("features.compass_noise_deg", &r.compass_noise_deg, d::COMPASS_NOISE_DEG, Interval::closed(0.0, 180.0))?;
    Ok(FeatureConfig { encoding, markers, absent_fill, compass, compass_noise_deg })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_encoding() {
        let enc = FeatureEncoder { markers: 3, absent_fill: -1.0, compass: false };
        assert_eq!(
            enc.names(),
            ["m0_present", "m0_cx", "m0_cy", "m0_area", "m1_present", "m1_cx", "m1_cy", "m1_area", "m2_present", "m2_cx", "m2_cy", "m2_area"]
        );
        let d = Detection { id: 1, corners: [[10.0, 10.0], [30.0, 10.0], [30.0, 20.0], [10.0, 20.0]] };
        let mut row = vec![9.0; enc.width()];
        enc.encode(&[d], None, &mut row);
        assert_eq!(row, [0.0, -1.0, -1.0, -1.0, 1.0, 20.0, 15.0, 200.0, 0.0, -1.0, -1.0, -1.0]);
    }

    #[test]
    fn compass_column_and_foreign_ids() {
        let enc = FeatureEncoder { markers: 1, absent_fill: 0.0, compass: true };
        assert_eq!(enc.names().last().unwrap(), "compass_deg");
        let d = Detection { id: 7, corners: [[0.0; 2]; 4] };
        let mut row = vec![0.0; 5];
        enc.encode(&[d], Some(123.0), &mut row);
        assert_eq!(row, [0.0, 0.0, 0.0, 0.0, 123.0]);
    }
}
