//! The Rust ML ecosystem's regressors behind vfmbench's [`Regressor`] trait:
//! smartcore 0.7 (`RandomForestRegressor`, `KNNRegressor`, `SVR`) and linfa
//! 0.8 (linfa-nn's k-d tree for k-NN, linfa-svm's ε-SVR), each fitted from the
//! same checked hyper-parameters as vfmbench's family of that name
//! ([`super::backend`] refuses values a crate cannot honour).
//!
//! Mapping, per reference hyper-parameter (scikit-learn names):
//!
//! - `random_forest` → smartcore `RandomForestRegressorParameters`:
//!   `n_estimators` → `n_trees`; `max_features` → `m`, resolved to a count as
//!   scikit-learn does (default 1.0 → all features; smartcore's own default
//!   is √p); `min_samples_split`, `min_samples_leaf` as they are; `max_depth`
//!   → `max_depth` (u16; `None` unlimited); `bootstrap: true` is what smartcore
//!   always does; the entry's seed → `seed`.
//! - `knn` → smartcore `KNNRegressorParameters`: `n_neighbors` → `k`
//!   (smartcore's default is 3), `weights` → `KNNWeightFunction::{Uniform,
//!   Distance}`, `metric` → `Distances::{euclidian, manhattan}`; cover-tree
//!   search (smartcore's default; exact). linfa: linfa-nn `KdTree` with
//!   `L2Dist` / `L1Dist` (exact), the mean (or 1/d-weighted mean, exact matches
//!   first, as scikit-learn) of the k neighbours' targets computed here —
//!   linfa has no k-NN regressor of its own.
//! - `svr` → smartcore `SVRParameters`: `C` → `c`, `epsilon` → `eps`, `tol` →
//!   `tol`, the kernel with γ resolved here (`scale`/`auto`, as scikit-learn),
//!   `degree`, `coef0`. linfa: `c_svr(C, Some(epsilon))`, `eps(tol)`,
//!   `gaussian_kernel(1/γ)` (linfa's Gaussian is `exp(−‖x − y‖²/eps)`), or
//!   `linear_kernel()`; always `shrinking(false)` (its shrinking underflows,
//!   see [`LinfaSvr::fit`]).
//!
//! Must not: read the clock or do I/O; every error is a [`ModelError`].

use linfa::traits::{Fit, Predict};
use linfa_nn::distance::{L1Dist, L2Dist};
use linfa_nn::{NearestNeighbour, NearestNeighbourIndex};
use ndarray::{Array1, Array2, ArrayView1};
use rayon::prelude::*;
use smartcore::ensemble::random_forest_regressor::{RandomForestRegressor, RandomForestRegressorParameters};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::metrics::distance::euclidian::Euclidian;
use smartcore::metrics::distance::manhattan::Manhattan;
use smartcore::metrics::distance::Distances;
use smartcore::neighbors::knn_regressor::{KNNRegressor, KNNRegressorParameters};
use smartcore::neighbors::KNNWeightFunction;
use smartcore::svm::svr::{SVRParameters, SVR};
use smartcore::svm::Kernels;

use super::backend::Backend;
use super::knn::{KnnParams, Metric, Weights};
use super::random_forest::RandomForestParams;
use super::registry::ModelParams;
use super::svr::{resolve_gamma, Kernel, SvrParams};
use super::{check_fit_input, ModelError, Regressor};
use crate::matrix::Matrix;

