//! Numerical edge cases end to end (issue 9 §2): an undefined R², features near
//! the f64 limit, distance weights whose distances overflow, and a sweep
//! setting whose protocol the data cannot satisfy. Each gives a correct result
//! or a clear error — never a panic, a NaN printed as a number, or lost results.

use std::path::Path;

use crate::util::*;

const HEADER: &str = "flight,step,x_m,y_m,z_m,yaw_deg,m0_present,m0_cx,m0_cy,m0_area\n";

/// A one-marker dataset of `n` rows where x follows the marker's centre and
/// `z(i)` gives z.
fn write_dataset(path: &Path, n: usize, z: impl Fn(usize) -> f64) {
    let mut s = HEADER.to_string();
    for i in 0..n {
        let cx = 50.0 + 7.0 * i as f64;
        s.push_str(&format!("0,{i},{},{},{},{},1,{cx},{},{}\n", cx / 100.0, 2.0 + 0.01 * i as f64, z(i), (i * 37) % 360, 240.0 - i as f64, 900.0 + i as f64));
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_constant_target_has_an_undefined_r2_everywhere() {
    // issue 9 §2.2: a constant test target scored R² 1 or 0; scikit-learn says
    // NaN (undefined). It must not print as a number, survive run.json, and fail
    // its verify cell with a message rather than crash `report`/`verify`.
    let tmp = tempfile::tempdir().unwrap();
    write_dataset(&tmp.path().join("flat.csv"), 40, |_| 1.5);
    std::fs::write(
        tmp.path().join("flat.yaml"),
        "name: flat\ndataset: flat.csv\nfeatures: {markers: 1}\nprotocol: {cv_folds: 2}\ntargets: [x, z]\nmodels:\n  - model: knn\n    n_neighbors: 3\n",
    )
    .unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "flat.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let dir = tmp.path().join("results/flat");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    let z = json["results"].as_array().unwrap().iter().find(|r| r["target"] == "z").unwrap();
    assert!(z["holdout"]["r2"].is_null() && z["cv_r2_mean"].is_null(), "undefined is null in run.json: {z}");
    assert_eq!(z["holdout"]["mae"], 0.0, "the other metrics stay numbers");
    let rec = vfmbench::report::read_record(&dir).unwrap();
    assert!(rec.results[1].holdout.r2.is_nan() && rec.results[1].cv_r2_mean.is_some_and(f64::is_nan));
    assert!(rec.results[0].holdout.r2_defined().is_some(), "x varies: R² is defined");
    let metrics = Csv::read(&dir.join("metrics.csv"));
    assert_eq!(metrics.get(metrics.find("target", "z"), "r2"), "NaN", "{:?}", metrics.rows);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("| K-NN | `knn` | 0.000 | 0.047 | undefined | 0.966 | – |"), "{report}");
    assert!(report.contains("R² of `knn` is undefined (the test values of z have zero variance)"), "{report}");
    // `report` reads it back; `verify` fails the cell and says why.
    let out = run_in(tmp.path(), &["report", "results/flat"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = run_in(tmp.path(), &["verify", "results/flat"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("verify: Table 4 (z) K-NN: R² of `knn` is undefined"), "{err}");
}

/// A small simulated experiment with the given `features:` and `protocol:` settings.
fn simulated(dir: &Path, name: &str, features: &str, protocol: &str, models: &str) -> std::process::Output {
    let yaml = format!(
        "name: {name}\nseed: 5\nflights: {{count: 10, samples: 200}}\nfeatures: {features}\nprotocol: {protocol}\ntargets: [x, yaw]\nmodels:\n{models}"
    );
    std::fs::write(dir.join(format!("{name}.yaml")), yaml).unwrap();
    run_in(dir, &["-q", "experiment", &format!("{name}.yaml")])
}

fn finite_metrics(dir: &Path) {
    let rec = vfmbench::report::read_record(dir).unwrap();
    for r in &rec.results {
        let h = &r.holdout;
        assert!(h.r2.is_finite() && h.mae.is_finite() && h.rmse.is_finite(), "{}/{}: {h:?}", r.target, r.model);
    }
}

#[test]
fn absent_fill_near_the_f64_limit_is_standardised() {
    // issue 9 §2 (smaller): with `absent_fill: ±1e308` the scaler's column sums
    // overflowed and the models then refused "a non-finite value" in x.
    let tmp = tempfile::tempdir().unwrap();
    for (name, fill) in [("plus", "1.0e308"), ("minus", "-1.7e308")] {
        let out = simulated(
            tmp.path(),
            name,
            &format!("{{absent_fill: {fill}}}"),
            "{cv_folds: 2}",
            "  - model: knn\n  - model: random_forest\n    n_estimators: 5\n",
        );
        assert!(out.status.success(), "{name}: {}", text(&out.stderr));
        finite_metrics(&tmp.path().join("results").join(name));
    }
}

#[test]
fn distance_weights_survive_overflowing_distances() {
    // issue 9 §2.5: absent markers filled with 1e154, unstandardised: the squared
    // distance between rows that see different markers is inf, so a test row
    // whose set of markers no training row shares had every neighbour at inf →
    // 0/0 = NaN (exit 0, report skipped with a warning). Four markers: eight
    // rows see each one alone, and six rows each see a pair no other row sees.
    let tmp = tempfile::tempdir().unwrap();
    let m = 4;
    let mut csv = String::from("flight,step,x_m,y_m,z_m,yaw_deg");
    for i in 0..m {
        csv.push_str(&format!(",m{i}_present,m{i}_cx,m{i}_cy,m{i}_area"));
    }
    csv.push('\n');
    let mut sets: Vec<Vec<usize>> = (0..m).flat_map(|i| std::iter::repeat_n(vec![i], 8)).collect();
    for a in 0..m {
        sets.extend((a + 1..m).map(|b| vec![a, b]));
    }
    for (k, seen) in sets.iter().enumerate() {
        csv.push_str(&format!("0,{k},{},{},1.5,{}", 0.1 * k as f64, 1.0 + 0.05 * k as f64, (k * 29) % 360));
        for i in 0..m {
            if seen.contains(&i) {
                csv.push_str(&format!(",1,{},{},{}", 100 + 9 * k % 400, 50 + 13 * k % 300, 400 + k));
            } else {
                csv.push_str(",0,1e154,1e154,1e154");
            }
        }
        csv.push('\n');
    }
    std::fs::write(tmp.path().join("far.csv"), csv).unwrap();
    let knn = "  - model: knn\n    weights: distance\n  - model: knn\n    name: knn_l1\n    weights: distance\n    metric: manhattan\n";
    let yaml = format!(
        "name: far\nseed: 3\ndataset: far.csv\nfeatures: {{markers: {m}}}\nprotocol: {{standardize: false, cv_folds: 0}}\ntargets: [x]\nmodels:\n{knn}"
    );
    std::fs::write(tmp.path().join("far.yaml"), yaml).unwrap();
    let out = run_in(tmp.path(), &["-q", "experiment", "far.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(!text(&out.stderr).contains("warning"), "{}", text(&out.stderr));
    finite_metrics(&tmp.path().join("results/far"));
    assert!(tmp.path().join("results/far/report.md").exists());
}

#[test]
fn a_sweep_records_a_setting_the_data_cannot_split() {
    // issue 9 §2.1: the kfold panic killed the whole sweep; now the setting is an
    // ordinary error, recorded, and the other settings run.
    let tmp = tempfile::tempdir().unwrap();
    write_dataset(&tmp.path().join("small.csv"), 12, |i| 1.0 + 0.1 * i as f64);
    std::fs::write(
        tmp.path().join("base.yaml"),
        "name: base\ndataset: small.csv\nfeatures: {markers: 1}\ntargets: [x]\nmodels:\n  - model: knn\n    n_neighbors: 2\n",
    )
    .unwrap();
    std::fs::write(tmp.path().join("s.yaml"), "name: folds\nbase: base.yaml\ngrid:\n  protocol.cv_folds: [2, 10]\n").unwrap();
    let out = run_in(tmp.path(), &["-q", "sweep", "s.yaml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(tmp.path().join("results/folds/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "header and the one setting that ran: {csv}");
    let md = std::fs::read_to_string(tmp.path().join("results/folds/sweep.md")).unwrap();
    assert!(md.contains("## Settings that could not run"), "{md}");
    assert!(md.contains("setting 1 (protocol.cv_folds=10): small.csv: 12 rows: `protocol.cv_folds` = 10: the split leaves 9 training rows"), "{md}");
}
