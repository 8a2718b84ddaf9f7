//! k-nearest-neighbours regression, as scikit-learn's `KNeighborsRegressor`:
//! the prediction is the mean (or inverse-distance-weighted mean) of the targets
//! of the `n_neighbors` training rows closest to the query.
//!
//! # Why hand-written
//!
//! smartcore 0.7's `KNNRegressor` (linear search) took 10.1 s to predict 2,925
//! rows against 8,778 × 108 here, scikit-learn 0.13 s. This file finds the exact
//! same neighbours as an exhaustive search, fast:
//!
//! 1. **Screen**, keeping the `2k + 8` best candidates, one of two ways:
//!    - *sparse* (most entries equal one base row, as the paper's features:
//!      a frame sees ~1 of 27 markers): rows stored as deviations from the
//!      per-column majority value, `‖dq‖² + ‖dt‖² − 2 dq·dt` in f64, where the
//!      cross term only visits the rows that deviate in a column where the
//!      query does (an inverted index per column), and the untouched rows are
//!      taken in order of `‖dt‖²`;
//!    - *dense* otherwise: one single-precision matrix product per block of
//!      queries (`‖q‖² + ‖t‖² − 2 q·t`, via `matrixmultiply::sgemm`, on data
//!      centred on the training mean to avoid cancellation).
//! 2. **Re-rank** those candidates with exact double-precision distances
//!    (`Σ (q − t)²`), ordered by (distance, training index).
//! 3. **Verify** that no row outside the candidates could beat the k-th: its
//!    screened distance minus a bound on the screen's rounding error must exceed
//!    the k-th exact distance. If not (near-ties at the boundary), that query is
//!    answered by an exact exhaustive search instead.
//!
//! So results equal an exhaustive f64 search with ties broken by the lower
//! training index (scikit-learn leaves exact ties to its partition algorithm).
//! Blocks of queries run in parallel (rayon); each query's answer does not depend
//! on the thread count. `metric: manhattan` uses the exhaustive search.
//!
//! Fitting validates and keeps the training matrix (an O(1) share of the
//! caller's storage, like scikit-learn's brute-force `fit`, which keeps the
//! array); the screen is built once, on the first prediction (≈ 3 ms on the
//! paper data).

use std::sync::OnceLock;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{check_fit_input, Family, ModelError, Regressor};
use crate::config::check::{Checker, Sp};
use crate::config::ConfigError;
use crate::matrix::Matrix;

/// How neighbours' targets are averaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Weights {
    /// Plain mean (scikit-learn default `weights='uniform'`).
    Uniform,
    /// Weighted by 1/distance; a query at distance 0 from some training rows
    /// takes the mean of those rows (as scikit-learn).
    Distance,
}

/// Distance between rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// scikit-learn default: `metric='minkowski', p=2`.
    Euclidean,
    /// `p=1`.
    Manhattan,
}

/// Checked hyper-parameters; defaults are scikit-learn's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KnnParams {
    /// scikit-learn `n_neighbors=5`.
    pub n_neighbors: usize,
    /// scikit-learn `weights='uniform'`.
    pub weights: Weights,
    /// scikit-learn `metric='minkowski', p=2` (Euclidean).
    pub metric: Metric,
}

impl Default for KnnParams {
    fn default() -> Self {
        KnnParams { n_neighbors: 5, weights: Weights::Uniform, metric: Metric::Euclidean }
    }
}

/// `models: - model: knn` keys.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawKnn {
    pub n_neighbors: Option<Sp<i64>>,
    pub weights: Option<Sp<String>>,
    pub metric: Option<Sp<String>>,
}

/// The k-NN family.
pub struct Knn;

impl Family for Knn {
    const NAME: &'static str = "knn";
    const LABEL: &'static str = "K-NN";
    type Raw = RawKnn;
    type Params = KnnParams;
    type Model = KnnModel;

