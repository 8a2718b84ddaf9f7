//! A plane-to-image homography from four point pairs (the marker's corners), and
//! its inverse: what maps the rack face (metres) into the frame and back.
//!
//! Must not: know about racks or images (it maps points).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// `H` with image ≅ H · (X, Y, 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    h: Matrix3<f64>,
    inv: Matrix3<f64>,
}

impl Homography {
    /// The homography taking `plane[k]` to `image[k]` (k = 0…3, no three collinear),
    /// or `None` when the points are degenerate or not finite.
    pub fn from_points(plane: &[[f64; 2]; 4], image: &[[f64; 2]; 4]) -> Option<Homography> {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SVector::<f64, 8>::zeros();
        for k in 0..4 {
            let ([x, y], [u, v]) = (plane[k], image[k]);
            a.set_row(2 * k, &nalgebra::RowSVector::<f64, 8>::from_row_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]));
            a.set_row(2 * k + 1, &nalgebra::RowSVector::<f64, 8>::from_row_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]));
            b[2 * k] = u;
            b[2 * k + 1] = v;
        }
        let sol = a.lu().solve(&b)?;
        if !sol.iter().all(|v| v.is_finite()) {
            return None;
        }
        let h = Matrix3::new(sol[0], sol[1], sol[2], sol[3], sol[4], sol[5], sol[6], sol[7], 1.0);
        let inv = h.try_inverse()?;
        Some(Homography { h, inv })
    }

    fn apply(m: &Matrix3<f64>, p: [f64; 2]) -> Option<[f64; 2]> {
        let q = m * Vector3::new(p[0], p[1], 1.0);
        if q.z.abs() < 1e-12 {
            return None;
        }
        Some([q.x / q.z, q.y / q.z])
    }

    /// Plane point → image point (`None` at the horizon).
    pub fn to_image(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        Self::apply(&self.h, p)
    }

    /// Image point → plane point (`None` at the horizon).
    pub fn to_plane(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        Self::apply(&self.inv, p)
    }

    /// Image pixels per plane unit² near plane point `p` (the local area scale).
    pub fn area_scale(&self, p: [f64; 2]) -> Option<f64> {
        let e = 1e-3;
        let (o, a, b) = (self.to_image(p)?, self.to_image([p[0] + e, p[1]])?, self.to_image([p[0], p[1] + e])?);
        let (ax, ay, bx, by) = (a[0] - o[0], a[1] - o[1], b[0] - o[0], b[1] - o[1]);
        Some((ax * by - ay * bx).abs() / (e * e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_its_four_points_and_back() {
        let plane = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let image = [[10.0, 20.0], [110.0, 25.0], [105.0, 130.0], [12.0, 118.0]];
        let h = Homography::from_points(&plane, &image).unwrap();
        for k in 0..4 {
            let q = h.to_image(plane[k]).unwrap();
            assert!((q[0] - image[k][0]).abs() < 1e-9 && (q[1] - image[k][1]).abs() < 1e-9);
            let p = h.to_plane(image[k]).unwrap();
            assert!((p[0] - plane[k][0]).abs() < 1e-9 && (p[1] - plane[k][1]).abs() < 1e-9);
        }
        // A pure scale of 100 px per unit has an area scale of 10,000.
        let s = Homography::from_points(&plane, &[[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]]).unwrap();
        assert!((s.area_scale([0.5, 0.5]).unwrap() - 1e4).abs() < 1e-3);
    }

    #[test]
    fn degenerate_points_give_none() {
        let plane = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(Homography::from_points(&plane, &[[0.0, 0.0]; 4]).is_none());
        assert!(Homography::from_points(&plane, &[[f64::NAN, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_none());
    }
}
