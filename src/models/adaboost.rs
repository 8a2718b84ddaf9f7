//! AdaBoost.R2 regression (Drucker 1997), as scikit-learn's
//! `AdaBoostRegressor`: regression trees ([`super::tree`]) fitted one after
//! another on weighted resamples of the training rows, each row's weight
//! growing with its error, and predicting the weighted median of the trees.
//!
//! Owns: the boosting loop, the resampling, the estimator weights, the weighted
//! median. Must not: grow trees itself (that is `tree`'s job) or draw from
//! anything but the seed it is given.
//!
//! # Semantics (scikit-learn 1.9.1, `sklearn/ensemble/_weight_boosting.py`)
//!
//! Sample weights start at `1/n`. Round `i` of `n_estimators`:
//! 1. clip the weights to at least `f64::EPSILON`;
//! 2. draw `n` rows with replacement with probabilities = the weights, by
//!    inverse CDF as numpy's `choice(p=…)`: `cdf = cumsum(w) / cdf[-1]`, row =
//!    the first with `cdf > u` for `u` uniform in [0, 1);
//! 3. fit a tree (`DecisionTreeRegressor(max_depth=3)` by default) on the drawn
//!    rows and predict every training row; error `e = |pred − y| / max`, then
//!    `e²` for `loss: square` or `1 − exp(−e)` for `loss: exponential`;
//! 4. `err = Σ w·e`. If `err <= 0`: keep the tree with weight 1 and stop. If
//!    `err >= 0.5`: stop, discarding the tree unless it is the only one (it is
//!    then kept with weight 0). Else `β = err/(1−err)`, tree weight
//!    `learning_rate · ln(1/β)`, and (except after the last round)
//!    `w ← w · β^((1−e)·learning_rate)`; stop if `Σw` is not finite or `<= 0`,
//!    else renormalise.
//!
//! Prediction (`_get_median_predict`): sort the trees' predictions, accumulate
//! their weights in that order, and return the first prediction whose
//! cumulative weight reaches half the total.
//!
//! The tree of a round is grown on the distinct drawn rows with their draw
//! counts as sample weights. For this criterion that is the same tree as on
//! the duplicated rows (every sum is the same, and with `min_samples_leaf=1`
//! no count-based rule can tell the two apart: a node holding one distinct row
//! has zero impurity either way), and it is faster.
//!
//! Seeds: round `i` draws its resample and its tree's feature order from
//! `SeedTree::new(seed).stream("round/{i}")`. Rounds are sequential; inside a
//! round, large tree nodes search features in parallel with an order-fixed
//! reduction, so the model does not depend on the thread count. Deviations:
//! scikit-learn's random numbers (see `tree`); the base tree's other
//! hyper-parameters stay at scikit-learn's defaults; targets of magnitude
//! ≥ 2^500 are fitted scaled by a power of two and predicted back
//! (`tree::scale_targets`) where scikit-learn's sums overflow.
//!
//! # Why hand-written
//!
//! smartcore has no AdaBoost, and its depth-3 trees took 0.032 s each on
//! random 8,778 × 108 data (scikit-learn 0.034 s), 0.044 s on the paper data.
//! Here the features are sorted once per fit and shared by every round
//! ([`TreeData`]). Measured on the paper data (8,777 training / 2,926 test
//! rows; this 2-core machine shared with other builds; medians of 5 runs vs
//! scikit-learn 1.9.1's medians of 5 (depth 3) and 3 (full depth)): depth 3,
//! fit 0.018–0.062 CPU s vs 0.23–0.77, prediction 1–2 ms vs 4–14 ms, one row
//! 0.1–0.6 µs; full-depth base trees, fit 0.35–0.72 CPU s vs 4.4–10.6,
//! prediction 0.023–0.027 s vs 0.045–0.050, one row 6–9 µs. R² within 0.004
//! of scikit-learn's (mean over 20 seeds, depth 3) and within 0.006 (5 splits,
//! full depth).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::tree::{block_rows, check_max_depth, present, scale_targets, unscale, RowBlock, Tree, TreeData, TreeParams};
use super::{check_fit_input, Family, ModelError, Regressor};
use crate::check::ConfigError;
use crate::check::{Checker, Interval, Sp};
use crate::matrix::Matrix;
use crate::rng::{uniform01, SeedTree, StreamRng};

/// How a row's error is turned into a loss in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// scikit-learn default `loss='linear'`: `e`.
    Linear,
    /// `e²`.
    Square,
    /// `1 − exp(−e)`.
    Exponential,
}

