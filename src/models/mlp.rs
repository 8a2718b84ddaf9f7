//! Multi-layer perceptron regression, as scikit-learn's `MLPRegressor`
//! (1.9.1, `solver='adam'` or `'sgd'`, squared-error loss, identity output).
//!
//! Owns: the network (Glorot-uniform initialisation of weights *and* biases),
//! mini-batch back-propagation of `½·mean((ŷ − y)²) + ½·alpha·Σ‖W‖² / n_batch`,
//! scikit-learn's Adam (bias correction folded into the step size) and SGD
//! (momentum, Nesterov, `constant` / `invscaling` / `adaptive` schedules), its
//! stopping rule (training loss, or R² on a held-out fraction with
//! `early_stopping`), and prediction. Targets are not scaled, as in scikit-learn.
//!
//! Must not: scale the inputs (that is `protocol`'s job), draw randomness from
//! anywhere but the `seed` handed to [`Family::fit`] (`SeedTree::new(seed)`
//! streams `init`, `shuffle` and `validation`), or let the number of rayon
//! threads change a single bit of the result.
//!
//! # Why hand-written
//!
//! No Rust crate trains with scikit-learn's semantics (checked 2026-12):
//! linfa and smartcore have no MLP; sklears-neural 0.1–0.2 has an
//! `MLPRegressor`, but it stops at the first epoch whose loss changes by less
//! than `tol` (no `n_iter_no_change` counter) and brings its own ndarray/scirs2
//! stack; candle-nn's `AdamW` steps by `m̂/(√v̂ + ε)` with decoupled weight decay
//! (scikit-learn adds ε to the uncorrected `√v` and puts the L2 term in the
//! gradient), and like burn and dfdx it is a general framework that leaves
//! initialisation, batching, the loss scaling and the stopping rule to the
//! caller, in f32 by default. Those parts are most of the work, so this file
//! writes all of it, on `matrixmultiply::dgemm` for the dense products. The tests
//! replay seven scikit-learn 1.9.1 runs from their initial weights and agree to
//! ~1e-13 in every weight, loss and prediction.
//!
//! # Semantics (checked against `sklearn/neural_network/_multilayer_perceptron.py`,
//! `_base.py` and `_stochastic_optimizers.py`)
//!
//! * Layer `l` maps `fan_in → fan_out`; its weights and biases are drawn
//!   `U(−b, b)` with `b = √(6/(fan_in+fan_out))` (`√(2/…)` for `logistic`),
//!   weights first, layer by layer.
//! * `batch_size: auto` = `min(200, n)`; a fixed size is clipped to `[1, n]`.
//!   With `shuffle` the row order is re-shuffled every epoch.
//! * Per batch of `m` rows: loss = `½·Σ(ŷ−y)²/m + ½·alpha·Σ‖W‖²/m` (weights
//!   before the update); gradients `(aᵀδ + alpha·W)/m` and `Σδ/m`.
//! * Adam: `lr_t = lr·√(1−β₂ᵗ)/(1−β₁ᵗ)`, `θ −= lr_t·m/(√v + ε)`.
//! * Epoch loss = `Σ batch_loss·m / n`. After each epoch: if loss > best − tol
//!   the counter goes up, else it resets; best = min(best, loss); when the
//!   counter exceeds `n_iter_no_change` training stops (SGD `adaptive` instead
//!   divides the rate by 5 and resets the counter, until the rate is ≤ 1e-6).
//!   With `early_stopping`, a `validation_fraction` of the rows (⌈f·n⌉) is held
//!   out, the counter follows its R² (`score < best + tol`), and the weights of
//!   the best-scoring epoch are restored at the end.
//!
//! # Speed
//!
//! The paper's feature rows are ~93 % "marker absent" (one constant per column
//! after standardisation). At fit time each column's majority value becomes a
//! *baseline*; when at most [`SPARSE_MAX_DENSITY`] of the entries differ from
//! it, the first layer works on the differences only (`x·W = baseline·W +
//! (x − baseline)·W`, the second term sparse), forward and backward; other layers
//! and dense data use `dgemm`. Each batch is split into two fixed halves
//! computed in parallel and summed in a fixed order, so 1 or 2 threads give
//! identical bits.
//!
//! Measured on this machine (2 cores shared with other builds, load average
//! 7–9 throughout; release build), the paper protocol on
//! the pre-calibration paper-size dataset (`vfmbench simulate paper --out
//! data/paper.csv` at the time; 8,778 × 108 training rows, standardised, target
//! `x_m`, seed 0, 200 epochs on both sides), medians of 5 interleaved runs:
//!
//! | | vfmbench | scikit-learn 1.9.1, 1 BLAS thread | scikit-learn, default BLAS threads |
//! |---|---|---|---|
//! | fit | 2.1 s (1 thread 2.2 s) | 12.3 s | 141 s under this load (15.7 s at load 1.7) |
//! | predict 2,925 rows | 1.1 ms | 3.7 ms | 2.2 ms (1.6 ms at load 1.7) |
//! | predict one row | 0.36 µs | 0.20 ms | 0.20 ms |
//!
//! Same split, seeds 0–4 on each side, test R² / MAE (mean ± sd) and epochs run:
//!
//! | target | vfmbench R² | scikit-learn R² | vfmbench MAE | scikit-learn MAE | epochs (vfmbench; scikit-learn) |
//! |---|---|---|---|---|---|
//! | x | 0.9601 ± 0.0016 | 0.9596 ± 0.0014 | 0.259 m | 0.265 m | 197–200; 175–200 |
//! | y | 0.9779 ± 0.0008 | 0.9778 ± 0.0007 | 0.294 m | 0.298 m | 193–200; 189–200 |
//! | z | 0.9044 ± 0.0043 | 0.8986 ± 0.0054 | 0.091 m | 0.093 m | 61–100; 51–83 |
//! | yaw | 0.7435 ± 0.0034 | 0.7444 ± 0.0065 | 27.6° | 27.4° | 200; 200 |
//!
//! # Deviations from scikit-learn
//!
//! * Random draws come from `crate::rng` (ChaCha8), not numpy's Mersenne
//!   Twister: same distributions and order of use, different numbers, so runs
//!   agree in distribution (R² and MAE within the spread over seeds), and bit
//!   for bit only from shared initial weights without shuffling (the tests).
//! * Summation order differs from OpenBLAS (and the sparse first layer sums
//!   `baseline·W + (x − baseline)·W`): ~1e-13 relative after a few epochs.
//! * A non-finite epoch loss ends the fit with an error at once; scikit-learn
//!   runs on to `max_iter` and then raises on non-finite weights.
//! * At least 2 training rows (scikit-learn accepts 1); one target column.
//! * Not implemented: `solver='lbfgs'`, `loss='poisson'`,
//!   `n_iter_no_change=np.inf` (use a count ≥ `max_iter`), `warm_start`,
//!   `partial_fit`, sample weights. Layer widths, depth and network size are
//!   bounded ([`MAX_LAYER_WIDTH`], [`MAX_HIDDEN_LAYERS`], [`MAX_PARAMETERS`]).

use std::cell::RefCell;

use rayon::prelude::*;
use serde::{Deserialize, Serialize, Serializer};

use super::{check_fit_input, Family, ModelError, Regressor};
use crate::check::{pos_of, Bound, Checker, Interval, Sp};
use crate::check::{ConfigError, Pos};
use crate::matrix::Matrix;
use crate::rng::{self, SeedTree, StreamRng};

// ---------------------------------------------------------------------------
// Hyper-parameters
// ---------------------------------------------------------------------------

/// Hidden-layer activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `f(z) = z`.
    Identity,
    /// `f(z) = 1/(1 + e^(−z))`.
    Logistic,
    /// `f(z) = tanh z`.
    Tanh,
    /// `f(z) = max(0, z)` (scikit-learn default `activation='relu'`).
    Relu,
}

/// Weight optimiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// scikit-learn default `solver='adam'`.
    Adam,
    /// Stochastic gradient descent with momentum.
    Sgd,
}

/// SGD learning-rate schedule (ignored by Adam, as in scikit-learn).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LearningRate {
    /// scikit-learn default `learning_rate='constant'`.
    Constant,
    /// `lr = learning_rate_init / (t + 1)^power_t`, `t` = samples seen, set after each epoch.
    Invscaling,
    /// Divide by 5 whenever the stopping counter runs out; stop once ≤ 1e-6.
    Adaptive,
}

/// Mini-batch size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchSize {
    /// scikit-learn default `batch_size='auto'`: `min(200, n_samples)`.
    Auto,
    /// A fixed size, clipped to `[1, n_samples]`.
    Rows(usize),
}

impl Serialize for BatchSize {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            BatchSize::Auto => s.serialize_str("auto"),
            BatchSize::Rows(n) => s.serialize_u64(*n as u64),
        }
    }
}

/// Checked hyper-parameters; `Default` is scikit-learn 1.9.1's `MLPRegressor()`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MlpParams {
    /// scikit-learn `hidden_layer_sizes=(100,)`. May be empty (a linear model).
    pub hidden_layer_sizes: Vec<usize>,
    /// scikit-learn `activation='relu'`.
    pub activation: Activation,
    /// scikit-learn `solver='adam'` (`lbfgs` is not implemented).
    pub solver: Solver,
    /// scikit-learn `alpha=0.0001` (L2 strength).
    pub alpha: f64,
    /// scikit-learn `batch_size='auto'`.
    pub batch_size: BatchSize,
    /// scikit-learn `learning_rate='constant'` (SGD only).
    pub learning_rate: LearningRate,
    /// scikit-learn `learning_rate_init=0.001`.
    pub learning_rate_init: f64,
    /// scikit-learn `power_t=0.5` (SGD `invscaling` only).
    pub power_t: f64,
    /// scikit-learn `max_iter=200` (epochs).
    pub max_iter: usize,
    /// scikit-learn `shuffle=True`.
    pub shuffle: bool,
    /// scikit-learn `tol=1e-4`.
    pub tol: f64,
    /// scikit-learn `momentum=0.9` (SGD only).
    pub momentum: f64,
    /// scikit-learn `nesterovs_momentum=True` (SGD only).
    pub nesterovs_momentum: bool,
    /// scikit-learn `early_stopping=False`.
    pub early_stopping: bool,
    /// scikit-learn `validation_fraction=0.1` (with `early_stopping` only).
    pub validation_fraction: f64,
    /// scikit-learn `beta_1=0.9` (Adam only).
    pub beta_1: f64,
    /// scikit-learn `beta_2=0.999` (Adam only).
    pub beta_2: f64,
    /// scikit-learn `epsilon=1e-8` (Adam only).
    pub epsilon: f64,
    /// scikit-learn `n_iter_no_change=10`.
    pub n_iter_no_change: usize,
}

impl Default for MlpParams {
    fn default() -> Self {
        MlpParams {
            hidden_layer_sizes: vec![100],
            activation: Activation::Relu,
            solver: Solver::Adam,
            alpha: 1e-4,
            batch_size: BatchSize::Auto,
            learning_rate: LearningRate::Constant,
            learning_rate_init: 1e-3,
            power_t: 0.5,
            max_iter: 200,
            shuffle: true,
            tol: 1e-4,
            momentum: 0.9,
            nesterovs_momentum: true,
            early_stopping: false,
            validation_fraction: 0.1,
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
            n_iter_no_change: 10,
        }
    }
}

/// `hidden_layer_sizes:` as written: one size or a list.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum RawLayers {
    One(i64),
    List(Vec<i64>),
}

/// `batch_size:` as written: a number or `auto`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum RawBatchSize {
    Rows(i64),
    Name(String),
}

/// `models: - model: mlp` keys, with scikit-learn's names (`random_state` comes
/// from the experiment seed; `verbose`, `warm_start`, `max_fun` and `loss` do
/// not apply).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMlp {
    pub hidden_layer_sizes: Option<Sp<RawLayers>>,
    pub activation: Option<Sp<String>>,
    pub solver: Option<Sp<String>>,
    pub alpha: Option<Sp<f64>>,
    pub batch_size: Option<Sp<RawBatchSize>>,
    pub learning_rate: Option<Sp<String>>,
    pub learning_rate_init: Option<Sp<f64>>,
    pub power_t: Option<Sp<f64>>,
    pub max_iter: Option<Sp<i64>>,
    pub shuffle: Option<Sp<bool>>,
    pub tol: Option<Sp<f64>>,
    pub momentum: Option<Sp<f64>>,
    pub nesterovs_momentum: Option<Sp<bool>>,
    pub early_stopping: Option<Sp<bool>>,
    pub validation_fraction: Option<Sp<f64>>,
    pub beta_1: Option<Sp<f64>>,
    pub beta_2: Option<Sp<f64>>,
    pub epsilon: Option<Sp<f64>>,
    pub n_iter_no_change: Option<Sp<i64>>,
}

