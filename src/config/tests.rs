//! Every rejection branch of the experiment checker, and the defaults.

use std::path::Path;

use super::*;

fn parse_str(src: &str) -> Result<Experiment, ConfigError> {
    parse(src, Path::new("exp/t.yaml"))
}

/// Parse `src`, expect an error about `key` at `line`, whose message contains `needle`.
#[track_caller]
fn rejects(src: &str, key: &str, line: u64, needle: &str) {
    let e = parse_str(src).expect_err(&format!("expected an error for:\n{src}"));
    let text = e.to_string();
    assert!(text.starts_with(&format!("exp/t.yaml:{line}:")), "wrong location in: {text}");
    if !key.is_empty() {
        assert!(text.contains(&format!("`{key}`")), "key `{key}` not named in: {text}");
    }
    assert!(text.contains(needle), "`{needle}` not in: {text}");
    assert!(text.contains("\n"), "no snippet in: {text}");
}

#[test]
fn defaults_fill_everything() {
    let e = parse_str("name: t\n").unwrap();
    assert_eq!(e.name, "t");
    assert_eq!(e.seed, defaults::SEED);
    let sim = e.sim().unwrap();
    assert_eq!(sim.world, WorldConfig::default());
    assert_eq!(sim.flights, FlightConfig::default());
    assert_eq!(sim.camera, CameraConfig::default());
    assert_eq!(e.features, FeatureConfig::default());
    assert_eq!(e.protocol, ProtocolConfig::default());
    assert_eq!(e.targets, Target::ALL.to_vec());
    assert_eq!(e.yaw_encoding, YawEncoding::Degrees);
    assert_eq!(e.models.iter().map(|m| m.params.family()).collect::<Vec<_>>(), crate::models::DEFAULT_FAMILIES.to_vec());
    assert_eq!(e.results_dir(), Path::new("results/t"));
    // The name defaults to the file stem.
    assert_eq!(parse("seed: 1\n", Path::new("dir/x_axis.yaml")).unwrap().name, "x_axis");
}

