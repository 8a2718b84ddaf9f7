//! Acceptance tests of the image chain: the dictionary read back from flat
//! renders, the renderer + detector on default-flight frames (recall, wrong ids,
//! corner error), graceful degradation under noise and blur, no false detections
//! on marker-free frames, OpenCV-made fixture images (`tests/fixtures/aruco/`),
//! small markers found wherever they sit on the pixel grid (shifts, crops), and the
//! real photographs beside the repository (`../shared/real-photos/aruco/`, skipped
//! when absent; read in place, never copied into the project).
//!
//! Ignored by default (measurements, run in release with `-- --ignored --nocapture`):
//! `measure_default_flights` prints the full figures on ≥ 1,000 frames
//! (`VFM_FRAMES`, default 1,200); `cpu_time_per_frame` the CPU cost of each stage;
//! `dump_rendered_frames_for_opencv` writes frames for
//! `scripts/make_aruco_fixtures.py --compare`; `profile_stages` is a wall-clock aid.

use image::{GrayImage, Luma};
use rayon::prelude::*;

use super::detect::square_to_quad;
use super::score::Score;
use super::{Detector, DetectorParams, Dictionary};
use crate::observe::render::{RenderOptions, Renderer, SensorNoise};
use crate::observe::Detection;
use crate::rng::SeedTree;
use crate::sim::flight::simulate_flight;
use crate::sim::geometry::Pose;
use crate::sim::settings::{CameraConfig, FlightConfig, WorldConfig};
use crate::sim::{Camera, Warehouse};

/// The grey level (0 black … 1 white) of marker `code` at (`s`, `t`), in cells from
/// the black square's top-left corner; `None` outside the black square.
fn cell_value(dict: &Dictionary, code: u64, s: f64, t: f64) -> Option<f64> {
    let n = dict.marker_size as i64 + 2;
    let (cs, ct) = (s.floor() as i64, t.floor() as i64);
    if cs < 0 || ct < 0 || cs >= n || ct >= n {
        return None;
    }
    if cs == 0 || ct == 0 || cs == n - 1 || ct == n - 1 {
        return Some(0.0);
    }
    let m = dict.marker_size as i64;
    Some((code >> ((ct - 1) * m + cs - 1) & 1) as f64)
}

/// A marker drawn axis-aligned: `cell` px per cell, a white quiet zone of one cell,
/// turned anticlockwise `rot` times; the black square's top-left at (`off`, `off`)
/// in continuous coordinates (pixel p spans p − ½ … p + ½), with exact area coverage.
pub(super) fn flat_marker(dict: &Dictionary, id: usize, rot: usize, cell: f64, off: f64) -> GrayImage {
    let n = dict.marker_size + 2;
    let size = ((n as f64 + 2.0) * cell + 2.0 * off).ceil() as u32;
    let code = dict.code(id, rot).expect("known id");
    GrayImage::from_fn(size, size, |x, y| {
        let mut acc = 0.0;
        for j in 0..4 {
            for i in 0..4 {
                let u = x as f64 - 0.5 + (i as f64 + 0.5) / 4.0;
                let v = y as f64 - 0.5 + (j as f64 + 0.5) / 4.0;
                acc += cell_value(dict, code, (u - off) / cell, (v - off) / cell).unwrap_or(1.0);
            }
        }
        Luma([(25.0 + 205.0 * acc / 16.0).round() as u8])
    })
}

/// The inverse of a 3 × 3 matrix (row-major), by its adjugate.
fn inverse3(m: &[f64; 9]) -> [f64; 9] {
    let c = [
        m[4] * m[8] - m[5] * m[7],
        m[2] * m[7] - m[1] * m[8],
        m[1] * m[5] - m[2] * m[4],
        m[5] * m[6] - m[3] * m[8],
        m[0] * m[8] - m[2] * m[6],
        m[2] * m[3] - m[0] * m[5],
        m[3] * m[7] - m[4] * m[6],
        m[1] * m[6] - m[0] * m[7],
        m[0] * m[4] - m[1] * m[3],
    ];
    let det = m[0] * c[0] + m[1] * c[3] + m[2] * c[6];
    c.map(|v| v / det)
}

