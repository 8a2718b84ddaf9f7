//! Parity with scikit-learn 1.9.1 and xgboost 3.2.0 on the committed fixture
//! (tests/fixtures/parity: 2,000 simulated frames, vfmbench's own split with
//! seed 7, the reference libraries' metrics on exactly those rows in
//! reference.json, made by scripts/sklearn_reference.py).
//!
//! Bounds:
//! - deterministic families: k-NN predictions equal scikit-learn's to 1e-9;
//!   xgboost's R² and MAE equal xgboost's to 1e-6 (same arithmetic); SVR's
//!   predictions are within 1 % of the test targets' standard deviation of
//!   scikit-learn's (the same SMO, but a solution is only defined to the
//!   stopping tolerance and the kernel cache is single precision), its R²
//!   within 0.01 and its MAE within 1 %;
//! - every family: |R²(ours) − R²(reference)| ≤ 0.01 and MAE within 5 %, where
//!   for randomised families both sides are means over seeds. A bound that
//!   small is only meaningful when the seed-to-seed spread allows it: where
//!   three standard errors of the difference of means exceed it (the default
//!   AdaBoost, whose R² moves by 0.03–0.04 between seeds in scikit-learn
//!   itself), the bound is those three standard errors instead, and the test
//!   prints it.

use vfmbench::config::{self, Target};
use vfmbench::dataset::Dataset;
use vfmbench::eval::metrics::{mae, mean_std, r2};
use vfmbench::features::FeatureEncoder;
use vfmbench::models::{ModelEntry, ModelParams};
use vfmbench::protocol::{train_test_split, Scaler};
use vfmbench::rng::SeedTree;

use crate::util::fixture;

fn reference() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture("parity/reference.json")).unwrap()).unwrap()
}

/// Each entry of [`entries`]'s experiment: its name, the reference script's
/// name for it, and how many seeds our side is averaged over. Every entry is
/// listed by name; there is no fall-back, so a new entry (or family) without a
/// reference fails the test instead of being checked against another's.
const REFERENCES: [(&str, &str, usize); 8] = [
    ("adaboost", "adaboost", 20),
    ("adaboost_full_depth", "adaboost_full_depth", 6),
    ("mlp", "mlp", 6),
    ("knn", "knn", 1),
    ("random_forest", "rf", 6),
    ("xgboost", "xgboost", 1),
    ("xgboost_pre1", "xgboost_pre1", 1),
    ("svr", "svr", 1),
];

/// The reference name and seed count of the entry named `name`.
fn reference_of(name: &str) -> Result<(&'static str, usize), String> {
    REFERENCES.iter().find(|(ours, _, _)| *ours == name).map(|&(_, theirs, seeds)| (theirs, seeds)).ok_or_else(|| {
        let known: Vec<&str> = REFERENCES.iter().map(|r| r.0).collect();
        format!("model entry `{name}` has no scikit-learn/xgboost reference in tests/parity.rs (known: {}); add it to REFERENCES and to scripts/sklearn_reference.py", known.join(", "))
    })
}

/// Our models, by the reference script's names.
fn entries() -> Vec<(&'static str, ModelEntry, usize)> {
    let yaml = "name: parity\nmodels:\n  - model: adaboost\n  - model: adaboost\n    name: adaboost_full_depth\n    max_depth: null\n  - model: mlp\n  - model: knn\n  - model: random_forest\n  - model: xgboost\n  - model: xgboost\n    name: xgboost_pre1\n    max_depth: 3\n    learning_rate: 0.1\n  - model: svr\n";
    let exp = config::parse(yaml, std::path::Path::new("parity.yaml")).unwrap();
    exp.models
        .into_iter()
        .map(|m| {
            let (reference_name, n) = reference_of(&m.name).unwrap_or_else(|e| panic!("{e}"));
            (reference_name, m, n)
        })
        .collect()
}

#[test]
fn an_unknown_model_name_has_no_reference() {
    let err = reference_of("gradient_boosting").unwrap_err();
    assert!(err.contains("`gradient_boosting`") && err.contains("no scikit-learn/xgboost reference"), "{err}");
    assert_eq!(reference_of("random_forest"), Ok(("rf", 6)));
    assert_eq!(reference_of("xgboost_pre1"), Ok(("xgboost_pre1", 1)));
}

