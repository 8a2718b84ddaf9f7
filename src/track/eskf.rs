//! The error-state Kalman filter (Solà, "Quaternion kinematics for the
//! error-state Kalman filter", 2017, §5 and §7), with the usual 15 error
//! states and a position + yaw fix as its measurement.
//!
//! - **Nominal state**: position p, velocity v (world), attitude q (body →
//!   world), accelerometer bias a_b and gyro bias ω_b; gravity g is known.
//! - **Error state** δx = [δp, δv, δθ, δa_b, δω_b] (15), the attitude error
//!   local (q_true = q ⊗ q{δθ}), as Solà's §5.3.
//! - **Propagation** (Solà eqs. 260 and 270, the IMU sample — delta-angle /
//!   delta-velocity form, `sim::imu` — held over Δt): `a = R(a_m − a_b) + g`,
//!   `p ← p + vΔt + ½aΔt² − ȧΔt³/12` (ȧ from the previous step's a: the
//!   position's share of the jerk that a held sample misses),
//!   `v ← v + aΔt`, `q ← q ⊗ q{(ω_m − ω_b)Δt}`; `P ← F P Fᵀ + Q` with
//!   `Q = diag(0, σ_an²Δt, σ_ωn²Δt, σ_aw²Δt, σ_ωw²Δt)` from the noise
//!   densities. `F` is applied by its 3×3 blocks (it is mostly identity),
//!   which keeps a step to about a thousand multiply-adds.
//! - **Fix update**: z = (x, y, z, yaw), h(x) = (p, yaw(R)), the yaw
//!   innovation wrapped to (−π, π]; Joseph-form covariance update; injection
//!   and the reset Jacobian `G = I − [½δθ]×` on the attitude block (Solà §7.2).
//! - **Gating**: a fix whose squared Mahalanobis distance `yᵀ S⁻¹ y` exceeds
//!   the threshold is rejected (not applied). [`chi2_4_quantile`] gives the
//!   threshold of a probability for the 4 degrees of freedom of a fix.
//!
//! Why not `adskalman`: it builds against this crate's nalgebra 0.35, but it
//! is a linear filter without control inputs — a fixed transition matrix and
//! additive state — while an ESKF needs the IMU as input, a per-step `F`,
//! the multiplicative attitude injection and reset, and a wrapped-angle
//! innovation; its dense generic algebra would also cost the per-step speed.
//!
//! Must not: read configuration, draw random numbers or know the simulation's
//! truth (scoring is `track::route`'s caller's).

use nalgebra::{Matrix3, Matrix4, SMatrix, UnitQuaternion, Vector3, Vector4};

/// 15 × 15 error-state covariance.
pub type Cov15 = SMatrix<f64, 15, 15>;
type Vec3 = Vector3<f64>;

/// Offsets of the error-state blocks.
pub const P: usize = 0;
pub const V: usize = 3;
pub const TH: usize = 6;
pub const AB: usize = 9;
pub const WB: usize = 12;

/// The nominal state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nominal {
    pub p: Vec3,
    pub v: Vec3,
    /// Body → world.
    pub q: UnitQuaternion<f64>,
    pub ab: Vec3,
    pub wb: Vec3,
}

impl Nominal {
    /// Heading (rad), counter-clockwise from +x: atan2(R₁₀, R₀₀).
    pub fn yaw(&self) -> f64 {
        let r = self.q.to_rotation_matrix();
        r[(1, 0)].atan2(r[(0, 0)])
    }
}

/// White-noise and random-walk densities the filter assumes (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    /// m/s²/√Hz and rad/s/√Hz.
    pub accel_noise: f64,
    pub gyro_noise: f64,
    /// m/s²/√s and rad/s/√s.
    pub accel_walk: f64,
    pub gyro_walk: f64,
}

