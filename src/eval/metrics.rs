//! Regression metrics (§2.3.2, Table 1), with scikit-learn's conventions.
//!
//! # Undefined R²
//!
//! R² = 1 − SS_res / SS_tot has no value when the true values have zero
//! variance (a constant target, or a single test row): scikit-learn's
//! `r2_score` gives NaN there (with `force_finite=False`, and for fewer than two
//! samples in any case). vfmbench does not print a number for it either: [`r2`]
//! returns NaN, which means *undefined* everywhere downstream — `null` in
//! `run.json` (read back as undefined, see [`Metrics`]), `NaN` in the CSV files,
//! "undefined" in `report.md`, and a failed cell in `verify`.
//!
//! # Circular R² (yaw)
//!
//! R² on raw degrees treats 359° and 1° as 358° apart. For angular targets the
//! metrics add the circular MAE (differences wrapped to [-180°, 180°)) and a
//! circular R²:
//!
//! ```text
//! R²_circ = 1 − Σ wrap(ŷ − y)² / Σ wrap(y − ȳ)²,   ȳ = atan2(Σ sin y, Σ cos y)
//! ```
//!
//! the residuals wrapped as in the circular MAE, the spread taken around the
//! circular mean ȳ, also wrapped. On headings that never come near the wrap it
//! equals the plain R²; a prediction of 1° for 359° counts as 2° off, not 358°.
//! It is undefined (NaN) where every heading is the same, as R² is.
//!
//! # Overflow
//!
//! Each metric is summed plainly (the figures every valid run records). Only if
//! that overflows f64 (values near ±1e308) is it recomputed on the values
//! scaled by a power of two (`matrix::mul_pow2`, exact), so finite inputs give
//! a finite MAE and RMSE unless the error itself exceeds f64. Likewise R² and
//! RMSE are recomputed on scaled values when every value is below 2^-500,
//! where plain squares underflow.

use serde::{Deserialize, Deserializer, Serialize};

use crate::angle::{circular_mean_deg, wrap_deg_180};
use crate::matrix::{mul_pow2, pow2_above};

/// `e` such that every value of `y` and `pred` is below `2^e` in magnitude.
fn common_pow2(y: &[f64], pred: &[f64]) -> i32 {
    pow2_above(y.iter().chain(pred).fold(0.0f64, |a, v| a.max(v.abs())))
}

/// Below `2^UNDERFLOW_POW2` every value's square is subnormal or zero, so the
/// plain sums of squares lose their digits (a varying column of ±5e-324 gave
/// SS_tot = 0 and an "undefined" R²).
const UNDERFLOW_POW2: i32 = -500;

/// Every value of `y` and `pred` is so small that plain squares underflow.
fn squares_underflow(y: &[f64], pred: &[f64]) -> bool {
    !y.is_empty() && common_pow2(y, pred) < UNDERFLOW_POW2
}

/// Mean absolute error.
pub fn mae(y: &[f64], pred: &[f64]) -> f64 {
    assert_eq!(y.len(), pred.len());
    let plain = y.iter().zip(pred).map(|(a, b)| (a - b).abs()).sum::<f64>() / y.len() as f64;
    if plain.is_finite() || y.is_empty() {
        return plain;
    }
    let e = common_pow2(y, pred);
    mul_pow2(y.iter().zip(pred).map(|(a, b)| (mul_pow2(*a, -e) - mul_pow2(*b, -e)).abs()).sum::<f64>() / y.len() as f64, e)
}

/// Root mean squared error.
pub fn rmse(y: &[f64], pred: &[f64]) -> f64 {
    assert_eq!(y.len(), pred.len());
    let plain = (y.iter().zip(pred).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / y.len() as f64).sqrt();
    if (plain.is_finite() && !squares_underflow(y, pred)) || y.is_empty() {
        return plain;
    }
    let e = common_pow2(y, pred);
    mul_pow2((y.iter().zip(pred).map(|(a, b)| (mul_pow2(*a, -e) - mul_pow2(*b, -e)).powi(2)).sum::<f64>() / y.len() as f64).sqrt(), e)
}

/// `(SS_res, SS_tot)` of `pred` against `y`.
fn sums_of_squares(y: &[f64], pred: &[f64]) -> (f64, f64) {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let ss_tot: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    let ss_res: f64 = y.iter().zip(pred).map(|(a, b)| (a - b) * (a - b)).sum();
    (ss_res, ss_tot)
}

