//! Real footage in, end to end: `render` → `camera` + `map` → poses from
//! truth.json → `features` gives the rows the rendered observation mode gives
//! for the same frames, and the CSV runs as a `dataset:` experiment; the
//! command's refusals (missing pose, bad files, wrong image size) exit 2 and
//! write nothing.

use std::path::Path;

use vfmbench::config::Source;
use vfmbench::dataset::Dataset;
use vfmbench::features::FeatureEncoder;
use vfmbench::generate::frames::render_frames;
use vfmbench::observe::RenderedObserver;
use vfmbench::rng::SeedTree;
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
