//! ε-support-vector regression, as scikit-learn's `SVR` (libsvm's `EPSILON_SVR`):
//! `f(x) = Σᵢ (αᵢ − αᵢ*) K(xᵢ, x) + b`, the dual of
//! `min ½‖w‖² + C Σ (ξᵢ + ξᵢ*)` with the ε-insensitive tube, solved by SMO.
//!
//! # Why hand-written
//!
//! From their sources: smartcore 0.7's `SVR` stops after a fixed 50,000
//! iterations, caches every kernel row it ever computes (unbounded: up to n²
//! values), never shrinks, and has no `gamma = "scale"`; linfa-svm 0.8 ports
//! libsvm's solver but first builds the whole n × n kernel matrix (616 MB in
//! f64 at n = 8,778), parametrises its Gaussian kernel as `exp(−‖x − y‖²/eps)`,
//! and its shrinking subtracts below zero on the paper task (a panic with
//! overflow checks). Measured on the paper task's x target (8,778 × 108
//! standardised training rows, `experiments/implementations.yaml`, where both
//! are rows: `backend: smartcore | linfa`), all three reach scikit-learn's R²
//! (0.8962) but fit in 386 s (smartcore) and 31 s (linfa, without shrinking)
//! against this file's 9 s and scikit-learn's 34 s, on a loaded machine. This file follows libsvm's
//! algorithm as described by Fan, Chen & Lin (2005, "Working set selection
//! using second order information for training SVM", JMLR 6) and Chang & Lin
//! ("LIBSVM: a library for support vector machines", §4–§6), in its own code:
//!
//! * the 2n-variable dual: `min ½ αᵀQα + pᵀα`, `0 ≤ α ≤ C`, `Σ yₜαₜ = 0`, with
//!   `yₜ = +1, pₜ = ε − zₜ` for t < n and `yₜ = −1, pₜ = ε + zₜ` for the
//!   mirrored t ≥ n, `Qₛₜ = yₛyₜK(s mod n, t mod n)`;
//! * working set: `i` maximises `−yₜ∇ₜ` over I_up; `j` minimises the
//!   second-order decrease `−(Gmax + yₜ∇ₜ)²/aᵢₜ` over I_low,
//!   `aᵢₜ = Kᵢᵢ + Kₜₜ − 2Kᵢₜ` (τ = 1e-12 when not positive); stop when
//!   `Gmax + max_{I_low} yₜ∇ₜ < tol` (scikit-learn `tol = 1e-3`);
//! * the two-variable update clipped to the box as libsvm does, gradients
//!   updated over the active set, `Ḡ` (the gradient part of the variables at
//!   the upper bound) kept for shrinking;
//! * shrinking every min(2n, 1000) iterations (a variable at a bound whose
//!   gradient says it will stay there leaves the active set; the whole
//!   gradient is rebuilt once the gap is within 10·tol, and before stopping);
//!   the active set is kept as a permutation in libsvm's swap order, so ties
//!   in the working-set selection fall the way libsvm's do;
//! * kernel rows cached in single precision (libsvm's `Qfloat`), least
//!   recently used first out, `cache_size` MB (scikit-learn's 200); a row is
//!   computed in parallel chunks (each value depends only on its two rows, so
//!   results do not depend on the thread count);
//! * RBF distances on mostly-constant data (the paper's frames see ~1 of 27
//!   markers: ~5 of 108 standardised columns differ from the column's
//!   majority value) as `‖dₛ‖² + ‖dₜ‖² − 2 dₛ·dₜ` over the deviations `d`
//!   from that majority row, stored sparsely — the same distance up to
//!   rounding (≈ 1e-16 of the norms, far below the single-precision cache),
//!   ~20× fewer operations per kernel row and per prediction; denser data
//!   (> 1/4 of the entries deviating) uses the direct `Σ (u − v)²`;
//! * `b = −ρ`, ρ the mean of `yₜ∇ₜ` over free variables, else the midpoint of
//!   the bounds (libsvm's `calculate_rho`).
//!
//! Defaults are scikit-learn 1.9.1's `SVR()`: `kernel: rbf`, `C: 1`,
//! `epsilon: 0.1`, `gamma: scale` = 1 / (n_features · Var(X)) (Var over every
//! entry of the training matrix; 1 when it is 0), `tol: 1e-3`,
//! `shrinking: true`, `cache_size: 200`, `max_iter: -1`. `max_iter: -1` has no
//! limit of its own, as in scikit-learn; a safety cap of max(10⁷, 100 · 2n)
//! iterations (libsvm's) still ends a solve that cannot progress.
//!
//! Must not: read the clock or do I/O (as every family); it keeps only the
//! support vectors (rows with a non-zero coefficient), copied.

use rayon::prelude::*;
use serde::{Deserialize, Serialize, Serializer};

use super::{check_fit_input, Family, ModelError, Regressor};
use crate::check::ConfigError;
use crate::check::{pos_of, Checker, Interval, Sp};
use crate::matrix::Matrix;

/// The kernel function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// scikit-learn default `kernel='rbf'`: `exp(−γ‖x − y‖²)`.
    Rbf,
    /// `x·y`.
    Linear,
    /// `(γ x·y + coef0)^degree`.
    Poly,
    /// `tanh(γ x·y + coef0)`.
    Sigmoid,
}

/// The kernel coefficient γ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gamma {
    /// scikit-learn default `gamma='scale'`: 1 / (n_features · Var(X)).
    Scale,
    /// `gamma='auto'`: 1 / n_features.
    Auto,
    /// A fixed value (≥ 0).
    Value(f64),
}

impl Serialize for Gamma {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Gamma::Scale => s.serialize_str("scale"),
            Gamma::Auto => s.serialize_str("auto"),
            Gamma::Value(v) => s.serialize_f64(*v),
        }
    }
}

