//! The simulation's sections of an experiment — `world:`, `flights:`, `camera:`,
//! and the tracking run's `tracking.timing:` / `tracking.imu:` (`motion`) —
//! each in its own file (raw YAML form, checked type with documented
//! defaults, checker), and the rules that span them ([`check_sim`]).
//!
//! Adding a key to one of these sections is one field in its `Raw…` type, one
//! field and one default in its checked type, and one line in its checker, all
//! in that section's file.
//!
//! Must not: simulate, or know sections outside the simulation (`config`
//! composes the whole experiment).

pub mod camera;
pub mod flights;
pub mod motion;
pub mod world;

use serde::Serialize;

use crate::check::{pos_of, Checker, ConfigError, Pos, Sp};

pub use camera::{CameraConfig, CornerRefinement, Observation, RawCamera};
pub use flights::{FlightConfig, OscillationConfig, RawFlights, RawOscillation};
pub use motion::{ImuConfig, ImuNoise, RawImu, RawTiming, TimingConfig};
pub use world::{IslandFaces, RawWorld, WorldConfig};

/// The simulation that produces the dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimConfig {
    pub world: WorldConfig,
    pub flights: FlightConfig,
    pub camera: CameraConfig,
}

/// Check the three simulation sections (each may be absent: all defaults) and
/// the rules between them: the altitude band inside the hall, the racks fitting
/// the hall, and the flight planner's grid within its limit.
pub fn check_sim(
    world: Option<&Sp<RawWorld>>,
    flights: Option<&Sp<RawFlights>>,
    camera: Option<&Sp<RawCamera>>,
    ck: &Checker,
) -> Result<SimConfig, ConfigError> {
    let (raw_world, raw_flights) = (world.map(|s| &s.value), flights.map(|s| &s.value));
    let sim = SimConfig {
        world: world::check_world(raw_world, ck)?,
        flights: flights::check_flights(raw_flights, ck)?,
        camera: camera::check_camera(camera.map(|s| &s.value), ck)?,
    };
    let hall_z = sim.world.hall_m[2];
    let alt = sim.flights.altitude_m;
    if alt[1] > hall_z - sim.flights.clearance_m || alt[0] < sim.flights.clearance_m {
        let p = raw_flights.and_then(|f| f.altitude_m.as_ref()).map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid(
            "flights.altitude_m",
            p,
            format!("{alt:?}"),
            format!("must lie within [clearance, hall height - clearance] = [{}, {}] m", sim.flights.clearance_m, hall_z - sim.flights.clearance_m),
        ));
    }
    if let Err(msg) = super::world::check_layout(&sim.world) {
        return Err(ck.invalid("world", ck.top_key_pos("world"), "(rack settings)", msg));
    }
    flights::check_planner_grid(&sim.world, &sim.flights, raw_world, raw_flights, ck)?;
    Ok(sim)
}

/// Configurations pinned for unit tests whose hand-placed geometry was written
/// against them (centre row facing x, a 640×480 / 70° camera, noise-free
/// corners), so that recalibrating the defaults does not move a test's marker.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::{CameraConfig, IslandFaces, WorldConfig};

    pub fn world() -> WorldConfig {
        WorldConfig { island_faces: IslandFaces::X, ..WorldConfig::default() }
    }

    pub fn camera() -> CameraConfig {
        CameraConfig { resolution_px: [640, 480], hfov_deg: 70.0, min_side_px: 12.0, pixel_noise_px: 0.0, ..CameraConfig::default() }
    }
}