/// Coefficient of determination `1 − SS_res / SS_tot`; NaN (undefined, see
/// the module docs) when `y` has fewer than 2 values or zero variance.
pub fn r2(y: &[f64], pred: &[f64]) -> f64 {
    assert_eq!(y.len(), pred.len());
    if y.len() < 2 {
        return f64::NAN;
    }
    let (mut ss_res, mut ss_tot) = sums_of_squares(y, pred);
    if !(ss_res.is_finite() && ss_tot.is_finite()) || squares_underflow(y, pred) {
        // The ratio does not depend on the scale.
        let e = common_pow2(y, pred);
        let (ys, ps): (Vec<f64>, Vec<f64>) = y.iter().zip(pred).map(|(a, b)| (mul_pow2(*a, -e), mul_pow2(*b, -e))).unzip();
        (ss_res, ss_tot) = sums_of_squares(&ys, &ps);
    }
    if ss_tot == 0.0 {
        return f64::NAN;
    }
    1.0 - ss_res / ss_tot
}

/// Mean absolute angular error in degrees, differences wrapped to [-180, 180).
pub fn circular_mae_deg(y: &[f64], pred: &[f64]) -> f64 {
    assert_eq!(y.len(), pred.len());
    y.iter().zip(pred).map(|(a, b)| wrap_deg_180(b - a).abs()).sum::<f64>() / y.len() as f64
}

/// Circular R² in degrees (see the module docs): residuals and the spread
/// around the circular mean, both wrapped to [-180, 180).
pub fn circular_r2_deg(y: &[f64], pred: &[f64]) -> f64 {
    assert_eq!(y.len(), pred.len());
    let mean = circular_mean_deg(y.iter().copied());
    let ss_res: f64 = y.iter().zip(pred).map(|(a, b)| wrap_deg_180(b - a).powi(2)).sum();
    let ss_tot: f64 = y.iter().map(|a| wrap_deg_180(a - mean).powi(2)).sum();
    if ss_tot == 0.0 || y.is_empty() {
        return f64::NAN;
    }
    1.0 - ss_res / ss_tot
}

/// Slope and intercept of the least-squares line `pred ≈ a + b · y` (the
/// regression line of the paper's Figures 7–10).
pub fn regression_line(y: &[f64], pred: &[f64]) -> (f64, f64) {
    let n = y.len() as f64;
    let my = y.iter().sum::<f64>() / n;
    let mp = pred.iter().sum::<f64>() / n;
    let sxy: f64 = y.iter().zip(pred).map(|(a, b)| (a - my) * (b - mp)).sum();
    let sxx: f64 = y.iter().map(|a| (a - my) * (a - my)).sum();
    let slope = if sxx == 0.0 { 0.0 } else { sxy / sxx };
    (slope, mp - slope * my)
}

/// The metrics reported per target and model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// NaN = undefined (serialised as `null`, and `null` is read back as NaN).
    #[serde(deserialize_with = "nan_if_null")]
    pub r2: f64,
    pub mae: f64,
    pub rmse: f64,
    /// Only for angular targets (yaw): MAE with wrapped differences.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub circular_mae: Option<f64>,
    /// Only for angular targets (yaw): the circular R² (module docs); inside
    /// `Some`, NaN = undefined, written `null` and read back as `Some(NaN)`.
    #[serde(skip_serializing_if = "Option::is_none", default, deserialize_with = "some_nan_if_null")]
    pub circular_r2: Option<f64>,
}

impl Metrics {
    /// R², or `None` where it is undefined.
    pub fn r2_defined(&self) -> Option<f64> {
        (!self.r2.is_nan()).then_some(self.r2)
    }

    pub fn compute(y: &[f64], pred: &[f64], angular: bool) -> Metrics {
        Metrics {
            r2: r2(y, pred),
            mae: mae(y, pred),
            rmse: rmse(y, pred),
            circular_mae: angular.then(|| circular_mae_deg(y, pred)),
            circular_r2: angular.then(|| circular_r2_deg(y, pred)),
        }
    }
}

/// A number, or `null` read as NaN: how an undefined R² comes back from JSON.
pub fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// For optional R² summaries: absent stays `None`, `null` is `Some(NaN)`
/// (defined folds averaged with an undefined one), a number is itself.
pub fn some_nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    Ok(Some(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN)))
}