/// Checked hyper-parameters; defaults are scikit-learn's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdaBoostParams {
    /// scikit-learn `n_estimators=50`.
    pub n_estimators: usize,
    /// scikit-learn `learning_rate=1.0`.
    pub learning_rate: f64,
    /// scikit-learn `loss='linear'`.
    pub loss: Loss,
    /// The base tree's depth: scikit-learn's default estimator is
    /// `DecisionTreeRegressor(max_depth=3)`; `None` = unlimited.
    pub max_depth: Option<usize>,
}

impl Default for AdaBoostParams {
    fn default() -> Self {
        AdaBoostParams { n_estimators: 50, learning_rate: 1.0, loss: Loss::Linear, max_depth: Some(3) }
    }
}

/// `models: - model: adaboost` keys. `max_depth: null` means unlimited depth;
/// leaving it out means 3.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAdaBoost {
    pub n_estimators: Option<Sp<i64>>,
    pub learning_rate: Option<Sp<f64>>,
    pub loss: Option<Sp<String>>,
    #[serde(default, deserialize_with = "present")]
    pub max_depth: Option<Sp<Option<i64>>>,
}

/// The AdaBoost family.
pub struct AdaBoost;

impl Family for AdaBoost {
    const NAME: &'static str = "adaboost";
    const LABEL: &'static str = "AdaBoost";
    type Raw = RawAdaBoost;
    type Params = AdaBoostParams;
    type Model = AdaBoostModel;

    fn check(raw: &RawAdaBoost, ck: &Checker, key: &str) -> Result<AdaBoostParams, ConfigError> {
        let d = AdaBoostParams::default();
        let loss = match ck.choice(&format!("{key}.loss"), &raw.loss, "linear", &["linear", "square", "exponential"])? {
            "square" => Loss::Square,
            "exponential" => Loss::Exponential,
            _ => Loss::Linear,
        };
        Ok(AdaBoostParams {
            n_estimators: ck.count_in(&format!("{key}.n_estimators"), &raw.n_estimators, d.n_estimators, 1, 100_000)?,
            learning_rate: ck.f64_in(&format!("{key}.learning_rate"), &raw.learning_rate, d.learning_rate, Interval::POSITIVE)?,
            loss,
            max_depth: check_max_depth(ck, &format!("{key}.max_depth"), &raw.max_depth, d.max_depth)?,
        })
    }

    fn fit(params: &AdaBoostParams, x: &Matrix, y: &[f64], seed: u64) -> Result<AdaBoostModel, ModelError> {
        check_fit_input(Self::NAME, x, y, Self::min_rows(params).0)?;
        let data = TreeData::new(Self::NAME, x)?;
        let (y, y_exp) = scale_targets(y);
        let y = &y[..];
        let tp = TreeParams { max_depth: params.max_depth, ..TreeParams::default() };
        let n = x.rows();
        let seeds = SeedTree::new(seed);
        let lr = params.learning_rate;
        let mut w = vec![1.0 / n as f64; n];
        let mut trees: Vec<Tree> = Vec::new();
        let mut weights: Vec<f64> = Vec::new();
        let mut errors: Vec<f64> = Vec::new();
        let mut cdf = vec![0.0; n];
        for round in 0..params.n_estimators {
            for v in w.iter_mut() {
                *v = v.max(f64::EPSILON);
            }
            let mut rng = seeds.stream(&format!("round/{round}"));
            let counts = weighted_resample_counts(&mut rng, &w, &mut cdf);
            let tree = Tree::fit_prepared(&tp, &data, y, Some(&counts), &mut rng, true)?;
            let pred = tree.predict_batch(x);
            let mut e: Vec<f64> = pred.iter().zip(y).map(|(p, t)| (p - t).abs()).collect();
            let e_max = e.iter().fold(0.0f64, |a, &b| a.max(b));
            if e_max != 0.0 {
                e.iter_mut().for_each(|v| *v /= e_max);
            }
            match params.loss {
                Loss::Linear => {}
                Loss::Square => e.iter_mut().for_each(|v| *v *= *v),
                Loss::Exponential => e.iter_mut().for_each(|v| *v = 1.0 - (-*v).exp()),
            }
            let err: f64 = w.iter().zip(&e).map(|(a, b)| a * b).sum();
            if err <= 0.0 {
                trees.push(tree);
                weights.push(1.0);
                errors.push(0.0);
                break;
            }
            if err >= 0.5 {
                if trees.is_empty() {
                    trees.push(tree);
                    weights.push(0.0);
                    errors.push(err);
                }
                break;
            }
            let beta = err / (1.0 - err);
            trees.push(tree);
            weights.push(lr * (1.0 / beta).ln());
            errors.push(err);
            if round + 1 < params.n_estimators {
                for (wi, ei) in w.iter_mut().zip(&e) {
                    *wi *= beta.powf((1.0 - ei) * lr);
                }
            }
            let total: f64 = w.iter().sum();
            if !total.is_finite() || total <= 0.0 {
                break;
            }
            if round + 1 < params.n_estimators {
                w.iter_mut().for_each(|v| *v /= total);
            }
        }
        Ok(AdaBoostModel { params: params.clone(), trees, weights, errors, n_features: x.cols(), y_exp })
    }
}

