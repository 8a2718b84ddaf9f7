//! The `camera:` section of an experiment: its raw YAML form, the checked
//! [`CameraConfig`] (the camera model and how markers are observed) with
//! documented defaults, and its checker.
//!
//! Must not: project or render (that is `sim::camera` and `observe`) or know
//! other sections.

use serde::{Deserialize, Serialize};

use crate::check::{pos_of, Bound, Checker, ConfigError, Interval, Pos, Sp};

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones 2023, 7(1):3.
pub mod defaults {
    /// QVGA, the resolution of a low-cost simulated vision sensor (the paper does
    /// not give one); chosen by the calibration sweep (docs/calibration.md).
    pub const RESOLUTION_PX: [u32; 2] = [320, 240];
    /// Horizontal field of view: 82°, that of a DJI Tello-class small drone camera
    /// (82.6°); chosen by the calibration sweep (docs/calibration.md).
    pub const HFOV_DEG: f64 = 82.0;
    /// Camera mount pitch (negative looks down). Forward-looking by default.
    pub const MOUNT_PITCH_DEG: f64 = 0.0;
    /// Smallest marker side (px) counted as detected: 1.25 px per cell of the
    /// 8×8-cell marker, about where OpenCV's bit reading starts to fail; chosen
    /// by the calibration sweep (docs/calibration.md).
    pub const MIN_SIDE_PX: f64 = 10.0;
    /// Markers seen more obliquely than this are not detected.
    pub const MAX_INCIDENCE_DEG: f64 = 75.0;
    /// OpenCV `minDistanceToBorder` = 3 px: corners closer to the image edge are rejected.
    pub const BORDER_PX: f64 = 3.0;
    /// Gaussian corner noise (1σ, px): about the sub-pixel jitter of a detector
    /// without corner refinement on a small, low-resolution marker; chosen by the
    /// calibration sweep (docs/calibration.md).
    pub const PIXEL_NOISE_PX: f64 = 1.0;
}

/// How marker observations are produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Observation {
    /// Marker corners projected through the camera model (fast, exact).
    Projected,
    /// Every frame rendered as an image and run through the ArUco detector (the
    /// paper's chain: camera image → detector → features).
    Rendered,
}

/// Corner refinement of the ArUco detector in rendered mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CornerRefinement {
    /// OpenCV's default (`CORNER_REFINE_NONE`): corners on the outermost dark pixels.
    None,
    /// Sub-pixel edge lines (see `observe::aruco`).
    EdgeLines,
}

/// The drone's camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraConfig {
    pub resolution_px: [u32; 2],
    pub hfov_deg: f64,
    pub mount_pitch_deg: f64,
    pub observation: Observation,
    pub min_side_px: f64,
    pub max_incidence_deg: f64,
    pub border_px: f64,
    pub pixel_noise_px: f64,
    pub dropout: f64,
    /// Rendered mode: Gaussian blur of the image (1σ, px).
    pub blur_sigma_px: f64,
    /// Rendered mode: additive Gaussian sensor noise (1σ, grey levels of 255).
    pub sensor_noise_grey: f64,
    /// Rendered mode: the detector's corner refinement.
    pub corner_refinement: CornerRefinement,
}

