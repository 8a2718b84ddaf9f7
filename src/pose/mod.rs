//! Geometric pose estimation: the drone's position and heading from the
//! detected markers, the marker map and the camera model — no training.
//!
//! Owns, per frame ([`estimate`]):
//! 1. the detections whose id is in the map and whose four corners form a
//!    finite, convex quadrilateral in the detector's order (others are skipped);
//! 2. for each, both IPPE poses (`ippe`), turned into world → camera poses
//!    through the marker's plane frame (`map`);
//! 3. the starts: all those candidates ranked by their reprojection error over
//!    all kept corners; the best [`REFINED_STARTS`] (with one marker: both
//!    of its IPPE solutions) go on;
//! 4. Levenberg–Marquardt on the reprojection error of all kept corners from
//!    each start (`refine`; the joint solve when several markers are seen),
//!    keeping the lowest error;
//! 5. camera → drone through the mount (the inverse of `sim::camera`: the
//!    camera sits at the drone's centre, `R_optical→world = R_body→world ·
//!    R_body→optical`), then x, y, z and the heading in the dataset's
//!    convention: degrees in [0, 360), counter-clockwise from +x (the yaw of
//!    `Rz(yaw) · Ry(-pitch) · Rx(roll)`, as `sim::geometry::Pose`).
//!
//! Must not: read files or configuration, draw random numbers, or import
//! `config`, `models`, `eval` or `report` (an adapter elsewhere makes it a
//! model row). Returns typed errors and never panics on its inputs.

pub mod ippe;
pub mod map;
pub mod refine;

pub use map::{MapError, MapMarker, MarkerMap};
pub use refine::{Intrinsics, LmOptions, WorldPose};

use nalgebra::Vector3;

use crate::angle::wrap_deg_360;
use crate::observe::Detection;
use crate::sim::geometry::{Pose, Pt3, Rot3};
use crate::sim::Camera;

use refine::Corr;

/// How many of the lowest-error starts are refined (the result is the lowest
/// refined error). Two: with one marker, both IPPE solutions — under pixel
/// noise the one that reprojects better before refinement is not always the
/// one that does after it (the tests measure the difference).
pub const REFINED_STARTS: usize = 2;

/// A drone pose recovered from one frame's detections.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEstimate {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    /// Heading, degrees in [0, 360), counter-clockwise from +x (the dataset's `yaw_deg`).
    pub yaw_deg: f64,
    /// Nose-up pitch and right-side-down roll (degrees), as `sim::geometry::Pose`.
    pub pitch_deg: f64,
    pub roll_deg: f64,
    /// Body → world rotation.
    pub rotation: Rot3,
    /// The camera pose behind it: world → optical frame (`X_c = R X_w + t`,
    /// OpenCV's rvec/tvec convention).
    pub camera: WorldPose,
    /// Detections that went into the solve (mapped, with usable corners).
    pub markers_used: usize,
    /// Root-mean-square reprojection error over the used corners (px, per corner
    /// distance: √(Σ (Δu² + Δv²) / corners)).
    pub rms_px: f64,
}

/// Why no pose came out of a frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("no detected marker is in the marker map")]
    NoMappedMarker,
    #[error("marker {id}: its image corners are unusable ({why}), and no other mapped marker was usable")]
    BadCorners { id: usize, why: &'static str },
    #[error("the camera intrinsics are unusable: fx, fy must be finite and > 0, cx, cy finite (got fx {fx}, fy {fy}, cx {cx}, cy {cy})")]
    BadCamera { fx: f64, fy: f64, cx: f64, cy: f64 },
    #[error("no camera pose in front of the {markers} marker(s) explains their corners")]
    NoSolution { markers: usize },
}

/// Why a detection's corners cannot be used, if they cannot.
fn corner_problem(c: &[[f64; 2]; 4]) -> Option<&'static str> {
    if !c.iter().flatten().all(|v| v.is_finite()) {
        return Some("a corner is not finite");
    }
    // Seen from the front, the detector's order (clockwise from top-left, v
    // down) turns the same way at every corner; perspective keeps that.
    let diag = ((c[2][0] - c[0][0]).hypot(c[2][1] - c[0][1])).max((c[3][0] - c[1][0]).hypot(c[3][1] - c[1][1]));
    if !(diag > 1e-9 && diag.is_finite()) {
        return Some("the corners coincide");
    }
    for i in 0..4 {
        let (a, b, d) = (c[i], c[(i + 1) % 4], c[(i + 2) % 4]);
        let turn = (b[0] - a[0]) * (d[1] - b[1]) - (b[1] - a[1]) * (d[0] - b[0]);
        if turn.is_nan() || turn <= 1e-9 * diag * diag {
            return Some("not a convex quadrilateral in the detector's corner order");
        }
    }
    None
}

/// The camera's intrinsics, checked.
fn intrinsics(cam: &Camera) -> Result<Intrinsics, PoseError> {
    let k = Intrinsics { fx: cam.fx, fy: cam.fy, cx: cam.cx, cy: cam.cy };
    let ok = k.fx.is_finite() && k.fy.is_finite() && k.fx > 0.0 && k.fy > 0.0 && k.cx.is_finite() && k.cy.is_finite();
    if ok {
        Ok(k)
    } else {
        Err(PoseError::BadCamera { fx: k.fx, fy: k.fy, cx: k.cx, cy: k.cy })
    }
}

