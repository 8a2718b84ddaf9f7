//! The `tracking.timing:` and `tracking.imu:` sections of an experiment: the
//! flights' time base and the simulated IMU (issue 13), each a raw YAML form,
//! a checked type with documented defaults, and a checker.
//!
//! Only `vfmbench track` reads them: the datasets of `vfmbench experiment` are
//! untouched by either (the time base only says *when* each recorded step pose
//! is reached).
//!
//! Must not: build trajectories or draw IMU samples (that is `sim::timing` and
//! `sim::imu`) or know other sections.

use serde::{Deserialize, Serialize};

use crate::check::{Bound, Checker, ConfigError, Interval, Sp};

/// Defaults and where they come from. The IMU is modelled on the Bosch
/// BMI088, the IMU of common flight controllers (Pixhawk 4 / 6C class, the
/// Crazyflie 2.1). Its figures were checked (session 19) against the data
/// sheet as quoted by several independent projects' simulation and driver
/// notes found with the search tool — BST-BMI088-DS000-19 (rev. 1.9),
/// table 4 (accelerometer) and table 5 (gyroscope) — not against the PDF
/// first-hand: gyro noise density 0.014 °/s/√Hz; zero-rate offset ±1 °/s
/// (offset cancellation off); gyro offset drift (TCO) ±0.015 °/s/K;
/// accelerometer noise density 160 µg/√Hz on x and y and 190 µg/√Hz on z;
/// zero-g offset ±20 mg; accelerometer TCO < 0.2 mg/K. The sources agree that
/// the data sheet gives **no bias-instability (Allan) figure** for either
/// sensor, so both `*_bias_instability_*` defaults are assumptions.
pub mod defaults {
    /// Cruise speed of a small indoor drone inspecting racks (issue 13's example).
    pub const SPEED_M_S: f64 = 0.5;
    /// Yaw rate while turning (issue 13's example).
    pub const YAW_RATE_DEG_S: f64 = 45.0;
    /// Camera frame rate: a low-cost drone's vision stream processed on board.
    /// One frame per step; a step never lasts less than one frame period.
    pub const CAMERA_HZ: f64 = 10.0;
    /// IMU output rate: 200 Hz, one of the BMI088 gyroscope's output data
    /// rates (100–2000 Hz).
    pub const IMU_RATE_HZ: f64 = 200.0;
    /// BMI088 gyroscope noise density: 0.014 °/s/√Hz (data sheet rev. 1.9, table 5).
    pub const GYRO_NOISE_DPS_RTHZ: f64 = 0.014;
    /// Gyroscope bias instability: **an assumption** — the BMI088 data sheet
    /// gives none; 2 °/h is a typical in-run bias stability of consumer MEMS
    /// gyroscopes of its class (not checked against any one data sheet).
    /// Modelled as a random walk whose 1σ growth over
    /// [`BIAS_WALK_HORIZON_S`] equals it.
    pub const GYRO_BIAS_INSTABILITY_DPH: f64 = 2.0;
    /// BMI088 gyroscope zero-rate offset: ±1 °/s (data sheet rev. 1.9,
    /// table 5, offset cancellation off), used as the 1σ of the turn-on bias
    /// drawn once per flight.
    pub const GYRO_TURN_ON_BIAS_DPS: f64 = 1.0;
    /// Accelerometer noise density: 175 µg/√Hz, **an isotropic stand-in**
    /// for the BMI088's 160 µg/√Hz on x and y and 190 µg/√Hz on z (data sheet
    /// rev. 1.9, table 4; the model has one density for all three axes).
    pub const ACCEL_NOISE_UG_RTHZ: f64 = 175.0;
    /// Accelerometer bias instability: **an assumption** — the BMI088 data
    /// sheet gives none; 40 µg is a typical consumer-MEMS Allan minimum,
    /// modelled as a random walk like the gyroscope's.
    pub const ACCEL_BIAS_INSTABILITY_UG: f64 = 40.0;
    /// BMI088 accelerometer zero-g offset: ±20 mg (data sheet rev. 1.9,
    /// table 4), used as the 1σ of the turn-on bias drawn once per flight.
    pub const ACCEL_TURN_ON_BIAS_MG: f64 = 20.0;
    /// Standard gravity (CGPM 1901): 9.80665 m/s², acting along −z of the world.
    pub const GRAVITY_M_S2: f64 = 9.80665;
    /// The horizon over which a bias instability is reached by the random walk.
    pub const BIAS_WALK_HORIZON_S: f64 = 100.0;
}