/// Largest accepted hidden-layer width (a guard against typos that would
/// exhaust memory; scikit-learn has no bound).
pub const MAX_LAYER_WIDTH: usize = 65_536;
/// Largest accepted number of hidden layers.
pub const MAX_HIDDEN_LAYERS: usize = 64;
/// Largest accepted `max_iter`.
pub const MAX_EPOCHS: usize = 1_000_000;
/// Largest network (weights and biases) a fit will allocate; each parameter
/// takes ~7 doubles of training state.
pub const MAX_PARAMETERS: usize = 20_000_000;
/// Largest `batch rows × hidden units` a fit will allocate (activations and
/// deltas, twice).
pub const MAX_ACTIVATIONS: usize = 20_000_000;

/// `[0, 1)`, scikit-learn's range for `beta_1`, `beta_2` and `validation_fraction`.
const UNIT_HALF_OPEN: Interval = Interval::new(Bound::Incl(0.0), Bound::Excl(1.0));

/// The MLP family.
pub struct Mlp;

impl Family for Mlp {
    const NAME: &'static str = "mlp";
    const LABEL: &'static str = "MLP";
    type Raw = RawMlp;
    type Params = MlpParams;
    type Model = MlpModel;

    fn check(raw: &RawMlp, ck: &Checker, key: &str) -> Result<MlpParams, ConfigError> {
        let d = MlpParams::default();
        let k = |f: &str| format!("{key}.{f}");
        let hidden_layer_sizes = match raw.hidden_layer_sizes.as_ref() {
            None => d.hidden_layer_sizes.clone(),
            Some(s) => {
                let list: Vec<i64> = match &s.value {
                    RawLayers::One(n) => vec![*n],
                    RawLayers::List(v) => v.clone(),
                };
                if list.len() > MAX_HIDDEN_LAYERS {
                    return Err(ck.invalid(&k("hidden_layer_sizes"), pos_of(s), format!("{list:?}"), format!("must list at most {MAX_HIDDEN_LAYERS} layers")));
                }
                let mut sizes = Vec::with_capacity(list.len());
                for (i, &n) in list.iter().enumerate() {
                    if n < 1 || n as u64 > MAX_LAYER_WIDTH as u64 {
                        return Err(ck.invalid(
                            &format!("{}[{i}]", k("hidden_layer_sizes")),
                            pos_of(s),
                            format!("{list:?}"),
                            format!("each layer size must be an integer in [1, {MAX_LAYER_WIDTH}]"),
                        ));
                    }
                    sizes.push(n as usize);
                }
                let between: usize = sizes.windows(2).map(|w| w[0] * w[1]).sum();
                if between > MAX_PARAMETERS {
                    let allowed = format!("must give at most {MAX_PARAMETERS} weights between hidden layers (these give {between})");
                    return Err(ck.invalid(&k("hidden_layer_sizes"), pos_of(s), format!("{list:?}"), allowed));
                }
                sizes
            }
        };
        let activation = match ck.choice(&k("activation"), &raw.activation, "relu", &["identity", "logistic", "tanh", "relu"])? {
            "identity" => Activation::Identity,
            "logistic" => Activation::Logistic,
            "tanh" => Activation::Tanh,
            _ => Activation::Relu,
        };
        let solver = match raw.solver.as_ref() {
            None => d.solver,
            Some(s) if s.value == "adam" => Solver::Adam,
            Some(s) if s.value == "sgd" => Solver::Sgd,
            Some(s) => {
                let why = if s.value == "lbfgs" { " (lbfgs is not implemented in vfmbench)" } else { "" };
                return Err(ck.invalid(&k("solver"), pos_of(s), format!("{:?}", s.value), format!("must be one of: adam, sgd{why}")));
            }
        };
        let alpha = ck.f64_in(&k("alpha"), &raw.alpha, d.alpha, Interval::NON_NEGATIVE)?;
        let batch_size = match raw.batch_size.as_ref() {
            None => d.batch_size,
            Some(s) => match &s.value {
                RawBatchSize::Name(n) if n == "auto" => BatchSize::Auto,
                RawBatchSize::Rows(n) if *n >= 1 => BatchSize::Rows(usize::try_from(*n).unwrap_or(usize::MAX)),
                RawBatchSize::Rows(n) => return Err(ck.invalid(&k("batch_size"), pos_of(s), n, "must be \"auto\" or an integer >= 1")),
                RawBatchSize::Name(n) => return Err(ck.invalid(&k("batch_size"), pos_of(s), format!("{n:?}"), "must be \"auto\" or an integer >= 1")),
            },
        };
        let learning_rate = match ck.choice(&k("learning_rate"), &raw.learning_rate, "constant", &["constant", "invscaling", "adaptive"])? {
            "invscaling" => LearningRate::Invscaling,
            "adaptive" => LearningRate::Adaptive,
            _ => LearningRate::Constant,
        };
        let learning_rate_init = ck.f64_in(&k("learning_rate_init"), &raw.learning_rate_init, d.learning_rate_init, Interval::POSITIVE)?;
        let power_t = ck.f64_in(&k("power_t"), &raw.power_t, d.power_t, Interval::NON_NEGATIVE)?;
        let max_iter = ck.count_in(&k("max_iter"), &raw.max_iter, d.max_iter, 1, MAX_EPOCHS)?;
        let shuffle = ck.bool_or(&raw.shuffle, d.shuffle);
        let tol = ck.f64_in(&k("tol"), &raw.tol, d.tol, Interval::NON_NEGATIVE)?;
        let momentum = ck.f64_in(&k("momentum"), &raw.momentum, d.momentum, Interval::closed(0.0, 1.0))?;
        let nesterovs_momentum = ck.bool_or(&raw.nesterovs_momentum, d.nesterovs_momentum);
        let early_stopping = ck.bool_or(&raw.early_stopping, d.early_stopping);
        let validation_fraction = ck.f64_in(&k("validation_fraction"), &raw.validation_fraction, d.validation_fraction, UNIT_HALF_OPEN)?;
        if early_stopping && validation_fraction == 0.0 {
            let p = raw.validation_fraction.as_ref().map_or(Pos::UNKNOWN, pos_of);
            return Err(ck.invalid(&k("validation_fraction"), p, 0, "must be in (0, 1) with early_stopping: true (the validation set would be empty)"));
        }
        let beta_1 = ck.f64_in(&k("beta_1"), &raw.beta_1, d.beta_1, UNIT_HALF_OPEN)?;
        let beta_2 = ck.f64_in(&k("beta_2"), &raw.beta_2, d.beta_2, UNIT_HALF_OPEN)?;
        let epsilon = ck.f64_in(&k("epsilon"), &raw.epsilon, d.epsilon, Interval::POSITIVE)?;
        let n_iter_no_change = ck.count_in(&k("n_iter_no_change"), &raw.n_iter_no_change, d.n_iter_no_change, 1, usize::MAX)?;
        Ok(MlpParams {
            hidden_layer_sizes,
            activation,
            solver,
            alpha,
            batch_size,
            learning_rate,
            learning_rate_init,
            power_t,
            max_iter,
            shuffle,
            tol,
            momentum,
            nesterovs_momentum,
            early_stopping,
            validation_fraction,
            beta_1,
            beta_2,
            epsilon,
            n_iter_no_change,
        })
    }

    fn fit(params: &MlpParams, x: &Matrix, y: &[f64], seed: u64) -> Result<MlpModel, ModelError> {
        check_fit_input(Self::NAME, x, y, Self::min_rows(params).0)?;
        let seeds = SeedTree::new(seed);
        let mut units = Vec::with_capacity(params.hidden_layer_sizes.len() + 2);
        units.push(x.cols());
        units.extend_from_slice(&params.hidden_layer_sizes);
        units.push(1);
        let n_par: usize = units.windows(2).map(|w| (w[0] + 1) * w[1]).sum();
        if n_par > MAX_PARAMETERS {
            let message = format!("the network is too large: {n_par} parameters (at most {MAX_PARAMETERS}); use fewer hidden units");
            return Err(ModelError::Backend { family: Self::NAME, message });
        }
        let net = Net::glorot(&units, params.activation, &mut seeds.stream("init"));
        train(params, x, y, net, FirstLayer::Auto, &mut seeds.stream("shuffle"), &mut seeds.stream("validation"))
    }
}

// ---------------------------------------------------------------------------
// The network
// ---------------------------------------------------------------------------

/// Layer widths and every parameter in one flat vector: all weight matrices
/// (layer by layer, each `fan_in × fan_out` row-major, as scikit-learn's
/// `coefs_`), then all bias vectors (`intercepts_`).
#[derive(Debug, Clone, PartialEq)]
struct Net {
    units: Vec<usize>,
    w_off: Vec<usize>,
    b_off: Vec<usize>,
    n_weights: usize,
    theta: Vec<f64>,
}

impl Net {
    fn zeros(units: &[usize]) -> Net {
        let layers = units.len() - 1;
        let mut w_off = Vec::with_capacity(layers);
        let mut at = 0;
        for l in 0..layers {
            w_off.push(at);
            at += units[l] * units[l + 1];
        }
        let n_weights = at;
        let mut b_off = Vec::with_capacity(layers);
        for &u in &units[1..] {
            b_off.push(at);
            at += u;
        }
        Net { units: units.to_vec(), w_off, b_off, n_weights, theta: vec![0.0; at] }
    }

    /// scikit-learn's `_init_coef`, layer by layer: weights then biases, each
    /// `U(−b, b)` with `b = √(factor/(fan_in + fan_out))`.
    fn glorot(units: &[usize], act: Activation, r: &mut StreamRng) -> Net {
        let mut net = Net::zeros(units);
        let factor = if act == Activation::Logistic { 2.0 } else { 6.0 };
        for l in 0..net.layers() {
            let bound = (factor / (units[l] + units[l + 1]) as f64).sqrt();
            let (wo, bo, nw, nb) = (net.w_off[l], net.b_off[l], units[l] * units[l + 1], units[l + 1]);
            for v in &mut net.theta[wo..wo + nw] {
                *v = rng::uniform(r, -bound, bound);
            }
            for v in &mut net.theta[bo..bo + nb] {
                *v = rng::uniform(r, -bound, bound);
            }
        }
        net
    }

    fn layers(&self) -> usize {
        self.units.len() - 1
    }

    fn w(&self, l: usize) -> &[f64] {
        &self.theta[self.w_off[l]..self.w_off[l] + self.units[l] * self.units[l + 1]]
    }

    fn b(&self, l: usize) -> &[f64] {
        &self.theta[self.b_off[l]..self.b_off[l] + self.units[l + 1]]
    }

    /// `Σ‖W‖²` over every weight matrix (biases are not penalised).
    fn l2(&self) -> f64 {
        let w = &self.theta[..self.n_weights];
        dot(w, w)
    }
}

impl Activation {
    #[inline(always)]
    fn apply(self, z: &mut [f64]) {
        match self {
            Activation::Identity => {}
            // `max` vectorises to a few plain instructions (a conditional store
            // becomes slow masked moves: fits took twice as long). Unlike `np.maximum` it maps NaN to 0, which only
            // a net with non-finite weights can produce, and such a fit ends in an
            // error either way.
            Activation::Relu => z.iter_mut().for_each(|v| *v = v.max(0.0)),
            Activation::Tanh => z.iter_mut().for_each(|v| *v = v.tanh()),
            Activation::Logistic => z.iter_mut().for_each(|v| *v = logistic(*v)),
        }
    }

    /// Multiply `delta` by the derivative, written in terms of the layer's
    /// output `a` (as scikit-learn's `DERIVATIVES`).
    #[inline(always)]
    fn derivative(self, a: &[f64], delta: &mut [f64]) {
        match self {
            Activation::Identity => {}
            // `delta[a == 0] = 0` as a product with 0 or 1, for the same reason (the
            // compiler sees through a bit mask). It can leave −0.0 where scikit-learn
            // has +0.0, which changes no sum and no weight.
            Activation::Relu => delta.iter_mut().zip(a).for_each(|(d, &a)| *d *= ((a != 0.0) as u8) as f64),
            Activation::Tanh => delta.iter_mut().zip(a).for_each(|(d, &a)| *d *= 1.0 - a * a),
            Activation::Logistic => delta.iter_mut().zip(a).for_each(|(d, &a)| {
                *d *= a;
                *d *= 1.0 - a
            }),
        }
    }
}

