//! Tracking over time (issue 13 §2): the drone's pose along a route from the
//! simulated IMU and per-frame fixes, with an error-state Kalman filter.
//!
//! Owns:
//! - [`eskf`]: the 15-state filter (propagation, position + yaw fix update,
//!   Mahalanobis gating);
//! - [`run_route`]: one route run through the filter — IMU samples
//!   integrated between the camera frames (each sample held over its period,
//!   `sim::imu`), a fix applied at its frame when the method uses
//!   fixes, and the estimate recorded at every frame;
//! - [`PnpCovariance`], which covariance the PnP fixes get;
//! - the `tracking:` section of an experiment ([`RawTracking`],
//!   [`TrackingConfig`], [`check_tracking`]): the filter's own keys here, the
//!   time base and IMU keys in `sim::settings::motion`.
//!
//! Methods (the `method` column of `results/tracking/summary.csv`):
//! `fixes` — the latest fix held until the next (no filter); `imu` — dead
//! reckoning: the filter started from the first fix, then the IMU only;
//! `fused` — the filter with every fix (gated; after
//! `tracking.reset_after_rejections` consecutive rejections the next fix
//! resets it).
//!
//! Must not: read files, import `config`, simulate, or see the truth (the
//! caller scores the estimates).

pub mod eskf;

use nalgebra::{Matrix4, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::check::{pos_of, Bound, Checker, ConfigError, Interval, Pos, Sp};
use crate::sim::imu::ImuSample;
use crate::sim::settings::motion::{check_imu, check_timing, RawImu, RawTiming};
use crate::sim::settings::{ImuConfig, TimingConfig};

pub use eskf::{chi2_4_quantile, wrap_pi, Cov15, Eskf, Fix, FixOutcome, Nominal, ProcessNoise};

/// Defaults and where they come from.
pub mod defaults {
    /// A fix is rejected when its squared Mahalanobis distance exceeds the
    /// χ²(4) quantile of this probability: 18.47 (PX4's EKF2 gates external
    /// vision at a few σ; 0.999 rejects one good fix in a thousand).
    pub const GATE_PROBABILITY: f64 = 0.999;
    /// Velocity at the start of a route (1σ, the filter starts at rest): a
    /// route starts at its first fix, wherever the drone is going then, so
    /// the cruise speed (`tracking.timing.speed_m_s` default, 0.5 m/s).
    pub const INIT_VELOCITY_SIGMA_M_S: f64 = 0.5;
    /// Roll and pitch at the start (1σ, the filter starts level): the
    /// flights lean 3° into a move and wobble 1° (`flights.oscillation`), so 4°.
    pub const INIT_TILT_SIGMA_DEG: f64 = 4.0;
    /// After this many consecutive fixes rejected by the gate, the filter is
    /// reset to the next fix (position and heading, at rest and level, the
    /// bias estimates kept) — a filter that has diverged would otherwise
    /// reject every later fix; PX4's EKF2 likewise resets to external vision
    /// when its fusion has been rejected for a while.
    pub const RESET_AFTER_REJECTIONS: usize = 5;
    /// The gaps (seconds without a fix) measured by withholding fixes (issue 13).
    pub const GAPS_S: [f64; 3] = [1.0, 2.0, 5.0];
    /// The level prior of the PnP fix (as `pnp_level` in the paper experiments).
    pub const PNP_MAX_TILT_DEG: f64 = 10.0;
    /// Fix sources: PnP and the best regressor.
    pub const FIX_SOURCES: [&str; 2] = ["pnp", "best"];
    /// Seconds of static alignment at rest before each flight (`tracking.alignment_s`; 0: none)
    /// (`sim::imu::static_alignment`): the filter starts from the gyro bias
    /// and accelerometer z bias it measured instead of zero with the
    /// datasheet's turn-on spread. PX4 and ArduPilot calibrate the gyro over
    /// a few seconds at rest at boot; 10 s brings the BMI088's 0.014 °/s/√Hz
    /// down to 0.0044 °/s (from a ±1 °/s turn-on offset).
    pub const ALIGNMENT_S: f64 = 10.0;
}

/// Where the fixes come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FixSource {
    /// `pose::estimate_level` on each frame's detections.
    Pnp,
    /// The held-out predictions of the regressor with the lowest
    /// cross-validated horizontal error.
    Best,
}

