//! Tests of the whole estimator on the simulated warehouse: exact corners
//! (projected with the simulation's own camera model) give back the true pose;
//! 1 px corner noise gives a bounded error (distribution measured over frames
//! of the simulated flights); degenerate input gives an error, never a panic.

use super::*;
use crate::angle::wrap_deg_180;
use crate::observe::ProjectedObserver;
use crate::rng::{self, SeedTree, StreamRng};
use crate::sim::flight::simulate_flight;
use crate::sim::geometry::Vec3;
use crate::sim::settings::{CameraConfig, FlightConfig, WorldConfig};
use crate::sim::Warehouse;

fn world() -> Warehouse {
    Warehouse::build(&WorldConfig::default(), &mut SeedTree::new(2023).stream("sim/world")).expect("default world")
}

fn exact_camera(mount_pitch_deg: f64) -> CameraConfig {
    CameraConfig { pixel_noise_px: 0.0, mount_pitch_deg, ..CameraConfig::default() }
}

/// Every marker in front of and facing the camera with all four corners
/// inside the image (no occlusion or size rule: this is about the maths).
fn project_all(w: &Warehouse, cam: &Camera, pose: &Pose) -> Vec<Detection> {
    let cp = cam.pose(pose);
    let mut out = Vec::new();
    'm: for m in &w.markers {
        if m.normal.dot(&(cp.center - m.center)) <= 0.0 {
            continue;
        }
        let mut corners = [[0.0; 2]; 4];
        for (k, c) in m.corners.iter().enumerate() {
            let Some(p) = cam.project(&cp, c) else { continue 'm };
            if !cam.inside(p.u, p.v, 0.0) {
                continue 'm;
            }
            corners[k] = [p.u, p.v];
        }
        out.push(Detection { id: m.id, corners });
    }
    out
}

/// A pose `dist` m in front of marker `id`, `off_deg` off its normal, looking
/// near its centre, with some roll and pitch.
fn random_pose_near(w: &Warehouse, id: usize, rng: &mut StreamRng) -> Pose {
    let m = &w.markers[id];
    let dist = rng::uniform(rng, 0.4, 4.0);
    let off = rng::uniform(rng, -60.0f64, 60.0).to_radians();
    let right = (-m.normal).cross(&Vec3::z());
    let dir = m.normal * off.cos() + right * off.sin();
    let p = m.center + dir * dist + Vec3::z() * rng::uniform(rng, -0.5, 0.5);
    let to = m.center - p;
    Pose {
        position: p,
        yaw_rad: to.y.atan2(to.x) + rng::uniform(rng, -8.0f64, 8.0).to_radians(),
        pitch_rad: rng::uniform(rng, -10.0f64, 10.0).to_radians(),
        roll_rad: rng::uniform(rng, -10.0f64, 10.0).to_radians(),
    }
}

fn errors(est: &PoseEstimate, truth: &Pose) -> (f64, f64) {
    let dp = (Pt3::new(est.x_m, est.y_m, est.z_m) - truth.position).norm();
    let dyaw = wrap_deg_180(est.yaw_deg - truth.yaw_deg()).abs();
    (dp, dyaw)
}

#[test]
fn exact_corners_of_one_marker_give_the_true_pose() {
    let w = world();
    let map = MarkerMap::from_world(&w).unwrap();
    let mut rng = SeedTree::new(11).stream("poses");
    let mut n = 0;
    for (i, pitch) in [0.0, -20.0, 15.0].into_iter().enumerate() {
        let cam = Camera::new(&exact_camera(pitch));
        while n < 500 * (i + 1) {
            let id = rng::below(&mut rng, 27) as usize;
            let truth = random_pose_near(&w, id, &mut rng);
            let Some(det) = project_all(&w, &cam, &truth).into_iter().find(|d| d.id == id) else { continue };
            let est = try_estimate(std::slice::from_ref(&det), &map, &cam).unwrap_or_else(|e| panic!("pose {n}: {e}"));
            let (dp, dyaw) = errors(&est, &truth);
            assert!(dp <= 1e-6 && dyaw <= 1e-4, "pose {n} (marker {id}, mount {pitch}°): {dp:e} m, {dyaw:e}° — {est:?} vs {truth:?}");
            assert!((est.pitch_deg - truth.pitch_rad.to_degrees()).abs() <= 1e-4 && (est.roll_deg - truth.roll_rad.to_degrees()).abs() <= 1e-4);
            assert_eq!(est.markers_used, 1);
            assert!(est.rms_px < 1e-6, "{}", est.rms_px);
            assert!((0.0..360.0).contains(&est.yaw_deg));
            n += 1;
        }
    }
}