/// One position + yaw fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    pub position: Vec3,
    pub yaw_rad: f64,
    /// Covariance of (x, y, z, yaw) in m² and rad².
    pub cov: Matrix4<f64>,
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FixOutcome {
    Applied {
        d2: f64,
    },
    Rejected {
        d2: f64,
    },
    /// The innovation covariance could not be inverted (a broken fix covariance).
    Singular,
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// `[v]×`.
fn skew(v: &Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The squared-distance threshold a χ² variable with 4 degrees of freedom
/// stays below with probability `prob` (CDF 1 − e^{−x/2}(1 + x/2), solved by
/// bisection). `prob` in (0, 1).
pub fn chi2_4_quantile(prob: f64) -> f64 {
    let cdf = |x: f64| 1.0 - (-x / 2.0).exp() * (1.0 + x / 2.0);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while cdf(hi) < prob && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < prob {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Eskf {
    pub x: Nominal,
    pub cov: Cov15,
    pub noise: ProcessNoise,
    /// Gravity in the world frame.
    pub g: Vec3,
    /// The previous step's world acceleration and length, for the position's
    /// jerk correction.
    prev_acc: Option<(Vec3, f64)>,
}

impl Eskf {
    pub fn new(x: Nominal, cov: Cov15, noise: ProcessNoise, g: Vec3) -> Eskf {
        Eskf { x, cov, noise, g, prev_acc: None }
    }

    /// Propagate by `dt` seconds with specific force `a_m` and rate `w_m`
    /// (body frame), held over the interval.
    pub fn propagate(&mut self, a_m: &Vec3, w_m: &Vec3, dt: f64) {
        let r = self.x.q.to_rotation_matrix().into_inner();
        let a_b = a_m - self.x.ab;
        let w = w_m - self.x.wb;
        let acc = r * a_b + self.g;
        // Error-state transition blocks (Solà eq. 270).
        let dv_dth = -r * skew(&a_b) * dt;
        let dv_dab = -r * dt;
        let rot_w = UnitQuaternion::from_scaled_axis(w * dt);
        let dth_dth = rot_w.to_rotation_matrix().into_inner().transpose();
        let fp = |m: &Cov15| -> Cov15 {
            let mut out = *m;
            // Row blocks of F·M: p += dt·v; v += dv_dth·θ + dv_dab·a; θ = dth_dth·θ − dt·ω.
            let mv = m.fixed_rows::<3>(V).into_owned();
            let mth = m.fixed_rows::<3>(TH).into_owned();
            let mab = m.fixed_rows::<3>(AB).into_owned();
            let mwb = m.fixed_rows::<3>(WB).into_owned();
            let mut rp = out.fixed_rows_mut::<3>(P);
            rp += mv * dt;
            let dv = dv_dth * mth + dv_dab * mab;
            let mut rv = out.fixed_rows_mut::<3>(V);
            rv += &dv;
            let th = dth_dth * mth - mwb * dt;
            out.fixed_rows_mut::<3>(TH).copy_from(&th);
            out
        };
        let fp_once = fp(&self.cov);
        let mut next = fp(&fp_once.transpose());
        let n = &self.noise;
        for i in 0..3 {
            next[(V + i, V + i)] += n.accel_noise * n.accel_noise * dt;
            next[(TH + i, TH + i)] += n.gyro_noise * n.gyro_noise * dt;
            next[(AB + i, AB + i)] += n.accel_walk * n.accel_walk * dt;
            next[(WB + i, WB + i)] += n.gyro_walk * n.gyro_walk * dt;
        }
        self.cov = next;
        // Held over the step, the mean acceleration gives the velocity change
        // exactly but misses the position's share of the jerk, −ȧΔt³/12; ȧ is
        // estimated from the previous step's acceleration.
        let jerk_term = match self.prev_acc {
            Some((prev, h)) if h > 0.0 => (prev - acc) * (dt * dt * dt / (6.0 * (h + dt))),
            _ => Vec3::zeros(),
        };
        self.prev_acc = Some((acc, dt));
        self.x.p += self.x.v * dt + 0.5 * acc * dt * dt + jerk_term;
        self.x.v += acc * dt;
        self.x.q *= rot_w;
    }

    /// The measurement Jacobian's yaw row with respect to δθ.
    fn yaw_jacobian(&self) -> Vec3 {
        let r = self.x.q.to_rotation_matrix();
        let (r00, r01, r02, r10, r11, r12) = (r[(0, 0)], r[(0, 1)], r[(0, 2)], r[(1, 0)], r[(1, 1)], r[(1, 2)]);
        let den = r00 * r00 + r10 * r10;
        Vec3::new(0.0, (r10 * r02 - r00 * r12) / den, (r00 * r11 - r10 * r01) / den)
    }

    /// The innovation of `fix` and its covariance `S`, and `P Hᵀ`.
    fn innovation(&self, fix: &Fix) -> (Vector4<f64>, Matrix4<f64>, SMatrix<f64, 15, 4>) {
        let y = Vector4::new(fix.position.x - self.x.p.x, fix.position.y - self.x.p.y, fix.position.z - self.x.p.z, wrap_pi(fix.yaw_rad - self.x.yaw()));
        let hy = self.yaw_jacobian();
        let mut pht = SMatrix::<f64, 15, 4>::zeros();
        pht.fixed_columns_mut::<3>(0).copy_from(&self.cov.fixed_columns::<3>(P));
        let col = self.cov.fixed_columns::<3>(TH) * hy;
        pht.set_column(3, &col);
        // S = H P Hᵀ + R: rows of H are e_p(i) and (0, hy, 0).
        let mut s = fix.cov;
        for j in 0..4 {
            for i in 0..3 {
                s[(i, j)] += pht[(P + i, j)];
            }
            s[(3, j)] += pht.fixed_rows::<3>(TH).column(j).dot(&hy);
        }
        (y, s, pht)
    }

    /// Squared Mahalanobis distance of `fix` from the prediction.
    pub fn mahalanobis2(&self, fix: &Fix) -> Option<f64> {
        let (y, s, _) = self.innovation(fix);
        let si = s.try_inverse()?;
        Some((y.transpose() * si * y)[(0, 0)])
    }

    /// Apply `fix` unless its squared Mahalanobis distance exceeds `gate`.
    pub fn update(&mut self, fix: &Fix, gate: f64) -> FixOutcome {
        let (y, s, pht) = self.innovation(fix);
        let Some(si) = s.try_inverse() else { return FixOutcome::Singular };
        let d2 = (y.transpose() * si * y)[(0, 0)];
        if !d2.is_finite() || d2 < 0.0 {
            return FixOutcome::Singular;
        }
        if d2 > gate {
            return FixOutcome::Rejected { d2 };
        }
        let k = pht * si;
        let dx = k * y;
        let mut h = SMatrix::<f64, 4, 15>::zeros();
        for i in 0..3 {
            h[(i, P + i)] = 1.0;
        }
        let hy = self.yaw_jacobian();
        for i in 0..3 {
            h[(3, TH + i)] = hy[i];
        }
        let ikh = Cov15::identity() - k * h;
        let mut cov = ikh * self.cov * ikh.transpose() + k * fix.cov * k.transpose();
        // Injection (Solà eq. 282) and reset (eq. 287).
        let dth = Vec3::new(dx[TH], dx[TH + 1], dx[TH + 2]);
        self.x.p += Vec3::new(dx[P], dx[P + 1], dx[P + 2]);
        self.x.v += Vec3::new(dx[V], dx[V + 1], dx[V + 2]);
        self.x.q *= UnitQuaternion::from_scaled_axis(dth);
        self.x.ab += Vec3::new(dx[AB], dx[AB + 1], dx[AB + 2]);
        self.x.wb += Vec3::new(dx[WB], dx[WB + 1], dx[WB + 2]);
        let g = Matrix3::identity() - skew(&(0.5 * dth));
        let mut gm = Cov15::identity();
        gm.fixed_view_mut::<3, 3>(TH, TH).copy_from(&g);
        cov = gm * cov * gm.transpose();
        self.cov = 0.5 * (cov + cov.transpose());
        FixOutcome::Applied { d2 }
    }

    /// NEES of the pose (position and attitude, 6 degrees of freedom) against
    /// the true position and body → world rotation: eᵀ P⁻¹ e with
    /// e = (p_true − p, log(Rᵀ R_true)). `None` if the block is singular.
    pub fn pose_nees(&self, p_true: &Vec3, q_true: &UnitQuaternion<f64>) -> Option<f64> {
        let dth = (self.x.q.inverse() * q_true).scaled_axis();
        let e = SMatrix::<f64, 6, 1>::from_iterator((p_true - self.x.p).iter().copied().chain(dth.iter().copied()));
        let mut b = SMatrix::<f64, 6, 6>::zeros();
        for (bi, si) in [(0, P), (3, TH)] {
            for (bj, sj) in [(0, P), (3, TH)] {
                b.fixed_view_mut::<3, 3>(bi, bj).copy_from(&self.cov.fixed_view::<3, 3>(si, sj));
            }
        }
        let bi = b.try_inverse()?;
        Some((e.transpose() * bi * e)[(0, 0)])
    }
}

#[cfg(test)]
mod tests;