/// `1/(1 + e^(−z))` without overflow for large `|z|`.
#[inline(always)]
fn logistic(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// `fn $name(args) = $body(args)`, run as a copy compiled with AVX when the CPU
/// has it. The hot loops are element-wise or sequential sums, and AVX without
/// FMA rounds every `+` and `×` exactly as SSE2 does, so both copies give the
/// same bits; AVX only does four lanes at a time instead of two.
macro_rules! avx_dispatch {
    ($(#[$m:meta])* fn $name:ident => $avx:ident => $body:ident ( $($arg:ident : $ty:ty),* $(,)? ) $(-> $ret:ty)?) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                // SAFETY: the CPU supports AVX (checked on the line above).
                return unsafe { $avx($($arg),*) };
            }
            $body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx($($arg: $ty),*) $(-> $ret)? {
            $body($($arg),*)
        }
    };
}

/// `y += alpha·x`.
#[inline(always)]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `c = alpha·a·b + beta·c` for an `m × k` matrix `a` and a `k × n` matrix `b`
/// read with the given (row, column) strides, into the row-major `m × n` block
/// of `c` with row stride `rsc`. Bounds are checked, so the `unsafe` call only
/// ever touches the three slices.
#[allow(clippy::too_many_arguments)]
fn gemm(m: usize, k: usize, n: usize, alpha: f64, a: &[f64], sa: (usize, usize), b: &[f64], sb: (usize, usize), beta: f64, c: &mut [f64], rsc: usize) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |r: usize, c: usize, (rs, cs): (usize, usize)| (r - 1) * rs + (c - 1) * cs;
    assert!(k > 0 && rsc >= n, "gemm: degenerate shape");
    assert!(last(m, k, sa) < a.len() && last(k, n, sb) < b.len() && last(m, n, (rsc, 1)) < c.len(), "gemm: operand out of bounds");
    // SAFETY: the assertions above keep every element the strides address inside
    // `a`, `b` and `c`; `c` is a unique borrow, so it aliases neither input.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            sa.0 as isize,
            sa.1 as isize,
            b.as_ptr(),
            sb.0 as isize,
            sb.1 as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            1,
        );
    }
}

/// `z = a·w + b` for `m` rows of width `ui` into width `uo`; a single output
/// (the regression layer) is a dot product per row rather than a `dgemm`.
#[inline(always)]
fn layer(a: &[f64], m: usize, ui: usize, uo: usize, w: &[f64], b: &[f64], z: &mut [f64]) {
    if uo == 1 {
        for (zr, ar) in z.iter_mut().zip(a.chunks_exact(ui)) {
            *zr = b[0] + dot(ar, w);
        }
    } else {
        fill_rows(z, b);
        gemm(m, ui, uo, 1.0, a, (ui, 1), w, (uo, 1), 1.0, z, uo);
    }
}

/// `Σ aᵢbᵢ` in four interleaved partial sums (fixed order, vectorisable).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Fill each `bias.len()`-wide row of `z` with `bias`.
#[inline(always)]
fn fill_rows(z: &mut [f64], bias: &[f64]) {
    for r in z.chunks_exact_mut(bias.len()) {
        r.copy_from_slice(bias);
    }
}

// ---------------------------------------------------------------------------
// The first layer's input: dense rows, or the differences from a baseline
// ---------------------------------------------------------------------------

/// Use the sparse first layer when at most this fraction of the training
/// entries differs from its column's baseline.
pub const SPARSE_MAX_DENSITY: f64 = 0.3;

/// Each column's majority value (Boyer–Moore vote; any value when no value
/// holds a majority) and the fraction of entries that differ from it.
fn baseline_of(x: &Matrix) -> (Vec<f64>, f64) {
    let p = x.cols();
    let mut cand = vec![0.0; p];
    let mut count = vec![0usize; p];
    for r in x.iter_rows() {
        for ((c, n), &v) in cand.iter_mut().zip(count.iter_mut()).zip(r) {
            if *n == 0 {
                *c = v;
                *n = 1;
            } else if *c == v {
                *n += 1;
            } else {
                *n -= 1;
            }
        }
    }
    let differ: usize = x.iter_rows().map(|r| r.iter().zip(&cand).filter(|(v, c)| v != c).count()).sum();
    (cand, differ as f64 / (x.rows() * p).max(1) as f64)
}

