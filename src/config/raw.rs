//! The experiment file as written: serde types that mirror the YAML one to one.
//!
//! Every struct denies unknown keys, and every leaf keeps its location
//! (`Spanned`) so that [`super::check`] can point at the exact line and column of
//! a value it rejects. Nothing here has defaults or meaning; that is `config`'s
//! validated form.

use serde::Deserialize;

use super::check::Sp;
use crate::models::registry::RawModelEntry;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawExperiment {
    pub name: Option<Sp<String>>,
    /// Wider than the `u64` it becomes, so that -1 and 2^64 get the range as their error.
    pub seed: Option<Sp<i128>>,
    pub description: Option<Sp<String>>,
    pub dataset: Option<Sp<String>>,
    pub world: Option<Sp<RawWorld>>,
    pub flights: Option<Sp<RawFlights>>,
    pub camera: Option<Sp<RawCamera>>,
    pub features: Option<RawFeatures>,
    pub protocol: Option<RawProtocol>,
    pub targets: Option<Sp<Vec<Sp<String>>>>,
    pub models: Option<Sp<Vec<Sp<RawModelEntry>>>>,
    pub outputs: Option<RawOutputs>,
}

impl RawExperiment {
    /// No key set at all (an empty mapping or a file of comments).
    pub fn is_empty(&self) -> bool {
        self.name.is_none()
            && self.seed.is_none()
            && self.description.is_none()
            && self.dataset.is_none()
            && self.world.is_none()
            && self.flights.is_none()
            && self.camera.is_none()
            && self.features.is_none()
            && self.protocol.is_none()
            && self.targets.is_none()
            && self.models.is_none()
            && self.outputs.is_none()
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    pub hall_m: Option<Sp<Vec<f64>>>,
    pub layout: Option<Sp<String>>,
    pub island_faces: Option<Sp<String>>,
    pub rack_width_m: Option<Sp<f64>>,
    pub rack_depth_m: Option<Sp<f64>>,
    pub rack_height_m: Option<Sp<f64>>,
    pub rack_bays: Option<Sp<i64>>,
    pub rack_levels: Option<Sp<i64>>,
    pub marker_side_m: Option<Sp<f64>>,
    pub marker_margin_m: Option<Sp<f64>>,
    pub boxes: Option<Sp<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFlights {
    pub count: Option<Sp<i64>>,
    pub samples: Option<Sp<i64>>,
    pub step_m: Option<Sp<f64>>,
    pub yaw_step_deg: Option<Sp<f64>>,
    pub altitude_m: Option<Sp<Vec<f64>>>,
    pub clearance_m: Option<Sp<f64>>,
    pub max_steps: Option<Sp<i64>>,
    pub oscillation: Option<RawOscillation>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOscillation {
    pub position_sigma_m: Option<Sp<f64>>,
    pub attitude_sigma_deg: Option<Sp<f64>>,
    pub yaw_sigma_deg: Option<Sp<f64>>,
    pub correlation: Option<Sp<f64>>,
    pub tilt_deg: Option<Sp<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCamera {
    pub resolution_px: Option<Sp<Vec<f64>>>,
    pub hfov_deg: Option<Sp<f64>>,
    pub mount_pitch_deg: Option<Sp<f64>>,
    pub observation: Option<Sp<String>>,
    pub min_side_px: Option<Sp<f64>>,
    pub max_incidence_deg: Option<Sp<f64>>,
    pub border_px: Option<Sp<f64>>,
    pub pixel_noise_px: Option<Sp<f64>>,
    pub dropout: Option<Sp<f64>>,
    pub blur_sigma_px: Option<Sp<f64>>,
    pub sensor_noise_grey: Option<Sp<f64>>,
    pub corner_refinement: Option<Sp<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFeatures {
    pub encoding: Option<Sp<String>>,
    pub markers: Option<Sp<i64>>,
    pub absent_fill: Option<Sp<f64>>,
    pub compass: Option<Sp<bool>>,
    pub compass_noise_deg: Option<Sp<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProtocol {
    pub test_ratio: Option<Sp<f64>>,
    pub standardize: Option<Sp<bool>>,
    pub cv_folds: Option<Sp<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutputs {
    pub dir: Option<Sp<String>>,
    pub predictions: Option<Sp<bool>>,
}
