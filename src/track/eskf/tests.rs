//! The acceptance tests of issue 13 §2 and the filter's algebra.

use super::*;
use crate::rng::{self, SeedTree};
use crate::sim::flight::FlightFrame;
use crate::sim::geometry::{Pose, Pt3};
use crate::sim::imu::{gravity, ideal_sample, simulate_imu_with, ImuSample};
use crate::sim::settings::{ImuConfig, ImuNoise};
use crate::sim::timing::Trajectory;
use crate::track::{diag_cov, initial_state, run_route, RouteInput};

const G: f64 = 9.80665;

fn noise_of(n: &ImuNoise) -> ProcessNoise {
    ProcessNoise { accel_noise: n.accel_noise, gyro_noise: n.gyro_noise, accel_walk: n.accel_walk, gyro_walk: n.gyro_walk }
}

/// A staircase route like the planner's: 5 cm moves along x or y, 5° turns, a climb, with lean.
fn staircase(steps: usize, rng_seed: u64) -> Vec<FlightFrame> {
    let mut rng = SeedTree::new(rng_seed).stream("route");
    let (mut x, mut y, mut z, mut yaw) = (2.0, 3.0, 1.5, 0.4);
    (0..steps)
        .map(|k| {
            let (mut pitch, mut roll) = (0.0, 0.0);
            if k > 0 {
                match rng::below(&mut rng, 4) {
                    0 => {
                        x += 0.05;
                        pitch = -0.05;
                    }
                    1 => {
                        y += 0.05;
                        roll = -0.05;
                    }
                    2 => z += 0.05,
                    _ => yaw += 5f64.to_radians(),
                }
            }
            FlightFrame { step: k as u32, pose: Pose { position: Pt3::new(x, y, z), yaw_rad: yaw, pitch_rad: pitch, roll_rad: roll } }
        })
        .collect()
}

fn truth_fix(tr: &Trajectory, t: f64, sigma: [f64; 4]) -> Fix {
    let s = tr.state(t);
    Fix { position: s.position, yaw_rad: s.euler.x, cov: diag_cov(sigma) }
}

fn ideal_imu(tr: &Trajectory, dt: f64) -> Vec<ImuSample> {
    let n = (tr.duration_s() / dt - 1e-9).ceil() as usize + 1;
    (0..n).map(|k| ideal_sample(tr, k as f64 * dt, dt, G)).collect()
}

fn truth_start(tr: &Trajectory) -> Nominal {
    let s = tr.state(0.0);
    Nominal { p: s.position, v: s.velocity, q: UnitQuaternion::from_rotation_matrix(&s.rotation), ab: Vector3::zeros(), wb: Vector3::zeros() }
}

/// Issue 13 acceptance: a noise-free IMU and exact fixes at every camera frame
/// (stated exact: 1 µm, 1 µrad) → the filter's position is within 1e-6 m of
/// the truth at every frame. And the noise-free IMU alone, without fixes,
/// keeps the 12 s route within 0.1 mm (what is left is the position's jerk
/// term of the first 5 ms step), so the IMU model and the propagation agree —
/// a sign or frame error in gravity or rotation would drift metres.
#[test]
fn noise_free_imu_and_exact_fixes_track_the_true_pose_to_a_micrometre() {
    let tr = Trajectory::with_step_s(&staircase(120, 1), 0.1).unwrap();
    let dt = 1.0 / 200.0;
    let imu = ideal_imu(&tr, dt);
    let frame_t: Vec<f64> = (0..120).map(|k| tr.time_of(k)).collect();
    // Exact fixes, stated as such: 1 µm and 1 µrad (1σ).
    let fixes: Vec<Option<Fix>> = frame_t.iter().map(|&t| Some(truth_fix(&tr, t, [1e-6, 1e-6, 1e-6, 1e-6]))).collect();
    let noise = noise_of(&ImuConfig::default().noise());
    let mut cov = Cov15::identity() * 1e-8;
    for i in 9..15 {
        cov[(i, i)] = 1e-10;
    }
    let input = RouteInput {
        imu: &imu,
        frame_t: &frame_t,
        fixes: &fixes,
        init: truth_start(&tr),
        init_cov: cov,
        noise,
        gravity: gravity(G),
        gate: 1e9,
        reset_after: usize::MAX,
        reset_sigmas: (0.1, 0.03),
    };
    let (est, counts) = run_route(&input, &|_| true);
    assert_eq!(counts.applied, 119);
    let worst = est.iter().zip(&frame_t).map(|(e, &t)| (e.position - tr.state(t).position).norm()).fold(0.0, f64::max);
    assert!(worst <= 1e-6, "worst position error {worst:e} m");
    let worst_yaw = est.iter().zip(&frame_t).map(|(e, &t)| wrap_pi(e.yaw_rad - tr.state(t).euler.x).abs()).fold(0.0, f64::max);
    assert!(worst_yaw < 1e-6, "worst yaw error {worst_yaw:e} rad");
    // Dead reckoning with the same noise-free IMU, no fixes, for the whole 12 s route.
    let (dr, _) = run_route(&input, &|_| false);
    let drift = dr.iter().zip(&frame_t).map(|(e, &t)| (e.position - tr.state(t).position).norm()).fold(0.0, f64::max);
    assert!(drift < 1e-4, "noise-free dead reckoning drifted {drift:e} m over 12 s");
}