#[test]
fn every_family_matches_the_reference_libraries() {
    let rf = reference();
    let exp = config::load(&fixture("parity/parity.yaml")).unwrap();
    let data = Dataset::read_csv(&fixture("parity/dataset.csv"), &FeatureEncoder::new(&exp.features)).unwrap();
    assert_eq!(data.sha256(), rf["dataset"]["sha256"].as_str().unwrap(), "the fixture is the one the reference was made on");
    let split = train_test_split(data.len(), exp.protocol.test_ratio, &mut SeedTree::new(exp.seed).stream("split"));
    let want: Vec<usize> = rf["split"]["test_rows"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
    assert_eq!(split.test, want, "vfmbench's split of the fixture is the reference's");
    let train = data.x.select_rows(&split.train);
    let scaler = Scaler::fit(&train);
    let (xtr, xte) = (scaler.transform(&train), scaler.transform(&data.x.select_rows(&split.test)));
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for t in Target::ALL {
        let y = data.target(t);
        let ytr: Vec<f64> = split.train.iter().map(|&i| y[i]).collect();
        let yte: Vec<f64> = split.test.iter().map(|&i| y[i]).collect();
        for (name, entry, n_seeds) in entries() {
            let r = &rf["results"][t.name()][name]["summary"];
            assert!(r.is_object(), "reference.json has no results for target {} model `{name}`; rerun scripts/sklearn_reference.py", t.name());
            let (ref_r2, ref_r2_sd, ref_n) = (r["r2"]["mean"].as_f64().unwrap(), r["r2"]["std"].as_f64().unwrap(), r["n_runs"].as_f64().unwrap());
            let (ref_mae, ref_mae_sd) = (r["mae"]["mean"].as_f64().unwrap(), r["mae"]["std"].as_f64().unwrap());
            let mut r2s = Vec::new();
            let mut maes = Vec::new();
            for seed in 0..n_seeds as u64 {
                let model = entry.params.fit(&xtr, &ytr, seed).unwrap();
                let pred = model.predict(&xte).unwrap();
                if name == "knn" {
                    let theirs = rf["predictions"][t.name()]["knn"].as_array().unwrap();
                    for (k, (a, b)) in pred.iter().zip(theirs).enumerate() {
                        assert!((a - b.as_f64().unwrap()).abs() <= 1e-9, "{} knn test row {k}: {a} vs {b}", t.name());
                    }
                }
                if name == "svr" {
                    let theirs = rf["predictions"][t.name()]["svr"].as_array().unwrap();
                    let bound = 0.01 * mean_std(&yte).1;
                    for (k, (a, b)) in pred.iter().zip(theirs).enumerate() {
                        assert!((a - b.as_f64().unwrap()).abs() <= bound, "{} svr test row {k}: {a} vs {b} (bound {bound})", t.name());
                    }
                }
                r2s.push(r2(&yte, &pred));
                maes.push(mae(&yte, &pred));
            }
            let (our_r2, our_r2_sd) = mean_std(&r2s);
            let (our_mae, our_mae_sd) = mean_std(&maes);
            let deterministic = matches!(entry.params, ModelParams::Knn(_) | ModelParams::XgBoost(_));
            let se = |a: f64, na: f64, b: f64, nb: f64| (a * a / na + b * b / nb).sqrt();
            let r2_bound = if deterministic { 1e-6 } else { 0.01f64.max(3.0 * se(our_r2_sd, n_seeds as f64, ref_r2_sd, ref_n)) };
            let mae_bound = if deterministic { 1e-6 * ref_mae } else { (0.05 * ref_mae).max(3.0 * se(our_mae_sd, n_seeds as f64, ref_mae_sd, ref_n)) };
            // SVR: deterministic, but its solution is only defined to the stopping tolerance.
            let (r2_bound, mae_bound) = if matches!(entry.params, ModelParams::Svr(_)) { (0.01, 0.01 * ref_mae) } else { (r2_bound, mae_bound) };
            let line = format!(
                "{:<4} {:<20} R² {our_r2:.4} vs {ref_r2:.4} (Δ {:+.4}, bound {r2_bound:.4})  MAE {our_mae:.4} vs {ref_mae:.4} ({:+.1} %, bound {:.1} %)",
                t.name(),
                name,
                our_r2 - ref_r2,
                100.0 * (our_mae - ref_mae) / ref_mae,
                100.0 * mae_bound / ref_mae
            );
            if (our_r2 - ref_r2).abs() > r2_bound || (our_mae - ref_mae).abs() > mae_bound {
                failures.push(line.clone());
            }
            report.push(line);
        }
    }
    println!("{}", report.join("\n"));
    assert!(failures.is_empty(), "outside the bounds:\n{}", failures.join("\n"));
}