    fn check(raw: &RawKnn, ck: &Checker, key: &str) -> Result<KnnParams, ConfigError> {
        let d = KnnParams::default();
        let n_neighbors = ck.count_in(&format!("{key}.n_neighbors"), &raw.n_neighbors, d.n_neighbors, 1, 100_000)?;
        let weights = match ck.choice(&format!("{key}.weights"), &raw.weights, "uniform", &["uniform", "distance"])? {
            "distance" => Weights::Distance,
            _ => Weights::Uniform,
        };
        let metric = match ck.choice(&format!("{key}.metric"), &raw.metric, "euclidean", &["euclidean", "manhattan"])? {
            "manhattan" => Metric::Manhattan,
            _ => Metric::Euclidean,
        };
        Ok(KnnParams { n_neighbors, weights, metric })
    }

    fn min_rows(params: &KnnParams) -> (usize, Option<&'static str>) {
        (params.n_neighbors, Some("n_neighbors"))
    }

    fn fit(params: &KnnParams, x: &Matrix, y: &[f64], _seed: u64) -> Result<KnnModel, ModelError> {
        check_fit_input(Self::NAME, x, y, Self::min_rows(params).0)?;
        Ok(KnnModel::new(params.clone(), x, y))
    }
}

/// A fitted k-NN model: the training rows (shared with the caller's matrix, not
/// copied) and, built on the first prediction, the screen.
pub struct KnnModel {
    params: KnnParams,
    n: usize,
    p: usize,
    /// The training rows as given (O(1) clone of the caller's storage).
    train: Matrix,
    y: Vec<f64>,
    /// Built once, on the first prediction: like scikit-learn's brute-force
    /// `fit`, which only keeps the array, fitting does no search structure work.
    screen: OnceLock<Screen>,
}

/// The screening structure, chosen by the data's sparsity when first needed.
enum Screen {
    Dense(Dense),
    Sparse(Sparse),
}

/// Dense screen: the training mean, the centred rows rounded to f32 and their
/// norms, for one f32 matrix product per block of queries.
struct Dense {
    mean: Vec<f64>,
    train32: Vec<f32>,
    /// ‖t‖² of the single-precision centred rows.
    norms32: Vec<f32>,
    max_norm2: f64,
}

/// Sparse screen, for rows that mostly equal one base row (the paper's
/// features: a frame sees ~1 of 27 markers, the other 104 columns hold the
/// absent-marker fill). Rows are stored as deviations from the base; a query
/// only touches the rows that deviate in a column where it deviates.
struct Sparse {
    /// Per column, the majority value (Boyer–Moore vote on the bit pattern).
    base: Vec<f64>,
    /// ‖t − base‖² per training row.
    dnorm: Vec<f64>,
    max_dnorm: f64,
    /// Training rows in (‖t − base‖², index) order.
    by_dnorm: Vec<u32>,
    /// Per column, (row, t − base) for the rows that deviate there.
    col_rows: Vec<Vec<(u32, f64)>>,
}

/// Use the sparse screen when at most this share of entries deviates from the base.
const SPARSE_DENSITY: f64 = 0.125;

/// Queries screened per matrix product.
const BLOCK: usize = 64;

impl KnnModel {
    fn new(params: KnnParams, x: &Matrix, y: &[f64]) -> KnnModel {
        KnnModel { params, n: x.rows(), p: x.cols(), train: x.clone(), y: y.to_vec(), screen: OnceLock::new() }
    }

    fn screen(&self) -> &Screen {
        self.screen.get_or_init(|| match self.sparse_screen() {
            Some(sp) => Screen::Sparse(sp),
            None => Screen::Dense(self.dense_screen()),
        })
    }