/// A marker seen in perspective, as a camera would: `quad` holds the black square's
/// outer corners (the printed top-left first, clockwise) in continuous coordinates,
/// with a one-cell white quiet zone, on a grey gradient; 4 × 4 samples per pixel.
fn quad_marker(dict: &Dictionary, id: usize, quad: &[[f64; 2]; 4], w: u32, h: u32) -> GrayImage {
    let n = (dict.marker_size + 2) as f64;
    let code = dict.code(id, 0).expect("known id");
    let m = inverse3(&square_to_quad(quad).expect("a convex quadrilateral"));
    GrayImage::from_fn(w, h, |x, y| {
        let mut acc = 0.0;
        for j in 0..4 {
            for i in 0..4 {
                let (px, py) = (x as f64 - 0.5 + (i as f64 + 0.5) / 4.0, y as f64 - 0.5 + (j as f64 + 0.5) / 4.0);
                let d = m[6] * px + m[7] * py + m[8];
                let (s, t) = (n * (m[0] * px + m[1] * py + m[2]) / d, n * (m[3] * px + m[4] * py + m[5]) / d);
                let quiet = (-1.0..n + 1.0).contains(&s) && (-1.0..n + 1.0).contains(&t);
                acc += cell_value(dict, code, s, t).unwrap_or(if quiet { 1.0 } else { 0.45 + 0.3 * px / w as f64 });
            }
        }
        Luma([(25.0 + 205.0 * acc / 16.0).round() as u8])
    })
}

#[test]
fn all_250_markers_at_four_rotations_decode_with_the_right_corner_first() {
    let dict = Dictionary::dict_6x6_250();
    let det = Detector::default();
    let bad: Vec<String> = (0..250 * 4)
        .into_par_iter()
        .filter_map(|k| {
            let (id, rot) = (k / 4, k % 4);
            let (cell, off) = (5.0, 6.3);
            let img = flat_marker(dict, id, rot, cell, off);
            let found = det.detect(&img);
            let side = 8.0 * cell;
            // The printed top-left corner, after turning the marker anticlockwise `rot`
            // times: TL → BL → BR → TR.
            let tl = match rot {
                0 => [off, off],
                1 => [off, off + side],
                2 => [off + side, off + side],
                _ => [off + side, off],
            };
            match found.as_slice() {
                [d] if d.id == id && (d.corners[0][0] - tl[0]).abs() < 1.5 && (d.corners[0][1] - tl[1]).abs() < 1.5 => None,
                other => Some(format!("id {id} rot {rot}: {other:?}")),
            }
        })
        .collect();
    assert!(bad.is_empty(), "{} failures, e.g. {:?}", bad.len(), &bad[..bad.len().min(3)]);
}

