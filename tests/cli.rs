//! End-to-end runs of the CLI on the smoke fixture.

use crate::util::*;

#[test]
fn experiment_writes_the_documented_results() {
    let tmp = tempfile::tempdir().unwrap();
    let smoke = fixture("smoke.yaml");
    let out = run_in(tmp.path(), &["-q", "experiment", smoke.to_str().unwrap()]);
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("smoke — 500 rows (375 train / 125 test), 108 features"), "{stdout}");
    let dir = tmp.path().join("results/smoke");
    let metrics = Csv::read(&dir.join("metrics.csv"));
    assert_eq!(metrics.header, vfmbench::report::METRICS_COLUMNS);
    assert_eq!(metrics.rows.len(), 8, "4 targets x 2 models");
    assert_eq!((metrics.get(0, "target"), metrics.get(0, "model")), ("x", "knn"));
    assert_eq!((metrics.get(7, "target"), metrics.get(7, "model")), ("yaw", "knn_distance"));
    for (i, r) in metrics.rows.iter().enumerate() {
        let r2: f64 = metrics.get(i, "r2").parse().unwrap();
        assert!(r2 > 0.5 && r2 <= 1.0, "k-NN learns every target on the smoke data: {r:?}");
        assert!(!metrics.get(i, "cv_r2_mean").is_empty() && !metrics.get(i, "cv_r2_std").is_empty(), "CV mean and std present");
        assert_eq!(metrics.get(i, "circular_mae").is_empty(), metrics.get(i, "target") != "yaw", "circular MAE only for yaw");
    }
    let rec = vfmbench::report::read_record(&dir).unwrap();
    assert_eq!(rec.name, "smoke");
    assert_eq!(rec.dataset.rows, 500);
    assert_eq!(rec.protocol.n_train, 375);
    assert_eq!(rec.results[0].cv.len(), 2);
    assert_eq!(rec.config["seed"], 11);
    assert_eq!(rec.config["source"]["simulate"]["flights"]["samples"], 500, "validated config with defaults is recorded");
    assert_eq!(rec.config["source"]["simulate"]["camera"]["hfov_deg"], vfmbench::config::defaults::HFOV_DEG);
    let preds = std::fs::read_to_string(dir.join("predictions.csv")).unwrap();
    let header = preds.lines().next().unwrap();
    assert!(header.starts_with("row,flight,step,x_true,x_knn,x_knn_distance,y_true"), "{header}");
    assert_eq!(preds.lines().count(), 126);
    // The report is written with the run (as `vfmbench report` would).
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("## Table 2 — x") && dir.join("report.csv").exists() && dir.join("plots/r2_vs_paper.png").exists());
    assert!(stdout.contains("report: "), "{stdout}");
    // A second entry of a compared family is set against the published row too.
    assert!(report.contains("- K-NN: `knn` (compared) ") && report.contains("; `knn_distance` "), "{report}");
    // No temporary folders left behind.
    let names: Vec<String> = std::fs::read_dir(tmp.path().join("results")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["smoke"]);
}

#[test]
fn simulate_then_run_on_the_exported_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let smoke = fixture("smoke.yaml");
    let out = run_in(tmp.path(), &["-q", "simulate", smoke.to_str().unwrap(), "--out", "data/smoke.csv"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(tmp.path().join("data/smoke.csv")).unwrap();
    assert_eq!(csv.lines().count(), 501);
    // Bring your own data: the same experiment reading the exported file gives the same metrics.
    let byo = "name: byo\nseed: 11\ndataset: data/smoke.csv\nprotocol: {cv_folds: 2}\nmodels:\n  - model: knn\n  - model: knn\n    name: knn_distance\n    weights: distance\n";
    std::fs::write(tmp.path().join("byo.yaml"), byo).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "byo.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = run_in(tmp.path(), &["-q", "experiment", smoke.to_str().unwrap()]);
    assert!(out.status.success());
    let a = vfmbench::report::read_record(&tmp.path().join("results/byo")).unwrap();
    let b = vfmbench::report::read_record(&tmp.path().join("results/smoke")).unwrap();
    assert_eq!(a.dataset.sha256, b.dataset.sha256, "import reproduces the simulated dataset exactly");
    for (x, y) in a.results.iter().zip(&b.results) {
        assert_eq!(x.holdout, y.holdout);
    }
}

#[test]
fn bare_names_are_looked_up_in_experiments() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("experiments")).unwrap();
    std::fs::copy(fixture("smoke.yaml"), tmp.path().join("experiments/smoke.yaml")).unwrap();
    for arg in ["smoke", "smoke.yaml"] {
        let out = run_in(tmp.path(), &["-q", "simulate", arg, "--out", "s.csv"]);
        assert!(out.status.success(), "{arg}: {}", text(&out.stderr));
    }
    let out = run_in(tmp.path(), &["-q", "experiment", "nothere"]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("no experiment file \"nothere\"") && err.contains("experiments/nothere.yaml"), "{err}");
}

