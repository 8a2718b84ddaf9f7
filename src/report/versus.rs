//! Run beside run: the same targets and models in two results folders, side by
//! side (e.g. projected vs rendered observation, `vfmbench report --baseline`).
//! `compare` sets a run beside the paper; this module sets it beside another run.
//!
//! Owns: matching results by (target, model) and the markdown section. Must not:
//! read files (`build` does) or judge against tolerances.

use std::fmt::Write as _;

use crate::eval::RunRecord;

use super::markdown::{delta, f, r2f};

/// The same targets and models in another run (e.g. projected vs rendered observation).
pub fn baseline_section(rec: &RunRecord, other: &RunRecord, other_dir: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## This run beside `{}` ({other_dir})\n", other.name);
    let obs = |r: &RunRecord| r.config.pointer("/source/simulate/camera/observation").and_then(|v| v.as_str()).unwrap_or("dataset").to_string();
    let _ = writeln!(
        s,
        "Observation: this run `{}`, the other `{}`. Datasets: {} vs {} rows, SHA-256 `{}` vs `{}`.\n",
        obs(rec),
        obs(other),
        rec.dataset.rows,
        other.dataset.rows,
        &rec.dataset.sha256[..12.min(rec.dataset.sha256.len())],
        &other.dataset.sha256[..12.min(other.dataset.sha256.len())]
    );
    let _ = writeln!(s, "| target | model | R² here | R² there | ΔR² | MAE here | MAE there |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|");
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
    }
    s.push('\n');
    s
}
