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

/// A one-rack flight with a small counting camera: 3 frames of rack 22 from
/// 1.5 m (0.5 m apart), a 60° lens at 2000 × 1500 px, 1.5 m up: the first frame
/// does not show the marker (the rack is not counted there); the other two read
/// the top level's labels, some in both.
const FLIGHT: &str = "name: fl\nseed: 2023\nworld:\n  island_faces: y\ncount:\n  mode: flight\n  height_m: 1.5\n  camera:\n    resolution_px: [2000, 1500]\n    hfov_deg: 60\n  flight:\n    spacing_m: 0.5\n    range_m: 2.5\n";

fn files_of(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for name in ["stock.csv", "sightings.csv", "frames.csv", "compartments.csv", "report.md", "plots/route.svg"] {
        out.push((name.to_string(), std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))));
    }
    let mut run: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap();
    assert!(run["flight_seconds"].as_f64().is_some_and(|s| s >= 0.0));
    run["flight_seconds"] = serde_json::Value::Null;
    out.push(("run.json".into(), run.to_string().into_bytes()));
    out
}

#[test]
fn a_flight_lists_each_label_once_at_its_place_and_reruns_byte_identical() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("fl.yaml"), FLIGHT).unwrap();
    let out = run_in(tmp.path(), &["-q", "--threads", "2", "count", "fl.yaml", "--racks", "22", "--results", "a"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let dir = tmp.path().join("a/fl");
    let stock = Csv::read(&dir.join("stock.csv"));
    assert_eq!(
        stock.header,
        ["text", "rack", "bay", "level", "first_frame", "best_frame", "sightings", "places", "true_rack", "true_bay", "true_level", "correct"]
    );
    let sightings = Csv::read(&dir.join("sightings.csv"));
    assert_eq!(sightings.header, ["frame", "rack", "bay", "level", "text", "true_text", "x_px", "y_px", "area_px"]);
    let frames = Csv::read(&dir.join("frames.csv"));
    assert_eq!(frames.rows.len(), 3, "three frames, one row each");
    assert_eq!((0..3).map(|r| frames.get(r, "rack")).collect::<Vec<_>>(), ["", "22", "22"], "frame 0 counts no rack");
    assert!(!stock.rows.is_empty());
    for r in 0..sightings.rows.len() {
        assert_eq!(sightings.get(r, "text"), sightings.get(r, "true_text"), "no wrong read");
    }
    // Deduplication: a text decoded in both frames is one stock-list entry.
    let texts: Vec<&str> = (0..stock.rows.len()).map(|r| stock.get(r, "text")).collect();
    let mut unique = texts.clone();
    unique.dedup();
    assert_eq!(texts, unique, "each text once, sorted");
    let twice = (0..stock.rows.len()).find(|&r| stock.get(r, "sightings") == "2").expect("a label read in both frames");
    let t = stock.get(twice, "text");
    let frames_of_t: Vec<&str> = (0..sightings.rows.len()).filter(|&r| sightings.get(r, "text") == t).map(|r| sightings.get(r, "frame")).collect();
    assert_eq!(frames_of_t, ["1", "2"]);
    // Every entry here is right: its rack and compartment are its box's.
    for r in 0..stock.rows.len() {
        assert_eq!(stock.get(r, "correct"), "1", "{}", stock.get(r, "text"));
        assert_eq!(
            (stock.get(r, "rack"), stock.get(r, "bay"), stock.get(r, "level")),
            (stock.get(r, "true_rack"), stock.get(r, "true_bay"), stock.get(r, "true_level"))
        );
    }
    let run: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["stock"]["entries"].as_u64(), Some(stock.rows.len() as u64));
    assert_eq!(run["stock"]["wrong_reads"].as_u64(), Some(0));
    assert_eq!(run["stock"]["true_boxes"].as_u64(), Some(11), "rack 22's boxes");
    let recall = run["stock"]["recall"].as_f64().unwrap();
    assert!((recall - stock.rows.len() as f64 / 11.0).abs() < 1e-12);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("vfmbench count fl.yaml --racks 22") && report.contains("plots/route.svg"), "{report}");
    // Rerun with one thread: the same bytes (run.json but its time).
    let out = run_in(tmp.path(), &["-q", "--threads", "1", "count", "fl.yaml", "--racks", "22", "--results", "b"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(files_of(&dir), files_of(&tmp.path().join("b/fl")));
    // Survey-only options are refused in flight mode, and nothing is written.
    let out = run_in(tmp.path(), &["-q", "count", "fl.yaml", "--figure6", "22", "--results", "c"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--figure6 applies to count.mode: survey"), "{}", text(&out.stderr));
    assert!(!tmp.path().join("c").exists());
}