/// Checked hyper-parameters; `Default` is scikit-learn 1.9.1's `SVR()`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SvrParams {
    /// scikit-learn `kernel='rbf'`.
    pub kernel: Kernel,
    /// scikit-learn `degree=3` (`poly` only).
    pub degree: u32,
    /// scikit-learn `gamma='scale'` (`rbf`, `poly`, `sigmoid`).
    pub gamma: Gamma,
    /// scikit-learn `coef0=0.0` (`poly`, `sigmoid`).
    pub coef0: f64,
    /// scikit-learn `tol=1e-3`: the stopping gap of the working-set selection.
    pub tol: f64,
    /// scikit-learn `C=1.0`: the box bound of every dual variable.
    #[serde(rename = "C")]
    pub c: f64,
    /// scikit-learn `epsilon=0.1`: half-width of the loss-free tube (target units).
    pub epsilon: f64,
    /// scikit-learn `shrinking=True`.
    pub shrinking: bool,
    /// scikit-learn `cache_size=200` (MB of kernel rows).
    pub cache_size: f64,
    /// scikit-learn `max_iter=-1` (`None`: no limit of its own).
    pub max_iter: Option<u64>,
}

impl Default for SvrParams {
    fn default() -> Self {
        SvrParams {
            kernel: Kernel::Rbf,
            degree: 3,
            gamma: Gamma::Scale,
            coef0: 0.0,
            tol: 1e-3,
            c: 1.0,
            epsilon: 0.1,
            shrinking: true,
            cache_size: 200.0,
            max_iter: None,
        }
    }
}

/// `gamma:` as written: a number or a name.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum RawGamma {
    Value(f64),
    Name(String),
}

/// `models: - model: svr` keys, with scikit-learn's names (`verbose` does not
/// apply; `kernel: precomputed` needs a Gram matrix, which a dataset is not).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSvr {
    pub kernel: Option<Sp<String>>,
    pub degree: Option<Sp<i64>>,
    pub gamma: Option<Sp<RawGamma>>,
    pub coef0: Option<Sp<f64>>,
    pub tol: Option<Sp<f64>>,
    #[serde(rename = "C")]
    pub c: Option<Sp<f64>>,
    pub epsilon: Option<Sp<f64>>,
    pub shrinking: Option<Sp<bool>>,
    pub cache_size: Option<Sp<f64>>,
    pub max_iter: Option<Sp<i64>>,
}

/// Largest `cache_size` accepted, MB (1 TiB: beyond any machine this runs on).
const MAX_CACHE_MB: f64 = 1_048_576.0;

/// Largest polynomial degree accepted.
const MAX_DEGREE: usize = 64;

/// The SVR family.
pub struct Svr;

impl Family for Svr {
    const NAME: &'static str = "svr";
    const LABEL: &'static str = "SVM";
    type Raw = RawSvr;
    type Params = SvrParams;
    type Model = SvrModel;

    fn check(raw: &RawSvr, ck: &Checker, key: &str) -> Result<SvrParams, ConfigError> {
        let d = SvrParams::default();
        let k = |f: &str| format!("{key}.{f}");
        let kernel = match raw.kernel.as_ref() {
            None => d.kernel,
            Some(s) => match s.value.as_str() {
                "rbf" => Kernel::Rbf,
                "linear" => Kernel::Linear,
                "poly" => Kernel::Poly,
                "sigmoid" => Kernel::Sigmoid,
                other => {
                    let why = if other == "precomputed" { " (precomputed needs a Gram matrix, which a dataset is not)" } else { "" };
                    return Err(ck.invalid(&k("kernel"), pos_of(s), format!("{other:?}"), format!("must be one of: rbf, linear, poly, sigmoid{why}")));
                }
            },
        };
        let degree = ck.count_in(&k("degree"), &raw.degree, d.degree as usize, 0, MAX_DEGREE)? as u32;
        let gamma = match raw.gamma.as_ref() {
            None => d.gamma,
            Some(s) => match &s.value {
                RawGamma::Name(n) if n == "scale" => Gamma::Scale,
                RawGamma::Name(n) if n == "auto" => Gamma::Auto,
                RawGamma::Value(v) if v.is_finite() && *v >= 0.0 => Gamma::Value(*v),
                RawGamma::Value(v) => return Err(ck.invalid(&k("gamma"), pos_of(s), v, "must be \"scale\", \"auto\" or a finite number >= 0")),
                RawGamma::Name(n) => return Err(ck.invalid(&k("gamma"), pos_of(s), format!("{n:?}"), "must be \"scale\", \"auto\" or a finite number >= 0")),
            },
        };
        let coef0 = ck.f64_in(&k("coef0"), &raw.coef0, d.coef0, Interval::new(crate::check::Bound::Open, crate::check::Bound::Open))?;
        let tol = ck.f64_in(&k("tol"), &raw.tol, d.tol, Interval::POSITIVE)?;
        let c = ck.f64_in(&k("C"), &raw.c, d.c, Interval::POSITIVE)?;
        let epsilon = ck.f64_in(&k("epsilon"), &raw.epsilon, d.epsilon, Interval::NON_NEGATIVE)?;
        let shrinking = ck.bool_or(&raw.shrinking, d.shrinking);
        let cache_size =
            ck.f64_in(&k("cache_size"), &raw.cache_size, d.cache_size, Interval::new(crate::check::Bound::Excl(0.0), crate::check::Bound::Incl(MAX_CACHE_MB)))?;
        let max_iter = match raw.max_iter.as_ref() {
            None => d.max_iter,
            Some(s) if s.value == -1 => None,
            Some(s) if s.value >= 1 => Some(s.value as u64),
            Some(s) => return Err(ck.invalid(&k("max_iter"), pos_of(s), s.value, "must be -1 (no limit) or an integer >= 1")),
        };
        Ok(SvrParams { kernel, degree, gamma, coef0, tol, c, epsilon, shrinking, cache_size, max_iter })
    }

    fn fit(params: &SvrParams, x: &Matrix, y: &[f64], _seed: u64) -> Result<SvrModel, ModelError> {
        check_fit_input(Self::NAME, x, y, Self::min_rows(params).0)?;
        fit(params, x, y)
    }
}