/// Shifting an image by 0–3 px, or cropping it around the marker, must not lose a
/// small marker (≈ 3 px per cell) that is found in the other positions, nor show a
/// wrong id: OpenCV's detector has this property. Ours lacked it while the
/// perspective removal used imageproc's homography, which is off by pixels for some
/// small quadrilaterals (see `detect::warp_marker`). Seeded cases: 2.75–3.4 px per
/// cell, any turn, mild perspective, anywhere in a 400 × 300 image.
#[test]
fn small_markers_are_found_wherever_they_sit_on_the_pixel_grid() {
    let dict = Dictionary::dict_6x6_250();
    let det = Detector::default();
    let cases: usize = std::env::var("VFM_SHIFT_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(48);
    let (w, h) = (400u32, 300u32);
    let outcome: Vec<Result<bool, String>> = (0..cases)
        .into_par_iter()
        .map(|k| {
            let mut rng = SeedTree::new(2024).stream(&format!("shift/{k}"));
            let mut u = |lo: f64, hi: f64| crate::rng::uniform(&mut rng, lo, hi);
            let id = (u(0.0, 250.0) as usize).min(249);
            let (side, turn) = (u(22.0, 27.0), u(0.0, std::f64::consts::TAU));
            let (cx, cy) = (u(40.0, w as f64 - 40.0), u(40.0, h as f64 - 40.0));
            let quad = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]].map(|[a, b]| {
                let (x, y) = ((a + u(-0.06, 0.06)) * side, (b + u(-0.06, 0.06)) * side);
                [cx + x * turn.cos() - y * turn.sin(), cy + x * turn.sin() + y * turn.cos()]
            });
            let img = quad_marker(dict, id, &quad, w, h);
            let mut variants = Vec::new();
            for dy in 0..4 {
                for dx in 0..4 {
                    variants.push((format!("shift ({dx}, {dy})"), image::imageops::crop_imm(&img, dx, dy, w - dx, h - dy).to_image()));
                }
            }
            let lo = quad.iter().fold([f64::INFINITY; 2], |a, c| [a[0].min(c[0]), a[1].min(c[1])]);
            let hi = quad.iter().fold([f64::NEG_INFINITY; 2], |a, c| [a[0].max(c[0]), a[1].max(c[1])]);
            for margin in [1.0, 2.0] {
                for off in 0..4 {
                    let x0 = ((lo[0] - margin * side).floor().max(0.0) as u32 + off).min(w - 1);
                    let y0 = ((lo[1] - margin * side).floor().max(0.0) as u32 + off).min(h - 1);
                    let x1 = ((hi[0] + margin * side).ceil() as u32).clamp(x0 + 1, w);
                    let y1 = ((hi[1] + margin * side).ceil() as u32).clamp(y0 + 1, h);
                    variants.push((format!("crop ×{margin} +{off}"), image::imageops::crop_imm(&img, x0, y0, x1 - x0, y1 - y0).to_image()));
                }
            }
            let mut found = Vec::new();
            for (name, v) in &variants {
                let d = det.detect(v);
                if let Some(bad) = d.iter().find(|d| d.id != id) {
                    return Err(format!("case {k} (id {id}, {quad:?}), {name}: wrong id {}", bad.id));
                }
                found.push((name.as_str(), !d.is_empty()));
            }
            let lost: Vec<&str> = found.iter().filter(|f| !f.1).map(|f| f.0).collect();
            match lost.len() {
                0 => Ok(true),
                n if n == found.len() => Ok(false),
                _ => Err(format!("case {k} (id {id}, {side:.1} px, {quad:?}): lost in {lost:?}")),
            }
        })
        .collect();
    let errors: Vec<&String> = outcome.iter().filter_map(|r| r.as_ref().err()).collect();
    assert!(errors.is_empty(), "{} of {cases} cases depend on the position: {errors:#?}", errors.len());
    let everywhere = outcome.iter().filter(|r| matches!(r, Ok(true))).count();
    assert!(everywhere * 10 >= cases * 9, "most ≈ 3 px/cell markers are found: {everywhere} of {cases}");
}

