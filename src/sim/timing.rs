//! The flights' time base (issue 13 §1): when each recorded step pose is
//! reached, and the smooth motion between them that an IMU would feel.
//!
//! Every step lasts the same time, [`TimingConfig::step_s`]: the longest of a
//! `step_m` move at `speed_m_s`, a `yaw_step_deg` turn at `yaw_rate_deg_s` and
//! one camera frame period (one camera frame per step; the frame of step `k` is
//! taken at `t = k · step_s`, when the drone is at the recorded pose). Between
//! two step poses each channel (x, y, z, and yaw, pitch, roll) follows the
//! minimum-jerk segment — the quintic polynomial — that meets the boundary
//! values, rates and accelerations at both ends. The rate at a step is the
//! central difference of the step poses and the acceleration there is zero
//! (both zero at the first and last step: the drone starts and ends at rest),
//! so the trajectory passes through every recorded pose with continuous
//! velocity and acceleration. (Second differences as knot accelerations were
//! tried first; they raise the peaks further.) The planner's staircase —
//! consecutive steps change axis, and a turn stops the translation — is
//! stop-and-go at ~9 steps per second: its accelerations reach 20 m/s² (rms
//! 6 m/s², measured by a test here); the wobble adds a little.
//!
//! Attitude is `Pose::rotation` of the interpolated Euler angles (yaw unwrapped
//! first); the body angular rate follows from the Euler rates exactly.
//!
//! Owns: the trajectory and its derivatives. Must not: draw random numbers or
//! change the flights themselves (the datasets never see this module).

use nalgebra::{Matrix3, Vector3};

use super::flight::FlightFrame;
use super::geometry::{Pose, Pt3, Rot3, Vec3};
use super::settings::TimingConfig;

/// The true motion state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionState {
    pub position: Vec3,
    pub velocity: Vec3,
    /// World-frame acceleration (without gravity).
    pub acceleration: Vec3,
    /// Body → world.
    pub rotation: Rot3,
    /// Body-frame angular rate (rad/s).
    pub omega_body: Vec3,
    /// Yaw, pitch, roll (rad; yaw unwrapped along the flight).
    pub euler: Vec3,
}

/// Value, rate and acceleration of the six channels at one step.
#[derive(Debug, Clone, Copy)]
struct Knot {
    q: [f64; 6],
    d: [f64; 6],
    dd: [f64; 6],
}

/// A flight's continuous trajectory through its step poses.
#[derive(Debug, Clone)]
pub struct Trajectory {
    knots: Vec<Knot>,
    /// Seconds per step.
    pub step_s: f64,
}

impl Trajectory {
    /// The trajectory through `frames` (in step order, consecutive steps), each
    /// step lasting `timing.step_s(step_m, yaw_step_deg)`. `None` for no frames
    /// or a non-positive or non-finite step time.
    pub fn new(frames: &[FlightFrame], timing: &TimingConfig, step_m: f64, yaw_step_deg: f64) -> Option<Trajectory> {
        Self::with_step_s(frames, timing.step_s(step_m, yaw_step_deg))
    }

    /// The trajectory through `frames` with `step_s` seconds per step.
    pub fn with_step_s(frames: &[FlightFrame], step_s: f64) -> Option<Trajectory> {
        if frames.is_empty() || !(step_s.is_finite() && step_s > 0.0) {
            return None;
        }
        // Channel values, yaw unwrapped so that no segment turns the long way round.
        let mut q: Vec<[f64; 6]> = Vec::with_capacity(frames.len());
        for f in frames {
            let p = &f.pose;
            let mut yaw = p.yaw_rad;
            if let Some(prev) = q.last() {
                let d = (yaw - prev[3]).rem_euclid(std::f64::consts::TAU);
                let d = if d > std::f64::consts::PI { d - std::f64::consts::TAU } else { d };
                yaw = prev[3] + d;
            }
            q.push([p.position.x, p.position.y, p.position.z, yaw, p.pitch_rad, p.roll_rad]);
        }
        let n = q.len();
        let h = step_s;
        let knots = (0..n)
            .map(|k| {
                let mut d = [0.0; 6];
                if k > 0 && k + 1 < n {
                    for c in 0..6 {
                        d[c] = (q[k + 1][c] - q[k - 1][c]) / (2.0 * h);
                    }
                }
                let dd = [0.0; 6];
                Knot { q: q[k], d, dd }
            })
            .collect();
        Some(Trajectory { knots, step_s })
    }

    /// Seconds from the first step pose to the last.
    pub fn duration_s(&self) -> f64 {
        (self.knots.len() - 1) as f64 * self.step_s
    }

    /// The time at which step index `k` (0-based within the frames) is reached.
    pub fn time_of(&self, k: usize) -> f64 {
        k as f64 * self.step_s
    }