    fn dense_screen(&self) -> Dense {
        let (n, p) = (self.n, self.p);
        let mut mean = vec![0.0; p];
        for r in self.train.iter_rows() {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        // One pass per row (rows in parallel; each row's values do not depend
        // on the split, so the screen is identical for any thread count).
        let (mut train32, mut norms32) = (vec![0.0f32; n * p], vec![0.0f32; n]);
        train32.par_chunks_mut(p).zip(norms32.par_iter_mut()).zip(self.train.as_slice().par_chunks(p)).for_each(|((t32, nrm), src)| {
            let mut acc = 0.0f32;
            for ((t32, v), m) in t32.iter_mut().zip(src).zip(&mean) {
                *t32 = (v - m) as f32;
                acc += *t32 * *t32;
            }
            *nrm = acc;
        });
        let max_norm2 = norms32.iter().fold(0.0f64, |a, &b| a.max(b as f64));
        Dense { mean, train32, norms32, max_norm2 }
    }

    /// The sparse screen, if the rows are sparse enough around a base row.
    fn sparse_screen(&self) -> Option<Sparse> {
        let (n, p) = (self.n, self.p);
        // Boyer–Moore majority vote per column, all columns in one row-major pass.
        let (mut cand, mut count) = (vec![0u64; p], vec![0usize; p]);
        for r in self.train.iter_rows() {
            for ((v, c), k) in r.iter().zip(cand.iter_mut()).zip(count.iter_mut()) {
                let v = v.to_bits();
                if *k == 0 {
                    (*c, *k) = (v, 1);
                } else if v == *c {
                    *k += 1;
                } else {
                    *k -= 1;
                }
            }
        }
        let base: Vec<f64> = cand.into_iter().map(f64::from_bits).collect();
        let mut col_rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); p];
        let mut dnorm = vec![0.0; n];
        let mut nnz = 0usize;
        for (j, r) in self.train.iter_rows().enumerate() {
            for (c, (v, b)) in r.iter().zip(&base).enumerate() {
                let d = v - b;
                if d != 0.0 {
                    col_rows[c].push((j as u32, d));
                    dnorm[j] += d * d;
                    nnz += 1;
                }
            }
            if nnz as f64 > SPARSE_DENSITY * (n * p) as f64 {
                return None;
            }
        }
        let mut by_dnorm: Vec<u32> = (0..n as u32).collect();
        by_dnorm.sort_unstable_by(|&a, &b| dnorm[a as usize].total_cmp(&dnorm[b as usize]).then(a.cmp(&b)));
        let max_dnorm = dnorm.iter().fold(0.0f64, |a, &b| a.max(b));
        Some(Sparse { base, dnorm, max_dnorm, by_dnorm, col_rows })
    }

    #[inline]
    fn exact_dist(&self, q: &[f64], j: usize) -> f64 {
        let t = self.train.row(j);
        match self.params.metric {
            Metric::Euclidean => q.iter().zip(t).map(|(a, b)| (a - b) * (a - b)).sum(),
            Metric::Manhattan => q.iter().zip(t).map(|(a, b)| (a - b).abs()).sum(),
        }
    }

    /// The k nearest (distance, index), sorted, by exhaustive search.
    fn exhaustive(&self, q: &[f64]) -> Vec<(f64, usize)> {
        let mut all: Vec<(f64, usize)> = (0..self.n).map(|j| (self.exact_dist(q, j), j)).collect();
        let k = self.params.n_neighbors;
        all.select_nth_unstable_by(k - 1, cmp_pair);
        all.truncate(k);
        all.sort_unstable_by(cmp_pair);
        all
    }

    /// Combine the neighbours' targets.
    fn aggregate(&self, nb: &[(f64, usize)]) -> f64 {
        match self.params.weights {
            Weights::Uniform => nb.iter().map(|&(_, j)| self.y[j]).sum::<f64>() / nb.len() as f64,
            Weights::Distance => {
                let dist = |d2: f64| if self.params.metric == Metric::Euclidean { d2.sqrt() } else { d2 };
                let zeros: Vec<usize> = nb.iter().filter(|&&(d, _)| dist(d) == 0.0).map(|&(_, j)| j).collect();
                if !zeros.is_empty() {
                    return zeros.iter().map(|&j| self.y[j]).sum::<f64>() / zeros.len() as f64;
                }
                let (mut num, mut den) = (0.0, 0.0);
                for &(d, j) in nb {
                    let w = 1.0 / dist(d);
                    num += w * self.y[j];
                    den += w;
                }
                num / den
            }
        }
    }

    /// Screen-rerank-verify for a block of queries (`xq`, row-major, `m` rows).
    fn predict_block(&self, xq: &[f64], m: usize, out: &mut [f64]) {
        let (n, p, k) = (self.n, self.p, self.params.n_neighbors);
        let cand = (2 * k + 8).min(n);
        if self.params.metric == Metric::Manhattan || cand >= n {
            for (i, o) in out.iter_mut().enumerate() {
                *o = self.aggregate(&self.exhaustive(&xq[i * p..(i + 1) * p]));
            }
            return;
        }
        match self.screen() {
            Screen::Dense(sc) => self.dense_block(sc, xq, m, out),
            Screen::Sparse(sp) => self.sparse_block(sp, xq, out),
        }
    }

    /// The neighbours from a screen's candidates: exact distances for the
    /// candidates, then the check that no row outside them (every such row has a
    /// screened value ≥ `boundary`, accurate to `slack`) could be nearer than the
    /// k-th; if one could, an exhaustive search.
    fn finish(&self, qi: &[f64], cands: impl Iterator<Item = usize>, boundary: f64, slack: f64) -> f64 {
        let k = self.params.n_neighbors;
        let mut exact: Vec<(f64, usize)> = cands.map(|j| (self.exact_dist(qi, j), j)).collect();
        exact.sort_unstable_by(cmp_pair);
        let kth = exact[k - 1].0;
        if kth < boundary - slack {
            self.aggregate(&exact[..k])
        } else {
            self.aggregate(&self.exhaustive(qi))
        }
    }

    fn dense_block(&self, sc: &Dense, xq: &[f64], m: usize, out: &mut [f64]) {
        let (n, p, k) = (self.n, self.p, self.params.n_neighbors);
        let cand = (2 * k + 8).min(n);
        // Centred on the training mean (as the screen) and rounded to f32.
        let q32: Vec<f32> = xq.chunks_exact(p).flat_map(|r| r.iter().zip(&sc.mean).map(|(v, m)| (v - m) as f32)).collect();
        let mut g = vec![0.0f32; m * n];
        // SAFETY: the pointers and strides describe `q32` (m × p, row-major),
        // `train32` read as its transpose (p × n) and `g` (m × n, row-major), all
        // allocated with exactly those sizes above.
        unsafe {
            matrixmultiply::sgemm(m, p, n, 1.0, q32.as_ptr(), p as isize, 1, sc.train32.as_ptr(), 1, p as isize, 0.0, g.as_mut_ptr(), n as isize, 1);
        }
        // Error bound of the screened squared distance, relative to the norms:
        // inputs rounded to f32 and a p-term f32 dot product.
        let gamma = (p as f64 + 8.0) * f32::EPSILON as f64;
        // The `cand + 1` smallest screened values in (value, index) order, kept
        // sorted while scanning: after the first few rows almost every row fails
        // the one comparison with the current largest, which is much cheaper
        // than collecting all n values and selecting.
        let keep = cand + 1;
        let mut scored: Vec<(f32, usize)> = Vec::with_capacity(keep + 1);
        let before = |a: &(f32, usize), b: &(f32, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)) == std::cmp::Ordering::Less;
        for i in 0..m {
            let qi = &xq[i * p..(i + 1) * p];
            let qn: f32 = q32[i * p..(i + 1) * p].iter().map(|v| v * v).sum();
            scored.clear();
            let gi = &g[i * n..(i + 1) * n];
            for (j, (&dot, &tn)) in gi.iter().zip(&sc.norms32).enumerate() {
                let e = (qn + tn - 2.0 * dot, j);
                // Indices only grow, so an equal value never goes before the last kept one.
                if scored.len() == keep && !before(&e, &scored[keep - 1]) {
                    continue;
                }
                let at = scored.partition_point(|x| before(x, &e));
                scored.insert(at, e);
                scored.truncate(keep);
            }
            // The `cand` smallest screened values; element `cand` is the next one.
            let boundary = scored[cand].0 as f64;
            let slack = gamma * (qn as f64 + sc.max_norm2) + 1e-12;
            out[i] = self.finish(qi, scored[..cand].iter().map(|&(_, j)| j), boundary, slack);
        }
    }

    /// Sparse screening: ‖q − t‖² = ‖dq‖² + ‖dt‖² − 2 dq·dt with d = · − base, in
    /// f64, where dq·dt only has terms in the columns where the query deviates.
    /// Rows the query touches get their value explicitly; of the others (value
    /// ‖dq‖² + ‖dt‖², increasing along `by_dnorm`) only the first `cand + 1` can
    /// matter.
    fn sparse_block(&self, sp: &Sparse, xq: &[f64], out: &mut [f64]) {
        let (n, p, k) = (self.n, self.p, self.params.n_neighbors);
        let cand = (2 * k + 8).min(n);
        // Rounding of the deviations and of the expanded sum, relative to the
        // deviation norms; generous, it costs nothing but rare exhaustive searches.
        let gamma = 4.0 * (p as f64 + 16.0) * f64::EPSILON;
        let (mut acc, mut touched_mark) = (vec![0.0f64; n], vec![false; n]);
        let mut touched: Vec<usize> = Vec::new();
        let mut list: Vec<(f64, usize)> = Vec::new();
        for (i, o) in out.iter_mut().enumerate() {
            let qi = &xq[i * p..(i + 1) * p];
            let mut qn = 0.0;
            for (c, (v, b)) in qi.iter().zip(&sp.base).enumerate() {
                let d = v - b;
                if d != 0.0 {
                    qn += d * d;
                    for &(j, dt) in &sp.col_rows[c] {
                        let j = j as usize;
                        if !touched_mark[j] {
                            touched_mark[j] = true;
                            touched.push(j);
                        }
                        acc[j] += d * dt;
                    }
                }
            }
            list.clear();
            list.extend(touched.iter().map(|&j| (qn + sp.dnorm[j] - 2.0 * acc[j], j)));
            list.extend(sp.by_dnorm.iter().map(|&j| j as usize).filter(|&j| !touched_mark[j]).take(cand + 1).map(|j| (qn + sp.dnorm[j], j)));
            for &j in &touched {
                touched_mark[j] = false;
                acc[j] = 0.0;
            }
            touched.clear();
            // `cand` candidates, and the smallest value among the rest (the rows
            // not listed are untouched ones after the listed untouched ones, so
            // never smaller than a listed non-candidate).
            list.select_nth_unstable_by(cand, cmp_pair);
            let boundary = list[cand..].iter().fold(f64::INFINITY, |a, e| a.min(e.0));
            let slack = gamma * (qn + sp.max_dnorm) + 1e-12;
            *o = self.finish(qi, list[..cand].iter().map(|&(_, j)| j), boundary, slack);
        }
    }
}

