//! The "Implementations" section of a report (issue 15 §1): for a run with
//! rows of more than one backend (`backend: smartcore | linfa`), one table
//! per target — implementation, R², MAE, fit s, predict s — beside the
//! scikit-learn/xgboost reference of the same family measured on the same
//! dataset and test rows (`paper_tables/sklearn_implementations.json`, made
//! by `scripts/sklearn_reference.py`, compiled in).
//!
//! The reference is used only when its dataset SHA-256 and test rows are the
//! run's (the test rows are read from `predictions.csv`; without it, the
//! SHA-256 and the test-row count must agree) and only for entries at their
//! family's defaults (the reference fits the defaults). Otherwise the
//! reference columns say why they are empty.
//!
//! Must not: re-run models or read anything but the run's own files.

use std::fmt::Write as _;

use super::markdown::{f, r2f};
use crate::eval::{ModelResult, RunRecord};
use crate::models::ModelParams;

/// The reference, compiled in.
const REFERENCE: &str = include_str!("../../paper_tables/sklearn_implementations.json");

/// The reference script's name for a family's default entry.
fn reference_name(family: &str) -> Option<&'static str> {
    Some(match family {
        "adaboost" => "adaboost",
        "mlp" => "mlp",
        "knn" => "knn",
        "random_forest" => "rf",
        "xgboost" => "xgboost",
        "svr" => "svr",
        _ => return None,
    })
}

/// Whether the section applies: some row has a non-default backend.
pub fn applies(rec: &RunRecord) -> bool {
    rec.results.iter().any(|r| r.backend != "vfmbench")
}

/// Whether `r` ran its family's defaults (what the reference fitted).
fn at_defaults(r: &ModelResult) -> bool {
    ModelParams::default_for(&r.family).is_some_and(|d| d.params_json() == r.params)
}

/// The reference when it was made on this run's data and test rows, else why not.
fn usable_reference(rec: &RunRecord, preds_csv: Option<&str>) -> Result<serde_json::Value, String> {
    let doc: serde_json::Value = serde_json::from_str(REFERENCE).map_err(|e| format!("the compiled-in reference does not parse: {e}"))?;
    let sha = doc["dataset"]["sha256"].as_str().unwrap_or("");
    if sha != rec.dataset.sha256 {
        return Err("the reference was measured on another dataset".into());
    }
    let rows: Vec<u64> = doc["split"]["test_rows"].as_array().map(|a| a.iter().filter_map(|v| v.as_u64()).collect()).unwrap_or_default();
    if rows.len() != rec.protocol.n_test {
        return Err("the reference was measured on another split".into());
    }
    if let Some(text) = preds_csv {
        let ours: Vec<u64> = text.lines().skip(1).filter_map(|l| l.split(',').next()?.parse().ok()).collect();
        if ours != rows {
            return Err("the reference was measured on other test rows".into());
        }
    }
    Ok(doc)
}

/// The section's markdown, or `None` when the run has one backend only.
pub fn section(rec: &RunRecord, preds_csv: Option<&str>) -> Option<String> {
    if !applies(rec) {
        return None;
    }
    let reference = usable_reference(rec, preds_csv);
    let mut s = String::new();
    let _ = writeln!(s, "## Implementations\n");
    match &reference {
        Ok(doc) => {
            let v = &doc["versions"];
            let _ = writeln!(
                s,
                "The same split, features and metrics for every implementation. Reference: scikit-learn {} / xgboost {} on this dataset and these test rows (`paper_tables/sklearn_implementations.json`; its timings are from its own run on the machine it names, not this one). Ratios are ours ÷ reference, for entries at their family's defaults.\n",
                v["scikit-learn"].as_str().unwrap_or("?"),
                v["xgboost"].as_str().unwrap_or("?")
            );
        }
        Err(why) => {
            let _ = writeln!(s, "The same split, features and metrics for every implementation. No reference columns: {why}.\n");
        }
    }
    let mut targets: Vec<&str> = Vec::new();
    for r in &rec.results {
        if !targets.contains(&r.target.as_str()) {
            targets.push(&r.target);
        }
    }
    for t in targets {
        let _ = writeln!(s, "### {t}\n");
        let _ = writeln!(s, "| implementation | family | backend | R² | MAE | fit s | predict s | reference R² | ΔR² | fit × | predict × |");
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        for r in rec.results.iter().filter(|r| r.target == t && r.family != crate::models::registry::PNP) {
            let refs = reference.as_ref().ok().filter(|_| at_defaults(r)).and_then(|doc| {
                let summary = &doc["results"][t][reference_name(&r.family)?]["summary"];
                Some((summary["r2"]["mean"].as_f64()?, summary["fit_s"]["mean"].as_f64()?, summary["predict_s"]["mean"].as_f64()?))
            });
            let (rr2, dr2, fit_x, pred_x) = match refs {
                Some((rr2, rfit, rpred)) => {
                    (r2f(rr2, 4), format!("{:+.4}", r.holdout.r2 - rr2), format!("{:.2}", r.fit_s / rfit), format!("{:.2}", r.predict_s / rpred))
                }
                None => ("–".into(), "–".into(), "–".into(), "–".into()),
            };
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} | {} | {rr2} | {dr2} | {fit_x} | {pred_x} |",
                r.model,
                r.family,
                r.backend,
                r2f(r.holdout.r2, 4),
                f(r.holdout.mae, 3),
                f(r.fit_s, 3),
                f(r.predict_s, 3)
            );
        }
        s.push('\n');
    }
    Some(s)
}
