//! `report.md` and `report.csv`: each published table beside ours. An
//! undefined R² (NaN) is written "undefined" in `report.md` and `NaN` in
//! `report.csv`, never as a number.

use std::fmt::Write as _;

use crate::eval::RunRecord;

use super::compare::{table6_pnp_row, table6_row, table6_tracking_row, CellCheck, Comparison};
use super::paper::Table6Row;
use super::tracking::SummaryLine;

pub(super) fn f(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "–".into()
    }
}

/// An R² to `d` decimals, or "undefined".
pub(super) fn r2f(v: f64, d: usize) -> String {
    if v.is_nan() {
        "undefined".into()
    } else {
        f(v, d)
    }
}

/// A ΔR² with its sign, or "–" when either side is undefined.
pub(super) fn delta(v: f64) -> String {
    if v.is_finite() {
        format!("{v:+.4}")
    } else {
        "–".into()
    }
}

/// `report.csv`: one row per published cell.
pub const REPORT_COLUMNS: [&str; 16] = [
    "table",
    "target",
    "paper_model",
    "model",
    "mae",
    "mae_paper",
    "r2",
    "r2_paper",
    "delta_r2",
    "tolerance",
    "within",
    "fit_s",
    "train_s_paper",
    "predict_s",
    "test_s_paper",
    "cv_r2_mean",
];

pub fn report_csv(cmp: &Comparison) -> String {
    let mut s = REPORT_COLUMNS.join(",");
    s.push('\n');
    for c in &cmp.cells {
        let o = c.ours.as_ref();
        let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            c.table,
            c.target.name(),
            c.paper.model,
            c.model,
            opt(o.map(|o| o.holdout.mae)),
            c.paper.mae,
            opt(o.map(|o| o.holdout.r2)),
            c.paper.r2,
            opt(c.delta_r2()),
            c.tolerance,
            c.within().map_or(String::new(), |w| w.to_string()),
            opt(o.map(|o| o.fit_s)),
            c.paper.train_s,
            opt(o.map(|o| o.predict_s)),
            c.paper.test_s,
            opt(o.and_then(|o| o.cv_r2_mean)),
        );
    }
    s
}

fn unit(target: &str) -> &'static str {
    if target == "yaw" {
        "°"
    } else {
        "m"
    }
}

