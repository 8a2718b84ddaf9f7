//! `vfmbench track` end to end (issue 13): the files it writes, their
//! schema, that two runs write the same bytes, and that bad input is refused
//! with exit 2 and nothing written.

use crate::util::*;

/// A small tracking experiment: 16 flights, PnP and one regressor.
const SMALL: &str = "name: tracking\nseed: 5\nflights: {count: 16, samples: 1000}\nprotocol: {split: by_flight, cv_folds: 2}\nmodels:\n  - model: knn\ntracking:\n  gaps_s: [1, 2]\n";

#[test]
fn track_writes_the_summary_gaps_plots_and_report_the_same_way_twice() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("tracking.yaml"), SMALL).unwrap();
    let out = run_in(tmp.path(), &["-q", "track", "tracking.yaml", "--results", "a"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let dir = tmp.path().join("a/tracking");
    for f in ["summary.csv", "gaps.csv", "since_fix.csv", "report.md", "plots/routes_pnp.png", "plots/routes_knn.png", "plots/error_vs_since_fix.png"] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    let summary = Csv::parse(&std::fs::read_to_string(dir.join("summary.csv")).unwrap());
    for col in ["fix_source", "method", "median_m", "p95_m", "max_m", "yaw_median_deg", "mean_nees"] {
        assert!(summary.header.iter().any(|h| h == col), "column {col}");
    }
    let n = summary.rows.len();
    let pairs: Vec<(String, String)> = (0..n).map(|r| (summary.get(r, "fix_source").to_string(), summary.get(r, "method").to_string())).collect();
    let want: Vec<(String, String)> =
        ["pnp", "knn"].iter().flat_map(|s| ["fixes", "imu", "fused"].iter().map(move |m| (s.to_string(), m.to_string()))).collect();
    assert_eq!(pairs, want);
    for r in 0..n {
        let med: f64 = summary.get(r, "median_m").parse().unwrap();
        assert!(med.is_finite() && med >= 0.0);
    }
    // PnP fused beats holding the last PnP fix in the median (the point of fusion).
    let med = |s: &str, m: &str| -> f64 {
        (0..n).find(|&r| summary.get(r, "fix_source") == s && summary.get(r, "method") == m).map(|r| summary.get(r, "median_m").parse().unwrap()).unwrap()
    };
    assert!(med("pnp", "fused") < med("pnp", "fixes"), "fused {} vs fixes {}", med("pnp", "fused"), med("pnp", "fixes"));
    assert!(med("pnp", "imu") > med("pnp", "fused"), "unaided dead reckoning drifts");
    let gaps = Csv::parse(&std::fs::read_to_string(dir.join("gaps.csv")).unwrap());
    assert_eq!(gaps.rows.len(), 2 * 2 * 2, "2 sources × fixes/fused × 2 gaps");
    // Deterministic: a second run writes the same tables and figures.
    let out = run_in(tmp.path(), &["-q", "--threads", "1", "track", "tracking.yaml", "--results", "b"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    for f in ["summary.csv", "gaps.csv", "since_fix.csv", "report.md", "plots/routes_pnp.png"] {
        assert_eq!(std::fs::read(dir.join(f)).unwrap(), std::fs::read(tmp.path().join("b/tracking").join(f)).unwrap(), "{f} differs between runs");
    }
}

#[test]
fn track_refuses_an_experiment_without_a_tracking_section_and_bad_keys() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("plain.yaml"), "name: plain\nprotocol: {split: by_flight}\nmodels:\n  - model: knn\n").unwrap();
    std::fs::write(tmp.path().join("bad.yaml"), "name: bad\nprotocol: {split: by_flight}\nmodels:\n  - model: knn\ntracking:\n  gaps_s: [0]\n").unwrap();
    for (f, want) in [("plain.yaml", "has no `tracking:` section"), ("bad.yaml", "tracking.gaps_s[0]")] {
        let out = run_in(tmp.path(), &["-q", "track", f]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{f}: {err}");
        assert!(err.starts_with("error: ") && err.contains(want), "{f}: {err}");
        assert!(!tmp.path().join("results").exists(), "{f}: nothing written");
    }
}

#[test]
fn experiment_refuses_a_tracking_file_and_an_inventory_file_naming_their_commands() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("tracking.yaml"), SMALL).unwrap();
    std::fs::copy(root().join("experiments/inventory.yaml"), tmp.path().join("inventory.yaml")).unwrap();
    for (f, want) in [("tracking.yaml", "run `vfmbench track tracking.yaml`"), ("inventory.yaml", "run `vfmbench count inventory.yaml`")] {
        let out = run_in(tmp.path(), &["-q", "experiment", f]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{f}: {err}");
        assert!(err.starts_with("error: ") && err.contains(want), "{f}: {err}");
        assert!(!tmp.path().join("results").exists(), "{f}: nothing written");
    }
}

#[test]
fn the_summary_has_per_axis_errors_and_the_pnp_covariance_is_calibrated() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("tracking.yaml"), SMALL).unwrap();
    let out = run_in(tmp.path(), &["-q", "track", "tracking.yaml", "--results", "a"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let dir = tmp.path().join("a/tracking");
    let s = Csv::parse(&std::fs::read_to_string(dir.join("summary.csv")).unwrap());
    let head: Vec<&str> = s.header.iter().map(|h| h.as_str()).collect();
    assert_eq!(&head[10..], ["x_mae_m", "y_mae_m", "z_mae_m", "nees_median", "nees_p95", "hall_x_m", "hall_y_m", "hall_z_m"], "appended at the end");
    for r in 0..s.rows.len() {
        for c in ["x_mae_m", "y_mae_m", "z_mae_m"] {
            let v: f64 = s.get(r, c).parse().unwrap();
            assert!(v.is_finite() && v >= 0.0, "{c} {v}");
        }
        let (median, p95): (f64, f64) = (s.get(r, "nees_median").parse().unwrap(), s.get(r, "nees_p95").parse().unwrap());
        assert!(median <= p95, "row {r}");
        assert_eq!((s.get(r, "hall_x_m"), s.get(r, "hall_y_m"), s.get(r, "hall_z_m")), ("10", "15", "5"));
    }
    // The PnP fixes' covariance: fitted on the training rows to a mean NEES of
    // 4 there; on the held-out routes' fixes the mean stays near it (the
    // constant covariance gave 20–30).
    let r = (0..s.rows.len()).find(|&r| s.get(r, "fix_source") == "pnp" && s.get(r, "method") == "fixes").unwrap();
    let nees: f64 = s.get(r, "mean_nees").parse().unwrap();
    assert!((1.0..10.0).contains(&nees), "pnp fixes mean NEES {nees}");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("this model 4.00 /"), "the training mean NEES is 4 by construction:\n{md}");
}

