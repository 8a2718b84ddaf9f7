//! The run folder's files and how they are written.
//!
//! # `metrics.csv`
//!
//! One row per target × model, in run order, columns [`METRICS_COLUMNS`]:
//! `target` (x, y, z, yaw), `model` (entry name), `family`, `r2`, `mae`, `rmse`
//! (holdout test set; metres or degrees), `circular_mae` (yaw only, else empty),
//! `fit_s`, `predict_s` (wall seconds: fit on the training rows, predict all test
//! rows), `cv_r2_mean`, `cv_r2_std`, `cv_mae_mean`, `cv_mae_std` (over folds,
//! population std; empty without CV), `n_train`, `n_test`, `circular_r2` (yaw
//! only, else empty; `eval::metrics`), `backend` (who implemented the row:
//! `vfmbench`, `smartcore`, `linfa`). This schema is stable: columns are only
//! ever appended.
//!
//! # `predictions.csv`
//!
//! One row per test row: `row` (dataset row index), `flight`, `step`, then per
//! target `{t}_true` followed by `{t}_{model}` for each model; for simulated
//! sources then `markers_in_view` (markers detected in the frame) and
//! `nearest_marker_m` (true position to the nearest detected marker's centre).
//!
//! # Atomicity
//!
//! A run's folder is written with `io::write_dir_atomic`: assembled under a
//! temporary name next to it and renamed into place, replacing any previous run of
//! the same name, so a reader sees the old folder or the new one, never a mix; a
//! failure leaves the old one untouched.

use std::fmt::Write as _;
use std::io;
use std::path::Path;

use crate::dataset::Dataset;
use crate::eval::{Predictions, RunRecord};
use crate::io::write_dir_atomic;

/// The per-frame context columns that end `predictions.csv` for simulated sources.
pub const CONTEXT_COLUMNS: [&str; 2] = ["markers_in_view", "nearest_marker_m"];

/// Columns of `metrics.csv`, in order.
pub const METRICS_COLUMNS: [&str; 17] = [
    "target",
    "model",
    "family",
    "r2",
    "mae",
    "rmse",
    "circular_mae",
    "fit_s",
    "predict_s",
    "cv_r2_mean",
    "cv_r2_std",
    "cv_mae_mean",
    "cv_mae_std",
    "n_train",
    "n_test",
    "circular_r2",
    "backend",
];

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// The `metrics.csv` text of a run.
pub fn metrics_csv(rec: &RunRecord) -> String {
    let mut s = METRICS_COLUMNS.join(",");
    s.push('\n');
    for r in &rec.results {
        let h = &r.holdout;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.target,
            r.model,
            r.family,
            h.r2,
            h.mae,
            h.rmse,
            opt(h.circular_mae),
            r.fit_s,
            r.predict_s,
            opt(r.cv_r2_mean),
            opt(r.cv_r2_std),
            opt(r.cv_mae_mean),
            opt(r.cv_mae_std),
            rec.protocol.n_train,
            rec.protocol.n_test,
            opt(h.circular_r2),
            r.backend
        );
    }
    s
}

/// The `predictions.csv` text of a run.
pub fn predictions_csv(p: &Predictions, data: &Dataset) -> String {
    let mut s = String::from("row,flight,step");
    for tp in &p.by_target {
        let _ = write!(s, ",{}_true", tp.target.name());
        for (name, _) in &tp.models {
            let _ = write!(s, ",{}_{}", tp.target.name(), name);
        }
    }
    if p.context.is_some() {
        for c in CONTEXT_COLUMNS {
            let _ = write!(s, ",{c}");
        }
    }
    s.push('\n');
    for (i, &row) in p.rows.iter().enumerate() {
        let _ = write!(s, "{row},{},{}", data.flight[row], data.step[row]);
        for tp in &p.by_target {
            let _ = write!(s, ",{}", tp.truth[i]);
            for (_, pred) in &tp.models {
                let _ = write!(s, ",{}", pred[i]);
            }
        }
        if let Some((n, d)) = &p.context {
            let _ = write!(s, ",{},{}", n[i], d[i]);
        }
        s.push('\n');
    }
    s
}

/// Write a run's folder: `run.json`, `metrics.csv` and (if wanted) `predictions.csv`.
pub fn write_run(dir: &Path, rec: &RunRecord, preds: Option<(&Predictions, &Dataset)>) -> io::Result<()> {
    let json = serde_json::to_string_pretty(rec).map_err(io::Error::other)?;
    let mut files = vec![("run.json".to_string(), (json + "\n").into_bytes()), ("metrics.csv".to_string(), metrics_csv(rec).into_bytes())];
    if let Some((p, d)) = preds {
        files.push(("predictions.csv".to_string(), predictions_csv(p, d).into_bytes()));
    }
    write_dir_atomic(dir, &files)
}

/// Read a run folder's `run.json` (a folder or the file itself); a record of
/// another `record_version` is refused (see `eval::record`).
pub fn read_record(path: &Path) -> Result<RunRecord, String> {
    let file = if path.extension().is_some_and(|e| e == "json") && !path.is_dir() { path.to_path_buf() } else { path.join("run.json") };
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: cannot read the run record: {e}", file.display()))?;
    RunRecord::from_json(&text).map_err(|e| format!("{}: {e}", file.display()))
}