/// `report.md`; with `tracking` (a tracking run's `summary.csv` rows), Table 6
/// gains the "ArUco and IMU" row of the fused tracking.
pub fn report_md(rec: &RunRecord, cmp: &Comparison, published6: &[Table6Row], plots: &[(String, String)], tracking: Option<&[SummaryLine]>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# vfmbench report: `{}`\n", rec.name);
    let _ = writeln!(
        s,
        "Reproduction of Ekici et al., *Warehouse Drone*, Drones 2023, 7(1):3, Tables 2–6. Dataset: {} rows ({} train / {} test), {} features, source `{}`, SHA-256 `{}`. Seed {}. vfmbench {} on {} {} with {} threads. Timings are wall seconds on that machine; the paper's are on the authors' (unknown) machine.\n",
        rec.dataset.rows,
        rec.protocol.n_train,
        rec.protocol.n_test,
        rec.dataset.features,
        rec.dataset.source,
        &rec.dataset.sha256[..16.min(rec.dataset.sha256.len())],
        rec.seed,
        rec.vfmbench_version,
        rec.environment.os,
        rec.environment.arch,
        rec.environment.threads
    );
    let failures = cmp.failures();
    if failures.is_empty() {
        let _ = writeln!(s, "**Verification: every compared R² is within tolerance.**\n");
    } else {
        let _ = writeln!(s, "**Verification: {} cell(s) outside tolerance or missing.**\n", failures.len());
        for fl in &failures {
            let _ = writeln!(s, "- {fl}");
        }
        s.push('\n');
    }
    let mut tables: Vec<u8> = cmp.cells.iter().map(|c| c.table).collect();
    tables.dedup();
    for t in tables {
        let cells: Vec<_> = cmp.cells.iter().filter(|c| c.table == t).collect();
        let target = cells[0].target.name();
        let u = unit(target);
        let _ = writeln!(s, "## Table {t} — {target}\n");
        let _ = writeln!(s, "| paper row | our model | MAE ({u}) ours | paper | R² ours | paper | ΔR² | tol | ok | CV R² (mean ± std) | fit s ours | paper train s | predict s ours | paper test s |");
        let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|:-:|---:|---:|---:|---:|---:|");
        for c in &cells {
            let o = c.ours.as_ref();
            let ok = match c.within() {
                Some(true) => "✓",
                Some(false) => "✗",
                None => "missing",
            };
            let cv =
                o.and_then(|o| o.cv_r2_mean.zip(o.cv_r2_std))
                    .map_or("–".into(), |(m, sd)| if m.is_nan() { r2f(m, 4) } else { format!("{} ± {}", f(m, 4), f(sd, 4)) });
            let _ = writeln!(
                s,
                "| {} | `{}` | {} | {} | {} | {} | {} | ±{} | {} | {} | {} | {} | {} | {} |",
                c.paper.model,
                c.model,
                o.map_or("–".into(), |o| f(o.holdout.mae, 3)),
                f(c.paper.mae, 3),
                o.map_or("–".into(), |o| r2f(o.holdout.r2, 4)),
                f(c.paper.r2, 3),
                c.delta_r2().map_or("–".into(), delta),
                c.tolerance,
                ok,
                cv,
                o.map_or("–".into(), |o| f(o.fit_s, 3)),
                f(c.paper.train_s, 3),
                o.map_or("–".into(), |o| f(o.predict_s, 3)),
                f(c.paper.test_s, 3)
            );
        }
        for c in cells.iter().filter(|c| c.reason.is_some()) {
            let _ = writeln!(s, "\n- {}: tolerance ±{} — {}", c.paper.model, c.tolerance, c.reason.as_deref().unwrap_or(""));
        }
        if let Some(r) = cmp.rankings.iter().find(|r| r.table == t) {
            let _ = writeln!(
                s,
                "\nRanking by R² — paper: {}; ours: {} ({}).",
                r.paper.join(" > "),
                r.ours.join(" > "),
                if r.matches() { "same" } else { "differs" }
            );
        }
        if target == "yaw" {
            let circ: Vec<String> =
                cells.iter().filter_map(|c| c.ours.as_ref().and_then(|o| o.holdout.circular_mae.map(|m| format!("{} {}°", c.paper.model, f(m, 2))))).collect();
            if !circ.is_empty() {
                let _ = writeln!(s, "\nYaw MAE with differences wrapped to ±180° (circular): {}.", circ.join(", "));
            }
            let circ_r2: Vec<String> =
                cells.iter().filter_map(|c| c.ours.as_ref().and_then(|o| o.holdout.circular_r2.map(|v| format!("{} {}", c.paper.model, r2f(v, 4))))).collect();
            if !circ_r2.is_empty() {
                let _ = writeln!(
                    s,
                    "Circular R² (residuals wrapped to ±180°, spread around the circular mean; README \"Yaw as an angle\"): {}.",
                    circ_r2.join(", ")
                );
            }
        }
        s.push('\n');
    }
    if !cmp.extra.is_empty() {
        let _ = writeln!(s, "## Other models in this run\n");
        let _ = writeln!(s, "| target | model | family | MAE | R² | CV R² | fit s | predict s |");
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---:|---:|");
        for r in &cmp.extra {
            let _ = writeln!(
                s,
                "| {} | `{}` | {} | {} | {} | {} | {} | {} |",
                r.target,
                r.model,
                r.family,
                f(r.holdout.mae, 3),
                r2f(r.holdout.r2, 4),
                r.cv_r2_mean.map_or("–".into(), |v| r2f(v, 4)),
                f(r.fit_s, 3),
                f(r.predict_s, 3)
            );
        }
        s.push('\n');
        if cmp.extra.iter().any(|r| r.family == "svr") {
            let _ = writeln!(
                s,
                "`svr` is the paper's fifth method, the Support Vector Machine that §4 lists but no table reports (`paper_tables/errata.md`, E6): scikit-learn `SVR()` semantics, no published row to compare with.\n"
            );
        }
        variants_paragraph(&mut s, cmp);
    }
    let _ = writeln!(s, "## Table 6 — error per task area\n");
    let _ = writeln!(s, "Minimum error in x or y in cm; error per area = that error in **metres** divided by the task area in m² (the unit in which the paper's own \"Proposed Method\" row reads 0.152 / 150 = 0.001013; see `paper_tables/errata.md`).\n");
    let _ = writeln!(s, "| reference | method | x (m) | y (m) | z (m) | area (m²) | min x/y error (cm) | error (m) / area (m²) |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|");
    let dim = |v: Option<f64>| v.map_or("–".to_string(), |x| f(x, 2));
    // The published per-area figure as printed; ours to 6 decimals.
    let mut row = |label: &str, r: &Table6Row, per_area: String| {
        let _ = writeln!(
            s,
            "| {label} | {} | {} | {} | {} | {} | {} | {per_area} |",
            r.method,
            dim(r.x_m),
            dim(r.y_m),
            dim(r.z_m),
            f(r.area_m2, 4),
            f(r.min_error_xy_cm, 2)
        );
    };
    for r in published6 {
        row(&r.reference, r, r.error_per_area.to_string());
    }
    if let Some((r, which)) = table6_row(rec) {
        row(&format!("**vfmbench ({which})**"), &r, f(r.error_per_area, 6));
    }
    if let Some((r, which)) = table6_pnp_row(rec) {
        row(&format!("**vfmbench PnP ({which})**"), &r, f(r.error_per_area, 6));
    }
    if let Some((r, which)) = tracking.and_then(table6_tracking_row) {
        row(&format!("**vfmbench, ArUco and IMU ({which})**"), &r, f(r.error_per_area, 6));
    }
    s.push('\n');
    if !plots.is_empty() {
        let _ = writeln!(s, "## Figures\n");
        for (title, file) in plots {
            let _ = writeln!(s, "### {title}\n\n![{title}]({file})\n");
        }
    }
    s
}

