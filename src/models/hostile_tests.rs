//! Hostile inputs for every family (issue 9 §3): constant targets, duplicated
//! rows, a single row or feature, all-absent feature columns, values near
//! ±1e300 and ±f64::MAX, subnormals. Each family must give finite predictions
//! or a clear error, as scikit-learn does — never a panic or NaN. Every family
//! runs with its defaults (the paper's configuration).

use super::registry::ModelParams;
use super::{ModelError, FAMILIES};
use crate::matrix::Matrix;
use crate::rng::{self, SeedTree};

/// What a family must do with a case.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// Finite predictions.
    Finite,
    /// Finite predictions, all equal to this value.
    All(f64),
    /// Finite predictions, all equal to each other (no split is possible).
    Constant,
    /// An error whose message contains this.
    Refused(&'static str),
}

/// Uniform in (−amp, amp).
fn random(rows: usize, cols: usize, seed: u64, amp: f64) -> Matrix {
    let mut r = SeedTree::new(seed).stream("hostile");
    Matrix::from_vec(rows, cols, (0..rows * cols).map(|_| (2.0 * rng::uniform01(&mut r) - 1.0) * amp).collect())
}

fn smooth_y(n: usize) -> Vec<f64> {
    (0..n).map(|i| (i as f64 * 0.37).sin()).collect()
}

/// Fit each family's defaults on `x`, `y`, predict `q`, and hold each to
/// `expect(family)`. A panic fails the test by itself.
fn check(case: &str, x: &Matrix, y: &[f64], q: &Matrix, expect: impl Fn(&str) -> Expect) -> usize {
    let mut checked = 0;
    for f in FAMILIES {
        let p = ModelParams::default_for(f).expect("a listed family");
        let got: Result<Vec<f64>, ModelError> = p.fit(x, y, 7).and_then(|m| m.predict(q));
        match (expect(f), got) {
            (Expect::Refused(msg), Err(e)) => assert!(e.to_string().contains(msg), "{case}, {f}: error `{e}` lacks `{msg}`"),
            (Expect::Refused(msg), Ok(v)) => panic!("{case}, {f}: expected an error with `{msg}`, got {v:?}"),
            (_, Err(e)) => panic!("{case}, {f}: unexpected error: {e}"),
            (want, Ok(v)) => {
                assert_eq!(v.len(), q.rows(), "{case}, {f}");
                assert!(v.iter().all(|p| p.is_finite()), "{case}, {f}: non-finite predictions {v:?}");
                match want {
                    Expect::All(c) => assert!(v.iter().all(|&p| p == c), "{case}, {f}: expected {c} everywhere, got {v:?}"),
                    Expect::Constant => assert!(v.iter().all(|&p| p == v[0]), "{case}, {f}: expected one value, got {v:?}"),
                    _ => {}
                }
            }
        }
        checked += 1;
    }
    checked
}

/// Families whose models cannot tell identical rows apart by construction,
/// bit for bit (the SVR cannot either, but its prediction K(q, x)·Σ(α − α*) + b
/// carries the rounding of Σ(α − α*) ≈ 0: equal to ~1e-15, not bit for bit).
fn splits_or_neighbours(f: &str) -> bool {
    f != "mlp" && f != "svr"
}

#[test]
fn constant_target() {
    let x = random(30, 3, 1, 1.0);
    // scikit-learn: trees, k-NN and boosting predict the constant exactly; the
    // MLP approximately (finite).
    check("constant y", &x, &[7.0; 30], &random(10, 3, 2, 3.0), |f| if f == "mlp" { Expect::Finite } else { Expect::All(7.0) });
}

#[test]
fn duplicated_rows_and_all_absent_columns() {
    // Every training row the same (as a column block of absent-marker fills
    // after standardisation): nothing to split on, targets differ.
    let q = random(10, 3, 2, 1.0);
    for (case, row) in [("duplicated rows", [0.5, -1.0, 2.0]), ("all-absent columns", [-1.0; 3]), ("all zero", [0.0; 3])] {
        let x = Matrix::from_rows(&vec![row; 30]);
        check(case, &x, &smooth_y(30), &q, |f| if splits_or_neighbours(f) { Expect::Constant } else { Expect::Finite });
    }
    // Half the rows duplicated of a random set: ordinary, finite.
    let base = random(15, 3, 3, 1.0);
    let x = base.select_rows(&(0..30).map(|i| i % 15).collect::<Vec<_>>());
    check("rows twice", &x, &smooth_y(30), &q, |_| Expect::Finite);
}