/// Fit `params` with a non-default `backend` ([`super::backend::check`] has
/// accepted the pair).
pub fn fit(backend: Backend, params: &ModelParams, x: &Matrix, y: &[f64], seed: u64) -> Result<Box<dyn Regressor>, ModelError> {
    let family = params.family();
    check_fit_input(family, x, y, params.min_rows().0)?;
    match (backend, params) {
        (Backend::Smartcore, ModelParams::RandomForest(p)) => Ok(Box::new(SmartForest::fit(p, x, y, seed)?)),
        (Backend::Smartcore, ModelParams::Knn(p)) => match p.metric {
            Metric::Euclidean => Ok(Box::new(SmartKnn::<Euclidian<f64>>::fit(p, x, y, Distances::euclidian())?)),
            Metric::Manhattan => Ok(Box::new(SmartKnn::<Manhattan<f64>>::fit(p, x, y, Distances::manhattan())?)),
        },
        (Backend::Smartcore, ModelParams::Svr(p)) => Ok(Box::new(SmartSvr::fit(p, x, y)?)),
        (Backend::Linfa, ModelParams::Knn(p)) => Ok(Box::new(LinfaKnn::fit(p, x, y)?)),
        (Backend::Linfa, ModelParams::Svr(p)) => Ok(Box::new(LinfaSvr::fit(p, x, y)?)),
        _ => Err(ModelError::Backend { family, message: format!("{} has no implementation of this family", backend.name()) }),
    }
}

fn failed(family: &'static str, e: impl std::fmt::Display) -> ModelError {
    ModelError::Backend { family, message: e.to_string() }
}

fn dense(x: &Matrix) -> Result<DenseMatrix<f64>, ModelError> {
    DenseMatrix::new(x.rows(), x.cols(), x.as_slice().to_vec(), false).map_err(|e| failed("smartcore", e))
}

fn dense_row(row: &[f64]) -> Result<DenseMatrix<f64>, ModelError> {
    DenseMatrix::new(1, row.len(), row.to_vec(), false).map_err(|e| failed("smartcore", e))
}

fn array(x: &Matrix) -> Result<Array2<f64>, ModelError> {
    Array2::from_shape_vec((x.rows(), x.cols()), x.as_slice().to_vec()).map_err(|e| failed("linfa", e))
}

/// A prediction the crate refused: NaN, which `Regressor::predict` reports as
/// an error naming the row (the trait's row paths cannot fail).
const REFUSED: f64 = f64::NAN;

/// One row through a smartcore model's `predict` (which takes a matrix); NaN
/// where the crate refuses.
fn smart_row(row: &[f64], predict: impl Fn(&DenseMatrix<f64>) -> Option<Vec<f64>>) -> f64 {
    dense_row(row).ok().and_then(|m| predict(&m)).and_then(|v| v.first().copied()).unwrap_or(REFUSED)
}

/// A whole matrix through a smartcore model's `predict`; every row NaN where the
/// crate refuses.
fn smart_batch(x: &Matrix, predict: impl Fn(&DenseMatrix<f64>) -> Option<Vec<f64>>) -> Vec<f64> {
    dense(x).ok().and_then(|m| predict(&m)).unwrap_or_else(|| vec![REFUSED; x.rows()])
}

// ---------------------------------------------------------------- smartcore forest

struct SmartForest {
    p: usize,
    model: RandomForestRegressor<f64, f64, DenseMatrix<f64>, Vec<f64>>,
}

impl SmartForest {
    fn fit(p: &RandomForestParams, x: &Matrix, y: &[f64], seed: u64) -> Result<Self, ModelError> {
        let m = p.max_features.resolve(x.cols()).map_err(|e| failed("random_forest", e))?;
        let mut params = RandomForestRegressorParameters::default()
            .with_n_trees(p.n_estimators)
            .with_m(m)
            .with_min_samples_split(p.min_samples_split)
            .with_min_samples_leaf(p.min_samples_leaf)
            .with_seed(seed);
        if let Some(d) = p.max_depth {
            params = params.with_max_depth(u16::try_from(d).map_err(|_| failed("random_forest", "max_depth exceeds smartcore's u16"))?);
        }
        let model = RandomForestRegressor::fit(&dense(x)?, &y.to_vec(), params).map_err(|e| failed("random_forest", e))?;
        Ok(SmartForest { p: x.cols(), model })
    }
}

impl Regressor for SmartForest {
    fn n_features(&self) -> usize {
        self.p
    }
    fn predict_row(&self, row: &[f64]) -> f64 {
        smart_row(row, |m| self.model.predict(m).ok())
    }
    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        smart_batch(x, |m| self.model.predict(m).ok())
    }
}

