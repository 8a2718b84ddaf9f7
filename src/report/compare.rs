//! Our run beside the paper: per published cell, our value, the paper's, ΔR²,
//! the tolerance and whether it holds; per table, the ranking by R²; and the
//! "proposed method" row of Table 6 computed from the run. Shared by `report`
//! (which prints it) and `verify` (which turns it into an exit code).
//!
//! An undefined R² (NaN, see `eval::metrics`) fails its cell with a message that
//! says so, and has no place in a ranking by R².

use crate::dataset::Target;
use crate::eval::{ModelResult, RunRecord};

use super::paper::{PublishedRow, PublishedTable, Table6Row, Tolerances};

/// One published cell against ours.
#[derive(Debug, Clone, PartialEq)]
pub struct CellCheck {
    pub table: u8,
    pub target: Target,
    pub paper: PublishedRow,
    /// The run entry compared with this row (from `tolerances.compare`).
    pub model: String,
    /// Our result, if the run has that entry for this target.
    pub ours: Option<ModelResult>,
    pub tolerance: f64,
    pub reason: Option<String>,
}

impl CellCheck {
    pub fn delta_r2(&self) -> Option<f64> {
        self.ours.as_ref().map(|o| o.holdout.r2 - self.paper.r2)
    }

    /// Our entry exists but its R² is undefined.
    pub fn undefined(&self) -> bool {
        self.ours.as_ref().is_some_and(|o| o.holdout.r2.is_nan())
    }

    /// Within tolerance (`None` when our entry is missing; `Some(false)` when
    /// its R² is undefined).
    pub fn within(&self) -> Option<bool> {
        self.delta_r2().map(|d| d.abs() <= self.tolerance + 1e-12)
    }
}

/// One table's ranking of models by R², ours and published.
#[derive(Debug, Clone, PartialEq)]
pub struct RankingCheck {
    pub table: u8,
    pub target: Target,
    /// Published labels, best first.
    pub paper: Vec<String>,
    /// The same labels ordered by our R², best first (only labels we ran).
    pub ours: Vec<String>,
}

impl RankingCheck {
    pub fn matches(&self) -> bool {
        self.paper == self.ours
    }
}

/// Everything `report` and `verify` need.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub cells: Vec<CellCheck>,
    pub rankings: Vec<RankingCheck>,
    /// Run entries that no published row is compared with, per target.
    pub extra: Vec<ModelResult>,
    pub ranking_must_match: bool,
}

impl Comparison {
    /// Cells that fail: out of tolerance, or our entry is missing.
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        for c in &self.cells {
            match (c.delta_r2(), c.within()) {
                (None, _) => out.push(format!(
                    "Table {} ({}) {}: the run has no entry `{}` for target {}",
                    c.table,
                    c.target.name(),
                    c.paper.model,
                    c.model,
                    c.target.name()
                )),
                (Some(_), _) if c.undefined() => out.push(format!(
                    "Table {} ({}) {}: R² of `{}` is undefined (the test values of {} have zero variance), so it cannot be compared with the published {:.3}",
                    c.table,
                    c.target.name(),
                    c.paper.model,
                    c.model,
                    c.target.name(),
                    c.paper.r2
                )),
                (Some(d), Some(false)) => out.push(format!(
                    "Table {} ({}) {}: R² {:.4} vs published {:.3}, ΔR² {:+.4} outside ±{}",
                    c.table,
                    c.target.name(),
                    c.paper.model,
                    c.ours.as_ref().map_or(f64::NAN, |o| o.holdout.r2),
                    c.paper.r2,
                    d,
                    c.tolerance
                )),
                _ => {}
            }
        }
        if self.ranking_must_match {
            for r in &self.rankings {
                if !r.matches() {
                    out.push(format!(
                        "Table {} ({}): ranking by R² {} differs from the paper's {}",
                        r.table,
                        r.target.name(),
                        r.ours.join(" > "),
                        r.paper.join(" > ")
                    ));
                }
            }
        }
        out
    }
}