/// Issue 13 acceptance: a static, level IMU whose accelerometer has a known
/// bias b (and no noise) dead-reckons a position error of exactly ½·b·t².
#[test]
fn a_static_imu_with_an_accelerometer_bias_drifts_half_b_t_squared() {
    let b = Vector3::new(0.02, -0.01, 0.005);
    let dt = 0.005;
    let n = 2001; // 10 s
    let imu: Vec<ImuSample> = (0..n).map(|k| ImuSample { t_s: k as f64 * dt, gyro: Vector3::zeros(), accel: Vector3::new(0.0, 0.0, G) + b }).collect();
    let frame_t: Vec<f64> = (0..=10).map(|s| s as f64).collect();
    let fixes = vec![None; frame_t.len()];
    let init = Nominal { p: Vector3::new(1.0, 2.0, 3.0), v: Vector3::zeros(), q: UnitQuaternion::identity(), ab: Vector3::zeros(), wb: Vector3::zeros() };
    let input = RouteInput {
        imu: &imu,
        frame_t: &frame_t,
        fixes: &fixes,
        init,
        init_cov: Cov15::identity() * 1e-4,
        noise: noise_of(&ImuConfig::default().noise()),
        gravity: gravity(G),
        gate: 1e9,
        reset_after: usize::MAX,
        reset_sigmas: (0.1, 0.03),
    };
    let (est, _) = run_route(&input, &|_| false);
    for (e, &t) in est.iter().zip(&frame_t) {
        let want = init.p + 0.5 * b * t * t;
        assert!((e.position - want).norm() < 1e-9 * (1.0 + t * t), "t {t}: {} vs {want}", e.position);
    }
    // 10 s of a 0.02 m/s² bias: 1 m along x.
    assert!((est[10].position.x - 2.0).abs() < 1e-9);
}

