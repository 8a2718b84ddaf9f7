//! The `flights:` section of an experiment (§2.1): its raw YAML form, the checked
//! [`FlightConfig`] with documented defaults, and its checker.
//!
//! Must not: fly (that is `sim::flight`) or know other sections; the rules that
//! span sections (altitude within the hall, the planner's grid) are in
//! `sim::settings`.

use serde::{Deserialize, Serialize};

use crate::check::{pos_of, Bound, Checker, ConfigError, Interval, Pos, Sp};

use super::world::{RawWorld, WorldConfig};

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones 2023, 7(1):3.
pub mod defaults {
    /// §2.1: "200 rounds of flights were made at random start-stop points".
    pub const FLIGHTS: usize = 200;
    /// §2: "data were collected from a total of 11,703 points".
    pub const SAMPLES: usize = 11_703;
    /// §2.1: "made to move in 5 cm steps on a single axis each time".
    pub const STEP_M: f64 = 0.05;
    /// §2.1: "The yaw angle of the drone at each step was also set to 5°".
    pub const YAW_STEP_DEG: f64 = 5.0;
    /// Flight altitude band: §2.1 says only "random ... heights". 1–3 m keeps the
    /// drone between the lower shelves and above the 2 m racks; chosen by the
    /// calibration sweep (docs/calibration.md).
    pub const ALTITUDE_M: [f64; 2] = [1.0, 3.0];
    /// Distance the flight planner keeps from racks and walls: about a small
    /// quadrotor's radius plus a margin.
    pub const CLEARANCE_M: f64 = 0.3;
    /// Safety cap on steps per flight (a flight that cannot reach its stop point
    /// ends here).
    pub const MAX_STEPS: usize = 5_000;
    /// Hover position wander (1σ), a small indoor quadrotor holding position.
    pub const POSITION_SIGMA_M: f64 = 0.01;
    /// Roll/pitch oscillation (1σ) of a hovering quadrotor.
    pub const ATTITUDE_SIGMA_DEG: f64 = 1.0;
    /// Heading jitter (1σ).
    pub const YAW_SIGMA_DEG: f64 = 0.5;
    /// AR(1) coefficient of the perturbations from one step to the next (0 = white).
    pub const CORRELATION: f64 = 0.8;
    /// Lean while translating (§2: "it was also made to perform yaw and pitch
    /// movements"): a multirotor tilts into the direction it moves.
    pub const TILT_DEG: f64 = 3.0;
}

/// Random drone flights (§2.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightConfig {
    pub count: usize,
    pub samples: usize,
    pub step_m: f64,
    pub yaw_step_deg: f64,
    pub altitude_m: [f64; 2],
    pub clearance_m: f64,
    pub max_steps: usize,
    pub oscillation: OscillationConfig,
}

/// Attitude and position perturbations "as in real dynamics" (§2.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OscillationConfig {
    pub position_sigma_m: f64,
    pub attitude_sigma_deg: f64,
    pub yaw_sigma_deg: f64,
    pub correlation: f64,
    pub tilt_deg: f64,
}

impl Default for OscillationConfig {
    fn default() -> Self {
        use defaults as d;
        OscillationConfig {
            position_sigma_m: d::POSITION_SIGMA_M,
            attitude_sigma_deg: d::ATTITUDE_SIGMA_DEG,
            yaw_sigma_deg: d::YAW_SIGMA_DEG,
            correlation: d::CORRELATION,
            tilt_deg: d::TILT_DEG,
        }
    }
}

