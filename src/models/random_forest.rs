//! Random forest regression, as scikit-learn's `RandomForestRegressor`: the
//! mean prediction of `n_estimators` CART trees ([`super::tree`]), each grown
//! on a bootstrap sample of the training rows.
//!
//! Owns: the bootstrap, the forest's hyper-parameters and the averaging. Must
//! not: grow trees itself (that is `tree`'s job) or draw from anything but the
//! seed it is given.
//!
//! # Semantics (scikit-learn 1.9.1, `sklearn/ensemble/_forest.py`)
//!
//! * Tree `i` draws `n` row indices uniformly with replacement and is grown on
//!   all rows with the draw counts as **sample weights** (`np.bincount`), not on
//!   duplicated rows; rows never drawn have weight 0 and so take no part.
//!   `bootstrap: false` grows every tree on all rows (they then differ only in
//!   how ties between equally good features are broken).
//! * Defaults: `n_estimators=100`, `max_features=1.0` (all features, the
//!   regression default since scikit-learn 1.1), `max_depth=None`,
//!   `min_samples_split=2`, `min_samples_leaf=1`, `bootstrap=True`.
//! * Prediction: the trees' predictions summed in tree order, divided by their
//!   number.
//!
//! Seeds: tree `i` takes its bootstrap draws and then its feature draws from
//! `SeedTree::new(seed).stream("tree/{i}")`. Trees are grown in parallel
//! (rayon) and collected in index order, so the forest does not depend on the
//! thread count. Deviations from scikit-learn: its random numbers (see `tree`),
//! and `min_samples_split` / `min_samples_leaf` are integers only (no
//! fractions); `max_samples`, `oob_score`, `criterion` other than
//! squared error are not offered; targets of magnitude ≥ 2^500 are fitted
//! scaled by a power of two and predicted back (`tree::scale_targets`) where
//! scikit-learn's sums overflow.
//!
//! # Why hand-written
//!
//! smartcore 0.7 has a random forest, but its trees took 0.151 s each
//! (weighted, full depth, random 8,778 × 108 data; scikit-learn 0.131 s) and
//! 0.26 s on the paper data, with no sorting shared between trees and none of
//! scikit-learn's tree semantics (see `tree`). Here every feature is sorted
//! once per forest ([`TreeData`]) — a bootstrap only changes weights — and
//! trees grow in parallel. Measured on the paper data (8,777 training / 2,926
//! test rows, targets x, y, z, yaw; this 2-core machine shared with other
//! builds, medians of 5 runs; scikit-learn 1.9.1 single-threaded, medians of
//! 3): fit 1.05–1.56 CPU s (1.6–2.3 s wall) vs scikit-learn 8.9–15.0 CPU s
//! (13–20 s wall); batch prediction of 2,926 rows 0.044–0.052 CPU s (0.067–0.077
//! s wall) vs 0.067–0.074 (0.098–0.107); one row 21–27 µs. R² within 0.0004
//! and MAE within 0.3 % of scikit-learn's on the same splits (mean of 5).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::tree::{
    block_rows, check_max_depth, check_max_features, present, scale_targets, unscale, MaxFeatures, RawMaxFeatures, RowBlock, Tree, TreeData, TreeParams,
};
use super::{check_fit_input, Family, ModelError, Regressor};
use crate::check::ConfigError;
use crate::check::{Checker, Sp};
use crate::matrix::Matrix;
use crate::rng::{below, SeedTree};

/// Checked hyper-parameters; defaults are scikit-learn's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RandomForestParams {
    /// scikit-learn `n_estimators=100`.
    pub n_estimators: usize,
    /// scikit-learn `max_depth=None` (unlimited).
    pub max_depth: Option<usize>,
    /// scikit-learn `min_samples_split=2`.
    pub min_samples_split: usize,
    /// scikit-learn `min_samples_leaf=1`.
    pub min_samples_leaf: usize,
    /// scikit-learn `max_features=1.0` (all features).
    pub max_features: MaxFeatures,
    /// scikit-learn `bootstrap=True`.
    pub bootstrap: bool,
}

impl Default for RandomForestParams {
    fn default() -> Self {
        RandomForestParams {
            n_estimators: 100,
            max_depth: None,
            min_samples_split: 2,
            min_samples_leaf: 1,
            max_features: MaxFeatures::Fraction(1.0),
            bootstrap: true,
        }
    }
}

