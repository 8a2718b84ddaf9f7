//! `vfmbench count` and `vfmbench labels` end to end: a one-rack survey writes the
//! documented files; a bad inventory file is refused (exit 2, nothing written);
//! `labels` reads the survey frame's Data Matrix labels.

use crate::util::*;

const INVENTORY: &str = "name: inv\nseed: 2023\nworld:\n  island_faces: y\n";

#[test]
fn count_writes_the_documented_files_and_labels_reads_the_frame() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("inv.yaml"), INVENTORY).unwrap();
    let out = run_in(tmp.path(), &["-q", "count", "inv.yaml", "--racks", "22", "--figure6", "22", "--results", "res"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let dir = tmp.path().join("res/inv");
    let counts = Csv::read(&dir.join("counts.csv"));
    assert_eq!(counts.header, ["rack", "bay", "level", "true_boxes", "seen", "blob_count", "label_count", "fused_count"]);
    assert_eq!(counts.rows.len(), 6);
    let labels = Csv::read(&dir.join("labels.csv"));
    assert_eq!(labels.header, ["frame", "rack", "text", "true_text", "x_min", "y_min", "x_max", "y_max"]);
    assert!(!labels.rows.is_empty());
    for r in 0..labels.rows.len() {
        assert_eq!(labels.get(r, "text"), labels.get(r, "true_text"), "no wrong read");
    }
    for f in ["run.json", "report.md", "frames/rack_22.png", "figure6/a_marker.png", "figure6/h_blobs.png"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let out = run_in(tmp.path(), &["labels", "--json", "res/inv/frames/rack_22.png"]);
    assert_eq!(out.status.code(), Some(0));
    let line: serde_json::Value = serde_json::from_str(text(&out.stdout).lines().next().unwrap()).unwrap();
    let texts: Vec<&str> = line["codes"].as_array().unwrap().iter().map(|c| c["text"].as_str().unwrap()).collect();
    assert!(texts.contains(&labels.get(0, "text")), "{texts:?}");
    assert!(line["codes"][0]["format"] == "datamatrix" && line["codes"][0]["corners"].as_array().unwrap().len() == 4);
}

#[test]
fn a_bad_inventory_is_refused_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("inv.yaml"), "name: inv\ncount:\n  standoff_m: -1\n").unwrap();
    let out = run_in(tmp.path(), &["-q", "count", "inv.yaml", "--results", "res"]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("inv.yaml") && err.contains("count.standoff_m"), "{err}");
    assert!(!tmp.path().join("res").exists());
    let out = run_in(tmp.path(), &["labels", "missing.png"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("missing.png"));
}
