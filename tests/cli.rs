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
fn by_flight_holds_out_whole_flights_end_to_end() {
    // issue 11 §1 on the smoke data (500 frames of 20 flights): no test frame's
    // flight is trained on, and a sweep records a setting the flights do not allow.
    let tmp = tempfile::tempdir().unwrap();
    let exp = "name: bf\nseed: 11\nflights: {count: 20, samples: 500}\nprotocol: {split: by_flight, cv_folds: 2}\ntargets: [x, yaw]\nmodels:\n  - model: knn\n";
    std::fs::write(tmp.path().join("bf.yaml"), exp).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "bf.yaml", "--no-report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = run_in(tmp.path(), &["-q", "simulate", "bf.yaml", "--out", "bf.csv"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let data = Csv::read(&tmp.path().join("bf.csv"));
    let flight_of: Vec<&str> = (0..data.rows.len()).map(|r| data.get(r, "flight")).collect();
    let preds = Csv::read(&tmp.path().join("results/bf/predictions.csv"));
    let test_rows: std::collections::BTreeSet<usize> = (0..preds.rows.len()).map(|i| preds.get(i, "row").parse().unwrap()).collect();
    let test_flights: std::collections::BTreeSet<&str> = test_rows.iter().map(|&r| flight_of[r]).collect();
    let train_flights: std::collections::BTreeSet<&str> = (0..flight_of.len()).filter(|r| !test_rows.contains(r)).map(|r| flight_of[r]).collect();
    assert!(test_flights.is_disjoint(&train_flights), "a flight on both sides: {test_flights:?}");
    let rec = vfmbench::report::read_record(&tmp.path().join("results/bf")).unwrap();
    assert_eq!(rec.config["protocol"]["split"], "by_flight");
    assert_eq!((rec.protocol.train_flights, rec.protocol.test_flights), (Some(train_flights.len()), Some(test_flights.len())));
    assert_eq!(rec.protocol.n_test, test_rows.len());
    assert!((rec.protocol.n_test as f64 / 500.0 - 0.25).abs() <= 0.02, "test share near test_ratio: {}", rec.protocol.n_test);
    assert_eq!(rec.results[0].cv.len(), 2);
    // The random split (the default) trains on frames of every test flight.
    std::fs::write(tmp.path().join("rnd.yaml"), exp.replace("name: bf", "name: rnd").replace("split: by_flight, ", "")).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "rnd.yaml", "--no-report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(vfmbench::report::read_record(&tmp.path().join("results/rnd")).unwrap().protocol.test_flights.is_none());
    // A sweep: 19 folds pass the file's check (20 flights, one held out) but not
    // the flights actually on the training side; recorded, the others run.
    std::fs::write(tmp.path().join("s.yaml"), "name: bfs\nbase: bf.yaml\ngrid:\n  protocol.cv_folds: [2, 19]\n").unwrap();
    let out = run_in(tmp.path(), &["-q", "sweep", "s.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let md = std::fs::read_to_string(tmp.path().join("results/bfs/sweep.md")).unwrap();
    assert!(
        md.contains("## Settings that could not run")
            && md.contains("- setting 1 (protocol.cv_folds=19): simulated dataset: 500 rows: `protocol.cv_folds` = 19: the split by flight leaves "),
        "{md}"
    );
    let csv = Csv::read(&tmp.path().join("results/bfs/sweep.csv"));
    assert!(csv.rows.len() == 2 && (0..2).all(|i| csv.get(i, "setting") == "0"), "setting 0 ran: {:?}", csv.rows);
    // More folds than the file's 20 flights allow is refused before anything runs.
    std::fs::write(tmp.path().join("s2.yaml"), "name: bfs2\nbase: bf.yaml\ngrid:\n  protocol.cv_folds: [2, 20]\n").unwrap();
    let out = run_in(tmp.path(), &["-q", "sweep", "s2.yaml"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("`protocol.cv_folds` = 20: 20 flights leave at most 19 training flights"), "{}", text(&out.stderr));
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

/// Run the binary in `cwd`; kill it and fail if it is still running after `secs` seconds.
pub fn run_within(cwd: &std::path::Path, args: &[&str], secs: u64) -> std::process::Output {
    use std::process::Stdio;
    let logs = tempfile::tempdir().unwrap();
    let (o, e) = (logs.path().join("out"), logs.path().join("err"));
    let mut child = bin()
        .current_dir(cwd)
        .args(args)
        .stdout(Stdio::from(std::fs::File::create(&o).unwrap()))
        .stderr(Stdio::from(std::fs::File::create(&e).unwrap()))
        .spawn()
        .expect("the vfmbench binary runs");
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed().as_secs() >= secs {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`vfmbench {}` did not finish within {secs} s", args.join(" "));
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    std::process::Output { status, stdout: std::fs::read(&o).unwrap(), stderr: std::fs::read(&e).unwrap() }
}

/// Run the binary with a stdout pipe whose reading end is closed at once (as
/// `| head -c0` would), so every write to stdout meets EPIPE.
fn run_with_closed_stdout(cwd: &std::path::Path, args: &[&str]) -> std::process::Output {
    use std::process::Stdio;
    let mut child = bin().current_dir(cwd).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("the vfmbench binary runs");
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_stdout_ends_quietly_and_the_results_are_still_written() {
    let tmp = tempfile::tempdir().unwrap();
    let smoke = fixture("smoke.yaml");
    // `experiment`: nothing reaches stdout, yet the run and its report are complete.
    let out = run_with_closed_stdout(tmp.path(), &["-q", "experiment", smoke.to_str().unwrap()]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{err}");
    let dir = tmp.path().join("results/smoke");
    for f in ["run.json", "metrics.csv", "predictions.csv", "report.md", "report.csv", "plots/r2_vs_paper.png"] {
        assert!(dir.join(f).exists(), "{f} written despite the closed stdout");
    }
    // `detect --json`, many lines: stops at the first failed write, exit 0, no panic.
    let out = run_in(tmp.path(), &["-q", "render", smoke.to_str().unwrap(), "--frames", "1", "--out", "r"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut args = vec!["detect", "--json"];
    args.extend(std::iter::repeat_n("r/frame_00000.png", 20));
    let out = run_with_closed_stdout(tmp.path(), &args);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "quiet: {err}");
    // `verify` keeps its verdict (exit 1 here: only k-NN against five families).
    let out = run_with_closed_stdout(tmp.path(), &["verify", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    assert!(!text(&out.stderr).contains("panicked"));
    // Other commands that print after writing: report, simulate.
    for args in [vec!["report", dir.to_str().unwrap()], vec!["-q", "simulate", smoke.to_str().unwrap(), "--out", "s.csv"]] {
        let out = run_with_closed_stdout(tmp.path(), &args);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {}", text(&out.stderr));
        assert!(out.stderr.is_empty(), "{args:?}: {}", text(&out.stderr));
    }
    assert!(tmp.path().join("s.csv").exists());
}

#[test]
fn sweep_refuses_a_grid_above_the_limit_and_an_empty_name() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("base.yaml"), "name: base\nflights: {count: 5, samples: 50}\nmodels:\n  - model: knn\n").unwrap();
    // 6 keys × 10 values = 10⁶ settings: refused from the count, at once.
    let ten = "[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]";
    let keys = ["models.0.n_neighbors", "camera.hfov_deg", "camera.min_side_px", "camera.border_px", "flights.count", "world.boxes"];
    let grid: String = keys.iter().map(|k| format!("  {k}: {ten}\n")).collect();
    std::fs::write(tmp.path().join("big.yaml"), format!("name: big\nbase: base.yaml\ngrid:\n{grid}")).unwrap();
    let out = run_within(tmp.path(), &["-q", "sweep", "big.yaml"], 60);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("big.yaml: the sweep has 1000000 settings") && err.contains("at most 10000 are allowed"), "{err}");
    assert!(!tmp.path().join("results").exists());
    // `name: ""` would have replaced the results root itself with the sweep's files.
    std::fs::create_dir(tmp.path().join("results")).unwrap();
    std::fs::write(tmp.path().join("results/keep.txt"), "an earlier run").unwrap();
    std::fs::write(tmp.path().join("e.yaml"), "name: \"\"\nbase: base.yaml\nset: {protocol.cv_folds: 0}\ngrid:\n  models.0.n_neighbors: [3]\n").unwrap();
    let out = run_within(tmp.path(), &["-q", "sweep", "e.yaml"], 120);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("e.yaml: `name` = \"\": must be 1-64 characters"), "{err}");
    assert_eq!(std::fs::read_to_string(tmp.path().join("results/keep.txt")).unwrap(), "an earlier run");
    assert_eq!(std::fs::read_dir(tmp.path().join("results")).unwrap().count(), 1);
}

#[test]
fn every_u64_is_a_seed() {
    // The seed tree's root is a u64: seeds in [2^63, 2^64) were refused as "must be an integer".
    let tmp = tempfile::tempdir().unwrap();
    for seed in ["9223372036854775808", "18446744073709551615"] {
        std::fs::write(tmp.path().join("s.yaml"), format!("name: s\nseed: {seed}\nflights: {{count: 5, samples: 50}}\nmodels:\n  - model: knn\n")).unwrap();
        let out = run_in(tmp.path(), &["-q", "simulate", "s.yaml", "--out", "s.csv"]);
        assert!(out.status.success(), "{seed}: {}", text(&out.stderr));
        let e = vfmbench::config::load(&tmp.path().join("s.yaml")).unwrap();
        assert_eq!(e.seed.to_string(), seed);
    }
    // A seed below 2^63 means what it meant: the same u64 root as before.
    let e = vfmbench::config::parse("name: s\nseed: 9223372036854775807\n", std::path::Path::new("s.yaml")).unwrap();
    assert_eq!(e.seed, i64::MAX as u64);
    let e = vfmbench::config::parse("name: s\nseed: -1\n", std::path::Path::new("s.yaml")).unwrap_err();
    assert!(e.to_string().contains("`seed` = -1: must be an integer >= 0 and <= 18446744073709551615"), "{e}");
}

/// A greyscale PNG whose header claims `w` × `h` px, with a few bytes of pixel
/// data: small on disk, enormous if decoded.
pub fn claimed_png(w: u32, h: u32) -> Vec<u8> {
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let start = out.len();
        out.extend(kind);
        out.extend(data);
        let crc = crc32(&out[start..]);
        out.extend(crc.to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 0, 0, 0, 0]); // 8-bit greyscale, deflate, no filter, no interlace
    chunk(&mut png, b"IHDR", &ihdr);
    // zlib: one stored block of 4 zero bytes (row filter 0 + 3 pixels), Adler-32 = 0x00040001.
    chunk(&mut png, b"IDAT", &[0x78, 0x01, 0x01, 0x04, 0x00, 0xFB, 0xFF, 0, 0, 0, 0, 0x00, 0x04, 0x00, 0x01]);
    chunk(&mut png, b"IEND", &[]);
    png
}

#[test]
fn detect_refuses_images_over_the_pixel_limit_from_their_header() {
    let tmp = tempfile::tempdir().unwrap();
    // The decompression bomb, and the 20000 × 20000 image that cost 3.1 GB and 15 s.
    std::fs::write(tmp.path().join("bomb.png"), claimed_png(100_000, 100_000)).unwrap();
    std::fs::write(tmp.path().join("big.png"), claimed_png(20_000, 20_000)).unwrap();
    assert!(std::fs::metadata(tmp.path().join("bomb.png")).unwrap().len() < 100);
    let out = run_within(tmp.path(), &["detect", "bomb.png", "big.png"], 60);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains("bomb.png: the image is 100000 × 100000 px (10000.0 megapixels), over the limit of 64.0 megapixels; pass --max-pixels 10000000000"),
        "{err}"
    );
    assert!(err.contains("big.png: the image is 20000 × 20000 px (400.0 megapixels)"), "{err}");
    assert!(err.contains("2 of 2 image(s) could not be read or were refused") && !err.contains("panicked"), "{err}");
    assert!(out.stdout.is_empty());
    // The limit is a flag: a rendered frame one pixel over a lowered limit is refused, at it detected.
    let smoke = fixture("smoke.yaml");
    let out = run_in(tmp.path(), &["-q", "render", smoke.to_str().unwrap(), "--frames", "1", "--out", "r"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let frame = image::open(tmp.path().join("r/frame_00000.png")).unwrap();
    let px = u64::from(frame.width()) * u64::from(frame.height());
    let out = run_in(tmp.path(), &["detect", "--max-pixels", &(px - 1).to_string(), "r/frame_00000.png"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains(&format!("r/frame_00000.png: the image is {} × {} px", frame.width(), frame.height())));
    let out = run_in(tmp.path(), &["detect", "--max-pixels", &px.to_string(), "r/frame_00000.png"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("r/frame_00000.png: "));
    let out = run_in(tmp.path(), &["detect", "--max-pixels", "0", "r/frame_00000.png"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--max-pixels must be at least 1"));
}

#[test]
fn sweep_shards_merge_into_the_single_run_tables_and_refuse_what_does_not_fit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("base.yaml"), "name: base\nflights: {count: 8, samples: 150}\nprotocol: {cv_folds: 0}\ntargets: [x]\nmodels:\n  - model: knn\n")
        .unwrap();
    std::fs::write(dir.join("s.yaml"), "name: sh\nbase: base.yaml\ngrid:\n  models.0.n_neighbors: [2, 3, 4]\n  flights.samples: [150, 100000]\n").unwrap();
    let ok = |args: &[&str]| {
        let out = run_in(dir, args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        out
    };
    let single = ok(&["-q", "sweep", "s.yaml", "--results", "single"]);
    for k in ["1/2", "2/2"] {
        ok(&["-q", "sweep", "s.yaml", "--shard", k]);
    }
    let shard = |k: usize| format!("results/sh-shards/shard-{k}-of-2.json");
    let merged = ok(&["-q", "sweep", "merge", &shard(1), &shard(2)]);
    // The same tables, bytes and all but the time columns, and the same printout.
    let times = ["fit_s", "predict_s"];
    assert_eq!(Csv::read(&dir.join("single/sh/sweep.csv")).lines_without(&times), Csv::read(&dir.join("results/sh/sweep.csv")).lines_without(&times));
    assert_eq!(std::fs::read(dir.join("single/sh/sweep.md")).unwrap(), std::fs::read(dir.join("results/sh/sweep.md")).unwrap());
    assert_eq!((text(&single.stdout).replace("single/", "results/"), text(&single.stderr)), (text(&merged.stdout), text(&merged.stderr)));
    assert!(text(&merged.stderr).contains("setting 3 (flights.samples=100000, models.0.n_neighbors=2) could not run"));

    let refused = |args: &[&str], needle: &str| {
        let out = run_in(dir, args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out.stderr));
        assert!(text(&out.stderr).contains(needle), "{args:?}: `{needle}` not in {}", text(&out.stderr));
    };
    refused(&["-q", "sweep", "merge", &shard(1)], "missing shard(s) 2/2 of sweep `sh`");
    refused(&["-q", "sweep", "merge", &shard(1), &shard(1)], "shard 1/2 is given twice");
    for bad in ["0/2", "3/2", "two", "1/0", "1/2/3", " /2"] {
        refused(&["-q", "sweep", "s.yaml", "--shard", bad], "must be K/N with whole numbers 1 <= K <= N");
    }
    std::fs::write(dir.join("junk.json"), "{\"sweep\": 1}").unwrap();
    refused(&["-q", "sweep", "merge", "junk.json"], "junk.json: not a vfmbench sweep shard");
    // Another version, and a shard of the edited base: not mixed in.
    let path = dir.join(shard(2));
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["vfmbench_version"] = "0.0.1".into();
    std::fs::write(dir.join("old.json"), v.to_string()).unwrap();
    refused(&["-q", "sweep", "merge", &shard(1), "old.json"], "old.json: written by vfmbench 0.0.1");
    std::fs::write(
        dir.join("base.yaml"),
        "name: base\nseed: 9\nflights: {count: 8, samples: 150}\nprotocol: {cv_folds: 0}\ntargets: [x]\nmodels:\n  - model: knn\n",
    )
    .unwrap();
    ok(&["-q", "sweep", "s.yaml", "--shard", "2/2", "--results", "edited"]);
    refused(&["-q", "sweep", "merge", &shard(1), "edited/sh-shards/shard-2-of-2.json"], "not the same sweep file and base");
    // A doctored shard cannot name a folder outside the results root.
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["sweep"] = "../escape".into();
    std::fs::write(dir.join("esc.json"), v.to_string()).unwrap();
    refused(&["-q", "sweep", "merge", "esc.json"], "cannot name a results folder");
}