/// Training rows as `x − baseline`, keeping only the non-zero differences (CSR).
struct SparseRows {
    baseline: Vec<f64>,
    ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl SparseRows {
    fn new(x: &Matrix, baseline: Vec<f64>) -> SparseRows {
        let mut ptr = Vec::with_capacity(x.rows() + 1);
        let (mut col, mut val) = (Vec::new(), Vec::new());
        ptr.push(0);
        for r in x.iter_rows() {
            for (j, (&v, &a)) in r.iter().zip(&baseline).enumerate() {
                let d = v - a;
                if d != 0.0 {
                    col.push(j as u32);
                    val.push(d);
                }
            }
            ptr.push(col.len());
        }
        SparseRows { baseline, ptr, col, val }
    }
}

/// How the first layer reads the training rows.
enum Input<'a> {
    Dense(&'a Matrix),
    Sparse(SparseRows),
}

/// `baseline·W₀ + b₀`: the first layer's pre-activation for a row equal to the baseline.
fn baseline_offset(net: &Net, baseline: &[f64], out: &mut [f64]) {
    let u1 = net.units[1];
    out.copy_from_slice(net.b(0));
    for (j, &a) in baseline.iter().enumerate() {
        if a != 0.0 {
            axpy(a, &net.w(0)[j * u1..(j + 1) * u1], out);
        }
    }
}

// ---------------------------------------------------------------------------
// Forward pass for prediction (also used for the validation score)
// ---------------------------------------------------------------------------

/// How prediction computes the first layer.
#[derive(Debug, Clone, PartialEq)]
enum First {
    Dense,
    /// `offset + Σ_{x_j ≠ baseline_j} (x_j − baseline_j)·W₀[j]`.
    Sparse {
        baseline: Vec<f64>,
        offset: Vec<f64>,
    },
}

/// Per-thread buffers for [`forward`]: one activation block per layer.
#[derive(Default)]
struct Scratch {
    act: Vec<Vec<f64>>,
}

impl Scratch {
    fn ensure(&mut self, units: &[usize], m: usize) {
        if self.act.len() < units.len() {
            self.act.resize_with(units.len(), Vec::new);
        }
        for (buf, &u) in self.act.iter_mut().zip(units).skip(1) {
            if buf.len() < m * u {
                buf.resize(m * u, 0.0);
            }
        }
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

avx_dispatch! {
    /// Predict the `m` row-major rows of `x` into `out`. Each row's arithmetic
    /// does not depend on `m` or on the other rows.
    fn forward => forward_avx => forward_body(net: &Net, act: Activation, first: &First, x: &[f64], m: usize, s: &mut Scratch, out: &mut [f64])
}

#[inline(always)]
fn forward_body(net: &Net, act: Activation, first: &First, x: &[f64], m: usize, s: &mut Scratch, out: &mut [f64]) {
    let units = &net.units;
    let (p, nl) = (units[0], net.layers());
    s.ensure(units, m);
    {
        let u1 = units[1];
        let z = &mut s.act[1][..m * u1];
        match first {
            First::Dense => {
                fill_rows(z, net.b(0));
                gemm(m, p, u1, 1.0, &x[..m * p], (p, 1), net.w(0), (u1, 1), 1.0, z, u1);
            }
            First::Sparse { baseline, offset } => {
                let w0 = net.w(0);
                for (zr, xr) in z.chunks_exact_mut(u1).zip(x.chunks_exact(p)) {
                    zr.copy_from_slice(offset);
                    for (j, (&v, &a)) in xr.iter().zip(baseline).enumerate() {
                        let d = v - a;
                        if d != 0.0 {
                            axpy(d, &w0[j * u1..(j + 1) * u1], zr);
                        }
                    }
                }
            }
        }
        if nl > 1 {
            act.apply(z);
        }
    }
    for l in 1..nl {
        let (lo, hi) = s.act.split_at_mut(l + 1);
        let (ui, uo) = (units[l], units[l + 1]);
        let z = &mut hi[0][..m * uo];
        layer(&lo[l][..m * ui], m, ui, uo, net.w(l), net.b(l), z);
        if l + 1 < nl {
            act.apply(z);
        }
    }
    out[..m].copy_from_slice(&s.act[nl][..m]);
}

/// Rows predicted per parallel task.
const PREDICT_BLOCK: usize = 128;

fn forward_batch(net: &Net, act: Activation, first: &First, x: &[f64], p: usize, out: &mut [f64]) {
    out.par_chunks_mut(PREDICT_BLOCK).zip(x.par_chunks(PREDICT_BLOCK * p)).for_each(|(o, xb)| {
        SCRATCH.with(|s| forward(net, act, first, xb, o.len(), &mut s.borrow_mut(), o));
    });
}

/// scikit-learn's `r2_score` (with `force_finite=True`): 1 for a perfect fit of
/// a constant target, 0 for an imperfect one; NaN if a prediction is not finite.
fn r2(y: &[f64], pred: &[f64]) -> f64 {
    if pred.iter().any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let num: f64 = y.iter().zip(pred).map(|(a, b)| (a - b) * (a - b)).sum();
    let den: f64 = y.iter().map(|a| (a - mean) * (a - mean)).sum();
    if den == 0.0 {
        return if num == 0.0 { 1.0 } else { 0.0 };
    }
    1.0 - num / den
}

// ---------------------------------------------------------------------------
// Training
// ---------------------------------------------------------------------------

/// A batch of at least this many rows is split into two halves.
const SPLIT_MIN_ROWS: usize = 64;

/// One half-batch's buffers: activations and deltas per layer (index = layer,
/// 0 unused), the gathered dense input, and the unnormalised gradient sums.
struct Work {
    xb: Vec<f64>,
    act: Vec<Vec<f64>>,
    delta: Vec<Vec<f64>>,
    grad: Vec<f64>,
    sq_err: f64,
}

impl Work {
    fn new(net: &Net, cap: usize, dense: bool) -> Work {
        let bufs = || net.units.iter().enumerate().map(|(l, &u)| if l == 0 { Vec::new() } else { vec![0.0; cap * u] }).collect::<Vec<_>>();
        Work { xb: if dense { vec![0.0; cap * net.units[0]] } else { Vec::new() }, act: bufs(), delta: bufs(), grad: vec![0.0; net.theta.len()], sq_err: 0.0 }
    }
}

avx_dispatch! {
    /// Forward and backward pass over `rows`: fills `w.grad` with `aᵀδ` (without
    /// the baseline term for a sparse first layer) and `Σδ`, and `w.sq_err`.
    fn pass => pass_avx => pass_body(net: &Net, act: Activation, input: &Input, offset: &[f64], rows: &[usize], y: &[f64], w: &mut Work)
}

#[inline(always)]
fn pass_body(net: &Net, act: Activation, input: &Input, offset: &[f64], rows: &[usize], y: &[f64], w: &mut Work) {
    let m = rows.len();
    let units = &net.units;
    let (p, nl, u1) = (units[0], net.layers(), units[1]);
    // Forward.
    {
        let z = &mut w.act[1][..m * u1];
        match input {
            Input::Dense(x) => {
                for (dst, &i) in w.xb.chunks_exact_mut(p).zip(rows) {
                    dst.copy_from_slice(x.row(i));
                }
                fill_rows(z, net.b(0));
                gemm(m, p, u1, 1.0, &w.xb[..m * p], (p, 1), net.w(0), (u1, 1), 1.0, z, u1);
            }
            Input::Sparse(s) => {
                let w0 = net.w(0);
                for (zr, &i) in z.chunks_exact_mut(u1).zip(rows) {
                    zr.copy_from_slice(offset);
                    for k in s.ptr[i]..s.ptr[i + 1] {
                        let j = s.col[k] as usize;
                        axpy(s.val[k], &w0[j * u1..(j + 1) * u1], zr);
                    }
                }
            }
        }
        if nl > 1 {
            act.apply(z);
        }
    }
    for l in 1..nl {
        let (lo, hi) = w.act.split_at_mut(l + 1);
        let (ui, uo) = (units[l], units[l + 1]);
        let z = &mut hi[0][..m * uo];
        layer(&lo[l][..m * ui], m, ui, uo, net.w(l), net.b(l), z);
        if l + 1 < nl {
            act.apply(z);
        }
    }
    // Output delta: d loss / d ŷ = ŷ − y (per row; the 1/m comes later).
    let mut sq = 0.0;
    for ((d, &o), &i) in w.delta[nl][..m].iter_mut().zip(&w.act[nl][..m]).zip(rows) {
        let e = o - y[i];
        *d = e;
        sq += e * e;
    }
    w.sq_err = sq;
    // Backward.
    for l in (0..nl).rev() {
        let (fi, fo) = (units[l], units[l + 1]);
        let (lo, hi) = w.delta.split_at_mut(l + 1);
        let d = &hi[0][..m * fo];
        let gb = &mut w.grad[net.b_off[l]..net.b_off[l] + fo];
        gb.fill(0.0);
        for dr in d.chunks_exact(fo) {
            gb.iter_mut().zip(dr).for_each(|(g, v)| *g += v);
        }
        let gw = &mut w.grad[net.w_off[l]..net.w_off[l] + fi * fo];
        if l == 0 {
            match input {
                Input::Dense(_) => gemm(fi, m, fo, 1.0, &w.xb[..m * p], (1, p), d, (fo, 1), 0.0, gw, fo),
                Input::Sparse(s) => {
                    gw.fill(0.0);
                    for (dr, &i) in d.chunks_exact(fo).zip(rows) {
                        for k in s.ptr[i]..s.ptr[i + 1] {
                            let j = s.col[k] as usize;
                            axpy(s.val[k], dr, &mut gw[j * fo..(j + 1) * fo]);
                        }
                    }
                }
            }
        } else {
            let (a, dl) = (&w.act[l][..m * fi], &mut lo[l][..m * fi]);
            if fo == 1 {
                // The regression layer: gW = Σ_r δ_r a_r and δ_l = δ_r w, row by row.
                gw.fill(0.0);
                for (&dr, ar) in d.iter().zip(a.chunks_exact(fi)) {
                    axpy(dr, ar, gw);
                }
                for (&dr, dlr) in d.iter().zip(dl.chunks_exact_mut(fi)) {
                    dlr.iter_mut().zip(net.w(l)).for_each(|(o, &wv)| *o = dr * wv);
                }
            } else {
                gemm(fi, m, fo, 1.0, a, (1, fi), d, (fo, 1), 0.0, gw, fo);
                gemm(m, fo, fi, 1.0, d, (fo, 1), net.w(l), (1, fo), 0.0, dl, fi);
            }
            act.derivative(a, dl);
        }
    }
}

/// scikit-learn's optimisers.
enum Optimizer {
    Adam { lr: f64, beta_1: f64, beta_2: f64, epsilon: f64, t: u64, m: Vec<f64>, v: Vec<f64> },
    Sgd { lr: f64, lr_init: f64, momentum: f64, nesterov: bool, schedule: LearningRate, power_t: f64, vel: Vec<f64> },
}

impl Optimizer {
    fn new(p: &MlpParams, n: usize) -> Optimizer {
        match p.solver {
            Solver::Adam => {
                Optimizer::Adam { lr: p.learning_rate_init, beta_1: p.beta_1, beta_2: p.beta_2, epsilon: p.epsilon, t: 0, m: vec![0.0; n], v: vec![0.0; n] }
            }
            Solver::Sgd => Optimizer::Sgd {
                lr: p.learning_rate_init,
                lr_init: p.learning_rate_init,
                momentum: p.momentum,
                nesterov: p.nesterovs_momentum,
                schedule: p.learning_rate,
                power_t: p.power_t,
                vel: vec![0.0; n],
            },
        }
    }

    /// `update_params`: one step on `theta` with gradient `g`.
    fn step(&mut self, theta: &mut [f64], g: &[f64]) {
        match self {
            Optimizer::Adam { lr, beta_1, beta_2, epsilon, t, m, v } => {
                *t += 1;
                // Python's `beta ** t` on floats is C `pow`, as `powf`.
                let tf = *t as f64;
                let lr_t = *lr * (1.0 - beta_2.powf(tf)).sqrt() / (1.0 - beta_1.powf(tf));
                adam_step(theta, g, m, v, lr_t, *beta_1, *beta_2, *epsilon);
            }
            Optimizer::Sgd { lr, momentum, nesterov, vel, .. } => sgd_step(theta, g, vel, *lr, *momentum, *nesterov),
        }
    }

    /// `iteration_ends`: `invscaling` sets the rate from the samples seen.
    fn iteration_ends(&mut self, samples_seen: u64) {
        if let Optimizer::Sgd { lr, lr_init, schedule: LearningRate::Invscaling, power_t, .. } = self {
            *lr = *lr_init / (samples_seen as f64 + 1.0).powf(*power_t);
        }
    }

    /// `trigger_stopping`: true to stop; `adaptive` SGD divides its rate by 5 instead, until ≤ 1e-6.
    fn trigger_stopping(&mut self) -> bool {
        match self {
            Optimizer::Sgd { lr, schedule: LearningRate::Adaptive, .. } => {
                if *lr <= 1e-6 {
                    return true;
                }
                *lr /= 5.0;
                false
            }
            _ => true,
        }
    }
}

avx_dispatch! {
    /// Adam's moment updates and `θ += −lr_t·m/(√v + ε)`, in scikit-learn's order of operations.
    fn adam_step => adam_step_avx => adam_body(theta: &mut [f64], g: &[f64], m: &mut [f64], v: &mut [f64], lr_t: f64, b1: f64, b2: f64, eps: f64)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn adam_body(theta: &mut [f64], g: &[f64], m: &mut [f64], v: &mut [f64], lr_t: f64, b1: f64, b2: f64, eps: f64) {
    for (((th, &g), m), v) in theta.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m = b1 * *m + (1.0 - b1) * g;
        *v = b2 * *v + (1.0 - b2) * (g * g);
        *th += -lr_t * *m / (v.sqrt() + eps);
    }
}

avx_dispatch! {
    /// SGD with momentum: `u = μ·vel − lr·g`, `vel = u`, `θ += u` (Nesterov: `θ += μ·u − lr·g`).
    fn sgd_step => sgd_step_avx => sgd_body(theta: &mut [f64], g: &[f64], vel: &mut [f64], lr: f64, mu: f64, nesterov: bool)
}

#[inline(always)]
fn sgd_body(theta: &mut [f64], g: &[f64], vel: &mut [f64], lr: f64, mu: f64, nesterov: bool) {
    for ((th, &g), vel) in theta.iter_mut().zip(g).zip(vel.iter_mut()) {
        let u = mu * *vel - lr * g;
        *vel = u;
        *th += if nesterov { mu * u - lr * g } else { u };
    }
}

avx_dispatch! {
    /// The batch gradient from the halves' sums, in a fixed order:
    /// weights `(Σ halves [+ baseline ⊗ Σδ for a sparse first layer] + alpha·W) / m`,
    /// biases `Σ halves / m`.
    fn gradient => gradient_avx => gradient_body(net: &Net, works: &[Work], baseline: Option<&[f64]>, alpha: f64, m: usize, g: &mut [f64])
}

#[inline(always)]
fn gradient_body(net: &Net, works: &[Work], baseline: Option<&[f64]>, alpha: f64, m: usize, g: &mut [f64]) {
    let (mf, nw) = (m as f64, net.n_weights);
    g.copy_from_slice(&works[0].grad);
    for w in &works[1..] {
        g.iter_mut().zip(&w.grad).for_each(|(a, b)| *a += b);
    }
    if let Some(baseline) = baseline {
        // x = baseline + (x − baseline): Σ_r x_r δ_r = Σ_r (x_r − baseline) δ_r + baseline ⊗ Σ_r δ_r.
        let (u1, b0) = (net.units[1], net.b_off[0]);
        let (gw, gb) = g.split_at_mut(b0);
        let sd = &gb[..u1];
        for (gr, &a) in gw.chunks_exact_mut(u1).zip(baseline) {
            if a != 0.0 {
                axpy(a, sd, gr);
            }
        }
    }
    let (gw, gb) = g.split_at_mut(nw);
    gw.iter_mut().zip(&net.theta[..nw]).for_each(|(g, &w)| *g = (*g + alpha * w) / mf);
    gb.iter_mut().for_each(|g| *g /= mf);
}

/// scikit-learn's no-improvement counter (`_update_no_improvement_count`).
#[derive(Debug, Clone, PartialEq)]
struct Stopper {
    tol: f64,
    patience: usize,
    best: f64,
    count: usize,
}

impl Stopper {
    /// On the training loss: `best_loss_` starts at +∞.
    fn on_loss(tol: f64, patience: usize) -> Stopper {
        Stopper { tol, patience, best: f64::INFINITY, count: 0 }
    }

    /// On the validation score: `best_validation_score_` starts at −∞.
    fn on_score(tol: f64, patience: usize) -> Stopper {
        Stopper { tol, patience, best: f64::NEG_INFINITY, count: 0 }
    }

    fn observe_loss(&mut self, loss: f64) {
        if loss > self.best - self.tol {
            self.count += 1;
        } else {
            self.count = 0;
        }
        if loss < self.best {
            self.best = loss;
        }
    }

    /// Returns whether `score` is a new best (the weights to keep).
    fn observe_score(&mut self, score: f64) -> bool {
        if score < self.best + self.tol {
            self.count += 1;
        } else {
            self.count = 0;
        }
        if score > self.best {
            self.best = score;
            return true;
        }
        false
    }

    fn exhausted(&self) -> bool {
        self.count > self.patience
    }
}

/// Everything one optimisation step needs, allocated once per fit.
struct Trainer<'a> {
    act: Activation,
    alpha: f64,
    input: Input<'a>,
    y: &'a [f64],
    net: Net,
    works: [Work; 2],
    offset: Vec<f64>,
    g: Vec<f64>,
    opt: Optimizer,
}

/// Which [`Input`] a fit uses; `Auto` outside tests, which force each form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FirstLayer {
    /// Sparse when at most [`SPARSE_MAX_DENSITY`] of the entries differ from the baseline.
    Auto,
    #[cfg(test)]
    Dense,
    #[cfg(test)]
    Sparse,
}

impl<'a> Trainer<'a> {
    fn new(p: &MlpParams, x: &'a Matrix, y: &'a [f64], net: Net, batch: usize, mode: FirstLayer) -> Trainer<'a> {
        let (baseline, density) = baseline_of(x);
        let sparse = match mode {
            FirstLayer::Auto => density <= SPARSE_MAX_DENSITY,
            #[cfg(test)]
            FirstLayer::Dense => false,
            #[cfg(test)]
            FirstLayer::Sparse => true,
        };
        let input = if sparse { Input::Sparse(SparseRows::new(x, baseline)) } else { Input::Dense(x) };
        // A batch of m rows is one part (m < SPLIT_MIN_ROWS) or two of at most ⌈m/2⌉.
        let cap = batch.div_ceil(2).max(batch.min(SPLIT_MIN_ROWS - 1));
        let works = [Work::new(&net, cap, !sparse), Work::new(&net, cap, !sparse)];
        let n_par = net.theta.len();
        Trainer { act: p.activation, alpha: p.alpha, input, y, offset: vec![0.0; net.units[1]], g: vec![0.0; n_par], opt: Optimizer::new(p, n_par), works, net }
    }

    /// One mini-batch: gradients on the current weights, then the optimiser
    /// step. Returns the batch loss (before the step), as scikit-learn's `_backprop`.
    fn batch(&mut self, rows: &[usize]) -> f64 {
        let loss = self.loss_and_gradient(rows);
        self.opt.step(&mut self.net.theta, &self.g);
        loss
    }

    /// The batch loss on the current weights; the gradient goes to `self.g`.
    fn loss_and_gradient(&mut self, rows: &[usize]) -> f64 {
        let m = rows.len();
        if let Input::Sparse(s) = &self.input {
            baseline_offset(&self.net, &s.baseline, &mut self.offset);
        }
        let l2 = self.net.l2();
        let (net, act, input, offset, y) = (&self.net, self.act, &self.input, &self.offset[..], self.y);
        let halves = if m >= SPLIT_MIN_ROWS { 2 } else { 1 };
        let [w0, w1] = &mut self.works;
        if halves == 2 {
            let (r0, r1) = rows.split_at(m.div_ceil(2));
            if rayon::current_num_threads() > 1 {
                rayon::join(|| pass(net, act, input, offset, r0, y, w0), || pass(net, act, input, offset, r1, y, w1));
            } else {
                pass(net, act, input, offset, r0, y, w0);
                pass(net, act, input, offset, r1, y, w1);
            }
        } else {
            pass(net, act, input, offset, rows, y, w0);
        }
        let works = &self.works[..halves];
        let sq: f64 = works.iter().map(|w| w.sq_err).sum();
        let baseline = match input {
            Input::Sparse(s) => Some(&s.baseline[..]),
            Input::Dense(_) => None,
        };
        gradient(net, works, baseline, self.alpha, m, &mut self.g);
        // scikit-learn: 0.5·mean(err²) + (0.5·alpha)·Σ‖W‖² / m.
        0.5 * (sq / m as f64) + 0.5 * self.alpha * l2 / m as f64
    }

    /// The prediction form of the first layer for the current weights.
    fn first(&self) -> First {
        let mut first = match &self.input {
            Input::Dense(_) => First::Dense,
            Input::Sparse(s) => First::Sparse { baseline: s.baseline.clone(), offset: vec![0.0; self.net.units[1]] },
        };
        self.refresh(&mut first);
        first
    }

    /// Bring `first`'s offset up to date with the current weights (no allocation).
    fn refresh(&self, first: &mut First) {
        if let First::Sparse { baseline, offset } = first {
            baseline_offset(&self.net, baseline, offset);
        }
    }
}

/// What training produced besides the weights.
struct History {
    n_iter: usize,
    loss_curve: Vec<f64>,
    validation_scores: Vec<f64>,
    best: f64,
    converged: bool,
}

