//! The drone's camera: an ideal pinhole (no distortion) rigidly mounted at the
//! drone's centre, looking along the body's forward axis tilted by the mount pitch.
//!
//! Pixel coordinates follow OpenCV: the centre of the top-left pixel is (0, 0), u
//! grows right and v down, so the image spans [-0.5, w - 0.5] × [-0.5, h - 0.5]
//! and the principal point of a centred optical axis is ((w-1)/2, (h-1)/2).

use crate::sim::settings::CameraConfig;

use super::geometry::{Pose, Pt3, Rot3, Vec3};

/// Intrinsics and mount of the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub width_px: u32,
    pub height_px: u32,
    /// Focal lengths in pixels (square pixels: fx = fy).
    pub fx: f64,
    pub fy: f64,
    /// Principal point.
    pub cx: f64,
    pub cy: f64,
    /// Body → camera-optical rotation (columns: camera x, y, z in body axes).
    body_to_optical: Rot3,
}

/// A world point seen by the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    pub u: f64,
    pub v: f64,
    /// Depth along the optical axis (m); > 0 in front of the camera.
    pub depth: f64,
}

/// Camera placement in the world for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPose {
    pub center: Pt3,
    /// Optical → world rotation.
    pub rot: Rot3,
}

impl Camera {
    pub fn new(cfg: &CameraConfig) -> Camera {
        let [w, h] = cfg.resolution_px;
        let fx = (w as f64 / 2.0) / (cfg.hfov_deg.to_radians() / 2.0).tan();
        Camera::with_intrinsics([w, h], [fx, fx], [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0], cfg.mount_pitch_deg)
    }

    /// A camera of the given size, focal lengths and principal point (pixels,
    /// as a calibration states them), mounted like the simulated one: at the
    /// drone's centre, looking along the body's forward axis pitched by
    /// `mount_pitch_deg` (negative looks down).
    pub fn with_intrinsics([w, h]: [u32; 2], [fx, fy]: [f64; 2], [cx, cy]: [f64; 2], mount_pitch_deg: f64) -> Camera {
        // Body (x fwd, y left, z up) → optical (x right, y down, z fwd), then the
        // mount pitch about the body's y axis (positive = up, like the drone's pitch).
        let axes = Rot3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, //
            -1.0, 0.0, 0.0, //
            0.0, -1.0, 0.0,
        ));
        let mount = Rot3::from_axis_angle(&Vec3::y_axis(), -mount_pitch_deg.to_radians());
        Camera { width_px: w, height_px: h, fx, fy, cx, cy, body_to_optical: mount * axes }
    }

    /// Where the camera is and how it is turned when the drone has `pose`.
    pub fn pose(&self, pose: &Pose) -> CameraPose {
        CameraPose { center: pose.position, rot: pose.rotation() * self.body_to_optical }
    }

    /// A world point in the camera's optical frame.
    pub fn to_optical(cam: &CameraPose, p: &Pt3) -> Vec3 {
        cam.rot.inverse() * (p - cam.center)
    }

    /// Project a world point; `None` if it is not in front of the camera.
    pub fn project(&self, cam: &CameraPose, p: &Pt3) -> Option<Projection> {
        let q = Self::to_optical(cam, p);
        if q.z <= 1e-6 {
            return None;
        }
        Some(Projection { u: self.fx * q.x / q.z + self.cx, v: self.fy * q.y / q.z + self.cy, depth: q.z })
    }

    /// The world-frame direction of the ray through pixel (u, v).
    pub fn ray(&self, cam: &CameraPose, u: f64, v: f64) -> Vec3 {
        let d = Vec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0);
        (cam.rot * d).normalize()
    }

    /// Whether (u, v) lies at least `border` pixels inside the image.
    pub fn inside(&self, u: f64, v: f64, border: f64) -> bool {
        u >= border && v >= border && u <= self.width_px as f64 - 1.0 - border && v <= self.height_px as f64 - 1.0 - border
    }

    /// Vertical field of view in degrees (follows from the horizontal one and the aspect).
    pub fn vfov_deg(&self) -> f64 {
        2.0 * ((self.height_px as f64 / 2.0) / self.fy).atan().to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(pitch: f64) -> CameraConfig {
        CameraConfig { resolution_px: [640, 480], hfov_deg: 90.0, mount_pitch_deg: pitch, ..CameraConfig::default() }
    }

    #[test]
    fn optical_axis_hits_principal_point() {
        let cam = Camera::new(&cfg(0.0));
        assert!((cam.fx - 320.0).abs() < 1e-9, "hfov 90° on 640 px → f = 320");
        for yaw in [0.0f64, 37.0, 200.0] {
            let pose = Pose::level(Pt3::new(2.0, 3.0, 1.5), yaw.to_radians());
            let cp = cam.pose(&pose);
            let fwd = pose.rotation() * Vec3::x();
            let p = cam.project(&cp, &(pose.position + fwd * 4.0)).unwrap();
            assert!((p.u - cam.cx).abs() < 1e-9 && (p.v - cam.cy).abs() < 1e-9);
            assert!((p.depth - 4.0).abs() < 1e-9);
        }
    }

    #[test]
    fn image_axes_and_behind() {
        let cam = Camera::new(&cfg(0.0));
        let pose = Pose::level(Pt3::new(0.0, 0.0, 1.0), 0.0);
        let cp = cam.pose(&pose);
        // A point to the drone's left (+y) appears left of centre; above appears up.
        let left = cam.project(&cp, &Pt3::new(5.0, 1.0, 1.0)).unwrap();
        assert!(left.u < cam.cx);
        let up = cam.project(&cp, &Pt3::new(5.0, 0.0, 2.0)).unwrap();
        assert!(up.v < cam.cy);
        assert!(cam.project(&cp, &Pt3::new(-5.0, 0.0, 1.0)).is_none(), "behind the camera");
    }

    #[test]
    fn mount_pitch_down_moves_horizon_up() {
        let cam = Camera::new(&cfg(-20.0));
        let cp = cam.pose(&Pose::level(Pt3::new(0.0, 0.0, 1.0), 0.0));
        // A point straight ahead at camera height now sits above the image centre.
        let p = cam.project(&cp, &Pt3::new(5.0, 0.0, 1.0)).unwrap();
        assert!(p.v < cam.cy - 100.0);
        // And the optical axis points 20° down.
        let ray = cam.ray(&cp, cam.cx, cam.cy);
        assert!((ray.z.asin().to_degrees() + 20.0).abs() < 1e-9);
    }

    #[test]
    fn ray_and_projection_round_trip() {
        let cam = Camera::new(&cfg(-10.0));
        let pose = Pose { position: Pt3::new(4.0, 6.0, 1.7), yaw_rad: 1.1, pitch_rad: 0.05, roll_rad: -0.03 };
        let cp = cam.pose(&pose);
        for (u, v) in [(10.0, 20.0), (320.0, 240.0), (600.0, 470.0)] {
            let p = cp.center + cam.ray(&cp, u, v) * 3.3;
            let q = cam.project(&cp, &p).unwrap();
            assert!((q.u - u).abs() < 1e-9 && (q.v - v).abs() < 1e-9);
        }
        assert!(cam.inside(3.0, 3.0, 3.0) && !cam.inside(2.9, 100.0, 3.0) && !cam.inside(100.0, 477.0, 3.0));
        assert!((cam.vfov_deg() - 73.74).abs() < 0.01);
    }
}
