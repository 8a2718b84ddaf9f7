//! Parity of `vfmbench::pose` with OpenCV 5.1's `solvePnP` on the committed
//! fixture (tests/fixtures/pnp): 28 frames of the simulated flights — 17 with
//! one marker, 11 with two or three; all but one of each kind with the
//! default 1 px corner noise — and OpenCV's solutions in opencv.json, made by
//! scripts/pnp_fixture.py from corners.csv (written by
//! `cargo run --example pnp_corners`).
//!
//! Checked, with the tolerances and why:
//! - IPPE, unrefined (one marker): our two solutions are OpenCV's
//!   `SOLVEPNP_IPPE_SQUARE` pair in the marker frame, and the better one is
//!   the same. The same closed form on the same numbers: 1e-7 (rotation
//!   Frobenius distance + translation m), see [`IPPE_TOL`].
//! - IPPE + LM (one marker) against OpenCV's `solvePnPRefineLM` from the
//!   better-refined IPPE solution, and the joint LM (every case) against
//!   `SOLVEPNP_ITERATIVE`: both minimise the same sum of squared pixel
//!   residuals but stop by different rules, and with markers a few pixels
//!   wide the minimum is a long flat valley (depth against tilt), so OpenCV
//!   stops up to 3e-8 px RMS above the minimum and up to 0.3 mm / 1.4e-4 rad
//!   along the valley from it. So: our RMS is never above OpenCV's (beyond
//!   1e-9 px of rounding); where the two RMS agree to 1e-6 px (the same
//!   minimum) the poses reproject the corners within 1e-3 px of each other,
//!   the camera centres agree to 5 mm and the rotations to 1e-3 rad (the
//!   fixture shows ≤ 4.2e-4 px, 0.3 mm, 1.4e-4 rad); with noise-free corners
//!   IPPE + LM agrees to 1e-9. Only `SOLVEPNP_ITERATIVE` on a single marker
//!   (its homography start) may end in a worse minimum (8 of 17 cases here,
//!   up to 0.7 px RMS worse): IPPE + LM and the multi-marker solve must find
//!   OpenCV's minimum.

use nalgebra::Vector3;

use vfmbench::config::CameraConfig;
use vfmbench::observe::Detection;
use vfmbench::pose::{self, ippe, MarkerMap};
use vfmbench::sim::geometry::{Pt3, Rot3};
use vfmbench::sim::Camera;

use crate::util::fixture;

struct Case {
    k: [f64; 4],
    dets: Vec<Detection>,
    map: MarkerMap,
}

/// The cases of corners.csv, by case number.
fn cases() -> Vec<Case> {
    let text = std::fs::read_to_string(fixture("pnp/corners.csv")).expect("tests/fixtures/pnp/corners.csv");
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        rows.push(line.split(',').map(|f| f.parse::<f64>().unwrap_or_else(|e| panic!("corners.csv:{}: {f}: {e}", n + 1))).collect());
    }
    let mut out: Vec<Case> = Vec::new();
    for r in rows {
        assert_eq!(r.len(), 12);
        let (case, id, corner) = (r[0] as usize, r[1] as usize, r[2] as usize);
        if case == out.len() {
            out.push(Case { k: [r[8], r[9], r[10], r[11]], dets: Vec::new(), map: MarkerMap::new() });
        }
        let c = &mut out[case];
        if corner == 0 {
            c.dets.push(Detection { id, corners: [[0.0; 2]; 4] });
        }
        let d = c.dets.last_mut().expect("corner 0 first");
        d.corners[corner] = [r[6], r[7]];
        // The world corners, collected per marker; inserted with the last one.
        WORLD.with(|w| w.borrow_mut()[corner] = Pt3::new(r[3], r[4], r[5]));
        if corner == 3 {
            c.map.insert(id, WORLD.with(|w| *w.borrow())).expect("a valid marker");
        }
    }
    out
}

thread_local! {
    static WORLD: std::cell::RefCell<[Pt3; 4]> = const { std::cell::RefCell::new([Pt3::new(0.0, 0.0, 0.0); 4]) };
}