#[test]
fn simulate_refuses_a_dataset_experiment_and_bad_flags() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("d.yaml"), "name: d\ndataset: x.csv\n").unwrap();
    let out = run_in(tmp.path(), &["simulate", "d.yaml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("nothing to simulate"));
    let out = run_in(tmp.path(), &["--threads", "0", "simulate", "d.yaml"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run_in(tmp.path(), &["frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run_in(tmp.path(), &["--help"]);
    assert!(out.status.success() && text(&out.stdout).contains("experiment"));
}

#[test]
fn sweep_runs_every_setting_and_ranks_them() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("base.yaml"), "name: base\nflights: {count: 10, samples: 200}\nmodels:\n  - model: knn\n").unwrap();
    std::fs::write(
        tmp.path().join("s.yaml"),
        "name: tiny\nbase: base.yaml\nset: {protocol.cv_folds: 0, targets: [x, yaw]}\ngrid:\n  camera.hfov_deg: [60, 80]\n  models.0.n_neighbors: [3, 5]\n",
    )
    .unwrap();
    let out = run_in(tmp.path(), &["-q", "sweep", "s.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = Csv::read(&tmp.path().join("results/tiny/sweep.csv"));
    assert_eq!(csv.header.join(","), "setting,seed,camera.hfov_deg,models.0.n_neighbors,target,model,r2,mae,rmse,fit_s,predict_s,r2_paper,delta_r2");
    assert_eq!(csv.rows.len(), 8, "4 settings x 2 targets");
    assert_eq!((csv.get(2, "camera.hfov_deg"), csv.get(2, "models.0.n_neighbors"), csv.get(2, "target")), ("60", "5", "x"));
    assert_eq!(csv.get(0, "r2_paper"), "0.976", "the paper's K-NN x R²");
    let md = std::fs::read_to_string(tmp.path().join("results/tiny/sweep.md")).unwrap();
    assert!(md.contains("| camera.hfov_deg=80, models.0.n_neighbors=3 |"), "{md}");
    // A bad value is refused before anything runs.
    std::fs::write(tmp.path().join("bad.yaml"), "name: bad\nbase: base.yaml\ngrid:\n  camera.hfov_deg: [60, 200]\n").unwrap();
    let out = run_in(tmp.path(), &["-q", "sweep", "bad.yaml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("setting 1 (camera.hfov_deg = 200)"));
    assert!(!tmp.path().join("results/bad").exists());
}

#[test]
fn render_then_detect_finds_the_rendered_markers() {
    let tmp = tempfile::tempdir().unwrap();
    let smoke = fixture("smoke.yaml");
    let out = run_in(tmp.path(), &["-q", "render", smoke.to_str().unwrap(), "--frames", "3", "--every", "20", "--out", "r"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let truth: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tmp.path().join("r/truth.json")).unwrap()).unwrap();
    let frames = truth["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 3);
    let images: Vec<String> = frames.iter().map(|f| format!("r/{}", f["image"].as_str().unwrap())).collect();
    let mut args = vec!["detect", "--json", "--refine"];
    args.extend(images.iter().map(String::as_str));
    let out = run_in(tmp.path(), &args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines: Vec<serde_json::Value> = text(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 3, "one JSON object per image");
    let mut matched = 0;
    for (line, frame) in lines.iter().zip(frames) {
        assert_eq!(line["image"].as_str().unwrap(), format!("r/{}", frame["image"].as_str().unwrap()));
        let found: Vec<u64> = line["markers"].as_array().unwrap().iter().map(|m| m["id"].as_u64().unwrap()).collect();
        let want: Vec<u64> = frame["markers"].as_array().unwrap().iter().map(|m| m["id"].as_u64().unwrap()).collect();
        assert!(found.iter().all(|id| want.contains(id)), "no wrong id: found {found:?}, truth {want:?}");
        for m in line["markers"].as_array().unwrap() {
            let t = frame["markers"].as_array().unwrap().iter().find(|t| t["id"] == m["id"]).unwrap();
            for k in 0..4 {
                for a in 0..2 {
                    let (g, w) = (m["corners"][k][a].as_f64().unwrap(), t["corners"][k][a].as_f64().unwrap());
                    assert!((g - w).abs() < 1.5, "corner {k} of marker {}: {g} vs {w}", m["id"]);
                }
            }
            matched += 1;
        }
    }
    assert!(matched >= 2, "the rendered markers are found ({matched})");
    let out = run_in(tmp.path(), &["detect", "r/frame_00000.png", "missing.png"]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("missing.png: cannot read the image"), "{err}");
    assert!(text(&out.stdout).contains("r/frame_00000.png:"), "the readable image is still reported");
}

#[test]
fn experiment_no_report_writes_the_run_only() {
    let tmp = tempfile::tempdir().unwrap();
    let smoke = fixture("smoke.yaml");
    let out = run_in(tmp.path(), &["-q", "experiment", smoke.to_str().unwrap(), "--no-report"]);
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    let dir = tmp.path().join("results/smoke");
    assert!(dir.join("metrics.csv").exists() && dir.join("run.json").exists());
    assert!(!dir.join("report.md").exists() && !dir.join("plots").exists());
}
