//! One root seed → byte-identical datasets and identical metrics, whatever the
//! thread count.

use crate::util::*;

fn simulate(dir: &std::path::Path, threads: &str, out: &str) -> Vec<u8> {
    let smoke = fixture("smoke.yaml");
    let o = run_in(dir, &["-q", "--threads", threads, "simulate", smoke.to_str().unwrap(), "--out", out]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    std::fs::read(dir.join(out)).unwrap()
}

#[test]
fn same_yaml_same_bytes_with_1_and_2_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let a = simulate(tmp.path(), "2", "a.csv");
    let b = simulate(tmp.path(), "2", "b.csv");
    let c = simulate(tmp.path(), "1", "c.csv");
    assert_eq!(a, b);
    assert_eq!(a, c);
}

/// metrics.csv without the timing columns (fit_s, predict_s).
fn metrics_without_timings(dir: &std::path::Path) -> Vec<String> {
    Csv::read(&dir.join("metrics.csv")).lines_without(&["fit_s", "predict_s"])
}

#[test]
fn same_yaml_same_metrics_with_1_and_2_threads() {
    let smoke = fixture("smoke.yaml");
    let mut runs = Vec::new();
    for threads in ["2", "1", "2"] {
        let tmp = tempfile::tempdir().unwrap();
        let o = run_in(tmp.path(), &["-q", "--threads", threads, "experiment", smoke.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let dir = tmp.path().join("results/smoke");
        let preds = std::fs::read(dir.join("predictions.csv")).unwrap();
        runs.push((metrics_without_timings(&dir), preds, tmp));
    }
    assert_eq!(runs[0].0, runs[1].0);
    assert_eq!(runs[0].0, runs[2].0);
    assert_eq!(runs[0].1, runs[1].1, "predictions are byte-identical");
    assert_eq!(runs[0].1, runs[2].1);
}