/// When each step pose of a flight is reached.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingConfig {
    pub speed_m_s: f64,
    pub yaw_rate_deg_s: f64,
    pub camera_hz: f64,
}

impl Default for TimingConfig {
    fn default() -> Self {
        TimingConfig { speed_m_s: defaults::SPEED_M_S, yaw_rate_deg_s: defaults::YAW_RATE_DEG_S, camera_hz: defaults::CAMERA_HZ }
    }
}

impl TimingConfig {
    /// Seconds per step: the longest of a `step_m` move at the speed, a
    /// `yaw_step_deg` turn at the yaw rate and one camera frame period.
    pub fn step_s(&self, step_m: f64, yaw_step_deg: f64) -> f64 {
        (step_m / self.speed_m_s).max(yaw_step_deg / self.yaw_rate_deg_s).max(1.0 / self.camera_hz)
    }
}

/// The simulated IMU (body frame: x forward, y left, z up), in SI units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImuConfig {
    pub rate_hz: f64,
    pub gyro_noise_dps_rthz: f64,
    pub gyro_bias_instability_dph: f64,
    pub gyro_turn_on_bias_dps: f64,
    pub accel_noise_ug_rthz: f64,
    pub accel_bias_instability_ug: f64,
    pub accel_turn_on_bias_mg: f64,
    pub gravity_m_s2: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        use defaults as d;
        ImuConfig {
            rate_hz: d::IMU_RATE_HZ,
            gyro_noise_dps_rthz: d::GYRO_NOISE_DPS_RTHZ,
            gyro_bias_instability_dph: d::GYRO_BIAS_INSTABILITY_DPH,
            gyro_turn_on_bias_dps: d::GYRO_TURN_ON_BIAS_DPS,
            accel_noise_ug_rthz: d::ACCEL_NOISE_UG_RTHZ,
            accel_bias_instability_ug: d::ACCEL_BIAS_INSTABILITY_UG,
            accel_turn_on_bias_mg: d::ACCEL_TURN_ON_BIAS_MG,
            gravity_m_s2: d::GRAVITY_M_S2,
        }
    }
}

/// One micro-g in m/s² (with standard gravity).
const UG: f64 = 1e-6 * defaults::GRAVITY_M_S2;

/// The IMU's noise figures in SI units (rad, m, s), as the filter and the
/// simulation use them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuNoise {
    /// White noise densities: rad/s/√Hz and m/s²/√Hz.
    pub gyro_noise: f64,
    pub accel_noise: f64,
    /// Bias random-walk densities: rad/s/√s and m/s²/√s.
    pub gyro_walk: f64,
    pub accel_walk: f64,
    /// 1σ of the turn-on biases: rad/s and m/s².
    pub gyro_turn_on: f64,
    pub accel_turn_on: f64,
}

impl ImuConfig {
    /// The noise figures in SI units.
    pub fn noise(&self) -> ImuNoise {
        let h = defaults::BIAS_WALK_HORIZON_S.sqrt();
        ImuNoise {
            gyro_noise: self.gyro_noise_dps_rthz.to_radians(),
            accel_noise: self.accel_noise_ug_rthz * UG,
            gyro_walk: (self.gyro_bias_instability_dph / 3600.0).to_radians() / h,
            accel_walk: self.accel_bias_instability_ug * UG / h,
            gyro_turn_on: self.gyro_turn_on_bias_dps.to_radians(),
            accel_turn_on: self.accel_turn_on_bias_mg * 1e3 * UG,
        }
    }