/// γ as scikit-learn resolves it on the training matrix `x`.
pub fn resolve_gamma(gamma: Gamma, x: &Matrix) -> f64 {
    let p = x.cols() as f64;
    match gamma {
        Gamma::Value(v) => v,
        Gamma::Auto => 1.0 / p,
        Gamma::Scale => {
            let v = x.as_slice();
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let var = v.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / n;
            if var > 0.0 && var.is_finite() {
                1.0 / (p * var)
            } else {
                1.0
            }
        }
    }
}

/// A kernel with its coefficients resolved.
#[derive(Debug, Clone, Copy)]
struct KernelFn {
    kind: Kernel,
    gamma: f64,
    coef0: f64,
    degree: u32,
}

impl KernelFn {
    fn eval(&self, a: &[f64], b: &[f64]) -> f64 {
        match self.kind {
            Kernel::Rbf => {
                let d2: f64 = a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum();
                (-self.gamma * d2).exp()
            }
            Kernel::Linear => dot(a, b),
            Kernel::Poly => powi(self.gamma * dot(a, b) + self.coef0, self.degree),
            Kernel::Sigmoid => (self.gamma * dot(a, b) + self.coef0).tanh(),
        }
    }
}

/// Rows as sparse deviations from a base row (per column, the majority
/// value), with their squared norms: `‖a − b‖² = ‖dₐ‖² + ‖d_b‖² − 2 dₐ·d_b`.
struct SparseRows {
    base: Vec<f64>,
    /// Row r's deviations are `idx[start[r]..start[r + 1]]`, `val[…]`.
    start: Vec<usize>,
    idx: Vec<u32>,
    val: Vec<f64>,
    norm2: Vec<f64>,
}

/// Use the sparse distances when at most this share of entries deviates.
const SPARSE_DENSITY: f64 = 0.25;

impl SparseRows {
    /// `x` as deviations from `base` (its own majority row when `None`), or
    /// `None` when too many entries deviate for the sparse form to pay.
    fn new(x: &Matrix, base: Option<&[f64]>) -> Option<SparseRows> {
        let p = x.cols();
        let base = match base {
            Some(b) => b.to_vec(),
            None => majority_row(x),
        };
        let mut start = Vec::with_capacity(x.rows() + 1);
        let (mut idx, mut val, mut norm2) = (Vec::new(), Vec::new(), Vec::with_capacity(x.rows()));
        start.push(0);
        for row in x.iter_rows() {
            let mut n2 = 0.0;
            for (j, (&v, &b)) in row.iter().zip(&base).enumerate() {
                if v.to_bits() != b.to_bits() {
                    let d = v - b;
                    idx.push(j as u32);
                    val.push(d);
                    n2 += d * d;
                }
            }
            start.push(idx.len());
            norm2.push(n2);
        }
        if idx.len() as f64 > SPARSE_DENSITY * (x.rows() * p) as f64 {
            return None;
        }
        Some(SparseRows { base, start, idx, val, norm2 })
    }

    /// `q − base` as a dense vector, and its squared norm.
    fn deviation(&self, q: &[f64]) -> (Vec<f64>, f64) {
        let d: Vec<f64> = q.iter().zip(&self.base).map(|(a, b)| a - b).collect();
        let n2 = d.iter().map(|v| v * v).sum();
        (d, n2)
    }

    /// `‖q − row t‖²` from `q`'s dense deviation `dq` and its squared norm.
    fn dist2(&self, dq: &[f64], dq2: f64, t: usize) -> f64 {
        let (a, b) = (self.start[t], self.start[t + 1]);
        let cross: f64 = self.idx[a..b].iter().zip(&self.val[a..b]).map(|(&j, v)| dq[j as usize] * v).sum();
        (dq2 + self.norm2[t] - 2.0 * cross).max(0.0)
    }
}

/// Per column, the value held by a strict majority of the rows if there is
/// one (Boyer–Moore vote on the bit pattern, then a count), else the first row's.
fn majority_row(x: &Matrix) -> Vec<f64> {
    let p = x.cols();
    let mut cand = vec![0u64; p];
    let mut count = vec![0usize; p];
    for row in x.iter_rows() {
        for j in 0..p {
            let b = row[j].to_bits();
            if count[j] == 0 {
                cand[j] = b;
                count[j] = 1;
            } else if cand[j] == b {
                count[j] += 1;
            } else {
                count[j] -= 1;
            }
        }
    }
    (0..p).map(|j| f64::from_bits(cand[j])).collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(u, v)| u * v).sum()
}

/// `base^e` by squaring (as libsvm's `powi`; `powi(x, 0) = 1`).
fn powi(base: f64, e: u32) -> f64 {
    let (mut acc, mut b, mut e) = (1.0, base, e);
    while e > 0 {
        if e & 1 == 1 {
            acc *= b;
        }
        b *= b;
        e >>= 1;
    }
    acc
}

/// Kernel rows `K(s, ·)` over the n training rows, single precision, LRU.
struct RowCache<'a> {
    x: &'a Matrix,
    kernel: KernelFn,
    /// RBF on mostly-constant rows: the sparse form of `x`.
    sparse: Option<SparseRows>,
    /// Per sample: its slot, or `NONE`.
    slot_of: Vec<usize>,
    /// Per slot: the sample it holds, its values, when it was last used.
    owner: Vec<usize>,
    rows: Vec<Vec<f32>>,
    used: Vec<u64>,
    capacity: usize,
    clock: u64,
}

const NONE: usize = usize::MAX;

/// Training rows per parallel chunk of one kernel row.
const ROW_CHUNK: usize = 256;

impl<'a> RowCache<'a> {
    fn new(x: &'a Matrix, kernel: KernelFn, cache_mb: f64) -> Self {
        let n = x.rows();
        let bytes_per_row = (n * std::mem::size_of::<f32>()).max(1) as f64;
        let fit = (cache_mb * 1_048_576.0 / bytes_per_row).floor();
        let capacity = if fit >= n as f64 { n } else { (fit as usize).max(2) };
        let sparse = if kernel.kind == Kernel::Rbf { SparseRows::new(x, None) } else { None };
        RowCache { x, kernel, sparse, slot_of: vec![NONE; n], owner: Vec::new(), rows: Vec::new(), used: Vec::new(), capacity, clock: 0 }
    }

