//! The run record (`run.json`): everything a run measured, with the validated
//! configuration that produced it, so `report` and `verify` never re-run models.
//!
//! A record carries the layout version it was written with ([`RECORD_VERSION`]);
//! [`RunRecord::from_json`] reads only that version and refuses any other (or
//! none) before looking at the rest, so an old or newer record gets a version
//! error instead of a misread or a confusing missing-field one.

use serde::{Deserialize, Serialize};

use super::Metrics;

/// Current version of the run-record layout.
pub const RECORD_VERSION: u32 = 1;

/// Why a `run.json` text was not read as a run record.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("not a vfmbench run record: {0}")]
    Json(#[from] serde_json::Error),
    #[error("not a vfmbench run record: it has no `record_version` (this vfmbench {ours} reads run records of version {supported})")]
    NoVersion { ours: &'static str, supported: u32 },
    #[error("run record version {found} is not supported: this vfmbench {ours} reads version {supported} only (the record was written by vfmbench {writer}); rerun the experiment to get a record this version reads")]
    Version { found: String, supported: u32, ours: &'static str, writer: String },
}

impl RunRecord {
    /// Parse a `run.json` text, refusing a record of another layout version.
    pub fn from_json(text: &str) -> Result<RunRecord, RecordError> {
        let ours = env!("CARGO_PKG_VERSION");
        let head: serde_json::Map<String, serde_json::Value> = serde_json::from_str(text)?;
        match head.get("record_version") {
            None | Some(serde_json::Value::Null) => return Err(RecordError::NoVersion { ours, supported: RECORD_VERSION }),
            Some(v) if v.as_u64() == Some(u64::from(RECORD_VERSION)) => {}
            Some(v) => {
                let writer = head.get("vfmbench_version").and_then(|w| w.as_str()).unwrap_or("unknown").to_string();
                return Err(RecordError::Version { found: v.to_string(), supported: RECORD_VERSION, ours, writer });
            }
        }
        Ok(serde_json::from_str(text)?)
    }
}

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
    /// Flights on the training side, under `protocol.split: by_flight` (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_flights: Option<usize>,
    /// Flights on the test side, under `protocol.split: by_flight` (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_flights: Option<usize>,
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

fn vfmbench_backend() -> String {
    "vfmbench".into()
}

fn is_vfmbench(b: &str) -> bool {
    b == "vfmbench"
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
    /// Who implemented it (`vfmbench`, `smartcore`, `linfa`); records
    /// without the field are vfmbench's, and vfmbench rows do not write it.
    #[serde(default = "vfmbench_backend", skip_serializing_if = "is_vfmbench")]
    pub backend: String,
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
    /// Geometric entries only: holdout test frames the estimator could not
    /// solve (predicted as the training mean; `eval::geometric`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_fix: Option<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_record_version_or_none_is_refused_before_the_rest() {
        for (text, want) in [
            (r#"{"record_version": 2, "vfmbench_version": "9.0.0"}"#, "run record version 2 is not supported"),
            (r#"{"record_version": 0}"#, "run record version 0 is not supported"),
            (r#"{"record_version": "1"}"#, "run record version \"1\" is not supported"),
            (r#"{"record_version": 1.5}"#, "run record version 1.5 is not supported"),
            (r#"{"record_version": null}"#, "it has no `record_version`"),
            (r#"{"results": []}"#, "it has no `record_version`"),
        ] {
            let err = RunRecord::from_json(text).unwrap_err().to_string();
            assert!(
                err.contains(want) && err.contains(&format!("reads {}", if want.contains("no `") { "run records of version 1" } else { "version 1 only" })),
                "{text}: {err}"
            );
        }
        let err = RunRecord::from_json(r#"{"record_version": 2, "vfmbench_version": "9.0.0"}"#).unwrap_err().to_string();
        assert!(err.contains("written by vfmbench 9.0.0"), "{err}");
        // The supported version passes the check and reaches the full layout.
        let err = RunRecord::from_json(r#"{"record_version": 1}"#).unwrap_err();
        assert!(matches!(err, RecordError::Json(_)) && err.to_string().contains("missing field"), "{err}");
        assert!(matches!(RunRecord::from_json("[1, 2]"), Err(RecordError::Json(_))), "an array is not a record, whatever its first element");
    }
}
