//! Gradient-boosted regression trees, as xgboost's `XGBRegressor()` (2.x/3.x
//! defaults: `objective='reg:squarederror'`, `tree_method='hist'`,
//! `grow_policy='depthwise'`, 100 rounds, `eta` 0.3, depth 6, `lambda` 1,
//! `max_bin` 256, intercept = mean target).
//!
//! Owns: xgboost's cut points (its quantile sketch, replayed), the booster
//! (histograms, split search, depth-wise growth, leaf weights, the f32
//! prediction cache) and a flat predictor. Must not: read the clock, do I/O,
//! scale data, or draw randomness other than from the `seed` it is given
//! (`subsample` and `colsample_bytree` use `crate::rng` streams
//! `xgboost/subsample` and `xgboost/colsample_bytree`).
//!
//! # Backing: hand-written, after measuring forust-ml 0.8
//!
//! forust-ml was tried first, set to xgboost's defaults (commits `f5b39a2`,
//! `06956ef`). Comparing its grower, splitter, binning and histograms with
//! xgboost's `hist` method:
//!
//! | | forust-ml 0.8 | xgboost 2.x/3.x `hist` |
//! |---|---|---|
//! | cut points | weighted rank percentiles `i/nbins` over all values, all distinct values if at most `nbins + 1` | weighted quantile sketch (`WQuantileSketch`, `common/quantile.{h,cc}`): pruned to `8·max_bin`, then `max_bin + 1` entries by rank *excluding the minimum's mass*; the minimum is never a cut |
//! | split gain | `G²/(H+λ)` sums, in f32 (histogram bins summed in f64, stored f32) | `ThresholdL1(G,α)²/(H+λ)` per child in f64, cast to f32 (`split_evaluator.h`); histograms f64 |
//! | gain with `alpha > 0` | `-(2Gw + (H+λ)w²)` with the soft-thresholded `w`, i.e. `(G² − α²)/(H+λ)` | `(|G| − α)²/(H+λ)` |
//! | split accepted | gain > `gamma` | loss change > `kRtEps` = 1e-6 *and* ≥ `gamma` (`CPUExpandEntry::IsValid`) |
//! | `min_child_weight` | both children's hessian ≥ it | same; and `CalcWeight` = 0 for a node below it (only a root can be) |
//! | leaf weight | `-ThresholdL1(G,α)/(H+λ) · eta`, f32 | same (`CalcWeight`), f32 |
//! | ties between candidates | first feature, then first bin, but f32 sums break exact ties by rounding | first feature, then first bin (`SplitEntry::NeedReplace`) |
//! | growth | level by level to `max_depth` | same; `max_leaves=0` = no limit (forust's `max_leaves` stops splitting in node order once reached; set to unlimited) |
//! | intercept | 0.5 unless asked | mean target (`FitIntercept`, `objective/init_estimation.cc`), as f32 |
//! | gradients, prediction cache | f64 | f32 (labels and predictions are `float`) |
//! | `colsample_bytree` | `floor(p·c)` features (0 possible) | `max(1, (int)(c·p))` (`common/random.h`) |
//! | missing values | own bin 0 and branches | default direction; irrelevant here: NaN is refused |
//!
//! Configuration fixed all but two rows: the cut points, and precision. The cut
//! points matter here: on the marker features (≈97 % "absent" rows) forust found
//! ~20 cuts where xgboost has 255 (2,790 vs 20,691 bins in all), and held-out MAE
//! moved 3–11 % from xgboost's (x −3.2 %, y −10.6 %, z −5.7 %, yaw −6.9 %), beyond
//! the 5 % tolerance. Replaying xgboost's sketch and training forust on bin
//! numbers brought every target to within 0.001 R² and 0.6 % MAE, but forust
//! then scans all 20,691 bins at every node: 61 % of a fit that took 2.95 s on
//! one thread against xgboost's 2.0 s (`perf`). Nothing in its configuration
//! changes that, hence this booster. It follows xgboost step by step — f64
//! histograms built for the smaller child and subtracted for the larger, forward
//! split enumeration with f32 loss changes, `kRtEps`/`gamma`/`min_child_weight`
//! exactly as `IsValid`/`EnumerateSplit`, f32 leaves and prediction cache — and
//! saves work only where the result cannot change: each feature's most frequent
//! bin is filled in as node total minus the other bins (so rows cost only their
//! ~7 of 108 non-default values here), and only non-empty bins are scanned (an
//! empty bin repeats its predecessor's candidate, which wins the tie).
//!
//! # Remaining differences from xgboost
//!
//! - `subsample < 1` and `colsample_bytree < 1` draw from vfmbench's seeded
//!   streams, not xgboost's `std::mt19937`: the same distribution (Bernoulli
//!   rows, features without replacement), not the same draws.
//! - Float rounding can differ (summation order of a histogram bin, default bins
//!   by subtraction). Where two candidate splits cut a node identically (common in
//!   nodes of one or two rows once residuals are ~1e-3), the rounding decides
//!   between them, in xgboost as here; a different pick only changes predictions
//!   for points between the two thresholds, where no training row lies (seen on a
//!   60-row toy set, never on the paper data).
//! - Inputs beyond single precision (|v| > 3.4e38) are refused at fit (xgboost
//!   would see ±inf). NaN/inf are refused by `check_fit_input`/`predict`.
//! - xgboost < 1.0's defaults run as `max_depth: 3, learning_rate: 0.1`; its
//!   other old defaults (`base_score` 0.5, the `exact` tree method) are not
//!   offered. Fewer than 2 training rows are refused (xgboost would fit 1).
//!
//! # Measured (paper data, 8,778 × 108 training rows, 2,925 test rows)
//!
//! Held-out predictions equal xgboost 3.2.0's bit for bit for x, y, z and yaw
//! (mean |ours − xgboost| = 0) with the defaults, with `max_depth: 3,
//! learning_rate: 0.1`, and with `reg_alpha: 1, reg_lambda: 2, gamma: 0.5,
//! min_child_weight: 5, max_bin: 64`. R² x 0.95153, y 0.96847, z 0.93554, yaw
//! 0.90417; MAE 0.30114 m, 0.39083 m, 0.06986 m, 15.170°. With `subsample: 0.8,
//! colsample_bytree: 0.7` (different draws): |ΔR²| ≤ 0.008, MAE within 3.9 %.
//!
//! Speed, release build, this 2-vCPU machine while shared (load average 4–7:
//! wall times are inflated, xgboost's OpenMP more so). Medians of 3 rounds × 5
//! runs, ours and xgboost alternating, same split and row order:
//!
//! | per target | ours, 2 threads | xgboost, 2 threads | ours, 1 thread | xgboost, 1 thread |
//! |---|---|---|---|---|
//! | fit | 0.28 s | 4.9 s | 0.24 s | 1.40 s |
//! | predict 2,925 rows | 2.9 ms | 14 ms | 2.9 ms | 9.1 ms |
//! | predict one row (`predict_row`; xgboost `predict`) | 1.8 µs | 345 µs | 1.8 µs | 334 µs |
//!
//! Random 8,778 × 108 continuous data (all values distinct, so little is
//! sparse): fit 1.06 s vs xgboost 15.5 s (2 threads), 1.6 s vs 4.5 s (1 thread);
//! predictions again equal xgboost's. `experiment` with `models: [{model:
//! xgboost}]` (4 targets × 6 fits, simulation included): 8.5–9.7 s wall.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{check_fit_input, Family, ModelError, Regressor};
use crate::check::ConfigError;
use crate::check::{Bound, Checker, Interval, Sp};
use crate::matrix::Matrix;
use crate::rng::{self, SeedTree};

/// Checked hyper-parameters; defaults are xgboost 2.x/3.x `XGBRegressor()`'s
/// (`xgboost/src/tree/param.h` `TrainParam`, `xgboost/sklearn.py`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct XgbParams {
    /// Boosting rounds; xgboost `n_estimators=100` (sklearn wrapper default).
    pub n_estimators: usize,
    /// Shrinkage of every leaf; xgboost `learning_rate` (`eta`) `0.3`.
    pub learning_rate: f64,
    /// Depth limit of each tree (grown depth-wise); xgboost `max_depth=6`.
    pub max_depth: usize,
    /// L2 penalty on leaf weights; xgboost `reg_lambda` (`lambda`) `1`.
    pub reg_lambda: f64,
    /// L1 penalty on leaf weights; xgboost `reg_alpha` (`alpha`) `0`.
    pub reg_alpha: f64,
    /// Least loss reduction a split must bring; xgboost `gamma`
    /// (`min_split_loss`) `0`.
    pub gamma: f64,
    /// Least hessian sum in each child; xgboost `min_child_weight=1`.
    pub min_child_weight: f64,
    /// Share of rows drawn (Bernoulli, per row) for each tree; xgboost `subsample=1`.
    pub subsample: f64,
    /// Share of features drawn for each tree; xgboost `colsample_bytree=1`.
    pub colsample_bytree: f64,
    /// Histogram bins per feature; xgboost `max_bin=256`.
    pub max_bin: usize,
}

impl Default for XgbParams {
    fn default() -> Self {
        XgbParams {
            n_estimators: 100,
            learning_rate: 0.3,
            max_depth: 6,
            reg_lambda: 1.0,
            reg_alpha: 0.0,
            gamma: 0.0,
            min_child_weight: 1.0,
            subsample: 1.0,
            colsample_bytree: 1.0,
            max_bin: 256,
        }
    }
}