    /// Value, first and second derivative of the six channels at `t` (clamped to the trajectory).
    fn channels(&self, t: f64) -> ([f64; 6], [f64; 6], [f64; 6]) {
        let h = self.step_s;
        let last = self.knots.len() - 1;
        let t = t.clamp(0.0, self.duration_s());
        let seg = ((t / h).floor() as usize).min(last.saturating_sub(1));
        let (a, b) = (&self.knots[seg], &self.knots[(seg + 1).min(last)]);
        let s = if last == 0 { 0.0 } else { ((t - seg as f64 * h) / h).clamp(0.0, 1.0) };
        let (mut v, mut dv, mut ddv) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        for c in 0..6 {
            let (x, dx, ddx) = quintic(a.q[c], a.d[c] * h, a.dd[c] * h * h, b.q[c], b.d[c] * h, b.dd[c] * h * h, s);
            v[c] = x;
            dv[c] = dx / h;
            ddv[c] = ddx / (h * h);
        }
        (v, dv, ddv)
    }

    /// The motion state at `t` seconds after the first step.
    pub fn state(&self, t: f64) -> MotionState {
        let (v, dv, ddv) = self.channels(t);
        let (yaw, pitch, roll) = (v[3], v[4], v[5]);
        let pose = Pose { position: Pt3::new(v[0], v[1], v[2]), yaw_rad: yaw, pitch_rad: pitch, roll_rad: roll };
        let rotation = pose.rotation();
        // R = Rz(ψ) Ry(-θ) Rx(φ): ω_body = Rxᵀ Ryᵀ (ψ̇ e_z) + Rxᵀ (−θ̇ e_y) + φ̇ e_x.
        let rx = Rot3::from_axis_angle(&Vec3::x_axis(), roll);
        let ry = Rot3::from_axis_angle(&Vec3::y_axis(), -pitch);
        let omega_body = rx.inverse() * (ry.inverse() * Vec3::z() * dv[3]) + rx.inverse() * Vec3::y() * (-dv[4]) + Vec3::x() * dv[5];
        MotionState {
            position: Vector3::new(v[0], v[1], v[2]),
            velocity: Vector3::new(dv[0], dv[1], dv[2]),
            acceleration: Vector3::new(ddv[0], ddv[1], ddv[2]),
            rotation,
            omega_body,
            euler: Vector3::new(yaw, pitch, roll),
        }
    }
}

/// The quintic on `s ∈ [0, 1]` with value, first and second derivative
/// (w.r.t. `s`) `(p0, v0, a0)` at 0 and `(p1, v1, a1)` at 1: value and the two
/// derivatives at `s`. The minimum-jerk curve for those boundary conditions.
pub fn quintic(p0: f64, v0: f64, a0: f64, p1: f64, v1: f64, a1: f64, s: f64) -> (f64, f64, f64) {
    let c0 = p0;
    let c1 = v0;
    let c2 = a0 / 2.0;
    let c3 = 10.0 * (p1 - p0) - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    let c4 = -15.0 * (p1 - p0) + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    let c5 = 6.0 * (p1 - p0) - 3.0 * (v0 + v1) - 0.5 * a0 + 0.5 * a1;
    let x = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))));
    let dx = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)));
    let ddx = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5));
    (x, dx, ddx)
}

