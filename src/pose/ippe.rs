//! Planar pose from one marker: IPPE, "Infinitesimal Plane-based Pose
//! Estimation" (Collins & Bartoli, IJCV 2014), the method behind OpenCV's
//! `SOLVEPNP_IPPE` / `SOLVEPNP_IPPE_SQUARE`.
//!
//! The steps: the homography from the marker plane to normalised image
//! coordinates (exact for four points); its Jacobian at the plane origin and
//! the image of that origin; from those, the two rotations that explain the
//! local affine warp (a plane seen at a slant is ambiguous between two tilts);
//! for each rotation, the translation by linear least squares on the rays.
//! Written from the paper's Algorithm 1; no code is taken from OpenCV.
//!
//! Owns: the closed-form solutions, unrefined. Must not: choose between them
//! or refine (that is `pose::estimate` and `refine`), or know about drones.

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector3};

use crate::sim::geometry::Rot3;

/// A camera pose candidate: a plane point `X` (z = 0) maps to the optical
/// frame as `R X + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanePose {
    pub rot: Rot3,
    pub t: Vector3<f64>,
}

/// The homography `H` (h22 = 1) mapping plane points `obj` to image points
/// `img`, from four correspondences; `None` when three points are collinear.
pub fn homography4(obj: &[[f64; 2]; 4], img: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for k in 0..4 {
        let ([x, y], [u, v]) = (obj[k], img[k]);
        let (r, s) = (2 * k, 2 * k + 1);
        a[(r, 0)] = x;
        a[(r, 1)] = y;
        a[(r, 2)] = 1.0;
        a[(r, 6)] = -u * x;
        a[(r, 7)] = -u * y;
        b[r] = u;
        a[(s, 3)] = x;
        a[(s, 4)] = y;
        a[(s, 5)] = 1.0;
        a[(s, 6)] = -v * x;
        a[(s, 7)] = -v * y;
        b[s] = v;
    }
    let h = a.lu().solve(&b)?;
    if !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0))
}

/// The two IPPE rotations from the Jacobian `j` of the plane → image
/// homography at the plane origin and the origin's image `v` (normalised
/// coordinates). `None` when `j` is (nearly) singular: the plane seen edge-on.
pub fn rotations(j: &Matrix2<f64>, v: [f64; 2]) -> Option<[Rot3; 2]> {
    let [p, q] = v;
    // Rv turns the optical axis onto the ray through v.
    let nv = (p * p + q * q).sqrt();
    let rv = if nv < 1e-300 {
        Matrix3::identity()
    } else {
        let s = (nv * nv + 1.0).sqrt();
        let (cos, sin) = (1.0 / s, nv / s);
        let k = Matrix3::new(0.0, 0.0, p / nv, 0.0, 0.0, q / nv, -p / nv, -q / nv, 0.0);
        Matrix3::identity() + k * sin + k * k * (1.0 - cos)
    };
    // B = [I | -v] · Rv[:, 0..2]; A = B⁻¹ J.
    let bm = Matrix2::new(rv[(0, 0)] - p * rv[(2, 0)], rv[(0, 1)] - p * rv[(2, 1)], rv[(1, 0)] - q * rv[(2, 0)], rv[(1, 1)] - q * rv[(2, 1)]);
    let a = bm.try_inverse()? * j;
    // Largest singular value of A.
    let (b00, b01, b11) = (a[(0, 0)].powi(2) + a[(0, 1)].powi(2), a[(0, 0)] * a[(1, 0)] + a[(0, 1)] * a[(1, 1)], a[(1, 0)].powi(2) + a[(1, 1)].powi(2));
    let gamma = (0.5 * (b00 + b11 + ((b00 - b11).powi(2) + 4.0 * b01 * b01).sqrt())).sqrt();
    // The smaller singular value over the larger is the cosine of the plane's
    // slant; below 1e-6 (89.99994°) the plane is seen edge-on and its depth is
    // undetermined.
    let det = a.determinant().abs();
    if !(gamma.is_finite() && gamma > 0.0) || det.is_nan() || det <= 1e-6 * gamma * gamma {
        return None;
    }
    let r22 = a / gamma;
    // Complete the two columns to orthonormal 3-vectors: the third components
    // b satisfy b bᵀ = I - R22ᵀ R22, up to a sign — the two solutions.
    let h = Matrix2::identity() - r22.transpose() * r22;
    let b0 = h[(0, 0)].max(0.0).sqrt();
    let b1 = h[(1, 1)].max(0.0).sqrt().copysign(if h[(0, 1)] < 0.0 { -1.0 } else { 1.0 });
    let make = |sign: f64| {
        let c0 = Vector3::new(r22[(0, 0)], r22[(1, 0)], sign * b0);
        let c1 = Vector3::new(r22[(0, 1)], r22[(1, 1)], sign * b1);
        let local = Matrix3::from_columns(&[c0, c1, c0.cross(&c1)]);
        let mut r = Rot3::from_matrix_unchecked(rv * local);
        r.renormalize();
        r
    };
    let out = [make(1.0), make(-1.0)];
    out.iter().all(|r| r.matrix().iter().all(|x| x.is_finite())).then_some(out)
}