/// Issue 13 acceptance: over seeded Monte-Carlo runs of a filter whose model
/// matches the simulation (BMI088 noise, fixes with their stated covariance),
/// the mean pose NEES (6 degrees of freedom) lies within the two-sided 95 %
/// χ² bounds, at the end of the route and averaged over its frames.
#[test]
fn monte_carlo_mean_nees_lies_within_the_95_percent_chi2_bounds() {
    let runs = 40;
    let dof = 6.0;
    let frames = staircase(150, 7);
    let tr = Trajectory::with_step_s(&frames, 0.1).unwrap();
    let cfg = ImuConfig::default();
    let n = cfg.noise();
    let sigma = [0.05, 0.05, 0.05, 3f64.to_radians()];
    let frame_t: Vec<f64> = (0..frames.len()).map(|k| tr.time_of(k)).collect();
    let tilt = 2f64.to_radians();
    let (mut at_end, mut over_time, mut frames_scored) = (0.0, 0.0, 0usize);
    for run in 0..runs {
        let seeds = SeedTree::new(100 + run);
        let rec = simulate_imu_with(&tr, cfg.dt_s(), G, &n, &mut seeds.stream("imu"));
        let mut frng = seeds.stream("fixes");
        let fixes: Vec<Option<Fix>> = frame_t
            .iter()
            .map(|&t| {
                let mut f = truth_fix(&tr, t, sigma);
                for (i, s) in sigma.iter().take(3).enumerate() {
                    f.position[i] += s * rng::normal(&mut frng);
                }
                f.yaw_rad += sigma[3] * rng::normal(&mut frng);
                Some(f)
            })
            .collect();
        // The start drawn from its covariance around the truth (the tilt too).
        let (mut x0, p0) = initial_state(fixes[0].as_ref().unwrap(), 0.1, tilt, n.gyro_turn_on, n.accel_turn_on);
        let s0 = tr.state(0.0);
        let mut irng = seeds.stream("init");
        x0.v = s0.velocity + 0.1 * Vector3::new(rng::normal(&mut irng), rng::normal(&mut irng), rng::normal(&mut irng));
        let q_true = UnitQuaternion::from_rotation_matrix(&s0.rotation);
        let yaw_err = wrap_pi(x0.yaw() - s0.euler.x);
        let dth = Vector3::new(tilt * rng::normal(&mut irng), tilt * rng::normal(&mut irng), yaw_err);
        x0.q = q_true * UnitQuaternion::from_scaled_axis(dth);
        let input = RouteInput {
            imu: &rec.samples,
            frame_t: &frame_t,
            fixes: &fixes,
            init: x0,
            init_cov: p0,
            noise: noise_of(&n),
            gravity: gravity(G),
            gate: 1e9,
            reset_after: usize::MAX,
            reset_sigmas: (0.1, 0.03),
        };
        let (est, _) = run_route(&input, &|_| true);
        for (k, (e, &t)) in est.iter().zip(&frame_t).enumerate().skip(1) {
            let (x, p) = e.filter.unwrap();
            let f = Eskf::new(x, p, noise_of(&n), gravity(G));
            let s = tr.state(t);
            let nees = f.pose_nees(&s.position, &UnitQuaternion::from_rotation_matrix(&s.rotation)).unwrap();
            over_time += nees;
            frames_scored += 1;
            if k == est.len() - 1 {
                at_end += nees;
            }
        }
    }
    // Two-sided 95 % bounds of (1/N) χ²(N·dof), Wilson–Hilferty.
    let bounds = |nn: f64| {
        let k = nn * dof;
        let q = |z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3) / nn;
        (q(-1.959964), q(1.959964))
    };
    let (lo, hi) = bounds(runs as f64);
    let mean_end = at_end / runs as f64;
    assert!(lo <= mean_end && mean_end <= hi, "mean NEES at the end {mean_end:.2} outside [{lo:.2}, {hi:.2}]");
    // Averaged over time (frames are correlated, so bound with the run count only).
    let mean_all = over_time / frames_scored as f64;
    assert!(lo <= mean_all && mean_all <= hi, "mean NEES over time {mean_all:.2} outside [{lo:.2}, {hi:.2}]");
}

/// Issue 13 acceptance: a fix 2 m off the true position is rejected by the
/// gate (and leaves the state alone), while a good fix at the same time is applied.
#[test]
fn gating_rejects_an_injected_2_m_outlier() {
    let frames = staircase(60, 3);
    let tr = Trajectory::with_step_s(&frames, 0.1).unwrap();
    let imu = ideal_imu(&tr, 0.005);
    let frame_t: Vec<f64> = (0..frames.len()).map(|k| tr.time_of(k)).collect();
    let sigma = [0.05, 0.05, 0.05, 3f64.to_radians()];
    let fixes: Vec<Option<Fix>> = frame_t.iter().map(|&t| Some(truth_fix(&tr, t, sigma))).collect();
    let n = ImuConfig::default().noise();
    let (x0, p0) = initial_state(fixes[0].as_ref().unwrap(), 0.1, 2f64.to_radians(), n.gyro_turn_on, n.accel_turn_on);
    let gate = chi2_4_quantile(0.999);
    let input = RouteInput {
        imu: &imu,
        frame_t: &frame_t,
        fixes: &fixes,
        init: x0,
        init_cov: p0,
        noise: noise_of(&n),
        gravity: gravity(G),
        gate,
        reset_after: usize::MAX,
        reset_sigmas: (0.1, 0.03),
    };
    let (clean, counts) = run_route(&input, &|_| true);
    assert_eq!((counts.applied, counts.rejected), (59, 0), "every true fix passes the gate");
    // The filter just before frame 40, then a 2 m outlier (diagonally in the floor plan).
    let (x, p) = clean[39].filter.unwrap();
    let mut f = Eskf::new(x, p, noise_of(&n), gravity(G));
    let (k0, k1) = ((frame_t[39] / 0.005).round() as usize, (frame_t[40] / 0.005).round() as usize);
    for s in &imu[k0..k1] {
        f.propagate(&s.accel, &s.gyro, 0.005);
    }
    let good = truth_fix(&tr, frame_t[40], sigma);
    let mut bad = good;
    bad.position += Vector3::new(2.0_f64.sqrt(), 2.0_f64.sqrt(), 0.0);
    let before = f.clone();
    match f.update(&bad, gate) {
        FixOutcome::Rejected { d2 } => assert!(d2 > 100.0 * gate / 18.0, "d² {d2}"),
        other => panic!("the 2 m outlier was not rejected: {other:?}"),
    }
    assert_eq!(f, before, "a rejected fix changes nothing");
    assert!(matches!(f.update(&good, gate), FixOutcome::Applied { .. }));
    // Through the route runner: the outlier is counted as rejected.
    let mut with_bad = fixes.clone();
    with_bad[40] = Some(bad);
    let input = RouteInput { fixes: &with_bad, ..input };
    let (with_outlier, counts) = run_route(&input, &|_| true);
    assert_eq!((counts.applied, counts.rejected), (58, 1));
    assert!((with_outlier[40].position - tr.state(frame_t[40]).position).norm() < 0.1);
}

