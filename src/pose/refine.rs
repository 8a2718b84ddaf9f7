//! Levenberg–Marquardt on the reprojection error: the world → optical pose
//! `X_c = R X_w + t` that minimises the sum of squared pixel residuals of all
//! given corners, from a starting pose (IPPE's, see `pose::estimate`).
//!
//! Parametrisation: a rotation increment on the left, `R ← exp([ω]×) R`, and
//! `t ← t + τ`, so the six unknowns are (ω, τ) about the current pose and the
//! Jacobian of a point is `∂π/∂X_c · [-[R X_w]× | I]`. Damping is Marquardt's
//! (the normal matrix's diagonal scaled by λ); a step is taken only if it
//! lowers the cost and keeps every point in front of the camera.
//!
//! Owns: the pinhole projection in the pose's own terms (the same model as
//! `sim::camera`: `u = fx x/z + cx`, `v = fy y/z + cy`) and the iteration.
//! Must not: choose starting poses or know about markers or drones.

use nalgebra::{Matrix6, Vector3, Vector6};

use crate::sim::geometry::{Pt3, Rot3};

/// Pinhole intrinsics (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// A world → optical-frame pose: `X_c = rot · X_w + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldPose {
    pub rot: Rot3,
    pub t: Vector3<f64>,
}

/// One correspondence: a world point and its pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corr {
    pub world: Pt3,
    pub px: [f64; 2],
}

/// Smallest depth (m) a point may have in front of the camera (as
/// `sim::camera::Camera::project`).
pub const MIN_DEPTH_M: f64 = 1e-6;

/// Iteration limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    pub max_iters: usize,
    /// Stop when the step's largest component (rad or m) falls below this (or
    /// the cost falls by less than 1e-12 of itself: about 1e-13 px of RMS,
    /// far below where OpenCV's LM stops).
    pub step_tol: f64,
}

impl Default for LmOptions {
    /// 20 iterations: from IPPE's start on noise-free corners the error is
    /// at rounding level within a few; with 1 px noise on a marker a few
    /// pixels wide, Gauss–Newton converges only linearly (large residuals),
    /// by a factor of about ten per step, and the parity fixture needs up to
    /// 18 to reach rounding level (fewer to the stop rule). 1e-12 (rad or m) is far
    /// below any pose difference that matters and above rounding noise.
    fn default() -> Self {
        LmOptions { max_iters: 20, step_tol: 1e-12 }
    }
}

impl Intrinsics {
    /// Pixel of `X_c`, or `None` behind the camera.
    pub fn project(&self, xc: &Vector3<f64>) -> Option<[f64; 2]> {
        (xc.z > MIN_DEPTH_M).then(|| [self.fx * xc.x / xc.z + self.cx, self.fy * xc.y / xc.z + self.cy])
    }

    /// Normalised image coordinates of a pixel.
    pub fn normalise(&self, px: [f64; 2]) -> [f64; 2] {
        [(px[0] - self.cx) / self.fx, (px[1] - self.cy) / self.fy]
    }
}

/// Sum of squared pixel residuals of `pose` over `corrs`; `None` if a point is
/// behind the camera or the result is not finite.
pub fn cost(k: &Intrinsics, pose: &WorldPose, corrs: &[Corr]) -> Option<f64> {
    let mut s = 0.0;
    for c in corrs {
        let p = k.project(&(pose.rot * c.world.coords + pose.t))?;
        s += (p[0] - c.px[0]).powi(2) + (p[1] - c.px[1]).powi(2);
    }
    s.is_finite().then_some(s)
}