/// The translation that best puts `R X_k + t` on the rays through the
/// normalised image points `img` (linear least squares on the cross product
/// of ray and point); `None` when the normal equations are singular.
pub fn translation(rot: &Rot3, obj: &[[f64; 2]], img: &[[f64; 2]]) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (o, &[x, y]) in obj.iter().zip(img) {
        let p = rot * Vector3::new(o[0], o[1], 0.0);
        // Rows [1, 0, -x] and [0, 1, -y], right-hand sides x p_z - p_x and y p_z - p_y.
        let (bx, by) = (x * p.z - p.x, y * p.z - p.y);
        ata[(0, 0)] += 1.0;
        ata[(1, 1)] += 1.0;
        ata[(0, 2)] -= x;
        ata[(1, 2)] -= y;
        ata[(2, 2)] += x * x + y * y;
        atb += Vector3::new(bx, by, -x * bx - y * by);
    }
    ata[(2, 0)] = ata[(0, 2)];
    ata[(2, 1)] = ata[(1, 2)];
    let t = ata.cholesky()?.solve(&atb);
    t.iter().all(|v| v.is_finite()).then_some(t)
}

/// Both IPPE poses of a planar target with plane points `obj` (metres, any
/// origin) seen at normalised image points `img`. Fails on collinear points,
/// a plane seen edge-on, or non-finite input.
pub fn solve(obj: &[[f64; 2]; 4], img: &[[f64; 2]; 4]) -> Option<[PlanePose; 2]> {
    if !obj.iter().chain(img).flatten().all(|v| v.is_finite()) {
        return None;
    }
    // Work about the points' centroid at unit scale (a well-conditioned
    // homography), then move back: X = c + s X'.
    let c = obj.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / 4.0, a[1] + p[1] / 4.0]);
    let s = obj.iter().map(|p| (p[0] - c[0]).hypot(p[1] - c[1])).fold(0.0, f64::max);
    if !(s > 0.0 && s.is_finite()) {
        return None;
    }
    let unit = obj.map(|p| [(p[0] - c[0]) / s, (p[1] - c[1]) / s]);
    let h = homography4(&unit, img)?;
    // Jacobian of x(X) = (h00 X + h01 Y + h02) / (h20 X + h21 Y + 1) at 0, and x(0).
    let j = Matrix2::new(
        h[(0, 0)] - h[(2, 0)] * h[(0, 2)],
        h[(0, 1)] - h[(2, 1)] * h[(0, 2)],
        h[(1, 0)] - h[(2, 0)] * h[(1, 2)],
        h[(1, 1)] - h[(2, 1)] * h[(1, 2)],
    );
    let rots = rotations(&j, [h[(0, 2)], h[(1, 2)]])?;
    let mut out = [PlanePose { rot: Rot3::identity(), t: Vector3::zeros() }; 2];
    for (o, rot) in out.iter_mut().zip(rots) {
        // Translation in the centred frame, then t = t' - R c.
        let centred: Vec<[f64; 2]> = obj.iter().map(|p| [p[0] - c[0], p[1] - c[1]]).collect();
        let t = translation(&rot, &centred, img)?;
        *o = PlanePose { rot, t: t - rot * Vector3::new(c[0], c[1], 0.0) };
    }
    Some(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn project(pose: &PlanePose, obj: &[[f64; 2]; 4]) -> [[f64; 2]; 4] {
        obj.map(|o| {
            let q = pose.rot * Vector3::new(o[0], o[1], 0.0) + pose.t;
            [q.x / q.z, q.y / q.z]
        })
    }

    /// Frobenius distance of two rotations (≈ the angle between them when
    /// small; `angle_to` turns rounding above 1 in its acos into NaN).
    pub(crate) fn rot_dist(a: &Rot3, b: &Rot3) -> f64 {
        (a.matrix() - b.matrix()).norm()
    }

    const SQUARE: [[f64; 2]; 4] = [[-0.1, 0.1], [0.1, 0.1], [0.1, -0.1], [-0.1, -0.1]];

    #[test]
    fn one_of_the_two_solutions_is_the_true_pose() {
        for (k, (axis, angle, t)) in [
            (Vector3::new(1.0, 0.2, 0.0), 0.5, Vector3::new(0.1, -0.2, 2.0)),
            (Vector3::new(0.0, 1.0, 0.3), -0.9, Vector3::new(-0.4, 0.3, 3.5)),
            (Vector3::new(0.3, 0.3, 1.0), 2.5, Vector3::new(0.0, 0.0, 1.0)),
            (Vector3::new(1.0, 0.0, 0.0), 0.0, Vector3::new(0.0, 0.0, 0.7)),
        ]
        .into_iter()
        .enumerate()
        {
            let truth = PlanePose { rot: Rot3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle), t };
            let img = project(&truth, &SQUARE);
            let sols = solve(&SQUARE, &img).unwrap_or_else(|| panic!("case {k}"));
            let best =
                sols.iter().map(|s| (rot_dist(&s.rot, &truth.rot), (s.t - truth.t).norm())).fold((f64::MAX, f64::MAX), |a, b| if b.0 < a.0 { b } else { a });
            assert!(best.0 < 1e-9 && best.1 < 1e-9, "case {k}: {best:?}");
            // Both put the plane in front of the camera.
            assert!(sols.iter().all(|s| s.t.z > 0.0), "case {k}");
        }
    }

    #[test]
    fn an_off_centre_rectangle_works_too() {
        let obj = [[1.0, 2.5], [1.4, 2.5], [1.4, 2.2], [1.0, 2.2]];
        let truth = PlanePose { rot: Rot3::from_euler_angles(0.3, -0.2, 0.1), t: Vector3::new(-1.2, -2.0, 4.0) };
        let img = project(&truth, &obj);
        let sols = solve(&obj, &img).unwrap();
        assert!(sols.iter().any(|s| rot_dist(&s.rot, &truth.rot) < 1e-9 && (s.t - truth.t).norm() < 1e-9));
    }

    #[test]
    fn degenerate_input_gives_none() {
        let line = [[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.3, 0.0]];
        assert!(solve(&SQUARE, &line).is_none(), "collinear image points");
        assert!(solve(&line, &SQUARE).is_none(), "collinear plane points");
        assert!(solve(&[[0.0; 2]; 4], &SQUARE).is_none());
        let mut nan = SQUARE;
        nan[1][0] = f64::NAN;
        assert!(solve(&SQUARE, &nan).is_none());
        assert!(solve(&nan, &SQUARE).is_none());
        assert!(rotations(&Matrix2::zeros(), [0.0, 0.0]).is_none());
    }
}
