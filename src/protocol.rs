//! The evaluation protocol of §2 and §2.3.2: a seeded split into training and
//! test rows — by rows (`protocol.split: random`, the paper's) or by whole
//! flights (`by_flight`) — standardisation fitted on training rows only, and
//! k-fold cross-validation inside the training part (group k-fold by flight
//! under `by_flight`).
//!
//! Owns: which rows go where ([`plan`]), whether the rows at hand allow the
//! configured split and folds ([`check_sizes`], [`split_by_flight`],
//! [`group_kfold`]: a typed [`ProtocolError`], never a panic), the scaler, and the
//! `protocol:` YAML section (raw type, checked [`ProtocolConfig`], defaults,
//! [`check_protocol`]). Must not: fit models or compute metrics.
//!
//! # Split sizes (`split: random`)
//!
//! `n_test = floor(test_ratio · n)`, `n_train = n - n_test`. For the paper's
//! 11,703 frames and 0.25 this gives exactly its 8,778 / 2,925. (scikit-learn's
//! `train_test_split(test_size=0.25)` rounds the test part up and would give
//! 8,777 / 2,926; see `paper_tables/errata.md`.)
//!
//! A split must leave at least [`MIN_TEST_ROWS`] test rows (R² needs two values
//! to have a variance at all) and [`MIN_TRAIN_ROWS`] training rows, and every
//! cross-validation fold at least [`MIN_FOLD_ROWS`] validation rows, i.e.
//! `cv_folds ≤ n_train / 2`. These are checked where the data is, at run time
//! (`eval::run`); the configuration check repeats them for simulated sources,
//! whose row count is known from the file.
//!
//! # Permutation (`split: random`)
//!
//! As in scikit-learn's `ShuffleSplit`: a random permutation of the rows (stream
//! `split`); its first `n_test` entries are the test rows, the rest the training
//! rows, in permutation order. Folds (as scikit-learn's `KFold(shuffle=True)`):
//! a permutation of the training positions (stream `cv`) cut into k consecutive
//! folds, the first `n mod k` one row larger; each fold's rows and its
//! complement are returned in increasing order.
//!
//! # Held-out flights (`split: by_flight`)
//!
//! Consecutive frames of a flight are 5 cm / 5° apart, so a row split puts
//! near-copies of every test frame into training. `by_flight` keeps each flight
//! (the dataset's `flight` column, simulated or imported) on one side:
//!
//! 1. The distinct flight ids present, in increasing order, are permuted with
//!    the `split` stream (one `rng::permutation` of their count F).
//! 2. The test flights are the first k of that order, where k in `1..F-1` is the
//!    prefix whose frame count c_k is closest to `t = floor(test_ratio · n)` (the
//!    random split's test size), among the prefixes leaving at least
//!    [`MIN_TEST_ROWS`] test and [`MIN_TRAIN_ROWS`] training rows; on a tie the
//!    shorter prefix. So at least one flight is on each side, and the test part
//!    is as close to `t` as whole flights in the drawn order allow (on the
//!    default dataset, 11,703 frames of 195 flights, within 0.5 points of 25 %).
//! 3. Each side's rows are returned in increasing dataset order.
//!
//! Cross-validation is then group k-fold by flight: the training flights (ids in
//! increasing order) are permuted with the `cv` stream and dealt one by one to
//! the fold holding the fewest validation rows so far (on a tie the lowest fold
//! number), so folds are disjoint by flight and balanced in frames to within one
//! flight. Each fold's positions and its complement are returned in increasing
//! order, as for `random`.
//!
//! Refused at run time, naming the key and the counts: fewer than 2 flights
//! (`protocol.split`), no prefix meeting the row minima (`protocol.split`),
//! fewer training flights than `cv_folds`, and a fold with fewer than
//! [`MIN_FOLD_ROWS`] validation rows (`protocol.cv_folds`). For simulated
//! sources the configuration check refuses `flights.count` < 2 and `cv_folds`
//! above `flights.count − 1` up front. The `random` path draws exactly the
//! numbers it always drew: its results do not change.
//!
//! # Scaler arithmetic
//!
//! Mean and variance are summed plainly (the figures every valid run records);
//! only when that overflows f64 (features near ±1e308) are they recomputed on
//! the column scaled by a power of two, which is exact, so a finite column always
//! gets a finite mean and scale.

use serde::{Deserialize, Serialize};

use crate::check::{pos_of, Bound, Checker, ConfigError, Interval, Pos, Sp};
use crate::matrix::{mul_pow2, pow2_above, Matrix};
use crate::rng::{self, StreamRng};

/// Fewest test rows a split may leave.
pub const MIN_TEST_ROWS: usize = 2;
/// Fewest training rows a split may leave.
pub const MIN_TRAIN_ROWS: usize = 2;
/// Fewest validation rows a cross-validation fold may hold.
pub const MIN_FOLD_ROWS: usize = 2;

/// Why the rows at hand do not allow the configured split or folds. Each names
/// the key, the row counts and what is allowed; displayed as
/// "`key` = value: detail", like a configuration error.
#[derive(Debug, Clone, PartialEq)]
pub enum ProtocolError {
    /// Too few rows for any split.
    TooFewRows { rows: usize, test_ratio: f64 },
    /// The test part is too small.
    TooFewTest { rows: usize, test_ratio: f64, n_test: usize },
    /// The training part is too small.
    TooFewTrain { rows: usize, test_ratio: f64, n_train: usize },
    /// Folds would hold fewer than [`MIN_FOLD_ROWS`] validation rows each.
    TooManyFolds { cv_folds: usize, n_train: usize },
    /// `k < 2` passed to [`kfold`] (the configuration refuses `cv_folds: 1`).
    FoldCount { cv_folds: usize },
    /// `split: by_flight` with fewer than 2 distinct flights.
    TooFewFlights { rows: usize, flights: usize },
    /// `split: by_flight`: no prefix of the drawn flight order leaves the row minima on both sides.
    NoFlightSplit { rows: usize, flights: usize, test_ratio: f64, target: usize },
    /// Group k-fold: fewer training flights than folds.
    TooFewTrainFlights { cv_folds: usize, train_flights: usize, n_train: usize },
    /// Group k-fold: a fold with fewer than [`MIN_FOLD_ROWS`] validation rows.
    FlightFoldTooSmall { cv_folds: usize, fold: usize, fold_rows: usize, fold_flights: usize, n_train: usize, train_flights: usize },
}