/// `[v]×`, the skew-symmetric matrix with `[v]× w = v × w`.
pub fn skew(v: &Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames() -> Vec<FlightFrame> {
        // A staircase: x, x, turn, y, up, turn back, with some tilt.
        let poses = [
            (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
            (0.05, 0.0, 1.0, 0.0, -0.05, 0.0),
            (0.10, 0.0, 1.0, 0.0, -0.05, 0.01),
            (0.10, 0.0, 1.0, 0.087, 0.0, 0.0),
            (0.10, 0.05, 1.0, 0.087, 0.0, -0.05),
            (0.10, 0.05, 1.05, 0.087, 0.0, 0.0),
            (0.10, 0.05, 1.05, 6.2, 0.02, 0.0),
        ];
        poses
            .iter()
            .enumerate()
            .map(|(k, &(x, y, z, yaw, pitch, roll))| FlightFrame {
                step: k as u32,
                pose: Pose { position: Pt3::new(x, y, z), yaw_rad: yaw, pitch_rad: pitch, roll_rad: roll },
            })
            .collect()
    }

    #[test]
    fn passes_through_every_step_pose_and_starts_and_ends_at_rest() {
        let f = frames();
        let tr = Trajectory::new(&f, &TimingConfig::default(), 0.05, 5.0).unwrap();
        assert!((tr.step_s - 5.0 / 45.0).abs() < 1e-12, "a 5° turn at 45°/s is the longest: {}", tr.step_s);
        for (k, fr) in f.iter().enumerate() {
            let s = tr.state(tr.time_of(k));
            assert!((s.position - fr.pose.position.coords).norm() < 1e-12, "step {k}");
            let r = s.rotation.inverse() * fr.pose.rotation();
            assert!(r.angle() < 1e-12, "step {k}: {}", r.angle());
        }
        for t in [0.0, tr.duration_s()] {
            let s = tr.state(t);
            assert!(s.velocity.norm() < 1e-12 && s.acceleration.norm() < 1e-12 && s.omega_body.norm() < 1e-12);
        }
        // The last turn from 0.087 to 6.2 rad goes the short way (−0.17 rad).
        let mid = tr.state(tr.time_of(5) + tr.step_s / 2.0);
        assert!(mid.euler.x < 0.087 && mid.euler.x > -0.2, "{}", mid.euler.x);
    }

    #[test]
    fn derivatives_match_finite_differences_and_are_continuous() {
        let tr = Trajectory::new(&frames(), &TimingConfig::default(), 0.05, 5.0).unwrap();
        let h = 1e-6;
        for i in 1..60 {
            let t = i as f64 * tr.duration_s() / 60.0;
            let (a, b, c) = (tr.state(t - h), tr.state(t), tr.state(t + h));
            assert!(((c.position - a.position) / (2.0 * h) - b.velocity).norm() < 1e-6, "t {t}");
            assert!(((c.velocity - a.velocity) / (2.0 * h) - b.acceleration).norm() < 1e-3, "t {t}");
            // ω from the rotation's finite difference: R(t)ᵀ R(t+h) ≈ exp([ω h]×).
            // (The antisymmetric part, not `scaled_axis`, whose acos loses precision at tiny angles.)
            let d = (a.rotation.inverse() * c.rotation).into_inner();
            let w = Vec3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]) / (4.0 * h);
            assert!((w - b.omega_body).norm() < 1e-5, "t {t}: {w} vs {}", b.omega_body);
        }
        // Continuity at a knot: acceleration from either side agrees.
        let k = tr.time_of(3);
        assert!((tr.state(k - 1e-9).acceleration - tr.state(k + 1e-9).acceleration).norm() < 1e-5);
    }

    #[test]
    fn quintic_meets_its_boundary_conditions() {
        let (p0, v0, a0, p1, v1, a1) = (1.0, -2.0, 3.0, 0.5, 4.0, -1.0);
        assert_eq!(quintic(p0, v0, a0, p1, v1, a1, 0.0), (p0, v0, a0));
        let (x, dx, ddx) = quintic(p0, v0, a0, p1, v1, a1, 1.0);
        assert!((x - p1).abs() < 1e-12 && (dx - v1).abs() < 1e-12 && (ddx - a1).abs() < 1e-12);
    }

    #[test]
    fn a_step_lasts_the_longest_of_move_turn_and_frame_period() {
        let t = TimingConfig::default();
        assert!((t.step_s(0.05, 1.0) - 0.1).abs() < 1e-12);
        let slow = TimingConfig { camera_hz: 2.0, ..t };
        assert_eq!(slow.step_s(0.05, 5.0), 0.5);
        assert!(Trajectory::with_step_s(&frames(), 0.0).is_none());
        assert!(Trajectory::with_step_s(&[], 0.1).is_none());
    }
}

#[cfg(test)]
mod planner_tests {
    use super::*;
    use crate::rng::SeedTree;
    use crate::sim::settings::{FlightConfig, OscillationConfig};
    use crate::sim::world::Warehouse;

    /// Peak and rms acceleration (m/s²) over four planner flights of `cfg`.
    fn accelerations(cfg: &FlightConfig) -> (f64, f64) {
        let w = Warehouse::build(&crate::sim::settings::fixtures::world(), &mut SeedTree::new(1).stream("world")).unwrap();
        let (mut peak, mut sum, mut n) = (0.0f64, 0.0, 0usize);
        for i in 0..4 {
            let f = crate::sim::flight::simulate_flight(&w, cfg, &mut SeedTree::new(5).stream(&format!("flight/{i}")), i).unwrap();
            let tr = Trajectory::new(&f.frames, &TimingConfig::default(), cfg.step_m, cfg.yaw_step_deg).unwrap();
            for k in 0..(tr.duration_s() / 0.005) as usize {
                let a = tr.state(k as f64 * 0.005).acceleration.norm();
                peak = peak.max(a);
                sum += a * a;
                n += 1;
            }
        }
        (peak, (sum / n as f64).sqrt())
    }

    /// The accelerations the IMU feels on planner flights, as the module
    /// docs state them: the staircase alone peaks near 20 m/s² (rms ~6), and
    /// the flights' per-step position wobble (1 cm, AR(1) 0.8) adds to it.
    #[test]
    fn planner_flights_accelerate_as_stated() {
        let still = OscillationConfig { position_sigma_m: 0.0, attitude_sigma_deg: 0.0, yaw_sigma_deg: 0.0, correlation: 0.8, tilt_deg: 3.0 };
        let (peak, rms) = accelerations(&FlightConfig { max_steps: 600, oscillation: still, ..FlightConfig::default() });
        let (peak_w, rms_w) = accelerations(&FlightConfig { max_steps: 600, ..FlightConfig::default() });
        eprintln!("planner flights: staircase peak {peak:.2} rms {rms:.2} m/s²; with the default wobble peak {peak_w:.2} rms {rms_w:.2} m/s²");
        assert!(peak < 25.0 && rms < 8.0, "staircase peak {peak}, rms {rms}");
        assert!(rms_w > rms, "the wobble adds acceleration");
    }
}