/// `models: - model: xgboost` keys (xgboost's sklearn names).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawXgBoost {
    pub n_estimators: Option<Sp<i64>>,
    pub learning_rate: Option<Sp<f64>>,
    pub max_depth: Option<Sp<i64>>,
    pub reg_lambda: Option<Sp<f64>>,
    pub reg_alpha: Option<Sp<f64>>,
    pub gamma: Option<Sp<f64>>,
    pub min_child_weight: Option<Sp<f64>>,
    pub subsample: Option<Sp<f64>>,
    pub colsample_bytree: Option<Sp<f64>>,
    pub max_bin: Option<Sp<i64>>,
}

/// Largest `n_estimators` accepted.
pub const MAX_ESTIMATORS: usize = 100_000;
/// Largest `max_depth` accepted: a depth-wise tree of depth d has up to 2^d
/// leaves, so beyond this every leaf holds a single row long before the limit.
pub const MAX_DEPTH_LIMIT: usize = 30;
/// Largest `max_bin` accepted (bins are stored as `u16`).
pub const MAX_BIN_LIMIT: usize = 65_000;

/// The XGBoost family.
pub struct XgBoost;

impl Family for XgBoost {
    const NAME: &'static str = "xgboost";
    const LABEL: &'static str = "XGBoost";
    type Raw = RawXgBoost;
    type Params = XgbParams;
    type Model = XgbModel;

    fn check(raw: &RawXgBoost, ck: &Checker, key: &str) -> Result<XgbParams, ConfigError> {
        let d = XgbParams::default();
        let k = |f: &str| format!("{key}.{f}");
        let num = |f: &str, v: &Option<Sp<f64>>, default: f64, range: Interval| match v.as_ref() {
            None => Ok(default),
            Some(s) => ck.f64_value(&k(f), s, range),
        };
        let count = |f: &str, v: &Option<Sp<i64>>, default: usize, lo: usize, hi: usize| match v.as_ref() {
            None => Ok(default),
            Some(s) => ck.int_value(&k(f), s, lo as i64, hi as i64).map(|c| c as usize),
        };
        let unit = Interval::new(Bound::Excl(0.0), Bound::Incl(1.0));
        Ok(XgbParams {
            n_estimators: count("n_estimators", &raw.n_estimators, d.n_estimators, 1, MAX_ESTIMATORS)?,
            learning_rate: num("learning_rate", &raw.learning_rate, d.learning_rate, unit)?,
            max_depth: count("max_depth", &raw.max_depth, d.max_depth, 1, MAX_DEPTH_LIMIT)?,
            reg_lambda: num("reg_lambda", &raw.reg_lambda, d.reg_lambda, Interval::NON_NEGATIVE)?,
            reg_alpha: num("reg_alpha", &raw.reg_alpha, d.reg_alpha, Interval::NON_NEGATIVE)?,
            gamma: num("gamma", &raw.gamma, d.gamma, Interval::NON_NEGATIVE)?,
            min_child_weight: num("min_child_weight", &raw.min_child_weight, d.min_child_weight, Interval::NON_NEGATIVE)?,
            subsample: num("subsample", &raw.subsample, d.subsample, unit)?,
            colsample_bytree: num("colsample_bytree", &raw.colsample_bytree, d.colsample_bytree, unit)?,
            max_bin: count("max_bin", &raw.max_bin, d.max_bin, 2, MAX_BIN_LIMIT)?,
        })
    }

    fn fit(params: &XgbParams, x: &Matrix, y: &[f64], seed: u64) -> Result<XgbModel, ModelError> {
        check_fit_input(Self::NAME, x, y, Self::min_rows(params).0)?;
        fit_forest(params, x, y, seed).map(|(m, _)| m)
    }
}

/// One node of the flattened forest. A split sends `row[feature] as f32 < value`
/// to `left`, else to `right`; a leaf (`feature == LEAF`) holds its (already
/// shrunk) weight in `value`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FlatNode {
    feature: u32,
    value: f32,
    left: u32,
    right: u32,
}

const LEAF: u32 = u32::MAX;

/// A fitted booster: the base score plus every tree, flattened into one node
/// array (each tree's nodes contiguous, its root first).
#[derive(Debug, Clone)]
pub struct XgbModel {
    p: usize,
    base_score: f32,
    nodes: Vec<FlatNode>,
    roots: Vec<u32>,
    /// The same trees as complete binary trees, when shallow enough.
    complete: Option<Complete>,
}

/// Every tree padded to a complete binary tree of one depth `d`: node `k`'s
/// children are `2k + 1` (`x < threshold`) and `2k + 2`, leaves follow the
/// `2^d - 1` splits. A leaf above depth `d` becomes a split on +inf whose whole
/// subtree holds its value. Walking is then `d` branch-free steps per tree.
#[derive(Debug, Clone)]
struct Complete {
    depth: usize,
    split: Vec<Cut>,
    leaf: Vec<f32>,
}

/// A split of a complete tree: `x[feature] < threshold` goes left.
#[derive(Debug, Clone, Copy)]
struct Cut {
    feature: u32,
    threshold: f32,
}

/// 1 if `v` goes to the right child of a split on `threshold`: it is not below
/// it. (NaN goes right, as in the flat walk; `predict` refuses NaN anyway.)
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn goes_right(v: f32, threshold: f32) -> usize {
    usize::from(!(v < threshold))
}

/// Deepest forest stored as complete trees (4,095 splits a tree), if padding at
/// most quadruples its size.
const COMPLETE_MAX_DEPTH: usize = 12;

impl Complete {
    fn new(nodes: &[FlatNode], roots: &[u32]) -> Option<Complete> {
        fn depth_of(nodes: &[FlatNode], k: usize) -> usize {
            let n = nodes[k];
            if n.feature == LEAF {
                0
            } else {
                1 + depth_of(nodes, n.left as usize).max(depth_of(nodes, n.right as usize))
            }
        }
        let depth = roots.iter().map(|&r| depth_of(nodes, r as usize)).max()?;
        if depth > COMPLETE_MAX_DEPTH {
            return None;
        }
        let (ni, nl) = ((1usize << depth) - 1, 1usize << depth);
        // Padding must not blow up memory (deep, sparse trees).
        if (ni + nl) * roots.len() > 4 * nodes.len() + 4096 {
            return None;
        }
        let mut c = Complete { depth, split: vec![Cut { feature: 0, threshold: f32::INFINITY }; ni * roots.len()], leaf: vec![0.0; nl * roots.len()] };
        for (t, &r) in roots.iter().enumerate() {
            c.fill(nodes, r as usize, 0, 0, t);
        }
        Some(c)
    }

    /// Place flat node `k` at complete position `pos` (level `level`) of tree `t`.
    fn fill(&mut self, nodes: &[FlatNode], k: usize, pos: usize, level: usize, t: usize) {
        let (ni, nl) = ((1usize << self.depth) - 1, 1usize << self.depth);
        let n = nodes[k];
        if level == self.depth {
            self.leaf[t * nl + pos - ni] = n.value;
        } else if n.feature == LEAF {
            // Padding: +inf thresholds (already set), the value in every leaf below.
            let below = 1usize << (self.depth - level);
            let first = (pos + 1) * below - 1 - ni;
            self.leaf[t * nl + first..t * nl + first + below].fill(n.value);
        } else {
            self.split[t * ni + pos] = Cut { feature: n.feature, threshold: n.value };
            self.fill(nodes, n.left as usize, 2 * pos + 1, level + 1, t);
            self.fill(nodes, n.right as usize, 2 * pos + 2, level + 1, t);
        }
    }
}

/// xgboost's `kRtEps`: the least loss change a split must bring, whatever `gamma`.
const K_RT_EPS: f32 = 1e-6;

/// Rows per parallel task in batch prediction.
const PREDICT_BLOCK: usize = 128;
/// Rows walked down each tree together in batch prediction (independent walks
/// overlap their memory latency).
const PREDICT_LANES: usize = 16;

fn backend(message: impl Into<String>) -> ModelError {
    ModelError::Backend { family: XgBoost::NAME, message: message.into() }
}

/// A value as xgboost stores it: single precision. Values beyond its range are
/// refused, as xgboost refuses the infinities they would become.
fn to_f32(what: &'static str, v: f64, row: usize, col: usize) -> Result<f32, ModelError> {
    let s = v as f32;
    if s.is_finite() {
        Ok(s)
    } else {
        Err(backend(format!("{what} at row {row}, column {col} is {v:e}, outside single precision (|v| <= {:e}), which xgboost stores its data in", f32::MAX)))
    }
}

impl XgbModel {
    /// The intercept every prediction starts from (xgboost's `base_score`).
    pub fn base_score(&self) -> f64 {
        f64::from(self.base_score)
    }

    /// Number of trees.
    pub fn n_trees(&self) -> usize {
        self.roots.len()
    }

    /// The leaf value of one tree for `row`, walking the flat nodes.
    #[inline]
    fn tree_value(&self, root: u32, row: &[f64]) -> f32 {
        let mut k = root as usize;
        loop {
            let n = self.nodes[k];
            if n.feature == LEAF {
                return n.value;
            }
            k = if (row[n.feature as usize] as f32) < n.value { n.left } else { n.right } as usize;
        }
    }