// ---------------------------------------------------------------- smartcore k-NN

struct SmartKnn<D: smartcore::metrics::distance::Distance<Vec<f64>>> {
    p: usize,
    model: KNNRegressor<f64, f64, DenseMatrix<f64>, Vec<f64>, D>,
}

impl<D: smartcore::metrics::distance::Distance<Vec<f64>>> SmartKnn<D> {
    fn fit(p: &KnnParams, x: &Matrix, y: &[f64], distance: D) -> Result<Self, ModelError> {
        let weight = match p.weights {
            Weights::Uniform => KNNWeightFunction::Uniform,
            Weights::Distance => KNNWeightFunction::Distance,
        };
        let params = KNNRegressorParameters::default().with_k(p.n_neighbors).with_weight(weight).with_distance(distance);
        let model = KNNRegressor::fit(&dense(x)?, &y.to_vec(), params).map_err(|e| failed("knn", e))?;
        Ok(SmartKnn { p: x.cols(), model })
    }
}

impl<D: smartcore::metrics::distance::Distance<Vec<f64>> + Send + Sync> Regressor for SmartKnn<D> {
    fn n_features(&self) -> usize {
        self.p
    }
    fn predict_row(&self, row: &[f64]) -> f64 {
        smart_row(row, |m| self.model.predict(m).ok())
    }
    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        smart_batch(x, |m| self.model.predict(m).ok())
    }
}

// ---------------------------------------------------------------- smartcore SVR

/// What smartcore's `SVR` borrows for its whole life (`SVR::fit(&'a X, &'a Y,
/// &'a SVRParameters)`): kept in the cell beside the model.
struct SvrOwner {
    x: DenseMatrix<f64>,
    y: Vec<f64>,
    params: SVRParameters<f64>,
}

type SmartSvrModel<'a> = SVR<'a, f64, DenseMatrix<f64>, Vec<f64>>;

self_cell::self_cell!(
    struct SmartSvrCell {
        owner: SvrOwner,
        #[covariant]
        dependent: SmartSvrModel,
    }
);

struct SmartSvr {
    p: usize,
    cell: SmartSvrCell,
}

fn smartcore_kernel(p: &SvrParams, gamma: f64) -> Kernels {
    match p.kernel {
        Kernel::Rbf => Kernels::rbf().with_gamma(gamma),
        Kernel::Linear => Kernels::linear(),
        Kernel::Poly => Kernels::polynomial().with_degree(f64::from(p.degree)).with_gamma(gamma).with_coef0(p.coef0),
        Kernel::Sigmoid => Kernels::sigmoid().with_gamma(gamma).with_coef0(p.coef0),
    }
}

impl SmartSvr {
    fn fit(p: &SvrParams, x: &Matrix, y: &[f64]) -> Result<Self, ModelError> {
        let gamma = resolve_gamma(p.gamma, x);
        let params = SVRParameters::default().with_c(p.c).with_eps(p.epsilon).with_tol(p.tol).with_kernel(smartcore_kernel(p, gamma));
        let owner = SvrOwner { x: dense(x)?, y: y.to_vec(), params };
        let cell = SmartSvrCell::try_new(owner, |o| SVR::fit(&o.x, &o.y, &o.params)).map_err(|e| failed("svr", e))?;
        Ok(SmartSvr { p: x.cols(), cell })
    }

    fn predict_dense(&self, m: &DenseMatrix<f64>) -> Option<Vec<f64>> {
        self.cell.borrow_dependent().predict(m).ok()
    }
}

impl Regressor for SmartSvr {
    fn n_features(&self) -> usize {
        self.p
    }
    fn predict_row(&self, row: &[f64]) -> f64 {
        smart_row(row, |m| self.predict_dense(m))
    }
    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        smart_batch(x, |m| self.predict_dense(m))
    }
}

// ---------------------------------------------------------------- linfa k-NN