#[test]
fn the_static_alignment_slows_the_drift_in_gaps_and_dead_reckoning() {
    // Without the alignment (`alignment_s: 0`) the filter starts its biases at
    // zero with the ±1 °/s turn-on spread; with it, at the measured biases.
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("with.yaml"), SMALL).unwrap();
    std::fs::write(tmp.path().join("without.yaml"), SMALL.replace("  gaps_s: [1, 2]\n", "  gaps_s: [1, 2]\n  alignment_s: 0\n")).unwrap();
    let mut got = Vec::new();
    for f in ["with.yaml", "without.yaml"] {
        let out = run_in(tmp.path(), &["-q", "track", f, "--results", &format!("out-{f}")]);
        assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
        let dir = tmp.path().join(format!("out-{f}")).join("tracking");
        let s = Csv::parse(&std::fs::read_to_string(dir.join("summary.csv")).unwrap());
        let g = Csv::parse(&std::fs::read_to_string(dir.join("gaps.csv")).unwrap());
        let imu = (0..s.rows.len()).find(|&r| s.get(r, "fix_source") == "pnp" && s.get(r, "method") == "imu").unwrap();
        let gap2 = (0..g.rows.len()).find(|&r| g.get(r, "fix_source") == "pnp" && g.get(r, "method") == "fused" && g.get(r, "gap_s") == "2").unwrap();
        got.push((s.get(imu, "median_m").parse::<f64>().unwrap(), g.get(gap2, "median_m").parse::<f64>().unwrap()));
    }
    let ((imu_with, gap_with), (imu_without, gap_without)) = (got[0], got[1]);
    assert!(imu_with < 0.8 * imu_without, "dead reckoning median {imu_with} with vs {imu_without} without");
    assert!(gap_with < 0.9 * gap_without, "2 s gap fused median {gap_with} with vs {gap_without} without");
}
