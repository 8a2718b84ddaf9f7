//! Rendered observation: each frame is rasterised (`render`) and run through the
//! ArUco detector (`aruco`), and the detections are what the camera reports — the
//! paper's chain of camera image → detector → features.
//!
//! A frame is rendered only if some marker could be detected in it: facing the
//! camera, unoccluded, fully inside the image and with a perimeter of at least
//! the detector's minimum (`min_marker_perimeter_rate` × the image's larger side,
//! measured with the detector's own `aruco::perimeter`).
//! Frames failing that cannot yield a detection, so skipping them changes no
//! result and saves most of the rendering.

use crate::rng::StreamRng;
use crate::sim::geometry::Pose;
use crate::sim::settings::{CameraConfig, CornerRefinement};
use crate::sim::{Camera, Warehouse};

use super::aruco::{self, Detector, DetectorParams};
use super::render::{RenderOptions, Renderer, SensorNoise};
use super::Detection;

/// The renderer's options for a camera section: its sensor blur and noise, the
/// rest at [`RenderOptions::default`]. The one mapping from configuration to
/// rendering, used by the observer and by `vfmbench render`, so the frames a
/// user inspects are the frames the detector sees.
pub fn render_options(cfg: &CameraConfig) -> RenderOptions {
    RenderOptions { sensor: SensorNoise { blur_sigma_px: cfg.blur_sigma_px, noise_sigma: cfg.sensor_noise_grey }, ..RenderOptions::default() }
}

/// Renders and detects.
pub struct RenderedObserver {
    renderer: Renderer,
    detector: Detector,
    min_perimeter_px: f64,
}

impl RenderedObserver {
    pub fn new(world: &Warehouse, cfg: &CameraConfig) -> Self {
        let camera = Camera::new(cfg);
        let opts = render_options(cfg);
        let params = DetectorParams {
            corner_refinement: match cfg.corner_refinement {
                CornerRefinement::None => aruco::CornerRefinement::None,
                CornerRefinement::EdgeLines => aruco::CornerRefinement::EdgeLines,
            },
            min_distance_to_border: cfg.border_px.round() as u32,
            ..DetectorParams::default()
        };
        let min_perimeter_px = params.min_marker_perimeter_rate * cfg.resolution_px[0].max(cfg.resolution_px[1]) as f64;
        RenderedObserver { renderer: Renderer::new(world, &camera, opts), detector: Detector::new(params), min_perimeter_px }
    }

    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Whether any marker could be detected from `pose` (see the module docs).
    pub fn worth_rendering(&self, pose: &Pose) -> bool {
        self.renderer.truth(pose).iter().any(|d| aruco::perimeter(&d.corners) >= self.min_perimeter_px)
    }

    /// The detector's markers in the frame seen from `pose`, by increasing id.
    pub fn observe(&self, pose: &Pose, rng: &mut StreamRng) -> Vec<Detection> {
        if !self.worth_rendering(pose) {
            return Vec::new();
        }
        let (gray, _) = self.renderer.render_gray(pose, rng);
        self.detector.detect(&gray)
    }
}
