//! `report` and `verify` read results only; `verify` exits 1 when a cell leaves
//! its tolerance.

use crate::util::*;

/// Run the smoke experiment with entries named as the tolerance file expects.
fn smoke_run(dir: &std::path::Path) -> std::path::PathBuf {
    let yaml = "name: rep\nseed: 3\nflights: {count: 20, samples: 400}\nprotocol: {cv_folds: 0}\nmodels:\n  - model: knn\n";
    std::fs::write(dir.join("rep.yaml"), yaml).unwrap();
    let out = run_in(dir, &["-q", "experiment", "rep.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    dir.join("results/rep")
}

/// A tolerance file comparing only K-NN, with bound `tol`.
fn tolerances(dir: &std::path::Path, tol: f64) -> std::path::PathBuf {
    let p = dir.join(format!("tol-{tol}.yaml"));
    std::fs::write(&p, format!("default_r2: {tol}\nranking_must_match: false\ncompare: {{K-NN: knn}}\n")).unwrap();
    p
}

/// Set every K-NN R² in run.json to the paper's value plus `delta`.
fn doctor(run_dir: &std::path::Path, delta: f64) {
    let path = run_dir.join("run.json");
    let mut rec: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let paper = [("x", 0.976), ("y", 0.953), ("z", 0.966), ("yaw", 0.762)];
    for r in rec["results"].as_array_mut().unwrap() {
        let t = r["target"].as_str().unwrap().to_string();
        let p = paper.iter().find(|(n, _)| *n == t).unwrap().1;
        r["holdout"]["r2"] = serde_json::json!(p + delta);
    }
    std::fs::write(&path, serde_json::to_string_pretty(&rec).unwrap()).unwrap();
}

#[test]
fn verify_passes_within_and_fails_outside_tolerance() {
    let tmp = tempfile::tempdir().unwrap();
    let run = smoke_run(tmp.path());
    let tol = tolerances(tmp.path(), 0.02);
    doctor(&run, 0.015);
    let out = run_in(tmp.path(), &["verify", run.to_str().unwrap(), "--tolerances", tol.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}{}", text(&out.stdout), text(&out.stderr));
    assert!(text(&out.stdout).contains("verify: 4 cells within tolerance"));
    doctor(&run, -0.03);
    let out = run_in(tmp.path(), &["verify", run.to_str().unwrap(), "--tolerances", tol.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(err.contains("Table 2 (x) K-NN: R² 0.9460 vs published 0.976, ΔR² -0.0300 outside ±0.02"), "{err}");
    assert!(err.contains("4 of 4 checks failed"), "{err}");
    // The built-in tolerances compare all five families; this run has only k-NN.
    let out = run_in(tmp.path(), &["verify", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("the run has no entry `random_forest` for target x"));
}

#[test]
fn report_writes_tables_and_figures_from_results_only() {
    let tmp = tempfile::tempdir().unwrap();
    let run = smoke_run(tmp.path());
    let tol = tolerances(tmp.path(), 0.02);
    doctor(&run, 0.0);
    // The run was simulated in memory: the results folder is all report has.
    let out = run_in(tmp.path(), &["report", run.to_str().unwrap(), "--tolerances", tol.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(md.contains("## Table 2 — x") && md.contains("## Table 5 — yaw") && md.contains("## Table 6"), "{md}");
    assert!(md.contains("| K-NN | `knn` |") && md.contains("| 0.976 | +0.0000 | ±0.02 | ✓ |"), "{md}");
    assert!(md.contains("**vfmbench (knn on"), "our Table 6 row");
    let csv = std::fs::read_to_string(run.join("report.csv")).unwrap();
    assert!(csv.starts_with("table,target,paper_model,model,mae,mae_paper,r2,r2_paper,delta_r2,tolerance,within"));
    assert_eq!(csv.lines().count(), 5);
    for f in ["plots/fig7_x_best.png", "plots/fig10_yaw_best.svg", "plots/z_all_models.png", "plots/r2_vs_paper.png"] {
        let bytes = std::fs::read(run.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(bytes.len() > 1000, "{f} is empty");
    }
    let png = image::open(run.join("plots/fig7_x_best.png")).unwrap();
    assert_eq!((png.width(), png.height()), (800, 800));
    let svg = std::fs::read_to_string(run.join("plots/fig7_x_best.svg")).unwrap();
    assert!(svg.contains("actual x (m)") && svg.contains("slope"), "axis label and legend in the SVG");
}

#[test]
fn report_lists_svr_under_other_models() {
    let tmp = tempfile::tempdir().unwrap();
    let yaml = "name: rep\nseed: 3\nflights: {count: 20, samples: 400}\nprotocol: {cv_folds: 0}\ntargets: [x]\nmodels:\n  - model: knn\n  - model: svr\n";
    std::fs::write(tmp.path().join("rep.yaml"), yaml).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "rep.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(tmp.path().join("results/rep/report.md")).unwrap();
    let other = md.split("## Other models in this run").nth(1).expect("an Other models section");
    assert!(other.contains("| x | `svr` | svr |"), "{md}");
    assert!(other.contains("the paper's fifth method, the Support Vector Machine"), "{md}");
    // Not compared with any published row.
    assert!(!md.split("## Other models").next().unwrap_or("").contains("`svr`"), "{md}");
    assert!(!md.contains("## Implementations"), "one backend only: no implementations section");
}

#[cfg(feature = "ecosystem")]
#[test]
fn report_tables_implementations_per_target() {
    let tmp = tempfile::tempdir().unwrap();
    let yaml = "name: imp\nseed: 3\nflights: {count: 20, samples: 400}\nprotocol: {cv_folds: 0}\ntargets: [x, z]\nmodels:\n  - model: knn\n  - model: knn\n    backend: linfa\n  - model: svr\n    backend: smartcore\n";
    std::fs::write(tmp.path().join("imp.yaml"), yaml).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "imp.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let metrics = std::fs::read_to_string(tmp.path().join("results/imp/metrics.csv")).unwrap();
    assert!(metrics.lines().next().unwrap().ends_with(",circular_r2,backend"), "backend is the last column");
    assert!(metrics.contains(",knn,knn,") && metrics.lines().any(|l| l.starts_with("x,knn_linfa,knn,") && l.ends_with(",linfa")), "{metrics}");
    let md = std::fs::read_to_string(tmp.path().join("results/imp/report.md")).unwrap();
    let imp = md.split("## Implementations").nth(1).expect("an Implementations section");
    assert!(imp.contains("### x") && imp.contains("### z"), "{md}");
    assert!(imp.contains("| `knn_linfa` | knn | linfa |") && imp.contains("| `svr_smartcore` | svr | smartcore |"), "{md}");
    // The compiled-in reference was made on the paper dataset, not this one.
    assert!(imp.contains("No reference columns: the reference was measured on another dataset"), "{md}");
    // The record names the backend of non-default rows only.
    let rec = std::fs::read_to_string(tmp.path().join("results/imp/run.json")).unwrap();
    assert!(rec.contains("\"backend\": \"linfa\"") && rec.matches("\"backend\": \"vfmbench\"").count() == 0, "{rec}");
}

#[test]
fn report_and_verify_refuse_a_folder_without_results() {
    let tmp = tempfile::tempdir().unwrap();
    for cmd in ["report", "verify"] {
        let out = run_in(tmp.path(), &[cmd, "nowhere"]);
        assert_eq!(out.status.code(), Some(2));
        assert!(text(&out.stderr).contains("nowhere/run.json: cannot read the run record"), "{}", text(&out.stderr));
    }
    std::fs::create_dir(tmp.path().join("junk")).unwrap();
    std::fs::write(tmp.path().join("junk/run.json"), "{\"not\": 1}").unwrap();
    let out = run_in(tmp.path(), &["verify", "junk"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("not a vfmbench run record"));
}

#[test]
fn report_finishes_on_empty_and_huge_predictions() {
    let tmp = tempfile::tempdir().unwrap();
    let run = smoke_run(tmp.path());
    let preds = std::fs::read_to_string(run.join("predictions.csv")).unwrap();
    let header = preds.lines().next().unwrap().to_string();
    // Columns by header name: `x_true` and the x column's first model, which follows it.
    let csv = Csv::parse(&preds);
    let (truth, first_model) = (csv.col("x_true"), csv.col("x_true") + 1);
    assert!(csv.header[first_model].starts_with("x_"), "{:?}", csv.header);
    // Rows 1 and 2 of the x column's first model become ±1e308 (their sum overflows to inf).
    let huge: String = preds
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            match i {
                1 => f[first_model] = "1e308".into(),
                2 => f[first_model] = "-1e308".into(),
                3 => f[truth] = "inf".into(),
                _ => {}
            }
            f.join(",") + "\n"
        })
        .collect();
    for (case, body, note) in [("header only", header + "\n", "test rows (n = 0)"), ("±1e308", huge, "not drawn: not finite or beyond ±1e15")] {
        std::fs::write(run.join("predictions.csv"), body).unwrap();
        let _ = std::fs::remove_dir_all(run.join("plots"));
        let out = crate::cli::run_within(tmp.path(), &["report", run.to_str().unwrap()], 120);
        assert_eq!(out.status.code(), Some(0), "{case}: {}", text(&out.stderr));
        let svg = std::fs::read_to_string(run.join("plots/x_all_models.svg")).unwrap();
        assert!(svg.contains(note), "{case}: the panel says what it left out");
        assert!(run.join("report.md").exists() && run.join("plots/fig7_x_best.png").exists(), "{case}");
    }
}

#[test]
fn report_and_verify_refuse_a_record_of_another_version() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = smoke_run(tmp.path());
    let path = dir.join("run.json");
    let report_before = std::fs::read(dir.join("report.md")).unwrap();
    let original: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(original["record_version"], vfmbench::eval::record::RECORD_VERSION, "a run writes the current version");
    let mut newer = original.clone();
    newer["record_version"] = serde_json::json!(2);
    let mut unversioned = original.clone();
    unversioned.as_object_mut().unwrap().remove("record_version");
    for (rec, want) in [(newer, "run record version 2 is not supported: this vfmbench"), (unversioned, "not a vfmbench run record: it has no `record_version`")]
    {
        std::fs::write(&path, serde_json::to_string_pretty(&rec).unwrap()).unwrap();
        for cmd in ["report", "verify"] {
            let out = run_in(tmp.path(), &[cmd, "results/rep"]);
            let err = text(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
            assert!(err.contains("results/rep/run.json: ") && err.contains(want) && err.contains("version 1"), "{cmd}: {err}");
        }
    }
    assert_eq!(std::fs::read(dir.join("report.md")).unwrap(), report_before, "a refused record leaves the report as it was");
    // The same record with its version restored reads again.
    std::fs::write(&path, serde_json::to_string_pretty(&original).unwrap()).unwrap();
    let out = run_in(tmp.path(), &["report", "results/rep"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

#[test]
fn report_sets_held_out_flights_beside_the_random_split() {
    let tmp = tempfile::tempdir().unwrap();
    let random = smoke_run(tmp.path());
    let yaml =
        "name: rep_bf\nseed: 3\nflights: {count: 20, samples: 400}\nprotocol: {cv_folds: 0, split: by_flight}\ntargets: [x, yaw]\nmodels:\n  - model: knn\n";
    std::fs::write(tmp.path().join("rep_bf.yaml"), yaml).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "rep_bf.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = run_in(tmp.path(), &["report", random.to_str().unwrap(), "--baseline", "results/rep_bf"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(random.join("report.md")).unwrap();
    assert!(md.contains("## Held-out flights: `rep` (split `random`) beside `rep_bf` (split `by_flight`, results/rep_bf)"), "{md}");
    assert!(md.contains("| target | model | R² random | R² by_flight | ΔR² | MAE random | MAE by_flight |"), "{md}");
    // Only the targets both runs have: x and yaw, each with its median ΔR².
    assert!(md.contains("| x | `knn` |") && md.contains("| yaw | `knn` |") && !md.contains("| y | `knn` |"), "{md}");
    assert!(md.contains("Median ΔR² (`random` − `by_flight`) over the models: x "), "{md}");
    assert!(md.contains("Yaw, circular R² (random vs by_flight): `knn` "), "{md}");
    // Two runs that differ in no named setting keep the plain title.
    let out = run_in(tmp.path(), &["report", random.to_str().unwrap(), "--baseline", random.to_str().unwrap()]);
    assert!(out.status.success());
    let md = std::fs::read_to_string(random.join("report.md")).unwrap();
    assert!(md.contains("## This run beside `rep`") && md.contains("| R² here | R² there |"), "{md}");
}

/// Insert column `name` before column `before` (or at the end), its value per row from `value(row fields by header)`.
fn add_column(csv: &str, name: &str, before: Option<&str>, value: impl Fn(&Csv, &[String]) -> String) -> String {
    let parsed = Csv::parse(csv);
    let at = before.map_or(parsed.header.len(), |b| parsed.col(b));
    let mut header = parsed.header.clone();
    header.insert(at, name.to_string());
    let mut out = header.join(",") + "\n";
    for r in &parsed.rows {
        let mut f = r.clone();
        f.insert(at, value(&parsed, r));
        out.push_str(&(f.join(",") + "\n"));
    }
    out
}

#[test]
fn report_evaluates_held_out_routes_on_the_floor_plan() {
    let tmp = tempfile::tempdir().unwrap();
    let random = smoke_run(tmp.path());
    let md = std::fs::read_to_string(random.join("report.md")).unwrap();
    assert!(!md.contains("Routes (held-out flights)"), "a random split has no route section");
    assert!(!random.join("plots/routes_1.png").exists());
    let yaml = "name: rt\nseed: 3\nflights: {count: 20, samples: 400}\nprotocol: {cv_folds: 0, split: by_flight}\ntargets: [x, y]\nmodels:\n  - model: knn\n  - model: knn\n    name: knn_far\n    n_neighbors: 40\n";
    std::fs::write(tmp.path().join("rt.yaml"), yaml).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "rt.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let run = tmp.path().join("results/rt");
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(md.contains("## Routes (held-out flights)") && md.contains("| route (flight) | frames |") && md.contains("| **all test frames** |"), "{md}");
    assert!(md.contains("the candidates' medians: `knn` ") && md.contains("This run has no `pnp` entry."), "{md}");
    assert!(md.contains("The warehouse is rebuilt from `run.json`") && md.contains("![routes 1](plots/routes_1.png)"), "{md}");
    let png = image::open(run.join("plots/routes_1.png")).unwrap();
    assert!(png.width() >= 1000 && png.height() > png.width(), "portrait panels of the 10 × 15 m hall");
    let svg = std::fs::read_to_string(run.join("plots/routes_1.svg")).unwrap();
    assert!(svg.contains("true path") && svg.contains("fill=\"#C81E1E\">\n26\n</text>") && svg.contains("flight "), "legend, marker ids, panel titles");
    // A simulated run writes the per-frame columns, so both error-vs figures are there.
    assert!(!md.contains("Skipped:") && run.join("plots/routes_error_vs_nearest.png").exists(), "{md}");
    let preds = std::fs::read_to_string(run.join("predictions.csv")).unwrap();

    // Without the per-frame columns (an older run) the two error-vs parts say so.
    let older = Csv::parse(&preds).lines_without(&["markers_in_view", "nearest_marker_m"]).join("\n") + "\n";
    std::fs::write(run.join("predictions.csv"), older).unwrap();
    let _ = std::fs::remove_dir_all(run.join("plots"));
    let out = run_in(tmp.path(), &["report", "results/rt"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(md.contains("Skipped: `predictions.csv` has no `nearest_marker_m` column") && md.contains("no `markers_in_view` column"), "{md}");
    assert!(!run.join("plots/routes_error_vs_nearest.png").exists() && run.join("plots/routes_1.png").exists());

    // With a `pnp` entry (exact here) and the per-frame columns (made up): pnp beside the best regressor.
    let preds = Csv::parse(&preds).lines_without(&["markers_in_view", "nearest_marker_m"]).join("\n") + "\n";
    let preds = add_column(&preds, "x_pnp", Some("y_true"), |c, r| r[c.col("x_true")].clone());
    let preds = add_column(&preds, "y_pnp", None, |c, r| r[c.col("y_true")].clone());
    let preds = add_column(&preds, "markers_in_view", None, |c, r| (1 + r[c.col("step")].parse::<u32>().unwrap() % 3).to_string());
    let preds = add_column(&preds, "nearest_marker_m", None, |c, r| format!("{}", 0.5 + r[c.col("step")].parse::<f64>().unwrap() * 0.1));
    std::fs::write(run.join("predictions.csv"), preds).unwrap();
    let path = run.join("run.json");
    let mut rec: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let results = rec["results"].as_array_mut().unwrap();
    for t in ["y", "x"] {
        let mut e = results.iter().find(|r| r["target"] == t).unwrap().clone();
        e["model"] = "pnp".into();
        e["family"] = "pnp".into();
        e["label"] = "PnP".into();
        let at = results.iter().rposition(|r| r["target"] == t).unwrap() + 1;
        results.insert(at, e);
    }
    std::fs::write(&path, serde_json::to_string_pretty(&rec).unwrap()).unwrap();
    let out = run_in(tmp.path(), &["report", "results/rt"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(!md.contains("This run has no `pnp` entry") && md.contains("`pnp` median | `pnp` p95 | `pnp` max |"), "{md}");
    assert!(md.contains("| 0.000 | 0.000 | 0.000 |"), "pnp is exact in this doctored run: {md}");
    assert!(!md.contains("candidates' medians: `knn` 0.000") && !md.contains("`pnp` 0.000 m,"), "pnp is no candidate: {md}");
    assert!(
        md.contains("### Error vs distance to the nearest visible marker\n\n| nearest_marker_m | frames |") && md.contains("| markers_in_view | frames |"),
        "{md}"
    );
    assert!(!md.contains("Skipped:"), "{md}");
    for f in
        ["plots/routes_error_vs_nearest.png", "plots/routes_error_vs_nearest.svg", "plots/routes_error_vs_in_view.png", "plots/routes_error_vs_in_view.svg"]
    {
        assert!(std::fs::metadata(run.join(f)).is_ok_and(|m| m.len() > 1000), "{f}");
    }
    assert!(std::fs::read_to_string(run.join("plots/routes_error_vs_in_view.svg")).unwrap().contains("pnp p95"));
}

/// A hand-made tracking summary (the `vfmbench track` layout) with the given fused rows' per-axis errors.
fn tracking_summary(dir: &std::path::Path, fused: &[(&str, f64, f64)]) -> std::path::PathBuf {
    let t = dir.join("trk");
    std::fs::create_dir_all(&t).unwrap();
    let mut s = String::from(
        "fix_source,method,frames,median_m,p95_m,max_m,yaw_median_deg,mean_nees,fixes_applied,fixes_rejected,x_mae_m,y_mae_m,z_mae_m,nees_median,nees_p95,hall_x_m,hall_y_m,hall_z_m\n",
    );
    s.push_str("pnp,fixes,100,0.3,1.9,3.6,5.9,4.1,80,0,0.01,0.02,0.5,2.0,9.0,8,20,4\n");
    for (src, x, y) in fused {
        s.push_str(&format!("{src},fused,100,0.2,1.0,2.0,1.2,6.5,70,10,{x},{y},0.4,3.0,15.0,8,20,4\n"));
    }
    std::fs::write(t.join("summary.csv"), s).unwrap();
    t
}

#[test]
fn report_adds_the_fused_tracking_row_to_table_6() {
    let tmp = tempfile::tempdir().unwrap();
    let run = smoke_run(tmp.path());
    // The fused row with the smallest x-or-y error (knn on y, 0.125 m), not the `fixes` row (0.01).
    let trk = tracking_summary(tmp.path(), &[("pnp", 0.30, 0.25), ("knn", 0.50, 0.125)]);
    let out = run_in(tmp.path(), &["report", run.to_str().unwrap(), "--tracking", trk.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(run.join("report.md")).unwrap();
    let line = md.lines().find(|l| l.contains("vfmbench, ArUco and IMU")).unwrap_or_else(|| panic!("no fused row in:\n{md}"));
    // Hall 8 × 20 → 160 m²; 12.50 cm; 0.125 / 160 = 0.000781.
    assert_eq!(
        line,
        "| **vfmbench, ArUco and IMU (fused knn fixes, on y)** | ArUco (simulated) and IMU, ESKF on held-out routes | 8.00 | 20.00 | 4.00 | 160.0000 | 12.50 | 0.000781 |"
    );
    // Without --tracking there is no such row.
    let out = run_in(tmp.path(), &["report", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    assert!(!std::fs::read_to_string(run.join("report.md")).unwrap().contains("ArUco and IMU ("));
}

#[test]
fn report_refuses_a_missing_or_corrupt_tracking_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let run = smoke_run(tmp.path());
    let before = std::fs::read(run.join("report.md")).unwrap();
    let trk = tracking_summary(tmp.path(), &[("pnp", 0.30, 0.25)]);
    let good = std::fs::read_to_string(trk.join("summary.csv")).unwrap();
    let cases: Vec<(String, &str)> = vec![
        (String::new(), "empty"),
        (good.replace("x_mae_m,", ""), "the header must be"),
        (good.replace("0.3,0.25", "NaN,0.25"), "x_mae_m is NaN"),
        (good.replace("0.3,0.25", "abc,0.25"), "x_mae_m `abc` is not a number"),
        (good.replace(",8,20,4\n", ",8,20\n"), "expected 18 fields"),
        (good.replace("pnp,fused", "pnp,kalman"), "method `kalman`"),
        (good.lines().take(2).map(|l| format!("{l}\n")).collect(), "no `fused` row"),
        (good.replace(",8,20,4\n", ",0,20,4\n"), "hall_x_m is 0"),
    ];
    for (text_, want) in &cases {
        std::fs::write(trk.join("summary.csv"), text_).unwrap();
        let out = run_in(tmp.path(), &["report", run.to_str().unwrap(), "--tracking", trk.to_str().unwrap()]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{want}: {err}");
        assert!(err.starts_with("error: ") && err.contains("summary.csv") && err.contains(want), "{want}: {err}");
        assert_eq!(std::fs::read(run.join("report.md")).unwrap(), before, "{want}: report.md untouched");
    }
    let out = run_in(tmp.path(), &["report", run.to_str().unwrap(), "--tracking", "no/such/dir"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no/such/dir") && err.contains("cannot read the tracking summary") && err.contains("vfmbench track"), "{err}");
}