impl FixSource {
    pub const NAMES: [&'static str; 2] = ["pnp", "best"];
}

/// The covariance of the PnP fixes (`tracking.pnp_covariance`; both fitted
/// on the training rows, `eval::tracking`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PnpCovariance {
    /// One 1σ per channel for every fix: 1.4826 × the median |error|.
    Constant,
    /// By marker count and distance, scaled to a training mean NEES of 4 (the default).
    Distance,
}

impl PnpCovariance {
    pub const NAMES: [&'static str; 2] = ["distance", "constant"];
}

/// The checked `tracking:` section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackingConfig {
    pub timing: TimingConfig,
    pub imu: ImuConfig,
    pub gate_probability: f64,
    pub init_velocity_sigma_m_s: f64,
    pub init_tilt_sigma_deg: f64,
    pub fix_sources: Vec<FixSource>,
    pub gaps_s: Vec<f64>,
    pub pnp_max_tilt_deg: f64,
    pub reset_after_rejections: usize,
    /// Seconds of static alignment before each flight (0: none).
    pub alignment_s: f64,
    pub pnp_covariance: PnpCovariance,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        use defaults as d;
        TrackingConfig {
            timing: TimingConfig::default(),
            imu: ImuConfig::default(),
            gate_probability: d::GATE_PROBABILITY,
            init_velocity_sigma_m_s: d::INIT_VELOCITY_SIGMA_M_S,
            init_tilt_sigma_deg: d::INIT_TILT_SIGMA_DEG,
            fix_sources: vec![FixSource::Pnp, FixSource::Best],
            gaps_s: d::GAPS_S.to_vec(),
            pnp_max_tilt_deg: d::PNP_MAX_TILT_DEG,
            reset_after_rejections: d::RESET_AFTER_REJECTIONS,
            alignment_s: d::ALIGNMENT_S,
            pnp_covariance: PnpCovariance::Distance,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTracking {
    pub timing: Option<RawTiming>,
    pub imu: Option<RawImu>,
    pub gate_probability: Option<Sp<f64>>,
    pub init_velocity_sigma_m_s: Option<Sp<f64>>,
    pub init_tilt_sigma_deg: Option<Sp<f64>>,
    pub fix_sources: Option<Sp<Vec<Sp<String>>>>,
    pub gaps_s: Option<Sp<Vec<f64>>>,
    pub pnp_max_tilt_deg: Option<Sp<f64>>,
    pub reset_after_rejections: Option<Sp<i64>>,
    pub alignment_s: Option<Sp<f64>>,
    pub pnp_covariance: Option<Sp<String>>,
}

/// The longest static alignment (s).
pub const MAX_ALIGNMENT_S: f64 = 600.0;

/// Most gaps measured.
pub const MAX_GAPS: usize = 8;

/// Check the `tracking:` section.
pub fn check_tracking(raw: &RawTracking, ck: &Checker) -> Result<TrackingConfig, ConfigError> {
    use defaults as d;
    let timing = check_timing(raw.timing.as_ref(), ck)?;
    let imu = check_imu(raw.imu.as_ref(), ck)?;
    let open01 = Interval::new(Bound::Excl(0.0), Bound::Excl(1.0));
    let gate_probability = ck.f64_in("tracking.gate_probability", &raw.gate_probability, d::GATE_PROBABILITY, open01)?;
    let init_velocity_sigma_m_s = ck.f64_in(
        "tracking.init_velocity_sigma_m_s",
        &raw.init_velocity_sigma_m_s,
        d::INIT_VELOCITY_SIGMA_M_S,
        Interval::new(Bound::Excl(0.0), Bound::Incl(10.0)),
    )?;
    let init_tilt_sigma_deg =
        ck.f64_in("tracking.init_tilt_sigma_deg", &raw.init_tilt_sigma_deg, d::INIT_TILT_SIGMA_DEG, Interval::new(Bound::Excl(0.0), Bound::Incl(45.0)))?;
    let pnp_max_tilt_deg =
        ck.f64_in("tracking.pnp_max_tilt_deg", &raw.pnp_max_tilt_deg, d::PNP_MAX_TILT_DEG, Interval::new(Bound::Excl(0.0), Bound::Incl(90.0)))?;
    let fix_sources = match &raw.fix_sources {
        None => vec![FixSource::Pnp, FixSource::Best],
        Some(list) => {
            if list.value.is_empty() {
                return Err(ck.invalid("tracking.fix_sources", pos_of(list), "[]", format!("must list at least one of: {}", FixSource::NAMES.join(", "))));
            }
            let mut out = Vec::new();
            for (i, s) in list.value.iter().enumerate() {
                let key = format!("tracking.fix_sources[{i}]");
                let src = match ck.choice_value(&key, s, &FixSource::NAMES)? {
                    "pnp" => FixSource::Pnp,
                    _ => FixSource::Best,
                };
                if out.contains(&src) {
                    return Err(ck.invalid(&key, pos_of(s), format!("{:?}", s.value), "must not repeat a fix source"));
                }
                out.push(src);
            }
            out
        }
    };
    let gaps_s = match &raw.gaps_s {
        None => d::GAPS_S.to_vec(),
        Some(g) => {
            let allowed = format!("must be a list of 1 to {MAX_GAPS} gap lengths, each a number in (0, 60] seconds");
            if g.value.is_empty() || g.value.len() > MAX_GAPS {
                return Err(ck.invalid("tracking.gaps_s", pos_of(g), format!("{:?}", g.value), allowed));
            }
            if let Some(i) = g.value.iter().position(|v| !(v.is_finite() && *v > 0.0 && *v <= 60.0)) {
                return Err(ck.invalid(&format!("tracking.gaps_s[{i}]"), pos_of(g), format!("{:?}", g.value), allowed));
            }
            g.value.clone()
        }
    };
    let reset_after_rejections = ck.count_in("tracking.reset_after_rejections", &raw.reset_after_rejections, d::RESET_AFTER_REJECTIONS, 1, 1000)?;
    let alignment_s = ck.f64_in("tracking.alignment_s", &raw.alignment_s, d::ALIGNMENT_S, Interval::closed(0.0, MAX_ALIGNMENT_S))?;
    let pnp_covariance = match &raw.pnp_covariance {
        None => PnpCovariance::Distance,
        Some(v) => match ck.choice_value("tracking.pnp_covariance", v, &PnpCovariance::NAMES)? {
            "constant" => PnpCovariance::Constant,
            _ => PnpCovariance::Distance,
        },
    };
    Ok(TrackingConfig {
        timing,
        imu,
        gate_probability,
        init_velocity_sigma_m_s,
        init_tilt_sigma_deg,
        fix_sources,
        gaps_s,
        pnp_max_tilt_deg,
        reset_after_rejections,
        alignment_s,
        pnp_covariance,
    })
}

/// The position of the `tracking:` key, for errors about the whole section.
pub fn section_pos(ck: &Checker) -> Pos {
    ck.top_key_pos("tracking")
}

/// The estimate at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameEstimate {
    pub position: Vector3<f64>,
    pub yaw_rad: f64,
    /// Body → world.
    pub attitude: UnitQuaternion<f64>,
    /// The filter state after this frame (None for `fixes`).
    pub filter: Option<(Nominal, Cov15)>,
}

/// What one route's run did besides the estimates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RouteCounts {
    pub applied: usize,
    pub rejected: usize,
    pub singular: usize,
    /// Resets to a fix after `reset_after` consecutive rejections.
    pub resets: usize,
}

