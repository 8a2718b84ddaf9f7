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
//!
//! # Extreme values
//!
//! If the k-th nearest distance overflows f64 (features near ±1e154 and up,
//! unstandardised), the exhaustive search ranks distances computed on every row
//! scaled by one power of two instead (exact, and the neighbours and the
//! distance weights only depend on ratios of distances). Distance weights follow
//! scikit-learn's `_get_weights`: weights 1/d, and if any weight is infinite —
//! d = 0, or a d so small (below ≈ 5.6e-309) that 1/d overflows — those
//! neighbours are exact matches and share the prediction equally. A weighted
//! mean whose plain sums overflow is recomputed from weights relative to the
//! nearest neighbour, as a convex combination, so it is finite whenever the
//! targets are.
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
use crate::check::ConfigError;
use crate::check::{Checker, Sp};
use crate::matrix::{mul_pow2, pow2_above, Matrix};

/// How neighbours' targets are averaged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Weights {
    /// Plain mean (scikit-learn default `weights='uniform'`).
    Uniform,
    /// Weighted by 1/distance; a query at distance 0 (or one so small that
    /// 1/distance overflows) from some training rows takes the mean of those
    /// rows (as scikit-learn).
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
    /// Largest magnitude in the training rows, computed only if distances overflow.
    max_abs: OnceLock<f64>,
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

/// Largest `‖q‖² + max ‖t‖²` the f32 screen is trusted with: below it,
/// `‖q‖² + ‖t‖² − 2 q·t` cannot overflow f32 (|q·t| ≤ ‖q‖ ‖t‖, f32 max ≈ 3.4e38).
const F32_SAFE_NORM2: f64 = 1e37;

/// The same for the sparse screen's f64 sums (f64 max ≈ 1.8e308).
const F64_SAFE_NORM2: f64 = 1e306;

