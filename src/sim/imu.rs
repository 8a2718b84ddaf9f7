//! The simulated IMU (issue 13 §1): a gyroscope and an accelerometer in the
//! drone's body frame (x forward, y left, z up), sampled at `rate_hz` along a
//! flight's [`Trajectory`].
//!
//! Measurement model (Solà 2017, §5.3.1, with the same names):
//!
//! ```text
//! ω_m = ω_body + ω_b + ω_n          a_m = Rᵀ (a_world − g) + a_b + a_n,   g = (0, 0, −9.80665)
//! ω_b ← ω_b + σ_ωw √Δt n            a_b ← a_b + σ_aw √Δt n
//! ```
//!
//! Sample `k` stands for the period `[kΔt, (k+1)Δt]` in delta-angle /
//! delta-velocity form (what an IMU integrating at its internal rate, with
//! coning and sculling compensation, delivers, and what PX4's EKF2 consumes):
//! held over the period and rotated by the attitude at its start, it gives the
//! true rotation and velocity change exactly, so the filter's integration
//! error is only the position's (the jerk within a period).
//!
//! Noise: white noise of density σ_ωn, σ_an (so σ/√Δt per sample), bias random
//! walks and turn-on biases ω_b(0), a_b(0) drawn once per flight from N(0, σ²)
//! — the figures of `sim::settings::motion` (BMI088 defaults; which are
//! data-sheet values and which are assumptions is said there). At rest and
//! level the accelerometer reads +9.80665 m/s² on z, as a real one does.
//!
//! Seeds: flight `i`'s IMU draws only from the stream it is handed (the caller
//! names it `sim/imu/{i}`), turn-on biases first, then per sample the gyro
//! noise, accel noise, gyro walk and accel walk (x, y, z each).
//!
//! Static alignment ([`static_alignment`]): before a flight the drone rests
//! for a few seconds and averages its IMU — the gyro bias (all three axes) and
//! the accelerometer's z bias (|a_m| − g; at rest and level to within a
//! degree the tilt's share, g(1 − cos θ), is below 0.2 mg) are estimated, as
//! PX4 and ArduPilot calibrate the gyro at boot. The horizontal accelerometer
//! biases are not: at rest they cannot be told from a tilt. The mean of N
//! white-noise samples is drawn directly (it is Gaussian with σ_n/√T); it has
//! its own stream (`sim/imu/{i}/align`), so the flight's record is unchanged.
//!
//! Must not: read files or know the filter.

use crate::rng::{self, StreamRng};

use super::geometry::Vec3;
use super::settings::{ImuConfig, ImuNoise};
use super::timing::Trajectory;

/// One IMU sample at time `t_s` (seconds from the first step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub t_s: f64,
    /// Angular rate, rad/s, body frame.
    pub gyro: Vec3,
    /// Specific force, m/s², body frame.
    pub accel: Vec3,
}

/// A flight's IMU record, and the true biases at each sample (for scoring only).
#[derive(Debug, Clone, PartialEq)]
pub struct ImuRecord {
    pub samples: Vec<ImuSample>,
    pub gyro_bias: Vec<Vec3>,
    pub accel_bias: Vec<Vec3>,
}

/// The world's gravity vector for gravity magnitude `g`.
pub fn gravity(g: f64) -> Vec3 {
    Vec3::new(0.0, 0.0, -g)
}

/// The noise-free instantaneous measurement at `t`.
pub fn ideal_at(traj: &Trajectory, t: f64, g: f64) -> ImuSample {
    let s = traj.state(t);
    ImuSample { t_s: t, gyro: s.omega_body, accel: s.rotation.inverse() * (s.acceleration - gravity(g)) }
}

/// The noise-free sample of the period `[t, t + dt]` in delta-angle /
/// delta-velocity form: the rate whose rotation over the period is the true
/// one, `log(R(t)ᵀ R(t+dt)) / dt`, and the specific force that, rotated by the
/// attitude at the period's start, changes the velocity by the true amount,
/// `R(t)ᵀ ((v(t+dt) − v(t)) / dt − g)`.
pub fn ideal_sample(traj: &Trajectory, t: f64, dt: f64, g: f64) -> ImuSample {
    let (a, b) = (traj.state(t), traj.state(t + dt));
    let gyro = (a.rotation.inverse() * b.rotation).scaled_axis() / dt;
    let accel = a.rotation.inverse() * ((b.velocity - a.velocity) / dt - gravity(g));
    ImuSample { t_s: t, gyro, accel }
}