/// The real photographs in `../shared/real-photos/aruco/` (beside the repository;
/// see its SOURCES.md; never copied into it): the ids OpenCV finds, no marker in the
/// photos without DICT_6X6_250 markers, the same ids when a photo is shifted by
/// 0–3 px in x and y, and each marker still found in crops around it. Passes with a
/// note when the folder is missing.
#[test]
fn real_photos_give_opencvs_ids_wherever_they_sit_on_the_pixel_grid() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/real-photos/aruco");
    let Ok(manifest) = std::fs::read_to_string(root.join("manifest.json")) else {
        eprintln!("skipped: {} not found", root.display());
        return;
    };
    // OpenCV 5.1.0's ids (ArucoDetector, DICT_6X6_250, default parameters), by
    // scripts/aruco_shift_compare.py; the other photos hold no DICT_6X6_250 marker.
    let board: &[usize] = &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16];
    let opencv: &[(&str, &[usize])] = &[
        ("m_contrib_calib_img_00.jpg", board),
        ("m_contrib_calib_img_02.jpg", board),
        ("m_contrib_calib_img_03.jpg", board),
        ("m_opencv_choriginal.jpg", board),
        ("m_opencv_chocclusion_original.jpg", &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 15]),
        ("m_opencv_singlemarkersoriginal.jpg", &[23, 40, 62, 98, 124, 203]),
    ];
    let manifest: serde_json::Value = serde_json::from_str(&manifest).expect("manifest.json is JSON");
    let images = manifest["images"].as_array().expect("manifest.json lists images");
    let det = Detector::default();
    let mut checked = 0;
    for entry in images {
        let (file, kind) = (entry["file"].as_str().expect("file"), entry["kind"].as_str().expect("kind"));
        let want: Vec<usize> = match opencv.iter().find(|o| o.0 == file) {
            Some(o) => o.1.to_vec(),
            None => {
                assert_ne!(kind, "markers", "{file}: a photo with markers this test does not know");
                Vec::new()
            }
        };
        let gray = match image::open(root.join("images").join(file)).expect("a readable photo") {
            image::DynamicImage::ImageLuma8(g) => g,
            other => super::to_gray(&other.to_rgb8()),
        };
        let (w, h) = gray.dimensions();
        let found = det.detect(&gray);
        let ids: Vec<usize> = found.iter().map(|d| d.id).collect();
        assert_eq!(ids, want, "{file}: ids differ from OpenCV's");
        // Every shift of the photos with markers; two of the others (none of the 16 Mpx
        // one, to keep the test short); crops around each marker.
        let shifts: Vec<(u32, u32)> = match (want.is_empty(), w.max(h) <= 1280) {
            (false, _) => (0..16).map(|k| (k % 4, k / 4)).filter(|&s| s != (0, 0)).collect(),
            (true, true) => vec![(1, 1), (3, 2)],
            (true, false) => Vec::new(),
        };
        let mut variants: Vec<(String, u32, u32, u32, u32, Vec<usize>)> =
            shifts.into_iter().map(|(dx, dy)| (format!("shift ({dx}, {dy})"), dx, dy, w - dx, h - dy, want.clone())).collect();
        for d in &found {
            let lo = d.corners.iter().fold([f64::INFINITY; 2], |a, c| [a[0].min(c[0]), a[1].min(c[1])]);
            let hi = d.corners.iter().fold([f64::NEG_INFINITY; 2], |a, c| [a[0].max(c[0]), a[1].max(c[1])]);
            let side = (hi[0] - lo[0]).max(hi[1] - lo[1]);
            for margin in [1.0, 2.0] {
                let x0 = (lo[0] - margin * side).max(0.0) as u32;
                let y0 = (lo[1] - margin * side).max(0.0) as u32;
                let x1 = ((hi[0] + margin * side).ceil() as u32).min(w);
                let y1 = ((hi[1] + margin * side).ceil() as u32).min(h);
                variants.push((format!("crop around id {} ×{margin}", d.id), x0, y0, x1 - x0, y1 - y0, vec![d.id]));
            }
        }
        let bad: Vec<String> = variants
            .par_iter()
            .filter_map(|(name, x, y, cw, ch, need)| {
                let ids: Vec<usize> = det.detect(&image::imageops::crop_imm(&gray, *x, *y, *cw, *ch).to_image()).iter().map(|d| d.id).collect();
                let ok = if name.starts_with("shift") { &ids == need } else { ids.contains(&need[0]) };
                (!ok).then(|| format!("{name}: {ids:?}"))
            })
            .collect();
        assert!(bad.is_empty(), "{file}: {bad:?}");
        checked += 1;
    }
    assert!(checked >= 16, "{checked} photos");
}

struct Sample {
    renderer: Renderer,
    poses: Vec<Pose>,
}

/// Frames of the default flights (default world and camera, seed `seed`): every
/// `stride`-th frame of flights 0.., keeping those with ≥ 1 marker in the truth (or
/// none, if `empty`), until `n` frames.
fn sample_frames(seed: u64, n: usize, stride: usize, empty: bool, opts: RenderOptions) -> Sample {
    sample_frames_with(&crate::sim::settings::fixtures::world(), &crate::sim::settings::fixtures::camera(), seed, n, stride, empty, opts)
}