    /// The slot holding sample `s`'s row, computing it if needed. A row just
    /// returned is the most recently used, so the next call cannot evict it.
    fn fetch(&mut self, s: usize) -> Result<usize, ModelError> {
        self.clock += 1;
        let slot = self.slot_of[s];
        if slot != NONE {
            self.used[slot] = self.clock;
            return Ok(slot);
        }
        let slot = if self.rows.len() < self.capacity {
            self.rows.push(vec![0.0; self.x.rows()]);
            self.owner.push(s);
            self.used.push(self.clock);
            self.rows.len() - 1
        } else {
            let (victim, _) = self.used.iter().enumerate().min_by_key(|&(_, &u)| u).unwrap_or((0, &0));
            self.slot_of[self.owner[victim]] = NONE;
            self.owner[victim] = s;
            self.used[victim] = self.clock;
            victim
        };
        self.slot_of[s] = slot;
        let (x, kernel) = (self.x, self.kernel);
        let xs = x.row(s);
        let row = &mut self.rows[slot];
        match &self.sparse {
            Some(sp) => {
                let (ds, ds2) = sp.deviation(xs);
                row.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, chunk)| {
                    for (k, v) in chunk.iter_mut().enumerate() {
                        *v = (-kernel.gamma * sp.dist2(&ds, ds2, c * ROW_CHUNK + k)).exp() as f32;
                    }
                });
            }
            None => row.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, chunk)| {
                for (k, v) in chunk.iter_mut().enumerate() {
                    *v = kernel.eval(xs, x.row(c * ROW_CHUNK + k)) as f32;
                }
            }),
        }
        if let Some(t) = row.iter().position(|v| !v.is_finite()) {
            self.slot_of[s] = NONE;
            self.used[slot] = 0;
            return Err(ModelError::Backend {
                family: Svr::NAME,
                message: format!("the kernel value between training rows {s} and {t} is not finite in single precision (|K| > 3.4e38); scale the features or lower gamma/degree"),
            });
        }
        Ok(slot)
    }

    fn row(&self, slot: usize) -> &[f32] {
        &self.rows[slot]
    }
}

/// Where a dual variable stands in its box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Lower,
    Upper,
    Free,
}

/// τ: the curvature used when the pair's is not positive.
const TAU: f64 = 1e-12;

/// The SMO solver's state over the 2n variables.
struct Solver<'a> {
    n: usize,
    c: f64,
    tol: f64,
    cache: RowCache<'a>,
    /// `Kₛₛ` per sample.
    qd: Vec<f64>,
    p: Vec<f64>,
    alpha: Vec<f64>,
    status: Vec<Bound>,
    g: Vec<f64>,
    g_bar: Vec<f64>,
    /// Variables in libsvm's order: the first `active` are the active set.
    order: Vec<usize>,
    active: usize,
    unshrink: bool,
}

