//! Evaluation: metrics, the timed fit/predict of each model on each target
//! (holdout test set plus k-fold cross-validation on the training part), and the
//! run record that results are made of.
//!
//! Owns: wall-clock timing of fits and predictions (the only place vfmbench reads
//! the clock for results), assembling [`record::RunRecord`], and parsing one back
//! (refusing a record of another layout version). Must not: read or write files
//! (that is `report`), or touch test rows before predicting them.

pub mod geometric;
pub mod metrics;
pub mod record;
pub mod runner;
pub mod tracking;

pub use metrics::Metrics;
pub use record::{FoldResult, ModelResult, RecordError, RunRecord};
pub use runner::{run, EvalError, Predictions, RunOutput, TargetPredictions};
