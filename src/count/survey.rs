//! Survey mode: the drone hovers in front of each rack (at `count.standoff_m` from
//! its face, `count.height_m` up, looking straight at it), the counting camera
//! takes one frame, and both counters count it. Then, and only then, the result
//! is scored against the world's ground truth (`score`).
//!
//! Owns: the survey poses, rendering the frames (through `observe::render`),
//! marking the compartments another rack hides from the camera "not seen"
//! (`hide_occluded`: the rack layout, not the boxes), and
//! collecting what the counter reported with the truth needed to score it
//! (true counts, and the labels in view with their projected corners).
//! Must not: pass ground truth to `count_rack`, write files (the CLI does), or
//! depend on the thread count.

use rayon::prelude::*;

use crate::observe::render::{RenderOptions, Renderer};
use crate::rng::SeedTree;
use crate::sim::geometry::{Pose, Pt3, Vec3};
use crate::sim::settings::{CameraConfig, WorldConfig};
use crate::sim::{Camera, SimError, Warehouse};

use super::score::TrueLabel;
use super::settings::CountConfig;
use super::{count_rack, CompartmentCount, CountParams, RackGeometry, RackOutcome};

/// One rack's survey frame, what the counter made of it, and the truth to score it.
pub struct SurveyFrame {
    pub rack: usize,
    pub pose: Pose,
    pub image: image::RgbImage,
    pub outcome: RackOutcome,
    /// True box counts, `[bay][level]`.
    pub truth: Vec<Vec<usize>>,
    /// Every label in view in this frame (any rack's): facing the camera, inside
    /// the image, not hidden by another rack.
    pub labels_in_view: Vec<TrueLabel>,
    /// Of those, the ids of the labels on this rack.
    pub own_labels_in_view: Vec<String>,
}

/// The counting camera: the count section's resolution and field of view, the
/// rest at the positioning camera's defaults (no blur, no noise).
pub fn counting_camera(cfg: &CountConfig) -> CameraConfig {
    CameraConfig { resolution_px: cfg.camera.resolution_px, hfov_deg: cfg.camera.hfov_deg, mount_pitch_deg: 0.0, ..CameraConfig::default() }
}

/// Sideways shifts (metres, along the rack's "right") tried in turn when the
/// rack's marker is not found from straight in front: a neighbouring rack can
/// hide it (rack 0's marker, next to the west wall's first rack, is half hidden
/// from 1.5 m). The first pose from which the marker is found is used.
pub const SHIFTS_M: [f64; 5] = [0.0, 0.3, -0.3, 0.6, -0.6];

/// The survey pose in front of rack `r`, shifted `shift_m` to its right.
pub fn survey_pose(world: &Warehouse, rack: usize, cfg: &CountConfig, shift_m: f64) -> Pose {
    let r = &world.racks[rack];
    let n = r.normal();
    let p = r.face_base() + n * cfg.standoff_m + r.right() * shift_m;
    Pose::level(Pt3::new(p.x, p.y, cfg.height_m), (-n.y).atan2(-n.x))
}

/// The world the inventory surveys (the same stream as an experiment's, so the
/// boxes are those an experiment with this seed and world would have).
pub fn build_world(seed: u64, world: &WorldConfig) -> Result<Warehouse, SimError> {
    Warehouse::build(world, &mut SeedTree::new(seed).stream("sim/world")).map_err(SimError::Layout)
}