    /// Predictions of up to `PREDICT_LANES` rows (row-major in `rows`), each
    /// tree walked for all of them together. Sums in single precision, tree by
    /// tree, as xgboost's predictor does.
    /// `x` is scratch for `PREDICT_LANES` rows.
    fn predict_lanes(&self, c: &Complete, rows: &[f64], out: &mut [f64], x: &mut [f32]) {
        let p = self.p;
        // The rows in single precision (as xgboost compares), short blocks padded
        // with their first row.
        for l in 0..PREDICT_LANES {
            let r = if l < out.len() { l } else { 0 };
            for (d, &v) in x[l * p..(l + 1) * p].iter_mut().zip(&rows[r * p..(r + 1) * p]) {
                *d = v as f32;
            }
        }
        let (ni, nl) = ((1usize << c.depth) - 1, 1usize << c.depth);
        let mut sum = [self.base_score; PREDICT_LANES];
        for t in 0..self.roots.len() {
            let split = &c.split[t * ni..(t + 1) * ni];
            let leaf = &c.leaf[t * nl..(t + 1) * nl];
            let mut at = [0usize; PREDICT_LANES];
            for _ in 0..c.depth {
                for (l, k) in at.iter_mut().enumerate() {
                    let c = split[*k];
                    *k = 2 * *k + 1 + goes_right(x[l * p + c.feature as usize], c.threshold);
                }
            }
            for (s, &k) in sum.iter_mut().zip(&at) {
                *s += leaf[k - ni];
            }
        }
        for (o, s) in out.iter_mut().zip(sum) {
            *o = f64::from(s);
        }
    }
}

impl Regressor for XgbModel {
    fn n_features(&self) -> usize {
        self.p
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.p);
        let mut s = self.base_score;
        match &self.complete {
            Some(c) => {
                let (ni, nl) = ((1usize << c.depth) - 1, 1usize << c.depth);
                for t in 0..self.roots.len() {
                    let mut k = 0;
                    for _ in 0..c.depth {
                        let cut = c.split[t * ni + k];
                        k = 2 * k + 1 + goes_right(row[cut.feature as usize] as f32, cut.threshold);
                    }
                    s += c.leaf[t * nl + k - ni];
                }
            }
            None => {
                for &r in &self.roots {
                    s += self.tree_value(r, row);
                }
            }
        }
        f64::from(s)
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        let p = self.p;
        out.par_chunks_mut(PREDICT_BLOCK).zip(x.as_slice().par_chunks(PREDICT_BLOCK * p)).for_each(|(o, rows)| match &self.complete {
            Some(c) => {
                let mut scratch = vec![0.0f32; PREDICT_LANES * p];
                for (o, r) in o.chunks_mut(PREDICT_LANES).zip(rows.chunks(PREDICT_LANES * p)) {
                    self.predict_lanes(c, r, o, &mut scratch);
                }
            }
            None => {
                for (o, r) in o.iter_mut().zip(rows.chunks_exact(p)) {
                    *o = self.predict_row(r);
                }
            }
        });
        out
    }
}

/// xgboost ≥ 2.0's intercept for `reg:squarederror` (`FitIntercept`: one Newton
/// step from 0, i.e. the mean of the single-precision targets), stored as `float`.
fn intercept(y: &[f32]) -> f32 {
    (y.iter().map(|&v| f64::from(v)).sum::<f64>() / y.len() as f64) as f32
}

/// The training data in xgboost's bins, laid out for the booster.
struct Binned {
    n: usize,
    p: usize,
    /// Each feature's cut points (a split is `x < cuts[f][b]`).
    cuts: Vec<Vec<f32>>,
    /// Bin of each value, column-major: `bins[f * n + i]`.
    bins: Vec<u16>,
    /// Where each feature's bins start in a histogram; `offsets[p]` = all bins.
    offsets: Vec<u32>,
    /// Each feature's most frequent bin. Its histogram entry is the node total
    /// minus the other bins, so it never has to be summed row by row.
    default_bin: Vec<u16>,
    /// Every row's other bins (histogram positions), CSR.
    row_ptr: Vec<u32>,
    entries: Vec<u32>,
}

impl Binned {
    fn new(cols: &[f32], n: usize, p: usize, max_bin: usize) -> Binned {
        // xgboost's cut points, then each value's bin: the number of cuts at or
        // below it, so `bin <= b` exactly when `x < cuts[b]`.
        let cuts: Vec<Vec<f32>> = cols.par_chunks(n).map(|c| sketch::cuts(c, max_bin)).collect();
        let mut bins = vec![0u16; n * p];
        bins.par_chunks_mut(n).zip(cols.par_chunks(n)).zip(&cuts).for_each(|((b, c), cut)| {
            for (o, &v) in b.iter_mut().zip(c) {
                *o = cut.partition_point(|&t| t <= v) as u16;
            }
        });
        let mut offsets = Vec::with_capacity(p + 1);
        let mut total = 0u32;
        for c in &cuts {
            offsets.push(total);
            total += c.len() as u32 + 1;
        }
        offsets.push(total);
        let default_bin: Vec<u16> = bins
            .par_chunks(n)
            .zip(&cuts)
            .map(|(b, c)| {
                let mut count = vec![0u32; c.len() + 1];
                for &v in b {
                    count[v as usize] += 1;
                }
                // Most frequent, lowest on ties.
                let best = count.iter().enumerate().fold((0, 0), |acc, (k, &c)| if c > acc.1 { (k, c) } else { acc });
                best.0 as u16
            })
            .collect();
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut entries = Vec::new();
        row_ptr.push(0u32);
        for i in 0..n {
            for f in 0..p {
                let b = bins[f * n + i];
                if b != default_bin[f] {
                    entries.push(offsets[f] + u32::from(b));
                }
            }
            row_ptr.push(entries.len() as u32);
        }
        Binned { n, p, cuts, bins, offsets, default_bin, row_ptr, entries }
    }

    fn total_bins(&self) -> usize {
        self.offsets[self.p] as usize
    }
}

/// Gradient and hessian sums.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Stats {
    g: f64,
    h: f64,
}

/// One non-empty histogram bin (`bin` is the position in a full histogram).
#[derive(Debug, Clone, Copy, PartialEq)]
struct HistBin {
    bin: u32,
    g: f64,
    h: f64,
}

/// A node's histogram: its non-empty bins in increasing position (so grouped
/// by feature, each feature's bins in increasing order), and its totals.
#[derive(Debug, Clone, Default, PartialEq)]
struct Hist {
    bins: Vec<HistBin>,
    total: Stats,
}

/// Rows per block when a big node's histogram is summed in parallel. The blocks
/// depend only on the node's rows, and their sums are added in block order, so
/// the result does not depend on the number of threads.
const HIST_BLOCK_ROWS: usize = 2048;

thread_local! {
    /// Per-thread dense scratch histogram, kept all-zero between uses.
    static SCRATCH: std::cell::RefCell<Vec<Stats>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl Hist {
    /// The histogram of `rows` (sampled training rows) with gradients `grad`
    /// (hessians are 1).
    fn build(data: &Binned, rows: &[u32], grad: &[f32]) -> Hist {
        let nb = data.total_bins();
        if rows.len() >= 2 * HIST_BLOCK_ROWS {
            let partial: Vec<(Vec<Stats>, Stats)> = rows
                .par_chunks(HIST_BLOCK_ROWS)
                .map(|block| {
                    let mut dense = vec![Stats::default(); nb];
                    let total = Self::accumulate::<false>(data, block, grad, &mut dense, &mut Vec::new());
                    (dense, total)
                })
                .collect();
            let mut iter = partial.into_iter();
            let (mut dense, mut total) = iter.next().unwrap_or_default();
            for (d, t) in iter {
                for (a, b) in dense.iter_mut().zip(&d) {
                    a.g += b.g;
                    a.h += b.h;
                }
                total.g += t.g;
                total.h += t.h;
            }
            return Self::extract(data, &mut dense, None, total);
        }
        SCRATCH.with(|s| {
            let mut dense = s.borrow_mut();
            if dense.len() != nb {
                *dense = vec![Stats::default(); nb];
            }
            // Track the bins touched when they are few (then only they are read
            // back), else read the whole scratch back.
            let expected = rows.len() * data.entries.len() / data.n.max(1);
            let mut touched = Vec::new();
            if expected * 8 < nb {
                let total = Self::accumulate::<true>(data, rows, grad, &mut dense, &mut touched);
                Self::extract(data, &mut dense, Some(touched), total)
            } else {
                let total = Self::accumulate::<false>(data, rows, grad, &mut dense, &mut touched);
                Self::extract(data, &mut dense, None, total)
            }
        })
    }

    /// Add each row's non-default bins into `dense` (listing in `touched` those
    /// it makes non-zero, if `TRACK`); returns the rows' totals.
    fn accumulate<const TRACK: bool>(data: &Binned, rows: &[u32], grad: &[f32], dense: &mut [Stats], touched: &mut Vec<u32>) -> Stats {
        let mut total = Stats::default();
        for &i in rows {
            let i = i as usize;
            let g = f64::from(grad[i]);
            total.g += g;
            total.h += 1.0;
            for &e in &data.entries[data.row_ptr[i] as usize..data.row_ptr[i + 1] as usize] {
                let s = &mut dense[e as usize];
                if TRACK && s.h == 0.0 {
                    touched.push(e);
                }
                s.g += g;
                s.h += 1.0;
            }
        }
        total
    }

    /// Turn the dense sums into the sparse histogram, filling in each feature's
    /// default bin, and leave `dense` all-zero. `touched` lists the non-zero
    /// positions (unsorted); `None` means any position may be non-zero.
    fn extract(data: &Binned, dense: &mut [Stats], touched: Option<Vec<u32>>, total: Stats) -> Hist {
        // The non-default bins, in order.
        let mut others: Vec<HistBin> = Vec::new();
        match touched {
            Some(mut t) => {
                t.sort_unstable();
                others.reserve(t.len());
                for b in t {
                    let s = std::mem::take(&mut dense[b as usize]);
                    others.push(HistBin { bin: b, g: s.g, h: s.h });
                }
            }
            None => {
                for (b, s) in dense.iter_mut().enumerate() {
                    if s.h != 0.0 {
                        let s = std::mem::take(s);
                        others.push(HistBin { bin: b as u32, g: s.g, h: s.h });
                    }
                }
            }
        }
        // Each feature's default bin is what its other bins leave of the total.
        let mut out = Vec::with_capacity(others.len() + data.p);
        let mut k = 0;
        for f in 0..data.p {
            let start = k;
            let end = data.offsets[f + 1];
            let (mut sg, mut sh) = (0.0, 0.0);
            while k < others.len() && others[k].bin < end {
                sg += others[k].g;
                sh += others[k].h;
                k += 1;
            }
            let def = data.offsets[f] + u32::from(data.default_bin[f]);
            let mine = &others[start..k];
            let at = mine.partition_point(|b| b.bin < def);
            out.extend_from_slice(&mine[..at]);
            let d = HistBin { bin: def, g: total.g - sg, h: total.h - sh };
            if d.h > 0.0 {
                out.push(d);
            }
            out.extend_from_slice(&mine[at..]);
        }
        Hist { bins: out, total }
    }

    /// `parent - child` in place (the sibling's histogram), dropping bins left empty.
    fn subtract_from(mut parent: Hist, child: &Hist) -> Hist {
        // The child's bins are a subset of the parent's: one merge pass,
        // compacting as it goes.
        let (bins, cb) = (&mut parent.bins, &child.bins);
        let (mut j, mut w) = (0, 0);
        for r in 0..bins.len() {
            let mut b = bins[r];
            if j < cb.len() && cb[j].bin == b.bin {
                b.g -= cb[j].g;
                b.h -= cb[j].h;
                j += 1;
            }
            if b.h > 0.0 {
                bins[w] = b;
                w += 1;
            }
        }
        bins.truncate(w);
        parent.total = Stats { g: parent.total.g - child.total.g, h: parent.total.h - child.total.h };
        parent
    }
}

/// The regularisation of the split search and leaf weights (xgboost `TrainParam`).
#[derive(Debug, Clone, Copy)]
struct Reg {
    lambda: f64,
    alpha: f64,
    min_child_weight: f64,
    gamma: f32,
    eta: f32,
}

impl Reg {
    fn threshold_l1(&self, g: f64) -> f64 {
        if g > self.alpha {
            g - self.alpha
        } else if g < -self.alpha {
            g + self.alpha
        } else {
            0.0
        }
    }

    /// xgboost `CalcGain` (no max_delta_step, no constraints), as `float`.
    fn gain(&self, s: Stats) -> f32 {
        if s.h <= 0.0 {
            return 0.0;
        }
        self.gain_of(s.g, s.h)
    }

    /// `CalcGain` for `h > 0`: `ThresholdL1(g, alpha)² / (h + lambda)` in double,
    /// stored as `float`.
    #[inline(always)]
    fn gain_of(&self, g: f64, h: f64) -> f32 {
        let t = if self.alpha == 0.0 { g } else { self.threshold_l1(g) };
        (t * t / (h + self.lambda)) as f32
    }

    /// xgboost `CalcWeight`, as `float`, times `eta` (the stored leaf value).
    fn leaf(&self, s: Stats) -> f32 {
        let w = if s.h < self.min_child_weight || s.h <= 0.0 { 0.0 } else { -self.threshold_l1(s.g) / (s.h + self.lambda) };
        (w as f32) * self.eta
    }
}

/// The best split of a node: `x[feature] < cuts[feature][bin]` goes left.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Split {
    loss_chg: f32,
    feature: usize,
    bin: u16,
    left: Stats,
    right: Stats,
}

