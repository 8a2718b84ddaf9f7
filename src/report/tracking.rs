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

use crate::eval::tracking::{Stats, TrackingRun, GAP_RECOVERY_S, METHODS};
use crate::sim::Warehouse;
use crate::track::TrackingConfig;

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
    let mut s = String::from("fix_source,method,frames,median_m,p95_m,max_m,yaw_median_deg,mean_nees,fixes_applied,fixes_rejected\n");
    for row in &r.summary {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            row.fix_source,
            row.method,
            row.error_m.n,
            stats_csv(&row.error_m),
            num(row.yaw_median_deg, 4),
            num(row.mean_nees, 4),
            row.applied,
            row.rejected
        );
    }
    s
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
    if let Some(p) = r.pnp_sigma {
        let _ = writeln!(s, "- `pnp` fixes: `pose::estimate_level` (tilt prior {}°); 1σ from the training rows' PnP errors (1.4826 × median |error|): x {} m, y {} m, z {} m, yaw {}°.", tc.pnp_max_tilt_deg, md(p[0], 3), md(p[1], 3), md(p[2], 3), md(deg(p[3]), 2));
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
    let _ = writeln!(s, "| fix source | method | frames | median (m) | p95 (m) | max (m) | yaw median (°) | mean NEES | fixes applied / rejected |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for row in &r.summary {
        let fx = if row.method == "imu" { "–".to_string() } else { format!("{} / {}", row.applied, row.rejected) };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {fx} |",
            row.fix_source,
            row.method,
            row.error_m.n,
            md(row.error_m.median, 3),
            md(row.error_m.p95, 3),
            md(row.error_m.max, 3),
            md(row.yaw_median_deg, 2),
            md(row.mean_nees, 2)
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