#[test]
fn the_shipped_experiments_parse() {
    for f in ["paper", "paper_rendered", "paper_by_flight", "yaw_sin_cos", "yaw_sin_cos_by_flight", "x_axis", "y_axis", "z_axis", "yaw", "implementations"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments").join(format!("{f}.yaml"));
        let e = load(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(e.name, f);
    }
}

#[test]
fn geometry_paths_resolve_next_to_the_file_and_are_checked() {
    let e = parse("dataset: d.csv\ngeometry:\n  corners: c/corners.csv\n  camera: /abs/cam.yaml\n  map: map.csv\n", Path::new("/a/b/exp.yaml")).unwrap();
    let g = e.geometry.expect("geometry:");
    assert_eq!((g.corners, g.camera, g.map, g.mount_pitch_deg), ("/a/b/c/corners.csv".into(), "/abs/cam.yaml".into(), "/a/b/map.csv".into(), None));
    assert_eq!(parse_str("dataset: d.csv\n").unwrap().geometry, None);
    let base = "dataset: d.csv\ngeometry:\n  corners: c.csv\n  camera: cam.yaml\n  map: m.csv\n";
    assert_eq!(parse_str(&format!("{base}  mount_pitch_deg: -30\n")).unwrap().geometry.unwrap().mount_pitch_deg, Some(-30.0));
    rejects(&base.replace("c.csv", "\"\""), "geometry.corners", 3, "must be a file path");
    rejects(&base.replace("  camera: cam.yaml\n", ""), "geometry.camera", 2, "`geometry:` needs corners, camera, map");
    rejects(&format!("{base}  mount_pitch_deg: .nan\n"), "geometry.mount_pitch_deg", 6, "finite");
    rejects("world: {}\ngeometry:\n  corners: c.csv\n  camera: cam.yaml\n  map: m.csv\n", "geometry", 2, "applies to a `dataset:` experiment only");
    // Absent, the record's config echo is what it was before `geometry:` existed.
    let v = serde_json::to_value(parse_str("dataset: d.csv\n").unwrap()).unwrap();
    assert!(v.get("geometry").is_none(), "{v}");
}

#[test]
fn dataset_source_resolves_next_to_the_file() {
    let e = parse("dataset: data/d.csv\n", Path::new("/a/b/exp.yaml")).unwrap();
    assert_eq!(e.source, Source::Dataset("/a/b/data/d.csv".into()));
    assert_eq!(e.features.markers, 27);
    let e = parse("dataset: /abs/d.csv\nfeatures: {markers: 3}\n", Path::new("x.yaml")).unwrap();
    assert_eq!(e.source, Source::Dataset("/abs/d.csv".into()));
    assert_eq!(e.features.markers, 3);
}

#[test]
fn file_level_errors() {
    let e = parse_str("").unwrap_err();
    assert!(e.to_string().contains("empty"));
    let e = load(Path::new("/no/such/file.yaml")).unwrap_err();
    assert!(e.to_string().contains("/no/such/file.yaml: cannot read"), "{e}");
    rejects("name: t\n  bad: [\n", "", 2, "not allowed");
    assert!(parse_str("# only a comment\n").unwrap_err().to_string().contains("sets no keys"));
    assert!(parse_str("{}\n").unwrap_err().to_string().contains("sets no keys"));
    rejects("- a\n- b\n", "", 1, "a mapping of keys");
    rejects("name: t\n---\nname: u\n", "", 3, "more than one YAML document");
    rejects("name: t\ncamra: {}\n", "", 2, "unknown key `camra` at the top level; allowed keys: name, seed");
    rejects("name: t\ncamera:\n  hfov: 3\n", "", 3, "unknown key `hfov` in `camera`");
    rejects("name: t\nname: u\n", "", 2, "duplicate key `name`");
    rejects("flights:\n  count: abc\n", "flights.count", 2, "must be an integer");
    rejects("camera:\n  hfov_deg: wide\n", "camera.hfov_deg", 2, "must be a number");
    rejects("features:\n  compass: maybe\n", "features.compass", 2, "true or false");
    rejects("features:\n  compass: yes\n", "features.compass", 2, "true or false");
    assert_eq!(parse_str("targets: [x, y]\n").unwrap().targets, [Target::X, Target::Y]);
}

#[test]
fn top_level_rules() {
    rejects("name: 'a b'\n", "name", 1, "characters");
    rejects("name: .hidden\n", "name", 1, "not starting with '.'");
    let e = parse("seed: 1\n", Path::new("has space.yaml")).unwrap_err();
    assert!(e.to_string().contains("add `name:`"), "{e}");
    rejects("seed: -1\n", "seed", 1, ">= 0");
    rejects("dataset: d.csv\nworld: {}\n", "world", 2, "cannot be combined with `dataset:`");
    rejects("dataset: d.csv\nflights:\n  count: 3\n", "flights", 2, "remove `flights`");
    rejects("dataset: d.csv\ncamera:\n  hfov_deg: 60\n", "camera", 2, "remove `camera`");
    rejects("dataset: ''\n", "dataset", 1, "path of a dataset CSV");
}

#[test]
fn world_rules() {
    rejects("world:\n  hall_m: [10, 15]\n", "world.hall_m", 2, "list of 3 numbers");
    rejects("world:\n  hall_m: [10, -15, 5]\n", "world.hall_m[1]", 2, "(0, 1000]");
    rejects("world:\n  layout: grid\n", "world.layout", 2, "one of: paper");
    rejects("world:\n  island_faces: z\n", "world.island_faces", 2, "one of: x, y");
    rejects("world:\n  rack_width_m: 0\n", "world.rack_width_m", 2, "(0, 20]");
    rejects("world:\n  rack_depth_m: 9\n", "world.rack_depth_m", 2, "(0, 5]");
    rejects("world:\n  rack_height_m: -2\n", "world.rack_height_m", 2, "(0, 50]");
    rejects("world:\n  rack_height_m: 6\n", "world.rack_height_m", 2, "hall height");
    rejects("world:\n  rack_bays: 0\n", "world.rack_bays", 2, "[1, 20]");
    rejects("world:\n  rack_levels: 21\n", "world.rack_levels", 2, "[1, 20]");
    rejects("world:\n  marker_side_m: 0\n", "world.marker_side_m", 2, "(0, 2]");
    rejects("world:\n  marker_side_m: 1.9\n", "world.marker_side_m", 2, "fit on the rack face");
    rejects("world:\n  marker_margin_m: -0.1\n", "world.marker_margin_m", 2, "[0, 2]");
    rejects("world:\n  boxes: -3\n", "world.boxes", 2, "[0, 100000]");
    rejects("world:\n  hall_m: [5, 15, 5]\n", "world", 1, "south wall");
}

#[test]
fn flight_rules() {
    rejects("flights:\n  count: 0\n", "flights.count", 2, "[1, 1000000]");
    rejects("flights:\n  samples: 5\n", "flights.samples", 2, "[10, 10000000]");
    rejects("flights:\n  step_m: 0\n", "flights.step_m", 2, "(0, 1]");
    rejects("flights:\n  yaw_step_deg: 120\n", "flights.yaw_step_deg", 2, "(0, 90]");
    rejects("flights:\n  altitude_m: [2, 1]\n", "flights.altitude_m", 2, "min <= max");
    rejects("flights:\n  altitude_m: [0.1, 1]\n", "flights.altitude_m", 2, "within [clearance, hall height - clearance]");
    rejects("flights:\n  altitude_m: [1, 4.9]\n", "flights.altitude_m", 2, "[0.3, 4.7]");
    rejects("flights:\n  clearance_m: 6\n", "flights.clearance_m", 2, "[0, 5]");
    rejects("flights:\n  max_steps: 0\n", "flights.max_steps", 2, "[1, 10000000]");
    rejects("flights:\n  oscillation:\n    position_sigma_m: 1\n", "flights.oscillation.position_sigma_m", 3, "[0, 0.5]");
    rejects("flights:\n  oscillation:\n    attitude_sigma_deg: 31\n", "flights.oscillation.attitude_sigma_deg", 3, "[0, 30]");
    rejects("flights:\n  oscillation:\n    yaw_sigma_deg: -1\n", "flights.oscillation.yaw_sigma_deg", 3, "[0, 30]");
    rejects("flights:\n  oscillation:\n    correlation: 1\n", "flights.oscillation.correlation", 3, "[0, 1)");
    rejects("flights:\n  oscillation:\n    tilt_deg: 50\n", "flights.oscillation.tilt_deg", 3, "[0, 45]");
    rejects("flights:\n  oscillation:\n    wobble: 1\n", "", 3, "unknown key `wobble` in `flights.oscillation`");
}

/// The planner's grid (hall / step)² is capped: `step_m: 1e-9` aborted on an
/// impossible allocation, a 1000 m hall took 2 GB and minutes for 5 flights.
#[test]
fn planner_grid_rules() {
    rejects(
        "flights:\n  step_m: 1.0e-9\n",
        "flights.step_m",
        2,
        "= 9400000001 x 14400000001 = 1.354e20 cells for hall_x 10 m and hall_y 15 m (world.hall_m), flights.clearance_m 0.3 and flights.step_m 0.000000001, exceeds the limit of 4000000 cells",
    );
    rejects("flights:\n  step_m: 0.001\n", "flights.step_m", 2, "9401 x 14401 = 135383801 cells");
    rejects("flights:\n  step_m: 0.001\n", "flights.step_m", 2, "use flights.step_m >= 0.00583 m for this hall");
    rejects("world:\n  hall_m: [1000, 1000, 5]\n", "world.hall_m", 2, "19989 x 19989 = 399560121 cells");
    rejects("world:\n  hall_m: [1000, 1000, 5]\n", "world.hall_m", 2, "use flights.step_m >= 0.5 m");
    // With both set, the step is named.
    rejects("world:\n  hall_m: [1000, 1000, 5]\nflights:\n  step_m: 0.05\n", "flights.step_m", 4, "exceeds the limit");
    // The suggested step fits, and the limit admits a 100 m hall at 5 cm.
    for ok in ["flights:\n  step_m: 0.00583\n", "world:\n  hall_m: [100, 100, 5]\n", "world:\n  hall_m: [1000, 1000, 5]\nflights:\n  step_m: 0.5\n"] {
        parse_str(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
}

#[test]
fn camera_rules() {
    rejects("camera:\n  resolution_px: [640.5, 480]\n", "camera.resolution_px", 2, "whole numbers");
    rejects("camera:\n  resolution_px: [8, 480]\n", "camera.resolution_px[0]", 2, "[16, 16384]");
    rejects("camera:\n  resolution_px: [640]\n", "camera.resolution_px", 2, "list of 2 numbers");
    rejects("camera:\n  hfov_deg: 180\n", "camera.hfov_deg", 2, "(0, 180)");
    rejects("camera:\n  mount_pitch_deg: -91\n", "camera.mount_pitch_deg", 2, "[-90, 90]");
    rejects("camera:\n  observation: lidar\n", "camera.observation", 2, "one of: projected, rendered");
    rejects("camera:\n  observation: rendered\n  dropout: 0.1\n", "camera.dropout", 3, "applies to `observation: projected` only");
    rejects("camera:\n  blur_sigma_px: 1\n", "camera.blur_sigma_px", 2, "applies to `observation: rendered` only");
    rejects("camera:\n  observation: rendered\n  blur_sigma_px: 30\n", "camera.blur_sigma_px", 3, "[0, 20]");
    rejects("camera:\n  observation: rendered\n  sensor_noise_grey: -1\n", "camera.sensor_noise_grey", 3, "[0, 128]");
    rejects("camera:\n  observation: rendered\n  corner_refinement: subpix\n", "camera.corner_refinement", 3, "none, edge_lines");
    let e = parse_str("camera:\n  observation: rendered\n  corner_refinement: edge_lines\n  sensor_noise_grey: 3\n").unwrap();
    let cam = &e.sim().unwrap().camera;
    assert_eq!((cam.observation, cam.corner_refinement, cam.sensor_noise_grey), (Observation::Rendered, CornerRefinement::EdgeLines, 3.0));
    rejects("camera:\n  min_side_px: -1\n", "camera.min_side_px", 2, "[0, 10000]");
    rejects("camera:\n  max_incidence_deg: 0\n", "camera.max_incidence_deg", 2, "(0, 90]");
    rejects("camera:\n  border_px: 2000\n", "camera.border_px", 2, "[0, 1000]");
    rejects("camera:\n  resolution_px: [64, 48]\n  border_px: 30\n", "camera.border_px", 3, "half the image");
    rejects("camera:\n  pixel_noise_px: 101\n", "camera.pixel_noise_px", 2, "[0, 100]");
    rejects("camera:\n  dropout: 1\n", "camera.dropout", 2, "[0, 1)");
}

#[test]
fn feature_protocol_target_output_rules() {
    rejects("features:\n  encoding: onehot\n", "features.encoding", 2, "one of: paper");
    rejects("features:\n  markers: 26\n", "features.markers", 2, "number of markers in the simulated world (27)");
    rejects("dataset: d.csv\nfeatures:\n  markers: 0\n", "features.markers", 3, "[1, 1000]");
    rejects("features:\n  absent_fill: .inf\n", "features.absent_fill", 2, "finite");
    rejects("features:\n  compass_noise_deg: 200\n", "features.compass_noise_deg", 2, "[0, 180]");
    rejects("protocol:\n  test_ratio: 1\n", "protocol.test_ratio", 2, "(0, 1)");
    rejects("protocol:\n  cv_folds: 1\n", "protocol.cv_folds", 2, "0 (no cross-validation)");
    rejects("protocol:\n  cv_folds: 101\n", "protocol.cv_folds", 2, "[0, 100]");
    rejects("flights:\n  samples: 10\nprotocol:\n  test_ratio: 0.05\n", "protocol.test_ratio", 4, "0 test rows");
    rejects("flights:\n  samples: 12\nprotocol:\n  cv_folds: 10\n", "protocol.cv_folds", 4, "9 training rows");
    // The same rules as the run-time check (`protocol::check_sizes`): ≥ 2 test
    // rows, and folds of ≥ 2 validation rows.
    rejects("flights:\n  samples: 10\nprotocol:\n  test_ratio: 0.1\n", "protocol.test_ratio", 4, "leaves 1 test rows of 10; at least 2 are needed");
    rejects(
        "flights:\n  samples: 12\nprotocol:\n  cv_folds: 5\n",
        "protocol.cv_folds",
        4,
        "(allowed with 9 training rows: 0 (no cross-validation) or 2 to 4) (`flights.samples` = 12)",
    );
    // `protocol.split` (issue 11 §1): a choice, and the flight rules known from the file.
    rejects("protocol:\n  split: by_route\n", "protocol.split", 2, "\"by_route\": must be one of: random, by_flight");
    rejects("protocol:\n  split: 1\n", "", 2, "");
    rejects(
        "flights:\n  count: 1\nprotocol:\n  split: by_flight\n",
        "protocol.split",
        4,
        "a split by flight needs at least 2 flights, one to train on and one to test on (with fewer, only `random` is allowed) (`flights.samples` = 11703, `flights.count` = 1)",
    );
    rejects(
        "flights:\n  count: 5\nprotocol:\n  split: by_flight\n  cv_folds: 5\n",
        "protocol.cv_folds",
        5,
        "5 flights leave at most 4 training flights beside one held out, too few for 5 folds of whole flights (allowed with 5 flights: 0 (no cross-validation) or 2 to 4, if every fold gets 2 rows)",
    );
    assert_eq!(parse_str("protocol:\n  split: random\n").unwrap().protocol, ProtocolConfig::default());
    let e = parse_str("flights:\n  count: 5\n  samples: 10\nprotocol:\n  split: by_flight\n  test_ratio: 0.05\n  cv_folds: 4\n").unwrap();
    assert_eq!((e.protocol.split, e.protocol.cv_folds), (crate::protocol::SplitMode::ByFlight, 4), "the row-split sizes do not apply to whole flights");
    assert!(parse_str("flights:\n  samples: 10\nprotocol:\n  test_ratio: 0.05\n").is_err(), "but they do to rows");
    rejects("targets: []\n", "targets", 1, "at least one of: x, y, z, yaw");
    rejects("targets: [x, roll]\n", "targets[1]", 1, "one of: x, y, z, yaw");
    rejects("targets:\n  - x\n  - x\n", "targets[1]", 3, "must not repeat");
    rejects("outputs:\n  dir: ''\n", "outputs.dir", 2, "directory path");
    rejects("yaw_encoding: radians\n", "yaw_encoding", 1, "must be one of: degrees, sin_cos");
    rejects("yaw_encoding: SinCos\n", "yaw_encoding", 1, "must be one of: degrees, sin_cos");
    rejects("yaw_encoding: 3\n", "yaw_encoding", 1, "");
    rejects("targets: [x, z]\nyaw_encoding: sin_cos\n", "yaw_encoding", 2, "applies to the yaw target, which `targets` does not list");
    assert_eq!(parse_str("yaw_encoding: sin_cos\n").unwrap().yaw_encoding, YawEncoding::SinCos);
    assert_eq!(parse_str("targets: [x]\nyaw_encoding: degrees\n").unwrap().yaw_encoding, YawEncoding::Degrees);
}

#[test]
fn pnp_entry_rules() {
    let e = parse_str("models:\n  - model: pnp\n  - model: pnp\n    name: level\n    max_tilt_deg: 10\n").unwrap();
    assert!(e.models.iter().all(|m| m.params.is_geometric() && m.params.family() == "pnp"));
    assert_eq!(e.models[1].params, crate::models::ModelParams::Pnp(crate::models::registry::PnpParams { max_tilt_deg: Some(10.0) }));
    rejects("models:\n  - model: pnp\n    max_tilt_deg: 0\n", "models[0].max_tilt_deg", 3, "(0, 90]");
    rejects("models:\n  - model: pnp\n    max_tilt_deg: 91\n", "models[0].max_tilt_deg", 3, "(0, 90]");
    rejects("models:\n  - model: pnp\n    max_tilt_deg: .nan\n", "models[0].max_tilt_deg", 3, "");
    rejects("models:\n  - model: pnp\n    n_neighbors: 3\n", "", 3, "max_tilt_deg");
    rejects("models:\n  - model: pnpp\n", "models[0].model", 2, "adaboost, mlp, knn, random_forest, xgboost, svr, pnp");
}

#[test]
fn backend_rules() {
    use crate::models::backend::Backend;
    let e = parse_str("models:\n  - model: knn\n  - model: knn\n    backend: smartcore\n  - model: svr\n    C: 2\n    backend: linfa\n  - model: random_forest\n    backend: smartcore\n    name: rf_sc\n").unwrap();
    let got: Vec<(&str, Backend)> = e.models.iter().map(|m| (m.name.as_str(), m.backend)).collect();
    assert_eq!(got, vec![("knn", Backend::Vfmbench), ("knn_smartcore", Backend::Smartcore), ("svr_linfa", Backend::Linfa), ("rf_sc", Backend::Smartcore)]);
    assert!(matches!(&e.models[2].params, crate::models::ModelParams::Svr(p) if p.c == 2.0), "hyper-parameters after `backend:` reach the family");
    let e = parse_str("models:\n  - model: knn\n    backend: vfmbench\n").unwrap();
    assert_eq!((e.models[0].name.as_str(), e.models[0].backend), ("knn", Backend::Vfmbench), "the default backend keeps the family's name");
    rejects("models:\n  - model: knn\n    backend: sklearn\n", "models[0].backend", 3, "must be one of: vfmbench, smartcore, linfa");
    rejects(
        "models:\n  - model: adaboost\n    backend: linfa\n",
        "models[0].backend",
        3,
        "linfa has no `adaboost` implementation here; backends with one: vfmbench",
    );
    rejects("models:\n  - model: knn\n    backend: linfa\n    backend: smartcore\n", "", 4, "duplicate");
    rejects("models:\n  - model: knn\n    n_neighbors: 3\n    backend: linfa\n    backend: linfa\n", "", 5, "duplicate");
    // Like `name:`, `backend:` may come anywhere, even before `model:`.
    assert_eq!(parse_str("models:\n  - backend: linfa\n    model: knn\n").unwrap().models[0].name, "knn_linfa");
    rejects("models:\n  - model: knn\n    backend: linfa\n  - model: knn\n    name: knn_linfa\n", "models[1].name", 5, "must be unique");
    if cfg!(feature = "ecosystem") {
        rejects(
            "models:\n  - model: random_forest\n    bootstrap: false\n    backend: smartcore\n",
            "models[0].backend",
            4,
            "smartcore cannot honour this entry's `bootstrap`",
        );
        rejects("models:\n  - model: svr\n    kernel: sigmoid\n    backend: linfa\n", "models[0].backend", 4, "linfa cannot honour this entry's `kernel`");
        rejects(
            "models:\n  - model: svr\n    max_iter: 10\n    backend: smartcore\n",
            "models[0].backend",
            4,
            "smartcore cannot honour this entry's `max_iter`",
        );
    } else {
        rejects("models:\n  - model: knn\n    backend: linfa\n", "models[0].backend", 3, "without the `ecosystem` cargo feature");
    }
}

#[test]
fn model_entry_rules() {
    rejects("models: []\n", "models", 1, "at least one model");
    rejects("models:\n  - name: a\n", "models[0].model", 2, "needs `model:`");
    rejects("models:\n  - model: svm\n", "models[0].model", 2, "must be one of");
    rejects("models:\n  - model: svm\n    c: 1\n", "", 2, "unknown model family \"svm\"");
    rejects("models:\n  - n_neighbors: 3\n    model: knn\n", "", 2, "`model:` must be the first key");
    rejects("models:\n  - model: knn\n    name: 'two words'\n", "models[0].name", 3, "characters");
    rejects("models:\n  - model: knn\n  - model: knn\n", "models[1].name", 3, "must be unique");
    rejects("models:\n  - model: knn\n    name: a\n  - model: knn\n    name: a\n", "models[1].name", 5, "models[0] already has this name");
    rejects("models:\n  - model: knn\n    model: knn\n", "", 3, "duplicate");
    rejects("models:\n  - model: knn\n    k: 3\n", "", 3, "unknown key `k` in `models[0]`; allowed keys: n_neighbors, weights, metric");
    rejects("models:\n  - model: knn\n    n_neighbors: 0\n", "models[0].n_neighbors", 3, "[1, 100000]");
    rejects("models:\n  - model: knn\n    weights: gaussian\n", "models[0].weights", 3, "uniform, distance");
    rejects("models:\n  - model: knn\n    metric: cosine\n", "models[0].metric", 3, "euclidean, manhattan");
    // `name:` may come after the hyper-parameters, but only once.
    let e = parse_str("models:\n  - model: knn\n    n_neighbors: 3\n    name: late\n").unwrap();
    assert_eq!(e.models[0].name, "late");
    rejects("models:\n  - model: knn\n    name: a\n    n_neighbors: 3\n    name: b\n", "", 5, "duplicate");
    rejects("models:\n  - model: knn\n    n_neighbors: 3\n    model: rf\n", "", 4, "duplicate");
    let e = parse_str("models:\n  - model: knn\n    name: k3\n    n_neighbors: 3\n    weights: distance\n").unwrap();
    assert_eq!(e.models[0].name, "k3");
    assert_eq!(
        e.models[0].params,
        crate::models::ModelParams::Knn(crate::models::knn::KnnParams {
            n_neighbors: 3,
            weights: crate::models::knn::Weights::Distance,
            metric: crate::models::knn::Metric::Euclidean
        })
    );
}