/// [`sample_frames`] in a given world and camera.
fn sample_frames_with(world: &WorldConfig, camera: &CameraConfig, seed: u64, n: usize, stride: usize, empty: bool, opts: RenderOptions) -> Sample {
    let seeds = SeedTree::new(seed);
    let world = Warehouse::build(world, &mut seeds.stream("sim/world")).expect("default world");
    let camera = Camera::new(camera);
    let renderer = Renderer::new(&world, &camera, opts);
    let fc = FlightConfig::default();
    let mut poses = Vec::new();
    for i in 0..fc.count {
        let flight = simulate_flight(&world, &fc, &mut seeds.stream(&format!("sim/flight/{i}")), i).expect("default flight");
        for fr in flight.frames.iter().step_by(stride) {
            if renderer.truth(&fr.pose).is_empty() == empty {
                poses.push(fr.pose);
            }
        }
        if poses.len() >= n {
            break;
        }
    }
    poses.truncate(n);
    Sample { renderer, poses }
}

fn score(sample: &Sample, det: &Detector, noise_seed: u64) -> Score {
    let seeds = SeedTree::new(noise_seed);
    let r = &sample.renderer;
    let per: Vec<(Vec<Detection>, Vec<Detection>, Vec<Detection>)> = sample
        .poses
        .par_iter()
        .enumerate()
        .map(|(i, pose)| {
            let (img, truth) = r.render_gray(pose, &mut seeds.stream(&format!("render/{i}")));
            (truth, r.projected(pose), det.detect(&img))
        })
        .collect();
    let mut s = Score::default();
    let size = (r.camera.width_px, r.camera.height_px);
    for (t, p, d) in &per {
        s.add(t, p, d, det.params.min_distance_to_border as f64, size);
    }
    s
}

#[test]
fn default_flight_frames_recall_wrong_ids_and_corner_error() {
    let sample = sample_frames(7, 32, 97, false, RenderOptions::default());
    assert_eq!(sample.poses.len(), 32);
    let s = score(&sample, &Detector::new(DetectorParams::refined()), 0);
    let (n, _, recall) = s.recall_from(20.0);
    assert!(n >= 20, "the sample has enough large markers: {}", s.report());
    assert!(recall >= 0.99, "{}", s.report());
    assert_eq!(s.wrong, 0, "{}", s.report());
    assert!(s.mean_corner_err() <= 0.5, "{}", s.report());
    // Without refinement (OpenCV's default) the same markers are found, with corners
    // on the outermost dark pixels.
    let raw = score(&sample, &Detector::default(), 0);
    assert_eq!(raw.recall_from(20.0).1, s.recall_from(20.0).1, "{}", raw.report());
    assert_eq!(raw.wrong, 0);
}

#[test]
fn noise_and_blur_degrade_recall_smoothly_without_wrong_ids() {
    let base = sample_frames(11, 16, 131, false, RenderOptions::default());
    let det = Detector::new(DetectorParams::refined());
    let mut figures = Vec::new();
    for (blur, noise) in [(0.0, 0.0), (0.5, 2.0), (1.0, 5.0), (1.5, 10.0), (2.5, 20.0)] {
        let opts = RenderOptions { sensor: SensorNoise { blur_sigma_px: blur, noise_sigma: noise }, ..RenderOptions::default() };
        let sample =
            Sample { renderer: Renderer::new(&world_default(11), &Camera::new(&crate::sim::settings::fixtures::camera()), opts), poses: base.poses.clone() };
        let s = score(&sample, &det, 5);
        assert_eq!(s.wrong, 0, "blur {blur} noise {noise}: {}", s.report());
        figures.push((blur, noise, s.recall_from(0.0).2, s.recall_from(20.0).2));
    }
    // Recall falls, level by level, without jumps back up (5 % slack for a small sample).
    for w in figures.windows(2) {
        assert!(w[1].2 <= w[0].2 + 0.05 && w[1].3 <= w[0].3 + 0.05, "{figures:?}");
    }
    assert!(figures[1].3 >= 0.9, "slight blur and noise keep the large markers: {figures:?}");
    assert!(figures[4].2 < figures[0].2, "heavy blur and noise cost recall: {figures:?}");
}

