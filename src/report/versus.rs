//! Run beside run: the same targets and models in two results folders, side by
//! side (`vfmbench report --baseline`): projected vs rendered observation, the
//! paper's random split vs held-out flights, degrees vs sin/cos yaw.
//! `compare` sets a run beside the paper; this module sets it beside another run.
//!
//! Owns: naming the settings in which the two runs differ, matching results by
//! (target, model), the markdown section, and — when the runs differ in their
//! split — the "Held-out flights" reading of the difference. Must not: read
//! files (`build` does) or judge against tolerances.

use std::fmt::Write as _;

use crate::eval::metrics::median;
use crate::eval::RunRecord;

use super::markdown::{delta, f, r2f};

/// The settings a side-by-side is about: (label, JSON pointer into the record's
/// config, value when absent).
const SETTINGS: [(&str, &str, &str); 3] =
    [("observation", "/source/simulate/camera/observation", "dataset"), ("split", "/protocol/split", "random"), ("yaw_encoding", "/yaw_encoding", "degrees")];

fn setting(r: &RunRecord, pointer: &str, absent: &str) -> String {
    r.config.pointer(pointer).and_then(|v| v.as_str()).unwrap_or(absent).to_string()
}

/// The same targets and models in another run, under a title that says what
/// differs ("Held-out flights" when the split does).
pub fn baseline_section(rec: &RunRecord, other: &RunRecord, other_dir: &str) -> String {
    let mut s = String::new();
    let differ: Vec<(&str, String, String)> =
        SETTINGS.iter().map(|(label, ptr, absent)| (*label, setting(rec, ptr, absent), setting(other, ptr, absent))).filter(|(_, a, b)| a != b).collect();
    let split = differ.iter().find(|d| d.0 == "split");
    // Column labels: the differing setting's values when one setting differs, else here/there.
    let (here, there) = match differ.as_slice() {
        [(_, a, b)] => (a.clone(), b.clone()),
        _ => ("here".to_string(), "there".to_string()),
    };
    match split {
        Some((_, a, b)) => {
            let _ = writeln!(s, "## Held-out flights: `{}` (split `{a}`) beside `{}` (split `{b}`, {other_dir})\n", rec.name, other.name);
        }
        None => {
            let _ = writeln!(s, "## This run beside `{}` ({other_dir})\n", other.name);
        }
    }
    let shown: Vec<String> =
        SETTINGS.iter().map(|(label, ptr, absent)| format!("{label} `{}` vs `{}`", setting(rec, ptr, absent), setting(other, ptr, absent))).collect();
    let _ = writeln!(
        s,
        "This run vs the other: {}. Datasets: {} vs {} rows, SHA-256 `{}` vs `{}`; test rows {} vs {}.\n",
        shown.join(", "),
        rec.dataset.rows,
        other.dataset.rows,
        &rec.dataset.sha256[..12.min(rec.dataset.sha256.len())],
        &other.dataset.sha256[..12.min(other.dataset.sha256.len())],
        rec.protocol.n_test,
        other.protocol.n_test
    );
    let _ = writeln!(s, "| target | model | R² {here} | R² {there} | ΔR² | MAE {here} | MAE {there} |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|");
    let mut deltas: Vec<(String, f64)> = Vec::new();
    let mut circular: Vec<String> = Vec::new();
    for r in &rec.results {
        let Some(o) = other.results.iter().find(|o| o.target == r.target && o.model == r.model) else { continue };
        let _ = writeln!(
            s,
            "| {} | `{}` | {} | {} | {} | {} | {} |",
            r.target,
            r.model,
            r2f(r.holdout.r2, 4),
            r2f(o.holdout.r2, 4),
            delta(r.holdout.r2 - o.holdout.r2),
            f(r.holdout.mae, 3),
            f(o.holdout.mae, 3)
        );
        deltas.push((r.target.clone(), r.holdout.r2 - o.holdout.r2));
        if let (Some(a), Some(b)) = (r.holdout.circular_r2, o.holdout.circular_r2) {
            circular.push(format!("`{}` {} vs {}", r.model, r2f(a, 3), r2f(b, 3)));
        }
    }
    if !circular.is_empty() {
        let _ = writeln!(s, "\nYaw, circular R² ({here} vs {there}): {}.", circular.join(", "));
    }
    if let Some((_, a, b)) = split {
        let mut targets: Vec<&str> = Vec::new();
        for (t, _) in &deltas {
            if !targets.contains(&t.as_str()) {
                targets.push(t);
            }
        }
        let per: Vec<String> = targets.iter().map(|t| format!("{t} {}", delta(median(deltas.iter().filter(|d| d.0 == *t).map(|d| d.1))))).collect();
        let _ = writeln!(
            s,
            "\nMedian ΔR² (`{a}` − `{b}`) over the models: {}. Consecutive frames of a flight are 5 cm / 5° apart, so a random split tests on near-copies of training frames and its R² measures how well a model recalls routes it has seen; with whole flights held out the test routes were never flown in training, which is what a drone on a new route meets.",
            per.join(", ")
        );
    }
    s.push('\n');
    s
}