/// `n = w.len()` draws with replacement, row `i` with probability
/// `w[i] / Σw`, as counts per row: numpy's `choice(n, n, p=w)` — cumulative
/// sum, normalised by its last value, then for each uniform `u` the first row
/// whose cumulative value exceeds `u`. `cdf` is scratch of length `n`.
pub fn weighted_resample_counts(rng: &mut StreamRng, w: &[f64], cdf: &mut [f64]) -> Vec<f64> {
    let n = w.len();
    let mut acc = 0.0;
    for (c, &v) in cdf.iter_mut().zip(w) {
        acc += v;
        *c = acc;
    }
    let last = cdf[n - 1];
    cdf.iter_mut().for_each(|c| *c /= last);
    let mut counts = vec![0.0; n];
    for _ in 0..n {
        counts[choose(cdf, uniform01(rng))] += 1.0;
    }
    counts
}

/// numpy's `cdf.searchsorted(u, side='right')`: the first row whose
/// cumulative value exceeds `u` (clamped to the last row).
fn choose(cdf: &[f64], u: f64) -> usize {
    cdf.partition_point(|&c| c <= u).min(cdf.len() - 1)
}

/// A fitted AdaBoost ensemble.
pub struct AdaBoostModel {
    params: AdaBoostParams,
    trees: Vec<Tree>,
    weights: Vec<f64>,
    errors: Vec<f64>,
    n_features: usize,
    /// The trees predict `y · 2^-y_exp` (see `tree::scale_targets`).
    y_exp: i32,
}

/// Estimators up to which the weighted median sorts on the stack.
const STACK: usize = 64;

/// scikit-learn's `_get_median_predict` for one row: `(prediction, weight)`
/// pairs sorted by prediction, first whose cumulative weight `>= total / 2`.
pub fn weighted_median(pw: &mut [(f64, f64)]) -> f64 {
    pw.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = {
        let mut s = 0.0;
        for &(_, w) in pw.iter() {
            s += w;
        }
        s
    };
    let mut cum = 0.0;
    for &(p, w) in pw.iter() {
        cum += w;
        if cum >= 0.5 * total {
            return p;
        }
    }
    pw.last().map_or(f64::NAN, |l| l.0)
}

impl AdaBoostModel {
    pub fn params(&self) -> &AdaBoostParams {
        &self.params
    }

    pub fn trees(&self) -> &[Tree] {
        &self.trees
    }

    /// The estimator weights (scikit-learn's `estimator_weights_` of the kept trees).
    pub fn estimator_weights(&self) -> &[f64] {
        &self.weights
    }

    /// The estimator errors (scikit-learn's `estimator_errors_` of the kept trees).
    pub fn estimator_errors(&self) -> &[f64] {
        &self.errors
    }

    fn median_of(&self, row: &[f64], preds: &mut [f64], buf: &mut [(f64, f64)]) -> f64 {
        Tree::predict_many(&self.trees, row, preds);
        for ((b, &p), &w) in buf.iter_mut().zip(preds.iter()).zip(&self.weights) {
            *b = (p, w);
        }
        unscale(weighted_median(buf), self.y_exp)
    }
}

