//! Regressors: the trait every fitted model implements, the error type, and one
//! file per family.
//!
//! Owns: learning `y ≈ f(x)` from a feature matrix and predicting new rows. Each
//! family file holds three things, in the linfa manner: the YAML hyper-parameters
//! as written (`Raw…`, with locations), the checked `…Params` whose `Default` is
//! the reference library's default (each documented with its source), and the
//! fitted model. The only way to get a model is `Family::fit`, so a model cannot
//! predict before it is fitted.
//!
//! Must not: do I/O, read the clock (timing is `eval`'s job), or scale data
//! (standardisation is `protocol`'s job — models see what they are given).
//!
//! Adding a family = one file here + one line in [`registry`]'s `families!` list.
//! Other implementations of a family (smartcore, linfa) are [`backend`]s.

pub mod adaboost;
pub mod backend;
#[cfg(feature = "ecosystem")]
pub mod ecosystem;
#[cfg(test)]
mod hostile_tests;
pub mod knn;
pub mod mlp;
pub mod random_forest;
pub mod registry;
pub mod svr;
pub mod tree;
pub mod xgboost;

pub use registry::{Family, ModelEntry, ModelParams, DEFAULT_FAMILIES, FAMILIES};

use crate::matrix::Matrix;

/// Why a fit or a prediction was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("the training set is empty")]
    Empty,
    #[error("{rows} rows in x but {targets} target values")]
    LengthMismatch { rows: usize, targets: usize },
    #[error("x has no feature columns")]
    NoFeatures,
    #[error("{what} holds a non-finite value ({value}) at row {row}, column {col}")]
    NonFinite { what: &'static str, row: usize, col: usize, value: f64 },
    #[error("{family} needs at least {needed} training rows, got {got}")]
    TooFewRows { family: &'static str, needed: usize, got: usize },
    #[error("the model was fitted on {expected} features but x has {got}")]
    FeatureCount { expected: usize, got: usize },
    #[error("the prediction for row {row} of x is {value}: it overflows f64 (the row lies far outside the range of the training data)")]
    PredictionOverflow { row: usize, value: f64 },
    #[error("{family}: {message}")]
    Backend { family: &'static str, message: String },
}

/// A fitted regressor.
pub trait Regressor: Send + Sync {
    /// Number of feature columns the model was fitted on.
    fn n_features(&self) -> usize;

    /// Predict one row (no allocation, no validation beyond a debug assertion):
    /// the hot path for single-sample latency.
    fn predict_row(&self, row: &[f64]) -> f64;

    /// Predict every row of `x`. The default runs `predict_row` over the rows;
    /// families with a faster batch path override it.
    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        x.iter_rows().map(|r| self.predict_row(r)).collect()
    }

    /// Predict with validation: column count and finiteness of the input, and
    /// of every prediction (a model that extrapolates linearly, as the MLP does,
    /// can overflow on rows far outside its training range; that is an error,
    /// never an inf or NaN handed on).
    fn predict(&self, x: &Matrix) -> Result<Vec<f64>, ModelError> {
        if x.cols() != self.n_features() {
            return Err(ModelError::FeatureCount { expected: self.n_features(), got: x.cols() });
        }
        if let Some(nf) = x.first_non_finite() {
            return Err(ModelError::NonFinite { what: "x", row: nf.row, col: nf.col, value: nf.value });
        }
        let pred = self.predict_batch(x);
        if let Some(row) = pred.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::PredictionOverflow { row, value: pred[row] });
        }
        Ok(pred)
    }
}

/// The checks every family runs before fitting: shapes agree, at least
/// `min_rows` rows, at least one column, and no NaN or infinity anywhere.
pub fn check_fit_input(family: &'static str, x: &Matrix, y: &[f64], min_rows: usize) -> Result<(), ModelError> {
    if x.rows() != y.len() {
        return Err(ModelError::LengthMismatch { rows: x.rows(), targets: y.len() });
    }
    if x.rows() == 0 {
        return Err(ModelError::Empty);
    }
    if x.cols() == 0 {
        return Err(ModelError::NoFeatures);
    }
    if x.rows() < min_rows {
        return Err(ModelError::TooFewRows { family, needed: min_rows, got: x.rows() });
    }
    if let Some(nf) = x.first_non_finite() {
        return Err(ModelError::NonFinite { what: "x", row: nf.row, col: nf.col, value: nf.value });
    }
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite { what: "y", row: i, col: 0, value: y[i] });
    }
    Ok(())
}
