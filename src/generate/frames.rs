//! Frames for inspection (`vfmbench render`): the experiment's own flights, the
//! first frames that show a marker, rendered as the rendered observation mode
//! renders them, with their ground-truth marker corners.
//!
//! Owns: picking the frames (flight order, every k-th frame with a marker in
//! view) and rendering them in parallel, each from its own noise stream
//! `render/{flight}/{step}`. The flights come from the same streams as the
//! simulation (`sim/world`, `sim/flight/{i}`), so every pose here is a pose the
//! experiment's drone flies. Must not: encode images or write files (the CLI
//! does), or depend on the thread count.

use rayon::prelude::*;
use serde::Serialize;

use crate::observe::render::Renderer;
use crate::observe::rendered::render_options;
use crate::observe::Detection;
use crate::rng::SeedTree;
use crate::sim::flight::simulate_flight;
use crate::sim::geometry::Pose;
use crate::sim::settings::SimConfig;
use crate::sim::{Camera, SimError, Warehouse};

/// One rendered frame and what is known about it.
pub struct RenderedFrame {
    pub flight: usize,
    pub step: u32,
    pub pose: Pose,
    pub image: image::RgbImage,
    /// The markers in view, by increasing id, with their exact corners.
    pub truth: Vec<Detection>,
}

/// The drone pose of a frame as written beside it (degrees, metres).
#[derive(Debug, Clone, Serialize)]
pub struct PoseRecord {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub yaw_deg: f64,
    pub pitch_deg: f64,
    pub roll_deg: f64,
}

impl RenderedFrame {
    pub fn pose_record(&self) -> PoseRecord {
        let p = &self.pose;
        PoseRecord {
            x_m: p.position.x,
            y_m: p.position.y,
            z_m: p.position.z,
            yaw_deg: p.yaw_deg(),
            pitch_deg: p.pitch_rad.to_degrees(),
            roll_deg: p.roll_rad.to_degrees(),
        }
    }
}

/// Render `frames` frames: of the frames (in flight order) in which a marker is
/// in view, every `every`-th, until `frames` are taken or the flights end.
/// `on_frame` is called once per rendered frame (from worker threads).
/// `frames` and `every` must be at least 1 (the caller checks its arguments).
pub fn render_frames(seeds: &SeedTree, sim: &SimConfig, frames: usize, every: usize, on_frame: &(dyn Fn() + Sync)) -> Result<Vec<RenderedFrame>, SimError> {
    let world = Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).map_err(SimError::Layout)?;
    let renderer = Renderer::new(&world, &Camera::new(&sim.camera), render_options(&sim.camera));
    let mut picked = Vec::new();
    let mut seen = 0usize;
    'flights: for i in 0..sim.flights.count {
        let fl = simulate_flight(&world, &sim.flights, &mut seeds.stream(&format!("sim/flight/{i}")), i)?;
        for fr in &fl.frames {
            if renderer.truth(&fr.pose).is_empty() {
                continue;
            }
            if seen % every.max(1) == 0 {
                picked.push((i, *fr));
                if picked.len() >= frames {
                    break 'flights;
                }
            }
            seen += 1;
        }
    }
    Ok(picked
        .par_iter()
        .map(|(flight, fr)| {
            let mut rng = seeds.stream(&format!("render/{flight}/{}", fr.step));
            let (image, truth) = renderer.render_rgb(&fr.pose, &mut rng);
            on_frame();
            RenderedFrame { flight: *flight, step: fr.step, pose: fr.pose, image, truth }
        })
        .collect())
}