impl ProtocolError {
    /// The configuration key the error is about.
    pub fn key(&self) -> &'static str {
        match self {
            ProtocolError::TooFewRows { .. } | ProtocolError::TooFewTest { .. } | ProtocolError::TooFewTrain { .. } => "protocol.test_ratio",
            ProtocolError::TooManyFolds { .. }
            | ProtocolError::FoldCount { .. }
            | ProtocolError::TooFewTrainFlights { .. }
            | ProtocolError::FlightFoldTooSmall { .. } => "protocol.cv_folds",
            ProtocolError::TooFewFlights { .. } | ProtocolError::NoFlightSplit { .. } => "protocol.split",
        }
    }

    /// The key's value, as written in messages.
    pub fn value(&self) -> String {
        match self {
            ProtocolError::TooFewRows { test_ratio, .. } | ProtocolError::TooFewTest { test_ratio, .. } | ProtocolError::TooFewTrain { test_ratio, .. } => {
                test_ratio.to_string()
            }
            ProtocolError::TooManyFolds { cv_folds, .. }
            | ProtocolError::FoldCount { cv_folds }
            | ProtocolError::TooFewTrainFlights { cv_folds, .. }
            | ProtocolError::FlightFoldTooSmall { cv_folds, .. } => cv_folds.to_string(),
            ProtocolError::TooFewFlights { .. } | ProtocolError::NoFlightSplit { .. } => format!("{:?}", SplitMode::ByFlight.name()),
        }
    }

    /// What is wrong and what is allowed (the message after "`key` = value: ").
    pub fn detail(&self) -> String {
        match *self {
            ProtocolError::TooFewRows { rows, .. } => format!(
                "{rows} row(s) cannot be split; a split needs at least {} rows ({MIN_TRAIN_ROWS} to train on, {MIN_TEST_ROWS} to test on)",
                MIN_TRAIN_ROWS + MIN_TEST_ROWS
            ),
            ProtocolError::TooFewTest { rows, n_test, .. } => {
                format!("leaves {n_test} test rows of {rows}; at least {MIN_TEST_ROWS} are needed (allowed with {rows} rows: {})", ratio_range(rows))
            }
            ProtocolError::TooFewTrain { rows, n_train, .. } => {
                format!("leaves {n_train} training rows of {rows}; at least {MIN_TRAIN_ROWS} are needed (allowed with {rows} rows: {})", ratio_range(rows))
            }
            ProtocolError::TooManyFolds { cv_folds, n_train } => format!(
                "the split leaves {n_train} training rows, too few for {cv_folds} folds of at least {MIN_FOLD_ROWS} validation rows (allowed with {n_train} training rows: {})",
                folds_range(n_train)
            ),
            ProtocolError::FoldCount { .. } => "must be 0 (no cross-validation) or at least 2".into(),
            ProtocolError::TooFewFlights { rows, flights } => format!(
                "{rows} row(s) from {flights} flight(s) (the `flight` column); a split by flight needs at least 2 flights, one to train on and one to test on (with fewer, only `random` is allowed)"
            ),
            ProtocolError::NoFlightSplit { rows, flights, test_ratio, target } => format!(
                "no test part of whole flights in the drawn order of the {flights} flights leaves at least {MIN_TEST_ROWS} test and {MIN_TRAIN_ROWS} training rows of {rows} (`protocol.test_ratio` = {test_ratio} asks for {target} test rows); more or smaller flights, another seed or `random` are needed"
            ),
            ProtocolError::TooFewTrainFlights { cv_folds, train_flights, n_train } => format!(
                "the split by flight leaves {train_flights} training flight(s) ({n_train} rows), too few for {cv_folds} folds of whole flights (allowed with {train_flights} training flights: {})",
                flight_folds_range(train_flights)
            ),
            ProtocolError::FlightFoldTooSmall { cv_folds, fold, fold_rows, fold_flights, n_train, train_flights } => format!(
                "dealing the {train_flights} training flights ({n_train} rows) to {cv_folds} folds leaves fold {fold} with {fold_flights} flight(s) and {fold_rows} validation row(s); every fold needs at least {MIN_FOLD_ROWS} validation rows (fewer folds make larger ones)"
            ),
        }
    }
}

