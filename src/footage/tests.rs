//! The per-image step on rendered frames: a lens-distorted render gives back
//! the pinhole corners, unknown ids are dropped and counted, a wrong image size
//! is refused, and frames without a mapped marker leave the dataset.

use image::{GrayImage, Luma};

use super::*;
use crate::observe::aruco::{CornerRefinement, DetectorParams};
use crate::observe::render::{RenderOptions, Renderer};
use crate::observe::test_scene::{facing_pose, world};
use crate::rng::SeedTree;
use crate::sim::settings::CameraConfig;
use crate::sim::Camera;

fn pinhole(cam: &Camera) -> CameraFile {
    CameraFile { width_px: cam.width_px, height_px: cam.height_px, fx: cam.fx, fy: cam.fy, cx: cam.cx, cy: cam.cy, dist: [0.0; 5], mount_pitch_deg: None }
}

/// Supersampling of the synthetic lens image: `SS` × `SS` samples per pixel.
const SS: u32 = 4;

/// The view through `lens` (a `w` × `h` camera): each pixel is the mean of
/// `SS` × `SS` samples, each taken from `fine` (the pinhole render at `SS`
/// times the resolution) at the sample's undistorted position, bilinearly
/// (nearest-neighbour would quantise every shift to 1/(2·SS) px).
fn distort_image(fine: &GrayImage, lens: &CameraFile) -> GrayImage {
    let (fw, fh) = fine.dimensions();
    let s = SS as f64;
    GrayImage::from_fn(lens.width_px, lens.height_px, |u, v| {
        let mut sum = 0.0;
        for j in 0..SS {
            for i in 0..SS {
                let (du, dv) = ((i as f64 + 0.5) / s - 0.5, (j as f64 + 0.5) / s - 0.5);
                let [x, y] = lens.undistort(u as f64 + du, v as f64 + dv).expect("inside the image the lens is invertible");
                // Pixel centres: x in the coarse image ↔ s·x + (s − 1)/2 in the fine one.
                let (fx, fy) = ((s * x + (s - 1.0) / 2.0).clamp(0.0, fw as f64 - 1.0), (s * y + (s - 1.0) / 2.0).clamp(0.0, fh as f64 - 1.0));
                let (x0, y0) = (fx.floor() as u32, fy.floor() as u32);
                let (x1, y1) = ((x0 + 1).min(fw - 1), (y0 + 1).min(fh - 1));
                let (ax, ay) = (fx - x0 as f64, fy - y0 as f64);
                let g = |x, y| fine.get_pixel(x, y).0[0] as f64;
                sum += (g(x0, y0) * (1.0 - ax) + g(x1, y0) * ax) * (1.0 - ay) + (g(x0, y1) * (1.0 - ax) + g(x1, y1) * ax) * ay;
            }
        }
        Luma([(sum / (s * s)).round().clamp(0.0, 255.0) as u8])
    })
}

fn max_corner_gap(a: &Detection, b: &Detection) -> f64 {
    a.corners.iter().zip(&b.corners).map(|(p, q)| (p[0] - q[0]).abs().max((p[1] - q[1]).abs())).fold(0.0, f64::max)
}

/// Marker 22 seen from `dist` m, the drone turned `turn_deg` so the marker sits
/// off-centre, through a barrel lens: how far the lens moved the detected
/// corners, and how far the undistorted corners are from the detection in the
/// same (supersampled) image through a pinhole and from the exact corners (px,
/// the worst coordinate of the four corners).
fn lens_scene(dist: f64, turn_deg: f64) -> (f64, f64, f64) {
    let w = world();
    let cfg = crate::sim::settings::fixtures::camera();
    let cam = Camera::new(&cfg);
    let map = MarkerMap::from_world(&w).unwrap();
    let det = Detector::new(DetectorParams { corner_refinement: CornerRefinement::EdgeLines, ..DetectorParams::default() });
    let mut pose = facing_pose(&w, 22, dist);
    pose.yaw_rad += turn_deg.to_radians();
    let truth = Renderer::new(&w, &cam, RenderOptions::default()).truth(&pose);
    let fine_cam = Camera::new(&CameraConfig { resolution_px: [640 * SS, 480 * SS], ..cfg });
    let (fine, _) = Renderer::new(&w, &fine_cam, RenderOptions::default()).render_gray(&pose, &mut SeedTree::new(0).stream("t"));
    let lens = CameraFile { dist: [-0.25, 0.07, 0.001, -0.0015, -0.01], ..pinhole(&cam) };
    let bent = distort_image(&fine, &lens);
    let straight = observe_image(&distort_image(&fine, &pinhole(&cam)), &det, &pinhole(&cam), &map).unwrap().dets;
    let raw = det.detect(&bent);
    let fixed = observe_image(&bent, &det, &lens, &map).unwrap().dets;
    let find = |v: &[Detection]| v.iter().find(|d| d.id == 22).cloned().expect("marker 22 detected");
    let (s, r, f, t) = (find(&straight), find(&raw), find(&fixed), find(&truth));
    (max_corner_gap(&r, &s), max_corner_gap(&f, &s), max_corner_gap(&f, &t))
}