/// xgboost's `EnumerateSplit` (forward) over every feature allowed, keeping the
/// highest loss change; ties go to the lower feature, then the lower bin (as
/// `SplitEntry::Update`). Returns it only if xgboost would apply it.
fn best_split(hist: &Hist, stats: Stats, data: &Binned, allowed: &[bool], reg: &Reg) -> Option<Split> {
    let best = if hist.bins.len() < PARALLEL_SPLIT_BINS {
        best_split_of(&hist.bins, 0..data.p, stats, data, allowed, reg)
    } else {
        // Features in fixed chunks, best of each, then the chunks in order taking
        // only strictly better ones: the same result as one scan, for any number
        // of threads.
        let chunks: Vec<(usize, usize)> = (0..data.p).step_by(SPLIT_CHUNK_FEATURES).map(|f| (f, (f + SPLIT_CHUNK_FEATURES).min(data.p))).collect();
        let found: Vec<Option<Split>> = chunks
            .par_iter()
            .map(|&(f0, f1)| {
                let lo = hist.bins.partition_point(|b| b.bin < data.offsets[f0]);
                let hi = hist.bins.partition_point(|b| b.bin < data.offsets[f1]);
                best_split_of(&hist.bins[lo..hi], f0..f1, stats, data, allowed, reg)
            })
            .collect();
        found.into_iter().flatten().fold(None, |acc: Option<Split>, s| match acc {
            Some(a) if s.loss_chg <= a.loss_chg => Some(a),
            _ => Some(s),
        })
    };
    // `CPUExpandEntry::IsValid`.
    best.filter(|s| s.loss_chg > K_RT_EPS && s.loss_chg >= reg.gamma && s.left.h != 0.0 && s.right.h != 0.0)
}

/// Nodes with at least this many non-empty bins search their features in parallel.
const PARALLEL_SPLIT_BINS: usize = 4096;
/// Features per parallel task of the split search.
const SPLIT_CHUNK_FEATURES: usize = 16;

/// The best candidate among `features` (whose non-empty bins are `bins`).
fn best_split_of(bins: &[HistBin], features: std::ops::Range<usize>, stats: Stats, data: &Binned, allowed: &[bool], reg: &Reg) -> Option<Split> {
    let root_gain = reg.gain(stats);
    let mut best: Option<Split> = None;
    // SplitEntry starts at loss_chg 0 and takes strictly better candidates only.
    let mut best_loss = 0.0f32;
    let mut k = 0;
    for f in features {
        let end = data.offsets[f + 1];
        let start = k;
        while k < bins.len() && bins[k].bin < end {
            k += 1;
        }
        if !allowed[f] || k - start < 2 {
            continue;
        }
        let (mut lg, mut lh) = (0.0f64, 0.0f64);
        // The last non-empty bin would send every row left.
        for b in &bins[start..k - 1] {
            lg += b.g;
            lh += b.h;
            let rh = stats.h - lh;
            if lh < reg.min_child_weight || rh < reg.min_child_weight {
                continue;
            }
            let rg = stats.g - lg;
            // Both sides hold rows, so h >= 1 and the gains are finite.
            let loss_chg = (reg.gain_of(lg, lh) + reg.gain_of(rg, rh)) - root_gain;
            if loss_chg > best_loss {
                best_loss = loss_chg;
                best = Some(Split { loss_chg, feature: f, bin: (b.bin - data.offsets[f]) as u16, left: Stats { g: lg, h: lh }, right: Stats { g: rg, h: rh } });
            }
        }
    }
    best
}

/// A node being grown: its slot in the tree, its rows (a range of the tree's row
/// index), its sums as the parent's split search computed them, its histogram.
struct Grow {
    slot: usize,
    start: usize,
    end: usize,
    stats: Stats,
    hist: Hist,
}

/// A node being split: its growth state, its split, the slot of its left child.
type SplitWork = (Grow, Split, usize);

/// One fitted tree: nodes (children after parents), each split's bin, and each
/// leaf's rows (ranges of `rows`).
struct Tree {
    nodes: Vec<FlatNode>,
    split_bins: Vec<u16>,
    rows: Vec<u32>,
    leaves: Vec<(usize, usize, usize)>,
}

impl Tree {
    /// Grow one tree depth-wise on `rows`, as xgboost's `hist` updater with
    /// `grow_policy='depthwise'`: every node of a level that has a valid split
    /// is split, down to `max_depth`.
    fn grow(data: &Binned, mut rows: Vec<u32>, grad: &[f32], allowed: &[bool], reg: &Reg, max_depth: usize) -> Tree {
        let hist = Hist::build(data, &rows, grad);
        let stats = hist.total;
        let mut tree =
            Tree { nodes: vec![FlatNode { feature: LEAF, value: 0.0, left: 0, right: 0 }], split_bins: vec![0], rows: Vec::new(), leaves: Vec::new() };
        let mut level = vec![Grow { slot: 0, start: 0, end: rows.len(), stats, hist }];
        for depth in 0..=max_depth {
            let splits: Vec<Option<Split>> =
                if depth == max_depth { vec![None; level.len()] } else { level.par_iter().map(|g| best_split(&g.hist, g.stats, data, allowed, reg)).collect() };
            // Leaves, and the children of the split nodes (numbered in level order).
            let mut work = Vec::new();
            for (g, s) in level.into_iter().zip(splits) {
                match s {
                    None => {
                        tree.nodes[g.slot] = FlatNode { feature: LEAF, value: reg.leaf(g.stats), left: 0, right: 0 };
                        tree.leaves.push((g.slot, g.start, g.end));
                    }
                    Some(s) => {
                        let left = tree.nodes.len();
                        tree.nodes[g.slot] =
                            FlatNode { feature: s.feature as u32, value: data.cuts[s.feature][s.bin as usize], left: left as u32, right: left as u32 + 1 };
                        tree.split_bins[g.slot] = s.bin;
                        tree.nodes.extend([FlatNode { feature: LEAF, value: 0.0, left: 0, right: 0 }; 2]);
                        tree.split_bins.extend([0, 0]);
                        work.push((g, s, left));
                    }
                }
            }
            if work.is_empty() {
                break;
            }
            // Partition each split node's rows (stable: left rows first), in parallel
            // on the disjoint ranges.
            let mut parts: Vec<(&mut [u32], SplitWork)> = Vec::with_capacity(work.len());
            let mut rest: &mut [u32] = &mut rows;
            let mut consumed = 0;
            for w in work {
                let tail = std::mem::take(&mut rest).split_at_mut(w.0.start - consumed).1;
                let (mine, tail) = tail.split_at_mut(w.0.end - w.0.start);
                rest = tail;
                consumed = w.0.end;
                parts.push((mine, w));
            }
            let build_children = depth + 1 < max_depth;
            let next: Vec<[Grow; 2]> = parts
                .into_par_iter()
                .map(|(mine, (g, s, left))| {
                    let col = &data.bins[s.feature * data.n..(s.feature + 1) * data.n];
                    let (l, r): (Vec<u32>, Vec<u32>) = mine.iter().partition(|&&i| col[i as usize] <= s.bin);
                    let n_left = l.len();
                    mine[..n_left].copy_from_slice(&l);
                    mine[n_left..].copy_from_slice(&r);
                    // Sum the smaller child; the other is the parent minus it.
                    let (hl, hr) = if !build_children {
                        (Hist::default(), Hist::default())
                    } else if n_left <= mine.len() - n_left {
                        let hl = Hist::build(data, &mine[..n_left], grad);
                        let hr = Hist::subtract_from(g.hist, &hl);
                        (hl, hr)
                    } else {
                        let hr = Hist::build(data, &mine[n_left..], grad);
                        let hl = Hist::subtract_from(g.hist, &hr);
                        (hl, hr)
                    };
                    let mid = g.start + n_left;
                    [
                        Grow { slot: left, start: g.start, end: mid, stats: s.left, hist: hl },
                        Grow { slot: left + 1, start: mid, end: g.end, stats: s.right, hist: hr },
                    ]
                })
                .collect();
            level = next.into_iter().flatten().collect();
        }
        tree.rows = rows;
        tree
    }