impl KnnModel {
    fn new(params: KnnParams, x: &Matrix, y: &[f64]) -> KnnModel {
        KnnModel { params, n: x.rows(), p: x.cols(), train: x.clone(), y: y.to_vec(), screen: OnceLock::new(), max_abs: OnceLock::new() }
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

    /// The distance between `q` and training row `j` with both multiplied by
    /// `2^k` (for distances that overflow f64 unscaled).
    fn scaled_dist(&self, q: &[f64], j: usize, k: i32) -> f64 {
        let t = self.train.row(j);
        let d = |a: &f64, b: &f64| mul_pow2(*a, k) - mul_pow2(*b, k);
        match self.params.metric {
            Metric::Euclidean => q.iter().zip(t).map(|(a, b)| d(a, b).powi(2)).sum(),
            Metric::Manhattan => q.iter().zip(t).map(|(a, b)| d(a, b).abs()).sum(),
        }
    }

    /// The k nearest (distance, index), sorted, by exhaustive search. If the
    /// k-th distance overflows, every distance is taken on rows scaled below 1
    /// in magnitude instead (see "Extreme values" in the module docs).
    fn exhaustive(&self, q: &[f64]) -> Vec<(f64, usize)> {
        let k = self.params.n_neighbors;
        let mut all: Vec<(f64, usize)> = (0..self.n).map(|j| (self.exact_dist(q, j), j)).collect();
        all.select_nth_unstable_by(k - 1, cmp_pair);
        if !all[k - 1].0.is_finite() {
            let train_max = *self.max_abs.get_or_init(|| self.train.as_slice().iter().fold(0.0f64, |a, v| a.max(v.abs())));
            let e = pow2_above(q.iter().fold(train_max, |a, v| a.max(v.abs())));
            all = (0..self.n).map(|j| (self.scaled_dist(q, j, -e), j)).collect();
            all.select_nth_unstable_by(k - 1, cmp_pair);
        }
        all.truncate(k);
        all.sort_unstable_by(cmp_pair);
        all
    }

    /// Combine the neighbours' targets.
    fn aggregate(&self, nb: &[(f64, usize)]) -> f64 {
        let mean = |js: &mut dyn Iterator<Item = usize>, count: usize| {
            let ys: Vec<f64> = js.map(|j| self.y[j]).collect();
            let plain = ys.iter().sum::<f64>() / count as f64;
            if plain.is_finite() {
                plain
            } else {
                ys.iter().map(|y| y / count as f64).sum()
            }
        };
        match self.params.weights {
            Weights::Uniform => mean(&mut nb.iter().map(|&(_, j)| j), nb.len()),
            Weights::Distance => {
                let dist = |d2: f64| if self.params.metric == Metric::Euclidean { d2.sqrt() } else { d2 };
                // scikit-learn's `_get_weights`: an infinite weight 1/d marks an exact match.
                let exact: Vec<usize> = nb.iter().filter(|&&(d, _)| (1.0 / dist(d)).is_infinite()).map(|&(_, j)| j).collect();
                if !exact.is_empty() {
                    return mean(&mut exact.iter().copied(), exact.len());
                }
                let (mut num, mut den) = (0.0, 0.0);
                for &(d, j) in nb {
                    let w = 1.0 / dist(d);
                    num += w * self.y[j];
                    den += w;
                }
                let plain = num / den;
                if plain.is_finite() {
                    return plain;
                }
                // The sums overflowed: weights relative to the nearest, in (0, 1],
                // normalised, so the result is a convex combination of the targets.
                let nearest = dist(nb[0].0);
                let rel: Vec<f64> = nb.iter().map(|&(d, _)| nearest / dist(d)).collect();
                let total: f64 = rel.iter().sum();
                nb.iter().zip(&rel).map(|(&(_, j), w)| w / total * self.y[j]).sum()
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
            // Norms this large may overflow f32 in the expanded sum (NaN, which
            // orders anywhere): no screen, an exhaustive search.
            let norms = qn as f64 + sc.max_norm2;
            if norms.is_nan() || norms > F32_SAFE_NORM2 {
                out[i] = self.aggregate(&self.exhaustive(qi));
                continue;
            }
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
            let norms = qn + sp.max_dnorm;
            if norms.is_nan() || norms > F64_SAFE_NORM2 {
                *o = self.aggregate(&self.exhaustive(qi));
                continue;
            }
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
    fn distances_that_overflow_are_ranked_on_scaled_rows() {
        // issue 9 §2.5: `absent_fill: 1e154`, `standardize: false` → every squared
        // distance is inf; distance weights gave 0/0 = NaN and uniform weights
        // took the lowest indices instead of the nearest rows.
        let x = Matrix::from_rows(&[[1e300, 1e300], [2e154, 0.0], [0.0, 4e154]]);
        let y = [1000.0, 10.0, 40.0];
        let q = Matrix::from_rows(&[[0.0, 0.0]]);
        let uni = fit(&KnnParams { n_neighbors: 2, ..KnnParams::default() }, &x, &y);
        assert_eq!(uni.predict(&q).unwrap(), vec![25.0], "the two nearest rows, not the first two");
        // Weights 1/2e154 and 1/4e154, i.e. 2 : 1.
        let dist = fit(&KnnParams { n_neighbors: 2, weights: Weights::Distance, ..KnnParams::default() }, &x, &y);
        let v = dist.predict(&q).unwrap()[0];
        assert!((v - 20.0).abs() < 1e-9, "{v}");
        let l1 = fit(&KnnParams { n_neighbors: 2, weights: Weights::Distance, metric: Metric::Manhattan }, &x, &y);
        let v = l1.predict(&Matrix::from_rows(&[[1e308, -1e308]])).unwrap()[0];
        assert!(v.is_finite(), "{v}");
        // Through the screens too: the paper-like encoding with a 1e154 fill, and
        // the same data divided by 1e150 (distances scale, neighbours and
        // weights do not) as the reference.
        let mut r = SeedTree::new(9).stream("knn");
        let (n, p) = (60, 8);
        // Two markers, four columns each (present, cx, cy, area); `kinds` 2 = both seen.
        let row = |r: &mut crate::rng::StreamRng, kinds: u64| -> Vec<f64> {
            let mut v = vec![1e154; p];
            let seen = rng::below(r, kinds);
            for m in 0..2 {
                let base = 4 * m as usize;
                if seen == 2 || seen == m {
                    v[base] = 1.0;
                    for c in 1..4 {
                        v[base + c] = 100.0 + 400.0 * rng::uniform01(r);
                    }
                } else {
                    v[base] = 0.0;
                }
            }
            v
        };
        let rows: Vec<Vec<f64>> = (0..n).map(|_| row(&mut r, 2)).collect();
        // A query that sees both markers is 1e154 away from every row.
        let queries: Vec<Vec<f64>> = (0..30).map(|_| row(&mut r, 3)).collect();
        let yv: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let shrink = |m: &[Vec<f64>]| Matrix::from_rows(&m.iter().map(|r| r.iter().map(|v| v / 1e150).collect::<Vec<f64>>()).collect::<Vec<_>>());
        for params in [KnnParams { weights: Weights::Distance, ..KnnParams::default() }, KnnParams::default()] {
            let big = fit(&params, &Matrix::from_rows(&rows), &yv).predict(&Matrix::from_rows(&queries)).unwrap();
            let small = fit(&params, &shrink(&rows), &yv).predict(&shrink(&queries)).unwrap();
            for (a, b) in big.iter().zip(&small) {
                assert!(a.is_finite() && (a - b).abs() < 1e-9 * b.abs().max(1.0), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn infinite_weights_are_exact_matches() {
        // issue 9 §2.9: a Manhattan distance below ≈ 5.6e-309 is not 0, but 1/d
        // overflows; scikit-learn's `_get_weights` treats infinite weights as
        // exact matches. We gave inf·y / inf = NaN (or inf).
        let x = Matrix::from_rows(&[[0.0], [1.0], [2.0]]);
        let y = [5.0, 10.0, 20.0];
        let l1 = fit(&KnnParams { n_neighbors: 2, weights: Weights::Distance, metric: Metric::Manhattan }, &x, &y);
        assert_eq!(l1.predict(&Matrix::from_rows(&[[5e-310]])).unwrap(), vec![5.0]);
        assert_eq!(l1.predict(&Matrix::from_rows(&[[1e-300]])).unwrap()[0], (5.0 * 1e300 + 10.0) / (1e300 + 1.0));
        // Two weights of 1e308 each: finite, but their sum overflows.
        let x = Matrix::from_rows(&[[0.0], [2e-308], [5.0]]);
        let m = fit(&KnnParams { n_neighbors: 2, weights: Weights::Distance, metric: Metric::Manhattan }, &x, &[2.0, 4.0, 100.0]);
        assert_eq!(m.predict(&Matrix::from_rows(&[[1e-308]])).unwrap(), vec![3.0]);
        // Targets whose plain sum overflows.
        let x = Matrix::from_rows(&[[0.0], [1.0], [2.0]]);
        let huge = [1.5e308, 1.7e308, 1.6e308];
        let u = fit(&KnnParams { n_neighbors: 3, ..KnnParams::default() }, &x, &huge);
        let v = u.predict(&Matrix::from_rows(&[[0.5]])).unwrap()[0];
        assert!((v / 1.6e308 - 1.0).abs() < 1e-12, "{v}");
        let d = fit(&KnnParams { n_neighbors: 3, weights: Weights::Distance, ..KnnParams::default() }, &x, &huge);
        let v = d.predict(&Matrix::from_rows(&[[0.5]])).unwrap()[0];
        assert!(v.is_finite() && (1.5e308..=1.7e308).contains(&v), "{v}");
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