impl RandomForestParams {
    fn tree_params(&self) -> TreeParams {
        TreeParams {
            max_depth: self.max_depth,
            min_samples_split: self.min_samples_split,
            min_samples_leaf: self.min_samples_leaf,
            max_features: self.max_features,
        }
    }
}

/// `models: - model: random_forest` keys. `max_depth: null` and
/// `max_features: null` are accepted (both are scikit-learn's `None`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRandomForest {
    pub n_estimators: Option<Sp<i64>>,
    #[serde(default, deserialize_with = "present")]
    pub max_depth: Option<Sp<Option<i64>>>,
    pub min_samples_split: Option<Sp<i64>>,
    pub min_samples_leaf: Option<Sp<i64>>,
    #[serde(default, deserialize_with = "present")]
    pub max_features: Option<Sp<Option<RawMaxFeatures>>>,
    pub bootstrap: Option<Sp<bool>>,
}

/// The random forest family.
pub struct RandomForest;

impl Family for RandomForest {
    const NAME: &'static str = "random_forest";
    const LABEL: &'static str = "RF";
    type Raw = RawRandomForest;
    type Params = RandomForestParams;
    type Model = RandomForestModel;

    fn check(raw: &RawRandomForest, ck: &Checker, key: &str) -> Result<RandomForestParams, ConfigError> {
        let d = RandomForestParams::default();
        Ok(RandomForestParams {
            n_estimators: ck.count_in(&format!("{key}.n_estimators"), &raw.n_estimators, d.n_estimators, 1, 100_000)?,
            max_depth: check_max_depth(ck, &format!("{key}.max_depth"), &raw.max_depth, d.max_depth)?,
            min_samples_split: ck.count_in(&format!("{key}.min_samples_split"), &raw.min_samples_split, d.min_samples_split, 2, usize::MAX)?,
            min_samples_leaf: ck.count_in(&format!("{key}.min_samples_leaf"), &raw.min_samples_leaf, d.min_samples_leaf, 1, usize::MAX)?,
            max_features: check_max_features(ck, &format!("{key}.max_features"), &raw.max_features, d.max_features)?,
            bootstrap: ck.bool_or(&raw.bootstrap, d.bootstrap),
        })
    }

    fn fit(params: &RandomForestParams, x: &Matrix, y: &[f64], seed: u64) -> Result<RandomForestModel, ModelError> {
        check_fit_input(Self::NAME, x, y, Self::min_rows(params).0)?;
        params.max_features.resolve(x.cols()).map_err(|message| ModelError::Backend { family: Self::NAME, message })?;
        let data = TreeData::new(Self::NAME, x)?;
        let (y, y_exp) = scale_targets(y);
        let y = &y[..];
        let tp = params.tree_params();
        let n = x.rows();
        let seeds = SeedTree::new(seed);
        let trees = (0..params.n_estimators)
            .into_par_iter()
            .map(|i| {
                let mut rng = seeds.stream(&format!("tree/{i}"));
                let counts = params.bootstrap.then(|| bootstrap_counts(&mut rng, n));
                Tree::fit_prepared(&tp, &data, y, counts.as_deref(), &mut rng, false)
            })
            .collect::<Result<Vec<Tree>, ModelError>>()?;
        Ok(RandomForestModel { params: params.clone(), trees, n_features: x.cols(), y_exp })
    }
}

/// `n` draws of `0..n` with replacement, as counts per row (scikit-learn's
/// `randint(0, n, n)` then `bincount`).
pub fn bootstrap_counts(rng: &mut crate::rng::StreamRng, n: usize) -> Vec<f64> {
    let mut counts = vec![0.0; n];
    for _ in 0..n {
        counts[below(rng, n as u64) as usize] += 1.0;
    }
    counts
}

/// A fitted forest.
pub struct RandomForestModel {
    params: RandomForestParams,
    trees: Vec<Tree>,
    n_features: usize,
    /// The trees predict `y · 2^-y_exp` (see `tree::scale_targets`).
    y_exp: i32,
}

impl RandomForestModel {
    pub fn params(&self) -> &RandomForestParams {
        &self.params
    }

    pub fn trees(&self) -> &[Tree] {
        &self.trees
    }
}