/// Compare a run with the published tables (targets the run did not evaluate are skipped).
pub fn compare(rec: &RunRecord, tables: &[PublishedTable], tol: &Tolerances) -> Comparison {
    let mut cells = Vec::new();
    let mut rankings = Vec::new();
    let mut compared: Vec<(String, String)> = Vec::new();
    for t in tables {
        if !rec.results.iter().any(|r| r.target == t.target.name()) {
            continue;
        }
        // Only the published rows the tolerance file maps to a run entry are checked.
        for row in &t.rows {
            let Some(model) = tol.compare.get(&row.model).cloned() else { continue };
            let ours = rec.results.iter().find(|r| r.target == t.target.name() && r.model == model).cloned();
            compared.push((t.target.name().to_string(), model.clone()));
            let (tolerance, reason) = tol.for_cell(t.target, &row.model);
            cells.push(CellCheck { table: t.number, target: t.target, paper: row.clone(), model, ours, tolerance, reason: reason.map(str::to_string) });
        }
        let mut paper: Vec<&PublishedRow> = t.rows.iter().collect();
        paper.sort_by(|a, b| b.r2.total_cmp(&a.r2));
        let mut ours: Vec<(String, f64)> = cells
            .iter()
            .filter(|c| c.table == t.number)
            .filter_map(|c| c.ours.as_ref().and_then(|o| o.holdout.r2_defined()).map(|r2| (c.paper.model.clone(), r2)))
            .collect();
        ours.sort_by(|a, b| b.1.total_cmp(&a.1));
        let ran: Vec<&str> = ours.iter().map(|o| o.0.as_str()).collect();
        rankings.push(RankingCheck {
            table: t.number,
            target: t.target,
            paper: paper.iter().map(|r| r.model.clone()).filter(|m| ran.contains(&m.as_str())).collect(),
            ours: ours.into_iter().map(|o| o.0).collect(),
        });
    }
    let extra = rec.results.iter().filter(|r| !compared.contains(&(r.target.clone(), r.model.clone()))).cloned().collect();
    Comparison { cells, rankings, extra, ranking_must_match: tol.ranking_must_match }
}

/// Our "proposed method" row of Table 6: task dimensions from the world config,
/// the smallest x or y MAE of any regressor in the run (cm), and that error (m)
/// divided by the task area (m²). `None` without x and y results.
pub fn table6_row(rec: &RunRecord) -> Option<(Table6Row, String)> {
    table6_row_of(rec, false)
}

/// The same row for the geometric baseline (`model: pnp` entries), if the run has one.
pub fn table6_pnp_row(rec: &RunRecord) -> Option<(Table6Row, String)> {
    table6_row_of(rec, true)
}

/// Table 6's "ArUco and IMU" row from a tracking run's summary
/// (`report::tracking::parse_summary`): of the `fused` rows, the one with
/// the lowest mean absolute error in x or y; the task area is the hall the
/// routes were flown in. `None` without a `fused` row.
pub fn table6_tracking_row(lines: &[super::tracking::SummaryLine]) -> Option<(Table6Row, String)> {
    let (line, axis, mae) = lines
        .iter()
        .filter(|l| l.method == "fused")
        .map(|l| if l.mae_xyz_m[1] < l.mae_xyz_m[0] { (l, "y", l.mae_xyz_m[1]) } else { (l, "x", l.mae_xyz_m[0]) })
        .min_by(|a, b| a.2.total_cmp(&b.2))?;
    let [x, y, z] = line.hall_m;
    let area = x * y;
    let row = Table6Row {
        reference: "vfmbench".into(),
        method: "ArUco (simulated) and IMU, ESKF on held-out routes".into(),
        x_m: Some(x),
        y_m: Some(y),
        z_m: Some(z),
        area_m2: area,
        min_error_xy_cm: mae * 100.0,
        error_per_area: mae / area,
    };
    Some((row, format!("fused {} fixes, on {axis}", line.fix_source)))
}

fn table6_row_of(rec: &RunRecord, geometric: bool) -> Option<(Table6Row, String)> {
    let hall = rec.config.pointer("/source/simulate/world/hall_m").and_then(|v| v.as_array()).map(|a| a.iter().filter_map(|v| v.as_f64()).collect::<Vec<_>>());
    let best = rec
        .results
        .iter()
        .filter(|r| (r.target == "x" || r.target == "y") && (r.family == crate::models::registry::PNP) == geometric)
        .min_by(|a, b| a.holdout.mae.total_cmp(&b.holdout.mae))?;
    let (x, y, z) = match hall.as_deref() {
        Some([x, y, z]) => (Some(*x), Some(*y), Some(*z)),
        _ => (None, None, None),
    };
    let area = x.zip(y).map_or(f64::NAN, |(a, b)| a * b);
    let row = Table6Row {
        reference: "vfmbench".into(),
        method: if geometric { "ArUco (simulated), PnP from the marker map".into() } else { "ArUco (simulated), best model".into() },
        x_m: x,
        y_m: y,
        z_m: z,
        area_m2: area,
        min_error_xy_cm: best.holdout.mae * 100.0,
        error_per_area: best.holdout.mae / area,
    };
    Some((row, format!("{} on {}", best.model, best.target)))
}