/// Fit `net` (already initialised) on `x`, `y`: scikit-learn's `_fit_stochastic`.
fn train(
    p: &MlpParams,
    x: &Matrix,
    y: &[f64],
    net: Net,
    mode: FirstLayer,
    shuffle_rng: &mut StreamRng,
    split_rng: &mut StreamRng,
) -> Result<MlpModel, ModelError> {
    let fam = Mlp::NAME;
    let n = x.rows();
    // Hold out the validation rows as `train_test_split`: ⌈f·n⌉ test rows,
    // ⌊(1 − f)·n⌋ training rows, from one permutation.
    let (order, val_rows) = if p.early_stopping {
        let n_val = (p.validation_fraction * n as f64).ceil() as usize;
        let n_tr = ((1.0 - p.validation_fraction) * n as f64).floor() as usize;
        if n_val < 2 {
            let message = format!("the validation set ({n_val} of {n} rows at validation_fraction {}) is too small: it needs 2 rows", p.validation_fraction);
            return Err(ModelError::Backend { family: fam, message });
        }
        if n_tr == 0 || n_val + n_tr > n {
            return Err(ModelError::Backend { family: fam, message: format!("validation_fraction {} leaves no training rows of {n}", p.validation_fraction) });
        }
        let perm = rng::permutation(split_rng, n);
        (perm[n_val..n_val + n_tr].to_vec(), perm[..n_val].to_vec())
    } else {
        ((0..n).collect::<Vec<_>>(), Vec::new())
    };
    let n_train = order.len();
    let bs = match p.batch_size {
        BatchSize::Auto => n_train.min(200),
        BatchSize::Rows(b) => b.clamp(1, n_train),
    };
    let n_par = net.theta.len();
    let act_len = bs * net.units[1..].iter().sum::<usize>();
    if n_par > MAX_PARAMETERS || act_len > MAX_ACTIVATIONS {
        let message = format!(
            "the network is too large: {n_par} parameters (at most {MAX_PARAMETERS}) and {act_len} activations per batch (at most {MAX_ACTIVATIONS}); use fewer hidden units or a smaller batch_size"
        );
        return Err(ModelError::Backend { family: fam, message });
    }
    let mut tr = Trainer::new(p, x, y, net, bs, mode);
    let val_x = x.select_rows(&val_rows);
    let val_y: Vec<f64> = val_rows.iter().map(|&i| y[i]).collect();
    let mut val_pred = vec![0.0; val_rows.len()];
    let mut val_first = tr.first();
    let mut best_theta = tr.net.theta.clone();
    let mut stop = if p.early_stopping { Stopper::on_score(p.tol, p.n_iter_no_change) } else { Stopper::on_loss(p.tol, p.n_iter_no_change) };
    let mut h = History { n_iter: 0, loss_curve: Vec::with_capacity(p.max_iter.min(10_000)), validation_scores: Vec::new(), best: f64::NAN, converged: false };
    let mut order = order;
    let mut samples_seen = 0u64;

    let mut epochs = || -> Result<(), ModelError> {
        for _ in 0..p.max_iter {
            if p.shuffle {
                rng::shuffle(shuffle_rng, &mut order);
            }
            let mut acc = 0.0;
            for rows in order.chunks(bs) {
                acc += tr.batch(rows) * rows.len() as f64;
            }
            h.n_iter += 1;
            let loss = acc / n_train as f64;
            h.loss_curve.push(loss);
            if !loss.is_finite() {
                let message = format!("the training loss became {loss} at epoch {}: the inputs or targets may be too large; scale them", h.n_iter);
                return Err(ModelError::Backend { family: fam, message });
            }
            samples_seen += n_train as u64;
            if p.early_stopping {
                tr.refresh(&mut val_first);
                forward_batch(&tr.net, tr.act, &val_first, val_x.as_slice(), val_x.cols(), &mut val_pred);
                let score = r2(&val_y, &val_pred);
                h.validation_scores.push(score);
                if stop.observe_score(score) {
                    best_theta.copy_from_slice(&tr.net.theta);
                }
            } else {
                stop.observe_loss(loss);
            }
            tr.opt.iteration_ends(samples_seen);
            if stop.exhausted() {
                if tr.opt.trigger_stopping() {
                    h.converged = true;
                    break;
                }
                stop.count = 0;
            }
        }
        Ok(())
    };
    if rayon::current_num_threads() > 1 {
        // Run the epochs on a pool thread so each batch's `join` stays inside the pool.
        rayon::scope(|_| epochs())?;
    } else {
        epochs()?;
    }
    h.best = stop.best;
    if p.early_stopping {
        tr.net.theta.copy_from_slice(&best_theta);
    }
    if tr.net.theta.iter().any(|v| !v.is_finite()) {
        let message = "the solver produced non-finite weights: the inputs or targets may contain large values; scale them".to_string();
        return Err(ModelError::Backend { family: fam, message });
    }
    let first = tr.first();
    Ok(MlpModel { net: tr.net, activation: p.activation, first, history: h })
}

// ---------------------------------------------------------------------------
// The fitted model
// ---------------------------------------------------------------------------

/// A fitted MLP: the weights and the training history.
pub struct MlpModel {
    net: Net,
    activation: Activation,
    first: First,
    history: History,
}

impl MlpModel {
    /// Epochs run (scikit-learn `n_iter_`).
    pub fn n_iter(&self) -> usize {
        self.history.n_iter
    }

    /// Training loss of every epoch (scikit-learn `loss_curve_`).
    pub fn loss_curve(&self) -> &[f64] {
        &self.history.loss_curve
    }

    /// Training loss of the last epoch (scikit-learn `loss_`).
    pub fn loss(&self) -> f64 {
        self.history.loss_curve.last().copied().unwrap_or(f64::NAN)
    }

    /// Best training loss (scikit-learn `best_loss_`), or with `early_stopping`
    /// the best validation R² (`best_validation_score_`).
    pub fn best(&self) -> f64 {
        self.history.best
    }

    /// Validation R² of every epoch with `early_stopping` (scikit-learn
    /// `validation_scores_`); empty otherwise.
    pub fn validation_scores(&self) -> &[f64] {
        &self.history.validation_scores
    }

    /// Whether the stopping rule ended training (false: `max_iter` ran out,
    /// where scikit-learn warns `ConvergenceWarning`).
    pub fn converged(&self) -> bool {
        self.history.converged
    }

    /// Layer widths, input first, output (1) last.
    pub fn layer_units(&self) -> &[usize] {
        &self.net.units
    }

    /// Weights of layer `l`, `fan_in × fan_out` row-major (scikit-learn `coefs_[l]`).
    pub fn coefs(&self, l: usize) -> &[f64] {
        self.net.w(l)
    }

    /// Biases of layer `l` (scikit-learn `intercepts_[l]`).
    pub fn intercepts(&self, l: usize) -> &[f64] {
        self.net.b(l)
    }
}

impl Regressor for MlpModel {
    fn n_features(&self) -> usize {
        self.net.units[0]
    }

    fn predict_row(&self, row: &[f64]) -> f64 {
        debug_assert_eq!(row.len(), self.n_features());
        let mut out = [0.0];
        SCRATCH.with(|s| forward(&self.net, self.activation, &self.first, row, 1, &mut s.borrow_mut(), &mut out));
        out[0]
    }

