//! CART regression trees with scikit-learn's `DecisionTreeRegressor` semantics
//! (`criterion="squared_error"`, `splitter="best"`, depth-first growth), shared
//! by the random forest and AdaBoost families.
//!
//! Owns: growing one tree from prepared training data ([`TreeData`]), optional
//! sample weights and a random stream, and predicting with it; also the YAML
//! pieces both tree ensembles share (`max_features`, the `max_depth: null`
//! tri-state). Must not: resample rows (bootstrap and boosting are the
//! ensembles' job), scale data, or pick seeds (it draws only from the stream it
//! is handed).
//!
//! # Semantics (scikit-learn 1.9.1, `sklearn/tree/_splitter.pyx`,
//! `_partitioner.pyx`, `_criterion.pyx`, `_tree.pyx`, `_classes.py`)
//!
//! * Features are cast to `f32`, as scikit-learn does (`DTYPE = float32`) — at
//!   fit *and* at predict time, so a query goes left iff `x as f32 <= threshold`.
//! * Samples with weight 0 take no part at all (the splitter never sees them).
//! * A node is a leaf when `depth >= max_depth`, when it holds fewer than
//!   `max(min_samples_split, 2·min_samples_leaf)` samples, when its impurity
//!   (weighted `Σw·y²/W − (Σw·y/W)²`) is `<= f64::EPSILON`, when no valid split
//!   exists, or when the best split's improvement is `< −f64::EPSILON`.
//! * Split search: features are drawn in random order without replacement, with
//!   `BestSplitter`'s Fisher–Yates bookkeeping of constant features (features
//!   found constant in a node, `max − min <= FEATURE_THRESHOLD` in `f32`, are
//!   remembered for its descendants and skipped; drawn known-constant features
//!   count towards `max_features`). In each feature's sorted values a split sits
//!   between consecutive positions `k−1, k` only if `v[k] > v[k−1] + 1e-7` (in
//!   `f32` arithmetic), and only if both sides keep `min_samples_leaf` samples.
//!   The proxy `S_L²/W_L + S_R²/W_R` is maximised; a new best must be strictly
//!   better, so ties go to the first feature visited and the lowest position.
//!   The threshold is `v[k−1]/2 + v[k]/2` in `f64` (exact for two `f32`; were
//!   it ever to round up to `v[k]`, `v[k−1]` is used, as older scikit-learn did).
//! * Leaf value: the weighted mean of the node's targets.
//!
//! Deviations (none changes which split is best, except between exact ties):
//! * Random numbers: our ChaCha8 streams and unbiased bounded draws, not
//!   scikit-learn's `rand_r() % n`, so tie-breaks between equally good
//!   features differ from a given `random_state` (same distribution).
//! * With `max_features` = all features, the draw loop's draws of known
//!   constant features only consume random numbers; we shuffle the remaining
//!   features once instead (same distribution of visiting orders, far fewer
//!   draws). With fewer features per split, the loop runs as scikit-learn's.
//! * Floating-point sums come in a different order (and proxies are compared
//!   by cross-multiplication rather than division), so candidate splits whose
//!   proxies are equal in exact arithmetic — e.g. two features that separate a
//!   2-sample node the same way — are decided by rounding, as they often are
//!   in scikit-learn too.
//! * The stored threshold is the largest `f32` not above scikit-learn's `f64`
//!   midpoint: the same decision for every `f32` input, at 4 bytes.
//! * NaN is not a missing value here (the ensembles' `predict` rejects it).
//!
//! # Why hand-written, and how it is fast
//!
//! Measured on the paper data (8,777 × 108 training rows, this 2-core machine
//! shared with other builds; CPU seconds, median of 5): one full-depth tree
//! 0.021–0.026 s here (including sorting the features) vs scikit-learn 0.15–0.26
//! s and smartcore 0.7 0.26 s (wall); depth 3: 0.005 s vs 0.023 s and 0.044 s.
//! (On random 8,778 × 108 data smartcore took 0.151 s per weighted full tree,
//! scikit-learn 0.131 s.) smartcore also lacks scikit-learn's `f32`
//! semantics, threshold rule and constant-feature tracking.
//!
//! scikit-learn re-sorts every candidate feature in every node. Here:
//! * each column is sorted once per [`TreeData`], shared by every tree of an
//!   ensemble (a bootstrap only changes weights);
//! * a column's most frequent value (the *default*: "marker absent" after
//!   scaling) is left implicit — a feature keeps only its other samples, in
//!   sorted order, and a node's default-valued samples are the rest, with sums
//!   by complement; the marker features are ~90 % default, so a node costs its
//!   non-default entries per feature rather than all its samples;
//! * a node's lists are *stably partitioned* into its children, so they stay
//!   sorted: one linear scan and one linear partition per non-constant feature;
//! * a feature's constancy in a node is O(1) (ends of its list and the
//!   default), so the draw loop runs first and the features it selects can be
//!   scanned in parallel for large nodes, reduced in visiting order — the same
//!   split as the sequential loop for any thread count;
//! * prediction walks 12-byte nodes in preorder (left child adjacent), 16 rows
//!   (or trees) at once so that their cache misses overlap.

use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize};

use super::{check_fit_input, ModelError, Regressor};
use crate::check::ConfigError;
use crate::check::{pos_of, Checker, Sp};
use crate::matrix::{mul_pow2, pow2_above, Matrix};
use crate::rng::{below, shuffle, StreamRng};

/// scikit-learn `_partitioner.pxd`: values closer than this (in `f32`) are not
/// split between, and a feature whose range is within it is constant.
pub const FEATURE_THRESHOLD: f32 = 1e-7;

/// scikit-learn `_tree.pyx`: impurity at or below this makes a leaf.
const EPSILON: f64 = f64::EPSILON;

/// Targets from this magnitude (2^500 ≈ 3.3e150) on would overflow the split
/// search's sums of squares; the ensembles fit them scaled (see [`scale_targets`]).
const TARGET_SCALE_FROM: i32 = 500;

/// The binary exponent the largest scaled target is brought just below.
const TARGET_SCALED_TO: i32 = 100;

/// `y`, or — if its magnitude reaches 2^500 — `y · 2^-k` with the largest
/// magnitude just below 2^100, and `k` (0 when unscaled). Power-of-two scaling
/// is exact, and a tree's splits and leaf means scale with it, so a tree fitted
/// on the scaled targets, its predictions multiplied back by `2^k` ([`unscale`]),
/// is the tree the unscaled targets describe, without overflow. scikit-learn
/// overflows here instead.
pub fn scale_targets(y: &[f64]) -> (std::borrow::Cow<'_, [f64]>, i32) {
    let e = pow2_above(y.iter().fold(0.0f64, |a, v| a.max(v.abs())));
    if !(TARGET_SCALE_FROM..=1024).contains(&e) {
        // Small targets, or a non-finite one (refused by the fit's own checks).
        return (std::borrow::Cow::Borrowed(y), 0);
    }
    let k = e - TARGET_SCALED_TO;
    (std::borrow::Cow::Owned(y.iter().map(|v| mul_pow2(*v, -k)).collect()), k)
}

/// A prediction of a model fitted on [`scale_targets`]' output, back in the
/// targets' units.
#[inline]
pub fn unscale(v: f64, k: i32) -> f64 {
    if k == 0 {
        v
    } else {
        mul_pow2(v, k)
    }
}

/// Nodes with fewer feature-list entries to scan (or to partition) than this
/// are handled on one thread even when parallel search is enabled.
const PAR_MIN_WORK: usize = 1 << 14;

/// The number of features considered per split (`max_features`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MaxFeatures {
    /// `None`: every feature.
    All,
    /// A float in (0, 1]: `max(1, int(f · n_features))`.
    Fraction(f64),
    /// An integer in [1, n_features].
    Count(usize),
    /// `"sqrt"`: `max(1, int(sqrt(n_features)))`.
    Sqrt,
    /// `"log2"`: `max(1, int(log2(n_features)))`.
    Log2,
}

impl MaxFeatures {
    /// The number of features, as scikit-learn's `_classes.py` resolves it.
    pub fn resolve(&self, n_features: usize) -> Result<usize, String> {
        let k = match *self {
            MaxFeatures::All => n_features,
            MaxFeatures::Fraction(f) => ((f * n_features as f64) as usize).max(1),
            MaxFeatures::Count(k) => {
                if k > n_features {
                    return Err(format!("max_features = {k} exceeds the number of features ({n_features})"));
                }
                k
            }
            MaxFeatures::Sqrt => ((n_features as f64).sqrt() as usize).max(1),
            MaxFeatures::Log2 => ((n_features as f64).log2() as usize).max(1),
        };
        Ok(k)
    }
}

/// Checked tree hyper-parameters; `Default` is `DecisionTreeRegressor()`'s.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreeParams {
    /// scikit-learn `max_depth=None` (unlimited).
    pub max_depth: Option<usize>,
    /// scikit-learn `min_samples_split=2`.
    pub min_samples_split: usize,
    /// scikit-learn `min_samples_leaf=1`.
    pub min_samples_leaf: usize,
    /// scikit-learn `max_features=None` (all features).
    pub max_features: MaxFeatures,
}