#[test]
fn a_distorted_render_gives_back_the_pinhole_corners() {
    // A marker of ~30 px, 15° off the axis: the lens moves its corners by
    // more than 3 px; undistorted, they are within 0.1 px of the pinhole's.
    let (moved, vs_pinhole, vs_exact) = lens_scene(3.0, 15.0);
    eprintln!("3 m, 15°: lens moved the corners {moved:.2} px; undistorted vs pinhole {vs_pinhole:.3} px, vs exact {vs_exact:.3} px");
    assert!(moved > 3.0, "the lens must matter: {moved}");
    assert!(vs_pinhole <= 0.1 && vs_exact <= 0.1, "{vs_pinhole} {vs_exact}");
    // A ~63 px marker near the edge of the view: its sides are visibly curved
    // in the distorted image, and the detector's straight edge lines through
    // them (as OpenCV's, which also detects before undistorting) leave
    // ~0.2 px, still 40 times less than the lens moved them.
    let (moved, vs_pinhole, vs_exact) = lens_scene(1.6, 18.0);
    eprintln!("1.6 m, 18°: lens moved the corners {moved:.2} px; undistorted vs pinhole {vs_pinhole:.3} px, vs exact {vs_exact:.3} px");
    assert!(moved > 7.0 && vs_pinhole <= 0.25 && vs_exact <= 0.25, "{moved} {vs_pinhole} {vs_exact}");
}

#[test]
fn unknown_ids_are_dropped_and_counted_and_sizes_must_match() {
    let w = world();
    let cam = Camera::new(&crate::sim::settings::fixtures::camera());
    let renderer = Renderer::new(&w, &cam, RenderOptions::default());
    let det = Detector::new(DetectorParams::default());
    let (img, _) = renderer.render_gray(&facing_pose(&w, 22, 2.0), &mut SeedTree::new(0).stream("t"));
    let full = MarkerMap::from_world(&w).unwrap();
    let all = observe_image(&img, &det, &pinhole(&cam), &full).unwrap();
    assert!(all.dets.iter().any(|d| d.id == 22) && all.unknown_ids.is_empty());
    // Pinhole corners are the detector's, bit for bit.
    assert_eq!(all.dets, det.detect(&img));
    let mut partial = MarkerMap::new();
    for m in full.iter().filter(|m| m.id != 22) {
        partial.insert(m.id, m.corners).unwrap();
    }
    let some = observe_image(&img, &det, &pinhole(&cam), &partial).unwrap();
    assert_eq!(some.unknown_ids, vec![22]);
    assert_eq!(some.dets.len() + 1, all.dets.len());
    let small = CameraFile { width_px: 320, ..pinhole(&cam) };
    assert_eq!(observe_image(&img, &det, &small, &full).unwrap_err(), ImageError::Size { got_w: 640, got_h: 480, want_w: 320, want_h: 480 });
}

#[test]
fn frames_without_a_marker_leave_the_dataset() {
    let d = Detection { id: 1, corners: [[10.0, 10.0], [30.0, 10.0], [30.0, 20.0], [10.0, 20.0]] };
    let pose = |step| PoseRow { flight: 2, step, x_m: 1.0, y_m: 2.0, z_m: 3.0, yaw_deg: 45.0 };
    let frames = vec![(pose(0), vec![d.clone()]), (pose(1), vec![]), (pose(2), vec![d])];
    let mut map = MarkerMap::new();
    let w = world();
    map.insert(1, w.markers[1].corners).unwrap();
    let enc = encoder_for(&map, None).unwrap();
    assert_eq!(enc.markers, 2);
    assert!(encoder_for(&map, Some(1)).is_err());
    let data = assemble(&frames, &enc);
    assert_eq!((data.len(), data.step.clone(), data.flight.clone()), (2, vec![0, 2], vec![2, 2]));
    assert_eq!(data.x.row(0), &[0.0, 0.0, 0.0, 0.0, 1.0, 20.0, 15.0, 200.0]);
    let back = Dataset::parse_csv(&data.to_csv_string(), std::path::Path::new("d.csv"), &enc).unwrap();
    assert_eq!(back.x, data.x);
    let c = corners_csv(&data);
    assert_eq!(c.lines().nth(1), Some("2,0,1,10,10,30,10,30,20,10,20"));
    assert_eq!(c.lines().count(), 3);
}