/// The quantile `q` of sorted finite values, interpolating linearly between
/// order statistics at rank q·(n − 1); NaN for none.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => {
            let rank = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = rank.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (sorted[hi] - sorted[lo]) * (rank - lo as f64)
        }
    }
}

/// The median of the finite values of `v` (NaN for none): [`quantile`] 0.5.
pub fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    quantile(&v, 0.5)
}

/// Mean and population standard deviation (numpy's default `ddof=0`).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed() {
        let y = [1.0, 2.0, 3.0, 4.0];
        let p = [1.5, 2.0, 2.0, 5.0];
        // |.5| + 0 + 1 + 1 = 2.5 → MAE 0.625
        assert_eq!(mae(&y, &p), 0.625);
        // .25 + 0 + 1 + 1 = 2.25 → RMSE sqrt(.5625) = .75
        assert_eq!(rmse(&y, &p), 0.75);
        // SS_tot = 5, SS_res = 2.25 → R² = .55
        assert!((r2(&y, &p) - 0.55).abs() < 1e-15);
        assert_eq!(r2(&y, &y), 1.0);
        // Predicting the mean gives 0; worse than the mean is negative.
        assert_eq!(r2(&y, &[2.5; 4]), 0.0);
        assert!(r2(&y, &[4.0, 3.0, 2.0, 1.0]) < 0.0);
    }

    #[test]
    fn median_of_finite_values() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(vec![f64::NAN, 1.0]), 1.0);
        assert!(median(vec![]).is_nan());
    }

    #[test]
    fn circular_metrics_wrap_at_360() {
        // 359° predicted for 1° is 2° off, not 358°.
        assert_eq!(circular_mae_deg(&[1.0], &[359.0]), 2.0);
        assert_eq!(circular_mae_deg(&[359.0, 1.0], &[1.0, 359.0]), 2.0);
        // Headings 350° and 10°: circular mean 0°, spread 10² + 10² = 200.
        // Predicted 355° and 5°: residuals ±5 → 50 → R²_circ = 1 − 50/200.
        let y = [350.0, 10.0];
        assert!((circular_r2_deg(&y, &[355.0, 5.0]) - 0.75).abs() < 1e-12);
        // Plain R² on raw degrees sees a mean of 180° and a spread of 2 · 170².
        assert!((r2(&y, &[355.0, 5.0]) - (1.0 - 50.0 / 57800.0)).abs() < 1e-12);
        // Swapped: residuals ±20 → 800 → 1 − 4 = −3.
        assert!((circular_r2_deg(&y, &[10.0, 350.0]) + 3.0).abs() < 1e-12);
        // Away from the wrap it is the plain R².
        let (y, p) = ([10.0, 20.0, 30.0, 40.0], [12.0, 18.0, 33.0, 40.0]);
        assert!((circular_r2_deg(&y, &p) - r2(&y, &p)).abs() < 1e-12);
        // Undefined for a single heading, as R² is; only angular targets carry it.
        assert!(circular_r2_deg(&[90.0, 90.0], &[90.0, 91.0]).is_nan());
        let m = Metrics::compute(&[350.0, 10.0], &[355.0, 5.0], true);
        assert_eq!((m.circular_mae, m.circular_r2.map(|v| (v * 1e9).round() / 1e9)), (Some(5.0), Some(0.75)));
        assert_eq!(Metrics::compute(&y, &p, false).circular_r2, None);
    }

    #[test]
    fn r2_is_undefined_without_variance() {
        // scikit-learn: NaN for fewer than two samples; NaN (perfect) or -inf
        // (imperfect) for a constant truth with `force_finite=False`. We used to
        // print 1 or 0 here, which reads as a perfect or a useless model.
        assert!(r2(&[2.0, 2.0], &[2.0, 2.0]).is_nan());
        assert!(r2(&[2.0, 2.0], &[2.0, 3.0]).is_nan());
        assert!(r2(&[5.0], &[5.0]).is_nan() && r2(&[5.0], &[4.0]).is_nan());
        assert!(r2(&[], &[]).is_nan());
        let m = Metrics::compute(&[3.0; 4], &[3.0, 3.5, 3.0, 2.0], false);
        assert_eq!((m.r2_defined(), m.mae), (None, 0.375));
        assert_eq!(Metrics::compute(&[1.0, 3.0], &[1.0, 3.0], false).r2_defined(), Some(1.0));
    }

    #[test]
    fn undefined_r2_survives_json() {
        let m = Metrics { r2: f64::NAN, mae: 0.5, rmse: 0.75, circular_mae: None, circular_r2: None };
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, r#"{"r2":null,"mae":0.5,"rmse":0.75}"#);
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert!(back.r2.is_nan() && back.mae == 0.5);
        let defined: Metrics = serde_json::from_str(r#"{"r2":0.25,"mae":0.5,"rmse":0.75}"#).unwrap();
        assert_eq!(defined.r2, 0.25);
        assert!(serde_json::from_str::<Metrics>(r#"{"r2":"x","mae":0.5,"rmse":0.75}"#).is_err());
        // An undefined circular R² stays "present but undefined"; absent stays absent.
        let yaw = Metrics { circular_mae: Some(1.0), circular_r2: Some(f64::NAN), ..m };
        let json = serde_json::to_string(&yaw).unwrap();
        assert!(json.ends_with(r#""circular_mae":1.0,"circular_r2":null}"#), "{json}");
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert!(back.circular_r2.is_some_and(f64::is_nan));
        assert_eq!(serde_json::from_str::<Metrics>(r#"{"r2":0.25,"mae":0.5,"rmse":0.75}"#).unwrap().circular_r2, None);
    }

    #[test]
    fn metrics_do_not_overflow_on_huge_values() {
        // Values near ±1e300: the squares overflow f64, the metrics need not.
        let y = [1e300, -1e300, 2e300, 0.0];
        let p = [1.5e300, -1e300, 1e300, 0.0];
        assert!((mae(&y, &p) / 3.75e299 - 1.0).abs() < 1e-12);
        assert!((rmse(&y, &p) / (1.25f64 / 4.0).sqrt() / 1e300 - 1.0).abs() < 1e-12);
        // SS_res = 1.25e600, SS_tot = 5e600 → R² = 0.75.
        assert!((r2(&y, &p) - 0.75).abs() < 1e-12, "{}", r2(&y, &p));
        // Differences that overflow: 1e308 − (−1e308).
        assert!((mae(&[1e308, 0.0], &[-1e308, 0.0]) / 1e308 - 1.0).abs() < 1e-12);
        assert!(r2(&[1e308, -1e308], &[-1e308, 1e308]).is_finite());
        assert!(r2(&[1e308, 1e308], &[1e308, 1e308]).is_nan(), "constant, even where the plain mean overflows");
    }

    #[test]
    fn metrics_do_not_underflow_on_tiny_values() {
        // ±5e-324 alternating: the squares underflow to 0, so SS_tot was 0 and R² "undefined".
        let y = [5e-324, -5e-324, 5e-324, -5e-324];
        let p = [0.0, 0.0, 0.0, 0.0];
        assert!((r2(&y, &p) - 0.0).abs() < 1e-12, "{}", r2(&y, &p));
        assert_eq!(rmse(&y, &p), 5e-324);
        let y = [1e-200, 3e-200];
        assert!((r2(&y, &[1e-200, 3e-200]) - 1.0).abs() < 1e-12);
        assert!((rmse(&y, &[2e-200, 2e-200]) / 1e-200 - 1.0).abs() < 1e-12);
        assert!(r2(&[5e-324, 5e-324], &[0.0, 0.0]).is_nan(), "constant stays undefined");
        assert!(r2(&[0.0, 0.0], &[0.0, 0.0]).is_nan());
    }

    #[test]
    fn circular_error_wraps() {
        assert_eq!(circular_mae_deg(&[359.0, 10.0], &[1.0, 350.0]), 11.0);
        assert_eq!(circular_mae_deg(&[0.0], &[180.0]), 180.0);
        assert_eq!(mae(&[359.0], &[1.0]), 358.0);
    }

    #[test]
    fn line_and_moments() {
        let y = [0.0, 1.0, 2.0, 3.0];
        let p: Vec<f64> = y.iter().map(|v| 0.5 + 2.0 * v).collect();
        let (b, a) = regression_line(&y, &p);
        assert!((b - 2.0).abs() < 1e-12 && (a - 0.5).abs() < 1e-12);
        assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 1.0));
    }
}
