//! The experiment file as written: the document's top level, whose sections are
//! the stages' own raw types (`sim::settings`, `features`, `protocol`,
//! `models::registry`), plus the top-level keys `config` checks itself.
//!
//! Every struct denies unknown keys, and every leaf keeps its location
//! (`Spanned`) so that a checker can point at the exact line and column of a
//! value it rejects. Nothing here has defaults or meaning.

use serde::Deserialize;

use crate::check::Sp;
use crate::features::RawFeatures;
use crate::models::registry::RawModelEntry;
use crate::protocol::RawProtocol;
use crate::sim::settings::{RawCamera, RawFlights, RawWorld};
use crate::track::RawTracking;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawExperiment {
    pub name: Option<Sp<String>>,
    /// Wider than the `u64` it becomes, so that -1 and 2^64 get the range as their error.
    pub seed: Option<Sp<i128>>,
    pub description: Option<Sp<String>>,
    pub dataset: Option<Sp<String>>,
    pub geometry: Option<Sp<RawGeometry>>,
    pub world: Option<Sp<RawWorld>>,
    pub flights: Option<Sp<RawFlights>>,
    pub camera: Option<Sp<RawCamera>>,
    pub features: Option<RawFeatures>,
    pub protocol: Option<RawProtocol>,
    pub targets: Option<Sp<Vec<Sp<String>>>>,
    pub yaw_encoding: Option<Sp<String>>,
    pub models: Option<Sp<Vec<Sp<RawModelEntry>>>>,
    pub outputs: Option<RawOutputs>,
    /// Read by `vfmbench track` only (issue 13); `vfmbench experiment` ignores it.
    pub tracking: Option<Sp<RawTracking>>,
}

impl RawExperiment {
    /// No key set at all (an empty mapping or a file of comments).
    pub fn is_empty(&self) -> bool {
        self.name.is_none()
            && self.seed.is_none()
            && self.description.is_none()
            && self.dataset.is_none()
            && self.geometry.is_none()
            && self.world.is_none()
            && self.flights.is_none()
            && self.camera.is_none()
            && self.features.is_none()
            && self.protocol.is_none()
            && self.targets.is_none()
            && self.yaw_encoding.is_none()
            && self.models.is_none()
            && self.outputs.is_none()
            && self.tracking.is_none()
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutputs {
    pub dir: Option<Sp<String>>,
    pub predictions: Option<Sp<bool>>,
}

/// `geometry:` beside `dataset:` — the files `model: pnp` reads on a dataset.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGeometry {
    pub corners: Option<Sp<String>>,
    pub camera: Option<Sp<String>>,
    pub map: Option<Sp<String>>,
    pub mount_pitch_deg: Option<Sp<f64>>,
}