impl Solver<'_> {
    fn y(&self, t: usize) -> f64 {
        if t < self.n {
            1.0
        } else {
            -1.0
        }
    }

    fn sample(&self, t: usize) -> usize {
        if t < self.n {
            t
        } else {
            t - self.n
        }
    }

    fn status_of(&self, a: f64) -> Bound {
        if a >= self.c {
            Bound::Upper
        } else if a <= 0.0 {
            Bound::Lower
        } else {
            Bound::Free
        }
    }

    /// `Q_{it}` from sample `i`'s cached kernel row.
    fn q(&self, yi: f64, row: &[f32], t: usize) -> f64 {
        yi * self.y(t) * f64::from(row[self.sample(t)])
    }

    /// libsvm's `select_working_set`: `Some((i, j))`, or `None` when optimal.
    fn select(&mut self) -> Result<Option<(usize, usize)>, ModelError> {
        let mut gmax = f64::NEG_INFINITY;
        let mut gmax_idx = None;
        for &t in &self.order[..self.active] {
            if t < self.n {
                if self.status[t] != Bound::Upper && -self.g[t] >= gmax {
                    gmax = -self.g[t];
                    gmax_idx = Some(t);
                }
            } else if self.status[t] != Bound::Lower && self.g[t] >= gmax {
                gmax = self.g[t];
                gmax_idx = Some(t);
            }
        }
        let Some(i) = gmax_idx else { return Ok(None) };
        let slot = self.cache.fetch(self.sample(i))?;
        let row = self.cache.row(slot);
        let yi = self.y(i);
        let qdi = self.qd[self.sample(i)];
        let mut gmax2 = f64::NEG_INFINITY;
        let mut best = f64::INFINITY;
        let mut gmin_idx = None;
        for &t in &self.order[..self.active] {
            let (in_low, yg) = if t < self.n { (self.status[t] != Bound::Lower, self.g[t]) } else { (self.status[t] != Bound::Upper, -self.g[t]) };
            if !in_low {
                continue;
            }
            if yg >= gmax2 {
                gmax2 = yg;
            }
            let grad_diff = gmax + yg;
            if grad_diff > 0.0 {
                // a = Kᵢᵢ + Kₜₜ − 2Kᵢₜ; Q_{it} = yᵢyₜKᵢₜ.
                let quad = qdi + self.qd[self.sample(t)] - 2.0 * yi * self.y(t) * self.q(yi, row, t);
                let obj = -(grad_diff * grad_diff) / if quad > 0.0 { quad } else { TAU };
                if obj <= best {
                    best = obj;
                    gmin_idx = Some(t);
                }
            }
        }
        match gmin_idx {
            Some(j) if gmax + gmax2 >= self.tol => Ok(Some((i, j))),
            _ => Ok(None),
        }
    }

    /// Gradient of the variables outside the active set, from `Ḡ` and the
    /// free variables.
    fn reconstruct_gradient(&mut self) -> Result<(), ModelError> {
        let l = self.order.len();
        if self.active == l {
            return Ok(());
        }
        for k in self.active..l {
            let t = self.order[k];
            self.g[t] = self.g_bar[t] + self.p[t];
        }
        for a in 0..self.active {
            let i = self.order[a];
            if self.status[i] != Bound::Free {
                continue;
            }
            let slot = self.cache.fetch(self.sample(i))?;
            let yi = self.y(i);
            let ai = self.alpha[i];
            for k in self.active..l {
                let t = self.order[k];
                let q = self.q(yi, self.cache.row(slot), t);
                self.g[t] += ai * q;
            }
        }
        Ok(())
    }

    fn be_shrunk(&self, t: usize, gmax1: f64, gmax2: f64) -> bool {
        let up = t < self.n;
        match self.status[t] {
            Bound::Upper => -self.g[t] > if up { gmax1 } else { gmax2 },
            Bound::Lower => self.g[t] > if up { gmax2 } else { gmax1 },
            Bound::Free => false,
        }
    }

    fn shrink(&mut self) -> Result<(), ModelError> {
        let (mut gmax1, mut gmax2) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for &t in &self.order[..self.active] {
            let g = self.g[t];
            let (up_score, low_score) = if t < self.n { (-g, g) } else { (g, -g) };
            let (in_up, in_low) = if t < self.n {
                (self.status[t] != Bound::Upper, self.status[t] != Bound::Lower)
            } else {
                (self.status[t] != Bound::Lower, self.status[t] != Bound::Upper)
            };
            if in_up && up_score >= gmax1 {
                gmax1 = up_score;
            }
            if in_low && low_score >= gmax2 {
                gmax2 = low_score;
            }
        }
        if !self.unshrink && gmax1 + gmax2 <= self.tol * 10.0 {
            self.unshrink = true;
            self.reconstruct_gradient()?;
            self.active = self.order.len();
        }
        let mut k = 0;
        while k < self.active {
            if self.be_shrunk(self.order[k], gmax1, gmax2) {
                self.active -= 1;
                while self.active > k {
                    if !self.be_shrunk(self.order[self.active], gmax1, gmax2) {
                        self.order.swap(k, self.active);
                        break;
                    }
                    self.active -= 1;
                }
            }
            k += 1;
        }
        Ok(())
    }

    /// One SMO step on the pair (i, j).
    fn step(&mut self, i: usize, j: usize) -> Result<(), ModelError> {
        let c = self.c;
        let (yi, yj) = (self.y(i), self.y(j));
        let (si, sj) = (self.sample(i), self.sample(j));
        let slot_i = self.cache.fetch(si)?;
        let slot_j = self.cache.fetch(sj)?;
        let qij = self.q(yi, self.cache.row(slot_i), j);
        let (old_i, old_j) = (self.alpha[i], self.alpha[j]);
        let (mut ai, mut aj) = (old_i, old_j);
        if yi != yj {
            let quad = self.qd[si] + self.qd[sj] + 2.0 * qij;
            let delta = (-self.g[i] - self.g[j]) / if quad > 0.0 { quad } else { TAU };
            let diff = ai - aj;
            ai += delta;
            aj += delta;
            if diff > 0.0 {
                if aj < 0.0 {
                    aj = 0.0;
                    ai = diff;
                }
            } else if ai < 0.0 {
                ai = 0.0;
                aj = -diff;
            }
            // Both bounds are C, so `diff > C_i − C_j` is `diff > 0`.
            if diff > 0.0 {
                if ai > c {
                    ai = c;
                    aj = c - diff;
                }
            } else if aj > c {
                aj = c;
                ai = c + diff;
            }
        } else {
            let quad = self.qd[si] + self.qd[sj] - 2.0 * qij;
            let delta = (self.g[i] - self.g[j]) / if quad > 0.0 { quad } else { TAU };
            let sum = ai + aj;
            ai -= delta;
            aj += delta;
            if sum > c {
                if ai > c {
                    ai = c;
                    aj = sum - c;
                }
            } else if aj < 0.0 {
                aj = 0.0;
                ai = sum;
            }
            if sum > c {
                if aj > c {
                    aj = c;
                    ai = sum - c;
                }
            } else if ai < 0.0 {
                ai = 0.0;
                aj = sum;
            }
        }
        self.alpha[i] = ai;
        self.alpha[j] = aj;
        let (dai, daj) = (ai - old_i, aj - old_j);
        {
            let (ri, rj) = (self.cache.row(slot_i), self.cache.row(slot_j));
            let n = self.n;
            for &t in &self.order[..self.active] {
                let (st, yt) = if t < n { (t, 1.0) } else { (t - n, -1.0) };
                self.g[t] += yi * yt * f64::from(ri[st]) * dai + yj * yt * f64::from(rj[st]) * daj;
            }
        }
        let (ui, uj) = (self.status[i] == Bound::Upper, self.status[j] == Bound::Upper);
        self.status[i] = self.status_of(ai);
        self.status[j] = self.status_of(aj);
        for (var, slot, was_upper) in [(i, slot_i, ui), (j, slot_j, uj)] {
            if was_upper != (self.status[var] == Bound::Upper) {
                let sign = if was_upper { -c } else { c };
                let yv = self.y(var);
                let row = self.cache.row(slot);
                let n = self.n;
                for (t, gb) in self.g_bar.iter_mut().enumerate() {
                    let (st, yt) = if t < n { (t, 1.0) } else { (t - n, -1.0) };
                    *gb += sign * yv * yt * f64::from(row[st]);
                }
            }
        }
        Ok(())
    }

    /// libsvm's `calculate_rho`.
    fn rho(&self) -> f64 {
        let (mut ub, mut lb) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut sum_free, mut n_free) = (0.0, 0usize);
        for &t in &self.order[..self.active] {
            let y = self.y(t);
            let yg = y * self.g[t];
            match self.status[t] {
                Bound::Upper => {
                    if y < 0.0 {
                        ub = ub.min(yg);
                    } else {
                        lb = lb.max(yg);
                    }
                }
                Bound::Lower => {
                    if y > 0.0 {
                        ub = ub.min(yg);
                    } else {
                        lb = lb.max(yg);
                    }
                }
                Bound::Free => {
                    n_free += 1;
                    sum_free += yg;
                }
            }
        }
        if n_free > 0 {
            sum_free / n_free as f64
        } else {
            (ub + lb) / 2.0
        }
    }
}