impl Default for TreeParams {
    fn default() -> Self {
        TreeParams { max_depth: None, min_samples_split: 2, min_samples_leaf: 1, max_features: MaxFeatures::All }
    }
}

// ---------------------------------------------------------------------------
// YAML pieces shared by the tree ensembles.

/// Deserialize a field that is present in the YAML as `Some(spanned value)`,
/// even when the value is `null` — so `Option<Sp<Option<T>>>` with
/// `#[serde(default, deserialize_with = "present")]` tells "absent" (`None`)
/// from "null" (`Some(Sp { value: None })`). A plain `Option<Sp<Option<T>>>`
/// would swallow `null` into the outer `Option`.
pub fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<Sp<T>>, D::Error> {
    Sp::<T>::deserialize(d).map(Some)
}

/// `max_features` as written: an integer, a float, or a name.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum RawMaxFeatures {
    Int(i64),
    Float(f64),
    Name(String),
}

const MAX_FEATURES_ALLOWED: &str = "must be an integer >= 1, a number in (0, 1], \"sqrt\", \"log2\" or null (all features)";

/// Check `max_features`: absent → `default`, `null` → all features.
pub fn check_max_features(ck: &Checker, key: &str, v: &Option<Sp<Option<RawMaxFeatures>>>, default: MaxFeatures) -> Result<MaxFeatures, ConfigError> {
    let Some(s) = v else { return Ok(default) };
    let bad = |shown: String| ck.invalid(key, pos_of(s), shown, MAX_FEATURES_ALLOWED);
    match &s.value {
        None => Ok(MaxFeatures::All),
        Some(RawMaxFeatures::Int(k)) if *k >= 1 => Ok(MaxFeatures::Count(*k as usize)),
        Some(RawMaxFeatures::Int(k)) => Err(bad(k.to_string())),
        Some(RawMaxFeatures::Float(f)) if f.is_finite() && *f > 0.0 && *f <= 1.0 => Ok(MaxFeatures::Fraction(*f)),
        Some(RawMaxFeatures::Float(f)) => Err(bad(f.to_string())),
        Some(RawMaxFeatures::Name(n)) if n == "sqrt" => Ok(MaxFeatures::Sqrt),
        Some(RawMaxFeatures::Name(n)) if n == "log2" => Ok(MaxFeatures::Log2),
        Some(RawMaxFeatures::Name(n)) => Err(bad(format!("{n:?}"))),
    }
}

/// Check `max_depth`: absent → `default`, `null` → unlimited, else an integer >= 1.
pub fn check_max_depth(ck: &Checker, key: &str, v: &Option<Sp<Option<i64>>>, default: Option<usize>) -> Result<Option<usize>, ConfigError> {
    let Some(s) = v else { return Ok(default) };
    match s.value {
        None => Ok(None),
        Some(d) if d >= 1 => Ok(Some(d as usize)),
        Some(d) => Err(ck.invalid(key, pos_of(s), d, "must be an integer >= 1, or null (unlimited)")),
    }
}

// ---------------------------------------------------------------------------
// Prepared data.

/// One sample in a feature's sorted list: its `f32` value and its index.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    v: f32,
    i: u32,
}

/// Training features prepared once for any number of trees.
///
/// Each column is cast to `f32` and sorted (ties by row index, so the order is
/// a pure function of the data). The column's most frequent value (its
/// *default*, e.g. the standardised "marker absent" value) is not stored: a
/// column keeps only its other rows, in order. A node's rows with the default
/// value are then the node's rows missing from that list, so scanning and
/// partitioning a feature cost its non-default rows, not all rows.
pub struct TreeData {
    n: usize,
    p: usize,
    defaults: Vec<f32>,
    /// Feature `f`'s non-default rows are `lists[base[f]..base[f + 1]]`.
    base: Vec<usize>,
    lists: Vec<Entry>,
}

/// `f32` bits mapped so that unsigned order is `f32::total_cmp` order.
#[inline]
fn order_key(v: f32) -> u32 {
    let b = v.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// The default value of a column and its other entries sorted by
/// `f32::total_cmp`, ties in index order. The default is the most frequent
/// value (the lowest one on ties). When one value holds a majority (the common
/// case: "marker absent"), a majority vote finds it in one pass and only the
/// other entries are sorted.
fn sort_column(col: &[f32]) -> (f32, Vec<Entry>) {
    let key = |i: usize| ((order_key(col[i]) as u64) << 32) | i as u64;
    let entry = |k: u64| Entry { v: col[(k & 0xffff_ffff) as usize], i: k as u32 };
    let (mut cand, mut votes) = (col[0], 0usize);
    for &v in col {
        if votes == 0 {
            cand = v;
        }
        votes = if v == cand { votes + 1 } else { votes - 1 };
    }
    if 2 * col.iter().filter(|&&v| v == cand).count() > col.len() {
        let mut keys: Vec<u64> = (0..col.len()).filter(|&i| col[i] != cand).map(key).collect();
        keys.sort_unstable();
        return (cand, keys.into_iter().map(entry).collect());
    }
    let mut keys: Vec<u64> = (0..col.len()).map(key).collect();
    keys.sort_unstable();
    let sorted: Vec<Entry> = keys.into_iter().map(entry).collect();
    let (mut best, mut best_len, mut run_start) = (0usize, 0usize, 0usize);
    for k in 1..=sorted.len() {
        if k == sorted.len() || sorted[k].v != sorted[run_start].v {
            if k - run_start > best_len {
                best = run_start;
                best_len = k - run_start;
            }
            run_start = k;
        }
    }
    let d = sorted[best].v;
    (d, sorted.into_iter().filter(|e| e.v != d).collect())
}

impl TreeData {
    /// Cast and sort. Fails on values outside the `f32` range (scikit-learn
    /// refuses them too) and on more rows than a `u32` can index.
    pub fn new(family: &'static str, x: &Matrix) -> Result<TreeData, ModelError> {
        let (n, p) = (x.rows(), x.cols());
        if n > u32::MAX as usize {
            return Err(ModelError::Backend { family, message: format!("{n} rows is more than a tree can index") });
        }
        if let Some(pos) = x.as_slice().iter().position(|v| v.abs() > f32::MAX as f64) {
            let (row, col) = (pos / p.max(1), pos % p.max(1));
            return Err(ModelError::Backend {
                family,
                message: format!(
                    "x[{row}, {col}] = {:e} is outside the 32-bit float range trees compute in (|v| <= {:e}), as scikit-learn's trees refuse it",
                    x.as_slice()[pos],
                    f32::MAX
                ),
            });
        }
        // Column-major f32 copy (one pass over the rows), then sort each column.
        let mut colmajor = vec![0.0f32; n * p];
        for (i, row) in x.iter_rows().enumerate() {
            for (f, &v) in row.iter().enumerate() {
                colmajor[f * n + i] = v as f32;
            }
        }
        let cols: Vec<(f32, Vec<Entry>)> = if n == 0 { vec![(0.0, Vec::new()); p] } else { colmajor.par_chunks(n).map(sort_column).collect() };
        let mut base = Vec::with_capacity(p + 1);
        let mut defaults = Vec::with_capacity(p);
        let mut lists = Vec::with_capacity(cols.iter().map(|c| c.1.len()).sum());
        for (d, list) in cols {
            base.push(lists.len());
            defaults.push(d);
            lists.extend(list);
        }
        base.push(lists.len());
        Ok(TreeData { n, p, defaults, base, lists })
    }

    pub fn rows(&self) -> usize {
        self.n
    }

    pub fn cols(&self) -> usize {
        self.p
    }
}

// ---------------------------------------------------------------------------
// The fitted tree.

const LEAF: u32 = u32::MAX;

/// One node, 12 bytes. Nodes are in depth-first preorder (scikit-learn's
/// numbering), so a split node's left child is the next node. A split holds
/// its threshold as `f32` bits in `a` and its right child's index in `c`; a
/// leaf (`feature == LEAF`) holds its `f64` value's bits in `a` (low) and `c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    a: u32,
    feature: u32,
    c: u32,
}

impl Node {
    fn leaf(value: f64) -> Node {
        let b = value.to_bits();
        Node { a: b as u32, feature: LEAF, c: (b >> 32) as u32 }
    }

    pub fn is_leaf(&self) -> bool {
        self.feature == LEAF
    }

    /// The split feature, `None` for a leaf.
    pub fn feature(&self) -> Option<usize> {
        (!self.is_leaf()).then_some(self.feature as usize)
    }

    /// The split threshold: a row goes left iff `x as f32 <= threshold`. It is
    /// the largest `f32` not above scikit-learn's `f64` midpoint, which sends
    /// every `f32` input the same way.
    pub fn threshold(&self) -> Option<f32> {
        (!self.is_leaf()).then_some(f32::from_bits(self.a))
    }