impl std::fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` = {}: {}", self.key(), self.value(), self.detail())
    }
}

impl std::error::Error for ProtocolError {}

/// The test ratios that leave enough rows of both kinds among `n`, as text.
fn ratio_range(n: usize) -> String {
    if n < MIN_TRAIN_ROWS + MIN_TEST_ROWS {
        return "none".into();
    }
    // floor(r·n + 1e-9) ≥ 2 and ≤ n − 2; shown rounded inwards to 4 decimals.
    let lo = (MIN_TEST_ROWS as f64 / n as f64 * 1e4).ceil() / 1e4;
    let hi = ((n - MIN_TRAIN_ROWS + 1) as f64 / n as f64 * 1e4).floor() / 1e4;
    format!("{lo} <= test_ratio < {hi}")
}

/// The fold counts `n_train` training rows allow, as text.
fn folds_range(n_train: usize) -> String {
    let max = n_train / MIN_FOLD_ROWS;
    if max < 2 {
        "only 0, no cross-validation".into()
    } else if max == 2 {
        "0 (no cross-validation) or 2".into()
    } else {
        format!("0 (no cross-validation) or 2 to {max}")
    }
}

/// The fold counts group k-fold over `train_flights` flights allows, as text.
fn flight_folds_range(train_flights: usize) -> String {
    match train_flights {
        0 | 1 => "only 0, no cross-validation".into(),
        2 => "0 (no cross-validation) or 2".into(),
        t => format!("0 (no cross-validation) or 2 to {t}, if every fold gets {MIN_FOLD_ROWS} rows"),
    }
}

/// `(n_train, n_test)` for `n` rows (no checks; see [`check_sizes`]).
pub fn split_sizes(n: usize, test_ratio: f64) -> (usize, usize) {
    let n_test = ((test_ratio * n as f64) + 1e-9).floor() as usize;
    let n_test = n_test.min(n);
    (n - n_test, n_test)
}

/// `(n_train, n_test)` for `n` rows, if the split leaves enough rows of both
/// kinds and `cv_folds` (0 = none) folds of the training rows hold at least
/// [`MIN_FOLD_ROWS`] validation rows each.
pub fn check_sizes(n: usize, test_ratio: f64, cv_folds: usize) -> Result<(usize, usize), ProtocolError> {
    if n < MIN_TRAIN_ROWS + MIN_TEST_ROWS {
        return Err(ProtocolError::TooFewRows { rows: n, test_ratio });
    }
    let (n_train, n_test) = split_sizes(n, test_ratio);
    if n_test < MIN_TEST_ROWS {
        return Err(ProtocolError::TooFewTest { rows: n, test_ratio, n_test });
    }
    if n_train < MIN_TRAIN_ROWS {
        return Err(ProtocolError::TooFewTrain { rows: n, test_ratio, n_train });
    }
    check_folds(n_train, cv_folds)?;
    Ok((n_train, n_test))
}

/// `cv_folds` folds over `n_train` rows: 0, or 2 … `n_train / MIN_FOLD_ROWS`.
fn check_folds(n_train: usize, cv_folds: usize) -> Result<(), ProtocolError> {
    match cv_folds {
        0 => Ok(()),
        1 => Err(ProtocolError::FoldCount { cv_folds }),
        k if n_train / k < MIN_FOLD_ROWS => Err(ProtocolError::TooManyFolds { cv_folds: k, n_train }),
        _ => Ok(()),
    }
}

/// Row indices of a train/test split.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    pub train: Vec<usize>,
    pub test: Vec<usize>,
}

/// A seeded shuffle split of `n` rows.
pub fn train_test_split(n: usize, test_ratio: f64, rng: &mut StreamRng) -> Split {
    let (_, n_test) = split_sizes(n, test_ratio);
    let perm = rng::permutation(rng, n);
    Split { test: perm[..n_test].to_vec(), train: perm[n_test..].to_vec() }
}

/// `k` folds over positions `0..n`: each `Split` holds positions (not row ids).
/// Refused unless `2 <= k` and every fold holds at least [`MIN_FOLD_ROWS`] rows.
pub fn kfold(n: usize, k: usize, rng: &mut StreamRng) -> Result<Vec<Split>, ProtocolError> {
    if k == 0 {
        return Err(ProtocolError::FoldCount { cv_folds: k });
    }
    check_folds(n, k)?;
    let perm = rng::permutation(rng, n);
    let (base, extra) = (n / k, n % k);
    let mut out = Vec::with_capacity(k);
    let mut start = 0;
    for f in 0..k {
        let size = base + usize::from(f < extra);
        let mut in_test = vec![false; n];
        for &i in &perm[start..start + size] {
            in_test[i] = true;
        }
        let test: Vec<usize> = (0..n).filter(|&i| in_test[i]).collect();
        let train: Vec<usize> = (0..n).filter(|&i| !in_test[i]).collect();
        out.push(Split { train, test });
        start += size;
    }
    Ok(out)
}

/// The distinct values of `ids` in increasing order, with how many times each occurs.
fn groups(ids: &[u32]) -> Vec<(u32, usize)> {
    let mut count: std::collections::BTreeMap<u32, usize> = std::collections::BTreeMap::new();
    for &f in ids {
        *count.entry(f).or_insert(0) += 1;
    }
    count.into_iter().collect()
}

/// A split by whole flights of the rows whose flight ids are `flight` (see
/// "Held-out flights" in the module docs). Also returns how many flights are on
/// each side, `(train, test)`.
pub fn split_by_flight(flight: &[u32], test_ratio: f64, rng: &mut StreamRng) -> Result<(Split, (usize, usize)), ProtocolError> {
    let n = flight.len();
    if n < MIN_TRAIN_ROWS + MIN_TEST_ROWS {
        return Err(ProtocolError::TooFewRows { rows: n, test_ratio });
    }
    let g = groups(flight);
    if g.len() < 2 {
        return Err(ProtocolError::TooFewFlights { rows: n, flights: g.len() });
    }
    let perm = rng::permutation(rng, g.len());
    let (_, target) = split_sizes(n, test_ratio);
    // The prefix k (1 ≤ k ≤ F − 1) whose frame count is closest to the target.
    let mut best: Option<(usize, usize)> = None; // (k, distance)
    let mut c = 0usize;
    for (k, &i) in perm[..g.len() - 1].iter().enumerate() {
        c += g[i].1;
        if c < MIN_TEST_ROWS || n - c < MIN_TRAIN_ROWS {
            continue;
        }
        let d = c.abs_diff(target);
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((k + 1, d));
        }
    }
    let Some((k, _)) = best else {
        return Err(ProtocolError::NoFlightSplit { rows: n, flights: g.len(), test_ratio, target });
    };
    let test_ids: std::collections::BTreeSet<u32> = perm[..k].iter().map(|&i| g[i].0).collect();
    let (test, train): (Vec<usize>, Vec<usize>) = (0..n).partition(|&r| test_ids.contains(&flight[r]));
    Ok((Split { train, test }, (g.len() - k, k)))
}

/// Group k-fold over positions `0..groups.len()`, position `i` belonging to
/// flight `groups[i]` (see "Held-out flights" in the module docs): each `Split`
/// holds positions, disjoint by flight. Refused unless `2 <= k`, there are at
/// least `k` flights and every fold holds at least [`MIN_FOLD_ROWS`] rows.
pub fn group_kfold(groups_of: &[u32], k: usize, rng: &mut StreamRng) -> Result<Vec<Split>, ProtocolError> {
    if k < 2 {
        return Err(ProtocolError::FoldCount { cv_folds: k });
    }
    let n = groups_of.len();
    let g = groups(groups_of);
    if g.len() < k {
        return Err(ProtocolError::TooFewTrainFlights { cv_folds: k, train_flights: g.len(), n_train: n });
    }
    let perm = rng::permutation(rng, g.len());
    let (mut rows, mut flights) = (vec![0usize; k], vec![0usize; k]);
    let mut fold_of = std::collections::BTreeMap::new();
    for &i in &perm {
        // The fold with the fewest rows so far; the lowest index on a tie.
        let f = (0..k).min_by_key(|&f| (rows[f], f)).unwrap_or(0);
        rows[f] += g[i].1;
        flights[f] += 1;
        fold_of.insert(g[i].0, f);
    }
    if let Some(f) = (0..k).find(|&f| rows[f] < MIN_FOLD_ROWS) {
        return Err(ProtocolError::FlightFoldTooSmall {
            cv_folds: k,
            fold: f,
            fold_rows: rows[f],
            fold_flights: flights[f],
            n_train: n,
            train_flights: g.len(),
        });
    }
    let fold_at: Vec<usize> = groups_of.iter().map(|id| fold_of.get(id).copied().unwrap_or(0)).collect();
    Ok((0..k)
        .map(|f| {
            let (test, train) = (0..n).partition(|&i| fold_at[i] == f);
            Split { train, test }
        })
        .collect())
}

/// Which rows a run trains and tests on: the split (row indices) and the
/// cross-validation folds (row indices too, each a split of `split.train`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    pub split: Split,
    pub folds: Vec<Split>,
    /// `(training, test)` flights, under `split: by_flight`.
    pub flights: Option<(usize, usize)>,
}

/// The split and folds `p` asks for, of the rows whose flight ids are `flight`
/// (one per row), drawn from the `split` and `cv` streams; or why the rows do
/// not allow them. `split: random` ignores the flight ids and draws exactly as
/// [`check_sizes`], [`train_test_split`] and [`kfold`] always did.
pub fn plan(p: &ProtocolConfig, flight: &[u32], split_rng: &mut StreamRng, cv_rng: &mut StreamRng) -> Result<Plan, ProtocolError> {
    let n = flight.len();
    let (split, flights) = match p.split {
        SplitMode::Random => {
            check_sizes(n, p.test_ratio, p.cv_folds)?;
            (train_test_split(n, p.test_ratio, split_rng), None)
        }
        SplitMode::ByFlight => {
            let (s, f) = split_by_flight(flight, p.test_ratio, split_rng)?;
            (s, Some(f))
        }
    };
    let mut folds = Vec::new();
    if p.cv_folds >= 2 {
        let positions = match p.split {
            SplitMode::Random => kfold(split.train.len(), p.cv_folds, cv_rng)?,
            SplitMode::ByFlight => {
                let ids: Vec<u32> = split.train.iter().map(|&r| flight[r]).collect();
                group_kfold(&ids, p.cv_folds, cv_rng)?
            }
        };
        for f in positions {
            let rows = |pos: &[usize]| pos.iter().map(|&i| split.train[i]).collect::<Vec<usize>>();
            folds.push(Split { train: rows(&f.train), test: rows(&f.test) });
        }
    }
    Ok(Plan { split, folds, flights })
}

/// Per-column standardisation `(x - mean) / scale`, as scikit-learn's
/// `StandardScaler`: population standard deviation; a column whose deviation is
/// (numerically) zero gets scale 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Scaler {
    pub mean: Vec<f64>,
    pub scale: Vec<f64>,
}

impl Scaler {
    /// Fit on `x` (the training rows only). Every finite column gets a finite
    /// mean and scale (see "Scaler arithmetic" in the module docs).
    pub fn fit(x: &Matrix) -> Scaler {
        let (n, p) = (x.rows(), x.cols());
        let mut mean = vec![0.0; p];
        for r in x.iter_rows() {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v;
            }
        }
        for m in &mut mean {
            *m /= n.max(1) as f64;
        }
        let mut var = vec![0.0; p];
        for r in x.iter_rows() {
            for j in 0..p {
                let d = r[j] - mean[j];
                var[j] += d * d;
            }
        }
        let mut sd: Vec<f64> = var.iter().map(|v| (v / n.max(1) as f64).sqrt()).collect();
        for j in 0..p {
            if !(mean[j].is_finite() && sd[j].is_finite()) {
                (mean[j], sd[j]) = scaled_moments(x, j);
            }
        }
        let scale = sd.into_iter().map(|s| if s < 10.0 * f64::EPSILON { 1.0 } else { s }).collect();
        Scaler { mean, scale }
    }

    /// The identity scaler (for `standardize: false`).
    pub fn identity(p: usize) -> Scaler {
        Scaler { mean: vec![0.0; p], scale: vec![1.0; p] }
    }

    pub fn transform(&self, x: &Matrix) -> Matrix {
        let mut out = x.clone();
        for i in 0..out.rows() {
            self.transform_row(out.row_mut(i));
        }
        out
    }

    /// `(v - mean) / scale` per value; a difference that overflows is taken in
    /// halves. A result that is still infinite is a value too far from the
    /// training rows for f64 (the caller reports it, see `eval::run`).
    pub fn transform_row(&self, row: &mut [f64]) {
        for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.scale) {
            let z = (*v - m) / s;
            *v = if z.is_finite() || !v.is_finite() { z } else { (*v * 0.5 - m * 0.5) / s * 2.0 };
        }
    }
}

/// Mean and population standard deviation of column `j`, computed on the
/// column multiplied by a power of two that brings its largest magnitude below
/// 1 (exact, bar the underflow of values far smaller than the largest), then
/// scaled back: for columns whose plain sums overflow.
fn scaled_moments(x: &Matrix, j: usize) -> (f64, f64) {
    let n = x.rows().max(1) as f64;
    let amax = x.iter_rows().fold(0.0f64, |a, r| a.max(r[j].abs()));
    if amax == 0.0 || !amax.is_finite() {
        // All zeros, or a non-finite value (which models refuse): nothing to rescue.
        return if amax == 0.0 { (0.0, 0.0) } else { (f64::NAN, f64::NAN) };
    }
    let e = pow2_above(amax);
    let mean_s = x.iter_rows().map(|r| mul_pow2(r[j], -e)).sum::<f64>() / n;
    let var_s = x.iter_rows().map(|r| (mul_pow2(r[j], -e) - mean_s).powi(2)).sum::<f64>() / n;
    (mul_pow2(mean_s, e), mul_pow2(var_s.sqrt(), e))
}

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones 2023, 7(1):3.
pub mod defaults {

    /// §2: "The dataset was split into 75% training and 25% testing".
    pub const TEST_RATIO: f64 = 0.25;
    /// §2.3.2: k-fold cross-validation; k = 5 is scikit-learn's `cross_val_score` default.
    pub const CV_FOLDS: usize = 5;
    /// §2: the paper splits rows at random ("split into 75% training and 25% testing").
    pub const SPLIT: super::SplitMode = super::SplitMode::Random;
}

/// How rows are split into training and test parts (`protocol.split`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitMode {
    /// Rows at random (the paper's protocol; consecutive frames of a flight land on both sides).
    #[default]
    Random,
    /// Whole flights on one side; cross-validation is group k-fold by flight.
    ByFlight,
}

impl SplitMode {
    pub const ALL: [SplitMode; 2] = [SplitMode::Random, SplitMode::ByFlight];

    /// The YAML name.
    pub fn name(self) -> &'static str {
        match self {
            SplitMode::Random => "random",
            SplitMode::ByFlight => "by_flight",
        }
    }
}

/// Evaluation protocol (§2, §2.3.2).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolConfig {
    pub split: SplitMode,
    pub test_ratio: f64,
    pub standardize: bool,
    /// 0 = no cross-validation.
    pub cv_folds: usize,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig { split: defaults::SPLIT, test_ratio: defaults::TEST_RATIO, standardize: true, cv_folds: defaults::CV_FOLDS }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProtocol {
    pub split: Option<Sp<String>>,
    pub test_ratio: Option<Sp<f64>>,
    pub standardize: Option<Sp<bool>>,
    pub cv_folds: Option<Sp<i64>>,
}

pub fn check_protocol(raw: Option<&RawProtocol>, ck: &Checker) -> Result<ProtocolConfig, ConfigError> {
    use defaults as d;
    let empty = RawProtocol::default();
    let r = raw.unwrap_or(&empty);
    let names = SplitMode::ALL.map(SplitMode::name);
    let split_name = ck.choice("protocol.split", &r.split, d::SPLIT.name(), &names)?;
    let split = SplitMode::ALL.into_iter().find(|m| m.name() == split_name).unwrap_or(d::SPLIT);
    let test_ratio = ck.f64_in("protocol.test_ratio", &r.test_ratio, d::TEST_RATIO, Interval::new(Bound::Excl(0.0), Bound::Excl(1.0)))?;
    let standardize = ck.bool_or(&r.standardize, true);
    let cv_folds = ck.count_in("protocol.cv_folds", &r.cv_folds, d::CV_FOLDS, 0, 100)?;
    if cv_folds == 1 {
        let p = r.cv_folds.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("protocol.cv_folds", p, 1, "must be 0 (no cross-validation) or an integer in [2, 100]"));
    }
    Ok(ProtocolConfig { split, test_ratio, standardize, cv_folds })
}

/// The split and the folds must leave rows to train and to test on. For a
/// simulated source the row count (`flights.samples`) and the number of flights
/// (`flights.count`) are known here, so the rules that follow from them are
/// applied now, pointing at the key in the file: under `split: random` those of
/// `protocol::check_sizes`; under `by_flight` at least 4 rows, at least 2
/// flights and `cv_folds` at most `flights.count − 1` (one flight at least is
/// held out). `eval::run` applies the full rules again to the rows and flights
/// actually present (the only check a `dataset:` source gets).
pub fn check_protocol_fits(p: &ProtocolConfig, samples: usize, flights: usize, raw: Option<&RawProtocol>, ck: &Checker) -> Result<(), ConfigError> {
    let (e, counts) = match p.split {
        SplitMode::Random => match check_sizes(samples, p.test_ratio, p.cv_folds) {
            Ok(_) => return Ok(()),
            Err(e) => (e, format!("`flights.samples` = {samples}")),
        },
        SplitMode::ByFlight => {
            let counts = format!("`flights.samples` = {samples}, `flights.count` = {flights}");
            let train_flights = flights.saturating_sub(1);
            if samples < MIN_TRAIN_ROWS + MIN_TEST_ROWS {
                (ProtocolError::TooFewRows { rows: samples, test_ratio: p.test_ratio }, counts)
            } else if flights < 2 {
                (ProtocolError::TooFewFlights { rows: samples, flights }, counts)
            } else if p.cv_folds >= 2 && train_flights < p.cv_folds {
                let e = ProtocolError::TooFewTrainFlights { cv_folds: p.cv_folds, train_flights, n_train: samples };
                let detail = format!(
                    "{flights} flights leave at most {train_flights} training flights beside one held out, too few for {} folds of whole flights (allowed with {flights} flights: {})",
                    p.cv_folds,
                    flight_folds_range(train_flights)
                );
                let pos = raw.and_then(|r| r.cv_folds.as_ref()).map_or(Pos::UNKNOWN, pos_of);
                return Err(ck.invalid(e.key(), pos, e.value(), format!("{detail} ({counts})")));
            } else {
                return Ok(());
            }
        }
    };
    let pos = match e.key() {
        "protocol.cv_folds" => raw.and_then(|r| r.cv_folds.as_ref()).map_or(Pos::UNKNOWN, pos_of),
        "protocol.split" => raw.and_then(|r| r.split.as_ref()).map_or(Pos::UNKNOWN, pos_of),
        _ => raw.and_then(|r| r.test_ratio.as_ref()).map_or(Pos::UNKNOWN, pos_of),
    };
    Err(ck.invalid(e.key(), pos, e.value(), format!("{} ({counts})", e.detail())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;

    #[test]
    fn paper_split_sizes() {
        assert_eq!(split_sizes(11_703, 0.25), (8_778, 2_925));
        assert_eq!(split_sizes(100, 0.25), (75, 25));
        assert_eq!(split_sizes(10, 0.05), (10, 0));
        let s = train_test_split(11_703, 0.25, &mut SeedTree::new(1).stream("split"));
        assert_eq!((s.train.len(), s.test.len()), (8_778, 2_925));
        let mut all: Vec<usize> = s.train.iter().chain(&s.test).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..11_703).collect::<Vec<_>>());
    }

    #[test]
    fn split_is_seeded() {
        let a = train_test_split(500, 0.25, &mut SeedTree::new(1).stream("split"));
        let b = train_test_split(500, 0.25, &mut SeedTree::new(1).stream("split"));
        let c = train_test_split(500, 0.25, &mut SeedTree::new(2).stream("split"));
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn folds_partition_the_rows() {
        let folds = kfold(23, 5, &mut SeedTree::new(3).stream("folds")).unwrap();
        let sizes: Vec<usize> = folds.iter().map(|f| f.test.len()).collect();
        assert_eq!(sizes, [5, 5, 5, 4, 4]);
        let mut seen = [0; 23];
        for f in &folds {
            assert_eq!(f.train.len() + f.test.len(), 23);
            assert!(f.test.iter().all(|t| !f.train.contains(t)));
            assert!(f.train.windows(2).all(|w| w[0] < w[1]));
            for &t in &f.test {
                seen[t] += 1;
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "every row is tested exactly once");
    }

    #[test]
    fn sizes_are_checked_with_typed_errors() {
        assert_eq!(check_sizes(11_703, 0.25, 5), Ok((8_778, 2_925)));
        assert_eq!(check_sizes(8, 0.25, 3), Ok((6, 2)));
        // 15 rows at 1 %: no test rows (the run used to report R² 1 with NaN MAE).
        let e = check_sizes(15, 0.01, 0).unwrap_err();
        assert_eq!(e, ProtocolError::TooFewTest { rows: 15, test_ratio: 0.01, n_test: 0 });
        assert_eq!(e.key(), "protocol.test_ratio");
        assert_eq!(
            e.to_string(),
            "`protocol.test_ratio` = 0.01: leaves 0 test rows of 15; at least 2 are needed (allowed with 15 rows: 0.1334 <= test_ratio < 0.9333)"
        );
        // The stated bounds are allowed, and just outside them is not.
        assert!(check_sizes(15, 0.1334, 0).is_ok() && check_sizes(15, 0.9333, 0).is_ok());
        assert!(check_sizes(15, 0.1333, 0).is_err() && check_sizes(15, 0.9334, 0).is_err());
        // One test row is refused too: R² is undefined on one value.
        assert!(matches!(check_sizes(10, 0.1, 0), Err(ProtocolError::TooFewTest { n_test: 1, .. })));
        assert!(matches!(check_sizes(10, 0.95, 0), Err(ProtocolError::TooFewTrain { n_train: 1, .. })));
        let e = check_sizes(3, 0.5, 0).unwrap_err();
        assert_eq!(e, ProtocolError::TooFewRows { rows: 3, test_ratio: 0.5 });
        assert!(e.to_string().contains("3 row(s) cannot be split; a split needs at least 4 rows"), "{e}");
        // Folds: 8 rows at 0.25 leave 6 training rows → at most 3 folds of 2.
        let e = check_sizes(8, 0.25, 5).unwrap_err();
        assert_eq!(e, ProtocolError::TooManyFolds { cv_folds: 5, n_train: 6 });
        assert_eq!(e.key(), "protocol.cv_folds");
        assert!(e.to_string().starts_with("`protocol.cv_folds` = 5: the split leaves 6 training rows"), "{e}");
        assert!(e.to_string().ends_with("(allowed with 6 training rows: 0 (no cross-validation) or 2 to 3)"), "{e}");
        assert!(check_sizes(8, 0.25, 4).is_err() && check_sizes(8, 0.25, 0).is_ok());
        let e = check_sizes(8, 0.5, 5).unwrap_err();
        assert!(e.to_string().ends_with("(allowed with 4 training rows: 0 (no cross-validation) or 2)"), "{e}");
        let e = check_sizes(5, 0.4, 2).unwrap_err();
        assert!(e.to_string().ends_with("(allowed with 3 training rows: only 0, no cross-validation)"), "{e}");
        assert_eq!(check_sizes(100, 0.25, 1).unwrap_err().key(), "protocol.cv_folds");
    }

    #[test]
    fn kfold_refuses_instead_of_panicking() {
        let mut r = SeedTree::new(3).stream("folds");
        // Fewer training rows than folds: the panic of issue 9 §2.1.
        assert_eq!(kfold(3, 5, &mut r), Err(ProtocolError::TooManyFolds { cv_folds: 5, n_train: 3 }));
        assert_eq!(kfold(9, 5, &mut r), Err(ProtocolError::TooManyFolds { cv_folds: 5, n_train: 9 }), "a fold of 1 validation row");
        assert_eq!(kfold(10, 1, &mut r), Err(ProtocolError::FoldCount { cv_folds: 1 }));
        assert_eq!(kfold(10, 0, &mut r), Err(ProtocolError::FoldCount { cv_folds: 0 }));
        assert_eq!(kfold(0, 2, &mut r).unwrap_err().key(), "protocol.cv_folds");
        let folds = kfold(10, 5, &mut r).unwrap();
        assert!(folds.iter().all(|f| f.test.len() == 2 && f.train.len() == 8));
    }

    #[test]
    fn the_random_split_draws_what_it_always_drew() {
        // Known answer (seed 2023, 10 rows at 0.3, then 3 folds of the 7 training
        // positions), pinned before `split: by_flight` existed: the paper's path
        // must not consume random numbers differently.
        let seeds = SeedTree::new(2023);
        let s = train_test_split(10, 0.3, &mut seeds.stream("split"));
        assert_eq!((s.test.as_slice(), s.train.as_slice()), (&[0, 5, 7][..], &[4, 2, 3, 1, 9, 6, 8][..]));
        let f = kfold(7, 3, &mut seeds.stream("cv")).unwrap();
        let tests: Vec<Vec<usize>> = f.iter().map(|x| x.test.clone()).collect();
        assert_eq!(tests, [vec![1, 4, 5], vec![2, 3], vec![0, 6]]);
        // `plan` with `split: random` is exactly that composition (folds as rows),
        // whatever the flight column says.
        let p = ProtocolConfig { cv_folds: 3, test_ratio: 0.3, ..ProtocolConfig::default() };
        let flights = [0, 0, 0, 0, 0, 1, 1, 1, 1, 1];
        let got = plan(&p, &flights, &mut seeds.stream("split"), &mut seeds.stream("cv")).unwrap();
        assert_eq!(got.split, s);
        let want: Vec<Vec<usize>> = tests.iter().map(|t| t.iter().map(|&i| s.train[i]).collect()).collect();
        assert_eq!(got.folds.iter().map(|f| f.test.clone()).collect::<Vec<_>>(), want);
        assert_eq!(got.folds[0].train, [4, 3, 1, 8], "fold training rows: the other positions, as rows");
        assert_eq!(got.flights, None);
        // On the paper's size too.
        let p = ProtocolConfig::default();
        let ids = vec![0u32; 11_703];
        let got = plan(&p, &ids, &mut seeds.stream("split"), &mut seeds.stream("cv")).unwrap();
        assert_eq!(got.split, train_test_split(11_703, 0.25, &mut seeds.stream("split")));
        let k = kfold(8_778, 5, &mut seeds.stream("cv")).unwrap();
        assert!(got.folds.iter().zip(&k).all(|(g, k)| g.test.iter().copied().eq(k.test.iter().map(|&i| got.split.train[i]))));
    }

    /// The default dataset's flight column (11,703 frames of 195 contributing flights; simulated in well under a second).
    fn paper_flights() -> Vec<u32> {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/paper.yaml");
        let exp = crate::config::load(&path).unwrap();
        let sim = exp.sim().unwrap();
        let out = crate::generate::simulate(&SeedTree::new(exp.seed), sim, &exp.features, &|| {}).unwrap();
        out.dataset.flight
    }

    fn by_flight(cv_folds: usize) -> ProtocolConfig {
        ProtocolConfig { split: SplitMode::ByFlight, cv_folds, ..ProtocolConfig::default() }
    }

    fn flight_set(flight: &[u32], rows: &[usize]) -> std::collections::BTreeSet<u32> {
        rows.iter().map(|&r| flight[r]).collect()
    }

    #[test]
    fn by_flight_holds_out_whole_flights_at_the_test_ratio() {
        let flight = paper_flights();
        let n = flight.len();
        assert_eq!((n, groups(&flight).len()), (11_703, 195));
        for seed in [2023, 1, 7, 42, 99] {
            let seeds = SeedTree::new(seed);
            let got = plan(&by_flight(5), &flight, &mut seeds.stream("split"), &mut seeds.stream("cv")).unwrap();
            let (train, test) = (flight_set(&flight, &got.split.train), flight_set(&flight, &got.split.test));
            assert!(train.is_disjoint(&test), "seed {seed}: a flight on both sides");
            assert_eq!(got.flights, Some((train.len(), test.len())));
            assert_eq!(train.len() + test.len(), 195);
            // Every row once, each side in increasing order.
            assert_eq!(got.split.train.len() + got.split.test.len(), n);
            assert!(got.split.train.windows(2).all(|w| w[0] < w[1]) && got.split.test.windows(2).all(|w| w[0] < w[1]));
            let share = got.split.test.len() as f64 / n as f64;
            assert!((share - 0.25).abs() <= 0.005, "seed {seed}: test share {share}");
            assert!((share - 0.25).abs() <= 0.02, "the acceptance bound of issue 11");
        }
    }

    #[test]
    fn the_test_flights_are_the_closest_prefix_of_the_drawn_order() {
        // 6 flights of 1, 2, 4, 8, 16 and 32 rows (63 rows; 0.25 asks for 15).
        let flight: Vec<u32> = (0..6u32).flat_map(|f| std::iter::repeat_n(f * 10, 1 << f)).collect();
        for seed in 0..20 {
            let (s, (ntr, nte)) = split_by_flight(&flight, 0.25, &mut SeedTree::new(seed).stream("split")).unwrap();
            // The same draw, by hand: ids in increasing order, permuted, every prefix of 1..=5 flights.
            let perm = rng::permutation(&mut SeedTree::new(seed).stream("split"), 6);
            let sizes: Vec<usize> = perm.iter().map(|&i| 1usize << i).collect();
            let prefix = |k: usize| sizes[..k].iter().sum::<usize>();
            let ok = |k: usize| prefix(k) >= MIN_TEST_ROWS && 63 - prefix(k) >= MIN_TRAIN_ROWS;
            let k = (1..6).filter(|&k| ok(k)).min_by_key(|&k| (prefix(k).abs_diff(15), k)).unwrap();
            assert_eq!((nte, ntr), (k, 6 - k), "seed {seed}");
            let want: std::collections::BTreeSet<u32> = perm[..k].iter().map(|&i| i as u32 * 10).collect();
            assert_eq!(flight_set(&flight, &s.test), want, "seed {seed}");
            assert_eq!(s.test.len(), prefix(k));
        }
    }

    #[test]
    fn group_folds_are_disjoint_by_flight_and_cover_the_training_rows() {
        let flight = paper_flights();
        let seeds = SeedTree::new(2023);
        let got = plan(&by_flight(5), &flight, &mut seeds.stream("split"), &mut seeds.stream("cv")).unwrap();
        assert_eq!(got.folds.len(), 5);
        let largest = groups(&flight).iter().map(|g| g.1).max().unwrap();
        let mut seen = vec![0u8; flight.len()];
        let sizes: Vec<usize> = got.folds.iter().map(|f| f.test.len()).collect();
        for (i, f) in got.folds.iter().enumerate() {
            for &r in &f.test {
                seen[r] += 1;
            }
            // Training rows of a fold: the other folds' validation rows, in increasing order.
            let mut rest: Vec<usize> = got.folds.iter().enumerate().filter(|(j, _)| *j != i).flat_map(|(_, g)| g.test.clone()).collect();
            rest.sort_unstable();
            assert_eq!(f.train, rest);
            assert!(flight_set(&flight, &f.train).is_disjoint(&flight_set(&flight, &f.test)), "fold {i}: a flight on both sides");
            for g in &got.folds[i + 1..] {
                assert!(flight_set(&flight, &f.test).is_disjoint(&flight_set(&flight, &g.test)), "two folds share a flight");
            }
        }
        let covered: Vec<usize> = (0..flight.len()).filter(|&r| seen[r] == 1).collect();
        assert_eq!(covered, got.split.train, "every training row validated exactly once, no test row");
        assert!(seen.iter().all(|&c| c <= 1));
        // Dealt to the emptiest fold: balanced in frames to within one flight.
        assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= largest, "{sizes:?}");
    }

    #[test]
    fn by_flight_is_seeded() {
        let flight: Vec<u32> = (0..400u32).map(|i| i / 10).collect();
        let draw = |seed| plan(&by_flight(3), &flight, &mut SeedTree::new(seed).stream("split"), &mut SeedTree::new(seed).stream("cv")).unwrap();
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5).split, draw(6).split);
        // Only the flight ids matter, not their order in the file or their values.
        let renamed: Vec<u32> = flight.iter().map(|f| f * 1000 + 7).collect();
        let a = draw(5);
        let b = plan(&by_flight(3), &renamed, &mut SeedTree::new(5).stream("split"), &mut SeedTree::new(5).stream("cv")).unwrap();
        assert_eq!(a, b);
        // 40 flights of 10 rows at 0.25: exactly 10 test flights.
        assert_eq!((a.split.test.len(), a.flights), (100, Some((30, 10))));
        assert!(a.folds.iter().all(|f| f.test.len() == 100), "30 equal flights in 3 folds");
    }

    #[test]
    fn impossible_flight_splits_are_typed_errors() {
        let mut r = SeedTree::new(3).stream("split");
        // One flight: nothing to hold out.
        let e = split_by_flight(&[4; 12], 0.25, &mut r).unwrap_err();
        assert_eq!(e, ProtocolError::TooFewFlights { rows: 12, flights: 1 });
        assert_eq!(
            e.to_string(),
            "`protocol.split` = \"by_flight\": 12 row(s) from 1 flight(s) (the `flight` column); a split by flight needs at least 2 flights, one to train on and one to test on (with fewer, only `random` is allowed)"
        );
        assert_eq!(split_by_flight(&[0, 1, 1], 0.5, &mut r).unwrap_err(), ProtocolError::TooFewRows { rows: 3, test_ratio: 0.5 });
        // Two flights of 1 and 5 rows: either order leaves one row on a side.
        let e = split_by_flight(&[0, 1, 1, 1, 1, 1], 0.25, &mut r).unwrap_err();
        assert_eq!(e, ProtocolError::NoFlightSplit { rows: 6, flights: 2, test_ratio: 0.25, target: 1 });
        assert!(e.to_string().starts_with("`protocol.split` = \"by_flight\": no test part of whole flights in the drawn order of the 2 flights leaves at least 2 test and 2 training rows of 6 (`protocol.test_ratio` = 0.25 asks for 1 test rows)"), "{e}");
        // Two flights of 2 rows: fine, one each side, whatever the ratio.
        let (s, f) = split_by_flight(&[8, 8, 9, 9], 0.01, &mut r).unwrap();
        assert_eq!((s.test.len(), s.train.len(), f), (2, 2, (1, 1)));
    }

    #[test]
    fn impossible_group_folds_are_typed_errors() {
        let mut r = SeedTree::new(3).stream("cv");
        // 3 training flights, 4 folds.
        let e = group_kfold(&[0, 0, 1, 1, 2, 2], 4, &mut r).unwrap_err();
        assert_eq!(e, ProtocolError::TooFewTrainFlights { cv_folds: 4, train_flights: 3, n_train: 6 });
        assert_eq!(e.key(), "protocol.cv_folds");
        assert_eq!(
            e.to_string(),
            "`protocol.cv_folds` = 4: the split by flight leaves 3 training flight(s) (6 rows), too few for 4 folds of whole flights (allowed with 3 training flights: 0 (no cross-validation) or 2 to 3, if every fold gets 2 rows)"
        );
        assert_eq!(group_kfold(&[0, 1], 2, &mut r).unwrap_err().key(), "protocol.cv_folds");
        assert_eq!(group_kfold(&[0, 1, 2], 1, &mut r), Err(ProtocolError::FoldCount { cv_folds: 1 }));
        // Flights of 1, 1 and 9 rows in 2 folds: the 9 go to one fold, and the two single rows...
        // whatever the order, some fold ends with fewer than 2 rows or not: check every draw.
        let ids: Vec<u32> = [0u32].into_iter().chain([1]).chain(std::iter::repeat_n(2, 9)).collect();
        let mut refused = 0;
        for seed in 0..16 {
            match group_kfold(&ids, 2, &mut SeedTree::new(seed).stream("cv")) {
                Ok(f) => assert!(f.iter().all(|f| f.test.len() >= MIN_FOLD_ROWS)),
                Err(e) => {
                    assert!(
                        matches!(e, ProtocolError::FlightFoldTooSmall { cv_folds: 2, fold_rows: 1, fold_flights: 1, n_train: 11, train_flights: 3, .. }),
                        "{e:?}"
                    );
                    assert!(
                        e.to_string().contains("leaves fold")
                            && e.to_string().contains("with 1 flight(s) and 1 validation row(s); every fold needs at least 2"),
                        "{e}"
                    );
                    refused += 1;
                }
            }
        }
        assert!(refused > 0 && refused < 16, "the 9-row flight dealt first leaves [9], [1, 1]; dealt later, a fold of 1: {refused}");
        // Through `plan`: the split leaves too few training flights.
        let flight: Vec<u32> = (0..12u32).map(|i| i / 3).collect();
        let e = plan(&by_flight(4), &flight, &mut SeedTree::new(1).stream("split"), &mut SeedTree::new(1).stream("cv")).unwrap_err();
        assert_eq!(e, ProtocolError::TooFewTrainFlights { cv_folds: 4, train_flights: 3, n_train: 9 });
    }

    #[test]
    fn scaler_survives_values_near_the_f64_limit() {
        // `absent_fill: 1e308`: the plain column sum overflows (issue 9: the
        // scaler's own overflow was reported as a non-finite value in the data).
        let big = Matrix::from_rows(&[[1e308, -1e308, 5.0], [1e308, 1e308, 5.0], [1e308, -1e308, 5.0], [300.0, 1e308, 5.0]]);
        let s = Scaler::fit(&big);
        assert!(s.mean.iter().chain(&s.scale).all(|v| v.is_finite()), "{s:?}");
        assert!((s.mean[0] / 7.5e307 - 1.0).abs() < 1e-12 && (s.scale[0] / (3f64.sqrt() / 4.0 * 1e308) - 1.0).abs() < 1e-12, "{s:?}");
        assert!(s.mean[1] == 0.0 && (s.scale[1] / 1e308 - 1.0).abs() < 1e-12, "{s:?}");
        assert_eq!((s.mean[2], s.scale[2]), (5.0, 1.0), "a plain column keeps the plain figures");
        let z = s.transform(&big);
        assert!(z.first_non_finite().is_none(), "{z:?}");
        for j in 0..2 {
            let (m, sd) = crate::eval::metrics::mean_std(&z.column(j));
            assert!(m.abs() < 1e-12 && (sd - 1.0).abs() < 1e-12, "column {j}: {m} {sd}");
        }
        // A difference that overflows is taken in halves.
        let wide = Scaler { mean: vec![-1e308], scale: vec![1e308] };
        let mut row = [1.5e308];
        wide.transform_row(&mut row);
        assert!((row[0] - 2.5).abs() < 1e-12, "{row:?}");
        // And one that no f64 can hold stays infinite, for the caller to report.
        let narrow = Scaler { mean: vec![0.0], scale: vec![1e-10] };
        let mut row = [1e300];
        narrow.transform_row(&mut row);
        assert_eq!(row[0], f64::INFINITY);
    }

    #[test]
    fn scaler_standardises_train_and_ignores_test() {
        let train = Matrix::from_rows(&[[1.0, 5.0, 3.0], [3.0, 5.0, 9.0], [5.0, 5.0, 0.0]]);
        let s = Scaler::fit(&train);
        assert_eq!(s.mean, vec![3.0, 5.0, 4.0]);
        assert!((s.scale[0] - (8.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.scale[1], 1.0, "constant column gets scale 1");
        let z = s.transform(&train);
        for j in 0..3 {
            let col = z.column(j);
            let m = col.iter().sum::<f64>() / 3.0;
            let sd = (col.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 3.0).sqrt();
            assert!(m.abs() < 1e-12);
            if j != 1 {
                assert!((sd - 1.0).abs() < 1e-12);
            }
        }
        // The scaler depends on the rows it is fitted on and nothing else: test rows
        // with wild values leave it unchanged.
        let test = Matrix::from_rows(&[[1e6, -1e6, 7.0]]);
        let before = s.clone();
        let _ = s.transform(&test);
        assert_eq!(s, before);
        assert_eq!(Scaler::identity(2).transform(&test.select_rows(&[0])).get(0, 0), 1e6);
    }
}