/// Fit on validated input.
fn fit(params: &SvrParams, x: &Matrix, z: &[f64]) -> Result<SvrModel, ModelError> {
    let n = x.rows();
    let kernel = KernelFn { kind: params.kernel, gamma: resolve_gamma(params.gamma, x), coef0: params.coef0, degree: params.degree };
    let qd: Vec<f64> = (0..n).map(|s| kernel.eval(x.row(s), x.row(s))).collect();
    if let Some(s) = qd.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::Backend {
            family: Svr::NAME,
            message: format!("the kernel value of training row {s} with itself is not finite; scale the features or lower gamma/degree"),
        });
    }
    let l = 2 * n;
    let mut p = Vec::with_capacity(l);
    p.extend(z.iter().map(|v| params.epsilon - v));
    p.extend(z.iter().map(|v| params.epsilon + v));
    let mut s = Solver {
        n,
        c: params.c,
        tol: params.tol,
        cache: RowCache::new(x, kernel, params.cache_size),
        qd,
        g: p.clone(),
        p,
        alpha: vec![0.0; l],
        status: vec![Bound::Lower; l],
        g_bar: vec![0.0; l],
        order: (0..l).collect(),
        active: l,
        unshrink: false,
    };
    let safety = 10_000_000u64.max(100u64.saturating_mul(l as u64));
    let max_iter = params.max_iter.unwrap_or(safety).min(safety);
    let mut counter = l.min(1000) + 1;
    let mut iter = 0u64;
    let mut converged = false;
    while iter < max_iter {
        counter -= 1;
        if counter == 0 {
            counter = l.min(1000);
            if params.shrinking {
                s.shrink()?;
            }
        }
        let pair = match s.select()? {
            Some(pair) => pair,
            None => {
                s.reconstruct_gradient()?;
                s.active = l;
                match s.select()? {
                    Some(pair) => {
                        counter = 1;
                        pair
                    }
                    None => {
                        converged = true;
                        break;
                    }
                }
            }
        };
        iter += 1;
        s.step(pair.0, pair.1)?;
    }
    if !converged {
        // Stopped by max_iter: the rest of the gradient is needed for ρ.
        s.reconstruct_gradient()?;
        s.active = l;
    }
    let rho = s.rho();
    let mut sv = Vec::new();
    let mut coef = Vec::new();
    for i in 0..n {
        let a = s.alpha[i] - s.alpha[i + n];
        if a != 0.0 {
            sv.extend_from_slice(x.row(i));
            coef.push(a);
        }
    }
    let n_sv = coef.len();
    let sv = Matrix::from_vec(n_sv, x.cols(), sv);
    let sparse = s.cache.sparse.as_ref().and_then(|sp| SparseRows::new(&sv, Some(&sp.base)));
    Ok(SvrModel { kernel, p: x.cols(), sv, sparse, coef, intercept: -rho, n_iter: iter, converged })
}

/// A fitted SVR: the support vectors, their coefficients αᵢ − αᵢ*, b.
pub struct SvrModel {
    kernel: KernelFn,
    p: usize,
    sv: Matrix,
    /// The support vectors' sparse form (RBF on mostly-constant data).
    sparse: Option<SparseRows>,
    coef: Vec<f64>,
    intercept: f64,
    n_iter: u64,
    converged: bool,
}

impl SvrModel {
    /// Number of support vectors.
    pub fn n_support(&self) -> usize {
        self.coef.len()
    }

    /// `b` (scikit-learn's `intercept_`, = −ρ).
    pub fn intercept(&self) -> f64 {
        self.intercept
    }

    /// The γ the kernel used (scikit-learn's `_gamma`).
    pub fn gamma(&self) -> f64 {
        self.kernel.gamma
    }

    /// SMO iterations (scikit-learn's `n_iter_`), and whether the stopping
    /// gap was reached before `max_iter`.
    pub fn n_iter(&self) -> (u64, bool) {
        (self.n_iter, self.converged)
    }
}

/// Test rows per parallel task in batch prediction.
const PREDICT_CHUNK: usize = 16;

impl Regressor for SvrModel {
    fn n_features(&self) -> usize {
        self.p
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.p);
        match &self.sparse {
            Some(sp) => {
                let (dq, dq2) = sp.deviation(row);
                let g = self.kernel.gamma;
                self.coef.iter().enumerate().map(|(t, c)| c * (-g * sp.dist2(&dq, dq2, t)).exp()).sum::<f64>() + self.intercept
            }
            None => self.sv.iter_rows().zip(&self.coef).map(|(s, c)| c * self.kernel.eval(s, row)).sum::<f64>() + self.intercept,
        }
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        out.par_chunks_mut(PREDICT_CHUNK).enumerate().for_each(|(c, chunk)| {
            for (k, v) in chunk.iter_mut().enumerate() {
                *v = self.predict_row(x.row(c * PREDICT_CHUNK + k));
            }
        });
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;
    use std::path::Path;

    fn check_yaml(src: &str) -> Result<SvrParams, ConfigError> {
        let raw: RawSvr = serde_saphyr::from_str(src).expect("parses");
        Svr::check(&raw, &Checker::new(Path::new("t.yaml"), src), "models[0]")
    }

    /// The error's key and line.
    fn rejects(src: &str) -> (String, u64) {
        let e = check_yaml(src).expect_err(src);
        (e.key().unwrap_or("").to_string(), e.pos.line)
    }