    /// The leaf's prediction.
    pub fn value(&self) -> Option<f64> {
        self.is_leaf().then(|| self.leaf_value())
    }

    #[inline(always)]
    fn leaf_value(&self) -> f64 {
        f64::from_bits(self.a as u64 | ((self.c as u64) << 32))
    }
}

/// The largest `f32` that is `<= t` (`t` finite and within the `f32` range).
fn f32_at_or_below(t: f64) -> f32 {
    let r = t as f32;
    if (r as f64) <= t {
        return r;
    }
    // `r` rounded up: step one unit of least precision towards -inf.
    if r == 0.0 {
        -f32::from_bits(1)
    } else if r > 0.0 {
        f32::from_bits(r.to_bits() - 1)
    } else {
        f32::from_bits(r.to_bits() + 1)
    }
}

/// A fitted regression tree. Node 0 is the root.
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    nodes: Vec<Node>,
    n_features: usize,
    depth: usize,
}

/// Trees or rows walked in lockstep, so that their memory loads overlap.
const LANES: usize = 16;

/// Rows per block in batch prediction of `n` rows: one block per thread, so
/// that each tree is brought into cache once per block, within [64, 2048]
/// rows. (Results do not depend on it: every row's trees are combined in tree
/// order.)
pub fn block_rows(n: usize) -> usize {
    n.div_ceil(rayon::current_num_threads().max(1)).clamp(64, 2048)
}

impl Tree {
    /// Fit one tree on `x`, `y` with optional sample weights (finite, >= 0, not
    /// all zero). Convenience for a single tree; ensembles prepare
    /// [`TreeData`] once and call [`Tree::fit_prepared`].
    pub fn fit(params: &TreeParams, x: &Matrix, y: &[f64], weights: Option<&[f64]>, rng: &mut StreamRng) -> Result<Tree, ModelError> {
        check_fit_input("tree", x, y, 1)?;
        let data = TreeData::new("tree", x)?;
        Tree::fit_prepared(params, &data, y, weights, rng, false)
    }

    /// Fit on prepared data. `parallel` lets large nodes search and partition
    /// features on several threads (the result does not depend on it).
    pub fn fit_prepared(
        params: &TreeParams,
        data: &TreeData,
        y: &[f64],
        weights: Option<&[f64]>,
        rng: &mut StreamRng,
        parallel: bool,
    ) -> Result<Tree, ModelError> {
        let err = |message: String| ModelError::Backend { family: "tree", message };
        if y.len() != data.n {
            return Err(ModelError::LengthMismatch { rows: data.n, targets: y.len() });
        }
        if data.p == 0 {
            return Err(ModelError::NoFeatures);
        }
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite { what: "y", row: i, col: 0, value: y[i] });
        }
        if let Some(w) = weights {
            if w.len() != data.n {
                return Err(err(format!("{} sample weights for {} rows", w.len(), data.n)));
            }
            if let Some(i) = w.iter().position(|v| !v.is_finite() || *v < 0.0) {
                return Err(err(format!("sample weight {} at row {i} is not a finite number >= 0", w[i])));
            }
        }
        let max_features = params.max_features.resolve(data.p).map_err(err)?;
        let mut b = Builder::new(params, max_features, data, y, weights, parallel);
        if b.n_s == 0 {
            return Err(err("every sample weight is zero".into()));
        }
        Ok(b.build(rng))
    }

    /// The nodes in depth-first preorder; node 0 is the root, a split's left
    /// child follows it.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The children of split node `k` (left, right).
    pub fn children(&self, k: usize) -> Option<(usize, usize)> {
        (!self.nodes[k].is_leaf()).then_some((k + 1, self.nodes[k].c as usize))
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    pub fn leaf_count(&self) -> usize {
        self.nodes.iter().filter(|n| n.is_leaf()).count()
    }

    /// Depth of the deepest leaf (root = 0).
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// One step from split node `k` on value `x`: to `k + 1` if
    /// `x <= threshold`, else to the right child. Branch-free: the direction
    /// is unpredictable, a mispredicted branch costs more than the select.
    #[inline(always)]
    fn step_on(n: &Node, k: usize, x: f32) -> usize {
        let right = usize::from(x > f32::from_bits(n.a) || x.is_nan()).wrapping_neg();
        ((k + 1) & !right) | (n.c as usize & right)
    }

    /// One step from split node `k`.
    #[inline(always)]
    fn step(n: &Node, k: usize, row: &[f64]) -> usize {
        Tree::step_on(n, k, row[n.feature as usize] as f32)
    }

    /// Predict one row (no validation).
    #[inline]
    pub fn predict_one(&self, row: &[f64]) -> f64 {
        let mut k = 0usize;
        loop {
            let n = &self.nodes[k];
            if n.feature == LEAF {
                return n.leaf_value();
            }
            k = Tree::step(n, k, row);
        }
    }

    /// Predict every row of `b` into `out`. `LANES` rows are walked at once
    /// (their memory loads overlap); a lane that reaches a leaf takes the next
    /// row, so no lane waits for the deepest path of a group.
    pub fn predict_block(&self, b: &RowBlock, out: &mut [f64]) {
        let n = b.rows;
        debug_assert_eq!(out.len(), n);
        let mut row = [0usize; LANES];
        let mut k = [0usize; LANES];
        let mut active = LANES.min(n);
        for (j, r) in row.iter_mut().enumerate().take(active) {
            *r = j;
        }
        let mut next = active;
        while active > 0 {
            let mut j = 0;
            while j < active {
                let nd = &self.nodes[k[j]];
                if nd.feature != LEAF {
                    k[j] = Tree::step_on(nd, k[j], b.vals[row[j] * b.p + nd.feature as usize]);
                    j += 1;
                    continue;
                }
                out[row[j]] = nd.leaf_value();
                if next < n {
                    row[j] = next;
                    k[j] = 0;
                    next += 1;
                    j += 1;
                } else {
                    active -= 1;
                    row[j] = row[active];
                    k[j] = k[active];
                }
            }
        }
    }

    /// Every tree's prediction for one row; `out[t]` is `trees[t]`'s. `LANES`
    /// trees are walked at once, a lane that reaches a leaf takes the next tree.
    pub fn predict_many(trees: &[Tree], row: &[f64], out: &mut [f64]) {
        let n = trees.len();
        debug_assert_eq!(out.len(), n);
        let mut tree = [0usize; LANES];
        let mut k = [0usize; LANES];
        let mut active = LANES.min(n);
        for (j, t) in tree.iter_mut().enumerate().take(active) {
            *t = j;
        }
        let mut next = active;
        while active > 0 {
            let mut j = 0;
            while j < active {
                let nd = &trees[tree[j]].nodes[k[j]];
                if nd.feature != LEAF {
                    k[j] = Tree::step(nd, k[j], row);
                    j += 1;
                    continue;
                }
                out[tree[j]] = nd.leaf_value();
                if next < n {
                    tree[j] = next;
                    k[j] = 0;
                    next += 1;
                    j += 1;
                } else {
                    active -= 1;
                    tree[j] = tree[active];
                    k[j] = k[active];
                }
            }
        }
    }

    /// `Σ trees[t].predict_one(row)`, summed in tree order (no allocation).
    pub fn sum_many(trees: &[Tree], row: &[f64]) -> f64 {
        const CHUNK: usize = 128;
        let mut buf = [0.0; CHUNK];
        let mut s = 0.0;
        for ts in trees.chunks(CHUNK) {
            Tree::predict_many(ts, row, &mut buf[..ts.len()]);
            for v in &buf[..ts.len()] {
                s += v;
            }
        }
        s
    }
}

/// Rows `first..first + rows` of a matrix cast to `f32` (the precision trees
/// compare in): half the bytes of the `f64` rows, so more of them stay in cache
/// while many trees walk them.
pub struct RowBlock {
    rows: usize,
    p: usize,
    vals: Vec<f32>,
}

impl RowBlock {
    pub fn new(x: &Matrix, first: usize, rows: usize) -> RowBlock {
        let p = x.cols();
        let vals = x.as_slice()[first * p..(first + rows) * p].iter().map(|&v| v as f32).collect();
        RowBlock { rows, p, vals }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
}

impl Regressor for Tree {
    fn n_features(&self) -> usize {
        self.n_features
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.n_features);
        self.predict_one(row)
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        let rows = block_rows(x.rows());
        out.par_chunks_mut(rows).enumerate().for_each(|(c, o)| self.predict_block(&RowBlock::new(x, c * rows, o.len()), o));
        out
    }
}

// ---------------------------------------------------------------------------
// Growing.

/// Weight and weight × target of one (compact) sample.
#[derive(Debug, Clone, Copy)]
struct Ws {
    w: f64,
    wy: f64,
}

/// Σw·y, Σw·y², Σw of a node's samples (scikit-learn's `sum_total`,
/// `sq_sum_total`, `weighted_n_node_samples`), summed in the node's sample order.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    s: f64,
    sq: f64,
    w: f64,
}

