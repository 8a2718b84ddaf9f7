//! The run record (`run.json`): everything a run measured, with the validated
//! configuration that produced it, so `report` and `verify` never re-run models.

use serde::{Deserialize, Serialize};

use super::Metrics;

/// Current version of the run-record layout.
pub const RECORD_VERSION: u32 = 1;

/// One run of an experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub record_version: u32,
    pub vfmbench_version: String,
    pub name: String,
    pub seed: u64,
    /// The validated experiment, every default filled in.
    pub config: serde_json::Value,
    pub dataset: DatasetInfo,
    pub protocol: ProtocolInfo,
    pub environment: Environment,
    /// One entry per target × model, targets in config order, models in config order.
    pub results: Vec<ModelResult>,
}

/// Where the data came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetInfo {
    /// `"simulated"` or the imported file's path.
    pub source: String,
    /// SHA-256 of the dataset's canonical CSV form.
    pub sha256: String,
    pub rows: usize,
    pub features: usize,
    /// Simulation figures (`generate::SimStats`), when simulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation: Option<serde_json::Value>,
    /// Wall seconds to simulate or load (not part of the reproducibility contract).
    pub load_s: f64,
}

/// The split actually used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProtocolInfo {
    pub n_train: usize,
    pub n_test: usize,
    pub cv_folds: usize,
    pub standardize: bool,
}

/// Where the run ran (timings depend on it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Environment {
    pub threads: usize,
    pub os: String,
    pub arch: String,
}

impl Environment {
    pub fn current() -> Environment {
        Environment { threads: rayon::current_num_threads(), os: std::env::consts::OS.to_string(), arch: std::env::consts::ARCH.to_string() }
    }
}

/// One cross-validation fold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldResult {
    pub fold: usize,
    pub n_train: usize,
    pub n_test: usize,
    pub metrics: Metrics,
    pub fit_s: f64,
    pub predict_s: f64,
}

/// One target × model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelResult {
    /// `x`, `y`, `z` or `yaw`.
    pub target: String,
    /// The entry's `name` (unique in the experiment).
    pub model: String,
    /// The YAML `model:` family.
    pub family: String,
    /// The paper's row label for the family.
    pub label: String,
    pub params: serde_json::Value,
    /// Metrics on the held-out test rows (what the paper's tables report).
    pub holdout: Metrics,
    /// Wall seconds to fit on the training rows.
    pub fit_s: f64,
    /// Wall seconds to predict all test rows (one batch).
    pub predict_s: f64,
    pub cv: Vec<FoldResult>,
    /// NaN (`null` in JSON) when a fold's R² is undefined.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "super::metrics::some_nan_if_null")]
    pub cv_r2_mean: Option<f64>,
    /// Population standard deviation over folds.
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "super::metrics::some_nan_if_null")]
    pub cv_r2_std: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cv_mae_mean: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cv_mae_std: Option<f64>,
}