fn normal3(rng: &mut StreamRng) -> Vec3 {
    let x = rng::normal(rng);
    let y = rng::normal(rng);
    let z = rng::normal(rng);
    Vec3::new(x, y, z)
}

/// Sample the IMU along `traj`: periods from t = 0 until one covers its end, with `cfg`'s noise drawn from `rng`.
pub fn simulate_imu(traj: &Trajectory, cfg: &ImuConfig, rng: &mut StreamRng) -> ImuRecord {
    simulate_imu_with(traj, cfg.dt_s(), cfg.gravity_m_s2, &cfg.noise(), rng)
}

/// [`simulate_imu`] with explicit sample period, gravity and noise.
pub fn simulate_imu_with(traj: &Trajectory, dt: f64, g: f64, noise: &ImuNoise, rng: &mut StreamRng) -> ImuRecord {
    let n = (traj.duration_s() / dt - 1e-9).ceil().max(0.0) as usize + 1;
    let mut gb = noise.gyro_turn_on * normal3(rng);
    let mut ab = noise.accel_turn_on * normal3(rng);
    let (sg, sa) = (noise.gyro_noise / dt.sqrt(), noise.accel_noise / dt.sqrt());
    let (wg, wa) = (noise.gyro_walk * dt.sqrt(), noise.accel_walk * dt.sqrt());
    let mut rec = ImuRecord { samples: Vec::with_capacity(n), gyro_bias: Vec::with_capacity(n), accel_bias: Vec::with_capacity(n) };
    for k in 0..n {
        let t = k as f64 * dt;
        let ideal = ideal_sample(traj, t, dt, g);
        let (ng, na) = (normal3(rng), normal3(rng));
        rec.samples.push(ImuSample { t_s: t, gyro: ideal.gyro + gb + sg * ng, accel: ideal.accel + ab + sa * na });
        rec.gyro_bias.push(gb);
        rec.accel_bias.push(ab);
        let (dg, da) = (normal3(rng), normal3(rng));
        gb += wg * dg;
        ab += wa * da;
    }
    rec
}

/// What a static alignment measured: bias estimates and their 1σ (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    pub gyro_bias: Vec3,
    pub gyro_sigma: f64,
    /// Only z is measured; x and y are zero (not observable at rest).
    pub accel_bias_z: f64,
    pub accel_sigma_z: f64,
}