/// A feature not known to be constant on a node, with its range of
/// non-default entries in `Builder::lists`.
#[derive(Debug, Clone, Copy)]
struct Active {
    f: u32,
    a: u32,
    b: u32,
}

impl Active {
    fn len(&self) -> usize {
        (self.b - self.a) as usize
    }
}

/// A node waiting to be grown (scikit-learn's `StackRecord`). `active` lists
/// the features not known to be constant on it, in feature order (so their
/// ranges are in increasing order).
struct Rec {
    start: usize,
    end: usize,
    depth: usize,
    /// `(parent, is_left)`, `None` for the root.
    parent: Option<(usize, bool)>,
    impurity: f64,
    n_constant: usize,
    sums: Sums,
    active: Vec<Active>,
}
/// A split candidate. Its proxy improvement `S_L²/W_L + S_R²/W_R` is kept as
/// `num / den` with `num = S_L²·W_R + S_R²·W_L`, `den = W_L·W_R`, and compared
/// by cross-multiplication (no division per candidate). The split lies
/// between the consecutive distinct values `lo < hi`.
#[derive(Debug, Clone, Copy)]
struct Cand {
    num: f64,
    den: f64,
    n_left: usize,
    lo: f32,
    hi: f32,
}

impl Cand {
    const NONE: Cand = Cand { num: -1.0, den: 1.0, n_left: 0, lo: 0.0, hi: 0.0 };

    /// Strictly better than `best`.
    #[inline(always)]
    fn beats(num: f64, den: f64, best: &Cand) -> bool {
        num * best.den > best.num * den
    }

    /// scikit-learn's threshold: the midpoint `lo/2 + hi/2` in `f64` (exact
    /// for two `f32`); `lo` if it were ever to round up to `hi`.
    fn threshold(&self) -> f64 {
        let t = self.lo as f64 / 2.0 + self.hi as f64 / 2.0;
        if t >= self.hi as f64 || !t.is_finite() {
            self.lo as f64
        } else {
            t
        }
    }
}

/// `sl, wl` = left sums, `sr, wr` = right sums: the proxy as (num, den).
#[inline(always)]
fn proxy(sl: f64, wl: f64, sr: f64, wr: f64) -> (f64, f64) {
    (sl * sl * wr + sr * sr * wl, wl * wr)
}

struct Builder {
    max_depth: usize,
    min_samples_split: usize,
    min_samples_leaf: usize,
    max_features: usize,
    parallel: bool,
    p: usize,
    /// Samples with positive weight, renumbered `0..n_s` in row order.
    n_s: usize,
    ws: Vec<Ws>,
    /// Targets of the compact samples.
    y: Vec<f64>,
    /// Total weight of all samples (scikit-learn's `weighted_n_samples`).
    w_all: f64,
    defaults: Vec<f32>,
    /// Per feature, the non-default entries of the compact samples, sorted by
    /// value within every open node's range.
    lists: Vec<Entry>,
    root_active: Vec<Active>,
    /// The compact samples, grouped by node.
    samples: Vec<u32>,
    /// 1 if the sample goes left at the split being applied.
    goes_left: Vec<u8>,
    scratch: Vec<Entry>,
    scratch_s: Vec<u32>,
    /// scikit-learn's `features` and `constant_features` arrays (used when
    /// `max_features` < all).
    features: Vec<usize>,
    constant_features: Vec<usize>,
    /// Per feature: its index in the current node's `active` list.
    slot: Vec<u32>,
    /// Per feature: found constant on the node being split.
    found_constant: Vec<bool>,
    /// Indices into the node's `active` list of the features to scan, in
    /// visiting order.
    visit: Vec<usize>,
    order: Vec<usize>,
    pool: Vec<Vec<Active>>,
}

impl Builder {
    fn new(params: &TreeParams, max_features: usize, data: &TreeData, y: &[f64], weights: Option<&[f64]>, parallel: bool) -> Builder {
        let (n, p) = (data.n, data.p);
        let mut compact = vec![u32::MAX; n];
        let mut ws = Vec::with_capacity(n);
        let mut yc = Vec::with_capacity(n);
        let mut w_all = 0.0;
        for i in 0..n {
            let w = weights.map_or(1.0, |w| w[i]);
            w_all += w;
            if w != 0.0 {
                compact[i] = ws.len() as u32;
                ws.push(Ws { w, wy: w * y[i] });
                yc.push(y[i]);
            }
        }
        let n_s = ws.len();
        let mut lists = Vec::with_capacity(data.lists.len());
        let mut root_active = Vec::with_capacity(p);
        for f in 0..p {
            let a = lists.len();
            for e in &data.lists[data.base[f]..data.base[f + 1]] {
                let c = compact[e.i as usize];
                if c != u32::MAX {
                    lists.push(Entry { v: e.v, i: c });
                }
            }
            root_active.push(Active { f: f as u32, a: a as u32, b: lists.len() as u32 });
        }
        let longest = root_active.iter().map(Active::len).max().unwrap_or(0);
        Builder {
            max_depth: params.max_depth.unwrap_or(usize::MAX),
            min_samples_split: params.min_samples_split.max(2 * params.min_samples_leaf),
            min_samples_leaf: params.min_samples_leaf.max(1),
            max_features,
            parallel,
            p,
            n_s,
            ws,
            y: yc,
            w_all,
            defaults: data.defaults.clone(),
            lists,
            root_active,
            samples: (0..n_s as u32).collect(),
            goes_left: vec![0; n_s],
            scratch: vec![Entry { v: 0.0, i: 0 }; longest],
            scratch_s: vec![0; n_s],
            features: (0..p).collect(),
            constant_features: vec![0; p],
            slot: vec![0; p],
            found_constant: vec![false; p],
            visit: Vec::with_capacity(p),
            order: Vec::with_capacity(p),
            pool: Vec::new(),
        }
    }

    fn list(&self, a: Active) -> &[Entry] {
        &self.lists[a.a as usize..a.b as usize]
    }

    /// Whether an active feature is constant (range within
    /// `FEATURE_THRESHOLD`) on a node of `m` samples.
    fn is_constant_in(&self, act: Active, m: usize) -> bool {
        let e = self.list(act);
        let d = self.defaults[act.f as usize];
        let (lo, hi) = match (e.first(), e.last()) {
            (Some(a), Some(b)) if e.len() == m => (a.v, b.v),
            (Some(a), Some(b)) => (a.v.min(d), b.v.max(d)),
            _ => (d, d),
        };
        hi <= lo + FEATURE_THRESHOLD
    }

    fn take_active(&mut self) -> Vec<Active> {
        let mut v = self.pool.pop().unwrap_or_default();
        v.clear();
        v
    }

    fn build(&mut self, rng: &mut StreamRng) -> Tree {
        let mut nodes: Vec<Node> = Vec::new();
        let mut depth_seen = 0;
        let mut root_sums = Sums::default();
        for j in 0..self.n_s {
            let ws = self.ws[j];
            root_sums.s += ws.wy;
            root_sums.sq += ws.wy * self.y[j];
            root_sums.w += ws.w;
        }
        let root_impurity = root_sums.sq / root_sums.w - (root_sums.s / root_sums.w).powi(2);
        let root =
            Rec { start: 0, end: self.n_s, depth: 0, parent: None, impurity: root_impurity, n_constant: 0, sums: root_sums, active: self.root_active.clone() };
        let mut stack = vec![root];
        while let Some(r) = stack.pop() {
            let id = nodes.len();
            if let Some((parent, false)) = r.parent {
                nodes[parent].c = id as u32;
            }
            let m = r.end - r.start;
            let sums = r.sums;
            depth_seen = depth_seen.max(r.depth);
            let mut split = None;
            let is_leaf = self.is_leaf(r.depth, m, r.impurity);
            if !is_leaf {
                let (best, n_constant) = self.find_split(&r, rng);
                if let Some((f, c)) = best {
                    let t = c.threshold();
                    let (left, right) = self.apply_samples(f, t, &r);
                    debug_assert_eq!(self.samples[r.start..r.end].iter().filter(|&&j| self.goes_left[j as usize] == 1).count(), c.n_left);
                    let imp_l = left.sq / left.w - (left.s / left.w).powi(2);
                    let imp_r = right.sq / right.w - (right.s / right.w).powi(2);
                    let improvement = (sums.w / self.w_all) * (r.impurity - right.w / sums.w * imp_r - left.w / sums.w * imp_l);
                    if improvement + EPSILON >= 0.0 {
                        split = Some((f, t, c.n_left, n_constant, left, right, imp_l, imp_r));
                    }
                }
            }
            match split {
                Some((f, t, n_left, n_constant, left, right, imp_l, imp_r)) => {
                    let d = r.depth + 1;
                    if self.is_leaf(d, n_left, imp_l) && self.is_leaf(d, m - n_left, imp_r) {
                        // Both children are leaves (preorder ids id+1, id+2):
                        // they need no sorted lists.
                        nodes.push(Node { a: f32_at_or_below(t).to_bits(), feature: f as u32, c: id as u32 + 2 });
                        nodes.push(Node::leaf(left.s / left.w));
                        nodes.push(Node::leaf(right.s / right.w));
                        depth_seen = depth_seen.max(d);
                    } else {
                        nodes.push(Node { a: f32_at_or_below(t).to_bits(), feature: f as u32, c: 0 });
                        let (la, ra) = self.partition_lists(&r);
                        let mid = r.start + n_left;
                        stack.push(Rec { start: mid, end: r.end, depth: d, parent: Some((id, false)), impurity: imp_r, n_constant, sums: right, active: ra });
                        stack.push(Rec { start: r.start, end: mid, depth: d, parent: Some((id, true)), impurity: imp_l, n_constant, sums: left, active: la });
                    }
                }
                None => nodes.push(Node::leaf(sums.s / sums.w)),
            }
            for a in &r.active {
                self.found_constant[a.f as usize] = false;
            }
            self.pool.push(r.active);
        }
        Tree { nodes, n_features: self.p, depth: depth_seen }
    }