impl Regressor for RandomForestModel {
    fn n_features(&self) -> usize {
        self.n_features
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.n_features);
        unscale(Tree::sum_many(&self.trees, row) / self.trees.len() as f64, self.y_exp)
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        let rows = block_rows(x.rows());
        out.par_chunks_mut(rows).enumerate().for_each(|(b, o)| {
            let block = RowBlock::new(x, b * rows, o.len());
            let mut one = vec![0.0; o.len()];
            // Summed in tree order, as `predict_row` does.
            for t in &self.trees {
                t.predict_block(&block, &mut one);
                o.iter_mut().zip(&one).for_each(|(v, p)| *v += p);
            }
            let nt = self.trees.len() as f64;
            o.iter_mut().for_each(|v| *v = unscale(*v / nt, self.y_exp));
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::uniform01;
    use std::path::Path;

    fn data(seed: u64, n: usize, p: usize) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("rf-data");
        let x = Matrix::from_vec(n, p, (0..n * p).map(|_| if uniform01(&mut r) < 0.6 { 0.0 } else { uniform01(&mut r) }).collect());
        let y = (0..n).map(|i| 4.0 * x.get(i, 0) - x.get(i, p - 1) + 0.1 * uniform01(&mut r)).collect();
        (x, y)
    }

    fn small() -> RandomForestParams {
        RandomForestParams { n_estimators: 12, ..RandomForestParams::default() }
    }

    #[test]
    fn bootstrap_draws_n_rows_with_replacement_as_weights() {
        let mut r = SeedTree::new(1).stream("b");
        let n = 20_000;
        let c = bootstrap_counts(&mut r, n);
        assert_eq!(c.iter().sum::<f64>(), n as f64);
        assert!(c.iter().all(|&v| v >= 0.0 && v.fract() == 0.0));
        // P(row never drawn) = (1 − 1/n)^n → e^−1 = 0.368.
        let unused = c.iter().filter(|&&v| v == 0.0).count() as f64 / n as f64;
        assert!((unused - (-1.0f64).exp()).abs() < 0.01, "{unused}");
        // Tree i is the tree grown with the counts drawn from stream tree/i.
        let (x, y) = data(2, 200, 5);
        let m = RandomForest::fit(&small(), &x, &y, 7).unwrap();
        let data = TreeData::new("t", &x).unwrap();
        for i in [0, 5, 11] {
            let mut rng = SeedTree::new(7).stream(&format!("tree/{i}"));
            let w = bootstrap_counts(&mut rng, 200);
            let t = Tree::fit_prepared(&small().tree_params(), &data, &y, Some(&w), &mut rng, false).unwrap();
            assert_eq!(&t, &m.trees()[i]);
        }
        // Trees differ from each other, and predictions are their mean.
        assert_ne!(m.trees()[0], m.trees()[1]);
        let row = x.row(3);
        let mean = m.trees().iter().map(|t| t.predict_one(row)).sum::<f64>() / 12.0;
        assert_eq!(m.predict_row(row), mean);
    }

    #[test]
    fn without_bootstrap_every_tree_fits_all_rows() {
        let (mut x, y) = data(3, 150, 4);
        (0..150).for_each(|i| x.set(i, 1, i as f64)); // distinct rows
        let p = RandomForestParams { bootstrap: false, n_estimators: 3, ..RandomForestParams::default() };
        let m = RandomForest::fit(&p, &x, &y, 0).unwrap();
        for t in m.trees() {
            assert!(x.iter_rows().zip(&y).all(|(r, &v)| (t.predict_one(r) - v).abs() < 1e-9));
        }
    }

    #[test]
    fn same_seed_same_forest_whatever_the_thread_count() {
        let (x, y) = data(4, 300, 6);
        let (q, _) = data(5, 100, 6);
        let a = RandomForest::fit(&small(), &x, &y, 11).unwrap();
        let pa = a.predict(&q).unwrap();
        assert_eq!(RandomForest::fit(&small(), &x, &y, 11).unwrap().predict(&q).unwrap(), pa);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let b = one.install(|| RandomForest::fit(&small(), &x, &y, 11).unwrap());
        assert_eq!(b.trees(), a.trees());
        assert_eq!(one.install(|| b.predict(&q).unwrap()), pa);
        let rows: Vec<f64> = q.iter_rows().map(|r| a.predict_row(r)).collect();
        assert_eq!(rows, pa, "batch and single-row predictions agree exactly");
        assert_ne!(RandomForest::fit(&small(), &x, &y, 12).unwrap().predict(&q).unwrap(), pa);
    }

    #[test]
    fn estimator_checks() {
        let p = small();
        let one_row = Matrix::from_rows(&[[1.0, 2.0]]);
        assert_eq!(RandomForest::fit(&p, &one_row, &[1.0], 0).err(), Some(ModelError::TooFewRows { family: "random_forest", needed: 2, got: 1 }));
        let mut x = Matrix::from_rows(&[[1.0, 2.0], [2.0, 1.0], [3.0, 3.0]]);
        x.set(1, 1, f64::NAN);
        assert!(matches!(RandomForest::fit(&p, &x, &[1.0, 2.0, 3.0], 0), Err(ModelError::NonFinite { row: 1, col: 1, .. })));
        x.set(1, 1, f64::INFINITY);
        assert!(matches!(RandomForest::fit(&p, &x, &[1.0, 2.0, 3.0], 0), Err(ModelError::NonFinite { .. })));
        x.set(1, 1, 0.0);
        assert!(matches!(RandomForest::fit(&p, &x, &[1.0, f64::NAN, 3.0], 0), Err(ModelError::NonFinite { what: "y", .. })));
        let too_many = RandomForestParams { max_features: MaxFeatures::Count(3), ..small() };
        assert!(matches!(RandomForest::fit(&too_many, &x, &[1.0, 2.0, 3.0], 0), Err(ModelError::Backend { .. })));
        // Constant target → that constant; one feature works.
        let x1 = Matrix::from_rows(&(0..30).map(|i| [i as f64]).collect::<Vec<_>>());
        let c = RandomForest::fit(&p, &x1, &[2.5; 30], 0).unwrap();
        assert_eq!(c.predict(&Matrix::from_rows(&[[-4.0], [100.0]])).unwrap(), vec![2.5, 2.5]);
        let y1: Vec<f64> = (0..30).map(|i| if i < 15 { 0.0 } else { 10.0 }).collect();
        let m = RandomForest::fit(&p, &x1, &y1, 0).unwrap();
        assert_eq!(m.predict(&Matrix::from_rows(&[[0.0], [29.0]])).unwrap(), vec![0.0, 10.0]);
        assert!(matches!(m.predict(&Matrix::from_rows(&[[f64::NAN]])), Err(ModelError::NonFinite { .. })));
        assert!(matches!(m.predict(&Matrix::from_rows(&[[1.0, 2.0]])), Err(ModelError::FeatureCount { .. })));
    }

    fn check(src: &str) -> Result<RandomForestParams, ConfigError> {
        let raw: RawRandomForest = serde_saphyr::from_str(src).unwrap();
        RandomForest::check(&raw, &Checker::new(Path::new("e.yaml"), src), "models[0]")
    }

    #[test]
    fn yaml_params() {
        assert_eq!(check("{}").unwrap(), RandomForestParams::default());
        let p = check("n_estimators: 10\nmax_depth: 8\nmin_samples_split: 4\nmin_samples_leaf: 2\nmax_features: sqrt\nbootstrap: false\n").unwrap();
        assert_eq!(
            p,
            RandomForestParams {
                n_estimators: 10,
                max_depth: Some(8),
                min_samples_split: 4,
                min_samples_leaf: 2,
                max_features: MaxFeatures::Sqrt,
                bootstrap: false
            }
        );
        assert_eq!(check("max_depth: null\nmax_features: null\n").unwrap().max_depth, None);
        assert_eq!(check("max_features: null\n").unwrap().max_features, MaxFeatures::All);
        for (src, key) in [
            ("n_estimators: 0", "models[0].n_estimators"),
            ("n_estimators: 100001", "models[0].n_estimators"),
            ("max_depth: 0", "models[0].max_depth"),
            ("max_depth: -2", "models[0].max_depth"),
            ("min_samples_split: 1", "models[0].min_samples_split"),
            ("min_samples_leaf: 0", "models[0].min_samples_leaf"),
            ("max_features: 0", "models[0].max_features"),
            ("max_features: 1.5", "models[0].max_features"),
            ("max_features: auto", "models[0].max_features"),
        ] {
            let e = check(src).unwrap_err();
            assert_eq!(e.key(), Some(key), "{src}");
            assert_eq!(e.pos.line, 1, "{src}");
            assert!(e.to_string().contains("e.yaml:1:"), "{e}");
        }
        assert!(serde_saphyr::from_str::<RawRandomForest>("n_trees: 5\n").is_err(), "unknown keys are refused");
    }

    #[test]
    fn registered_as_random_forest() {
        let yaml = "models:\n  - model: random_forest\n    n_estimators: 7\n    max_depth: null\n";
        let exp = crate::config::parse(yaml, Path::new("e.yaml")).unwrap();
        assert_eq!(exp.models[0].params.label(), "RF");
        assert_eq!(exp.models[0].params, crate::models::ModelParams::RandomForest(RandomForestParams { n_estimators: 7, ..RandomForestParams::default() }));
    }
}
