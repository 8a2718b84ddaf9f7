//! Geometric primitives: drone poses and oriented boxes (rack volumes) with the
//! segment test used for occlusion and collision.

use nalgebra::{Point3, Rotation3, Vector3};

use crate::angle::wrap_deg_360;

pub type Vec3 = Vector3<f64>;
pub type Pt3 = Point3<f64>;
pub type Rot3 = Rotation3<f64>;

/// A drone pose in the world frame. Angles follow aviation conventions on the
/// body frame (x forward, y left, z up): yaw counter-clockwise from +x, pitch
/// positive nose-up, roll positive right-side-down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Pt3,
    pub yaw_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
}

impl Pose {
    pub fn level(position: Pt3, yaw_rad: f64) -> Self {
        Pose { position, yaw_rad, pitch_rad: 0.0, roll_rad: 0.0 }
    }

    /// Body → world rotation: `Rz(yaw) · Ry(-pitch) · Rx(roll)` (a positive
    /// rotation about the left-pointing y axis would lower the nose).
    pub fn rotation(&self) -> Rot3 {
        Rot3::from_axis_angle(&Vec3::z_axis(), self.yaw_rad)
            * Rot3::from_axis_angle(&Vec3::y_axis(), -self.pitch_rad)
            * Rot3::from_axis_angle(&Vec3::x_axis(), self.roll_rad)
    }

    /// Yaw in degrees, wrapped to [0, 360).
    pub fn yaw_deg(&self) -> f64 {
        wrap_deg_360(self.yaw_rad.to_degrees())
    }
}

/// An oriented box: centre, three orthonormal axes and the half extent along each.
#[derive(Debug, Clone, PartialEq)]
pub struct Obb {
    pub center: Pt3,
    pub axes: [Vec3; 3],
    pub half: [f64; 3],
}

impl Obb {
    /// The same box grown by `margin` on every side.
    pub fn inflated(&self, margin: f64) -> Obb {
        Obb { center: self.center, axes: self.axes, half: self.half.map(|h| h + margin) }
    }

    pub fn contains(&self, p: &Pt3) -> bool {
        let d = p - self.center;
        (0..3).all(|i| d.dot(&self.axes[i]).abs() <= self.half[i])
    }

    /// Whether the segment `a + t (b - a)`, `t ∈ [0, t_max]`, meets the box
    /// (slab method in the box's frame).
    pub fn hits_segment(&self, a: &Pt3, b: &Pt3, t_max: f64) -> bool {
        let o = a - self.center;
        let dir = b - a;
        let (mut t0, mut t1) = (0.0f64, t_max);
        for i in 0..3 {
            let oi = o.dot(&self.axes[i]);
            let di = dir.dot(&self.axes[i]);
            let h = self.half[i];
            if di.abs() < 1e-15 {
                if oi.abs() > h {
                    return false;
                }
                continue;
            }
            let (mut ta, mut tb) = ((-h - oi) / di, (h - oi) / di);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
            if t0 > t1 {
                return false;
            }
        }
        true
    }

    /// The eight corners (for rendering and overlap checks).
    pub fn corners(&self) -> [Pt3; 8] {
        let mut out = [self.center; 8];
        for (k, c) in out.iter_mut().enumerate() {
            let s = |bit: usize| if k & (1 << bit) != 0 { 1.0 } else { -1.0 };
            *c = self.center + self.axes[0] * (s(0) * self.half[0]) + self.axes[1] * (s(1) * self.half[1]) + self.axes[2] * (s(2) * self.half[2]);
        }
        out
    }
}

/// Whether two z-extruded boxes (axes[2] = +z for both) overlap in the floor plan,
/// by the separating-axis test on their footprints.
pub fn footprints_overlap(a: &Obb, b: &Obb) -> bool {
    let axes = [a.axes[0], a.axes[1], b.axes[0], b.axes[1]];
    let d = b.center - a.center;
    for ax in axes {
        let ax = Vec3::new(ax.x, ax.y, 0.0);
        let ra = a.half[0] * a.axes[0].dot(&ax).abs() + a.half[1] * a.axes[1].dot(&ax).abs();
        let rb = b.half[0] * b.axes[0].dot(&ax).abs() + b.half[1] * b.axes[1].dot(&ax).abs();
        if Vec3::new(d.x, d.y, 0.0).dot(&ax).abs() >= ra + rb - 1e-9 {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Obb {
        Obb { center: Pt3::new(0.0, 0.0, 0.0), axes: [Vec3::x(), Vec3::y(), Vec3::z()], half: [1.0, 1.0, 1.0] }
    }

    #[test]
    fn segment_hits_and_misses() {
        let b = unit_box();
        assert!(b.hits_segment(&Pt3::new(-3.0, 0.0, 0.0), &Pt3::new(3.0, 0.0, 0.0), 1.0));
        assert!(!b.hits_segment(&Pt3::new(-3.0, 2.0, 0.0), &Pt3::new(3.0, 2.0, 0.0), 1.0));
        // Stops short of the box.
        assert!(!b.hits_segment(&Pt3::new(-3.0, 0.0, 0.0), &Pt3::new(-1.5, 0.0, 0.0), 1.0));
        // Diagonal through a corner region.
        assert!(b.hits_segment(&Pt3::new(-2.0, -2.0, 0.0), &Pt3::new(2.0, 2.0, 0.0), 1.0));
        assert!(b.contains(&Pt3::new(0.5, -0.9, 0.99)));
        assert!(!b.inflated(0.0).contains(&Pt3::new(1.1, 0.0, 0.0)));
        assert!(b.inflated(0.2).contains(&Pt3::new(1.1, 0.0, 0.0)));
    }

    #[test]
    fn rotation_conventions() {
        // Yaw 90°: body forward points to world +y.
        let p = Pose::level(Pt3::origin(), 90f64.to_radians());
        let f = p.rotation() * Vec3::x();
        assert!((f - Vec3::y()).norm() < 1e-12);
        // Pitch +10° (nose up): forward gains +z.
        let p = Pose { position: Pt3::origin(), yaw_rad: 0.0, pitch_rad: 10f64.to_radians(), roll_rad: 0.0 };
        assert!((p.rotation() * Vec3::x()).z > 0.17);
        // Roll +10° (right side down): the left axis gains +z.
        let p = Pose { position: Pt3::origin(), yaw_rad: 0.0, pitch_rad: 0.0, roll_rad: 10f64.to_radians() };
        assert!((p.rotation() * Vec3::y()).z > 0.17);
    }

    #[test]
    fn footprint_overlap() {
        let a = unit_box();
        let mut b = unit_box();
        b.center = Pt3::new(1.5, 0.0, 0.0);
        assert!(footprints_overlap(&a, &b));
        b.center = Pt3::new(2.5, 0.0, 0.0);
        assert!(!footprints_overlap(&a, &b));
        // A 45° box whose corner pokes into `a`.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let c = Obb { center: Pt3::new(2.3, 0.0, 0.0), axes: [Vec3::new(s, s, 0.0), Vec3::new(-s, s, 0.0), Vec3::z()], half: [1.0, 1.0, 1.0] };
        assert!(footprints_overlap(&a, &c));
        assert_eq!(a.corners().len(), 8);
    }
}