/// The frames of the default flights (projected observation with `cam`),
/// until `want` frames with at least `min_markers` detections are collected.
fn flight_frames(w: &Warehouse, cam: &CameraConfig, want: usize, min_markers: usize) -> Vec<(Pose, Vec<Detection>)> {
    let seeds = SeedTree::new(2023);
    let obs = ProjectedObserver::new(cam);
    let fc = FlightConfig::default();
    let mut out = Vec::new();
    for i in 0..400 {
        let flight = simulate_flight(w, &fc, &mut seeds.stream(&format!("sim/flight/{i}")), i).expect("default flight");
        let mut orng = seeds.stream(&format!("sim/observe/{i}"));
        for f in flight.frames.iter() {
            let dets = obs.observe(w, &f.pose, &mut orng);
            if dets.len() >= min_markers {
                out.push((f.pose, dets));
                if out.len() == want {
                    return out;
                }
            }
        }
    }
    out
}

#[test]
fn exact_corners_of_several_markers_give_the_true_pose() {
    let w = world();
    let map = MarkerMap::from_world(&w).unwrap();
    let cfg = exact_camera(0.0);
    let cam = Camera::new(&cfg);
    let frames = flight_frames(&w, &cfg, 300, 2);
    assert_eq!(frames.len(), 300);
    for (n, (truth, dets)) in frames.iter().enumerate() {
        let est = try_estimate(dets, &map, &cam).unwrap_or_else(|e| panic!("frame {n}: {e}"));
        let (dp, dyaw) = errors(&est, truth);
        assert!(dp <= 1e-6 && dyaw <= 1e-4, "frame {n} ({} markers): {dp:e} m, {dyaw:e}°", dets.len());
        assert_eq!(est.markers_used, dets.len());
    }
    // And from random poses with a tilted mount, where several markers are in view.
    let mut rng = SeedTree::new(12).stream("poses");
    let cam = Camera::new(&exact_camera(-25.0));
    let mut n = 0;
    while n < 300 {
        let truth = random_pose_near(&w, rng::below(&mut rng, 27) as usize, &mut rng);
        let dets = project_all(&w, &cam, &truth);
        if dets.len() < 2 {
            continue;
        }
        let est = try_estimate(&dets, &map, &cam).unwrap();
        let (dp, dyaw) = errors(&est, &truth);
        assert!(dp <= 1e-6 && dyaw <= 1e-4, "pose {n}: {dp:e} m, {dyaw:e}°");
        n += 1;
    }
}

fn quantiles(mut v: Vec<f64>) -> [f64; 3] {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    [q(0.5), q(0.95), v[v.len() - 1]]
}

/// 2,000 frames of the default flights with the default 1 px corner noise.
#[test]
fn one_pixel_noise_gives_a_bounded_error() {
    let w = world();
    let map = MarkerMap::from_world(&w).unwrap();
    let cfg = CameraConfig::default();
    assert_eq!(cfg.pixel_noise_px, 1.0);
    let cam = Camera::new(&cfg);
    let frames = flight_frames(&w, &cfg, 2000, 1);
    let (mut single, mut multi) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    for (truth, dets) in &frames {
        let est = try_estimate(dets, &map, &cam).expect("a pose for every frame with a marker");
        let (dp, dyaw) = errors(&est, truth);
        let side = if dets.len() == 1 { &mut single } else { &mut multi };
        side.0.push(dp);
        side.1.push(dyaw);
    }
    for (name, (p, y)) in [("single", &single), ("multi", &multi)] {
        let (qp, qy) = (quantiles(p.clone()), quantiles(y.clone()));
        println!(
            "{name}: {} frames; position error m median {:.4} p95 {:.4} max {:.4}; yaw error deg median {:.3} p95 {:.3} max {:.3}",
            p.len(),
            qp[0],
            qp[1],
            qp[2],
            qy[0],
            qy[1],
            qy[2]
        );
    }
    assert!(single.0.len() > 1000 && multi.0.len() > 100, "both kinds of frames: {} {}", single.0.len(), multi.0.len());
    // Measured (this seed): single 0.51 / 3.48 / 5.67 m and 7.46 / 85 / 140°;
    // multi 0.14 / 0.53 / 1.73 m and 1.29 / 4.5 / 10.1° (median / p95 / max).
    // Single markers are a few pixels wide at QVGA, and IPPE's two tilts are
    // then often equally good: the p95 is the mirrored solution (the camera
    // placed on the other side of the marker's normal). Bounds ≈ 1.5–2 × the
    // measurement.
    let (sp, sy) = (quantiles(single.0), quantiles(single.1));
    let (mp, my) = (quantiles(multi.0), quantiles(multi.1));
    assert!(sp[0] < 0.75 && sp[1] < 5.0 && sp[2] < 10.0, "single, position: {sp:?}");
    assert!(sy[0] < 12.0 && sy[1] < 120.0, "single, yaw: {sy:?}");
    assert!(mp[0] < 0.25 && mp[1] < 1.0 && mp[2] < 3.0, "multi, position: {mp:?}");
    assert!(my[0] < 2.5 && my[1] < 9.0 && my[2] < 20.0, "multi, yaw: {my:?}");
}