/// Refine `start` over `corrs`; returns the refined pose and its cost (sum of
/// squared pixel residuals). `None` if the start itself has a point behind the
/// camera or a non-finite cost. Never worse than `start`.
pub fn refine(k: &Intrinsics, start: WorldPose, corrs: &[Corr], opts: LmOptions) -> Option<(WorldPose, f64)> {
    cost(k, &start, corrs)?;
    // Rotate about the points' centroid: `X_c = R (X_w - m) + t_m` with
    // `t_m = R m + t`. About the world origin, metres away, every rotation
    // step drags a large translation with it and the normal matrix is badly
    // conditioned (LM then crawls along the valley: 100+ iterations).
    let n = corrs.len().max(1) as f64;
    let m = corrs.iter().fold(Vector3::zeros(), |a, c| a + c.world.coords) / n;
    let local: Vec<Corr> = corrs.iter().map(|c| Corr { world: Pt3::from(c.world.coords - m), px: c.px }).collect();
    let (pose, _) = refine_about_origin(k, WorldPose { rot: start.rot, t: start.t + start.rot * m }, &local, opts)?;
    let back = WorldPose { rot: pose.rot, t: pose.t - pose.rot * m };
    // Never worse than the start, measured as the caller measures it.
    let c_start = cost(k, &start, corrs)?;
    match cost(k, &back, corrs) {
        Some(cb) if cb < c_start => Some((back, cb)),
        _ => Some((start, c_start)),
    }
}