/// Both IPPE poses of one marker as world → optical poses.
pub fn marker_candidates(k: &Intrinsics, m: &MapMarker, px: &[[f64; 2]; 4]) -> Option<[WorldPose; 2]> {
    let img = px.map(|p| k.normalise(p));
    let sols = ippe::solve(&m.plane, &img)?;
    // X_c = R X_p + t with X_p = Fᵀ (X_w - O): R_w = R Fᵀ, t_w = t - R_w O.
    Some(sols.map(|s| {
        let rot = s.rot * m.frame.inverse();
        WorldPose { rot, t: s.t - rot * m.origin.coords }
    }))
}

/// The drone pose from `dets`, or `None` when no mapped marker gives one
/// (see [`try_estimate`] for the reason).
pub fn estimate(dets: &[Detection], map: &MarkerMap, cam: &Camera) -> Option<PoseEstimate> {
    try_estimate(dets, map, cam).ok()
}

/// The drone pose from `dets`, with the reason when there is none.
pub fn try_estimate(dets: &[Detection], map: &MarkerMap, cam: &Camera) -> Result<PoseEstimate, PoseError> {
    try_estimate_with(dets, map, cam, LmOptions::default())
}

/// [`estimate`] with a level-flight prior: of the refined solutions, those
/// whose drone pitch and roll are both within `max_tilt_deg` are preferred
/// (the lowest reprojection error among them wins; if none is that level, the
/// lowest overall). A multirotor knows its tilt from its IMU's gravity vector,
/// and it resolves the planar ambiguity of a single small marker — IPPE's two
/// solutions mirror the camera across the marker's normal, tilting the drone
/// one way or the other by about twice the viewing angle. `None` = no prior
/// (as [`estimate`], and OpenCV's `solvePnP`).
pub fn estimate_level(dets: &[Detection], map: &MarkerMap, cam: &Camera, max_tilt_deg: Option<f64>) -> Option<PoseEstimate> {
    solve(dets, map, cam, LmOptions::default(), max_tilt_deg).ok()
}

/// [`try_estimate`] with explicit refinement limits (`max_iters: 0` returns
/// the best IPPE start unrefined).
pub fn try_estimate_with(dets: &[Detection], map: &MarkerMap, cam: &Camera, opts: LmOptions) -> Result<PoseEstimate, PoseError> {
    solve(dets, map, cam, opts, None)
}

fn solve(dets: &[Detection], map: &MarkerMap, cam: &Camera, opts: LmOptions, max_tilt_deg: Option<f64>) -> Result<PoseEstimate, PoseError> {
    let k = intrinsics(cam)?;
    let mut used: Vec<(&MapMarker, &[[f64; 2]; 4])> = Vec::with_capacity(dets.len());
    let mut first_bad = None;
    for d in dets {
        let Some(m) = map.get(d.id) else { continue };
        match corner_problem(&d.corners) {
            None => used.push((m, &d.corners)),
            Some(why) => {
                first_bad.get_or_insert(PoseError::BadCorners { id: d.id, why });
            }
        }
    }
    if used.is_empty() {
        return Err(first_bad.unwrap_or(PoseError::NoMappedMarker));
    }
    let corrs: Vec<Corr> = used.iter().flat_map(|(m, px)| m.corners.iter().zip(px.iter()).map(|(w, p)| Corr { world: *w, px: *p })).collect();
    let mut starts: Vec<(WorldPose, f64)> = Vec::with_capacity(2 * used.len());
    for (m, px) in &used {
        for cand in marker_candidates(&k, m, px).into_iter().flatten() {
            if let Some(c) = refine::cost(&k, &cand, &corrs) {
                starts.push((cand, c));
            }
        }
    }
    let markers = used.len();
    starts.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Refined solutions as (level enough, cost, estimate); the prior only reorders them.
    let mut best: Option<(bool, f64, PoseEstimate)> = None;
    for (start, _) in starts.into_iter().take(REFINED_STARTS) {
        if let Some((pose, c)) = refine::refine(&k, start, &corrs, opts) {
            let est = drone_pose(cam, &pose, markers, (c / corrs.len() as f64).sqrt());
            let level = max_tilt_deg.is_none_or(|m| est.pitch_deg.abs() <= m && est.roll_deg.abs() <= m);
            if best.as_ref().is_none_or(|b| (level, -c) > (b.0, -b.1)) {
                best = Some((level, c, est));
            }
        }
    }
    let (_, _, est) = best.ok_or(PoseError::NoSolution { markers })?;
    let finite = [est.x_m, est.y_m, est.z_m, est.yaw_deg, est.pitch_deg, est.roll_deg, est.rms_px].iter().all(|v| v.is_finite());
    if finite {
        Ok(est)
    } else {
        Err(PoseError::NoSolution { markers })
    }
}

/// Camera pose (world → optical) → drone pose, through the camera's mount.
fn drone_pose(cam: &Camera, pose: &WorldPose, markers_used: usize, rms_px: f64) -> PoseEstimate {
    // The mount: how the camera is turned when the drone's attitude is the
    // identity (`Camera::pose` composes body → world with it, exactly).
    let body_to_optical = cam.pose(&Pose::level(Pt3::origin(), 0.0)).rot;
    let optical_to_world = pose.rot.inverse();
    let center: Vector3<f64> = -(optical_to_world * pose.t);
    let mut rotation = optical_to_world * body_to_optical.inverse();
    rotation.renormalize();
    let r = rotation.matrix();
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    let pitch = r[(2, 0)].clamp(-1.0, 1.0).asin();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    PoseEstimate {
        x_m: center.x,
        y_m: center.y,
        z_m: center.z,
        yaw_deg: wrap_deg_360(yaw.to_degrees()),
        pitch_deg: pitch.to_degrees(),
        roll_deg: roll.to_degrees(),
        rotation,
        camera: *pose,
        markers_used,
        rms_px,
    }
}

#[cfg(test)]
mod tests;