#[test]
fn unusable_input_is_an_error_not_a_panic() {
    let w = world();
    let map = MarkerMap::from_world(&w).unwrap();
    let cam = Camera::new(&exact_camera(0.0));
    let truth = crate::observe::test_scene::facing_pose(&w, 5, 1.5);
    let good = project_all(&w, &cam, &truth).into_iter().find(|d| d.id == 5).unwrap();
    assert!(try_estimate(std::slice::from_ref(&good), &map, &cam).is_ok());

    assert_eq!(try_estimate(&[], &map, &cam), Err(PoseError::NoMappedMarker));
    let unmapped = Detection { id: 99, ..good.clone() };
    assert_eq!(try_estimate(std::slice::from_ref(&unmapped), &map, &cam), Err(PoseError::NoMappedMarker));
    assert_eq!(estimate(std::slice::from_ref(&good), &MarkerMap::new(), &cam), None);

    let with = |f: &dyn Fn(&mut [[f64; 2]; 4])| {
        let mut d = good.clone();
        f(&mut d.corners);
        d
    };
    let bad = [
        with(&|c| c[1][0] = f64::NAN),
        with(&|c| c[3][1] = f64::INFINITY),
        with(&|c| *c = [c[0]; 4]),
        with(&|c| {
            // Collinear: all on the top edge's line.
            let (a, b) = (c[0], c[1]);
            *c = [a, [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0], b, [2.0 * b[0] - a[0], 2.0 * b[1] - a[1]]];
        }),
        with(&|c| c.swap(1, 2)), // a bow tie
        with(&|c| c.reverse()),  // counter-clockwise: the marker seen from behind
        with(&|c| c[0] = [1e300, -1e300]),
    ];
    for (k, d) in bad.iter().enumerate() {
        match try_estimate(std::slice::from_ref(d), &map, &cam) {
            Err(PoseError::BadCorners { id: 5, .. } | PoseError::NoSolution { .. }) => {}
            other => panic!("case {k}: {other:?}"),
        }
        // A bad detection beside a good one is skipped.
        let est = try_estimate(&[d.clone(), good.clone()], &map, &cam).unwrap_or_else(|e| panic!("case {k}: {e}"));
        assert_eq!(est.markers_used, 1, "case {k}");
        assert!(errors(&est, &truth).0 < 1e-6);
    }
    // Finite but wild corners never panic, whatever comes out.
    let mut rng = SeedTree::new(3).stream("wild");
    for _ in 0..2000 {
        let scale = [1.0, 1e3, 1e8, 1e-6][rng::below(&mut rng, 4) as usize];
        let mut d = good.clone();
        for p in d.corners.iter_mut() {
            *p = [scale * rng::uniform(&mut rng, -1.0, 1.0), scale * rng::uniform(&mut rng, -1.0, 1.0)];
        }
        if let Ok(e) = try_estimate(std::slice::from_ref(&d), &map, &cam) {
            assert!(e.x_m.is_finite() && e.rms_px.is_finite() && (0.0..360.0).contains(&e.yaw_deg));
        }
    }
    // A camera with unusable intrinsics.
    let mut broken = cam.clone();
    broken.fx = 0.0;
    assert!(matches!(try_estimate(std::slice::from_ref(&good), &map, &broken), Err(PoseError::BadCamera { .. })));
    broken.fx = f64::NAN;
    assert!(matches!(try_estimate(std::slice::from_ref(&good), &map, &broken), Err(PoseError::BadCamera { .. })));
}