    /// scikit-learn's leaf rule before a split is searched.
    #[inline]
    fn is_leaf(&self, depth: usize, m: usize, impurity: f64) -> bool {
        depth >= self.max_depth || m < self.min_samples_split || m < 2 * self.min_samples_leaf || impurity <= EPSILON
    }

    /// scikit-learn's `node_split_best`: the draw loop, then the scans of the
    /// drawn non-constant features. Returns the best (feature, candidate) and
    /// the node's new count of known constant features; marks the features
    /// found constant in `found_constant`.
    fn find_split(&mut self, r: &Rec, rng: &mut StreamRng) -> (Option<(usize, Cand)>, usize) {
        let m = r.end - r.start;
        let n_total = if self.max_features >= self.p { self.draw_all_features(r, m, rng) } else { self.draw_features(r, m, rng) };
        let msl = self.min_samples_leaf;
        let (s_tot, w_tot) = (r.sums.s, r.sums.w);
        let scan = |k: usize| {
            let act = r.active[k];
            (act.f as usize, best_in_feature(self.list(act), self.defaults[act.f as usize], m, &self.ws, s_tot, w_tot, msl))
        };
        let work: usize = self.visit.iter().map(|&k| r.active[k].len()).sum();
        let best = if self.parallel && self.visit.len() > 1 && work >= PAR_MIN_WORK {
            let cands: Vec<(usize, Option<Cand>)> = self.visit.par_iter().map(|&k| scan(k)).collect();
            reduce(cands.into_iter())
        } else {
            reduce(self.visit.iter().map(|&k| scan(k)))
        };
        (best, n_total)
    }

    /// The Fisher–Yates draw loop of `BestSplitter` (see module docs), for
    /// `max_features` < all. Fills `self.visit`, marks found constants, and
    /// keeps scikit-learn's invariants on `features` / `constant_features`.
    fn draw_features(&mut self, r: &Rec, m: usize, rng: &mut StreamRng) -> usize {
        self.visit.clear();
        for (k, a) in r.active.iter().enumerate() {
            self.slot[a.f as usize] = k as u32;
        }
        let n_known = r.n_constant;
        let (mut f_i, mut n_visited, mut n_found, mut n_drawn) = (self.p, 0usize, 0usize, 0usize);
        let mut n_total = n_known;
        while f_i > n_total && (n_visited < self.max_features || n_visited <= n_found + n_drawn) {
            n_visited += 1;
            let mut f_j = n_drawn + below(rng, (f_i - n_found - n_drawn) as u64) as usize;
            if f_j < n_known {
                self.features.swap(n_drawn, f_j);
                n_drawn += 1;
                continue;
            }
            f_j += n_found;
            let f = self.features[f_j];
            let k = self.slot[f] as usize;
            if self.is_constant_in(r.active[k], m) {
                self.features.swap(f_j, n_total);
                self.found_constant[f] = true;
                n_found += 1;
                n_total += 1;
                continue;
            }
            f_i -= 1;
            self.features.swap(f_i, f_j);
            self.visit.push(k);
        }
        self.features[..n_known].copy_from_slice(&self.constant_features[..n_known]);
        let (feat, cons) = (&self.features, &mut self.constant_features);
        cons[n_known..n_total].copy_from_slice(&feat[n_known..n_total]);
        n_total
    }

    /// The draw loop when every feature is to be examined: it then examines
    /// every feature not known to be constant, and its draws of known constant
    /// features only consume random numbers, so the visiting order of the
    /// others is a uniformly random permutation — drawn here directly (one
    /// Fisher–Yates shuffle of the node's active features) instead of one draw
    /// per feature. Same distribution of trees, far fewer draws.
    fn draw_all_features(&mut self, r: &Rec, m: usize, rng: &mut StreamRng) -> usize {
        self.visit.clear();
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(0..r.active.len());
        shuffle(rng, &mut order);
        let mut n_found = 0;
        for &k in &order {
            let act = r.active[k];
            if self.is_constant_in(act, m) {
                self.found_constant[act.f as usize] = true;
                n_found += 1;
            } else {
                self.visit.push(k);
            }
        }
        self.order = order;
        r.n_constant + n_found
    }

    /// Mark the node's samples with `x[f] as f32 <= t` in `goes_left`, stably
    /// partition `samples[start..end]` (lefts first) and return the children's
    /// sums, each summed in the child's sample order.
    fn apply_samples(&mut self, f: usize, t: f64, r: &Rec) -> (Sums, Sums) {
        let d_left = u8::from(self.defaults[f] as f64 <= t);
        for &j in &self.samples[r.start..r.end] {
            self.goes_left[j as usize] = d_left;
        }
        if let Some(act) = r.active.iter().find(|a| a.f as usize == f) {
            for e in &self.lists[act.a as usize..act.b as usize] {
                self.goes_left[e.i as usize] = u8::from(e.v as f64 <= t);
            }
        }
        let (mut left, mut right) = (Sums::default(), Sums::default());
        let seg = &mut self.samples[r.start..r.end];
        let (mut l, mut n_r) = (0usize, 0usize);
        for k in 0..seg.len() {
            let j = seg[k];
            let ws = self.ws[j as usize];
            let sq = ws.wy * self.y[j as usize];
            if self.goes_left[j as usize] == 1 {
                left.s += ws.wy;
                left.sq += sq;
                left.w += ws.w;
                seg[l] = j;
                l += 1;
            } else {
                right.s += ws.wy;
                right.sq += sq;
                right.w += ws.w;
                self.scratch_s[n_r] = j;
                n_r += 1;
            }
        }
        seg[l..].copy_from_slice(&self.scratch_s[..n_r]);
        (left, right)
    }

    /// Stably partition the entries of every active feature not found constant
    /// here by `goes_left`; returns the children's active lists.
    fn partition_lists(&mut self, r: &Rec) -> (Vec<Active>, Vec<Active>) {
        let mut la = self.take_active();
        let mut ra = self.take_active();
        let goes_left = &self.goes_left;
        let found = &self.found_constant;
        let work: usize = r.active.iter().filter(|a| !found[a.f as usize]).map(Active::len).sum();
        if self.parallel && work >= PAR_MIN_WORK {
            // Disjoint mutable views: the ranges never overlap and are in order.
            let mut views: Vec<(Active, &mut [Entry])> = Vec::with_capacity(r.active.len());
            let mut rest: &mut [Entry] = &mut self.lists;
            let mut offset = 0usize;
            for &a in r.active.iter().filter(|a| !found[a.f as usize]) {
                let (_, tail) = std::mem::take(&mut rest).split_at_mut(a.a as usize - offset);
                let (view, tail) = tail.split_at_mut(a.len());
                views.push((a, view));
                rest = tail;
                offset = a.b as usize;
            }
            let n_lefts: Vec<usize> = views
                .par_iter_mut()
                .map_init(Vec::new, |scratch: &mut Vec<Entry>, (_, v)| {
                    scratch.resize(v.len(), Entry { v: 0.0, i: 0 });
                    stable_partition(v, scratch, |e| goes_left[e.i as usize])
                })
                .collect();
            for ((a, _), nl) in views.iter().zip(n_lefts) {
                let mid = a.a + nl as u32;
                la.push(Active { f: a.f, a: a.a, b: mid });
                ra.push(Active { f: a.f, a: mid, b: a.b });
            }
        } else {
            for &a in r.active.iter().filter(|a| !found[a.f as usize]) {
                let nl = stable_partition(&mut self.lists[a.a as usize..a.b as usize], &mut self.scratch, |e| goes_left[e.i as usize]);
                let mid = a.a + nl as u32;
                la.push(Active { f: a.f, a: a.a, b: mid });
                ra.push(Active { f: a.f, a: mid, b: a.b });
            }
        }
        (la, ra)
    }
}