    fn predict_batch(&self, x: &Matrix) -> Vec<f64> {
        let mut out = vec![0.0; x.rows()];
        forward_batch(&self.net, self.activation, &self.first, x.as_slice(), x.cols(), &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    /// scikit-learn's Glorot-uniform draw for the 3-hidden-unit fixtures
    /// (`random_state=0`), shared by the trajectories that start from it.
    const INIT_3_HIDDEN: &[f64] = &[
        0.10694502884745116,
        0.47145628038967113,
        0.22514327663930378,
        0.09833412712013101,
        -0.16726395423736085,
        0.319637986935267,
        -0.2855088040706436,
        0.7145774884965188,
        0.0707778095532825,
        -0.13673956907291074,
        0.8583316397993366,
        1.0158342120061161,
        0.16667445445177043,
    ];

    use std::path::Path;

    use super::*;
    use crate::rng::SeedTree;

    fn rngs() -> (StreamRng, StreamRng) {
        let t = SeedTree::new(0);
        (t.stream("shuffle"), t.stream("validation"))
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    fn assert_all_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
        assert_eq!(got.len(), want.len(), "{what}: length");
        for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
            assert!(close(g, w, tol), "{what}[{i}]: got {g}, want {w}");
        }
    }

    /// Train from given initial parameters (scikit-learn's layout: weights, then biases).
    fn train_from(p: &MlpParams, x: &Matrix, y: &[f64], theta: &[f64], mode: FirstLayer) -> Result<MlpModel, ModelError> {
        let mut units = vec![x.cols()];
        units.extend_from_slice(&p.hidden_layer_sizes);
        units.push(1);
        let mut net = Net::zeros(&units);
        net.theta.copy_from_slice(theta);
        let (mut a, mut b) = rngs();
        train(p, x, y, net, mode, &mut a, &mut b)
    }

    // ---- scikit-learn 1.9.1 trajectories ---------------------------------

    /// One scikit-learn run (`random_state=0, shuffle=False`): its initial
    /// parameters (replayed here), and what it ended with.
    struct Fixture {
        init: &'static [f64],
        final_theta: &'static [f64],
        loss_curve: &'static [f64],
        n_iter: usize,
        pred: &'static [f64],
    }

    fn small_x() -> (Matrix, Vec<f64>) {
        let x = Matrix::from_rows(&[[0.5, -1.0], [1.5, 0.25], [-0.75, 2.0], [2.0, 1.0], [-1.25, -0.5], [0.0, 0.75]]);
        (x, vec![1.0, 2.5, -0.5, 3.0, -2.0, 0.25])
    }

    /// Mostly −0.5 (the baseline), so `FirstLayer::Auto` takes the sparse path.
    fn sparse_x() -> (Matrix, Vec<f64>) {
        let mut x = Matrix::from_vec(8, 3, vec![-0.5; 24]);
        for (i, j, v) in [(0, 0, 1.5), (2, 1, 2.0), (3, 2, -1.0), (5, 0, 0.75), (6, 1, 1.25), (7, 2, 3.0)] {
            x.set(i, j, v);
        }
        (x, vec![1.0, -0.5, 2.0, 0.0, 0.5, 1.5, 2.5, -1.0])
    }

    fn sk(hidden: &[usize], f: impl FnOnce(&mut MlpParams)) -> MlpParams {
        let mut p = MlpParams { hidden_layer_sizes: hidden.to_vec(), shuffle: false, ..MlpParams::default() };
        f(&mut p);
        p
    }

    /// Generated by /tmp `fixture2.py` with scikit-learn 1.9.1 (numpy 2.4, OpenBLAS).
    fn fixtures() -> Vec<(&'static str, MlpParams, bool, Fixture)> {
        vec![
            (
                "adam relu",
                sk(&[3], |p| {
                    p.batch_size = BatchSize::Rows(4);
                    p.alpha = 0.01;
                    p.learning_rate_init = 0.01;
                    p.max_iter = 5;
                }),
                false,
                Fixture {
                    init: INIT_3_HIDDEN,
                    final_theta: &[
                        0.043730327018145956,
                        0.5710847239840692,
                        0.3244720775717136,
                        0.033831746930601994,
                        -0.09275780188839634,
                        0.3915981135856795,
                        -0.2268005819400029,
                        0.7506183586141241,
                        0.07172135473077232,
                        -0.1993571666548098,
                        0.8257397946542812,
                        0.982406155351049,
                        0.13428466252637275,
                    ],
                    loss_curve: &[0.9284523852872213, 0.8765493885479386, 0.8406922671657423, 0.8075663910345764, 0.778086207173536],
                    n_iter: 5,
                    pred: &[1.0920685015366391, 1.4920820544267348, 0.4025263972765699, 1.686896360648565, 0.2804066741797891, 0.7934047908504531],
                },
            ),
            (
                "sgd tanh invscaling, two layers",
                sk(&[3, 2], |p| {
                    p.activation = Activation::Tanh;
                    p.solver = Solver::Sgd;
                    p.batch_size = BatchSize::Rows(4);
                    p.alpha = 0.001;
                    p.learning_rate_init = 0.05;
                    p.learning_rate = LearningRate::Invscaling;
                    p.power_t = 0.25;
                    p.max_iter = 4;
                }),
                false,
                Fixture {
                    init: &[
                        0.10694502884745116,
                        0.47145628038967113,
                        0.22514327663930378,
                        0.09833412712013101,
                        -0.16726395423736085,
                        0.319637986935267,
                        -0.25536683763065116,
                        0.639137535787716,
                        0.06330559738386943,
                        0.14907816410674046,
                        0.9324355167650298,
                        -0.9398129091254024,
                        0.940790993376676,
                        0.7867460993178279,
                        -0.13673956907291074,
                        0.8583316397993366,
                        1.0158342120061161,
                        -0.9045543835456842,
                        -1.0511488255916477,
                        1.0465523965869117,
                    ],
                    final_theta: &[
                        -0.1516993681184723,
                        0.6588098161730005,
                        0.8071698851115804,
                        0.0816685308510556,
                        -0.16749367366543708,
                        0.38894415348267497,
                        -0.14802672958478413,
                        0.6551760697560461,
                        0.5119015919404974,
                        0.18489181128896973,
                        1.2118999029655033,
                        -0.9071909738339671,
                        1.2178364796690904,
                        0.7850858983176466,
                        -0.1762515377782079,
                        0.720094270190677,
                        0.7365545002131191,
                        -0.8894413895587994,
                        -1.0978566885428718,
                        1.0055979752088493,
                    ],
                    loss_curve: &[1.626718057942221, 1.2627547175149998, 1.0542035338445979, 0.8783138810420256],
                    n_iter: 4,
                    pred: &[0.6867643600415916, 1.0641264927423182, 0.1655647294035889, 1.0909190111371858, -0.5650429607023075, 0.6603395569440826],
                },
            ),
            (
                "sgd logistic, plain momentum",
                sk(&[2], |p| {
                    p.activation = Activation::Logistic;
                    p.solver = Solver::Sgd;
                    p.batch_size = BatchSize::Rows(5);
                    p.alpha = 0.0;
                    p.learning_rate_init = 0.1;
                    p.nesterovs_momentum = false;
                    p.momentum = 0.5;
                    p.max_iter = 3;
                }),
                false,
                Fixture {
                    init: &[
                        0.06903271928097499,
                        0.30432372040234845,
                        0.14532936015576559,
                        0.06347440611668509,
                        -0.10191965722035212,
                        0.6397626312767268,
                        -0.1079684181970163,
                        0.2063254333692589,
                        0.7571581173052031,
                    ],
                    final_theta: &[
                        0.024395405649036486,
                        0.461145335010563,
                        0.14916659791297585,
                        0.03905931315599392,
                        -0.2555107810234427,
                        0.5426869568399267,
                        -0.09577416891183904,
                        0.14431498242552424,
                        0.40490012828586075,
                    ],
                    loss_curve: &[1.4396654465515837, 1.3829935065032792, 1.36385753262665],
                    n_iter: 3,
                    pred: &[0.608427532710423, 0.6582527938210088, 0.520027032039599, 0.6783547697128189, 0.5010203473407628, 0.5709546738359886],
                },
            ),
            (
                "no hidden layer",
                sk(&[], |p| {
                    p.activation = Activation::Identity;
                    p.batch_size = BatchSize::Rows(6);
                    p.max_iter = 3;
                    p.learning_rate_init = 0.1;
                }),
                false,
                Fixture {
                    init: &[0.13806543856194997, 0.6086474408046969, 0.29065872031153117],
                    final_theta: &[0.43673750057891053, 0.311890003637468, 0.5078753155741406],
                    loss_curve: &[1.2896142033591145, 1.0768772766833814, 0.8946570286226843],
                    n_iter: 3,
                    pred: &[0.4143540622261278, 1.2409540673518733, 0.8041021974148936, 1.6932403203694295, -0.19399156196823164, 0.7417928183022415],
                },
            ),
            (
                "stops after n_iter_no_change + 2 epochs",
                sk(&[3], |p| {
                    p.batch_size = BatchSize::Rows(4);
                    p.tol = 10.0;
                    p.max_iter = 50;
                }),
                false,
                Fixture {
                    init: INIT_3_HIDDEN,
                    final_theta: &[
                        0.08974874658214753,
                        0.49541820703484574,
                        0.24904009437006044,
                        0.08113999871152955,
                        -0.14832791958045186,
                        0.338510197441532,
                        -0.2690654526809749,
                        0.7216588339471035,
                        0.06918608882212124,
                        -0.15393645768717457,
                        0.8485640635726878,
                        1.0060837310782094,
                        0.15691604470046483,
                    ],
                    loss_curve: &[
                        0.918203473532104,
                        0.9129200338960367,
                        0.9089473058538271,
                        0.905138839075415,
                        0.9013977368495514,
                        0.8976962065470168,
                        0.8940228510399925,
                        0.8903719766277138,
                        0.8867403374581291,
                        0.8831258876082648,
                        0.8795272241054852,
                        0.8759433097465085,
                    ],
                    n_iter: 12,
                    pred: &[1.1098952704746037, 1.3798594194060643, 0.3905881051602086, 1.4760713481528485, 0.41226647956017726, 0.7761803280544809],
                },
            ),
            (
                "adaptive sgd divides the rate until 1e-6",
                sk(&[3], |p| {
                    p.solver = Solver::Sgd;
                    p.learning_rate = LearningRate::Adaptive;
                    p.tol = 10.0;
                    p.n_iter_no_change = 2;
                    p.batch_size = BatchSize::Rows(6);
                    p.max_iter = 200;
                    p.learning_rate_init = 1e-4;
                }),
                false,
                Fixture {
                    init: INIT_3_HIDDEN,
                    final_theta: &[
                        0.10616241205114824,
                        0.4748848001789425,
                        0.2254831500916242,
                        0.09803493221284025,
                        -0.16684552290333557,
                        0.31967944897914263,
                        -0.2853225255579607,
                        0.716138151382207,
                        0.07132866547225941,
                        -0.13717693248713936,
                        0.8578275421206756,
                        1.0157842386052376,
                        0.16596924381595365,
                    ],
                    loss_curve: &[
                        0.9172601608526373,
                        0.9169812469118138,
                        0.9165834780337697,
                        0.9160787913346038,
                        0.9154779402952112,
                        0.9150135300151184,
                        0.9145662819818131,
                        0.9141344829017091,
                        0.9137611480874673,
                        0.9134193141927834,
                        0.913105827402909,
                        0.9128267572681219,
                        0.9125744385230915,
                    ],
                    n_iter: 13,
                    pred: &[1.127512211597353, 1.3495370607936918, 0.39225763512822737, 1.4189847818451438, 0.45587970723664806, 0.7802352062846112],
                },
            ),
            (
                "sparse input, adam relu, two layers",
                sk(&[4, 3], |p| {
                    p.batch_size = BatchSize::Rows(3);
                    p.alpha = 0.05;
                    p.learning_rate_init = 0.02;
                    p.max_iter = 6;
                }),
                true,
                Fixture {
                    init: &[
                        0.09038504615248732,
                        0.39845328128981095,
                        0.19028079817522703,
                        0.08310750592059346,
                        -0.14136384258642143,
                        0.270143404631199,
                        -0.11556602859171439,
                        0.7254226373445138,
                        0.8585366063757591,
                        -0.21582436934011107,
                        0.5401698077276877,
                        0.053502994977107754,
                        -0.8883829023016645,
                        0.6158922771830453,
                        0.5150462218335987,
                        0.6851293680138524,
                        0.8862289627178215,
                        0.5539340235418806,
                        -0.07132636136458592,
                        0.5194390999572758,
                        -0.7068184182555175,
                        0.2590833878514507,
                        -0.6603813900690183,
                        0.8233668422971963,
                        0.6717326093947014,
                        -0.10740931146001431,
                        0.16762825581190288,
                        0.12599404468192765,
                        0.7880518442539479,
                        -0.7942868787961185,
                        -0.7644879858869655,
                        0.040455230845028334,
                        -0.1580153824647389,
                        -0.4359582933843631,
                        -1.1787194479537941,
                    ],
                    final_theta: &[
                        0.07023194752863181,
                        0.4042323214755609,
                        -0.05480117001990065,
                        -0.15585522015703612,
                        0.11937288577624575,
                        0.4558960435359793,
                        -0.05569709374291257,
                        0.9616449943583006,
                        0.5429345880950093,
                        -0.49896670111917096,
                        0.4348575480899886,
                        -0.18490590971890888,
                        -0.5415988728292491,
                        0.3003235579952303,
                        0.33434321153318697,
                        0.9735667094355483,
                        0.6907621352393697,
                        0.8415683889446575,
                        -0.018738639282692503,
                        0.1852110228138548,
                        -0.4349428376852722,
                        0.49371980007773386,
                        -0.607327579759741,
                        1.018509605698433,
                        0.9610613665790539,
                        0.15696456470062986,
                        0.43818013407123724,
                        0.05629494911004433,
                        1.080895216633983,
                        -0.7566898508555031,
                        -0.5247831890788616,
                        0.3259646237085612,
                        -0.3348870137174738,
                        -0.15186892265941995,
                        -0.9021329020721149,
                    ],
                    loss_curve: &[1.5743167672046363, 1.040167306798717, 0.5835441616878388, 0.27307396536097583, 0.18322179806072794, 0.2808254797038885],
                    n_iter: 6,
                    pred: &[
                        1.7062609716173973,
                        0.5640289126572327,
                        3.469349289709525,
                        0.9165092390024188,
                        0.5640289126572327,
                        1.2779239495073356,
                        2.390920501780964,
                        -0.8107078457299702,
                    ],
                },
            ),
        ]
    }

    #[test]
    fn trajectories_match_scikit_learn() {
        for (name, p, sparse, f) in fixtures() {
            let (x, y) = if sparse { sparse_x() } else { small_x() };
            assert_eq!(baseline_of(&x).1 <= SPARSE_MAX_DENSITY, sparse, "{name}: Auto picks the path under test");
            for mode in [FirstLayer::Auto, FirstLayer::Dense, FirstLayer::Sparse] {
                let what = format!("{name} ({mode:?})");
                let m = train_from(&p, &x, &y, f.init, mode).unwrap();
                assert_eq!(m.n_iter(), f.n_iter, "{what}: n_iter_");
                assert_eq!(m.converged(), f.n_iter < p.max_iter, "{what}: converged");
                assert_all_close(&format!("{what}: loss_curve_"), m.loss_curve(), f.loss_curve, 1e-10);
                assert_all_close(&format!("{what}: coefs_ and intercepts_"), &m.net.theta, f.final_theta, 1e-10);
                assert_all_close(&format!("{what}: predict"), &m.predict(&x).unwrap(), f.pred, 1e-10);
            }
        }
    }

    // ---- loss, gradients, optimiser steps --------------------------------

    /// Random rows where ~60 % of the entries equal −0.3, so both first-layer
    /// paths apply, and a smooth non-linear target.
    fn random_data(n: usize, p: usize, seed: u64) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(seed).stream("data");
        let v: Vec<f64> = (0..n * p).map(|_| if rng::uniform01(&mut r) < 0.6 { -0.3 } else { rng::normal(&mut r) }).collect();
        let x = Matrix::from_vec(n, p, v);
        let y = x.iter_rows().map(|r| 2.0 * r.iter().enumerate().map(|(j, v)| (j as f64 + 1.0) * v).sum::<f64>().sin() + 0.5).collect();
        (x, y)
    }

    fn units_for(p: &MlpParams, cols: usize) -> Vec<usize> {
        let mut u = vec![cols];
        u.extend_from_slice(&p.hidden_layer_sizes);
        u.push(1);
        u
    }

    /// The batch loss straight from its definition, with the prediction path.
    fn loss_by_definition(net: &Net, act: Activation, x: &Matrix, y: &[f64], rows: &[usize], alpha: f64) -> f64 {
        let xr = x.select_rows(rows);
        let mut pred = vec![0.0; rows.len()];
        forward(net, act, &First::Dense, xr.as_slice(), rows.len(), &mut Scratch::default(), &mut pred);
        let m = rows.len() as f64;
        let sq: f64 = rows.iter().zip(&pred).map(|(&i, p)| (p - y[i]).powi(2)).sum();
        0.5 * (sq / m) + 0.5 * alpha * net.l2() / m
    }

