//! Projected observation: a marker is reported when
//! 1. it faces the camera, seen no more obliquely than `max_incidence_deg`;
//! 2. its four corners are in front of the camera and at least `border_px` inside
//!    the image (OpenCV's `minDistanceToBorder`);
//! 3. no rack stands between the camera and any of its corners;
//! 4. its shortest projected side is at least `min_side_px`;
//!
//! then, optionally, each corner gets Gaussian pixel noise (`pixel_noise_px`, 1σ)
//! and the detection is dropped with probability `dropout` (a missed detection).

use crate::rng::{self, StreamRng};
use crate::sim::geometry::Pose;
use crate::sim::settings::CameraConfig;
use crate::sim::{Camera, Warehouse};

use super::Detection;

/// Observes markers by projecting their corners.
#[derive(Debug, Clone)]
pub struct ProjectedObserver {
    pub camera: Camera,
    cfg: CameraConfig,
    cos_max_incidence: f64,
}

impl ProjectedObserver {
    pub fn new(cfg: &CameraConfig) -> Self {
        ProjectedObserver { camera: Camera::new(cfg), cfg: cfg.clone(), cos_max_incidence: cfg.max_incidence_deg.to_radians().cos() }
    }

    /// The markers detected from `pose`, by increasing id. `rng` is drawn from
    /// only when pixel noise or dropout is on.
    pub fn observe(&self, world: &Warehouse, pose: &Pose, rng: &mut StreamRng) -> Vec<Detection> {
        let cam = self.camera.pose(pose);
        let mut out = Vec::new();
        'markers: for m in &world.markers {
            let to_cam = cam.center - m.center;
            let dist = to_cam.norm();
            if dist < 1e-9 || m.normal.dot(&to_cam) < self.cos_max_incidence * dist {
                continue;
            }
            let mut corners = [[0.0; 2]; 4];
            for (k, c) in m.corners.iter().enumerate() {
                let Some(p) = self.camera.project(&cam, c) else { continue 'markers };
                corners[k] = [p.u, p.v];
            }
            if self.cfg.pixel_noise_px > 0.0 {
                for c in &mut corners {
                    c[0] += self.cfg.pixel_noise_px * rng::normal(rng);
                    c[1] += self.cfg.pixel_noise_px * rng::normal(rng);
                }
            }
            if !corners.iter().all(|c| self.camera.inside(c[0], c[1], self.cfg.border_px)) {
                continue;
            }
            let det = Detection { id: m.id, corners };
            if det.min_side() < self.cfg.min_side_px {
                continue;
            }
            if m.corners.iter().any(|c| world.occluded(&cam.center, c)) {
                continue;
            }
            if self.cfg.dropout > 0.0 && rng::uniform01(rng) < self.cfg.dropout {
                continue;
            }
            out.push(det);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;
    use crate::sim::geometry::{Pt3, Vec3};
    use crate::sim::settings::CameraConfig;

    use crate::observe::test_scene::{facing_pose, world};

    fn rng() -> StreamRng {
        SeedTree::new(0).stream("obs")
    }

    #[test]
    fn marker_straight_ahead_is_seen_at_the_centre() {
        let w = world();
        let obs = ProjectedObserver::new(&crate::sim::settings::fixtures::camera());
        let pose = facing_pose(&w, 22, 2.0);
        let dets = obs.observe(&w, &pose, &mut rng());
        let d = dets.iter().find(|d| d.id == 22).expect("marker 22 seen");
        let c = d.center();
        assert!((c[0] - obs.camera.cx).abs() < 1e-6 && (c[1] - obs.camera.cy).abs() < 1e-6);
        // Side = f * 0.2 / 2.0 pixels; f = 320 / tan(35°).
        let f = 320.0 / 35f64.to_radians().tan();
        assert!((d.min_side() - f * 0.1).abs() < 1e-6);
        assert!((d.area() - (f * 0.1).powi(2)).abs() < 1e-6);
        // Corner order: clockwise from top-left in the image.
        assert!(d.corners[0][0] < d.corners[1][0] && d.corners[0][1] < d.corners[3][1]);
    }

    #[test]
    fn behind_the_camera_is_not_seen() {
        let w = world();
        let obs = ProjectedObserver::new(&crate::sim::settings::fixtures::camera());
        let mut pose = facing_pose(&w, 22, 2.0);
        pose.yaw_rad += std::f64::consts::PI;
        assert!(obs.observe(&w, &pose, &mut rng()).iter().all(|d| d.id != 22));
    }

    #[test]
    fn marker_facing_away_is_not_seen() {
        let w = world();
        let obs = ProjectedObserver::new(&crate::sim::settings::fixtures::camera());
        // Stand behind rack 22's back-to-back partner (25, west face) looking east at
        // the island's east face from its back side: put the camera west of the
        // island looking east toward marker 22's back.
        let m = &w.markers[22];
        let p = m.center - m.normal * 3.0;
        let pose = Pose::level(Pt3::new(p.x, p.y, 3.0), 0.0);
        assert!(obs.observe(&w, &pose, &mut rng()).iter().all(|d| d.id != 22));
        // Same spot but the marker turned around would face us: check the facing test directly.
        assert!(m.normal.dot(&(pose.position - m.center)) < 0.0);
    }

    /// A level pose at `from`, looking at `target`.
    fn look_at(from: Pt3, target: &Pt3) -> Pose {
        let d = target - from;
        Pose::level(from, d.y.atan2(d.x))
    }

    #[test]
    fn marker_behind_a_rack_is_not_seen() {
        let w = world();
        let obs = ProjectedObserver::new(&crate::sim::settings::fixtures::camera());
        // Marker 17 is on the west wall facing east. From just east of the centre
        // island, at marker height, the island's middle rack (y 6.75–8.25) stands
        // in the line of sight; from just west of the island nothing does.
        let m = &w.markers[17];
        let blocked = look_at(Pt3::new(6.2, 7.5, m.center.z), &m.center);
        let clear = look_at(Pt3::new(3.5, 7.5, m.center.z), &m.center);
        assert!(w.occluded(&blocked.position, &m.center), "the island is in the way");
        assert!(!w.occluded(&clear.position, &m.center));
        assert!(!obs.observe(&w, &blocked, &mut rng()).iter().any(|d| d.id == 17));
        assert!(obs.observe(&w, &clear, &mut rng()).iter().any(|d| d.id == 17));
        // Without the island the far view would see it: it is occlusion, not size.
        let far = Detection {
            id: 17,
            corners: m.corners.map(|c| {
                let p = obs.camera.project(&obs.camera.pose(&blocked), &c).unwrap();
                [p.u, p.v]
            }),
        };
        assert!(far.min_side() > crate::sim::settings::fixtures::camera().min_side_px);
    }

    #[test]
    fn too_small_or_outside_is_not_seen() {
        let w = world();
        let mut cfg = crate::sim::settings::fixtures::camera();
        let pose = facing_pose(&w, 22, 2.0);
        cfg.min_side_px = 200.0;
        assert!(ProjectedObserver::new(&cfg).observe(&w, &pose, &mut rng()).iter().all(|d| d.id != 22));
        // Turned 40° away: the marker leaves the 70° field of view.
        let mut turned = pose;
        turned.yaw_rad += 40f64.to_radians();
        assert!(ProjectedObserver::new(&crate::sim::settings::fixtures::camera()).observe(&w, &turned, &mut rng()).iter().all(|d| d.id != 22));
    }

    #[test]
    fn grazing_angle_is_not_seen() {
        let w = world();
        let obs = ProjectedObserver::new(&crate::sim::settings::fixtures::camera());
        let m = &w.markers[22];
        // 80° off the marker's normal, looking at it.
        let a = 80f64.to_radians();
        let right = (-m.normal).cross(&Vec3::z());
        let p = m.center + (m.normal * a.cos() + right * a.sin()) * 2.0;
        let dir = m.center - p;
        let pose = Pose::level(Pt3::new(p.x, p.y, m.center.z), dir.y.atan2(dir.x));
        assert!(obs.observe(&w, &pose, &mut rng()).iter().all(|d| d.id != 22));
    }

    #[test]
    fn noise_and_dropout() {
        let w = world();
        let pose = facing_pose(&w, 22, 2.0);
        let clean = ProjectedObserver::new(&crate::sim::settings::fixtures::camera()).observe(&w, &pose, &mut rng());
        let noisy = ProjectedObserver::new(&CameraConfig { pixel_noise_px: 1.0, ..crate::sim::settings::fixtures::camera() }).observe(&w, &pose, &mut rng());
        let (a, b) = (&clean[0], &noisy[0]);
        let dev = (a.corners[0][0] - b.corners[0][0]).abs();
        assert!(dev > 0.0 && dev < 6.0);
        let drop = ProjectedObserver::new(&CameraConfig { dropout: 0.999999, ..crate::sim::settings::fixtures::camera() });
        assert!(drop.observe(&w, &pose, &mut rng()).is_empty());
    }
}