    /// The leaf a training row (by its bins) falls in.
    fn leaf_of(&self, data: &Binned, i: usize) -> f32 {
        let mut k = 0;
        loop {
            let n = self.nodes[k];
            if n.feature == LEAF {
                return n.value;
            }
            let b = data.bins[n.feature as usize * data.n + i];
            k = if b <= self.split_bins[k] { n.left } else { n.right } as usize;
        }
    }
}

/// Fit the booster: xgboost's `gbtree` + `hist` loop for `reg:squarederror`.
fn fit_forest(params: &XgbParams, x: &Matrix, y: &[f64], seed: u64) -> Result<(XgbModel, Vec<f32>), ModelError> {
    let (n, p) = (x.rows(), x.cols());
    // Row numbers, sparse entries and histogram positions are u32.
    if (n as u64) * (p as u64) >= u64::from(u32::MAX) || (p as u64) * (params.max_bin as u64 + 1) >= u64::from(u32::MAX) {
        return Err(backend(format!("{n} rows x {p} features (max_bin {}) is beyond this booster's 32-bit indices", params.max_bin)));
    }
    // Column-major single precision, as xgboost's DMatrix holds the data.
    let mut cols = vec![0.0f32; n * p];
    for (i, r) in x.iter_rows().enumerate() {
        for (j, &v) in r.iter().enumerate() {
            cols[j * n + i] = to_f32("x", v, i, j)?;
        }
    }
    let y32: Vec<f32> = y.iter().enumerate().map(|(i, &v)| to_f32("y", v, i, 0)).collect::<Result<_, _>>()?;
    let data = Binned::new(&cols, n, p, params.max_bin);
    drop(cols);

    let reg = Reg {
        lambda: f64::from(params.reg_lambda as f32),
        alpha: f64::from(params.reg_alpha as f32),
        min_child_weight: f64::from(params.min_child_weight as f32),
        gamma: params.gamma as f32,
        eta: params.learning_rate as f32,
    };
    let base_score = intercept(&y32);
    // xgboost's prediction cache, in single precision.
    let mut yhat = vec![base_score; n];
    let mut grad = vec![0.0f32; n];
    let seeds = SeedTree::new(seed);
    let mut row_rng = seeds.stream("xgboost/subsample");
    let mut col_rng = seeds.stream("xgboost/colsample_bytree");
    // ColumnSampler: max(1, (int)(colsample * n_features)) per tree.
    let n_cols = ((params.colsample_bytree as f32 * p as f32) as usize).clamp(1, p);
    let mut allowed = vec![true; p];

    let mut model = XgbModel { p, base_score, nodes: Vec::new(), roots: Vec::with_capacity(params.n_estimators), complete: None };
    for _ in 0..params.n_estimators {
        // reg:squarederror: g = prediction - label, h = 1.
        grad.par_iter_mut().zip(&yhat).zip(&y32).for_each(|((g, &f), &t)| *g = f - t);
        let rows: Vec<u32> =
            if params.subsample < 1.0 { (0..n as u32).filter(|_| rng::uniform01(&mut row_rng) < params.subsample).collect() } else { (0..n as u32).collect() };
        if n_cols < p {
            allowed.fill(false);
            let mut perm = rng::permutation(&mut col_rng, p);
            perm.truncate(n_cols);
            for f in perm {
                allowed[f] = true;
            }
        }
        let tree = Tree::grow(&data, rows, &grad, &allowed, &reg, params.max_depth);
        // Update the prediction cache: sampled rows from their leaves, the others
        // by walking the tree.
        let mut seen = vec![false; n];
        for &(slot, start, end) in &tree.leaves {
            let v = tree.nodes[slot].value;
            for &i in &tree.rows[start..end] {
                yhat[i as usize] += v;
                seen[i as usize] = true;
            }
        }
        if tree.rows.len() < n {
            for i in (0..n).filter(|&i| !seen[i]) {
                yhat[i] += tree.leaf_of(&data, i);
            }
        }
        let offset = model.nodes.len() as u32;
        model.roots.push(offset);
        model
            .nodes
            .extend(tree.nodes.iter().map(|nd| if nd.feature == LEAF { *nd } else { FlatNode { left: nd.left + offset, right: nd.right + offset, ..*nd } }));
    }
    model.complete = Complete::new(&model.nodes, &model.roots);
    Ok((model, yhat))
}