impl Regressor for AdaBoostModel {
    fn n_features(&self) -> usize {
        self.n_features
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.n_features);
        let k = self.trees.len();
        if k <= STACK {
            let (mut preds, mut buf) = ([0.0; STACK], [(0.0, 0.0); STACK]);
            self.median_of(row, &mut preds[..k], &mut buf[..k])
        } else {
            self.median_of(row, &mut vec![0.0; k], &mut vec![(0.0, 0.0); k])
        }
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let k = self.trees.len();
        let mut out = vec![0.0; x.rows()];
        let rows = block_rows(x.rows());
        out.par_chunks_mut(rows).enumerate().for_each(|(b, o)| {
            let block = RowBlock::new(x, b * rows, o.len());
            let n = o.len();
            // preds[t * n + r]: tree t on row r.
            let mut preds = vec![0.0; k * n];
            for (tree, p) in self.trees.iter().zip(preds.chunks_mut(n)) {
                tree.predict_block(&block, p);
            }
            let mut buf = vec![(0.0, 0.0); k];
            for (r, v) in o.iter_mut().enumerate() {
                for (t, bt) in buf.iter_mut().enumerate() {
                    *bt = (preds[t * n + r], self.weights[t]);
                }
                *v = unscale(weighted_median(&mut buf), self.y_exp);
            }
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn data(seed: u64, n: usize, p: usize) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("ada-data");
        let x = Matrix::from_vec(n, p, (0..n * p).map(|_| if uniform01(&mut r) < 0.5 { 0.0 } else { uniform01(&mut r) }).collect());
        let y = (0..n).map(|i| 4.0 * x.get(i, 0) - 2.0 * x.get(i, p - 1) + 0.2 * uniform01(&mut r)).collect();
        (x, y)
    }

    #[test]
    fn weighted_median_hand_cases() {
        // Sorted: 1 (0.4), 2 (0.2), 3 (0.1), 5 (0.3); cumulative 0.4, 0.6, 0.7, 1.0;
        // the first reaching 0.5 · 1.0 is 0.6 → 2 (numpy's formula gives 2 too).
        assert_eq!(weighted_median(&mut [(3.0, 0.1), (1.0, 0.4), (2.0, 0.2), (5.0, 0.3)]), 2.0);
        // Exactly half: `>=` stops at the lower one.
        assert_eq!(weighted_median(&mut [(9.0, 0.5), (1.0, 0.5)]), 1.0);
        // Ties of value; a lone estimator of weight 0 (the err >= 0.5 first round).
        assert_eq!(weighted_median(&mut [(4.0, 0.2), (4.0, 0.2), (1.0, 0.6)]), 1.0);
        assert_eq!(weighted_median(&mut [(7.0, 0.0)]), 7.0);
    }

    #[test]
    fn resampling_is_numpy_choice() {
        // cdf = [0.2, 0.5, 1.0]: searchsorted(side='right') of 0, 0.2, 0.2000001, 0.5, 0.99.
        let cdf = [0.2, 0.5, 1.0];
        let got: Vec<usize> = [0.0, 0.2, 0.2000001, 0.5, 0.99].iter().map(|&u| choose(&cdf, u)).collect();
        assert_eq!(got, vec![0, 1, 1, 2, 2]);
        // Frequencies follow the weights; a zero weight is never drawn.
        let w = [0.0, 0.25, 0.75];
        let mut r = SeedTree::new(3).stream("c");
        let mut tot = [0.0; 3];
        for _ in 0..2000 {
            let c = weighted_resample_counts(&mut r, &w, &mut [0.0; 3]);
            assert_eq!(c.iter().sum::<f64>(), 3.0);
            tot.iter_mut().zip(&c).for_each(|(t, v)| *t += v);
        }
        assert_eq!(tot[0], 0.0);
        assert!((tot[2] / 6000.0 - 0.75).abs() < 0.02, "{tot:?}");
    }

    #[test]
    fn stops_when_perfect_keeping_that_tree_with_weight_one() {
        // y = 10·x on a binary x: any resample holding both values fits exactly.
        let x = Matrix::from_rows(&(0..20).map(|i| [(i % 2) as f64]).collect::<Vec<_>>());
        let y: Vec<f64> = (0..20).map(|i| 10.0 * (i % 2) as f64).collect();
        let m = AdaBoost::fit(&AdaBoostParams::default(), &x, &y, 0).unwrap();
        assert_eq!(m.trees().len(), 1);
        assert_eq!(m.estimator_weights(), &[1.0]);
        assert_eq!(m.estimator_errors(), &[0.0]);
        assert_eq!(m.predict(&x).unwrap(), y);
    }

    #[test]
    fn stops_when_error_reaches_half() {
        // A constant feature: every tree predicts its resample's mean; y = 0/1
        // half and half, so every normalised error is about 1 → err >= 0.5 at
        // once, and the lone tree is kept with weight 0.
        let x = Matrix::from_rows(&[[1.0]; 40]);
        let y: Vec<f64> = (0..40).map(|i| (i % 2) as f64).collect();
        let m = AdaBoost::fit(&AdaBoostParams::default(), &x, &y, 0).unwrap();
        assert_eq!(m.trees().len(), 1);
        assert_eq!(m.estimator_weights(), &[0.0]);
        assert!(m.estimator_errors()[0] >= 0.5);
        let p = m.predict(&x).unwrap();
        assert!(p.iter().all(|&v| v == p[0] && v > 0.0 && v < 1.0));
        // Noise targets and stumps: boosting stops early, the round that reached
        // 0.5 is discarded, every kept tree has err < 0.5 and weight
        // lr · ln((1 − err) / err) > 0.
        let (x, _) = data(8, 300, 3);
        let mut r = SeedTree::new(9).stream("noise");
        let y: Vec<f64> = (0..300).map(|_| uniform01(&mut r)).collect();
        let p = AdaBoostParams { max_depth: Some(1), learning_rate: 0.5, ..AdaBoostParams::default() };
        let m = AdaBoost::fit(&p, &x, &y, 1).unwrap();
        assert!(m.trees().len() > 1 && m.trees().len() < 50, "{}", m.trees().len());
        for (&w, &e) in m.estimator_weights().iter().zip(m.estimator_errors()) {
            assert!(e > 0.0 && e < 0.5);
            assert!((w - 0.5 * ((1.0 - e) / e).ln()).abs() < 1e-12);
        }
    }

    #[test]
    fn boosting_fits_the_default_depth_and_the_loss_options() {
        let (x, y) = data(1, 400, 5);
        let m = AdaBoost::fit(&AdaBoostParams::default(), &x, &y, 3).unwrap();
        assert!(m.trees().iter().all(|t| t.depth() <= 3));
        assert!(m.trees().len() > 5);
        let full = AdaBoost::fit(&AdaBoostParams { max_depth: None, n_estimators: 5, ..AdaBoostParams::default() }, &x, &y, 3).unwrap();
        assert!(full.trees().iter().any(|t| t.depth() > 3));
        let r2 = |m: &AdaBoostModel| {
            let p = m.predict(&x).unwrap();
            let mean = y.iter().sum::<f64>() / y.len() as f64;
            1.0 - p.iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / y.iter().map(|b| (b - mean).powi(2)).sum::<f64>()
        };
        assert!(r2(&m) > 0.8, "{}", r2(&m));
        for loss in [Loss::Square, Loss::Exponential] {
            let l = AdaBoost::fit(&AdaBoostParams { loss, ..AdaBoostParams::default() }, &x, &y, 3).unwrap();
            assert!(r2(&l) > 0.8);
            assert_ne!(l.estimator_errors(), m.estimator_errors());
        }
    }

    #[test]
    fn same_seed_same_model_whatever_the_thread_count() {
        // Large enough for the tree's parallel split search to engage.
        let (x, y) = data(2, 6000, 48);
        let (q, _) = data(3, 200, 48);
        let p = AdaBoostParams { n_estimators: 6, ..AdaBoostParams::default() };
        let a = AdaBoost::fit(&p, &x, &y, 5).unwrap();
        let pa = a.predict(&q).unwrap();
        assert_eq!(AdaBoost::fit(&p, &x, &y, 5).unwrap().predict(&q).unwrap(), pa);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let b = one.install(|| AdaBoost::fit(&p, &x, &y, 5).unwrap());
        assert_eq!(b.trees(), a.trees());
        assert_eq!(b.estimator_weights(), a.estimator_weights());
        assert_eq!(one.install(|| b.predict(&q).unwrap()), pa);
        let rows: Vec<f64> = q.iter_rows().map(|r| a.predict_row(r)).collect();
        assert_eq!(rows, pa, "batch and single-row predictions agree exactly");
        assert_ne!(AdaBoost::fit(&p, &x, &y, 6).unwrap().predict(&q).unwrap(), pa);
    }

    #[test]
    fn estimator_checks() {
        let p = AdaBoostParams::default();
        assert_eq!(AdaBoost::fit(&p, &Matrix::from_rows(&[[1.0]]), &[1.0], 0).err(), Some(ModelError::TooFewRows { family: "adaboost", needed: 2, got: 1 }));
        let nan = Matrix::from_rows(&[[1.0], [f64::NAN], [2.0]]);
        assert!(matches!(AdaBoost::fit(&p, &nan, &[1.0, 2.0, 3.0], 0), Err(ModelError::NonFinite { row: 1, .. })));
        let inf = Matrix::from_rows(&[[1.0], [f64::NEG_INFINITY], [2.0]]);
        assert!(matches!(AdaBoost::fit(&p, &inf, &[1.0, 2.0, 3.0], 0), Err(ModelError::NonFinite { .. })));
        let x1 = Matrix::from_rows(&(0..30).map(|i| [i as f64]).collect::<Vec<_>>());
        let c = AdaBoost::fit(&p, &x1, &[-1.5; 30], 0).unwrap();
        assert_eq!(c.predict(&Matrix::from_rows(&[[-4.0], [100.0]])).unwrap(), vec![-1.5, -1.5]);
        let y1: Vec<f64> = (0..30).map(|i| if i < 15 { 0.0 } else { 10.0 }).collect();
        let m = AdaBoost::fit(&p, &x1, &y1, 0).unwrap();
        assert_eq!(m.predict(&Matrix::from_rows(&[[0.0], [29.0]])).unwrap(), vec![0.0, 10.0]);
        assert!(matches!(m.predict(&Matrix::from_rows(&[[f64::INFINITY]])), Err(ModelError::NonFinite { .. })));
        assert!(matches!(m.predict(&Matrix::from_rows(&[[1.0, 2.0]])), Err(ModelError::FeatureCount { .. })));
    }

    fn check(src: &str) -> Result<AdaBoostParams, ConfigError> {
        let raw: RawAdaBoost = serde_saphyr::from_str(src).unwrap();
        AdaBoost::check(&raw, &Checker::new(Path::new("e.yaml"), src), "models[1]")
    }

    #[test]
    fn yaml_params_and_the_max_depth_tri_state() {
        assert_eq!(check("{}").unwrap(), AdaBoostParams::default());
        assert_eq!(check("{}").unwrap().max_depth, Some(3), "absent = scikit-learn's default base tree");
        assert_eq!(check("max_depth: null\n").unwrap().max_depth, None, "null = unlimited");
        assert_eq!(check("max_depth: 6\n").unwrap().max_depth, Some(6));
        let p = check("n_estimators: 20\nlearning_rate: 0.5\nloss: square\n").unwrap();
        assert_eq!(p, AdaBoostParams { n_estimators: 20, learning_rate: 0.5, loss: Loss::Square, max_depth: Some(3) });
        assert_eq!(check("loss: exponential\nlearning_rate: 2\n").unwrap().loss, Loss::Exponential);
        for (src, key) in [
            ("n_estimators: 0", "models[1].n_estimators"),
            ("n_estimators: -3", "models[1].n_estimators"),
            ("n_estimators: 100001", "models[1].n_estimators"),
            ("learning_rate: 0", "models[1].learning_rate"),
            ("learning_rate: -0.1", "models[1].learning_rate"),
            ("loss: huber", "models[1].loss"),
            ("max_depth: 0", "models[1].max_depth"),
            ("max_depth: -1", "models[1].max_depth"),
        ] {
            let e = check(src).unwrap_err();
            assert_eq!(e.key(), Some(key), "{src}");
            assert_eq!(e.pos.line, 1, "{src}");
        }
        assert!(serde_saphyr::from_str::<RawAdaBoost>("estimator: tree\n").is_err(), "unknown keys are refused");
    }

    #[test]
    fn registered_as_adaboost_with_null_depth_through_the_experiment_parser() {
        let yaml = "models:\n  - model: adaboost\n  - model: adaboost\n    name: adaboost_full\n    max_depth: null\n";
        let exp = crate::config::parse(yaml, Path::new("e.yaml")).unwrap();
        assert_eq!(exp.models[0].params, crate::models::ModelParams::AdaBoost(AdaBoostParams::default()));
        assert_eq!(exp.models[1].params, crate::models::ModelParams::AdaBoost(AdaBoostParams { max_depth: None, ..AdaBoostParams::default() }));
        assert_eq!(exp.models[1].params.label(), "AdaBoost");
        let bad = "models:\n  - model: adaboost\n    max_depth: 0\n";
        let e = crate::config::parse(bad, Path::new("e.yaml")).unwrap_err();
        assert_eq!(e.key(), Some("models[0].max_depth"));
        assert_eq!((e.pos.line, e.pos.col), (3, 16));
    }
}