type NnIndex<'a> = Box<dyn NearestNeighbourIndex<f64> + Send + Sync + 'a>;

self_cell::self_cell!(
    struct NnCell {
        owner: Array2<f64>,
        #[covariant]
        dependent: NnIndex,
    }
);

struct LinfaKnn {
    params: KnnParams,
    y: Vec<f64>,
    cell: NnCell,
}

/// Rows per parallel task in batch prediction.
const CHUNK: usize = 32;

impl LinfaKnn {
    fn fit(p: &KnnParams, x: &Matrix, y: &[f64]) -> Result<Self, ModelError> {
        let cell = NnCell::try_new(array(x)?, |a| match p.metric {
            Metric::Euclidean => linfa_nn::KdTree.from_batch(a, L2Dist),
            Metric::Manhattan => linfa_nn::KdTree.from_batch(a, L1Dist),
        })
        .map_err(|e| failed("knn", e))?;
        Ok(LinfaKnn { params: p.clone(), y: y.to_vec(), cell })
    }

    fn distance(&self, a: ArrayView1<f64>, b: &[f64]) -> f64 {
        match self.params.metric {
            Metric::Euclidean => a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum::<f64>().sqrt(),
            Metric::Manhattan => a.iter().zip(b).map(|(u, v)| (u - v).abs()).sum(),
        }
    }
}

impl Regressor for LinfaKnn {
    fn n_features(&self) -> usize {
        self.cell.borrow_owner().ncols()
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        let k = self.params.n_neighbors;
        let Ok(hits) = self.cell.borrow_dependent().k_nearest(ArrayView1::from(row), k) else { return REFUSED };
        match self.params.weights {
            Weights::Uniform => hits.iter().map(|(_, i)| self.y[*i]).sum::<f64>() / hits.len() as f64,
            Weights::Distance => {
                let d: Vec<f64> = hits.iter().map(|(pt, _)| self.distance(pt.view(), row)).collect();
                let exact: Vec<f64> = hits.iter().zip(&d).filter(|(_, &d)| d == 0.0 || (1.0 / d).is_infinite()).map(|((_, i), _)| self.y[*i]).collect();
                if !exact.is_empty() {
                    return exact.iter().sum::<f64>() / exact.len() as f64;
                }
                let (num, den) = hits.iter().zip(&d).fold((0.0, 0.0), |(n, s), ((_, i), d)| (n + self.y[*i] / d, s + 1.0 / d));
                num / den
            }
        }
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
            for (k, v) in chunk.iter_mut().enumerate() {
                *v = self.predict_row(x.row(c * CHUNK + k));
            }
        });
        out
    }
}

// ---------------------------------------------------------------- linfa SVR

struct LinfaSvr {
    p: usize,
    model: linfa_svm::Svm<f64, f64>,
}

impl LinfaSvr {
    fn fit(p: &SvrParams, x: &Matrix, y: &[f64]) -> Result<Self, ModelError> {
        let gamma = resolve_gamma(p.gamma, x);
        // Never with shrinking: linfa-svm 0.8.1's `do_shrinking` iterates over a
        // range fixed before it shrinks the active set and subtracts below zero
        // (`attempt to subtract with overflow`, solver_smo.rs:655, on the paper
        // task's x target); without overflow checks it would index past the set.
        let base = linfa_svm::Svm::<f64, f64>::params().c_svr(p.c, Some(p.epsilon)).eps(p.tol).shrinking(false);
        let params = match p.kernel {
            Kernel::Rbf if gamma > 0.0 => base.gaussian_kernel(1.0 / gamma),
            Kernel::Rbf => return Err(failed("svr", "linfa's Gaussian kernel exp(-d²/eps) cannot express gamma = 0")),
            Kernel::Linear => base.linear_kernel(),
            Kernel::Poly | Kernel::Sigmoid => return Err(failed("svr", "linfa-svm has no kernel for this (refused when the experiment is checked)")),
        };
        let data = linfa::Dataset::new(array(x)?, Array1::from(y.to_vec()));
        let model = params.fit(&data).map_err(|e| failed("svr", e))?;
        Ok(LinfaSvr { p: x.cols(), model })
    }
}

