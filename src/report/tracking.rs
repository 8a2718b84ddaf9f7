//! The files of a tracking run (`vfmbench track`, issue 13): what
//! `eval::tracking` measured, as tables, a report and route plots.
//!
//! # `summary.csv` (one row per fix source × method)
//!
//! | column | meaning |
//! |---|---|
//! | `fix_source` | `pnp`, or the best regressor's entry name |
//! | `method` | `fixes` (latest fix held), `imu` (dead reckoning from the first fix), `fused` (ESKF with every fix, gated) |
//! | `frames` | frames scored (from the source's first fix on each route) |
//! | `median_m`, `p95_m`, `max_m` | horizontal position error √(dx² + dy²), metres |
//! | `yaw_median_deg` | median absolute heading error, degrees |
//! | `mean_nees` | `imu`/`fused`: mean pose NEES (6 dof, consistent ≈ 6); `fixes`: mean NEES of the fixes against their stated covariance (4 dof, consistent ≈ 4) |
//! | `fixes_applied`, `fixes_rejected` | `fused`: fixes the gate let through and rejected; `fixes`: fixes available; `imu`: 0 |
//! | `x_mae_m`, `y_mae_m`, `z_mae_m` | mean absolute error per axis over the same frames, metres (Table 6's "minimum error in x or y" is the smaller of x and y) |
//! | `nees_median`, `nees_p95` | median and p95 of the NEES values averaged in `mean_nees` |
//! | `hall_x_m`, `hall_y_m`, `hall_z_m` | the hall the routes were flown in (`world.hall_m`), the same on every row: Table 6's task dimensions |
//!
//! The last eight columns were appended after the first ten (which keep
//! their order); `vfmbench report DIR --tracking results/tracking` reads
//! them with [`parse_summary`] for Table 6's fused row.
//!
//! `gaps.csv`: `fix_source,method,gap_s,windows,median_m,p95_m,max_m` — the
//! error at the end of withheld windows of `gap_s` seconds. `since_fix.csv`:
//! `fix_source,method,since_lo_s,since_hi_s,frames,median_m,p95_m,max_m` —
//! every frame's error binned by the time since its last fix.
//!
//! Numbers are written with fixed decimals (6 for metres, 4 for degrees and
//! NEES) so that the tables are byte-identical across runs; timings go only
//! into `report.md`.
//!
//! Owns: the table layouts, the report text and which figures are drawn.
//! Must not: compute statistics (`eval::tracking`) or write files (the CLI does).

use std::fmt::Write as _;
use std::path::Path;

use crate::eval::tracking::{Stats, TrackingRun, GAP_RECOVERY_S, METHODS, PNP_DISTANCE_POWER, PNP_MIN_DISTANCE_M};
use crate::sim::Warehouse;
use crate::track::{PnpCovariance, TrackingConfig};

use super::route_plots::{error_vs_figure, route_figure, BinnedSeries, RoutePanel};
use super::routes::floor_plan;

/// Routes drawn per fix source.
pub const ROUTES_DRAWN: usize = 4;

fn num(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        String::new()
    }
}

fn md(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "–".into()
    }
}

fn stats_csv(s: &Stats) -> String {
    format!("{},{},{}", num(s.median, 6), num(s.p95, 6), num(s.max, 6))
}

/// `summary.csv`.
pub fn summary_csv(r: &TrackingRun) -> String {
    let mut s = SUMMARY_COLUMNS.join(",");
    s.push('\n');
    for row in &r.summary {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            row.fix_source,
            row.method,
            row.error_m.n,
            stats_csv(&row.error_m),
            num(row.yaw_median_deg, 4),
            num(row.mean_nees, 4),
            row.applied,
            row.rejected,
            num(row.mae_xyz_m[0], 6),
            num(row.mae_xyz_m[1], 6),
            num(row.mae_xyz_m[2], 6),
            num(row.nees_median, 4),
            num(row.nees_p95, 4),
            r.hall_m[0],
            r.hall_m[1],
            r.hall_m[2]
        );
    }
    s
}

/// The columns of `summary.csv`, in order.
pub const SUMMARY_COLUMNS: [&str; 18] = [
    "fix_source",
    "method",
    "frames",
    "median_m",
    "p95_m",
    "max_m",
    "yaw_median_deg",
    "mean_nees",
    "fixes_applied",
    "fixes_rejected",
    "x_mae_m",
    "y_mae_m",
    "z_mae_m",
    "nees_median",
    "nees_p95",
    "hall_x_m",
    "hall_y_m",
    "hall_z_m",
];