    /// Seconds between samples.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTiming {
    pub speed_m_s: Option<Sp<f64>>,
    pub yaw_rate_deg_s: Option<Sp<f64>>,
    pub camera_hz: Option<Sp<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawImu {
    pub rate_hz: Option<Sp<f64>>,
    pub gyro_noise_dps_rthz: Option<Sp<f64>>,
    pub gyro_bias_instability_dph: Option<Sp<f64>>,
    pub gyro_turn_on_bias_dps: Option<Sp<f64>>,
    pub accel_noise_ug_rthz: Option<Sp<f64>>,
    pub accel_bias_instability_ug: Option<Sp<f64>>,
    pub accel_turn_on_bias_mg: Option<Sp<f64>>,
    pub gravity_m_s2: Option<Sp<f64>>,
}

/// Check `tracking.timing` (absent: all defaults).
pub fn check_timing(raw: Option<&RawTiming>, ck: &Checker) -> Result<TimingConfig, ConfigError> {
    use defaults as d;
    let empty = RawTiming::default();
    let r = raw.unwrap_or(&empty);
    let positive_to = |hi: f64| Interval::new(Bound::Excl(0.0), Bound::Incl(hi));
    Ok(TimingConfig {
        speed_m_s: ck.f64_in("tracking.timing.speed_m_s", &r.speed_m_s, d::SPEED_M_S, positive_to(20.0))?,
        yaw_rate_deg_s: ck.f64_in("tracking.timing.yaw_rate_deg_s", &r.yaw_rate_deg_s, d::YAW_RATE_DEG_S, positive_to(720.0))?,
        camera_hz: ck.f64_in("tracking.timing.camera_hz", &r.camera_hz, d::CAMERA_HZ, Interval::closed(1.0, 240.0))?,
    })
}

/// Check `tracking.imu` (absent: the BMI088 defaults).
pub fn check_imu(raw: Option<&RawImu>, ck: &Checker) -> Result<ImuConfig, ConfigError> {
    use defaults as d;
    let empty = RawImu::default();
    let r = raw.unwrap_or(&empty);
    let up_to = |hi: f64| Interval::closed(0.0, hi);
    Ok(ImuConfig {
        rate_hz: ck.f64_in("tracking.imu.rate_hz", &r.rate_hz, d::IMU_RATE_HZ, Interval::closed(20.0, 4000.0))?,
        gyro_noise_dps_rthz: ck.f64_in("tracking.imu.gyro_noise_dps_rthz", &r.gyro_noise_dps_rthz, d::GYRO_NOISE_DPS_RTHZ, up_to(10.0))?,
        gyro_bias_instability_dph: ck.f64_in(
            "tracking.imu.gyro_bias_instability_dph",
            &r.gyro_bias_instability_dph,
            d::GYRO_BIAS_INSTABILITY_DPH,
            up_to(3600.0),
        )?,
        gyro_turn_on_bias_dps: ck.f64_in("tracking.imu.gyro_turn_on_bias_dps", &r.gyro_turn_on_bias_dps, d::GYRO_TURN_ON_BIAS_DPS, up_to(100.0))?,
        accel_noise_ug_rthz: ck.f64_in("tracking.imu.accel_noise_ug_rthz", &r.accel_noise_ug_rthz, d::ACCEL_NOISE_UG_RTHZ, up_to(100_000.0))?,
        accel_bias_instability_ug: ck.f64_in(
            "tracking.imu.accel_bias_instability_ug",
            &r.accel_bias_instability_ug,
            d::ACCEL_BIAS_INSTABILITY_UG,
            up_to(100_000.0),
        )?,
        accel_turn_on_bias_mg: ck.f64_in("tracking.imu.accel_turn_on_bias_mg", &r.accel_turn_on_bias_mg, d::ACCEL_TURN_ON_BIAS_MG, up_to(1000.0))?,
        gravity_m_s2: ck.f64_in("tracking.imu.gravity_m_s2", &r.gravity_m_s2, d::GRAVITY_M_S2, Interval::closed(9.7, 9.9))?,
    })
}
