//! Real footage in: the files a real setup has — the camera (`camera`), the
//! marker map (`map`), the ground-truth poses (`poses`), the corners behind a
//! dataset's rows (`corners`, for `model: pnp`) — and the step from
//! one image to the detections a feature row is built from (`observe_image`)
//! and from those to a dataset in the paper's schema (`assemble`).
//!
//! The detections of an image are the project's ArUco detector's, with each
//! corner undistorted through the camera's radial-tangential model (a pinhole
//! camera's corners are kept bit for bit), and only markers the map knows: a
//! detected id not in the map is dropped and counted (a stray marker or a
//! false decode in a real scene should not stop a recording's import).
//!
//! Owns: those file formats and the per-image step. Must not: read files or
//! decode images (the caller hands text and pixels, and names the source in
//! errors), run the simulation, or print.

pub mod camera;
pub mod corners;
pub mod map;
pub mod poses;

use std::fmt::Write as _;

use image::GrayImage;

use crate::dataset::Dataset;
use crate::features::FeatureEncoder;
use crate::matrix::Matrix;
use crate::observe::aruco::Detector;
use crate::observe::Detection;
use crate::pose::MarkerMap;

pub use camera::{CameraError, CameraFile};
pub use corners::CornersError;
pub use map::MapFileError;
pub use poses::{PoseRow, PosesError};

/// What the detector found in one image.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImageDetections {
    /// Mapped markers, by increasing id, corners undistorted.
    pub dets: Vec<Detection>,
    /// Ids detected but not in the map (dropped), by increasing id.
    pub unknown_ids: Vec<usize>,
    /// Mapped markers dropped because a corner could not be undistorted.
    pub not_undistortable: usize,
}

/// Why an image cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageError {
    #[error("the image is {got_w} × {got_h} px but the camera file is for {want_w} × {want_h} px (intrinsics hold for one size only)")]
    Size { got_w: u32, got_h: u32, want_w: u32, want_h: u32 },
}

/// The mapped markers in `gray`, undistorted (see the module docs).
pub fn observe_image(gray: &GrayImage, detector: &Detector, camera: &CameraFile, map: &MarkerMap) -> Result<ImageDetections, ImageError> {
    let (w, h) = gray.dimensions();
    if (w, h) != (camera.width_px, camera.height_px) {
        return Err(ImageError::Size { got_w: w, got_h: h, want_w: camera.width_px, want_h: camera.height_px });
    }
    let mut out = ImageDetections::default();
    for d in detector.detect(gray) {
        if map.get(d.id).is_none() {
            out.unknown_ids.push(d.id);
            continue;
        }
        let mut corners = [[0.0; 2]; 4];
        let mut ok = true;
        for (c, p) in corners.iter_mut().zip(&d.corners) {
            match camera.undistort(p[0], p[1]) {
                Some(q) => *c = q,
                None => ok = false,
            }
        }
        if ok {
            out.dets.push(Detection { id: d.id, corners });
        } else {
            out.not_undistortable += 1;
        }
    }
    Ok(out)
}

/// The feature encoder for a map: one column group per id 0 … max id, or
/// `markers` groups when given (at least max id + 1); no compass.
pub fn encoder_for(map: &MarkerMap, markers: Option<usize>) -> Result<FeatureEncoder, String> {
    let need = map.iter().map(|m| m.id + 1).max().unwrap_or(0);
    let markers = markers.unwrap_or(need);
    if markers < need {
        return Err(format!("--markers {markers} is less than the map's largest id + 1 ({need})"));
    }
    Ok(FeatureEncoder { markers, absent_fill: crate::features::defaults::ABSENT_FILL, compass: false })
}

/// The dataset of the frames that saw a mapped marker, in the given order.
/// Frames without one are left out, as in the paper.
pub fn assemble(frames: &[(PoseRow, Vec<Detection>)], enc: &FeatureEncoder) -> Dataset {
    let seen: Vec<&(PoseRow, Vec<Detection>)> = frames.iter().filter(|(_, d)| !d.is_empty()).collect();
    let width = enc.width();
    let mut data = vec![0.0; seen.len() * width];
    let mut targets: [Vec<f64>; 4] = Default::default();
    let (mut flight, mut step, mut observations) = (Vec::new(), Vec::new(), Vec::new());
    for (r, (p, dets)) in seen.iter().enumerate() {
        enc.encode(dets, None, &mut data[r * width..(r + 1) * width]);
        for (t, v) in targets.iter_mut().zip([p.x_m, p.y_m, p.z_m, p.yaw_deg]) {
            t.push(v);
        }
        flight.push(p.flight);
        step.push(p.step);
        observations.push(dets.clone());
    }
    Dataset { feature_names: enc.names(), x: Matrix::from_vec(seen.len(), width, data), targets, flight, step, observations: Some(observations), scene: None }
}

/// Header of the corner file (`corners_csv`).
pub const CORNERS_HEADER: &str = "flight,step,id,tl_u,tl_v,tr_u,tr_v,br_u,br_v,bl_u,bl_v";

/// The undistorted corners behind a dataset's rows, one line per detected
/// marker (what a geometric estimator needs besides the features), keyed by
/// the rows' `flight` and `step`. Empty body when the dataset has none.
pub fn corners_csv(data: &Dataset) -> String {
    let mut s = format!("{CORNERS_HEADER}\n");
    for (r, dets) in data.observations.iter().flatten().enumerate() {
        for d in dets {
            let _ = write!(s, "{},{},{}", data.flight[r], data.step[r], d.id);
            for c in &d.corners {
                let _ = write!(s, ",{},{}", c[0], c[1]);
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests;