impl Default for FlightConfig {
    fn default() -> Self {
        use defaults as d;
        FlightConfig {
            count: d::FLIGHTS,
            samples: d::SAMPLES,
            step_m: d::STEP_M,
            yaw_step_deg: d::YAW_STEP_DEG,
            altitude_m: d::ALTITUDE_M,
            clearance_m: d::CLEARANCE_M,
            max_steps: d::MAX_STEPS,
            oscillation: OscillationConfig::default(),
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFlights {
    pub count: Option<Sp<i64>>,
    pub samples: Option<Sp<i64>>,
    pub step_m: Option<Sp<f64>>,
    pub yaw_step_deg: Option<Sp<f64>>,
    pub altitude_m: Option<Sp<Vec<f64>>>,
    pub clearance_m: Option<Sp<f64>>,
    pub max_steps: Option<Sp<i64>>,
    pub oscillation: Option<RawOscillation>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOscillation {
    pub position_sigma_m: Option<Sp<f64>>,
    pub attitude_sigma_deg: Option<Sp<f64>>,
    pub yaw_sigma_deg: Option<Sp<f64>>,
    pub correlation: Option<Sp<f64>>,
    pub tilt_deg: Option<Sp<f64>>,
}

pub fn check_flights(raw: Option<&RawFlights>, ck: &Checker) -> Result<FlightConfig, ConfigError> {
    use defaults as d;
    let empty = RawFlights::default();
    let r = raw.unwrap_or(&empty);
    let count = ck.count_in("flights.count", &r.count, d::FLIGHTS, 1, 1_000_000)?;
    let samples = ck.count_in("flights.samples", &r.samples, d::SAMPLES, 10, 10_000_000)?;
    let step_m = ck.f64_in("flights.step_m", &r.step_m, d::STEP_M, Interval::new(Bound::Excl(0.0), Bound::Incl(1.0)))?;
    let yaw_step_deg = ck.f64_in("flights.yaw_step_deg", &r.yaw_step_deg, d::YAW_STEP_DEG, Interval::new(Bound::Excl(0.0), Bound::Incl(90.0)))?;
    let altitude_m = ck.f64_range("flights.altitude_m", &r.altitude_m, d::ALTITUDE_M, Interval::new(Bound::Excl(0.0), Bound::Incl(1000.0)))?;
    let clearance_m = ck.f64_in("flights.clearance_m", &r.clearance_m, d::CLEARANCE_M, Interval::closed(0.0, 5.0))?;
    let max_steps = ck.count_in("flights.max_steps", &r.max_steps, d::MAX_STEPS, 1, 10_000_000)?;
    let o = r.oscillation.as_ref();
    let oscillation = OscillationConfig {
        position_sigma_m: ck.f64_in(
            "flights.oscillation.position_sigma_m",
            &o.and_then(|o| o.position_sigma_m.clone()),
            d::POSITION_SIGMA_M,
            Interval::closed(0.0, 0.5),
        )?,
        attitude_sigma_deg: ck.f64_in(
            "flights.oscillation.attitude_sigma_deg",
            &o.and_then(|o| o.attitude_sigma_deg.clone()),
            d::ATTITUDE_SIGMA_DEG,
            Interval::closed(0.0, 30.0),
        )?,
        yaw_sigma_deg: ck.f64_in(
            "flights.oscillation.yaw_sigma_deg",
            &o.and_then(|o| o.yaw_sigma_deg.clone()),
            d::YAW_SIGMA_DEG,
            Interval::closed(0.0, 30.0),
        )?,
        correlation: ck.f64_in(
            "flights.oscillation.correlation",
            &o.and_then(|o| o.correlation.clone()),
            d::CORRELATION,
            Interval::new(Bound::Incl(0.0), Bound::Excl(1.0)),
        )?,
        tilt_deg: ck.f64_in("flights.oscillation.tilt_deg", &o.and_then(|o| o.tilt_deg.clone()), d::TILT_DEG, Interval::closed(0.0, 45.0))?,
    };
    Ok(FlightConfig { count, samples, step_m, yaw_step_deg, altitude_m, clearance_m, max_steps, oscillation })
}

/// The flight planner's lattice (`sim::flight`) must stay within
/// `MAX_PLANNER_CELLS`: its time and memory grow with (hall / step)².
pub(super) fn check_planner_grid(
    world: &WorldConfig,
    flights: &FlightConfig,
    raw_world: Option<&RawWorld>,
    raw_flights: Option<&RawFlights>,
    ck: &Checker,
) -> Result<(), ConfigError> {
    use crate::sim::flight::{planner_cells, planner_side_cells, MAX_PLANNER_CELLS};
    let ([hx, hy, _], step, cl) = (world.hall_m, flights.step_m, flights.clearance_m);
    let cells = planner_cells(world.hall_m, step, cl);
    if cells <= MAX_PLANNER_CELLS as f64 {
        return Ok(());
    }
    // The smallest step that fits: (ax/s + 1)(ay/s + 1) = limit, solved for 1/s,
    // rounded up in its 3rd significant digit so that it does fit.
    let (ax, ay, n) = (hx - 2.0 * cl, hy - 2.0 * cl, MAX_PLANNER_CELLS as f64);
    let u = (-(ax + ay) + ((ax + ay).powi(2) + 4.0 * ax * ay * (n - 1.0)).sqrt()) / (2.0 * ax * ay);
    let min_step = round_up_3(1.0 / u);
    let big = |v: f64| if v < 1e15 { format!("{v:.0}") } else { format!("{v:.3e}") };
    let why = format!(
        "the flight planner's grid, (floor((hall_x - 2*clearance) / step) + 1) x (floor((hall_y - 2*clearance) / step) + 1) = {} x {} = {} cells \
         for hall_x {hx} m and hall_y {hy} m (world.hall_m), flights.clearance_m {cl} and flights.step_m {step}, exceeds the limit of {MAX_PLANNER_CELLS} cells \
         (time and memory grow with it); use flights.step_m >= {min_step} m for this hall, or a smaller world.hall_m",
        big(planner_side_cells(hx, step, cl)),
        big(planner_side_cells(hy, step, cl)),
        big(cells),
    );
    let step_pos = raw_flights.and_then(|f| f.step_m.as_ref()).map(pos_of);
    let hall_pos = raw_world.and_then(|w| w.hall_m.as_ref()).map(pos_of);
    // Blame the step when it was set (or nothing was), else the hall.
    Err(match (step_pos, hall_pos) {
        (None, Some(p)) => ck.invalid("world.hall_m", p, format!("{:?}", world.hall_m), why),
        (p, _) => ck.invalid("flights.step_m", p.unwrap_or(Pos::UNKNOWN), step, why),
    })
}

/// `v` rounded up to 3 significant digits.
fn round_up_3(v: f64) -> f64 {
    let scale = 10f64.powi(2 - v.abs().log10().floor() as i32);
    (v * scale).ceil() / scale
}