/// What Table 6 needs of one `summary.csv` row.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryLine {
    pub fix_source: String,
    pub method: String,
    /// Mean absolute error per axis (x, y, z), metres.
    pub mae_xyz_m: [f64; 3],
    pub hall_m: [f64; 3],
}

/// Read a tracking run's `summary.csv` (text `text`, named `path` in errors):
/// the header must be [`SUMMARY_COLUMNS`]; every row needs a known method and
/// finite, non-negative per-axis errors and positive hall dimensions.
pub fn parse_summary(text: &str, path: &Path) -> Result<Vec<SummaryLine>, String> {
    let name = path.display();
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| format!("{name}: empty; expected a `vfmbench track` summary.csv"))?;
    if header.split(',').collect::<Vec<_>>() != SUMMARY_COLUMNS {
        return Err(format!("{name}: not a `vfmbench track` summary.csv (rerun `vfmbench track`): the header must be {}", SUMMARY_COLUMNS.join(",")));
    }
    let col = |c: &str| SUMMARY_COLUMNS.iter().position(|h| *h == c).unwrap_or(0);
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let at = i + 2;
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != SUMMARY_COLUMNS.len() {
            return Err(format!("{name}:{at}: expected {} fields, found {}", SUMMARY_COLUMNS.len(), f.len()));
        }
        let method = f[col("method")];
        if !METHODS.contains(&method) {
            return Err(format!("{name}:{at}: method `{method}` is not one of {}", METHODS.join(", ")));
        }
        let number = |c: &str, positive: bool| -> Result<f64, String> {
            let v: f64 = f[col(c)].parse().map_err(|_| format!("{name}:{at}: {c} `{}` is not a number", f[col(c)]))?;
            let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
            if ok {
                Ok(v)
            } else {
                Err(format!("{name}:{at}: {c} is {v}; it must be a finite number {}", if positive { "> 0" } else { ">= 0" }))
            }
        };
        out.push(SummaryLine {
            fix_source: f[col("fix_source")].to_string(),
            method: method.to_string(),
            mae_xyz_m: [number("x_mae_m", false)?, number("y_mae_m", false)?, number("z_mae_m", false)?],
            hall_m: [number("hall_x_m", true)?, number("hall_y_m", true)?, number("hall_z_m", true)?],
        });
    }
    if !out.iter().any(|l| l.method == "fused") {
        return Err(format!("{name}: no `fused` row; Table 6's \"ArUco and IMU\" row needs one"));
    }
    Ok(out)
}

/// `gaps.csv`.
pub fn gaps_csv(r: &TrackingRun) -> String {
    let mut s = String::from("fix_source,method,gap_s,windows,median_m,p95_m,max_m\n");
    for g in &r.gaps {
        let _ = writeln!(s, "{},{},{},{},{}", g.fix_source, g.method, g.gap_s, g.error_m.n, stats_csv(&g.error_m));
    }
    s
}

/// `since_fix.csv`.
pub fn since_fix_csv(r: &TrackingRun) -> String {
    let mut s = String::from("fix_source,method,since_lo_s,since_hi_s,frames,median_m,p95_m,max_m\n");
    for b in &r.since_fix {
        let hi = if b.hi_s.is_finite() { b.hi_s.to_string() } else { "inf".into() };
        let _ = writeln!(s, "{},{},{},{hi},{},{}", b.fix_source, b.method, b.lo_s, b.error_m.n, stats_csv(&b.error_m));
    }
    s
}