/// Keep the order within each side, lefts first; returns the number of lefts.
/// `scratch` holds at least `v.len()` elements.
#[inline]
fn stable_partition<T: Copy>(v: &mut [T], scratch: &mut [T], left: impl Fn(&T) -> u8) -> usize {
    let (mut l, mut r) = (0usize, 0usize);
    for k in 0..v.len() {
        let e = v[k];
        let is_left = left(&e) as usize;
        v[l] = e;
        scratch[r] = e;
        l += is_left;
        r += 1 - is_left;
    }
    v[l..].copy_from_slice(&scratch[..r]);
    l
}

/// The best split in one feature on a node of `m` samples (sums `s_tot`,
/// `w_tot`), of which `e` are the non-default ones (sorted) and the rest hold
/// `d`. `None` if no position is valid. Among equal proxies the lowest
/// position wins, as in scikit-learn's left-to-right scan with `>`.
///
/// The entries below `d` are scanned left to right with prefix sums, those
/// above `d` right to left with suffix sums, so each entry is read once and the
/// default-valued samples (usually most of them) never are.
fn best_in_feature(e: &[Entry], d: f32, m: usize, ws: &[Ws], s_tot: f64, w_tot: f64, msl: usize) -> Option<Cand> {
    let n_def = m - e.len();
    let nb = if n_def == 0 { e.len() } else { e.partition_point(|x| x.v < d) };
    // Left to right over e[..nb]: a split before e[k] has k samples on the left.
    let mut best = Cand::NONE;
    let (mut sl, mut wl) = (0.0, 0.0);
    let mut prev = f32::INFINITY;
    for (k, x) in e[..nb].iter().enumerate() {
        let (num, den) = proxy(sl, wl, s_tot - sl, w_tot - wl);
        let better = x.v > prev + FEATURE_THRESHOLD && k >= msl && m - k >= msl && Cand::beats(num, den, &best);
        if better {
            best = Cand { num, den, n_left: k, lo: prev, hi: x.v };
        }
        let s = ws[x.i as usize];
        sl += s.wy;
        wl += s.w;
        prev = x.v;
    }
    if n_def == 0 {
        return (best.n_left > 0).then_some(best);
    }
    // The boundary before the default block.
    if d > prev + FEATURE_THRESHOLD && nb >= msl && m - nb >= msl {
        let (num, den) = proxy(sl, wl, s_tot - sl, w_tot - wl);
        if Cand::beats(num, den, &best) {
            best = Cand { num, den, n_left: nb, lo: prev, hi: d };
        }
    }
    // Right to left over e[nb..]: a split after x has the n_r entries already
    // summed on the right. `>=` keeps the lowest position among ties.
    let above = &e[nb..];
    let mut hi_best = Cand::NONE;
    let (mut sr, mut wr) = (0.0, 0.0);
    let mut next = f32::NEG_INFINITY;
    for (n_r, x) in above.iter().rev().enumerate() {
        let (num, den) = proxy(s_tot - sr, w_tot - wr, sr, wr);
        let better = next > x.v + FEATURE_THRESHOLD && n_r >= msl && m - n_r >= msl && num * hi_best.den >= hi_best.num * den;
        if better {
            hi_best = Cand { num, den, n_left: m - n_r, lo: x.v, hi: next };
        }
        let s = ws[x.i as usize];
        sr += s.wy;
        wr += s.w;
        next = x.v;
    }
    // The boundary after the default block.
    let n_r = above.len();
    if n_r > 0 && next > d + FEATURE_THRESHOLD && n_r >= msl && m - n_r >= msl {
        let (num, den) = proxy(s_tot - sr, w_tot - wr, sr, wr);
        if num * hi_best.den >= hi_best.num * den {
            hi_best = Cand { num, den, n_left: m - n_r, lo: d, hi: next };
        }
    }
    if hi_best.n_left > 0 && (best.n_left == 0 || Cand::beats(hi_best.num, hi_best.den, &best)) {
        best = hi_best;
    }
    (best.n_left > 0).then_some(best)
}