/// For each published row whose family has other entries in the run (e.g. the
/// default-depth AdaBoost beside the full-depth one): the mean |ΔR²| of each
/// entry against that row, so the report says which variant matches the paper.
fn variants_paragraph(s: &mut String, cmp: &Comparison) {
    let mut lines = Vec::new();
    let mut labels: Vec<&str> = Vec::new();
    for c in &cmp.cells {
        if !labels.contains(&c.paper.model.as_str()) {
            labels.push(&c.paper.model);
        }
    }
    for label in labels {
        let cells: Vec<&CellCheck> = cmp.cells.iter().filter(|c| c.paper.model == label).collect();
        let Some(family) = cells.iter().find_map(|c| c.ours.as_ref().map(|o| o.family.clone())) else { continue };
        let mean_gap = |model: &str| -> Option<(f64, usize)> {
            let gaps: Vec<f64> = cells
                .iter()
                .filter_map(|c| {
                    let r = cmp.extra.iter().chain(c.ours.iter()).find(|r| r.model == model && r.target == c.target.name())?;
                    // An undefined R² has no gap to the published one.
                    r.holdout.r2_defined().map(|r2| (r2 - c.paper.r2).abs())
                })
                .collect();
            (!gaps.is_empty()).then(|| (gaps.iter().sum::<f64>() / gaps.len() as f64, gaps.len()))
        };
        let mut variants: Vec<&str> = Vec::new();
        for r in cmp.extra.iter().filter(|r| r.family == family) {
            if !variants.contains(&r.model.as_str()) {
                variants.push(&r.model);
            }
        }
        if variants.is_empty() {
            continue;
        }
        let compared = cells[0].model.as_str();
        let mut parts = Vec::new();
        if let Some((g, n)) = mean_gap(compared) {
            parts.push(format!("`{compared}` (compared) {g:.3} over {n}"));
        }
        for v in variants {
            if let Some((g, n)) = mean_gap(v) {
                parts.push(format!("`{v}` {g:.3} over {n}"));
            }
        }
        lines.push(format!("- {label}: {}", parts.join("; ")));
    }
    if !lines.is_empty() {
        let _ =
            writeln!(s, "Which variant matches the published row — mean |ΔR²| against it over the tables' targets (`paper_tables/errata.md`, E14 and E16):\n");
        for l in lines {
            let _ = writeln!(s, "{l}");
        }
        s.push('\n');
    }
}