/// All files of `results/tracking/`: (name, bytes).
pub fn files(r: &TrackingRun, tc: &TrackingConfig, world: Option<&Warehouse>, experiment: &str) -> Result<Vec<(String, Vec<u8>)>, String> {
    let mut out = vec![
        ("summary.csv".to_string(), summary_csv(r).into_bytes()),
        ("gaps.csv".to_string(), gaps_csv(r).into_bytes()),
        ("since_fix.csv".to_string(), since_fix_csv(r).into_bytes()),
    ];
    let plan = world.map(floor_plan);
    let mut figures = Vec::new();
    let sources: Vec<String> = r.paths.first().map(|p| p.by_source.iter().map(|s| s.0.clone()).collect()).unwrap_or_default();
    for (si, src) in sources.iter().enumerate() {
        let panels: Vec<RoutePanel> = r
            .paths
            .iter()
            .take(ROUTES_DRAWN)
            .map(|p| {
                let (_, fixes, fused) = &p.by_source[si];
                RoutePanel {
                    title: format!("flight {}", p.flight),
                    truth: p.truth.clone(),
                    models: vec![(format!("{src} fixes"), fixes.clone()), ("fused".to_string(), fused.clone())],
                }
            })
            .collect();
        let fig = route_figure(&format!("Held-out routes: truth, {src} fixes and the fused track"), plan.as_ref(), &panels)?;
        let name = format!("plots/routes_{src}.png");
        figures.push((name.clone(), format!("Routes with {src} fixes")));
        out.push((name, fig.png));
    }
    // Error against the time since the last fix.
    let series: Vec<BinnedSeries> = r
        .summary
        .iter()
        .filter(|s| s.method != "imu")
        .map(|s| {
            let bins: Vec<_> = r.since_fix.iter().filter(|b| b.fix_source == s.fix_source && b.method == s.method && b.error_m.n >= 5).collect();
            BinnedSeries {
                model: format!("{} {}", s.fix_source, s.method),
                at: bins.iter().map(|b| if b.hi_s.is_finite() { 0.5 * (b.lo_s + b.hi_s) } else { b.lo_s + 1.0 }).collect(),
                median: bins.iter().map(|b| b.error_m.median).collect(),
                p95: bins.iter().map(|b| b.error_m.p95).collect(),
            }
        })
        .collect();
    let fig = error_vs_figure("Position error against the time since the last fix", "time since the last fix (s, bin centre)", &series, false)?;
    out.push(("plots/error_vs_since_fix.png".to_string(), fig.png));
    figures.push(("plots/error_vs_since_fix.png".to_string(), "Error against the time since the last fix".to_string()));
    out.push(("report.md".to_string(), report_md(r, tc, experiment, &figures).into_bytes()));
    Ok(out)
}