fn world_default(seed: u64) -> Warehouse {
    Warehouse::build(&crate::sim::settings::fixtures::world(), &mut SeedTree::new(seed).stream("sim/world")).expect("default world")
}

#[test]
fn frames_without_markers_give_no_detection() {
    let sample = sample_frames(3, 24, 53, true, RenderOptions::default());
    assert_eq!(sample.poses.len(), 24);
    let det = Detector::new(DetectorParams::refined());
    let noisy = Renderer::new(
        &world_default(3),
        &sample.renderer.camera,
        RenderOptions { sensor: SensorNoise { blur_sigma_px: 0.8, noise_sigma: 6.0 }, ..RenderOptions::default() },
    );
    let seeds = SeedTree::new(1);
    let false_hits: Vec<(usize, Vec<Detection>)> = sample
        .poses
        .par_iter()
        .enumerate()
        .flat_map(|(i, pose)| {
            let (clean, _) = sample.renderer.render_gray(pose, &mut seeds.stream("x"));
            let (grainy, _) = noisy.render_gray(pose, &mut seeds.stream(&format!("n/{i}")));
            [det.detect(&clean), det.detect(&grainy)].into_iter().filter(|d| !d.is_empty()).map(move |d| (i, d)).collect::<Vec<_>>()
        })
        .collect();
    assert!(false_hits.is_empty(), "{false_hits:?}");
    // A close look at a shelf of labelled boxes, no marker in view.
    let w = world_default(3);
    let r = &w.racks[2];
    let face = r.face_base() + r.normal() * 0.9 + nalgebra::Vector3::z() * 0.35 - r.right() * 0.4;
    let yaw = (-r.normal().y).atan2(-r.normal().x);
    let pose = Pose::level(face, yaw);
    assert!(sample.renderer.truth(&pose).is_empty());
    let (img, _) = sample.renderer.render_gray(&pose, &mut seeds.stream("y"));
    assert!(det.detect(&img).is_empty());
}

/// Truth of one fixture image, as `scripts/make_aruco_fixtures.py` writes it.
#[derive(serde::Deserialize)]
struct Fixture {
    image: String,
    markers: Vec<FixtureMarker>,
    opencv: OpenCvResult,
}

#[derive(serde::Deserialize)]
struct FixtureMarker {
    id: usize,
    corners: [[f64; 2]; 4],
}

#[derive(serde::Deserialize)]
struct OpenCvResult {
    /// Ids OpenCV's detector found at their true place.
    found: Vec<usize>,
}

#[test]
fn opencv_made_fixtures_our_recall_is_at_least_opencvs_and_no_id_is_wrong() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/aruco");
    let mut files: Vec<_> =
        std::fs::read_dir(&dir).expect("fixture dir").filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "json")).collect();
    files.sort();
    assert!(files.len() >= 4, "fixtures present: {files:?}");
    let det = Detector::new(DetectorParams::refined());
    let (mut ours, mut theirs, mut total) = (0, 0, 0);
    for f in &files {
        let fx: Fixture = serde_json::from_str(&std::fs::read_to_string(f).expect("read fixture")).expect("fixture JSON");
        let img = image::open(dir.join(&fx.image)).expect("fixture image").to_luma8();
        let dets = det.detect(&img);
        let truth: Vec<Detection> = fx.markers.iter().map(|m| Detection { id: m.id, corners: m.corners }).collect();
        let mut s = Score::default();
        s.add(&truth, &truth, &dets, 0.0, img.dimensions());
        let found = s.recall_from(0.0).1;
        assert_eq!(s.wrong, 0, "{}: {dets:?}", fx.image);
        assert!(found >= fx.opencv.found.len(), "{}: ours {found}, OpenCV {}: {dets:?}", fx.image, fx.opencv.found.len());
        eprintln!("{}: {} markers, ours {found}, OpenCV {}", fx.image, truth.len(), fx.opencv.found.len());
        ours += found;
        theirs += fx.opencv.found.len();
        total += truth.len();
    }
    eprintln!("fixtures: ours {ours}/{total}, OpenCV {theirs}/{total}");
}