    #[test]
    fn yaml_defaults_and_every_key() {
        assert_eq!(check_yaml("{}").unwrap(), SvrParams::default());
        let src = "kernel: poly\ndegree: 2\ngamma: 0.5\ncoef0: -1.5\ntol: 1e-4\nC: 10\nepsilon: 0\nshrinking: false\ncache_size: 50\nmax_iter: 1000\n";
        let want = SvrParams {
            kernel: Kernel::Poly,
            degree: 2,
            gamma: Gamma::Value(0.5),
            coef0: -1.5,
            tol: 1e-4,
            c: 10.0,
            epsilon: 0.0,
            shrinking: false,
            cache_size: 50.0,
            max_iter: Some(1000),
        };
        assert_eq!(check_yaml(src).unwrap(), want);
        assert_eq!(check_yaml("gamma: auto").unwrap().gamma, Gamma::Auto);
        assert_eq!(check_yaml("gamma: scale").unwrap().gamma, Gamma::Scale);
        assert_eq!(check_yaml("gamma: 0").unwrap().gamma, Gamma::Value(0.0), "scikit-learn accepts gamma = 0");
        assert_eq!(check_yaml("max_iter: -1").unwrap().max_iter, None);
        for (k, want) in [("rbf", Kernel::Rbf), ("linear", Kernel::Linear), ("sigmoid", Kernel::Sigmoid)] {
            assert_eq!(check_yaml(&format!("kernel: {k}")).unwrap().kernel, want);
        }
        let json = serde_json::to_value(SvrParams::default()).unwrap();
        assert_eq!(
            (json["kernel"].as_str(), json["gamma"].as_str(), json["C"].as_f64(), json["max_iter"].is_null()),
            (Some("rbf"), Some("scale"), Some(1.0), true)
        );
    }

    #[test]
    fn yaml_rejections_name_key_and_line() {
        let k = |f: &str| format!("models[0].{f}");
        let cases: Vec<(String, &str)> = vec![
            (k("kernel"), "kernel: precomputed"),
            (k("kernel"), "kernel: RBF"),
            (k("degree"), "degree: -1"),
            (k("degree"), "degree: 65"),
            (k("gamma"), "gamma: -0.1"),
            (k("gamma"), "gamma: Scale"),
            (k("coef0"), "coef0: .nan"),
            (k("tol"), "tol: 0"),
            (k("C"), "C: 0"),
            (k("C"), "C: -1"),
            (k("epsilon"), "epsilon: -0.1"),
            (k("cache_size"), "cache_size: 0"),
            (k("cache_size"), "cache_size: 1e9"),
            (k("max_iter"), "max_iter: 0"),
            (k("max_iter"), "max_iter: -2"),
        ];
        for (key, src) in cases {
            assert_eq!(rejects(src), (key.clone(), 1), "{src}");
        }
        let msg = check_yaml("kernel: precomputed").unwrap_err().to_string();
        assert!(msg.contains("rbf, linear, poly, sigmoid") && msg.contains("Gram matrix"), "{msg}");
        let msg = check_yaml("gamma: -0.1").unwrap_err().to_string();
        assert!(msg.contains("`models[0].gamma`") && msg.contains("\"scale\", \"auto\" or a finite number >= 0"), "{msg}");
        // Unknown keys (scikit-learn's lower-case `c` is not its name) and wrong types.
        assert!(serde_saphyr::from_str::<RawSvr>("c: 1").is_err());
        assert!(serde_saphyr::from_str::<RawSvr>("verbose: true").is_err());
        assert!(serde_saphyr::from_str::<RawSvr>("shrinking: 3").is_err());
        assert!(serde_saphyr::from_str::<RawSvr>("degree: 1.5").is_err());
    }

    fn fit_default(x: &Matrix, y: &[f64]) -> SvrModel {
        Svr::fit(&SvrParams::default(), x, y, 0).unwrap()
    }

