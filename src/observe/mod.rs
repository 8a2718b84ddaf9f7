//! What the camera reports: per frame, the markers it detects, each with its id
//! and four pixel corners (OpenCV order: clockwise from the marker's top-left).
//!
//! Owns: turning a drone pose in a known world into detections, two ways.
//! `projected` does it geometrically — the marker corners through the pinhole
//! model, with the visibility rules of a real detector (in front, facing,
//! unoccluded, inside the image, large enough), optional pixel noise and random
//! dropout. `rendered` draws the camera image (`render`) and runs the pure-Rust
//! ArUco detector (`aruco`) on it. [`Observer`] is the one the configuration asks for.
//! `barcode` encodes the boxes' label symbols and reads barcodes in an image (for
//! the renderer, the `labels` command and the product counter).
//!
//! Must not: encode features (that is `features`) or keep state between frames.

pub mod aruco;
pub mod barcode;
pub mod projected;
pub mod render;
pub mod rendered;

/// Scenes shared by the observation tests: the pinned test warehouse and a pose
/// looking straight at a marker.
#[cfg(test)]
pub(crate) mod test_scene {
    use crate::rng::SeedTree;
    use crate::sim::geometry::{Pose, Pt3};
    use crate::sim::Warehouse;

    pub fn world() -> Warehouse {
        Warehouse::build(&crate::sim::settings::fixtures::world(), &mut SeedTree::new(1).stream("world")).expect("test world")
    }

    /// A pose `dist` metres in front of marker `id`, at its height, looking at it.
    pub fn facing_pose(w: &Warehouse, id: usize, dist: f64) -> Pose {
        let m = &w.markers[id];
        let p = m.center + m.normal * dist;
        let yaw = (-m.normal.y).atan2(-m.normal.x);
        Pose::level(Pt3::new(p.x, p.y, m.center.z), yaw)
    }
}

pub use projected::ProjectedObserver;
pub use rendered::RenderedObserver;

use crate::rng::StreamRng;
use crate::sim::geometry::Pose;
use crate::sim::settings::{CameraConfig, Observation};
use crate::sim::Warehouse;

/// The observation mode of `camera.observation`.
pub enum Observer {
    Projected(ProjectedObserver),
    Rendered(Box<RenderedObserver>),
}

impl Observer {
    pub fn new(world: &Warehouse, cfg: &CameraConfig) -> Observer {
        match cfg.observation {
            Observation::Projected => Observer::Projected(ProjectedObserver::new(cfg)),
            Observation::Rendered => Observer::Rendered(Box::new(RenderedObserver::new(world, cfg))),
        }
    }

    /// The markers detected from `pose`, by increasing id.
    pub fn observe(&self, world: &Warehouse, pose: &Pose, rng: &mut StreamRng) -> Vec<Detection> {
        match self {
            Observer::Projected(o) => o.observe(world, pose, rng),
            Observer::Rendered(o) => o.observe(pose, rng),
        }
    }
}

/// One detected marker.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub id: usize,
    /// Pixel corners, clockwise from the marker's top-left.
    pub corners: [[f64; 2]; 4],
}

impl Detection {
    /// Pixel centre: the mean of the four corners.
    pub fn center(&self) -> [f64; 2] {
        let (mut u, mut v) = (0.0, 0.0);
        for c in &self.corners {
            u += c[0];
            v += c[1];
        }
        [u / 4.0, v / 4.0]
    }

    /// Pixel area of the quadrilateral (shoelace formula).
    pub fn area(&self) -> f64 {
        let c = &self.corners;
        let mut s = 0.0;
        for i in 0..4 {
            let j = (i + 1) % 4;
            s += c[i][0] * c[j][1] - c[j][0] * c[i][1];
        }
        s.abs() / 2.0
    }

    /// Shortest side in pixels.
    pub fn min_side(&self) -> f64 {
        let c = &self.corners;
        (0..4).map(|i| ((c[i][0] - c[(i + 1) % 4][0]).powi(2) + (c[i][1] - c[(i + 1) % 4][1]).powi(2)).sqrt()).fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_area_side_of_a_known_quad() {
        let d = Detection { id: 3, corners: [[10.0, 10.0], [30.0, 10.0], [30.0, 20.0], [10.0, 20.0]] };
        assert_eq!(d.center(), [20.0, 15.0]);
        assert_eq!(d.area(), 200.0);
        assert_eq!(d.min_side(), 10.0);
        // A trapezoid: parallel sides 20 and 10, height 10 → area 150.
        let t = Detection { id: 0, corners: [[0.0, 0.0], [20.0, 0.0], [15.0, 10.0], [5.0, 10.0]] };
        assert_eq!(t.area(), 150.0);
    }
}