/// One route through the filter.
pub struct RouteInput<'a> {
    /// IMU samples from t = 0 at a fixed period, sample `k` covering `[t_k, t_k + period]`.
    pub imu: &'a [ImuSample],
    /// The time of each frame (non-decreasing, within the IMU record).
    pub frame_t: &'a [f64],
    /// The fix of each frame, if any.
    pub fixes: &'a [Option<Fix>],
    /// The filter's start (at `frame_t[0]`).
    pub init: Nominal,
    pub init_cov: Cov15,
    pub noise: ProcessNoise,
    pub gravity: Vector3<f64>,
    /// Squared-Mahalanobis gate.
    pub gate: f64,
    /// Consecutive rejections after which the next fix resets the filter
    /// (`usize::MAX`: never), and the start's velocity and tilt 1σ used then.
    pub reset_after: usize,
    pub reset_sigmas: (f64, f64),
}

/// The filter's estimate at every frame of `r`, using the fix of frame `k`
/// only when `use_fix(k)`; the first frame is the start (its fix is not
/// applied again).
pub fn run_route(r: &RouteInput, use_fix: &dyn Fn(usize) -> bool) -> (Vec<FrameEstimate>, RouteCounts) {
    let mut f = Eskf::new(r.init, r.init_cov, r.noise, r.gravity);
    let mut counts = RouteCounts::default();
    let mut streak = 0usize;
    let mut out = Vec::with_capacity(r.frame_t.len());
    let dt = if r.imu.len() >= 2 { r.imu[1].t_s - r.imu[0].t_s } else { 0.0 };
    let mut t = r.frame_t.first().copied().unwrap_or(0.0);
    let mut k = if dt > 0.0 { ((t - r.imu[0].t_s) / dt).floor().max(0.0) as usize } else { 0 };
    for (i, &tf) in r.frame_t.iter().enumerate() {
        // Whole and partial IMU intervals up to the frame.
        while dt > 0.0 && k < r.imu.len() && t < tf - 1e-12 {
            let a = &r.imu[k];
            let period_end = a.t_s + dt;
            let end = period_end.min(tf);
            let h = end - t;
            if h > 0.0 {
                f.propagate(&a.accel, &a.gyro, h);
            }
            t = end;
            if end >= period_end - 1e-12 {
                k += 1;
            }
        }
        if i > 0 && use_fix(i) {
            if let Some(fix) = &r.fixes[i] {
                if streak >= r.reset_after {
                    reset_to(&mut f, fix, r.reset_sigmas);
                    counts.resets += 1;
                    streak = 0;
                } else {
                    match f.update(fix, r.gate) {
                        FixOutcome::Applied { .. } => {
                            counts.applied += 1;
                            streak = 0;
                        }
                        FixOutcome::Rejected { .. } => {
                            counts.rejected += 1;
                            streak += 1;
                        }
                        FixOutcome::Singular => counts.singular += 1,
                    }
                }
            }
        }
        out.push(FrameEstimate { position: f.x.p, yaw_rad: f.x.yaw(), attitude: f.x.q, filter: Some((f.x, f.cov)) });
    }
    (out, counts)
}