#[test]
fn one_row_two_rows_one_feature() {
    let x = random(30, 3, 1, 1.0);
    let y = smooth_y(30);
    check("one row", &x.select_rows(&[0]), &y[..1], &x, |f| {
        Expect::Refused(if f == "knn" { "needs at least 5 training rows, got 1" } else { "needs at least 2 training rows, got 1" })
    });
    check(
        "two rows",
        &x.select_rows(&[0, 1]),
        &y[..2],
        &x,
        |f| if f == "knn" { Expect::Refused("needs at least 5 training rows, got 2") } else { Expect::Finite },
    );
    let col = |m: &Matrix, j| Matrix::from_vec(m.rows(), 1, m.column(j));
    check("one feature", &col(&x, 0), &y, &col(&random(10, 3, 4, 2.0), 1), |_| Expect::Finite);
    let e = ModelParams::default_for("knn").unwrap().fit(&Matrix::zeros(3, 0), &[1.0; 3], 0).err();
    assert_eq!(e, Some(ModelError::NoFeatures), "no feature at all");
}

#[test]
fn features_near_the_f64_limit() {
    // scikit-learn's trees (and xgboost) hold features in f32 and refuse values
    // beyond it; its MLP overflows (we say so). k-NN works in f64 throughout.
    let y = smooth_y(30);
    for (case, amp) in [("x near ±1e300", 1e300), ("x near ±f64::MAX", f64::MAX), ("x near ±1e39", 1e39)] {
        let x = random(30, 3, 2, amp);
        check(case, &x, &y, &random(10, 3, 3, amp), |f| match f {
            // The RBF kernel of rows that far apart is exp(-inf) = 0: f = b.
            "knn" | "svr" => Expect::Finite,
            // Activations of 1e39-sized inputs stay finite; of 1e300 ones they do not.
            "mlp" if amp > 1e200 => Expect::Refused("became inf"),
            "mlp" => Expect::Finite,
            "xgboost" => Expect::Refused("outside single precision (|v| <= 3.4028235e38)"),
            _ => Expect::Refused("outside the 32-bit float range trees compute in (|v| <= 3.4028235e38)"),
        });
    }
    // Within f32 but far beyond the training data's scale: queries only.
    let x = random(30, 3, 1, 1.0);
    check("queries near ±1e300", &x, &y, &random(10, 3, 4, 1e300), |_| Expect::Finite);
    // The MLP extrapolates linearly (ReLU): on rows near f64::MAX its output
    // overflows, which `predict` reports rather than returning inf.
    check("queries near ±f64::MAX", &x, &y, &random(10, 3, 4, f64::MAX), |f| if f == "mlp" { Expect::Refused("overflows f64") } else { Expect::Finite });
    check("subnormal x", &random(30, 3, 5, 5e-311), &y, &random(10, 3, 6, 5e-311), |f| if splits_or_neighbours(f) { Expect::Constant } else { Expect::Finite });
}

#[test]
fn targets_near_the_f64_limit() {
    let x = random(30, 3, 1, 1.0);
    for (case, amp) in [("y near ±1e300", 1e300), ("y near ±f64::MAX", f64::MAX), ("y near ±1e30", 1e30)] {
        let y: Vec<f64> = smooth_y(30).iter().map(|v| v * amp).collect();
        check(case, &x, &y, &random(10, 3, 2, 1.0), |f| match f {
            "mlp" if amp > 1e200 => Expect::Refused("became inf"),
            "xgboost" if amp > 1e39 => Expect::Refused("outside single precision"),
            _ => Expect::Finite,
        });
    }
}

#[test]
fn tree_ensembles_scale_with_huge_targets() {
    // Power-of-two scaling is exact and trees are equivariant to it: targets
    // × 2^996 (≈ 6.7e299) must give the predictions × 2^996, bit for bit. The
    // sums of squares of such targets overflow f64 (scikit-learn's too).
    let x = random(40, 3, 8, 1.0);
    let y = smooth_y(40);
    let up = 2f64.powi(996);
    let big: Vec<f64> = y.iter().map(|v| v * up).collect();
    let q = random(15, 3, 9, 1.2);
    for f in ["adaboost", "random_forest"] {
        let p = ModelParams::default_for(f).unwrap();
        let small = p.fit(&x, &y, 3).unwrap().predict(&q).unwrap();
        let large = p.fit(&x, &big, 3).unwrap().predict(&q).unwrap();
        let back: Vec<f64> = small.iter().map(|v| v * up).collect();
        assert_eq!(large, back, "{f}");
    }
    assert_eq!(super::tree::scale_targets(&y).1, 0, "ordinary targets are not touched");
}