fn camera(k: [f64; 4]) -> Camera {
    let mut cam = Camera::new(&CameraConfig::default());
    [cam.fx, cam.fy, cam.cx, cam.cy] = k;
    cam
}

fn reference() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture("pnp/opencv.json")).expect("tests/fixtures/pnp/opencv.json")).expect("valid JSON")
}

fn vec3(v: &serde_json::Value) -> Vector3<f64> {
    let a: Vec<f64> = v.as_array().expect("an array").iter().map(|x| x.as_f64().expect("a number")).collect();
    Vector3::new(a[0], a[1], a[2])
}

/// OpenCV's (rvec, tvec) as a rotation and translation.
fn cv_pose(p: &serde_json::Value) -> (Rot3, Vector3<f64>) {
    (Rot3::new(vec3(&p["rvec"])), vec3(&p["tvec"]))
}

/// Frobenius distance of two rotations (≈ the angle between them, rad, when small).
fn rot_dist(a: &Rot3, b: &Rot3) -> f64 {
    (a.matrix() - b.matrix()).norm()
}

/// IPPE's third rotation row is √(1 − σ²) of the in-plane block; near a
/// fronto-parallel view that is the root of a difference near zero, so the
/// 1e-16 rounding of two differently ordered computations becomes up to
/// √1e-16 = 1e-8 (case 13 of the fixture shows 1.0e-8; the rest ≤ 1e-9).
const IPPE_TOL: f64 = 1e-7;

#[test]
fn ippe_matches_opencv_ippe_square() {
    let refs = reference();
    let cases = cases();
    let mut checked = 0;
    for (n, case) in cases.iter().enumerate() {
        let r = &refs["cases"][n];
        assert_eq!(r["case"].as_u64(), Some(n as u64));
        let Some(cv) = r["ippe_square"].as_array() else {
            assert!(case.dets.len() > 1, "case {n}: one marker but no IPPE reference");
            continue;
        };
        let cam = camera(case.k);
        let k = pose::Intrinsics { fx: cam.fx, fy: cam.fy, cx: cam.cx, cy: cam.cy };
        let det = &case.dets[0];
        let m = case.map.get(det.id).expect("mapped");
        // Our plane frame is OpenCV's canonical square.
        let h = (m.corners[1] - m.corners[0]).norm() / 2.0;
        for (p, q) in m.plane.iter().zip([[-h, h], [h, h], [h, -h], [-h, -h]]) {
            assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12, "case {n}: {p:?} vs {q:?}");
        }
        let ours = ippe::solve(&m.plane, &det.corners.map(|p| k.normalise(p))).expect("IPPE solves");
        let reproj = |s: &ippe::PlanePose| {
            let e: f64 = m
                .plane
                .iter()
                .zip(&det.corners)
                .map(|(o, px)| {
                    let q = s.rot * Vector3::new(o[0], o[1], 0.0) + s.t;
                    (k.fx * q.x / q.z + k.cx - px[0]).powi(2) + (k.fy * q.y / q.z + k.cy - px[1]).powi(2)
                })
                .sum();
            (e / 4.0).sqrt()
        };
        for (j, c) in cv.iter().enumerate() {
            let (rot, t) = cv_pose(c);
            let (d, s) = ours.iter().map(|s| (rot_dist(&s.rot, &rot) + (s.t - t).norm(), s)).min_by(|a, b| a.0.total_cmp(&b.0)).expect("two");
            assert!(d < IPPE_TOL, "case {n}, OpenCV solution {j}: nearest of ours is {d:e} away");
            let e = c["rms_px"].as_f64().expect("rms");
            // OpenCV's RMS is per coordinate, ours per corner distance: × √2.
            assert!((reproj(s) - e * std::f64::consts::SQRT_2).abs() < IPPE_TOL, "case {n}: rms {} vs OpenCV {e}", reproj(s));
        }
        // The same one is better.
        let (rot0, t0) = cv_pose(&cv[0]);
        let best = if reproj(&ours[0]) <= reproj(&ours[1]) { &ours[0] } else { &ours[1] };
        assert!(rot_dist(&best.rot, &rot0) + (best.t - t0).norm() < IPPE_TOL, "case {n}: a different first solution");
        checked += 1;
    }
    assert_eq!(checked, 17, "single-marker cases");
}

