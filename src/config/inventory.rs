//! An inventory file (`vfmbench count`, e.g. experiments/inventory.yaml): the
//! warehouse (`world:`, checked by `sim::settings`) and the survey (`count:`,
//! checked by `count::settings`), plus `name`, `seed` and `description`.
//!
//! Must not: count or render (it validates and fills defaults).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::check::{pos_of, valid_name, Checker, ConfigError, ConfigErrorKind, Pos, Sp, NAME_RULE};
use crate::count::settings::{check_count, CountConfig, RawCount};
use crate::sim::settings::world::check_world;
use crate::sim::settings::{RawWorld, WorldConfig};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawInventory {
    pub name: Option<Sp<String>>,
    pub seed: Option<Sp<i128>>,
    pub description: Option<Sp<String>>,
    pub world: Option<Sp<RawWorld>>,
    pub count: Option<RawCount>,
}

/// A validated inventory file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inventory {
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub world: WorldConfig,
    pub count: CountConfig,
}

/// Read and validate an inventory file.
pub fn load(path: &Path) -> Result<Inventory, ConfigError> {
    let src = std::fs::read_to_string(path).map_err(|e| ConfigError::io(path, &e))?;
    parse(&src, path)
}

pub fn parse(src: &str, file: &Path) -> Result<Inventory, ConfigError> {
    if src.trim().is_empty() {
        return Err(ConfigError::new(
            file,
            Pos::UNKNOWN,
            ConfigErrorKind::Syntax("the inventory file is empty; see experiments/inventory.yaml for the keys".into()),
            None,
        ));
    }
    let mut path = String::new();
    let parsed: Result<RawInventory, serde_saphyr::Error> = serde_saphyr::with_deserializer_from_str_with_options(src, super::yaml_options(), |de| {
        let mut track = serde_path_to_error::Track::new();
        let res = serde::Deserialize::deserialize(serde_path_to_error::Deserializer::new(de, &mut track));
        if res.is_err() {
            path = track.path().to_string();
        }
        res
    });
    let raw = parsed.map_err(|e| super::syntax::syntax_error(file, src, &e, &path))?;
    let ck = Checker::new(file, src);
    let name = match &raw.name {
        Some(n) if valid_name(&n.value) => n.value.clone(),
        Some(n) => return Err(ck.invalid("name", pos_of(n), format!("{:?}", n.value), format!("{NAME_RULE}; it names the results folder"))),
        None => "inventory".to_string(),
    };
    let seed = match &raw.seed {
        None => super::defaults::SEED,
        Some(s) => {
            u64::try_from(s.value).map_err(|_| ck.invalid("seed", pos_of(s), s.value, "must be an integer >= 0 and <= 18446744073709551615 (2^64 - 1)"))?
        }
    };
    let description = raw.description.as_ref().map(|d| d.value.clone()).unwrap_or_default();
    let world = check_world(raw.world.as_ref().map(|w| &w.value), &ck)?;
    if let Err(msg) = crate::sim::world::check_layout(&world) {
        return Err(ck.invalid("world", ck.top_key_pos("world"), "(rack settings)", msg));
    }
    let count = check_count(raw.count.as_ref(), &ck)?;
    if count.height_m >= world.hall_m[2] {
        let p = raw.count.as_ref().and_then(|c| c.height_m.as_ref()).map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("count.height_m", p, count.height_m, format!("must be below the hall height {} m", world.hall_m[2])));
    }
    if let Some(f) = &count.flight {
        let frames = crate::sim::world::marker_count(&world).saturating_mul(crate::count::flight::pass_offsets(world.rack_width_m, f.spacing_m).len());
        if frames > crate::count::settings::MAX_FLIGHT_FRAMES {
            let p = raw.count.as_ref().and_then(|c| c.flight.as_ref()).and_then(|f| f.value.spacing_m.as_ref()).map_or(Pos::UNKNOWN, pos_of);
            return Err(ck.invalid(
                "count.flight.spacing_m",
                p,
                f.spacing_m,
                format!(
                    "gives {frames} frames ({} racks of {} m); the flight may take at most {} frames, so use a spacing of at least {:.3} m",
                    crate::sim::world::marker_count(&world),
                    world.rack_width_m,
                    crate::count::settings::MAX_FLIGHT_FRAMES,
                    world.rack_width_m / (crate::count::settings::MAX_FLIGHT_FRAMES / crate::sim::world::marker_count(&world)) as f64
                ),
            ));
        }
    }
    Ok(Inventory { name, description, seed, world, count })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rejects(src: &str, key: &str, allowed: &str) {
        let e = parse(src, Path::new("inv.yaml")).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains(allowed), "{e}");
    }

    #[test]
    fn defaults_and_every_new_key_rejected_out_of_range() {
        let inv = parse("name: inv\n", Path::new("inv.yaml")).unwrap();
        assert_eq!(inv.count, CountConfig::default());
        assert_eq!(inv.world.label_size_m, [0.05, 0.025]);
        rejects("count:\n  mode: fly\n", "count.mode", "survey, flight");
        rejects("count:\n  standoff_m: 0.0\n", "count.standoff_m", "(0.1, 20]");
        rejects("count:\n  height_m: .nan\n", "count.height_m", "finite");
        rejects("count:\n  height_m: 6.0\n", "count.height_m", "below the hall height");
        rejects("count:\n  camera:\n    resolution_px: [10, 3000]\n", "count.camera.resolution_px[0]", "[16, 16384]");
        rejects("count:\n  camera:\n    resolution_px: [640.5, 480]\n", "count.camera.resolution_px", "whole numbers");
        rejects("count:\n  camera:\n    resolution_px: [640]\n", "count.camera.resolution_px", "2 numbers");
        rejects("count:\n  camera:\n    hfov_deg: 170\n", "count.camera.hfov_deg", "(1, 170)");
        rejects("world:\n  label_size_m: [0.05, 0.0]\n", "world.label_size_m[1]", "(0, 0.1]");
        rejects("world:\n  label_size_m: [0.2, 0.025]\n", "world.label_size_m[0]", "(0, 0.1]");
        rejects("count:\n  fov: 3\n", "fov", "");
        rejects("count:\n  grid:\n    racks: [27]\n", "count.grid.racks[0]", "rack id in 0–26");
        rejects("count:\n  grid:\n    racks: [1.5]\n", "count.grid.racks[0]", "rack id");
        rejects("count:\n  grid:\n    racks: [0, 1, 2, 3, 4, 5, 6, 7, 8]\n", "count.grid.racks", "0 to 8 entries");
        rejects("count:\n  grid:\n    resolutions_px: []\n", "count.grid.resolutions_px", "1 to 8 entries");
        rejects("count:\n  grid:\n    resolutions_px: [[640, 480], [640]]\n", "count.grid.resolutions_px[1]", "[width, height]");
        rejects("count:\n  grid:\n    resolutions_px: [[640.5, 480]]\n", "count.grid.resolutions_px[0]", "whole numbers");
        rejects("count:\n  grid:\n    resolutions_px: [[8, 480]]\n", "count.grid.resolutions_px[0]", "[16, 16384]");
        rejects("count:\n  grid:\n    standoffs_m: []\n", "count.grid.standoffs_m", "1 to 8 entries");
        rejects("count:\n  grid:\n    standoffs_m: [1.5, .nan]\n", "count.grid.standoffs_m[1]", "finite");
        rejects("count:\n  grid:\n    standoffs_m: [0.1]\n", "count.grid.standoffs_m[0]", "(0.1, 20]");
        rejects("count:\n  grid:\n    racks: [0, 1, 2, 3, 4, 5, 6, 7]\n    standoffs_m: [1.5, 1.6, 1.7]\n", "count.grid", "at most 64 frames");
        rejects("count:\n  grid:\n    step: 3\n", "step", "");
        let off = parse("name: inv\ncount:\n  grid:\n    racks: []\n", Path::new("inv.yaml")).unwrap();
        assert!(off.count.grid.racks.is_empty(), "an empty rack list turns the grid off");
        assert_eq!(off.count.grid.resolutions_px, CountConfig::default().grid.resolutions_px);
        rejects("name: \"a b\"\n", "name", "");
        // Flight mode's keys.
        let f = parse("name: inv\ncount:\n  mode: flight\n", Path::new("inv.yaml")).unwrap();
        assert_eq!(f.count.flight, Some(crate::count::settings::CountFlight::default()));
        assert!(f.count.grid.racks.is_empty(), "no grid in flight mode");
        let f = parse("name: inv\ncount:\n  mode: flight\n  flight:\n    spacing_m: 0.75\n    range_m: 2.5\n", Path::new("inv.yaml")).unwrap();
        assert_eq!(f.count.flight, Some(crate::count::settings::CountFlight { spacing_m: 0.75, range_m: 2.5 }));
        rejects("count:\n  mode: flight\n  flight:\n    spacing_m: 0.01\n", "count.flight.spacing_m", "[0.05, 10]");
        rejects("count:\n  mode: flight\n  flight:\n    spacing_m: .nan\n", "count.flight.spacing_m", "finite");
        rejects("count:\n  mode: flight\n  flight:\n    spacing_m: 11\n", "count.flight.spacing_m", "[0.05, 10]");
        rejects("count:\n  mode: flight\n  flight:\n    range_m: 0.4\n", "count.flight.range_m", "[0.5, 50]");
        rejects("count:\n  mode: flight\n  flight:\n    range_m: .inf\n", "count.flight.range_m", "finite");
        rejects("count:\n  mode: flight\n  flight:\n    step: 1\n", "step", "");
        rejects("count:\n  flight:\n    spacing_m: 0.5\n", "count.flight", "count.mode: flight only");
        rejects("count:\n  mode: flight\n  grid:\n    racks: [5]\n", "count.grid", "count.mode: survey only");
        rejects(
            "world:\n  rack_width_m: 2.0\n  hall_m: [20, 30, 5]\ncount:\n  mode: flight\n  flight:\n    spacing_m: 0.05\n",
            "count.flight.spacing_m",
            "at most 1000 frames",
        );
        rejects("seed: -1\n", "seed", "2^64 - 1");
    }
}