/// xgboost's cut points: its weighted quantile sketch (`WQuantileSketch`,
/// `xgboost/src/common/quantile.{h,cc}`), replayed step by step in single
/// precision so the cuts come out bit-identical to
/// `QuantileDMatrix(X, max_bin=…).get_quantile_cut()`.
///
/// Per column, with unit weights: values are pushed in row order into a queue
/// (runs of equal values merged) of `2 · limit_size` entries; a full queue is
/// sorted into a summary (value, rmin, rmax, wmin) and merged into a
/// multi-level sketch, each level pruned to `limit_size`. The final summary is
/// pruned to `8 · max_bin` entries, then to `max_bin + 1`; entries 1..max_bin-1
/// of that are the cuts (entry 0, the minimum, is not a cut).
mod sketch {
    /// One summary entry: a value with the bounds of its rank.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(super) struct Entry {
        rmin: f32,
        rmax: f32,
        wmin: f32,
        value: f32,
    }

    impl Entry {
        fn rmin_next(&self) -> f32 {
            self.rmin + self.wmin
        }
        fn rmax_prev(&self) -> f32 {
            self.rmax - self.wmin
        }
    }

    /// xgboost `WQSketch::kFactor`.
    const K_FACTOR: f32 = 8.0;

    /// `LimitSizeLevel(maxn, eps)`: the size of each sketch level.
    fn limit_size(maxn: usize, eps: f64) -> usize {
        let mut nlevel = 1usize;
        loop {
            let limit = (((nlevel as f64) / eps).ceil() as usize + 1).min(maxn);
            if (1usize << nlevel).saturating_mul(limit) >= maxn {
                return limit;
            }
            nlevel += 1;
        }
    }

    /// `Queue::MakeSummary`: sort, merge equal values, exact ranks.
    fn summarise(queue: &mut [(f32, f32)]) -> Vec<Entry> {
        queue.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut out: Vec<Entry> = Vec::with_capacity(queue.len());
        let mut wsum = 0.0f32;
        let mut i = 0;
        while i < queue.len() {
            let (value, mut w) = queue[i];
            let mut j = i + 1;
            while j < queue.len() && queue[j].0 == value {
                w += queue[j].1;
                j += 1;
            }
            out.push(Entry { rmin: wsum, rmax: wsum + w, wmin: w, value });
            wsum += w;
            i = j;
        }
        out
    }

    /// `WQSummary::SetPrune`: keep at most `maxsize` entries, evenly spread in rank.
    pub(super) fn prune(src: &[Entry], maxsize: usize) -> Vec<Entry> {
        if src.len() <= maxsize {
            return src.to_vec();
        }
        let begin = src[0].rmax;
        let range = src[src.len() - 1].rmin - src[0].rmax;
        let n = maxsize - 1;
        let mut out = Vec::with_capacity(maxsize);
        out.push(src[0]);
        let (mut i, mut last) = (1usize, 0usize);
        for k in 1..n {
            let dx2 = 2.0f32 * ((k as f32 * range) / n as f32 + begin);
            while i < src.len() - 1 && dx2 >= src[i + 1].rmax + src[i + 1].rmin {
                i += 1;
            }
            if i == src.len() - 1 {
                break;
            }
            if dx2 < src[i].rmin_next() + src[i + 1].rmax_prev() {
                if i != last {
                    out.push(src[i]);
                    last = i;
                }
            } else if i + 1 != last {
                out.push(src[i + 1]);
                last = i + 1;
            }
        }
        if last != src.len() - 1 {
            out.push(src[src.len() - 1]);
        }
        out
    }

    /// `WQSummary::SetCombine` (merge two summaries) followed by `FixError`.
    fn combine(sa: &[Entry], sb: &[Entry]) -> Vec<Entry> {
        if sa.is_empty() {
            return sb.to_vec();
        }
        if sb.is_empty() {
            return sa.to_vec();
        }
        let mut out = Vec::with_capacity(sa.len() + sb.len());
        let (mut a, mut b) = (0usize, 0usize);
        let (mut a_prev, mut b_prev) = (0.0f32, 0.0f32);
        while a < sa.len() && b < sb.len() {
            let (x, y) = (sa[a], sb[b]);
            if x.value == y.value {
                out.push(Entry { rmin: x.rmin + y.rmin, rmax: x.rmax + y.rmax, wmin: x.wmin + y.wmin, value: x.value });
                a_prev = x.rmin_next();
                b_prev = y.rmin_next();
                a += 1;
                b += 1;
            } else if x.value < y.value {
                out.push(Entry { rmin: x.rmin + b_prev, rmax: x.rmax + y.rmax_prev(), wmin: x.wmin, value: x.value });
                a_prev = x.rmin_next();
                a += 1;
            } else {
                out.push(Entry { rmin: y.rmin + a_prev, rmax: y.rmax + x.rmax_prev(), wmin: y.wmin, value: y.value });
                b_prev = y.rmin_next();
                b += 1;
            }
        }
        let b_rmax = sb[sb.len() - 1].rmax;
        for x in &sa[a..] {
            out.push(Entry { rmin: x.rmin + b_prev, rmax: x.rmax + b_rmax, wmin: x.wmin, value: x.value });
        }
        let a_rmax = sa[sa.len() - 1].rmax;
        for y in &sb[b..] {
            out.push(Entry { rmin: y.rmin + a_prev, rmax: y.rmax + a_rmax, wmin: y.wmin, value: y.value });
        }
        // FixError: ranks must not decrease.
        let (mut prev_rmin, mut prev_rmax) = (0.0f32, 0.0f32);
        for e in &mut out {
            if e.rmin < prev_rmin {
                e.rmin = prev_rmin;
            } else {
                prev_rmin = e.rmin;
            }
            if e.rmax < prev_rmax {
                e.rmax = prev_rmax;
            }
            let next = e.rmin_next();
            if e.rmax < next {
                e.rmax = next;
            }
            prev_rmax = e.rmax;
        }
        out
    }

    /// `WQuantileSketch` for one column, unit weights.
    struct Sketch {
        limit: usize,
        capacity: usize,
        queue: Vec<(f32, f32)>,
        /// Level 0 is scratch space, as in xgboost.
        levels: Vec<Vec<Entry>>,
    }

    impl Sketch {
        fn new(maxn: usize, eps: f64) -> Sketch {
            // The queue starts with room for one value and grows on the second.
            Sketch { limit: limit_size(maxn, eps), capacity: 1, queue: Vec::new(), levels: Vec::new() }
        }

        fn push(&mut self, x: f32) {
            if self.queue.len() == self.capacity && self.queue.last().is_some_and(|l| l.0 != x) {
                if self.capacity == 1 {
                    self.capacity = 2 * self.limit;
                } else {
                    let temp = summarise(&mut self.queue);
                    self.queue.clear();
                    self.push_temp(temp);
                }
            }
            match self.queue.last_mut() {
                Some(l) if l.0 == x => l.1 += 1.0,
                _ => self.queue.push((x, 1.0)),
            }
        }

        fn push_temp(&mut self, mut temp: Vec<Entry>) {
            let mut l = 1;
            loop {
                if self.levels.len() < l + 1 {
                    self.levels.resize(l + 1, Vec::new());
                }
                if self.levels[l].is_empty() {
                    self.levels[l] = prune(&temp, self.limit);
                    return;
                }
                self.levels[0] = prune(&temp, self.limit);
                temp = combine(&self.levels[0], &self.levels[l]);
                if temp.len() > self.limit {
                    self.levels[l].clear();
                } else {
                    self.levels[l] = temp;
                    return;
                }
                l += 1;
            }
        }

        fn summary(mut self) -> Vec<Entry> {
            let out = summarise(&mut self.queue);
            if self.levels.is_empty() {
                return if out.len() > self.limit { prune(&out, self.limit) } else { out };
            }
            self.levels[0] = prune(&out, self.limit);
            for l in 1..self.levels.len() {
                if self.levels[l].is_empty() {
                    continue;
                }
                if self.levels[0].is_empty() {
                    self.levels[0] = self.levels[l].clone();
                } else {
                    let merged = combine(&self.levels[0], &self.levels[l]);
                    self.levels[0] = prune(&merged, self.limit);
                }
            }
            std::mem::take(&mut self.levels[0])
        }
    }

    /// xgboost's cut points of one (non-empty, finite) column for `max_bin`, in
    /// increasing order, without the minimum and without the sentinel above the
    /// maximum: a split is `x < cut`.
    pub(super) fn cuts(column: &[f32], max_bin: usize) -> Vec<f32> {
        let n = column.len();
        let n_bins = max_bin.min(n).max(1);
        let eps = 1.0 / f64::from(n_bins as f32 * K_FACTOR);
        let mut sk = Sketch::new(n, eps);
        for &v in column {
            sk.push(v);
        }
        let summary = sk.summary();
        // AllReduce (one worker): prune to the intermediate size.
        let intermediate = n.min((max_bin as f32 * K_FACTOR) as usize);
        let summary = prune(&summary, intermediate);
        // MakeCuts and AddCutPoint.
        let max_num_bins = intermediate.min(max_bin);
        let a = prune(&summary, max_num_bins + 1);
        let required = a.len().min(max_num_bins);
        let mut out: Vec<f32> = Vec::with_capacity(required);
        for e in a.iter().take(required).skip(1) {
            if out.last().is_none_or(|&l| e.value > l) {
                out.push(e.value);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::rng::{self, SeedTree};

    fn fit(p: &XgbParams, x: &Matrix, y: &[f64]) -> XgbModel {
        XgBoost::fit(p, x, y, 0).unwrap()
    }

    fn col(x: &[f64]) -> Matrix {
        Matrix::from_vec(x.len(), 1, x.to_vec())
    }

    /// The little data set whose xgboost 3.2.0 predictions are pinned below.
    fn reference_data() -> (Matrix, Vec<f64>) {
        let n = 60;
        let mut x = Vec::with_capacity(n * 3);
        let mut y = Vec::with_capacity(n);
        for i in 0..n {
            let r = [((i * 37) % 23) as f64, ((i * 11) % 7) as f64, ((i * 5) % 13) as f64 - 6.0];
            x.extend_from_slice(&r);
            y.push(r[0] * 0.5 + if r[1] > 3.0 { 4.0 } else { -1.0 } + 0.25 * r[2] * r[2] + ((i * 13) % 9) as f64 / 8.0);
        }
        (Matrix::from_vec(n, 3, x), y)
    }

    fn random_data(seed: u64, n: usize, p: usize) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("xgb-test");
        let mut x = vec![0.0; n * p];
        for v in x.iter_mut() {
            // Marker-like: mostly a constant "absent" value, else continuous.
            *v = if rng::uniform01(&mut r) < 0.6 { -0.3 } else { rng::uniform(&mut r, 0.0, 5.0) };
        }
        let y = (0..n).map(|i| x[i * p] * 2.0 - x[i * p + 1] + (x[i * p + 2] > 2.0) as u8 as f64 * 3.0 + rng::uniform01(&mut r)).collect();
        (Matrix::from_vec(n, p, x), y)
    }

    #[test]
    fn sketch_matches_xgboost_cuts() {
        // xgboost 3.2.0: QuantileDMatrix(col, max_bin=mb).get_quantile_cut(), without
        // the leading minimum and the trailing sentinel: (count, first 3, last 3, sum).
        let column = |kind: &str, n: usize| -> Vec<f32> {
            (0..n)
                .map(|i| {
                    let v = (i * 7919) % 10007;
                    (match kind {
                        "ties" => v % 500,
                        "mass" if i % 10 != 0 => 0,
                        _ => v,
                    }) as f32
                })
                .collect()
        };
        type Case = (&'static str, usize, usize, usize, [f32; 3], [f32; 3], f64);
        let cases: [Case; 5] = [
            ("plain", 9000, 256, 255, [40., 78., 117.], [9889., 9928., 9967.], 1275982.0),
            ("plain", 300, 256, 255, [48., 96., 125.], [9853., 9901., 9930.], 1274855.0),
            ("ties", 9000, 256, 255, [2., 4., 6.], [493., 495., 497.], 63601.0),
            ("mass", 20000, 256, 255, [84., 92., 177.], [9905., 9990., 9998.], 1284493.0),
            ("plain", 9000, 16, 15, [637., 1256., 1893.], [8119., 8735., 9380.], 75003.0),
        ];
        for (kind, n, mb, count, first, last, sum) in cases {
            let c = sketch::cuts(&column(kind, n), mb);
            let label = format!("{kind} n={n} max_bin={mb}");
            assert_eq!(c.len(), count, "{label}");
            assert_eq!(c[..3], first, "{label}");
            assert_eq!(c[count - 3..], last, "{label}");
            assert_eq!(c.iter().map(|&v| f64::from(v)).sum::<f64>(), sum, "{label}");
        }
        // Few distinct values: every value but the smallest is a cut.
        assert_eq!(sketch::cuts(&[3.0, 1.0, 2.0, 2.0, 1.0], 256), vec![2.0, 3.0]);
        assert_eq!(sketch::cuts(&[5.0; 4], 256), Vec::<f32>::new());
    }

    #[test]
    fn one_round_of_depth_one_known_answer() {
        // base = mean(y) = 4; gradients g = base - y = [4, 4, 3, -2, -3, -6], h = 1.
        // Split x < 4: G_L = 11, G_R = -11, gain 11²/4 + 11²/4 - 0 = 60.5, the best of
        // the five (x<2: 10.7, x<3: 34.1, x<5: 43.2, x<6: 24). Leaves -G/(H+λ)·eta:
        // -11/4·0.3 = -0.825 and +0.825 (xgboost 3.2.0: leaf=∓0.825000048).
        let x = col(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let y = [0.0, 0.0, 1.0, 6.0, 7.0, 10.0];
        let p = XgbParams { n_estimators: 1, max_depth: 1, ..XgbParams::default() };
        let m = fit(&p, &x, &y);
        assert_eq!(m.base_score(), 4.0);
        assert_eq!(m.n_trees(), 1);
        let root = m.nodes[m.roots[0] as usize];
        assert_eq!((root.feature, root.value), (0, 4.0));
        let (l, r) = (m.nodes[root.left as usize], m.nodes[root.right as usize]);
        assert_eq!((l.feature, r.feature), (LEAF, LEAF));
        assert!((f64::from(l.value) + 0.825).abs() < 1e-6 && (f64::from(r.value) - 0.825).abs() < 1e-6);
        let pred = m.predict(&x).unwrap();
        for (i, v) in pred.iter().enumerate() {
            let want = if i < 3 { 3.175 } else { 4.825 };
            assert!((v - want).abs() < 1e-6, "row {i}: {v}");
        }
        // λ = 0: leaves -G/H·eta = -11/3·0.3 = -1.1.
        let m0 = fit(&XgbParams { reg_lambda: 0.0, ..p.clone() }, &x, &y);
        assert!((m0.predict_row(&[1.0]) - 2.9).abs() < 1e-6);
        // The split can be on a second feature: feature 0 is constant here.
        let x2 = Matrix::from_rows(&[[9.0, 1.0], [9.0, 2.0], [9.0, 3.0], [9.0, 4.0], [9.0, 5.0], [9.0, 6.0]]);
        let m2 = fit(&p, &x2, &y);
        let root2 = m2.nodes[m2.roots[0] as usize];
        assert_eq!((root2.feature, root2.value), (1, 4.0));
    }

    #[test]
    fn gamma_and_min_child_weight_block_splits() {
        let x = col(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let y = [0.0, 0.0, 1.0, 6.0, 7.0, 10.0];
        let p = XgbParams { n_estimators: 1, max_depth: 1, ..XgbParams::default() };
        let leaves = |q: &XgbParams| fit(q, &x, &y).nodes.iter().filter(|n| n.feature == LEAF).count();
        // The best split gains 60.5 (see the known-answer test).
        assert_eq!(leaves(&XgbParams { gamma: 60.0, ..p.clone() }), 2);
        assert_eq!(leaves(&XgbParams { gamma: 61.0, ..p.clone() }), 1);
        // Children need a hessian sum (= row count) of at least min_child_weight.
        assert_eq!(leaves(&XgbParams { min_child_weight: 3.0, ..p.clone() }), 2);
        assert_eq!(leaves(&XgbParams { min_child_weight: 4.0, ..p.clone() }), 1);
    }

    #[test]
    fn base_score_is_the_mean_target_in_single_precision() {
        let x = col(&[1.0, 2.0, 3.0]);
        let y = [0.1, 0.2, 0.4];
        let m = fit(&XgbParams { min_child_weight: 10.0, ..XgbParams::default() }, &x, &y);
        let mean32 = ((0.1f32 as f64 + 0.2f32 as f64 + 0.4f32 as f64) / 3.0) as f32;
        assert_eq!(m.base_score(), f64::from(mean32));
        // No split is possible, and the root leaves are ~0: predictions are the mean.
        assert!(m.nodes.iter().all(|n| n.feature == LEAF));
        assert!((m.predict_row(&[2.0]) - 0.7 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn matches_xgboost_reference_predictions() {
        // xgboost 3.2.0, XGBRegressor(**kw).fit(X, y).predict(q) on `reference_data`.
        let (x, y) = reference_data();
        let q = Matrix::from_rows(&[[0.0, 0.0, 0.0], [5.0, 4.0, -3.0], [22.0, 6.0, 6.0], [11.5, 2.0, 1.0], [3.0, 5.0, -6.0]]);
        let close = |got: &[f64], want: &[f64], tol: f64, what: &str| {
            assert!(got.iter().zip(want).all(|(g, w)| (g - w).abs() < tol), "{what}: {got:?} vs xgboost {want:?}");
        };
        // n_estimators=5: the same trees, so the same predictions anywhere.
        let m5 = fit(&XgbParams { n_estimators: 5, ..XgbParams::default() }, &x, &y);
        close(&m5.predict(&q).unwrap(), &[4.381770610809326, 9.706298828125, 18.605924606323242, 6.130125522613525, 8.881726264953613], 1e-5, "5 rounds");
        // Defaults (100 rounds). Once the residuals are ~1e-3, candidate splits that
        // cut a 2-row node the same way tie, and rounding picks among them
        // differently (see the module docs): training rows still agree, off-sample
        // queries need not.
        let m = fit(&XgbParams::default(), &x, &y);
        let rows = x.select_rows(&[0, 7, 19, 33, 58]);
        close(&m.predict(&rows).unwrap(), &[8.00004768371582, 4.375898361206055, 11.998695373535156, 8.000211715698242, 4.3754143714904785], 1e-3, "defaults");
        // max_depth=3, learning_rate=0.1, n_estimators=20, reg_lambda=2, min_child_weight=3, gamma=0.5
        let p = XgbParams { max_depth: 3, learning_rate: 0.1, n_estimators: 20, reg_lambda: 2.0, min_child_weight: 3.0, gamma: 0.5, ..XgbParams::default() };
        close(
            &fit(&p, &x, &y).predict(&q).unwrap(),
            &[4.521770000457764, 8.861310958862305, 18.60323715209961, 5.7022385597229, 8.861310958862305],
            1e-5,
            "variant",
        );
    }

    #[test]
    fn predictor_reproduces_the_training_prediction_cache() {
        // The cache is updated from leaf row ranges (and bins for rows sampled
        // out); the predictor walks thresholds on the raw values. Both sum the
        // same f32 leaves in the same order, so they agree bit for bit.
        // 803 rows: the lane predictor's last block is short.
        let (x, y) = random_data(3, 803, 6);
        let deep = XgbParams { max_depth: 20, n_estimators: 5, min_child_weight: 0.0, ..XgbParams::default() };
        for p in [XgbParams::default(), XgbParams { subsample: 0.6, colsample_bytree: 0.5, max_depth: 4, ..XgbParams::default() }, deep.clone()] {
            let (m, cache) = fit_forest(&p, &x, &y, 9).unwrap();
            // Shallow forests are walked as complete trees, deep ones node by node.
            assert_eq!(m.complete.is_none(), p == deep, "{p:?}");
            let want: Vec<f64> = cache.iter().map(|&v| f64::from(v)).collect();
            assert_eq!(m.predict_batch(&x), want);
            let rows: Vec<f64> = x.iter_rows().map(|r| m.predict_row(r)).collect();
            assert_eq!(rows, want);
        }
    }

    /// Histogram of `rows` summed directly over every feature and bin.
    fn dense_hist(data: &Binned, rows: &[u32], grad: &[f32]) -> Vec<Stats> {
        let mut h = vec![Stats::default(); data.total_bins()];
        for &i in rows {
            for f in 0..data.p {
                let s = &mut h[(data.offsets[f] + u32::from(data.bins[f * data.n + i as usize])) as usize];
                s.g += f64::from(grad[i as usize]);
                s.h += 1.0;
            }
        }
        h
    }

    fn binned(seed: u64, n: usize, p: usize) -> (Binned, Vec<f32>) {
        let (x, _) = random_data(seed, n, p);
        let cols: Vec<f32> = x.to_column_major().iter().map(|&v| v as f32).collect();
        let mut r = SeedTree::new(seed).stream("grad");
        let grad = (0..n).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect();
        (Binned::new(&cols, n, p, 32), grad)
    }

    #[test]
    fn sparse_histograms_equal_dense_sums() {
        let (data, grad) = binned(21, 5000, 7);
        // Big (block-parallel) and small (scratch) nodes, and the sibling by subtraction.
        let all: Vec<u32> = (0..5000).collect();
        let some: Vec<u32> = (0..5000).filter(|i| i % 7 == 3).collect();
        let rest: Vec<u32> = (0..5000).filter(|i| i % 7 != 3).collect();
        // A tiny node: only the bins it touches are tracked and read back.
        let tiny: Vec<u32> = (0..5000).filter(|i| i % 997 == 0).collect();
        let parent = Hist::build(&data, &all, &grad);
        let child = Hist::build(&data, &some, &grad);
        let sibling = Hist::subtract_from(parent.clone(), &child);
        let small = Hist::build(&data, &tiny, &grad);
        for (h, rows) in [(&parent, &all), (&child, &some), (&sibling, &rest), (&small, &tiny)] {
            let dense = dense_hist(&data, rows, &grad);
            let nonempty: Vec<u32> = (0..dense.len() as u32).filter(|&b| dense[b as usize].h > 0.0).collect();
            assert_eq!(h.bins.iter().map(|b| b.bin).collect::<Vec<_>>(), nonempty);
            for b in &h.bins {
                let d = dense[b.bin as usize];
                assert_eq!(b.h, d.h);
                assert!((b.g - d.g).abs() < 1e-9, "bin {}: {} vs {}", b.bin, b.g, d.g);
            }
            assert_eq!(h.total.h, rows.len() as f64);
        }
        // Scratch is left clean: building again gives the same histograms.
        assert_eq!(Hist::build(&data, &some, &grad), child);
        assert_eq!(Hist::build(&data, &tiny, &grad), small);
    }

    #[test]
    fn split_search_matches_exhaustive_search() {
        let (data, grad) = binned(22, 3000, 6);
        let reg = Reg { lambda: 1.0, alpha: 0.0, min_child_weight: 1.0, gamma: 0.0, eta: 0.3 };
        for (k, rows) in [(0..3000u32).collect::<Vec<_>>(), (0..3000u32).filter(|i| i % 5 < 2).collect()].into_iter().enumerate() {
            let hist = Hist::build(&data, &rows, &grad);
            let got = best_split(&hist, hist.total, &data, &[true; 6], &reg).unwrap();
            // Every threshold of every feature, sums straight from the rows.
            let root = reg.gain(hist.total);
            let mut best = (0.0f32, 0, 0u16);
            for f in 0..data.p {
                for b in 0..data.cuts[f].len() as u16 {
                    let mut l = Stats::default();
                    for &i in &rows {
                        if data.bins[f * data.n + i as usize] <= b {
                            l.g += f64::from(grad[i as usize]);
                            l.h += 1.0;
                        }
                    }
                    let r = Stats { g: hist.total.g - l.g, h: hist.total.h - l.h };
                    if l.h < 1.0 || r.h < 1.0 {
                        continue;
                    }
                    let loss = reg.gain(l) + reg.gain(r) - root;
                    if loss > best.0 {
                        best = (loss, f, b);
                    }
                }
            }
            assert_eq!((got.feature, got.bin), (best.1, best.2), "case {k}");
            assert!((got.loss_chg - best.0).abs() <= 1e-5 * best.0.abs(), "case {k}");
            // Disallowed features are skipped.
            let mut allowed = [true; 6];
            allowed[got.feature] = false;
            assert_ne!(best_split(&hist, hist.total, &data, &allowed, &reg).unwrap().feature, got.feature);
        }
    }

    #[test]
    fn seeded_and_thread_count_invariant() {
        let (x, y) = random_data(5, 1500, 8);
        let (q, _) = random_data(6, 300, 8);
        let sampled = XgbParams { subsample: 0.7, colsample_bytree: 0.5, ..XgbParams::default() };
        for p in [XgbParams::default(), sampled.clone()] {
            let run = |threads: usize, seed: u64| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| XgBoost::fit(&p, &x, &y, seed).unwrap().predict_batch(&q))
            };
            let one = run(1, 11);
            assert_eq!(run(1, 11), one, "same seed, same predictions");
            assert_eq!(run(2, 11), one, "1 vs 2 threads");
            assert_eq!(run(3, 11), one, "1 vs 3 threads");
        }
        let a = XgBoost::fit(&sampled, &x, &y, 1).unwrap().predict_batch(&q);
        let b = XgBoost::fit(&sampled, &x, &y, 2).unwrap().predict_batch(&q);
        assert_ne!(a, b, "the seed drives row and column sampling");
    }

    #[test]
    fn colsample_keeps_at_least_one_feature() {
        let (x, y) = random_data(7, 300, 3);
        let m = fit(&XgbParams { colsample_bytree: 0.01, n_estimators: 20, ..XgbParams::default() }, &x, &y);
        // Each tree splits on a single feature (xgboost: max(1, floor(3 · 0.01)) = 1).
        for (t, &root) in m.roots.iter().enumerate() {
            let end = m.roots.get(t + 1).map_or(m.nodes.len(), |&r| r as usize);
            let mut used: Vec<u32> = m.nodes[root as usize..end].iter().filter(|n| n.feature != LEAF).map(|n| n.feature).collect();
            used.dedup();
            used.sort_unstable();
            used.dedup();
            assert!(used.len() <= 1, "tree {t} uses {used:?}");
        }
        assert!(m.nodes.iter().any(|n| n.feature != LEAF), "and does split");
    }

    #[test]
    fn estimator_checks() {
        let p = XgbParams::default();
        let e = XgBoost::fit(&p, &col(&[1.0]), &[1.0], 0).err().unwrap();
        assert_eq!(e, ModelError::TooFewRows { family: "xgboost", needed: 2, got: 1 });
        let nan = col(&[1.0, f64::NAN, 3.0]);
        assert!(matches!(XgBoost::fit(&p, &nan, &[0.0; 3], 0), Err(ModelError::NonFinite { what: "x", row: 1, .. })));
        let ok = col(&[1.0, 2.0, 3.0, 4.0]);
        assert!(matches!(XgBoost::fit(&p, &ok, &[0.0, f64::INFINITY, 0.0, 0.0], 0), Err(ModelError::NonFinite { what: "y", row: 1, .. })));
        assert!(matches!(XgBoost::fit(&p, &ok, &[0.0; 3], 0), Err(ModelError::LengthMismatch { .. })));
        let huge = col(&[1.0, 1e300, 3.0]);
        let e = XgBoost::fit(&p, &huge, &[0.0; 3], 0).err().unwrap();
        assert!(matches!(&e, ModelError::Backend { message, .. } if message.contains("single precision")), "{e}");
        // Constant target: predicts it.
        let m = fit(&p, &ok, &[7.0; 4]);
        assert_eq!(m.predict(&col(&[100.0])).unwrap(), vec![7.0]);
        // One feature: a step is learned.
        let xs: Vec<f64> = (0..40).map(f64::from).collect();
        let ys: Vec<f64> = xs.iter().map(|&v| if v < 20.0 { 1.0 } else { 5.0 }).collect();
        let m = fit(&p, &col(&xs), &ys);
        assert!((m.predict_row(&[3.0]) - 1.0).abs() < 1e-3 && (m.predict_row(&[33.0]) - 5.0).abs() < 1e-3);
        // Prediction input is validated.
        assert!(matches!(m.predict(&Matrix::from_rows(&[[1.0, 2.0]])), Err(ModelError::FeatureCount { expected: 1, got: 2 })));
        assert!(matches!(m.predict(&col(&[f64::NAN])), Err(ModelError::NonFinite { .. })));
    }

    fn check(src: &str) -> Result<XgbParams, ConfigError> {
        let raw: RawXgBoost = serde_saphyr::from_str(src)
            .map_err(|e| ConfigError::new(Path::new("t.yaml"), Default::default(), crate::check::ConfigErrorKind::Syntax(e.to_string()), None))?;
        XgBoost::check(&raw, &Checker::new(Path::new("t.yaml"), src), "models[0]")
    }

    #[test]
    fn yaml_defaults_and_old_defaults_variant() {
        assert_eq!(check("{}").unwrap(), XgbParams::default());
        let old = check("max_depth: 3\nlearning_rate: 0.1\n").unwrap();
        assert_eq!(old, XgbParams { max_depth: 3, learning_rate: 0.1, ..XgbParams::default() });
        let all = check(
            "n_estimators: 50\nlearning_rate: 1\nmax_depth: 30\nreg_lambda: 0\nreg_alpha: 0.5\ngamma: 2\nmin_child_weight: 0\nsubsample: 0.8\ncolsample_bytree: 1.0\nmax_bin: 64\n",
        )
        .unwrap();
        assert_eq!(
            all,
            XgbParams {
                n_estimators: 50,
                learning_rate: 1.0,
                max_depth: 30,
                reg_lambda: 0.0,
                reg_alpha: 0.5,
                gamma: 2.0,
                min_child_weight: 0.0,
                subsample: 0.8,
                colsample_bytree: 1.0,
                max_bin: 64
            }
        );
    }

    #[test]
    fn yaml_rejections_name_key_value_and_range() {
        let cases = [
            ("n_estimators: 0", "models[0].n_estimators", "[1, 100000]"),
            ("learning_rate: 0", "models[0].learning_rate", "(0, 1]"),
            ("learning_rate: 1.5", "models[0].learning_rate", "(0, 1]"),
            ("learning_rate: .nan", "models[0].learning_rate", "finite"),
            ("max_depth: 0", "models[0].max_depth", "[1, 30]"),
            ("max_depth: 31", "models[0].max_depth", "[1, 30]"),
            ("reg_lambda: -1", "models[0].reg_lambda", "[0, inf)"),
            ("reg_alpha: -0.5", "models[0].reg_alpha", "[0, inf)"),
            ("gamma: -1", "models[0].gamma", "[0, inf)"),
            ("gamma: .inf", "models[0].gamma", "finite"),
            ("min_child_weight: -1", "models[0].min_child_weight", "[0, inf)"),
            ("subsample: 0", "models[0].subsample", "(0, 1]"),
            ("subsample: 1.01", "models[0].subsample", "(0, 1]"),
            ("colsample_bytree: 0", "models[0].colsample_bytree", "(0, 1]"),
            ("max_bin: 1", "models[0].max_bin", "[2, 65000]"),
            ("max_bin: 70000", "models[0].max_bin", "[2, 65000]"),
        ];
        for (src, key, allowed) in cases {
            let e = check(&format!("\n{src}\n")).expect_err(src);
            assert_eq!(e.key(), Some(key), "{src}");
            assert_eq!(e.pos.line, 2, "{src}: located at the value");
            let msg = e.to_string();
            assert!(msg.contains(allowed) && msg.contains("t.yaml:2:"), "{src}: {msg}");
        }
        // Unknown keys (xgboost's aliases included) and wrong types are refused by the parser.
        for src in ["eta: 0.1", "max_leaves: 4", "max_depth: deep", "n_estimators: 2.5"] {
            let e = check(src).expect_err(src);
            assert!(matches!(e.kind, crate::check::ConfigErrorKind::Syntax(_)), "{src}: {e}");
        }
    }
}
