//! The simulated world: pure geometry and dynamics, no I/O.
//!
//! Owns: the warehouse layout (`world`: hall, racks, markers, boxes), the drone's
//! random flights (`flight`: the 5 cm / 5° step planner and the attitude and
//! position perturbations), the camera model (`camera`: pinhole projection, mount)
//! and the geometric primitives they share (`geometry`); for tracking, the
//! flights' time base (`timing`: minimum-jerk motion between the step poses)
//! and the IMU that feels it (`imu`).
//!
//! Frames: the world frame is x east (0…hall x), y north (0…hall y), z up, in
//! metres; yaw is measured from +x, counter-clockwise, in degrees at the edges of
//! the crate and radians inside. The drone body frame is x forward, y left, z up.
//! The camera frame is OpenCV's: x right, y down, z along the optical axis.
//!
//! Must not: read files, print, or draw random numbers from anything but the
//! `rng` streams it is handed. Everything here is deterministic given a seed.

pub mod camera;
pub mod flight;
pub mod geometry;
pub mod imu;
pub mod settings;
pub mod timing;
pub mod world;

pub use camera::Camera;
pub use flight::{simulate_flights, Flight, FlightFrame};
pub use geometry::{Obb, Pose};
pub use world::Warehouse;

/// Why a simulation could not produce its frames.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("world: {0}")]
    Layout(String),
    #[error(
        "flight {flight}: found no free {what} point in 10000 draws; the altitude band or clearance leaves no room (flights.altitude_m, flights.clearance_m)"
    )]
    NoFreeSpace { flight: usize, what: &'static str },
    #[error(
        "the flight planner's grid would hold {cells:.0} cells (flights.step_m spacing over world.hall_m, less flights.clearance_m), more than the limit of {limit}; raise flights.step_m or shrink world.hall_m"
    )]
    PlannerGrid { cells: f64, limit: u64 },
    #[error("the {flights} flights saw a marker in only {got} frames, fewer than flights.samples = {wanted}; raise flights.count or flights.max_steps, or lower flights.samples")]
    NotEnoughSamples { flights: usize, got: usize, wanted: usize },
}
