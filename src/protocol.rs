//! The evaluation protocol of §2 and §2.3.2: a seeded shuffle split into training
//! and test rows, standardisation fitted on training rows only, and k-fold
//! cross-validation inside the training part.
//!
//! Owns: which rows go where, whether the rows at hand allow the configured
//! split and folds ([`check_sizes`], a typed [`ProtocolError`], never a panic),
//! and the scaler. Must not: fit models or compute metrics.
//!
//! # Split sizes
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
//! # Permutation
//!
//! As in scikit-learn's `ShuffleSplit`: a random permutation of the rows; its first
//! `n_test` entries are the test rows, the rest the training rows, in permutation
//! order. Folds (as scikit-learn's `KFold(shuffle=True)`): a permutation of the
//! training positions cut into k consecutive folds, the first `n mod k` one row
//! larger; each fold's rows and its complement are returned in increasing order.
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
}

impl ProtocolError {
    /// The configuration key the error is about.
    pub fn key(&self) -> &'static str {
        match self {
            ProtocolError::TooFewRows { .. } | ProtocolError::TooFewTest { .. } | ProtocolError::TooFewTrain { .. } => "protocol.test_ratio",
            ProtocolError::TooManyFolds { .. } | ProtocolError::FoldCount { .. } => "protocol.cv_folds",
        }
    }

    /// The key's value, as written in messages.
    pub fn value(&self) -> String {
        match self {
            ProtocolError::TooFewRows { test_ratio, .. } | ProtocolError::TooFewTest { test_ratio, .. } | ProtocolError::TooFewTrain { test_ratio, .. } => {
                test_ratio.to_string()
            }
            ProtocolError::TooManyFolds { cv_folds, .. } | ProtocolError::FoldCount { cv_folds } => cv_folds.to_string(),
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
}

/// Evaluation protocol (§2, §2.3.2).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolConfig {
    pub test_ratio: f64,
    pub standardize: bool,
    /// 0 = no cross-validation.
    pub cv_folds: usize,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig { test_ratio: defaults::TEST_RATIO, standardize: true, cv_folds: defaults::CV_FOLDS }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProtocol {
    pub test_ratio: Option<Sp<f64>>,
    pub standardize: Option<Sp<bool>>,
    pub cv_folds: Option<Sp<i64>>,
}

pub fn check_protocol(raw: Option<&RawProtocol>, ck: &Checker) -> Result<ProtocolConfig, ConfigError> {
    use defaults as d;
    let empty = RawProtocol::default();
    let r = raw.unwrap_or(&empty);
    let test_ratio = ck.f64_in("protocol.test_ratio", &r.test_ratio, d::TEST_RATIO, Interval::new(Bound::Excl(0.0), Bound::Excl(1.0)))?;
    let standardize = ck.bool_or(&r.standardize, true);
    let cv_folds = ck.count_in("protocol.cv_folds", &r.cv_folds, d::CV_FOLDS, 0, 100)?;
    if cv_folds == 1 {
        let p = r.cv_folds.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("protocol.cv_folds", p, 1, "must be 0 (no cross-validation) or an integer in [2, 100]"));
    }
    Ok(ProtocolConfig { test_ratio, standardize, cv_folds })
}

/// The split and the folds must leave rows to train and to test on. For a
/// simulated source the row count (`flights.samples`) is known here, so the
/// rules of `protocol::check_sizes` are applied now, pointing at the key in the
/// file; `eval::run` applies them again to the rows actually present (the only
/// check a `dataset:` source gets).
pub fn check_protocol_fits(p: &ProtocolConfig, samples: usize, raw: Option<&RawProtocol>, ck: &Checker) -> Result<(), ConfigError> {
    let Err(e) = check_sizes(samples, p.test_ratio, p.cv_folds) else { return Ok(()) };
    let pr = raw;
    let pos = match e.key() {
        "protocol.cv_folds" => pr.and_then(|r| r.cv_folds.as_ref()).map_or(Pos::UNKNOWN, pos_of),
        _ => pr.and_then(|r| r.test_ratio.as_ref()).map_or(Pos::UNKNOWN, pos_of),
    };
    Err(ck.invalid(e.key(), pos, e.value(), format!("{} (`flights.samples` = {samples})", e.detail())))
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