fn cmp_pair(a: &(f64, usize), b: &(f64, usize)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

impl Regressor for KnnModel {
    fn n_features(&self) -> usize {
        self.p
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.p);
        let mut out = [0.0];
        self.predict_block(row, 1, &mut out);
        out[0]
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let p = self.p;
        let mut out = vec![0.0; x.rows()];
        out.par_chunks_mut(BLOCK).zip(x.as_slice().par_chunks(BLOCK * p)).for_each(|(o, xb)| self.predict_block(xb, o.len(), o));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{self, SeedTree};

    fn fit(p: &KnnParams, x: &Matrix, y: &[f64]) -> KnnModel {
        Knn::fit(p, x, y, 0).unwrap()
    }

    #[test]
    fn hand_computed_neighbours() {
        // 1-D points 0, 1, 2, 10, 11; k = 2.
        let x = Matrix::from_rows(&[[0.0], [1.0], [2.0], [10.0], [11.0]]);
        let y = [0.0, 10.0, 20.0, 100.0, 110.0];
        let m = fit(&KnnParams { n_neighbors: 2, ..KnnParams::default() }, &x, &y);
        assert_eq!(m.predict_row(&[0.4]), 5.0); // 0 and 1
        assert_eq!(m.predict_row(&[10.6]), 105.0); // 10 and 11
                                                   // Tie at 1.5: neighbours 1 and 2 (distance 0.5 each), then 0 and... k=2 → 1, 2.
        assert_eq!(m.predict_row(&[1.5]), 15.0);
        // Exact tie between index 0 and 2 around 1.0 with k=2 → 1 (d=0), then 0 (lower index).
        assert_eq!(m.predict_row(&[1.0]), 5.0);
        // Distance weights: q = 0.25 → neighbours 0 (d .25) and 1 (d .75): (0*4 + 10*4/3)/(4+4/3) = 2.5
        let w = fit(&KnnParams { n_neighbors: 2, weights: Weights::Distance, ..KnnParams::default() }, &x, &y);
        assert!((w.predict_row(&[0.25]) - 2.5).abs() < 1e-12);
        assert_eq!(w.predict_row(&[10.0]), 100.0, "zero distance takes that row");
        let l1 = fit(&KnnParams { n_neighbors: 1, metric: Metric::Manhattan, ..KnnParams::default() }, &x, &y);
        assert_eq!(l1.predict_row(&[9.0]), 100.0);
    }

    #[test]
    fn batch_equals_exhaustive_search_exactly() {
        // Dense screen: 30 % of the entries off the base; sparse screen: 4 %, with
        // a non-zero base (as standardised absent-marker columns), many ties and
        // duplicate rows.
        for (seed, off_base, base, sparse) in [(4, 0.3, 0.0, false), (5, 0.04, -0.37, true), (6, 0.1, 1.5, true)] {
            let mut r = SeedTree::new(seed).stream("knn");
            let (n, nq, p) = (700, 150, 12);
            let gen = |r: &mut crate::rng::StreamRng, rows: usize| {
                let mut v = vec![base; rows * p];
                for x in v.iter_mut() {
                    if rng::uniform01(r) < off_base {
                        *x = (rng::below(r, 50) as f64) * 0.5 + 100.0;
                    }
                }
                Matrix::from_vec(rows, p, v)
            };
            let x = gen(&mut r, n);
            let q = gen(&mut r, nq);
            let y: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
            for params in [KnnParams::default(), KnnParams { weights: Weights::Distance, n_neighbors: 3, ..KnnParams::default() }] {
                let m = fit(&params, &x, &y);
                let batch = m.predict_batch(&q);
                assert_eq!(matches!(m.screen(), Screen::Sparse(_)), sparse, "screen kind for {off_base}");
                for (i, &b) in batch.iter().enumerate() {
                    let brute = m.aggregate(&m.exhaustive(q.row(i)));
                    assert_eq!(b, brute, "query {i} ({off_base} off base)");
                    assert_eq!(m.predict_row(q.row(i)), brute);
                }
                // A training row as the query: its own distance is 0.
                assert_eq!(m.predict_row(x.row(3)), m.aggregate(&m.exhaustive(x.row(3))));
                let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
                assert_eq!(pool.install(|| m.predict_batch(&q)), batch);
            }
        }
    }

    #[test]
    fn estimator_checks() {
        let x = Matrix::from_rows(&[[1.0, 2.0], [2.0, 1.0], [3.0, 3.0]]);
        let e = Knn::fit(&KnnParams::default(), &x, &[1.0, 2.0, 3.0], 0).err().unwrap();
        assert_eq!(e, ModelError::TooFewRows { family: "knn", needed: 5, got: 3 });
        let nan = Matrix::from_rows(&[[f64::NAN]; 6]);
        assert!(matches!(Knn::fit(&KnnParams::default(), &nan, &[0.0; 6], 0), Err(ModelError::NonFinite { .. })));
        let ok = Matrix::from_rows(&[[1.0], [2.0], [3.0], [4.0], [5.0], [6.0]]);
        let m = fit(&KnnParams::default(), &ok, &[7.0; 6]);
        assert_eq!(m.predict(&Matrix::from_rows(&[[100.0]])).unwrap(), vec![7.0], "constant target");
        assert!(matches!(m.predict(&Matrix::from_rows(&[[1.0, 2.0]])), Err(ModelError::FeatureCount { .. })));
        assert!(matches!(m.predict(&Matrix::from_rows(&[[f64::INFINITY]])), Err(ModelError::NonFinite { .. })));
    }
}