fn refine_about_origin(k: &Intrinsics, start: WorldPose, corrs: &[Corr], opts: LmOptions) -> Option<(WorldPose, f64)> {
    let mut pose = start;
    let mut c = cost(k, &pose, corrs)?;
    let mut lambda = 1e-3;
    for _ in 0..opts.max_iters {
        if c == 0.0 {
            break;
        }
        let mut h = Matrix6::<f64>::zeros();
        let mut g = Vector6::<f64>::zeros();
        for cr in corrs {
            let rx = pose.rot * cr.world.coords;
            let xc = rx + pose.t;
            let iz = 1.0 / xc.z;
            let (x, y) = (xc.x * iz, xc.y * iz);
            let r = [k.fx * x + k.cx - cr.px[0], k.fy * y + k.cy - cr.px[1]];
            // ∂(u, v)/∂X_c.
            let du = Vector3::new(k.fx * iz, 0.0, -k.fx * x * iz);
            let dv = Vector3::new(0.0, k.fy * iz, -k.fy * y * iz);
            for (d, res) in [(du, r[0]), (dv, r[1])] {
                // ∂X_c/∂ω = -[R X_w]×, so dᵀ(-[rx]×) = (rx × d)ᵀ.
                let jw = rx.cross(&d);
                let row = Vector6::new(jw.x, jw.y, jw.z, d.x, d.y, d.z);
                h += row * row.transpose();
                g += row * res;
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = h;
            for i in 0..6 {
                a[(i, i)] += lambda * h[(i, i)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = chol.solve(&(-g));
            if !step.iter().all(|v| v.is_finite()) {
                return Some((pose, c));
            }
            let w = Vector3::new(step[0], step[1], step[2]);
            let mut rot = Rot3::new(w) * pose.rot;
            rot.renormalize();
            let cand = WorldPose { rot, t: pose.t + Vector3::new(step[3], step[4], step[5]) };
            match cost(k, &cand, corrs) {
                Some(nc) if nc < c => {
                    // Converged: a negligible step, or a decrease at rounding level.
                    let small = step.amax() < opts.step_tol || c - nc <= 1e-12 * c;
                    pose = cand;
                    c = nc;
                    lambda = (lambda / 10.0).max(1e-12);
                    improved = !small;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    Some((pose, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k() -> Intrinsics {
        Intrinsics { fx: 300.0, fy: 300.0, cx: 159.5, cy: 119.5 }
    }

    fn scene() -> (WorldPose, Vec<Corr>) {
        let truth = WorldPose { rot: Rot3::from_euler_angles(0.2, -0.4, 1.0), t: Vector3::new(0.3, -0.1, 3.0) };
        let pts = [
            Pt3::new(0.0, 0.0, 0.0),
            Pt3::new(0.2, 0.0, 0.0),
            Pt3::new(0.2, 0.2, 0.0),
            Pt3::new(0.0, 0.2, 0.0),
            Pt3::new(1.0, 0.5, 0.3),
            Pt3::new(1.2, 0.5, 0.3),
            Pt3::new(1.2, 0.5, 0.1),
            Pt3::new(1.0, 0.5, 0.1),
        ];
        let corrs = pts.iter().map(|p| Corr { world: *p, px: k().project(&(truth.rot * p.coords + truth.t)).unwrap() }).collect();
        (truth, corrs)
    }

    #[test]
    fn converges_to_the_true_pose_from_a_perturbed_start() {
        let (truth, corrs) = scene();
        let start = WorldPose { rot: Rot3::new(Vector3::new(0.05, -0.03, 0.04)) * truth.rot, t: truth.t + Vector3::new(0.05, 0.05, -0.2) };
        let c0 = cost(&k(), &start, &corrs).unwrap();
        let (p, c) = refine(&k(), start, &corrs, LmOptions::default()).unwrap();
        assert!(c < 1e-18 && c < c0, "{c} from {c0}");
        assert!(crate::pose::ippe::tests::rot_dist(&p.rot, &truth.rot) < 1e-10 && (p.t - truth.t).norm() < 1e-10);
    }

    #[test]
    fn never_worse_than_the_start_and_refuses_points_behind() {
        let (truth, mut corrs) = scene();
        for c in &mut corrs {
            c.px[0] += 0.7;
        }
        let c0 = cost(&k(), &truth, &corrs).unwrap();
        let (_, c) = refine(&k(), truth, &corrs, LmOptions::default()).unwrap();
        assert!(c <= c0);
        let behind = WorldPose { rot: truth.rot, t: -truth.t * 3.0 };
        assert!(refine(&k(), behind, &corrs, LmOptions::default()).is_none());
        let nan = [Corr { world: Pt3::new(f64::NAN, 0.0, 0.0), px: [1.0, 1.0] }];
        assert!(refine(&k(), truth, &nan, LmOptions::default()).is_none());
        // Zero iterations: the start comes back unchanged.
        let (p, _) = refine(&k(), truth, &corrs, LmOptions { max_iters: 0, step_tol: 0.0 }).unwrap();
        assert!(p.rot == truth.rot && (p.t - truth.t).norm() < 1e-12);
    }

    /// Points 10 m from the world origin with large (1 px on a 10 px
    /// marker) residuals: rotating about the origin coupled every rotation
    /// step to a 10 m lever arm and LM needed over 20 iterations; about the
    /// points' centroid 20 reach what 500 do.
    #[test]
    fn converges_within_the_default_iterations_far_from_the_origin() {
        let off = Vector3::new(8.0, 6.0, 1.9);
        let truth = WorldPose { rot: Rot3::from_euler_angles(1.3, 0.2, -0.7), t: Vector3::new(0.1, 0.05, 3.0) };
        let truth = WorldPose { rot: truth.rot, t: truth.t - truth.rot * off };
        let noise = [[0.9, -1.1], [-0.7, 0.4], [1.2, 0.8], [-0.5, -1.3]];
        let square = [[-0.1, 0.1], [0.1, 0.1], [0.1, -0.1], [-0.1, -0.1]];
        let corrs: Vec<Corr> = square
            .iter()
            .zip(noise)
            .map(|(s, e)| {
                let w = Pt3::from(off + Vector3::new(s[0], 0.0, s[1]));
                let p = k().project(&(truth.rot * w.coords + truth.t)).unwrap();
                Corr { world: w, px: [p[0] + e[0], p[1] + e[1]] }
            })
            .collect();
        let (_, c20) = refine(&k(), truth, &corrs, LmOptions::default()).unwrap();
        let (_, c500) = refine(&k(), truth, &corrs, LmOptions { max_iters: 500, step_tol: 0.0 }).unwrap();
        assert!(c20 - c500 <= 1e-9 * c500, "20 iterations: {c20}, 500: {c500}");
    }
}
