//! Real footage in, end to end: `render` → `camera` + `map` → poses from
//! truth.json → `features` gives the rows the rendered observation mode gives
//! for the same frames, and the CSV runs as a `dataset:` experiment — with
//! `model: pnp` too, through `geometry:` (the corners, camera and map files),
//! predicting exactly what the rendered observation mode's pnp predicts on
//! those frames; the command's refusals (missing pose, bad files, wrong image
//! size) and `geometry:`'s (mismatched corners, no or two mounts) exit 2 and
//! write nothing.

use std::path::Path;

use vfmbench::config::Source;
use vfmbench::dataset::Dataset;
use vfmbench::features::FeatureEncoder;
use vfmbench::generate::frames::render_frames;
use vfmbench::generate::source::experiment_dataset;
use vfmbench::observe::RenderedObserver;
use vfmbench::pose::MarkerMap;
use vfmbench::rng::SeedTree;
use vfmbench::sim::Camera;
use vfmbench::sim::Warehouse;

use crate::util::{root, run_in, text};

const FRAMES: usize = 60;

/// Render the first frames of paper_rendered, export its camera and map,
/// write poses.csv from truth.json.
fn setup(dir: &Path) {
    let exp = root().join("experiments/paper_rendered.yaml");
    let e = exp.to_str().unwrap();
    let n = FRAMES.to_string();
    for args in
        [vec!["-q", "render", e, "--frames", n.as_str(), "--out", "frames"], vec!["camera", e, "--out", "camera.yaml"], vec!["map", e, "--out", "map.yaml"]]
    {
        let out = run_in(dir, &args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    }
    // The numbers as truth.json spells them: serde_json's default float parser
    // may be an ulp off (no `float_roundtrip`), which would change the targets.
    let truth = std::fs::read_to_string(dir.join("frames/truth.json")).unwrap();
    let mut poses = String::from("image,x_m,y_m,z_m,yaw_deg,flight,step\n");
    let mut fields: Vec<String> = Vec::new();
    for line in truth.lines() {
        let Some((key, value)) = line.trim().trim_end_matches(',').split_once(": ") else { continue };
        let k = key.trim_matches('"');
        if ["image", "flight", "step", "x_m", "y_m", "z_m", "yaw_deg"].contains(&k) {
            fields.push(value.trim_matches('"').to_string());
        }
        if fields.len() == 7 {
            // image, flight, step, x, y, z, yaw
            poses.push_str(&format!("{},{},{},{},{},{},{}\n", fields[0], fields[3], fields[4], fields[5], fields[6], fields[1], fields[2]));
            fields.clear();
        }
    }
    std::fs::write(dir.join("poses.csv"), poses).unwrap();
}

fn features(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut images: Vec<String> = (0..FRAMES).map(|k| format!("frames/frame_{k:05}.png")).collect();
    images.retain(|p| dir.join(p).is_file());
    let mut args: Vec<&str> = vec!["-q", "features"];
    args.extend(images.iter().map(String::as_str));
    args.extend(["--camera", "camera.yaml", "--map", "map.yaml", "--poses", "poses.csv", "--out", "data.csv"]);
    args.extend(extra);
    run_in(dir, &args)
}

#[test]
fn rendered_frames_give_the_rendered_observation_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    setup(dir);
    let out = features(dir, &["--corners", "corners.csv"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // What the rendered observation mode sees in the same frames.
    let exp = vfmbench::config::load(&root().join("experiments/paper_rendered.yaml")).unwrap();
    let Source::Simulate(sim) = &exp.source else { panic!("simulated") };
    let seeds = SeedTree::new(exp.seed);
    let frames = render_frames(&seeds, sim, FRAMES, 1, &|| {}).unwrap();
    let world = Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).unwrap();
    let observer = RenderedObserver::new(&world, &sim.camera);
    let enc = FeatureEncoder::new(&exp.features);
    let data = Dataset::read_csv(&dir.join("data.csv"), &enc).expect("the CSV is in the schema `dataset:` reads");
    let mut row = 0;
    let mut want = vec![0.0; enc.width()];
    for fr in &frames {
        let dets = observer.observe(&fr.pose, &mut seeds.stream(&format!("render/{}/{}", fr.flight, fr.step)));
        if dets.is_empty() {
            continue;
        }
        enc.encode(&dets, None, &mut want);
        assert_eq!((data.flight[row], data.step[row]), (fr.flight as u32, fr.step), "row {row}");
        assert_eq!(data.x.row(row), &want[..], "row {row} (flight {}, step {}): features differ", fr.flight, fr.step);
        let p = fr.pose_record();
        assert_eq!([data.targets[0][row], data.targets[1][row], data.targets[2][row], data.targets[3][row]], [p.x_m, p.y_m, p.z_m, p.yaw_deg]);
        row += 1;
    }
    assert_eq!(row, data.len(), "the same frames are left out");
    assert!(row >= FRAMES / 2, "most frames show a detectable marker ({row})");
    assert!(
        text(&out.stdout).contains(&format!("data.csv: {row} rows from {FRAMES} images ({} without a mapped marker, left out)", FRAMES - row)),
        "{}",
        text(&out.stdout)
    );
    let corners = std::fs::read_to_string(dir.join("corners.csv")).unwrap();
    assert!(corners.starts_with("flight,step,id,tl_u,tl_v,"));
    // The CSV runs as a `dataset:` experiment.
    std::fs::write(dir.join("real.yaml"), "name: real\nseed: 1\ndataset: data.csv\nprotocol:\n  cv_folds: 2\ntargets: [x]\nmodels:\n  - model: knn\n").unwrap();
    let out = run_in(dir, &["-q", "experiment", "real.yaml", "--results", "results", "--no-report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(dir.join("results/real/metrics.csv").is_file());
}

#[test]
fn features_refuses_what_it_cannot_join_or_read_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    setup(dir);
    let poses = std::fs::read_to_string(dir.join("poses.csv")).unwrap();
    let check = |what: &str, want: &str| {
        let out = features(dir, &[]);
        assert_eq!(out.status.code(), Some(2), "{what}");
        let err = text(&out.stderr);
        assert!(err.contains(want), "{what}: want {want:?} in {err}");
        assert!(!dir.join("data.csv").exists(), "{what}: nothing written");
    };
    // A pose missing for an image.
    let without: String = poses.lines().filter(|l| !l.starts_with("frame_00003.png")).map(|l| format!("{l}\n")).collect();
    std::fs::write(dir.join("poses.csv"), &without).unwrap();
    check("missing pose", "poses.csv: no pose for 1 of 60 image(s): frame_00003.png");
    std::fs::write(dir.join("poses.csv"), poses.replace("yaw_deg,flight", "yaw_deg,flihgt")).unwrap();
    check("misspelt column", "unknown column `flihgt`");
    std::fs::write(dir.join("poses.csv"), &poses).unwrap();
    // A camera file for another size.
    let cam = std::fs::read_to_string(dir.join("camera.yaml")).unwrap();
    std::fs::write(dir.join("camera.yaml"), cam.replace("image_width: 320", "image_width: 640")).unwrap();
    check("size", "is 320 × 240 px but the camera file is for 640 × 240 px");
    std::fs::write(dir.join("camera.yaml"), cam.replace("image_height: 240\n", "")).unwrap();
    check("camera key", "camera.yaml: missing `image_height`");
    std::fs::write(dir.join("camera.yaml"), &cam).unwrap();
    // A corrupt image.
    std::fs::write(dir.join("frames/frame_00007.png"), b"not a png").unwrap();
    check("corrupt image", "frame_00007.png: cannot read the image");
    // Export commands refuse a map format they do not know.
    let out = run_in(dir, &["map", root().join("experiments/paper.yaml").to_str().unwrap(), "--out", "map.txt"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("name the map file .yaml, .yml or .csv"));
}

/// The dataset experiment with `geometry:` beside `dataset:`, two pnp entries.
const PNP_YAML: &str = "name: real_pnp\nseed: 2023\ndataset: data.csv\ngeometry:\n  corners: corners.csv\n  camera: camera.yaml\n  map: map.yaml\nprotocol:\n  cv_folds: 2\nmodels:\n  - model: pnp\n  - model: pnp\n    name: pnp_level\n    max_tilt_deg: 10\n";

#[test]
fn pnp_on_a_dataset_with_geometry_predicts_what_the_rendered_observation_mode_does() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    setup(dir);
    let out = features(dir, &["--corners", "corners.csv"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    std::fs::write(dir.join("real_pnp.yaml"), PNP_YAML).unwrap();
    let out = run_in(dir, &["-q", "experiment", "real_pnp.yaml", "--results", "results", "--no-report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let metrics = std::fs::read_to_string(dir.join("results/real_pnp/metrics.csv")).unwrap();
    assert_eq!(metrics.lines().filter(|l| l.contains(",pnp,")).count(), 8, "4 targets × 2 pnp entries:\n{metrics}");

    // The same run in the library, and the run of the rendered observation
    // mode on the same frames: the simulated experiment (its world's map, its
    // camera) over the same rows, with the detections the rendered observer makes.
    let real = vfmbench::config::load(&dir.join("real_pnp.yaml")).unwrap();
    let (data, info) = experiment_dataset(&real, &|| {}).unwrap();
    let rendered = vfmbench::config::load(&root().join("experiments/paper_rendered.yaml")).unwrap();
    let Source::Simulate(sim) = &rendered.source else { panic!("simulated") };
    let seeds = SeedTree::new(rendered.seed);
    let world = Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).unwrap();
    // The files give back the simulation's camera and map exactly (shortest
    // round-trip numbers), so the predictions can be equal, not just close.
    let scene = data.scene.as_ref().expect("geometry: gives the dataset a scene");
    assert_eq!(scene.camera, Camera::new(&sim.camera));
    assert_eq!(scene.map, MarkerMap::from_world(&world).unwrap());
    let observer = RenderedObserver::new(&world, &sim.camera);
    let mut obs = Vec::new();
    for fr in render_frames(&seeds, sim, FRAMES, 1, &|| {}).unwrap() {
        let dets = observer.observe(&fr.pose, &mut seeds.stream(&format!("render/{}/{}", fr.flight, fr.step)));
        if !dets.is_empty() {
            obs.push(dets);
        }
    }
    assert_eq!(data.observations.as_ref(), Some(&obs), "corners.csv holds the rendered observer's detections");
    let mut sim_data = data.clone();
    sim_data.scene = None;
    let mut sim_exp = real.clone();
    sim_exp.source = rendered.source.clone();
    sim_exp.geometry = None;
    let a = vfmbench::eval::run(&real, &data, info.clone(), &|_| {}).unwrap();
    let b = vfmbench::eval::run(&sim_exp, &sim_data, info, &|_| {}).unwrap();
    assert_eq!(a.predictions, b.predictions, "pnp predictions (holdout and context) equal the rendered observation mode's");
    for (ra, rb) in a.record.results.iter().zip(&b.record.results) {
        assert_eq!((&ra.model, &ra.target, ra.no_fix), (&rb.model, &rb.target, rb.no_fix));
        assert_eq!(ra.holdout, rb.holdout, "{} {}", ra.model, ra.target);
        assert_eq!(ra.cv.iter().map(|f| &f.metrics).collect::<Vec<_>>(), rb.cv.iter().map(|f| &f.metrics).collect::<Vec<_>>(), "{} {}", ra.model, ra.target);
    }
    // Not vacuous: the rows are estimates, not the fallback constant, and track
    // the truth (at 320 × 240 the rendered corners are good to a pixel or so:
    // paper_rendered's pnp x MAE is 0.38 m).
    let x = a.predictions.by_target.iter().find(|t| t.target == vfmbench::dataset::Target::X).unwrap();
    let (_, pred) = &x.models[0];
    let mae = pred.iter().zip(&x.truth).map(|(p, t)| (p - t).abs()).sum::<f64>() / pred.len() as f64;
    let no_fix = a.record.results.iter().find(|r| r.target == "x" && r.model == "pnp").and_then(|r| r.no_fix).unwrap();
    assert!(pred.len() >= 10 && no_fix < pred.len() / 2 && mae < 0.5, "x: {} test rows, MAE {mae} m, {no_fix} without a fix", pred.len());
}

#[test]
fn geometry_files_that_do_not_fit_are_refused_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    setup(dir);
    let out = features(dir, &["--corners", "corners.csv"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let corners = std::fs::read_to_string(dir.join("corners.csv")).unwrap();
    let cam = std::fs::read_to_string(dir.join("camera.yaml")).unwrap();
    let check = |what: &str, yaml: &str, want: &str| {
        std::fs::write(dir.join("real_pnp.yaml"), yaml).unwrap();
        let out = run_in(dir, &["-q", "experiment", "real_pnp.yaml", "--results", "results", "--no-report"]);
        assert_eq!(out.status.code(), Some(2), "{what}");
        let err = text(&out.stderr);
        assert!(err.contains(want), "{what}: want {want:?} in {err}");
        assert!(!dir.join("results").exists(), "{what}: nothing written");
    };
    // Without `geometry:` pnp still needs what is missing, and says so.
    check(
        "no geometry",
        &PNP_YAML.replace("geometry:\n  corners: corners.csv\n  camera: camera.yaml\n  map: map.yaml\n", ""),
        "add `geometry: {corners: …, camera: …, map: …}`",
    );
    // A line for a frame that is no row of the dataset.
    let first_row = corners.lines().nth(1).unwrap();
    let (f, rest) = first_row.split_once(',').unwrap();
    let (_, rest) = rest.split_once(',').unwrap();
    std::fs::write(dir.join("corners.csv"), format!("{corners}{f},99999,{rest}\n")).unwrap();
    check("extra row", PNP_YAML, &format!("corners.csv:{}: flight {f}, step 99999 is no row of the dataset", corners.lines().count() + 1));
    // A dataset row without corners (the first row's lines removed).
    let key = format!("{f},{},", first_row.split(',').nth(1).unwrap());
    let without: String = corners.lines().filter(|l| !l.starts_with(&key)).map(|l| format!("{l}\n")).collect();
    std::fs::write(dir.join("corners.csv"), without).unwrap();
    check("missing row", PNP_YAML, "no corners for 1 of the dataset's");
    std::fs::write(dir.join("corners.csv"), &corners).unwrap();
    // The mount: neither file states it, or both and differently.
    std::fs::write(dir.join("camera.yaml"), cam.lines().filter(|l| !l.starts_with("mount_pitch_deg")).map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    check("no mount", PNP_YAML, "no camera mount stated: set `geometry.mount_pitch_deg`");
    std::fs::write(dir.join("camera.yaml"), &cam).unwrap();
    check("two mounts", &PNP_YAML.replace("map: map.yaml\n", "map: map.yaml\n  mount_pitch_deg: -10\n"), "the mount is stated twice and differently");
    // Stated once, in the experiment, it is used.
    std::fs::write(dir.join("camera.yaml"), cam.lines().filter(|l| !l.starts_with("mount_pitch_deg")).map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    std::fs::write(dir.join("real_pnp.yaml"), PNP_YAML.replace("map: map.yaml\n", "map: map.yaml\n  mount_pitch_deg: 0\n")).unwrap();
    let out = run_in(dir, &["-q", "experiment", "real_pnp.yaml", "--results", "results", "--no-report"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}