/// Survey `racks` (ids) of `world`; `panels_for` keeps the Figure 6 panels of that rack.
pub fn survey(
    world: &Warehouse,
    world_cfg: &WorldConfig,
    cfg: &CountConfig,
    racks: &[usize],
    panels_for: Option<usize>,
    on_frame: &(dyn Fn() + Sync),
) -> Vec<SurveyFrame> {
    let camera = Camera::new(&counting_camera(cfg));
    let renderer = Renderer::new(world, &camera, RenderOptions::default());
    let geom = RackGeometry::from_world(world_cfg);
    let params = CountParams::default();
    let truth_all = world.box_counts();
    racks
        .par_iter()
        .filter(|&&r| r < world.racks.len())
        .map(|&rack| {
            let mut shot = None;
            for &shift in &SHIFTS_M {
                let pose = survey_pose(world, rack, cfg, shift);
                if !world.is_free(&pose.position, 0.1) {
                    continue;
                }
                // No sensor noise is configured, so the stream is never drawn from.
                let (image, _) = renderer.render_rgb(&pose, &mut SeedTree::new(0).stream("count/unused"));
                let mut outcome = count_rack(&image, rack, &geom, &params, panels_for == Some(rack));
                if let RackOutcome::Counted(rc) = &mut outcome {
                    hide_occluded(world, rack, &camera.pose(&pose).center, &geom, &mut rc.compartments);
                }
                let found = matches!(outcome, RackOutcome::Counted(_));
                if shot.is_none() || found {
                    shot = Some((pose, image, outcome));
                }
                if found {
                    break;
                }
            }
            let (pose, image, outcome) = shot.unwrap_or_else(|| {
                let pose = survey_pose(world, rack, cfg, 0.0);
                let (image, _) = renderer.render_rgb(&pose, &mut SeedTree::new(0).stream("count/unused"));
                (pose, image, RackOutcome::NotFound)
            });
            let labels_in_view = labels_in_view(world, &camera, &pose);
            let own_labels_in_view = labels_in_view.iter().filter(|l| l.rack == rack).map(|l| l.label.text.clone()).collect();
            on_frame();
            SurveyFrame {
                rack,
                pose,
                image,
                outcome,
                truth: truth_all[rack].clone(),
                labels_in_view: labels_in_view.into_iter().map(|l| l.label).collect(),
                own_labels_in_view,
            }
        })
        .collect()
}

/// Compartments of `rack` that another rack hides, wholly or in part, from the
/// eye at `eye` become "not seen" (their counts 0, reported as unknown): a
/// compartment whose centre or one of its corners (inset 2 cm, so the segment
/// does not graze the compartment's own edges) is behind another rack's volume
/// (the test of `Warehouse::occluded`, with this rack's own volume left out, as
/// the segment ends on it). This is the
/// rack layout (the map the drone flies with), not the boxes: no ground truth.
pub fn hide_occluded(world: &Warehouse, rack: usize, eye: &Pt3, geom: &RackGeometry, compartments: &mut [CompartmentCount]) {
    let Some(r) = world.racks.get(rack) else { return };
    let (base, right) = (r.face_base(), r.right());
    let on_face = |x: f64, y: f64| Pt3::new(base.x, base.y, 0.0) + right * (x - geom.width_m / 2.0) + Vec3::z() * y;
    const INSET_M: f64 = 0.02;
    for c in compartments.iter_mut().filter(|c| c.seen) {
        let [x0, y0, x1, y1] = geom.compartment(c.bay, c.level);
        let (x0, y0, x1, y1) = (x0 + INSET_M, y0 + INSET_M, x1 - INSET_M, y1 - INSET_M);
        let pts = [on_face((x0 + x1) / 2.0, (y0 + y1) / 2.0), on_face(x0, y0), on_face(x1, y0), on_face(x1, y1), on_face(x0, y1)];
        let hidden = pts.iter().any(|p| world.volumes.iter().enumerate().any(|(i, v)| i != rack && v.hits_segment(eye, p, 1.0 - 1e-6)));
        if hidden {
            c.seen = false;
            c.blobs = 0;
            c.labels = 0;
        }
    }
}

/// A label truly in view, and the rack it is on (ground truth, for scoring).
pub struct InView {
    pub rack: usize,
    pub label: TrueLabel,
}

/// The labels facing the camera from `pose`, fully inside the image and not hidden
/// by another rack (ground truth, for scoring).
pub fn labels_in_view(world: &Warehouse, camera: &Camera, pose: &Pose) -> Vec<InView> {
    let cam = camera.pose(pose);
    let mut out = Vec::new();
    for b in &world.boxes {
        let q = world.label_quad(b);
        let n = world.racks[b.rack].normal();
        let centre = Pt3::from((q[0].coords + q[1].coords + q[2].coords + q[3].coords) / 4.0);
        if n.dot(&(cam.center - centre)) <= 0.0 {
            continue;
        }
        let Some(c) = q.iter().map(|p| camera.project(&cam, p).map(|pr| [pr.u, pr.v])).collect::<Option<Vec<_>>>() else { continue };
        if !c.iter().all(|p| camera.inside(p[0], p[1], 0.0)) {
            continue;
        }
        let hidden = world.volumes.iter().enumerate().any(|(i, v)| i != b.rack && v.hits_segment(&cam.center, &centre, 1.0 - 1e-6));
        if hidden {
            continue;
        }
        out.push(InView { rack: b.rack, label: TrueLabel { text: b.stock_id(), corners: [c[0], c[1], c[2], c[3]] } });
    }
    out
}