/// Our estimate against an OpenCV pose of the same case: (rotation distance
/// rad, camera-centre distance m, largest reprojected-pixel difference over
/// the case's corners px, our RMS − OpenCV's RMS px).
fn compare(case: &Case, est: &pose::PoseEstimate, cv: &serde_json::Value) -> (f64, f64, f64, f64) {
    let (rot, t) = cv_pose(cv);
    let k = case.k;
    let px = |r: &Rot3, t: &Vector3<f64>, w: &Pt3| {
        let q = r * w.coords + t;
        [k[0] * q.x / q.z + k[2], k[1] * q.y / q.z + k[3]]
    };
    let mut dpx: f64 = 0.0;
    for d in &case.dets {
        for w in &case.map.get(d.id).expect("mapped").corners {
            let (a, b) = (px(&est.camera.rot, &est.camera.t, w), px(&rot, &t, w));
            dpx = dpx.max((a[0] - b[0]).hypot(a[1] - b[1]));
        }
    }
    let centre = -(rot.inverse() * t);
    let dc = (Vector3::new(est.x_m, est.y_m, est.z_m) - centre).norm();
    (rot_dist(&est.camera.rot, &rot), dc, dpx, est.rms_px - cv["rms_px"].as_f64().expect("rms"))
}

/// Reprojection RMS by which OpenCV's pose may beat ours (rounding).
const COST_SLACK_PX: f64 = 1e-9;
/// Two poses whose RMS differ by less than this sit in the same minimum.
const SAME_MIN_PX: f64 = 1e-6;
/// Bounds for poses in the same minimum (see the header: the valley is flat).
const SAME_PX: f64 = 1e-3;
const SAME_CENTRE_M: f64 = 5e-3;
const SAME_ROT_RAD: f64 = 1e-3;

#[test]
fn estimate_matches_opencv_refined_ippe_and_iterative() {
    let refs = reference();
    let (mut single, mut multi, mut iterative_elsewhere) = (0, 0, 0);
    for (n, case) in cases().iter().enumerate() {
        let r = &refs["cases"][n];
        let est = pose::try_estimate(&case.dets, &case.map, &camera(case.k)).unwrap_or_else(|e| panic!("case {n}: {e}"));
        assert_eq!(est.markers_used, case.dets.len());
        let exact = est.rms_px < 1e-9;
        let mut methods = vec!["iterative"];
        if case.dets.len() == 1 {
            methods.push("ippe_refined");
            single += 1;
        } else {
            multi += 1;
        }
        for what in methods {
            let (dr, dc, dpx, de) = compare(case, &est, &r[what]);
            println!(
                "case {n:2} {what:12} markers {}: Δrotation {dr:.1e} rad, Δcentre {dc:.1e} m, Δpixels {dpx:.1e}, rms {:.4} px (ours − OpenCV {de:+.1e})",
                est.markers_used, est.rms_px
            );
            // We never end in a worse minimum than OpenCV.
            assert!(de <= COST_SLACK_PX, "case {n}, {what}: our rms {} is above OpenCV's by {de:e} px", est.rms_px);
            if de.abs() < SAME_MIN_PX {
                assert!(
                    dpx < SAME_PX && dc < SAME_CENTRE_M && dr < SAME_ROT_RAD,
                    "case {n}, {what}: same minimum, but Δpixels {dpx:e}, Δcentre {dc:e} m, Δrotation {dr:e}"
                );
            } else {
                // Only OpenCV's ITERATIVE on one marker (its homography start)
                // ends in a worse minimum; IPPE + LM and the multi-marker solve
                // must find OpenCV's.
                assert!(what == "iterative" && case.dets.len() == 1, "case {n}, {what}: a different minimum ({de:e} px)");
                iterative_elsewhere += 1;
            }
            if exact && what == "ippe_refined" {
                assert!(dc < 1e-9 && dr < 1e-9, "case {n}: exact corners, {dc:e} m, {dr:e} rad");
            }
        }
    }
    assert_eq!((single, multi), (17, 11));
    println!("OpenCV's ITERATIVE ended in a worse minimum than ours in {iterative_elsewhere} of the 17 single-marker cases");
}