impl Default for CameraConfig {
    fn default() -> Self {
        use defaults as d;
        CameraConfig {
            resolution_px: d::RESOLUTION_PX,
            hfov_deg: d::HFOV_DEG,
            mount_pitch_deg: d::MOUNT_PITCH_DEG,
            observation: Observation::Projected,
            min_side_px: d::MIN_SIDE_PX,
            max_incidence_deg: d::MAX_INCIDENCE_DEG,
            border_px: d::BORDER_PX,
            pixel_noise_px: d::PIXEL_NOISE_PX,
            dropout: 0.0,
            blur_sigma_px: 0.0,
            sensor_noise_grey: 0.0,
            corner_refinement: CornerRefinement::None,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCamera {
    pub resolution_px: Option<Sp<Vec<f64>>>,
    pub hfov_deg: Option<Sp<f64>>,
    pub mount_pitch_deg: Option<Sp<f64>>,
    pub observation: Option<Sp<String>>,
    pub min_side_px: Option<Sp<f64>>,
    pub max_incidence_deg: Option<Sp<f64>>,
    pub border_px: Option<Sp<f64>>,
    pub pixel_noise_px: Option<Sp<f64>>,
    pub dropout: Option<Sp<f64>>,
    pub blur_sigma_px: Option<Sp<f64>>,
    pub sensor_noise_grey: Option<Sp<f64>>,
    pub corner_refinement: Option<Sp<String>>,
}

pub fn check_camera(raw: Option<&RawCamera>, ck: &Checker) -> Result<CameraConfig, ConfigError> {
    use defaults as d;
    let empty = RawCamera::default();
    let r = raw.unwrap_or(&empty);
    let res =
        ck.f64_array::<2>("camera.resolution_px", &r.resolution_px, [d::RESOLUTION_PX[0] as f64, d::RESOLUTION_PX[1] as f64], Interval::closed(16.0, 16384.0))?;
    if res.iter().any(|v| v.fract() != 0.0) {
        let p = r.resolution_px.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("camera.resolution_px", p, format!("{res:?}"), "must be two whole numbers [width, height] in [16, 16384]"));
    }
    let hfov_deg = ck.f64_in("camera.hfov_deg", &r.hfov_deg, d::HFOV_DEG, Interval::new(Bound::Excl(0.0), Bound::Excl(180.0)))?;
    let mount_pitch_deg = ck.f64_in("camera.mount_pitch_deg", &r.mount_pitch_deg, d::MOUNT_PITCH_DEG, Interval::closed(-90.0, 90.0))?;
    let observation = match ck.choice("camera.observation", &r.observation, "projected", &["projected", "rendered"])? {
        "rendered" => Observation::Rendered,
        _ => Observation::Projected,
    };
    // Keys that belong to the other observation mode would be silently ignored: refuse them.
    let f = |v: &Option<Sp<f64>>| v.as_ref().map(pos_of);
    let projected_only = [
        ("min_side_px", f(&r.min_side_px)),
        ("max_incidence_deg", f(&r.max_incidence_deg)),
        ("pixel_noise_px", f(&r.pixel_noise_px)),
        ("dropout", f(&r.dropout)),
    ];
    let rendered_only = [
        ("blur_sigma_px", f(&r.blur_sigma_px)),
        ("sensor_noise_grey", f(&r.sensor_noise_grey)),
        ("corner_refinement", r.corner_refinement.as_ref().map(pos_of)),
    ];
    let (mode, other, wrong) =
        if observation == Observation::Rendered { ("rendered", "projected", &projected_only[..]) } else { ("projected", "rendered", &rendered_only[..]) };
    if let Some((k, Some(p))) = wrong.iter().find(|(_, p)| p.is_some()) {
        return Err(ck.invalid(
            &format!("camera.{k}"),
            *p,
            "(set)",
            format!("applies to `observation: {other}` only; this experiment uses `observation: {mode}` — remove `{k}` or change the mode"),
        ));
    }
    let min_side_px = ck.f64_in("camera.min_side_px", &r.min_side_px, d::MIN_SIDE_PX, Interval::closed(0.0, 10_000.0))?;
    let max_incidence_deg =
        ck.f64_in("camera.max_incidence_deg", &r.max_incidence_deg, d::MAX_INCIDENCE_DEG, Interval::new(Bound::Excl(0.0), Bound::Incl(90.0)))?;
    let border_px = ck.f64_in("camera.border_px", &r.border_px, d::BORDER_PX, Interval::closed(0.0, 1000.0))?;
    let pixel_noise_px = ck.f64_in("camera.pixel_noise_px", &r.pixel_noise_px, d::PIXEL_NOISE_PX, Interval::closed(0.0, 100.0))?;
    let dropout = ck.f64_in("camera.dropout", &r.dropout, 0.0, Interval::new(Bound::Incl(0.0), Bound::Excl(1.0)))?;
    let blur_sigma_px = ck.f64_in("camera.blur_sigma_px", &r.blur_sigma_px, 0.0, Interval::closed(0.0, 20.0))?;
    let sensor_noise_grey = ck.f64_in("camera.sensor_noise_grey", &r.sensor_noise_grey, 0.0, Interval::closed(0.0, 128.0))?;
    let corner_refinement = match ck.choice("camera.corner_refinement", &r.corner_refinement, "none", &["none", "edge_lines"])? {
        "edge_lines" => CornerRefinement::EdgeLines,
        _ => CornerRefinement::None,
    };
    let resolution_px = [res[0] as u32, res[1] as u32];
    if 2.0 * border_px >= res[0].min(res[1]) {
        let p = r.border_px.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("camera.border_px", p, border_px, "must be less than half the image's smaller side"));
    }
    Ok(CameraConfig {
        resolution_px,
        hfov_deg,
        mount_pitch_deg,
        observation,
        min_side_px,
        max_incidence_deg,
        border_px,
        pixel_noise_px,
        dropout,
        blur_sigma_px,
        sensor_noise_grey,
        corner_refinement,
    })
}