fn report_md(r: &TrackingRun, tc: &TrackingConfig, experiment: &str, figures: &[(String, String)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Tracking along the held-out routes\n");
    let _ = writeln!(
        s,
        "Experiment `{experiment}`: {} held-out routes, {} frames, {:.1} s of flight in all. \
         Fixes-only (the latest fix held), IMU-only dead reckoning (the ESKF from the first fix, no further fixes) \
         and the fused ESKF (every fix, gated at d² > {:.2}, the χ²(4) quantile of {}). \
         Time base: {} m/s, {}°/s, camera {} Hz; IMU {} Hz with the BMI088 figures of `sim::settings::motion` \
         (see `src/eval/tracking.rs` for every definition).\n",
        r.routes, r.frames, r.route_seconds, r.gate, tc.gate_probability, tc.timing.speed_m_s, tc.timing.yaw_rate_deg_s, tc.timing.camera_hz, tc.imu.rate_hz
    );
    let deg = |v: f64| v.to_degrees();
    if let Some(m) = &r.pnp_model {
        let k = |c: usize| format!("{} / {}", md(m.scale * m.k[0][c], 4), md(m.scale * m.k[1][c], 4));
        let _ = writeln!(
            s,
            "- `pnp` fixes: `pose::estimate_level` (tilt prior {}°); {} 1σ = s·k·d^p from the training rows' PnP errors ({} rows with one marker / {} with several), d the distance to the nearest detected marker (≥ {} m), p = {} for x, y, z and {} for yaw; s·k (one marker / several): x {}, y {}, z {} m/m², yaw {} rad/m; s = {} (training mean NEES 4). Training rows' NEES (4 dof) mean / median / p95: constant 1σ (x {} m, y {} m, z {} m, yaw {}°: 1.4826 × median |error|) {} / {} / {}; this model {} / {} / {}.",
            tc.pnp_max_tilt_deg,
            match tc.pnp_covariance {
                PnpCovariance::Distance => "the filter uses the distance model (`tracking.pnp_covariance: distance`):",
                PnpCovariance::Constant => "the filter uses the constant 1σ below (`tracking.pnp_covariance: constant`); the distance model would be",
            },
            m.rows[0],
            m.rows[1],
            PNP_MIN_DISTANCE_M,
            PNP_DISTANCE_POWER[0],
            PNP_DISTANCE_POWER[3],
            k(0),
            k(1),
            k(2),
            k(3),
            md(m.scale, 3),
            md(m.constant_sigma[0], 3),
            md(m.constant_sigma[1], 3),
            md(m.constant_sigma[2], 3),
            md(deg(m.constant_sigma[3]), 2),
            md(m.train_nees_constant.0, 2),
            md(m.train_nees_constant.1, 2),
            md(m.train_nees_constant.2, 2),
            md(m.train_nees.0, 2),
            md(m.train_nees.1, 2),
            md(m.train_nees.2, 2)
        );
    }
    if r.alignment_s > 0.0 {
        let _ = writeln!(
            s,
            "- Start biases: a {} s static alignment at rest before each flight (`tracking.alignment_s`; gyro bias and accelerometer z bias measured, the horizontal accelerometer biases keep the datasheet's turn-on spread).",
            r.alignment_s
        );
    } else {
        let _ = writeln!(s, "- Start biases: no static alignment (`tracking.alignment_s: 0`): zero, with the datasheet's turn-on spread.");
    }
    if let Some((name, p)) = &r.best {
        let _ = writeln!(
            s,
            "- best regressor `{name}` (lowest CV horizontal RMSE): its held-out predictions; 1σ from its CV residuals: x {} m, y {} m, z {} m, yaw {}°.",
            md(p[0], 3),
            md(p[1], 3),
            md(p[2], 3),
            md(deg(p[3]), 2)
        );
    }
    let _ = writeln!(s, "\n## Summary\n");
    let _ = writeln!(s, "| fix source | method | frames | median (m) | p95 (m) | max (m) | yaw median (°) | mean NEES | NEES median / p95 | MAE x / y / z (m) | fixes applied / rejected |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for row in &r.summary {
        let fx = if row.method == "imu" { "–".to_string() } else { format!("{} / {}", row.applied, row.rejected) };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} / {} / {} | {fx} |",
            row.fix_source,
            row.method,
            row.error_m.n,
            md(row.error_m.median, 3),
            md(row.error_m.p95, 3),
            md(row.error_m.max, 3),
            md(row.yaw_median_deg, 2),
            md(row.mean_nees, 2),
            md(row.nees_median, 2),
            md(row.nees_p95, 2),
            md(row.mae_xyz_m[0], 3),
            md(row.mae_xyz_m[1], 3),
            md(row.mae_xyz_m[2], 3)
        );
    }
    let _ = writeln!(s, "\nNEES: `imu` and `fused` — the pose NEES (6 degrees of freedom; a consistent filter averages 6); `fixes` — the fixes against their own stated covariance (4 degrees of freedom; 4 if the stated covariance is right).\n");
    let _ = writeln!(s, "## Gaps (fixes withheld)\n");
    let _ = writeln!(s, "Fixes withheld in windows of g seconds, one every g + {GAP_RECOVERY_S} s; the horizontal error at each window's last frame.\n");
    let _ = writeln!(s, "| fix source | method | gap (s) | windows | median (m) | p95 (m) | max (m) |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|");
    for g in &r.gaps {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            g.fix_source,
            g.method,
            g.gap_s,
            g.error_m.n,
            md(g.error_m.median, 3),
            md(g.error_m.p95, 3),
            md(g.error_m.max, 3)
        );
    }
    let _ = writeln!(s, "\n## Error against the time since the last fix (natural gaps)\n");
    let _ = writeln!(s, "| fix source | method | since last fix (s) | frames | median (m) | p95 (m) |");
    let _ = writeln!(s, "|---|---|---|---:|---:|---:|");
    for b in &r.since_fix {
        let hi = if b.hi_s.is_finite() { format!("{}", b.hi_s) } else { "∞".into() };
        let _ =
            writeln!(s, "| {} | {} | [{}, {hi}) | {} | {} | {} |", b.fix_source, b.method, b.lo_s, b.error_m.n, md(b.error_m.median, 3), md(b.error_m.p95, 3));
    }
    let _ = writeln!(s, "\n## Figures\n");
    for (path, title) in figures {
        let _ = writeln!(s, "![{title}]({path})\n");
    }
    let _ = writeln!(
        s,
        "Methods in every table: {}. The wall times of the run are printed by `vfmbench track`, not written here (the files are byte-identical across runs).",
        METHODS.join(", ")
    );
    s
}