#[test]
#[ignore = "measurement on 1,000+ frames; run with --ignored --nocapture"]
fn measure_default_camera() {
    // The experiments' default world and camera (320×240, 82°), not the pinned
    // 640×480 test camera: what `camera.observation: rendered` meets.
    let n: usize = std::env::var("VFM_FRAMES").ok().and_then(|s| s.parse().ok()).unwrap_or(1200);
    let sample = sample_frames_with(&WorldConfig::default(), &CameraConfig::default(), 2023, n, 7, false, RenderOptions::default());
    for (name, params) in [("refined (EdgeLines)", DetectorParams::refined()), ("OpenCV default (no refinement)", DetectorParams::default())] {
        let s = score(&sample, &Detector::new(params), 0);
        eprintln!("== {name}, {} frames of the default flights at the default camera\n{}", sample.poses.len(), s.report());
    }
}

#[test]
#[ignore = "measurement on 1,000+ frames; run with --ignored --nocapture"]
fn measure_default_flights() {
    let n: usize = std::env::var("VFM_FRAMES").ok().and_then(|s| s.parse().ok()).unwrap_or(1200);
    let sample = sample_frames(2023, n, 7, false, RenderOptions::default());
    for (name, params) in [("refined (EdgeLines)", DetectorParams::refined()), ("OpenCV default (no refinement)", DetectorParams::default())] {
        let s = score(&sample, &Detector::new(params), 0);
        eprintln!("== {name}, {} frames of the default flights (seed 2023, every 7th frame with a marker)\n{}", sample.poses.len(), s.report());
    }
    for (blur, noise) in [(0.7, 3.0), (1.2, 8.0), (2.0, 16.0)] {
        let opts = RenderOptions { sensor: SensorNoise { blur_sigma_px: blur, noise_sigma: noise }, ..RenderOptions::default() };
        let noisy = Sample { renderer: Renderer::new(&world_default(2023), &sample.renderer.camera, opts), poses: sample.poses.clone() };
        let s = score(&noisy, &Detector::new(DetectorParams::refined()), 9);
        eprintln!("== blur {blur} px, noise {noise} grey levels\n{}", s.report());
    }
}

#[test]
#[ignore = "profiling aid"]
fn profile_stages() {
    use std::time::Instant;
    let sample = sample_frames(2023, 16, 23, false, RenderOptions::default());
    let r = &sample.renderer;
    let imgs: Vec<GrayImage> = sample.poses.iter().map(|p| r.render_gray(p, &mut SeedTree::new(0).stream("n")).0).collect();
    let t = Instant::now();
    for p in &sample.poses {
        let _ = r.render_gray(p, &mut SeedTree::new(0).stream("n"));
    }
    eprintln!("render {:?}/frame", t.elapsed() / 16);
    let t = Instant::now();
    for p in &sample.poses {
        let _ = r.truth(p);
    }
    eprintln!("truth {:?}/frame", t.elapsed() / 16);
    let d = Detector::new(DetectorParams::refined());
    let t = Instant::now();
    let mut bins = Vec::new();
    for img in &imgs {
        for w in [3, 13, 23] {
            bins.push(super::detect::threshold_inv(img, w, 7.0));
        }
    }
    eprintln!("threshold x3 {:?}/frame", t.elapsed() / 16);
    let t = Instant::now();
    let mut n = 0;
    for b in &bins {
        n += imageproc::contours::find_contours::<i32>(b).len();
    }
    eprintln!("imageproc find_contours x3 {:?}/frame ({} contours/frame)", t.elapsed() / 16, n / 16);
    let t = Instant::now();
    let mut m = 0;
    for b in &bins {
        super::contours::Labels::from_image(b).trace(|_| m += 1);
    }
    assert_eq!(m, n);
    eprintln!("contours::Labels (from the 0/255 image) x3 {:?}/frame", t.elapsed() / 16);
    let t = Instant::now();
    for img in &imgs {
        let _ = d.detect(img);
    }
    eprintln!("detect {:?}/frame", t.elapsed() / 16);
}

