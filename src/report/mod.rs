//! Results: writing and reading the run folder (`run.json`, `metrics.csv`,
//! `predictions.csv`), and the report that sets a run beside the paper's
//! published tables (`report.md`, `report.csv`, figures) and the verdict
//! `verify` turns into an exit code.
//!
//! Owns: the layout and content of every file vfmbench writes under `results/`
//! (written through `crate::io`'s atomic writes). Reads results only; never
//! re-runs models.

pub mod build;
pub mod compare;
pub mod count_plots;
pub mod files;
pub mod implementations;
pub mod markdown;
pub mod paper;
pub mod plots;
pub mod route_plots;
pub mod routes;
pub mod tracking;
pub mod versus;

pub use files::{metrics_csv, predictions_csv, read_record, write_run, METRICS_COLUMNS};