impl Regressor for LinfaSvr {
    fn n_features(&self) -> usize {
        self.p
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        self.model.predict(ArrayView1::from(row))
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
            for (k, v) in chunk.iter_mut().enumerate() {
                *v = self.predict_row(x.row(c * CHUNK + k));
            }
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{uniform01, SeedTree};

    fn wave(n: usize, seed: u64) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("eco-test");
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for _ in 0..n {
            let (a, b) = (4.0 * uniform01(&mut r) - 2.0, 4.0 * uniform01(&mut r) - 2.0);
            rows.push(vec![a, b]);
            y.push((1.5 * a).sin() + 0.5 * b);
        }
        (Matrix::from_rows(&rows), y)
    }

    /// Every backend row fits, predicts finite values, agrees between batch
    /// and single-row prediction, and comes close to vfmbench's family on a
    /// smooth problem.
    #[test]
    fn every_backend_family_fits_and_tracks_vfmbench() {
        let (x, y) = wave(400, 1);
        let (xt, yt) = wave(150, 2);
        for backend in [Backend::Smartcore, Backend::Linfa] {
            for &family in backend.families() {
                let params = ModelParams::default_for(family).unwrap();
                let ours = params.fit(&x, &y, 3).unwrap().predict(&xt).unwrap();
                let model = fit(backend, &params, &x, &y, 3).unwrap();
                let theirs = model.predict(&xt).unwrap();
                let (r2_ours, r2_theirs) = (crate::eval::metrics::r2(&yt, &ours), crate::eval::metrics::r2(&yt, &theirs));
                assert!((r2_ours - r2_theirs).abs() < 0.05, "{} {family}: R² {r2_theirs} vs vfmbench {r2_ours}", backend.name());
                for (k, row) in xt.iter_rows().enumerate().take(10) {
                    assert!((model.predict_row(row) - theirs[k]).abs() < 1e-9, "{} {family} row {k}", backend.name());
                }
            }
        }
    }

    /// The exact-neighbour backends find vfmbench's neighbours (no ties in
    /// continuous data): equal predictions.
    #[test]
    fn exact_knn_backends_equal_vfmbench() {
        let (x, y) = wave(300, 4);
        let (xt, _) = wave(50, 5);
        for weights in [Weights::Uniform, Weights::Distance] {
            for metric in [Metric::Euclidean, Metric::Manhattan] {
                let params = ModelParams::Knn(KnnParams { weights, metric, ..KnnParams::default() });
                let ours = params.fit(&x, &y, 0).unwrap().predict(&xt).unwrap();
                for backend in [Backend::Smartcore, Backend::Linfa] {
                    let theirs = fit(backend, &params, &x, &y, 0).unwrap().predict(&xt).unwrap();
                    for (a, b) in ours.iter().zip(&theirs) {
                        assert!((a - b).abs() < 1e-9, "{} {weights:?} {metric:?}: {a} vs {b}", backend.name());
                    }
                }
            }
        }
    }

    #[test]
    fn linfa_svr_matches_vfmbench_svr() {
        let (x, y) = wave(300, 6);
        let (xt, _) = wave(100, 7);
        let params = ModelParams::default_for("svr").unwrap();
        let ours = params.fit(&x, &y, 0).unwrap().predict(&xt).unwrap();
        let theirs = fit(Backend::Linfa, &params, &x, &y, 0).unwrap().predict(&xt).unwrap();
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 0.02, "{a} vs {b}");
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let x = Matrix::from_rows(&[vec![1.0], vec![f64::NAN]]);
        for backend in [Backend::Smartcore, Backend::Linfa] {
            let err = fit(backend, &ModelParams::default_for("svr").unwrap(), &x, &[1.0, 2.0], 0).err().unwrap();
            assert!(matches!(err, ModelError::NonFinite { .. }), "{err:?}");
        }
    }
}