/// Writes rendered default-flight frames with their truth and our detections to
/// `$VFM_DUMP_DIR`, for `scripts/make_aruco_fixtures.py --compare DIR` to run
/// OpenCV on the same pixels. Test-only I/O.
#[test]
#[ignore = "writes files; run with VFM_DUMP_DIR=... --ignored"]
fn dump_rendered_frames_for_opencv() {
    let Ok(dir) = std::env::var("VFM_DUMP_DIR") else { return };
    let n: usize = std::env::var("VFM_FRAMES").ok().and_then(|s| s.parse().ok()).unwrap_or(300);
    let env = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    std::fs::create_dir_all(&dir).expect("dump dir");
    let sensor = SensorNoise { blur_sigma_px: env("VFM_BLUR"), noise_sigma: env("VFM_NOISE") };
    let sample = sample_frames(2023, n, 7, false, RenderOptions { sensor, ..RenderOptions::default() });
    let det = Detector::new(DetectorParams::refined());
    let r = &sample.renderer;
    sample.poses.par_iter().enumerate().for_each(|(i, pose)| {
        let (img, truth) = r.render_gray(pose, &mut SeedTree::new(9).stream(&format!("render/{i}")));
        let ours = det.detect(&img);
        let js = |v: &[Detection]| v.iter().map(|d| serde_json::json!({"id": d.id, "corners": d.corners})).collect::<Vec<_>>();
        let meta = serde_json::json!({"image": format!("frame_{i:05}.png"), "markers": js(&truth), "projected": js(&r.projected(pose)), "ours": js(&ours)});
        img.save(format!("{dir}/frame_{i:05}.png")).expect("write png");
        std::fs::write(format!("{dir}/frame_{i:05}.json"), meta.to_string()).expect("write json");
    });
}

/// CPU time per frame of each stage on one thread (Linux: this thread's
/// `/proc/thread-self/schedstat`), immune to other processes sharing the cores:
/// `cargo test --release --lib cpu_time_per_frame -- --ignored --nocapture`.
#[test]
#[ignore = "measurement; run in release with --ignored --nocapture"]
fn cpu_time_per_frame() {
    fn cpu_ns() -> u64 {
        std::fs::read_to_string("/proc/thread-self/schedstat").ok().and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok())).unwrap_or(0)
    }
    let n = 200;
    let sample = sample_frames(2023, n, 23, false, RenderOptions::default());
    let r = &sample.renderer;
    let det = Detector::new(DetectorParams::refined());
    let t0 = cpu_ns();
    let imgs: Vec<GrayImage> = sample.poses.iter().map(|p| r.render_gray(p, &mut SeedTree::new(0).stream("n")).0).collect();
    let t1 = cpu_ns();
    let found: usize = imgs.iter().map(|img| det.detect(img).len()).sum();
    let t2 = cpu_ns();
    let raw: usize = imgs.iter().map(|img| Detector::default().detect(img).len()).sum();
    let t3 = cpu_ns();
    let ms = |a: u64, b: u64| (b - a) as f64 / 1e6 / n as f64;
    eprintln!(
        "{n} frames 640x480, one thread: render {:.2} ms, detect (EdgeLines) {:.2} ms, detect (no refinement) {:.2} ms CPU per frame; render+detect {:.2} ms → {:.0} frames/s per core ({found} / {raw} markers)",
        ms(t0, t1),
        ms(t1, t2),
        ms(t2, t3),
        ms(t0, t2),
        1000.0 / ms(t0, t2)
    );
}