/// First strictly-best candidate in visiting order.
fn reduce(c: impl Iterator<Item = (usize, Option<Cand>)>) -> Option<(usize, Cand)> {
    let mut best: Option<(usize, Cand)> = None;
    for (f, cand) in c {
        if let Some(cand) = cand {
            let better = match &best {
                None => true,
                Some((_, b)) => Cand::beats(cand.num, cand.den, b),
            };
            if better {
                best = Some((f, cand));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::Checker;
    use crate::rng::{uniform01, SeedTree};
    use std::path::Path;

    fn rng(s: u64) -> StreamRng {
        SeedTree::new(s).stream("tree-test")
    }

    fn fit(params: &TreeParams, x: &Matrix, y: &[f64], w: Option<&[f64]>, seed: u64) -> Tree {
        Tree::fit(params, x, y, w, &mut rng(seed)).unwrap()
    }

    /// (feature, threshold) of a split node, or the value of a leaf.
    fn shape(t: &Tree) -> Vec<Result<(usize, f32), f64>> {
        t.nodes()
            .iter()
            .map(|n| match (n.feature(), n.threshold(), n.value()) {
                (Some(f), Some(th), _) => Ok((f, th)),
                (_, _, v) => Err(v.unwrap()),
            })
            .collect()
    }

    /// Random rows with continuous values (no ties between candidate splits).
    fn random_data(seed: u64, n: usize, p: usize) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("data");
        let x = Matrix::from_vec(n, p, (0..n * p).map(|_| uniform01(&mut r)).collect());
        let y = (0..n).map(|i| 3.0 * x.get(i, 0) - 2.0 * x.get(i, 1 % p) + uniform01(&mut r)).collect();
        (x, y)
    }

    #[test]
    fn depth_three_tree_splits_where_the_hand_computation_says() {
        // x0 = 1..8, x1 constant (never split on), y = 0 2 0 10 10 10 30 32.
        // The proxy of a split with k rows on the left is S_L²/k + S_R²/(n−k):
        // root (S = 94): k=1 8836/7 = 1262.3, k=2 2 + 8464/6 = 1412.7,
        //   k=3 4/3 + 8464/5 = 1694.1, k=4 144/4 + 6724/4 = 1717,
        //   k=5 484/5 + 5184/3 = 1824.8, k=6 1024/6 + 3844/2 = 2092.7 (best),
        //   k=7 3844/7 + 1024 = 1573.1 → x0 <= (6+7)/2 = 6.5.
        // left {0 2 0 10 10 10} (S = 32): k=1 1024/5 = 204.8, k=2 2 + 900/4 = 227,
        //   k=3 4/3 + 900/3 = 301.3 (best), k=4 36 + 400/2 = 236, k=5 96.8 + 100
        //   → x0 <= 3.5.
        // left-left {0 2 0} (S = 2): k=1 0 + 4/2 = 2, k=2 4/2 + 0 = 2: a tie, the
        //   first position wins → x0 <= 1.5; its right child {2 0} is at depth 3
        //   = max_depth → leaf 1. left-right {10 10 10} is pure → leaf 10.
        // right {30 32} → x0 <= 7.5, leaves 30 and 32.
        // (scikit-learn 1.9.1 builds exactly this tree, in this node order.)
        let x = Matrix::from_rows(&(1..=8).map(|i| [i as f64, 5.0]).collect::<Vec<_>>());
        let y = [0.0, 2.0, 0.0, 10.0, 10.0, 10.0, 30.0, 32.0];
        let t = fit(&TreeParams { max_depth: Some(3), ..TreeParams::default() }, &x, &y, None, 0);
        let want = vec![Ok((0, 6.5)), Ok((0, 3.5)), Ok((0, 1.5)), Err(0.0), Err(1.0), Err(10.0), Ok((0, 7.5)), Err(30.0), Err(32.0)];
        assert_eq!(shape(&t), want);
        assert_eq!(t.children(0), Some((1, 6)));
        assert_eq!(t.depth(), 3);
        let pred: Vec<f64> = (1..=8).map(|i| t.predict_one(&[i as f64, 5.0])).collect();
        assert_eq!(pred, vec![0.0, 1.0, 1.0, 10.0, 10.0, 10.0, 30.0, 32.0]);
        // Unlimited depth: {2 0} splits at 2.5 too.
        let full = fit(&TreeParams::default(), &x, &y, None, 0);
        assert_eq!(full.node_count(), 11);
        assert_eq!(full.nodes()[4].threshold(), Some(2.5));
        assert_eq!(y.iter().enumerate().map(|(i, _)| full.predict_one(&[(i + 1) as f64, 5.0])).collect::<Vec<_>>(), y.to_vec());
        // Every seed gives the same tree: no ties between features here.
        for seed in 1..5 {
            assert_eq!(fit(&TreeParams { max_depth: Some(3), ..TreeParams::default() }, &x, &y, None, seed), t);
        }
    }

    #[test]
    fn feature_threshold_and_midpoint_rule() {
        // 0 and 1e-8 are closer than FEATURE_THRESHOLD: no split between them,
        // although {0} | {1e-8, 1} would be the best split of y = 0 100 100.
        let x = Matrix::from_rows(&[[0.0], [1e-8], [1.0]]);
        let t = fit(&TreeParams::default(), &x, &[0.0, 100.0, 100.0], None, 0);
        assert_eq!(t.node_count(), 3, "the {{0, 1e-8}} node counts as constant");
        let mid = 1e-8f32 as f64 / 2.0 + 0.5; // scikit-learn: 0.500000005
        assert_eq!(t.nodes()[0].threshold(), Some(f32_at_or_below(mid)));
        assert_eq!(t.predict_one(&[0.0]), 50.0);
        assert_eq!(t.predict_one(&[1.0]), 100.0);
        // A chain of values each within FEATURE_THRESHOLD of the next, but not
        // constant overall: no valid split position → a single leaf.
        let x = Matrix::from_rows(&[[0.0], [0.6e-7], [1.2e-7]]);
        let t = fit(&TreeParams::default(), &x, &[0.0, 100.0, 50.0], None, 0);
        assert_eq!(t.node_count(), 1);
        assert_eq!(t.predict_one(&[0.0]), 50.0);
        // The comparison is made in f32: in [1, 2) one unit in the last place
        // (1.19e-7) is within 1e-7 once rounded (1.5 + 1e-7 rounds up to the next
        // f32), so adjacent f32 values there are not split; in [2, 4) it is not.
        let x = Matrix::from_rows(&[[1.5], [f32::from_bits(1.5f32.to_bits() + 1) as f64]]);
        assert_eq!(fit(&TreeParams::default(), &x, &[1.0, 2.0], None, 0).node_count(), 1);
        // Adjacent f32 values: the f64 midpoint lies strictly between them and
        // the stored f32 threshold is the lower one, so both sides are kept.
        let lo = 3.0f32;
        let hi = f32::from_bits(lo.to_bits() + 1);
        let c = Cand { num: 0.0, den: 1.0, n_left: 1, lo, hi };
        assert!(c.threshold() > lo as f64 && c.threshold() < hi as f64);
        assert_eq!(f32_at_or_below(c.threshold()), lo);
        let t = fit(&TreeParams::default(), &Matrix::from_rows(&[[lo as f64], [hi as f64]]), &[1.0, 2.0], None, 0);
        assert_eq!((t.predict_one(&[lo as f64]), t.predict_one(&[hi as f64])), (1.0, 2.0));
        // If the midpoint were to round up to `hi`, `lo` is the threshold.
        let big = Cand { num: 0.0, den: 1.0, n_left: 1, lo: f32::MAX, hi: f32::INFINITY };
        assert_eq!(big.threshold(), f32::MAX as f64);
        assert!((f32_at_or_below(-0.1) as f64) <= -0.1 && f32::from_bits(f32_at_or_below(-0.1).to_bits() - 1) as f64 > -0.1);
        assert!(f32_at_or_below(-1e-50) < 0.0 && f32_at_or_below(1e-50) == 0.0);
        assert_eq!(f32_at_or_below(2.5), 2.5);
    }

    #[test]
    fn queries_are_compared_in_f32_like_scikit_learn() {
        // Threshold 0.5. 0.5000000001 rounds to 0.5f32 → left (an f64
        // comparison would send it right); 0.50000003 rounds up → right.
        let t = fit(&TreeParams::default(), &Matrix::from_rows(&[[0.0], [1.0]]), &[0.0, 1.0], None, 0);
        assert_eq!(t.nodes()[0].threshold(), Some(0.5));
        assert_eq!(t.predict_one(&[0.5000000001]), 0.0);
        assert_eq!(t.predict_one(&[0.50000003]), 1.0);
        // Values beyond the f32 range are refused at fit time.
        let e = Tree::fit(&TreeParams::default(), &Matrix::from_rows(&[[1e39], [0.0]]), &[0.0, 1.0], None, &mut rng(0));
        assert!(matches!(e, Err(ModelError::Backend { .. })));
    }

    #[test]
    fn zero_weight_is_an_absent_row() {
        // Mostly-zero columns (like the marker features), so that the rows left
        // out do not change any column's most frequent value.
        let (x, y) = random_data(1, 60, 4);
        let mut x = x;
        for i in 0..60 {
            for f in 0..4 {
                if (i + f) % 3 != 0 {
                    x.set(i, f, 0.0);
                }
            }
        }
        let w: Vec<f64> = (0..60).map(|i| if i % 5 == 0 { 0.0 } else { 1.0 }).collect();
        let keep: Vec<usize> = (0..60).filter(|i| i % 5 != 0).collect();
        let xs = x.select_rows(&keep);
        let ys: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
        for seed in 0..3 {
            let a = fit(&TreeParams::default(), &x, &y, Some(&w), seed);
            assert_eq!(a, fit(&TreeParams::default(), &xs, &ys, None, seed));
            assert!(a.node_count() > 20);
        }
        let zeros = vec![0.0; 60];
        assert!(matches!(Tree::fit(&TreeParams::default(), &x, &y, Some(&zeros), &mut rng(0)), Err(ModelError::Backend { .. })));
        let mut neg = w.clone();
        neg[5] = -1.0;
        assert!(matches!(Tree::fit(&TreeParams::default(), &x, &y, Some(&neg), &mut rng(0)), Err(ModelError::Backend { .. })));
        assert!(matches!(Tree::fit(&TreeParams::default(), &x, &y, Some(&w[..10]), &mut rng(0)), Err(ModelError::Backend { .. })));
    }

    #[test]
    fn integer_weight_is_a_duplicated_row() {
        let (x, y) = random_data(2, 400, 3);
        let w: Vec<f64> = (0..400).map(|i| (i % 4) as f64).collect();
        let mut rows = Vec::new();
        for (i, &c) in w.iter().enumerate() {
            rows.extend(std::iter::repeat_n(i, c as usize));
        }
        let xd = x.select_rows(&rows);
        let yd: Vec<f64> = rows.iter().map(|&i| y[i]).collect();
        // Same splits where no two candidate splits tie exactly. (At full depth
        // small nodes have exact ties between features, broken by rounding.)
        for depth in [Some(1), Some(3), Some(5)] {
            let p = TreeParams { max_depth: depth, ..TreeParams::default() };
            let a = fit(&p, &x, &y, Some(&w), 0);
            let b = fit(&p, &xd, &yd, None, 0);
            let (sa, sb) = (shape(&a), shape(&b));
            assert_eq!(sa.len(), sb.len());
            for (u, v) in sa.iter().zip(&sb) {
                match (u, v) {
                    (Ok(s), Ok(t)) => assert_eq!(s, t),
                    (Err(s), Err(t)) => assert!((s - t).abs() < 1e-12, "{s} vs {t}"),
                    _ => panic!("different trees: {sa:?} vs {sb:?}"),
                }
            }
        }
        // Full depth: both reproduce every training row.
        let a = fit(&TreeParams::default(), &x, &y, Some(&w), 0);
        let b = fit(&TreeParams::default(), &xd, &yd, None, 0);
        for i in rows {
            assert!((a.predict_one(x.row(i)) - y[i]).abs() < 1e-12 && (b.predict_one(x.row(i)) - y[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn leaf_rules() {
        let (x, y) = random_data(3, 80, 3);
        // min_samples_leaf: every leaf holds at least 7 rows.
        let t = fit(&TreeParams { min_samples_leaf: 7, ..TreeParams::default() }, &x, &y, None, 0);
        let mut counts = vec![0usize; t.node_count()];
        for r in x.iter_rows() {
            let mut k = 0;
            while let Some((l, rr)) = t.children(k) {
                k = if r[t.nodes()[k].feature().unwrap()] as f32 <= t.nodes()[k].threshold().unwrap() { l } else { rr };
            }
            counts[k] += 1;
        }
        assert!(t.nodes().iter().zip(&counts).all(|(n, &c)| !n.is_leaf() || c >= 7), "{counts:?}");
        // min_samples_split = 81 > n: the root is a leaf predicting the mean.
        let t = fit(&TreeParams { min_samples_split: 81, ..TreeParams::default() }, &x, &y, None, 0);
        assert_eq!(t.node_count(), 1);
        assert!((t.predict_one(x.row(0)) - y.iter().sum::<f64>() / 80.0).abs() < 1e-12);
        // Full depth: every training row is predicted exactly (distinct rows).
        let t = fit(&TreeParams::default(), &x, &y, None, 0);
        assert!(x.iter_rows().zip(&y).all(|(r, &v)| (t.predict_one(r) - v).abs() < 1e-12));
        assert_eq!(t.leaf_count(), 80);
        assert_eq!(t.node_count(), 159);
        // max_depth bounds the depth.
        assert_eq!(fit(&TreeParams { max_depth: Some(2), ..TreeParams::default() }, &x, &y, None, 0).depth(), 2);
    }

    #[test]
    fn known_constant_features_are_skipped_even_with_one_feature_per_split() {
        // Only x1 varies. With max_features = 1 the draw loop keeps drawing until
        // it meets a non-constant feature, so the tree is the full-search tree.
        let (x0, y) = random_data(4, 40, 1);
        let x = Matrix::from_rows(&x0.iter_rows().map(|r| [7.0, r[0], -3.0]).collect::<Vec<_>>());
        let all = fit(&TreeParams::default(), &x, &y, None, 0);
        for seed in 0..4 {
            let one = fit(&TreeParams { max_features: MaxFeatures::Count(1), ..TreeParams::default() }, &x, &y, None, seed);
            assert_eq!(one, all);
        }
        assert!(all.nodes().iter().all(|n| matches!(n.feature(), None | Some(1))));
    }

    #[test]
    fn max_features_subsets_and_resolution() {
        assert_eq!(MaxFeatures::All.resolve(108), Ok(108));
        assert_eq!(MaxFeatures::Fraction(1.0).resolve(108), Ok(108));
        assert_eq!(MaxFeatures::Fraction(0.001).resolve(108), Ok(1));
        assert_eq!(MaxFeatures::Fraction(0.5).resolve(7), Ok(3));
        assert_eq!(MaxFeatures::Sqrt.resolve(108), Ok(10));
        assert_eq!(MaxFeatures::Log2.resolve(108), Ok(6));
        assert_eq!(MaxFeatures::Log2.resolve(1), Ok(1));
        assert!(MaxFeatures::Count(109).resolve(108).is_err());
        // With 1 of 6 informative-ish features per split, seeds give different
        // trees; each is still a valid fit of the training rows.
        let (x, y) = random_data(5, 120, 6);
        let p = TreeParams { max_features: MaxFeatures::Count(1), ..TreeParams::default() };
        let a = fit(&p, &x, &y, None, 0);
        let b = fit(&p, &x, &y, None, 1);
        assert_ne!(a, b);
        assert_eq!(a, fit(&p, &x, &y, None, 0));
        assert!(x.iter_rows().zip(&y).all(|(r, &v)| (a.predict_one(r) - v).abs() < 1e-12));
    }

    #[test]
    fn batch_parallel_and_thread_count_independence() {
        let (x, y) = random_data(6, 3000, 8);
        // Mode-heavy columns like the marker features: mostly one value.
        let mut xs = x.clone();
        for i in 0..3000 {
            for f in 0..8 {
                if (i * 7 + f * 3) % 10 < 8 {
                    xs.set(i, f, -0.25);
                }
            }
        }
        let data = TreeData::new("tree", &xs).unwrap();
        let p = TreeParams::default();
        let seq = Tree::fit_prepared(&p, &data, &y, None, &mut rng(9), false).unwrap();
        let par = Tree::fit_prepared(&p, &data, &y, None, &mut rng(9), true).unwrap();
        assert_eq!(seq, par);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert_eq!(one.install(|| Tree::fit_prepared(&p, &data, &y, None, &mut rng(9), true).unwrap()), seq);
        let batch = seq.predict_batch(&xs);
        assert!(xs.iter_rows().zip(&batch).all(|(r, &b)| seq.predict_one(r) == b));
        assert_eq!(one.install(|| seq.predict_batch(&xs)), batch);
        let mut many = vec![0.0; 3];
        let trees = [seq.clone(), par.clone(), fit(&TreeParams { max_depth: Some(2), ..p.clone() }, &xs, &y, None, 1)];
        Tree::predict_many(&trees, xs.row(5), &mut many);
        assert_eq!(many, trees.iter().map(|t| t.predict_one(xs.row(5))).collect::<Vec<_>>());
    }

    #[test]
    fn prepared_data_keeps_the_mode_implicit() {
        let x = Matrix::from_rows(&[[3.0, 1.0], [0.0, 2.0], [3.0, 2.0], [3.0, 0.5], [-1.0, 2.0]]);
        let d = TreeData::new("tree", &x).unwrap();
        assert_eq!(d.defaults, vec![3.0, 2.0]);
        let col0: Vec<(f32, u32)> = d.lists[d.base[0]..d.base[1]].iter().map(|e| (e.v, e.i)).collect();
        assert_eq!(col0, vec![(-1.0, 4), (0.0, 1)]);
        let col1: Vec<(f32, u32)> = d.lists[d.base[1]..d.base[2]].iter().map(|e| (e.v, e.i)).collect();
        assert_eq!(col1, vec![(0.5, 3), (1.0, 0)]);
        // No majority: the longest run (lowest value on ties) is the default.
        let x = Matrix::from_rows(&[[2.0], [1.0], [2.0], [1.0], [5.0]]);
        let d = TreeData::new("tree", &x).unwrap();
        assert_eq!(d.defaults, vec![1.0]);
        assert_eq!(d.lists.iter().map(|e| e.i).collect::<Vec<_>>(), vec![0, 2, 4]);
    }

    #[test]
    fn estimator_checks() {
        let x = Matrix::from_rows(&[[1.0], [2.0], [3.0]]);
        let c = fit(&TreeParams::default(), &x, &[4.0; 3], None, 0);
        assert_eq!(c.node_count(), 1);
        assert_eq!(c.predict_one(&[100.0]), 4.0);
        let nan = Matrix::from_rows(&[[f64::NAN], [1.0]]);
        assert!(matches!(Tree::fit(&TreeParams::default(), &nan, &[0.0, 1.0], None, &mut rng(0)), Err(ModelError::NonFinite { .. })));
        assert!(matches!(Tree::fit(&TreeParams::default(), &x, &[0.0, f64::INFINITY, 1.0], None, &mut rng(0)), Err(ModelError::NonFinite { .. })));
        assert!(matches!(Tree::fit(&TreeParams::default(), &x, &[0.0, 1.0], None, &mut rng(0)), Err(ModelError::LengthMismatch { .. })));
        assert!(matches!(c.predict(&Matrix::from_rows(&[[1.0, 2.0]])), Err(ModelError::FeatureCount { .. })));
    }

    // -- YAML helpers -------------------------------------------------------

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Probe {
        #[serde(default, deserialize_with = "present")]
        max_depth: Option<Sp<Option<i64>>>,
        #[serde(default, deserialize_with = "present")]
        max_features: Option<Sp<Option<RawMaxFeatures>>>,
    }

    fn probe(src: &str) -> Probe {
        serde_saphyr::from_str(src).unwrap()
    }

    #[test]
    fn absent_null_and_value_are_three_states() {
        assert!(probe("{}").max_depth.is_none());
        let null = probe("max_depth: null\n").max_depth.unwrap();
        assert_eq!(null.value, None);
        assert_eq!(pos_of(&null).line, 1);
        assert_eq!(probe("max_depth: 7\n").max_depth.unwrap().value, Some(7));
        assert_eq!(probe("max_depth: ~\n").max_depth.unwrap().value, None);
        // Integers and floats stay apart (scikit-learn treats 1 and 1.0 differently).
        assert_eq!(probe("max_features: 1\n").max_features.unwrap().value, Some(RawMaxFeatures::Int(1)));
        assert_eq!(probe("max_features: 1.0\n").max_features.unwrap().value, Some(RawMaxFeatures::Float(1.0)));
        assert_eq!(probe("max_features: sqrt\n").max_features.unwrap().value, Some(RawMaxFeatures::Name("sqrt".into())));
        assert_eq!(probe("max_features: null\n").max_features.unwrap().value, None);
    }

    #[test]
    fn max_depth_and_max_features_rejections() {
        let check = |src: &str| {
            let p = probe(src);
            let ck = Checker::new(Path::new("t.yaml"), src);
            (check_max_depth(&ck, "m.max_depth", &p.max_depth, Some(3)), check_max_features(&ck, "m.max_features", &p.max_features, MaxFeatures::Fraction(1.0)))
        };
        assert_eq!(check("{}").0, Ok(Some(3)));
        assert_eq!(check("max_depth: null").0, Ok(None));
        assert_eq!(check("max_depth: 12").0, Ok(Some(12)));
        for bad in ["max_depth: 0", "max_depth: -2"] {
            let e = check(bad).0.unwrap_err();
            assert_eq!(e.key(), Some("m.max_depth"));
            assert_eq!((e.pos.line, e.pos.col), (1, 12));
        }
        assert_eq!(check("{}").1, Ok(MaxFeatures::Fraction(1.0)));
        assert_eq!(check("max_features: null").1, Ok(MaxFeatures::All));
        assert_eq!(check("max_features: 5").1, Ok(MaxFeatures::Count(5)));
        assert_eq!(check("max_features: 0.3").1, Ok(MaxFeatures::Fraction(0.3)));
        assert_eq!(check("max_features: 1.0").1, Ok(MaxFeatures::Fraction(1.0)));
        assert_eq!(check("max_features: sqrt").1, Ok(MaxFeatures::Sqrt));
        assert_eq!(check("max_features: log2").1, Ok(MaxFeatures::Log2));
        for bad in ["max_features: 0", "max_features: -1", "max_features: 0.0", "max_features: 1.5", "max_features: auto"] {
            let e = check(bad).1.unwrap_err();
            assert_eq!(e.key(), Some("m.max_features"), "{bad}");
        }
    }
}