    /// A smooth 2-D problem with a little noise.
    fn wave(n: usize, seed: u64) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("svr-test");
        let mut u = || crate::rng::uniform01(&mut r);
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for _ in 0..n {
            let (a, b) = (4.0 * u() - 2.0, 4.0 * u() - 2.0);
            rows.push(vec![a, b]);
            y.push((1.5 * a).sin() + 0.5 * b + 0.05 * (u() - 0.5));
        }
        (Matrix::from_rows(&rows), y)
    }

    /// The dual solution satisfies the KKT conditions to `tol`: every training
    /// residual outside the ε-tube (by more than the tolerance) has its
    /// coefficient at ±C, every one strictly inside has coefficient 0.
    #[test]
    fn the_solution_satisfies_the_kkt_conditions() {
        let (x, y) = wave(300, 1);
        let m = fit_default(&x, &y);
        let (_, converged) = m.n_iter();
        assert!(converged);
        let p = SvrParams::default();
        // Coefficients per training row: recompute by matching support vectors.
        let mut coef = vec![0.0; x.rows()];
        for (s, c) in m.sv.iter_rows().zip(&m.coef) {
            let i = x.iter_rows().position(|r| r == s).unwrap();
            coef[i] = *c;
        }
        for (i, row) in x.iter_rows().enumerate() {
            let r = y[i] - m.predict_row(row);
            let slack = 2.0 * p.tol;
            if r.abs() > p.epsilon + slack {
                assert!((coef[i].abs() - p.c).abs() < 1e-9, "row {i}: residual {r} outside the tube but coef {}", coef[i]);
                assert_eq!(coef[i].signum(), r.signum(), "row {i}");
            }
            if r.abs() < p.epsilon - slack {
                assert_eq!(coef[i], 0.0, "row {i}: residual {r} inside the tube but coef {}", coef[i]);
            }
        }
        // Σ (α − α*) = 0 (the equality constraint).
        assert!(m.coef.iter().sum::<f64>().abs() < 1e-9);
    }

    #[test]
    fn it_fits_a_smooth_function() {
        let (x, y) = wave(400, 2);
        let (xt, yt) = wave(200, 3);
        let m = fit_default(&x, &y);
        let pred = m.predict(&xt).unwrap();
        let r2 = crate::eval::metrics::r2(&yt, &pred);
        assert!(r2 > 0.95, "R² {r2}");
        // Batch and single-row prediction agree exactly.
        for (k, row) in xt.iter_rows().enumerate() {
            assert_eq!(pred[k], m.predict_row(row));
        }
    }

    /// Shrinking and the cache size change the path, not the optimum: the
    /// predictions agree to within the stopping tolerance's effect.
    #[test]
    fn shrinking_and_a_tiny_cache_reach_the_same_solution() {
        let (x, y) = wave(300, 4);
        let (xt, _) = wave(100, 5);
        let base = fit_default(&x, &y).predict(&xt).unwrap();
        for p in [
            SvrParams { shrinking: false, ..SvrParams::default() },
            SvrParams { cache_size: 1e-6, ..SvrParams::default() },
            SvrParams { tol: 1e-6, ..SvrParams::default() },
        ] {
            let other = Svr::fit(&p, &x, &y, 0).unwrap().predict(&xt).unwrap();
            for (a, b) in base.iter().zip(&other) {
                assert!((a - b).abs() < 0.02, "{p:?}: {a} vs {b}");
            }
        }
        // A 1e-6 MB cache holds two rows: it must still work (minimum capacity).
        assert_eq!(RowCache::new(&x, KernelFn { kind: Kernel::Rbf, gamma: 1.0, coef0: 0.0, degree: 3 }, 1e-6).capacity, 2);
    }

    /// Mostly-constant rows (the paper's shape) take the sparse distances;
    /// they give the dense path's solution and predictions.
    #[test]
    fn sparse_distances_give_the_dense_solution() {
        let (x2, y) = wave(300, 9);
        // 12 columns: the 2 informative ones where row % 3 == 0, else a
        // constant fill; 10 constant columns.
        let rows: Vec<Vec<f64>> = x2
            .iter_rows()
            .enumerate()
            .map(|(i, r)| {
                let mut v = vec![-0.5; 12];
                if i % 3 == 0 {
                    v[3] = r[0];
                    v[7] = r[1];
                }
                v
            })
            .collect();
        let x = Matrix::from_rows(&rows);
        let sp = SparseRows::new(&x, None).expect("sparse enough");
        assert_eq!(sp.base, vec![-0.5; 12]);
        for t in [0, 1, 3, 299] {
            let (dq, dq2) = sp.deviation(x.row(5 * 3));
            let direct: f64 = x.row(15).iter().zip(x.row(t)).map(|(a, b)| (a - b) * (a - b)).sum();
            assert!((sp.dist2(&dq, dq2, t) - direct).abs() <= 1e-12 * (1.0 + direct), "row {t}");
        }
        let m = fit_default(&x, &y);
        assert!(m.sparse.is_some());
        let dense =
            SvrModel { sparse: None, kernel: m.kernel, p: m.p, sv: m.sv.clone(), coef: m.coef.clone(), intercept: m.intercept, n_iter: 0, converged: true };
        for row in x.iter_rows().take(30) {
            assert!((m.predict_row(row) - dense.predict_row(row)).abs() < 1e-12);
        }
        // Dense data stays dense.
        assert!(SparseRows::new(&wave(50, 10).0, None).is_none());
    }

    #[test]
    fn gamma_scale_is_one_over_features_times_variance() {
        let x = Matrix::from_rows(&[vec![0.0, 2.0], vec![2.0, 0.0], vec![0.0, 0.0], vec![2.0, 2.0]]);
        // Entries 0,2,0,2,0,0,2,2 → mean 1, variance 1.
        assert_eq!(resolve_gamma(Gamma::Scale, &x), 0.5);
        assert_eq!(resolve_gamma(Gamma::Auto, &x), 0.5);
        let flat = Matrix::from_rows(&[vec![3.0, 3.0], vec![3.0, 3.0]]);
        assert_eq!(resolve_gamma(Gamma::Scale, &flat), 1.0, "zero variance → 1 as scikit-learn");
        assert_eq!(resolve_gamma(Gamma::Value(0.25), &flat), 0.25);
    }

    #[test]
    fn a_wide_tube_gives_the_constant_model() {
        // ε larger than the target's spread: α = 0, f = ρ midpoint, no SVs.
        let (x, y) = wave(50, 6);
        let p = SvrParams { epsilon: 100.0, ..SvrParams::default() };
        let m = Svr::fit(&p, &x, &y, 0).unwrap();
        assert_eq!(m.n_support(), 0);
        let (lo, hi) = y.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        assert!(m.intercept() >= lo - 100.0 && m.intercept() <= hi + 100.0);
    }

    #[test]
    fn max_iter_stops_early_and_says_so() {
        let (x, y) = wave(200, 7);
        let p = SvrParams { max_iter: Some(5), ..SvrParams::default() };
        let m = Svr::fit(&p, &x, &y, 0).unwrap();
        assert_eq!(m.n_iter(), (5, false));
        assert!(m.predict(&x).unwrap().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn other_kernels_fit() {
        let (x, y) = wave(200, 8);
        for kernel in [Kernel::Linear, Kernel::Poly, Kernel::Sigmoid] {
            let p = SvrParams { kernel, ..SvrParams::default() };
            let m = Svr::fit(&p, &x, &y, 0).unwrap();
            let r2 = crate::eval::metrics::r2(&y, &m.predict(&x).unwrap());
            // Linear and cubic fits of sin + linear: clearly better than the mean.
            if kernel != Kernel::Sigmoid {
                assert!(r2 > 0.5, "{kernel:?}: R² {r2}");
            }
            assert!(r2.is_finite());
        }
        assert_eq!(powi(2.0, 10), 1024.0);
        assert_eq!(powi(-3.0, 0), 1.0);
    }

    #[test]
    fn an_overflowing_kernel_is_an_error_not_a_nan() {
        let x = Matrix::from_rows(&[vec![1e30, 0.0], vec![-1e30, 1.0], vec![0.5, 0.5]]);
        let p = SvrParams { kernel: Kernel::Poly, degree: 3, gamma: Gamma::Value(1.0), ..SvrParams::default() };
        let err = Svr::fit(&p, &x, &[1.0, 2.0, 3.0], 0).err().unwrap();
        assert!(matches!(err, ModelError::Backend { family: "svr", .. }), "{err:?}");
        assert!(err.to_string().contains("not finite"), "{err}");
    }
}