/// Reset `f` to `fix`: position and heading from it, at rest and level
/// (1σ `sigmas` = velocity, tilt), the bias estimates and their covariance kept.
fn reset_to(f: &mut Eskf, fix: &Fix, sigmas: (f64, f64)) {
    let (mut x, mut p) = initial_state(fix, sigmas.0, sigmas.1, 0.0, 0.0);
    x.ab = f.x.ab;
    x.wb = f.x.wb;
    for i in eskf::AB..15 {
        for j in eskf::AB..15 {
            p[(i, j)] = f.cov[(i, j)];
        }
    }
    *f = Eskf::new(x, p, f.noise, f.g);
}

/// The `fixes` method: the latest fix held (the first frame must have one;
/// frames before any fix are `None`).
pub fn hold_fixes(fixes: &[Option<Fix>], use_fix: &dyn Fn(usize) -> bool) -> Vec<Option<(Vector3<f64>, f64)>> {
    let mut last = None;
    fixes
        .iter()
        .enumerate()
        .map(|(i, fx)| {
            if let Some(fx) = fx.as_ref().filter(|_| i == 0 || use_fix(i)) {
                last = Some((fx.position, fx.yaw_rad));
            }
            last
        })
        .collect()
}

/// The filter start from a fix: position and yaw from it (with its
/// covariance), at rest and level (with the stated 1σ), biases zero with the
/// IMU's turn-on spread.
pub fn initial_state(fix: &Fix, vel_sigma: f64, tilt_sigma_rad: f64, gyro_turn_on: f64, accel_turn_on: f64) -> (Nominal, Cov15) {
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, fix.yaw_rad);
    let x = Nominal { p: fix.position, v: Vector3::zeros(), q, ab: Vector3::zeros(), wb: Vector3::zeros() };
    let mut p = Cov15::zeros();
    for i in 0..3 {
        for j in 0..3 {
            p[(eskf::P + i, eskf::P + j)] = fix.cov[(i, j)];
        }
        p[(eskf::V + i, eskf::V + i)] = vel_sigma * vel_sigma;
        p[(eskf::AB + i, eskf::AB + i)] = accel_turn_on * accel_turn_on;
        p[(eskf::WB + i, eskf::WB + i)] = gyro_turn_on * gyro_turn_on;
    }
    p[(eskf::TH, eskf::TH)] = tilt_sigma_rad * tilt_sigma_rad;
    p[(eskf::TH + 1, eskf::TH + 1)] = tilt_sigma_rad * tilt_sigma_rad;
    // Yaw about world z at level attitude is the body z error.
    p[(eskf::TH + 2, eskf::TH + 2)] = fix.cov[(3, 3)];
    (x, p)
}

/// A diagonal fix covariance from 1σ values (m, m, m, rad).
pub fn diag_cov(sigmas: [f64; 4]) -> Matrix4<f64> {
    Matrix4::from_diagonal(&nalgebra::Vector4::from(sigmas.map(|s| s * s)))
}

#[cfg(test)]
mod tests;