/// The static alignment of `seconds` at rest before the record starts: the
/// true turn-on biases of `rec` (its first sample's) plus the averaging noise
/// of `seconds` of white noise, drawn from `rng` (gyro x, y, z, then accel z).
/// `None` for an empty record or a non-positive duration.
pub fn static_alignment(rec: &ImuRecord, noise: &ImuNoise, seconds: f64, rng: &mut StreamRng) -> Option<Alignment> {
    let (gb, ab) = (rec.gyro_bias.first()?, rec.accel_bias.first()?);
    if !(seconds.is_finite() && seconds > 0.0) {
        return None;
    }
    let (sg, sa) = (noise.gyro_noise / seconds.sqrt(), noise.accel_noise / seconds.sqrt());
    let n = normal3(rng);
    let nz = rng::normal(rng);
    Some(Alignment { gyro_bias: gb + sg * n, gyro_sigma: sg, accel_bias_z: ab.z + sa * nz, accel_sigma_z: sa })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;
    use crate::sim::flight::FlightFrame;
    use crate::sim::geometry::{Pose, Pt3};

    fn hover(n: usize) -> Trajectory {
        let frames: Vec<FlightFrame> = (0..n).map(|k| FlightFrame { step: k as u32, pose: Pose::level(Pt3::new(1.0, 2.0, 1.5), 0.3) }).collect();
        Trajectory::with_step_s(&frames, 0.1).unwrap()
    }

    #[test]
    fn at_rest_the_accelerometer_reads_plus_one_g_up() {
        let s = ideal_sample(&hover(5), 0.2, 0.005, 9.80665);
        assert!((s.accel - Vec3::new(0.0, 0.0, 9.80665)).norm() < 1e-12 && s.gyro.norm() < 1e-12);
    }

    #[test]
    fn noise_and_biases_have_the_configured_spread() {
        let cfg = ImuConfig {
            gyro_turn_on_bias_dps: 0.0,
            accel_turn_on_bias_mg: 0.0,
            gyro_bias_instability_dph: 0.0,
            accel_bias_instability_ug: 0.0,
            ..ImuConfig::default()
        };
        let rec = simulate_imu(&hover(201), &cfg, &mut SeedTree::new(1).stream("imu"));
        assert_eq!(rec.samples.len(), 4001, "20 s at 200 Hz, both ends");
        let sd = |f: &dyn Fn(&ImuSample) -> f64| (rec.samples.iter().map(|s| f(s).powi(2)).sum::<f64>() / rec.samples.len() as f64).sqrt();
        let want_g = cfg.noise().gyro_noise * cfg.rate_hz.sqrt();
        assert!((sd(&|s| s.gyro.x) / want_g - 1.0).abs() < 0.05, "{} vs {want_g}", sd(&|s| s.gyro.x));
        let want_a = cfg.noise().accel_noise * cfg.rate_hz.sqrt();
        assert!((sd(&|s| s.accel.y) / want_a - 1.0).abs() < 0.05);
        // Turn-on biases: one draw per flight, spread over many flights.
        let cfg = ImuConfig::default();
        let b: Vec<f64> = (0..400).map(|i| simulate_imu(&hover(2), &cfg, &mut SeedTree::new(2).stream(&format!("imu/{i}"))).accel_bias[0].z).collect();
        let sd_b = (b.iter().map(|v| v * v).sum::<f64>() / b.len() as f64).sqrt();
        assert!((sd_b / cfg.noise().accel_turn_on - 1.0).abs() < 0.1, "{sd_b}");
        // Seeded: the same stream gives the same record.
        let a = simulate_imu(&hover(3), &cfg, &mut SeedTree::new(3).stream("imu/0"));
        assert_eq!(a, simulate_imu(&hover(3), &cfg, &mut SeedTree::new(3).stream("imu/0")));
    }

    #[test]
    fn a_static_alignment_measures_the_turn_on_biases_to_the_averaging_noise() {
        let cfg = ImuConfig::default();
        let n = cfg.noise();
        let (mut eg, mut ea) = (Vec::new(), Vec::new());
        for i in 0..300 {
            let rec = simulate_imu(&hover(2), &cfg, &mut SeedTree::new(4).stream(&format!("imu/{i}")));
            let a = static_alignment(&rec, &n, 10.0, &mut SeedTree::new(4).stream(&format!("imu/{i}/align"))).unwrap();
            assert!((a.gyro_sigma - n.gyro_noise / 10f64.sqrt()).abs() < 1e-15 && (a.accel_sigma_z - n.accel_noise / 10f64.sqrt()).abs() < 1e-15);
            eg.push((a.gyro_bias - rec.gyro_bias[0]).x / a.gyro_sigma);
            ea.push((a.accel_bias_z - rec.accel_bias[0].z) / a.accel_sigma_z);
        }
        // The errors are the stated 1σ (normalised spread near 1), far below the turn-on spread.
        let sd = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        assert!((sd(&eg) - 1.0).abs() < 0.15 && (sd(&ea) - 1.0).abs() < 0.15, "{} {}", sd(&eg), sd(&ea));
        assert!(n.gyro_noise / 10f64.sqrt() < 0.01 * n.gyro_turn_on);
        // No alignment for no time, or for an empty record.
        let rec = simulate_imu(&hover(2), &cfg, &mut SeedTree::new(4).stream("imu/x"));
        assert!(static_alignment(&rec, &n, 0.0, &mut SeedTree::new(4).stream("a")).is_none());
        let empty = ImuRecord { samples: vec![], gyro_bias: vec![], accel_bias: vec![] };
        assert!(static_alignment(&empty, &n, 10.0, &mut SeedTree::new(4).stream("a")).is_none());
    }

    #[test]
    fn the_defaults_are_the_bmi088_figures_in_si_units() {
        let n = ImuConfig::default().noise();
        assert!((n.gyro_noise - 0.014f64.to_radians()).abs() < 1e-15);
        assert!((n.accel_noise - 175e-6 * 9.80665).abs() < 1e-12);
        assert!((n.gyro_turn_on - 1f64.to_radians()).abs() < 1e-15);
        assert!((n.accel_turn_on - 0.02 * 9.80665).abs() < 1e-12);
        // 2 °/h reached by the walk after 100 s.
        assert!((n.gyro_walk * 10.0 - (2.0f64 / 3600.0).to_radians()).abs() < 1e-15);
    }
}