    #[test]
    fn gradients_match_finite_differences() {
        let (x, y) = random_data(90, 5, 1);
        let all: Vec<usize> = (0..90).rev().collect(); // ≥ SPLIT_MIN_ROWS: two halves
        let few: Vec<usize> = vec![17, 3, 88, 41, 3, 60, 9]; // one part, with a repeat
        for act in [Activation::Identity, Activation::Logistic, Activation::Tanh, Activation::Relu] {
            for hidden in [vec![], vec![6], vec![6, 4]] {
                let p = MlpParams { hidden_layer_sizes: hidden.clone(), activation: act, alpha: 0.3, ..MlpParams::default() };
                let net = Net::glorot(&units_for(&p, 5), act, &mut SeedTree::new(2).stream("init"));
                for mode in [FirstLayer::Dense, FirstLayer::Sparse] {
                    for rows in [&all, &few] {
                        let what = format!("{act:?} {hidden:?} {mode:?} {} rows", rows.len());
                        let mut tr = Trainer::new(&p, &x, &y, net.clone(), 90, mode);
                        let loss = tr.loss_and_gradient(rows);
                        assert!(close(loss, loss_by_definition(&net, act, &x, &y, rows, p.alpha), 1e-12), "{what}: loss");
                        let h = 1e-6;
                        for k in 0..net.theta.len() {
                            let (mut a, mut b) = (net.clone(), net.clone());
                            a.theta[k] += h;
                            b.theta[k] -= h;
                            let fd = (loss_by_definition(&a, act, &x, &y, rows, p.alpha) - loss_by_definition(&b, act, &x, &y, rows, p.alpha)) / (2.0 * h);
                            assert!((fd - tr.g[k]).abs() <= 1e-6 * (1.0 + fd.abs()), "{what}: parameter {k}: analytic {} vs finite difference {fd}", tr.g[k]);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn loss_and_l2_term_by_hand() {
        // ŷ = 2·x0 − x1 + 0.5 (no hidden layer); rows (1,0), (0,2), (1,1); y = 2, −1, 1.
        let x = Matrix::from_rows(&[[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]]);
        let y = [2.0, -1.0, 1.0];
        let p = MlpParams { hidden_layer_sizes: vec![], activation: Activation::Identity, alpha: 0.6, ..MlpParams::default() };
        let mut net = Net::zeros(&[2, 1]);
        net.theta.copy_from_slice(&[2.0, -1.0, 0.5]);
        for mode in [FirstLayer::Dense, FirstLayer::Sparse] {
            let mut tr = Trainer::new(&p, &x, &y, net.clone(), 3, mode);
            let loss = tr.loss_and_gradient(&[0, 1, 2]);
            // errors ŷ − y = 0.5, −0.5, 0.5: ½·mean = 0.125; L2 = 4 + 1, ½·0.6·5/3 = 0.5.
            assert!(close(loss, 0.625, 1e-15), "{mode:?}: loss {loss}");
            // (Xᵀδ + αW)/m = ([1, −0.5] + [1.2, −0.6])/3; bias Σδ/m = 0.5/3.
            assert_all_close(&format!("{mode:?}: gradient"), &tr.g, &[2.2 / 3.0, -1.1 / 3.0, 0.5 / 3.0], 1e-15);
        }
    }

    #[test]
    fn epoch_loss_weights_each_batch_by_its_rows() {
        let (x, y) = random_data(5, 3, 4);
        // A rate so small the weights cannot move: every batch sees the initial net.
        let p = MlpParams {
            hidden_layer_sizes: vec![4],
            batch_size: BatchSize::Rows(2),
            max_iter: 1,
            shuffle: false,
            learning_rate_init: 1e-300,
            ..MlpParams::default()
        };
        let net = Net::glorot(&units_for(&p, 3), p.activation, &mut SeedTree::new(5).stream("init"));
        let m = train_from(&p, &x, &y, &net.theta, FirstLayer::Auto).unwrap();
        let l = |rows: &[usize]| loss_by_definition(&net, p.activation, &x, &y, rows, p.alpha);
        let want = (2.0 * l(&[0, 1]) + 2.0 * l(&[2, 3]) + l(&[4])) / 5.0;
        assert!(close(m.loss(), want, 1e-14), "epoch loss {} vs {want}", m.loss());
        assert_eq!(m.net.theta, net.theta);
    }

    #[test]
    fn one_adam_step_by_hand() {
        let p = MlpParams { learning_rate_init: 0.1, ..MlpParams::default() };
        let mut opt = Optimizer::new(&p, 2);
        let mut theta = [1.0, -2.0];
        let g = [0.5, -0.25];
        opt.step(&mut theta, &g);
        // t = 1: m = 0.1·g, v = 0.001·g², lr_t = 0.1·√(1 − 0.999)/(1 − 0.9) = √0.001,
        // Δ = −lr_t·m/(√v + ε) = −0.1·g·√0.001/(|g|·√0.001 + 1e-8): a step of ≈ 0.1 against g.
        let r = 0.001f64.sqrt();
        for i in 0..2 {
            let want = [1.0, -2.0][i] - 0.1 * g[i] * r / (g[i].abs() * r + 1e-8);
            assert!((theta[i] - want).abs() < 1e-15, "step 1, parameter {i}: {} vs {want}", theta[i]);
        }
        // scikit-learn 1.9.1's AdamOptimizer on the same numbers:
        assert_eq!(theta, [0.9000000632455132, -1.9000001264909465]);
        opt.step(&mut theta, &g);
        assert_all_close("step 2", &theta, &[0.800000107978038, -1.8000002159559554], 1e-15);
    }

    #[test]
    fn sgd_steps_by_hand() {
        let p = MlpParams { solver: Solver::Sgd, learning_rate_init: 0.1, ..MlpParams::default() };
        // Nesterov: u = 0.9·0 − 0.1·2 = −0.2, θ += 0.9·u − 0.1·2 = −0.38; then u = −0.28, θ += −0.352.
        let mut opt = Optimizer::new(&p, 1);
        let mut theta = [1.0];
        opt.step(&mut theta, &[2.0]);
        assert!(close(theta[0], 0.62, 1e-15));
        opt.step(&mut theta, &[1.0]);
        assert!(close(theta[0], 0.268, 1e-15));
        // Plain momentum: θ += u.
        let mut opt = Optimizer::new(&MlpParams { nesterovs_momentum: false, ..p.clone() }, 1);
        let mut theta = [1.0];
        opt.step(&mut theta, &[2.0]);
        opt.step(&mut theta, &[1.0]);
        assert!(close(theta[0], 0.52, 1e-15));
        // invscaling after 99 samples: 0.05/100^0.25.
        let mut opt = Optimizer::new(&MlpParams { learning_rate: LearningRate::Invscaling, learning_rate_init: 0.05, power_t: 0.25, ..p.clone() }, 1);
        opt.iteration_ends(99);
        let Optimizer::Sgd { lr, .. } = opt else { panic!("sgd") };
        assert_eq!(lr, 0.015811388300841896);
        // Only `adaptive` SGD refuses to stop, dividing the rate by 5 until it is ≤ 1e-6.
        assert!(Optimizer::new(&MlpParams::default(), 1).trigger_stopping());
        let mut opt = Optimizer::new(&MlpParams { learning_rate: LearningRate::Adaptive, learning_rate_init: 1e-5, ..p }, 1);
        assert!(!opt.trigger_stopping()); // 2e-6
        assert!(!opt.trigger_stopping()); // 4e-7
        assert!(opt.trigger_stopping());
    }

    // ---- stopping rule ---------------------------------------------------

    #[test]
    fn stopping_counter_on_a_scripted_loss_curve() {
        // tol 0.1, n_iter_no_change 2: the counter rises while loss > best − 0.1.
        let mut s = Stopper::on_loss(0.1, 2);
        let curve = [5.0, 4.95, 4.93, 4.5, 4.45, 4.44, 4.43];
        let counts = [0, 1, 2, 0, 1, 2, 3];
        let bests = [5.0, 4.95, 4.93, 4.5, 4.45, 4.44, 4.43];
        for (i, &l) in curve.iter().enumerate() {
            s.observe_loss(l);
            assert_eq!((s.count, s.best), (counts[i], bests[i]), "epoch {i}");
            assert_eq!(s.exhausted(), i == 6, "epoch {i}");
        }
        // A worse loss counts and leaves the best alone.
        s.observe_loss(9.0);
        assert_eq!((s.count, s.best), (4, 4.43));
        // On validation R² (tol 0.01, n_iter_no_change 1): the counter rises while score < best + tol.
        let mut s = Stopper::on_score(0.01, 1);
        let got: Vec<(bool, usize)> = [0.5, 0.505, 0.6, 0.6, 0.59].iter().map(|&v| (s.observe_score(v), s.count)).collect();
        assert_eq!(got, [(true, 0), (true, 1), (true, 0), (false, 1), (false, 2)]);
        assert!(s.exhausted());
        assert_eq!(s.best, 0.6);
    }

    #[test]
    fn converging_fit_stops_when_the_counter_runs_out() {
        let (x, y) = random_data(300, 4, 6);
        let p = MlpParams { hidden_layer_sizes: vec![8], tol: 1e-3, max_iter: 2000, ..MlpParams::default() };
        let m = Mlp::fit(&p, &x, &y, 3).unwrap();
        assert!(m.converged() && m.n_iter() < p.max_iter && m.n_iter() > p.n_iter_no_change, "n_iter {}", m.n_iter());
        assert_eq!(m.loss_curve().len(), m.n_iter());
        // Replaying the rule on the loss curve runs out exactly at the last epoch.
        let mut s = Stopper::on_loss(p.tol, p.n_iter_no_change);
        for (i, &l) in m.loss_curve().iter().enumerate() {
            s.observe_loss(l);
            assert_eq!(s.exhausted(), i + 1 == m.n_iter(), "epoch {}", i + 1);
        }
        assert_eq!(m.best(), m.loss_curve().iter().copied().fold(f64::INFINITY, f64::min));
        // With max_iter below that, training runs every epoch and reports no convergence.
        let short = Mlp::fit(&MlpParams { max_iter: 5, ..p }, &x, &y, 3).unwrap();
        assert_eq!((short.n_iter(), short.converged()), (5, false));
    }

    #[test]
    fn early_stopping_keeps_the_best_validation_weights() {
        let (x, y) = linear_data(400);
        let p = MlpParams { hidden_layer_sizes: vec![16], early_stopping: true, learning_rate_init: 0.01, max_iter: 300, ..MlpParams::default() };
        let seed = 11;
        let m = Mlp::fit(&p, &x, &y, seed).unwrap();
        assert_eq!(m.validation_scores().len(), m.n_iter());
        let best = m.validation_scores().iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(m.best(), best);
        // The held-out rows are the first ⌈0.1·n⌉ of the "validation" permutation;
        // the returned weights score exactly the best R² on them.
        let perm = rng::permutation(&mut SeedTree::new(seed).stream("validation"), 400);
        let val = &perm[..40];
        let pred = m.predict(&x.select_rows(val)).unwrap();
        let yv: Vec<f64> = val.iter().map(|&i| y[i]).collect();
        assert_eq!(r2(&yv, &pred), best);
        assert!(best > 0.99, "validation R² {best}");
        assert!(m.converged() && m.n_iter() < p.max_iter, "n_iter {}", m.n_iter());
        // Too few rows for a validation set of two.
        let small = Matrix::from_rows(&[[0.0], [1.0], [2.0], [3.0], [4.0], [5.0], [6.0], [7.0], [8.0], [9.0]]);
        let e = Mlp::fit(&p, &small, &[0.0; 10], 0).err().unwrap();
        assert!(matches!(&e, ModelError::Backend { message, .. } if message.contains("too small")), "{e}");
    }

    #[test]
    fn r2_matches_scikit_learn_edge_cases() {
        assert_eq!(r2(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]), 1.0);
        assert!(close(r2(&[1.0, 2.0, 3.0], &[1.0, 2.0, 4.0]), 0.5, 1e-15));
        assert_eq!(r2(&[2.0, 2.0], &[2.0, 2.0]), 1.0, "constant target, perfect");
        assert_eq!(r2(&[2.0, 2.0], &[2.0, 3.0]), 0.0, "constant target, imperfect");
        assert!(r2(&[1.0, 2.0], &[f64::NAN, 2.0]).is_nan());
    }

    // ---- learning and estimator checks -----------------------------------

    fn linear_data(n: usize) -> (Matrix, Vec<f64>) {
        let mut r = SeedTree::new(8).stream("lin");
        let x = Matrix::from_vec(n, 3, (0..n * 3).map(|_| rng::normal(&mut r)).collect());
        let y = x.iter_rows().map(|r| 1.5 * r[0] - 2.0 * r[1] + 0.5 * r[2] + 3.0).collect();
        (x, y)
    }

    #[test]
    fn learns_a_linear_function() {
        let (x, y) = linear_data(1000);
        let (xt, yt) = {
            let (a, b) = linear_data(1200);
            (a.select_rows(&(1000..1200).collect::<Vec<_>>()), b[1000..].to_vec())
        };
        let mae = |m: &MlpModel| m.predict(&xt).unwrap().iter().zip(&yt).map(|(p, t)| (p - t).abs()).sum::<f64>() / yt.len() as f64;
        // No hidden layer: a linear model trained by Adam, to near-exactness.
        let lin = MlpParams { hidden_layer_sizes: vec![], activation: Activation::Identity, learning_rate_init: 0.05, alpha: 0.0, ..MlpParams::default() };
        let m = Mlp::fit(&lin, &x, &y, 1).unwrap();
        assert!(mae(&m) < 5e-3, "linear model MAE {}", mae(&m));
        // scikit-learn's defaults (100 ReLU units): small error on unseen rows (targets span ≈ ±8).
        let m = Mlp::fit(&MlpParams::default(), &x, &y, 1).unwrap();
        assert!(mae(&m) < 0.1 && r2(&yt, &m.predict(&xt).unwrap()) > 0.998, "default MLP MAE {}", mae(&m));
    }

    #[test]
    fn same_seed_same_predictions_any_thread_count() {
        let (x, y) = random_data(500, 6, 9);
        let (xq, _) = random_data(300, 6, 10);
        let p = MlpParams { hidden_layer_sizes: vec![20, 10], max_iter: 30, ..MlpParams::default() };
        for mode in [FirstLayer::Dense, FirstLayer::Sparse] {
            let fit = |seed: u64| {
                let net = Net::glorot(&units_for(&p, 6), p.activation, &mut SeedTree::new(seed).stream("init"));
                let (mut a, mut b) = (SeedTree::new(seed).stream("shuffle"), SeedTree::new(seed).stream("validation"));
                train(&p, &x, &y, net, mode, &mut a, &mut b).unwrap()
            };
            let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
            let (m1, m2) = (one.install(|| fit(4)), two.install(|| fit(4)));
            assert_eq!(m1.net.theta, m2.net.theta, "{mode:?}: weights with 1 and 2 threads");
            assert_eq!(m1.loss_curve(), m2.loss_curve());
            let pred = two.install(|| m1.predict_batch(&xq));
            assert_eq!(one.install(|| m2.predict_batch(&xq)), pred, "{mode:?}: batch predictions");
            assert_eq!(fit(4).predict_batch(&xq), pred, "{mode:?}: refit, default pool");
            for (i, r) in xq.iter_rows().enumerate() {
                assert_eq!(m1.predict_row(r), pred[i], "{mode:?}: row {i} alone");
            }
            assert_ne!(fit(5).predict_batch(&xq), pred, "{mode:?}: another seed");
        }
        // Through the family, as the runner calls it.
        let a = Mlp::fit(&p, &x, &y, 21).unwrap().predict(&xq).unwrap();
        assert_eq!(Mlp::fit(&p, &x, &y, 21).unwrap().predict(&xq).unwrap(), a);
    }

    #[test]
    fn estimator_checks() {
        let p = MlpParams { max_iter: 20, ..MlpParams::default() };
        let mut x = Matrix::from_rows(&[[1.0, 2.0], [2.0, 1.0], [3.0, 3.0]]);
        x.set(1, 0, f64::NAN);
        assert!(matches!(Mlp::fit(&p, &x, &[1.0, 2.0, 3.0], 0), Err(ModelError::NonFinite { what: "x", row: 1, col: 0, .. })));
        x.set(1, 0, f64::INFINITY);
        assert!(matches!(Mlp::fit(&p, &x, &[1.0, 2.0, 3.0], 0), Err(ModelError::NonFinite { what: "x", .. })));
        x.set(1, 0, 2.0);
        assert!(matches!(Mlp::fit(&p, &x, &[1.0, f64::NAN, 3.0], 0), Err(ModelError::NonFinite { what: "y", row: 1, .. })));
        let one = Matrix::from_rows(&[[1.0, 2.0]]);
        assert_eq!(Mlp::fit(&p, &one, &[1.0], 0).err(), Some(ModelError::TooFewRows { family: "mlp", needed: 2, got: 1 }));
        assert_eq!(Mlp::fit(&p, &Matrix::zeros(0, 2), &[], 0).err(), Some(ModelError::Empty));
        assert!(matches!(Mlp::fit(&p, &x, &[1.0, 2.0], 0), Err(ModelError::LengthMismatch { .. })));
        // Two rows are enough.
        let m = Mlp::fit(&p, &x.select_rows(&[0, 2]), &[1.0, 3.0], 0).unwrap();
        assert!(m.predict_row(&[1.0, 2.0]).is_finite());
        // Predict validates its input.
        assert!(matches!(m.predict(&Matrix::from_rows(&[[1.0, 2.0, 3.0]])), Err(ModelError::FeatureCount { expected: 2, got: 3 })));
        assert!(matches!(m.predict(&Matrix::from_rows(&[[1.0, f64::NAN]])), Err(ModelError::NonFinite { .. })));
        // Networks too large to allocate are refused before allocating.
        let wide = MlpParams { hidden_layer_sizes: vec![65_536], ..p.clone() };
        let e = Mlp::fit(&wide, &Matrix::zeros(3, 400), &[0.0; 3], 0).err().unwrap();
        assert!(matches!(&e, ModelError::Backend { message, .. } if message.contains("too large")), "{e}");
        let e =
            Mlp::fit(&MlpParams { hidden_layer_sizes: vec![20_000], batch_size: BatchSize::Rows(2000), ..p.clone() }, &Matrix::zeros(2000, 1), &[0.0; 2000], 0)
                .err()
                .unwrap();
        assert!(matches!(&e, ModelError::Backend { message, .. } if message.contains("activations")), "{e}");
        // Targets too large for the squared error: an error, not a panic or NaN predictions.
        let (xr, _) = random_data(50, 3, 12);
        let e = Mlp::fit(&p, &xr, &[1e200; 50], 0).err().unwrap();
        assert!(matches!(&e, ModelError::Backend { family: "mlp", .. }), "{e}");
    }

    #[test]
    fn constant_target_and_one_feature() {
        let (x, _) = random_data(400, 3, 13);
        // Trained until the loss stops improving at all, a constant is learnt closely.
        let p = MlpParams { tol: 0.0, learning_rate_init: 0.01, max_iter: 500, ..MlpParams::default() };
        let worst = |m: &MlpModel, c: f64| m.predict(&x).unwrap().iter().map(|p| (p - c).abs()).fold(0.0, f64::max);
        let m = Mlp::fit(&p, &x, &[7.0; 400], 2).unwrap();
        assert!(worst(&m, 7.0) < 0.1, "constant 7: worst |ŷ − 7| = {}", worst(&m, 7.0));
        // With the defaults, tol = 1e-4 stops it early, as scikit-learn (whose worst
        // error on this kind of data is 0.14–0.23 over seeds 0–2).
        let m = Mlp::fit(&MlpParams::default(), &x, &[0.5; 400], 2).unwrap();
        assert!(m.converged() && worst(&m, 0.5) < 0.4, "constant 0.5: worst |ŷ − 0.5| = {} after {} epochs", worst(&m, 0.5), m.n_iter());
        // One feature: y = x² on [−2, 2].
        let xs: Vec<f64> = (0..400).map(|i| -2.0 + 4.0 * i as f64 / 399.0).collect();
        let x1 = Matrix::from_vec(400, 1, xs.clone());
        let y1: Vec<f64> = xs.iter().map(|v| v * v).collect();
        let m = Mlp::fit(&MlpParams { max_iter: 500, ..MlpParams::default() }, &x1, &y1, 2).unwrap();
        assert_eq!(m.n_features(), 1);
        let r = r2(&y1, &m.predict(&x1).unwrap());
        assert!(r > 0.95, "one feature R² {r}"); // a straight line would score 0
    }

    #[test]
    fn glorot_bounds_and_layout() {
        let units = [108, 100, 1];
        for (act, factor) in [(Activation::Relu, 6.0), (Activation::Logistic, 2.0)] {
            let net = Net::glorot(&units, act, &mut SeedTree::new(1).stream("init"));
            for l in 0..2 {
                let bound = (factor / (units[l] + units[l + 1]) as f64).sqrt();
                for v in net.w(l).iter().chain(net.b(l)) {
                    assert!(v.abs() < bound, "{act:?} layer {l}: {v} outside ±{bound}");
                }
                // Uniform on (−b, b): the mean of |v| is about b/2 (biases are drawn too).
                let w = net.w(l);
                let mean_abs = w.iter().map(|v| v.abs()).sum::<f64>() / w.len() as f64;
                assert!((mean_abs / bound - 0.5).abs() < 0.2, "{act:?} layer {l}: mean |w| / b = {}", mean_abs / bound);
            }
            assert!(net.b(0).iter().any(|&b| b != 0.0), "biases are initialised, not zero");
        }
        let m = Mlp::fit(&MlpParams::default(), &Matrix::from_rows(&[[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]]), &[0.0, 1.0, 2.0], 0).unwrap();
        assert_eq!(m.layer_units(), &[2, 100, 1]);
        assert_eq!((m.coefs(0).len(), m.intercepts(0).len(), m.coefs(1).len(), m.intercepts(1).len()), (200, 100, 100, 1));
    }

    // ---- YAML hyper-parameters -------------------------------------------

    fn check_yaml(src: &str) -> Result<MlpParams, ConfigError> {
        let raw: RawMlp = serde_saphyr::from_str(src).expect("parses");
        Mlp::check(&raw, &Checker::new(Path::new("t.yaml"), src), "models[0]")
    }

    /// The error's key and line.
    fn rejects(src: &str) -> (String, u64) {
        let e = check_yaml(src).expect_err(src);
        (e.key().unwrap_or("").to_string(), e.pos.line)
    }

    #[test]
    fn yaml_defaults_and_every_key() {
        assert_eq!(check_yaml("{}").unwrap(), MlpParams::default());
        let src = "hidden_layer_sizes: [64, 32]\nactivation: tanh\nsolver: sgd\nalpha: 0.5\nbatch_size: 32\nlearning_rate: adaptive\n\
                   learning_rate_init: 0.01\npower_t: 0.25\nmax_iter: 50\nshuffle: false\ntol: 0\nmomentum: 1.0\nnesterovs_momentum: false\n\
                   early_stopping: true\nvalidation_fraction: 0.2\nbeta_1: 0\nbeta_2: 0.5\nepsilon: 1e-6\nn_iter_no_change: 3\n";
        let p = check_yaml(src).unwrap();
        let want = MlpParams {
            hidden_layer_sizes: vec![64, 32],
            activation: Activation::Tanh,
            solver: Solver::Sgd,
            alpha: 0.5,
            batch_size: BatchSize::Rows(32),
            learning_rate: LearningRate::Adaptive,
            learning_rate_init: 0.01,
            power_t: 0.25,
            max_iter: 50,
            shuffle: false,
            tol: 0.0,
            momentum: 1.0,
            nesterovs_momentum: false,
            early_stopping: true,
            validation_fraction: 0.2,
            beta_1: 0.0,
            beta_2: 0.5,
            epsilon: 1e-6,
            n_iter_no_change: 3,
        };
        assert_eq!(p, want);
        assert_eq!(check_yaml("hidden_layer_sizes: 7").unwrap().hidden_layer_sizes, vec![7], "a single size");
        assert_eq!(check_yaml("hidden_layer_sizes: []").unwrap().hidden_layer_sizes, Vec::<usize>::new(), "no hidden layer");
        assert_eq!(check_yaml("batch_size: auto").unwrap().batch_size, BatchSize::Auto);
        for a in ["identity", "logistic", "relu"] {
            assert!(check_yaml(&format!("activation: {a}")).is_ok(), "{a}");
        }
        assert_eq!(check_yaml("learning_rate: invscaling").unwrap().learning_rate, LearningRate::Invscaling);
        let json = serde_json::to_value(MlpParams::default()).unwrap();
        assert_eq!((json["batch_size"].as_str(), json["activation"].as_str(), json["solver"].as_str()), (Some("auto"), Some("relu"), Some("adam")));
    }

    #[test]
    fn yaml_rejections_name_key_and_line() {
        let k = |f: &str| format!("models[0].{f}");
        let cases: Vec<(String, &str)> = vec![
            (format!("{}[1]", k("hidden_layer_sizes")), "hidden_layer_sizes: [10, 0]"),
            (format!("{}[0]", k("hidden_layer_sizes")), "hidden_layer_sizes: -3"),
            (format!("{}[0]", k("hidden_layer_sizes")), "hidden_layer_sizes: [100000]"),
            (k("hidden_layer_sizes"), "hidden_layer_sizes: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"),
            (k("hidden_layer_sizes"), "hidden_layer_sizes: [5000, 5000]"),
            (k("activation"), "activation: softmax"),
            (k("solver"), "solver: lbfgs"),
            (k("solver"), "solver: Adam"),
            (k("alpha"), "alpha: -0.1"),
            (k("alpha"), "alpha: .nan"),
            (k("batch_size"), "batch_size: 0"),
            (k("batch_size"), "batch_size: full"),
            (k("learning_rate"), "learning_rate: optimal"),
            (k("learning_rate_init"), "learning_rate_init: 0"),
            (k("power_t"), "power_t: -1"),
            (k("max_iter"), "max_iter: 0"),
            (k("max_iter"), "max_iter: 2000000"),
            (k("tol"), "tol: -1e-4"),
            (k("momentum"), "momentum: 1.5"),
            (k("validation_fraction"), "validation_fraction: 1.0"),
            (k("validation_fraction"), "early_stopping: true\nvalidation_fraction: 0"),
            (k("beta_1"), "beta_1: 1.0"),
            (k("beta_2"), "beta_2: -0.5"),
            (k("epsilon"), "epsilon: 0"),
            (k("n_iter_no_change"), "n_iter_no_change: 0"),
        ];
        for (key, src) in cases {
            let line = src.lines().count() as u64;
            assert_eq!(rejects(src), (key.clone(), line), "{src}");
        }
        let lbfgs = check_yaml("solver: lbfgs").unwrap_err().to_string();
        assert!(lbfgs.contains("t.yaml:1:9") && lbfgs.contains("lbfgs is not implemented"), "{lbfgs}");
        let msg = check_yaml("alpha: -0.1").unwrap_err().to_string();
        assert!(msg.contains("`models[0].alpha` = -0.1") && msg.contains("[0, inf)"), "{msg}");
        // Unknown keys and wrong types are the parser's errors.
        assert!(serde_saphyr::from_str::<RawMlp>("random_state: 1").is_err());
        assert!(serde_saphyr::from_str::<RawMlp>("shuffle: 3").is_err());
        assert!(serde_saphyr::from_str::<RawMlp>("max_iter: 1.5").is_err());
    }
}