#[test]
fn the_yaw_jacobian_matches_a_numeric_derivative() {
    let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 2.5);
    let x = Nominal { p: Vector3::zeros(), v: Vector3::zeros(), q, ab: Vector3::zeros(), wb: Vector3::zeros() };
    let f = Eskf::new(x, Cov15::identity(), ProcessNoise { accel_noise: 0.0, gyro_noise: 0.0, accel_walk: 0.0, gyro_walk: 0.0 }, gravity(G));
    let j = f.yaw_jacobian();
    let h = 1e-7;
    for i in 0..3 {
        let mut d = Vector3::zeros();
        d[i] = h;
        let plus = Nominal { q: q * UnitQuaternion::from_scaled_axis(d), ..x }.yaw();
        let minus = Nominal { q: q * UnitQuaternion::from_scaled_axis(-d), ..x }.yaw();
        assert!(((plus - minus) / (2.0 * h) - j[i]).abs() < 1e-6, "axis {i}");
    }
}

#[test]
fn chi2_quantiles_of_four_degrees_of_freedom() {
    assert!((chi2_4_quantile(0.95) - 9.487729).abs() < 1e-5);
    assert!((chi2_4_quantile(0.999) - 18.466827).abs() < 1e-5);
    assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    assert!((wrap_pi(-0.1) + 0.1).abs() < 1e-15);
}

/// A filter that rejects `reset_after` fixes in a row is reset to the next
/// one: here every fix from frame 20 on is 3 m off (a map shift the filter
/// cannot know), so without the reset it would reject them all for ever.
#[test]
fn consecutive_rejections_reset_the_filter_to_the_next_fix() {
    let frames = staircase(60, 4);
    let tr = Trajectory::with_step_s(&frames, 0.1).unwrap();
    let imu = ideal_imu(&tr, 0.005);
    let frame_t: Vec<f64> = (0..frames.len()).map(|k| tr.time_of(k)).collect();
    let sigma = [0.05, 0.05, 0.05, 3f64.to_radians()];
    let shift = Vector3::new(3.0, 0.0, 0.0);
    let fixes: Vec<Option<Fix>> = frame_t
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let mut f = truth_fix(&tr, t, sigma);
            if k >= 20 {
                f.position += shift;
            }
            Some(f)
        })
        .collect();
    let n = ImuConfig::default().noise();
    let (x0, p0) = initial_state(fixes[0].as_ref().unwrap(), 0.1, 2f64.to_radians(), n.gyro_turn_on, n.accel_turn_on);
    let mut input = RouteInput {
        imu: &imu,
        frame_t: &frame_t,
        fixes: &fixes,
        init: x0,
        init_cov: p0,
        noise: noise_of(&n),
        gravity: gravity(G),
        gate: chi2_4_quantile(0.999),
        reset_after: 5,
        reset_sigmas: (0.5, 4f64.to_radians()),
    };
    let (est, counts) = run_route(&input, &|_| true);
    assert_eq!((counts.rejected, counts.resets), (5, 1), "{counts:?}");
    let last = est.len() - 1;
    assert!((est[last].position - (tr.state(frame_t[last]).position + shift)).norm() < 0.1, "the track follows the shifted fixes after the reset");
    input.reset_after = usize::MAX;
    let (_, never) = run_route(&input, &|_| true);
    assert!(never.rejected >= 30 && never.resets == 0, "without the reset the shifted fixes stay rejected: {never:?}");
}
