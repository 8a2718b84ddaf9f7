//! The `world:` section of an experiment (§2.1): its raw YAML form, the checked
//! [`WorldConfig`] with documented defaults, and its checker.
//!
//! Must not: build the warehouse (that is `sim::world`) or know other sections.

use serde::{Deserialize, Serialize};

use crate::check::{pos_of, Bound, Checker, ConfigError, Interval, Pos, Sp};

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones 2023, 7(1):3.
pub mod defaults {
    /// §2.1: "a 10 m × 15 m × 5 m indoor warehouse simulation setting".
    pub const HALL_M: [f64; 3] = [10.0, 15.0, 5.0];
    /// Rack footprint along its face. Not given by the paper; chosen so the 27
    /// racks of §2.1 fit around the walls and in the centre with ≥ 1 m aisles.
    pub const RACK_WIDTH_M: f64 = 1.5;
    /// Centre row orientation: not given by the paper (Figure 1 is too coarse to
    /// tell); `y` came out of the calibration sweep, see docs/calibration.md.
    pub const ISLAND_FACES: super::IslandFaces = super::IslandFaces::Y;
    /// Rack depth (front to back): a typical shelving depth; not given by the paper.
    pub const RACK_DEPTH_M: f64 = 0.5;
    /// Rack height: a typical 2-level shelving height; not given by the paper.
    pub const RACK_HEIGHT_M: f64 = 2.0;
    /// §2.1: "27 racks in a series of 6 compartments" → 3 bays × 2 levels.
    pub const RACK_BAYS: usize = 3;
    /// See `RACK_BAYS`.
    pub const RACK_LEVELS: usize = 2;
    /// §2.3: "Markers were added to the dimensions of 20 × 20 cm".
    pub const MARKER_SIDE_M: f64 = 0.20;
    /// Gap between the marker's outer edge and the rack's top and right edges
    /// (§2.1 puts the marker "at the upper right corner of each rack").
    pub const MARKER_MARGIN_M: f64 = 0.05;
    /// §2.1: "A barcode tag was added to each of the 303 boxes".
    pub const BOXES: usize = 303;
    /// Box label, width × height: a 50 × 25 mm (2" × 1") thermal-transfer label,
    /// the common small size for warehouse bin and carton labels (e.g. Zebra's
    /// 2.00" × 1.00" stock). §2.1 gives no size.
    pub const LABEL_SIZE_M: [f64; 2] = [0.050, 0.025];
}

/// Which way the faces of the centre row of racks look.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IslandFaces {
    /// East and west (a row along the hall's long y axis).
    X,
    /// South and north (a row along x).
    Y,
}

/// The warehouse (§2.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorldConfig {
    /// Hall size x, y, z in metres.
    pub hall_m: [f64; 3],
    /// Rack arrangement; `paper` = 27 racks as §2.1 describes (see `sim::world`).
    pub layout: String,
    /// Orientation of the centre row (the paper says only "in the center").
    pub island_faces: IslandFaces,
    pub rack_width_m: f64,
    pub rack_depth_m: f64,
    pub rack_height_m: f64,
    pub rack_bays: usize,
    pub rack_levels: usize,
    pub marker_side_m: f64,
    pub marker_margin_m: f64,
    pub boxes: usize,
    /// Box label size (width, height) in metres; each label sits at the upper-right
    /// corner of its box's front (§2.1) and carries the box's stock id as a Data
    /// Matrix (see `sim::world::BoxItem::stock_id`). Not serialised at its default,
    /// so run records of earlier experiments stay byte-identical.
    #[serde(skip_serializing_if = "is_default_label")]
    pub label_size_m: [f64; 2],
}

fn is_default_label(v: &[f64; 2]) -> bool {
    *v == defaults::LABEL_SIZE_M
}

impl Default for WorldConfig {
    fn default() -> Self {
        use defaults as d;
        WorldConfig {
            hall_m: d::HALL_M,
            layout: "paper".into(),
            island_faces: d::ISLAND_FACES,
            rack_width_m: d::RACK_WIDTH_M,
            rack_depth_m: d::RACK_DEPTH_M,
            rack_height_m: d::RACK_HEIGHT_M,
            rack_bays: d::RACK_BAYS,
            rack_levels: d::RACK_LEVELS,
            marker_side_m: d::MARKER_SIDE_M,
            marker_margin_m: d::MARKER_MARGIN_M,
            boxes: d::BOXES,
            label_size_m: d::LABEL_SIZE_M,
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    pub hall_m: Option<Sp<Vec<f64>>>,
    pub layout: Option<Sp<String>>,
    pub island_faces: Option<Sp<String>>,
    pub rack_width_m: Option<Sp<f64>>,
    pub rack_depth_m: Option<Sp<f64>>,
    pub rack_height_m: Option<Sp<f64>>,
    pub rack_bays: Option<Sp<i64>>,
    pub rack_levels: Option<Sp<i64>>,
    pub marker_side_m: Option<Sp<f64>>,
    pub marker_margin_m: Option<Sp<f64>>,
    pub boxes: Option<Sp<i64>>,
    pub label_size_m: Option<Sp<Vec<f64>>>,
}

pub fn check_world(raw: Option<&RawWorld>, ck: &Checker) -> Result<WorldConfig, ConfigError> {
    use defaults as d;
    let empty = RawWorld::default();
    let r = raw.unwrap_or(&empty);
    let hall_m = ck.f64_array::<3>("world.hall_m", &r.hall_m, d::HALL_M, Interval::new(Bound::Excl(0.0), Bound::Incl(1000.0)))?;
    let layout = ck.choice("world.layout", &r.layout, "paper", &["paper"])?.to_string();
    let island_faces = match ck.choice("world.island_faces", &r.island_faces, if d::ISLAND_FACES == IslandFaces::X { "x" } else { "y" }, &["x", "y"])? {
        "y" => IslandFaces::Y,
        _ => IslandFaces::X,
    };
    let rack_width_m = ck.f64_in("world.rack_width_m", &r.rack_width_m, d::RACK_WIDTH_M, Interval::new(Bound::Excl(0.0), Bound::Incl(20.0)))?;
    let rack_depth_m = ck.f64_in("world.rack_depth_m", &r.rack_depth_m, d::RACK_DEPTH_M, Interval::new(Bound::Excl(0.0), Bound::Incl(5.0)))?;
    let rack_height_m = ck.f64_in("world.rack_height_m", &r.rack_height_m, d::RACK_HEIGHT_M, Interval::new(Bound::Excl(0.0), Bound::Incl(50.0)))?;
    let rack_bays = ck.count_in("world.rack_bays", &r.rack_bays, d::RACK_BAYS, 1, 20)?;
    let rack_levels = ck.count_in("world.rack_levels", &r.rack_levels, d::RACK_LEVELS, 1, 20)?;
    let marker_side_m = ck.f64_in("world.marker_side_m", &r.marker_side_m, d::MARKER_SIDE_M, Interval::new(Bound::Excl(0.0), Bound::Incl(2.0)))?;
    let marker_margin_m = ck.f64_in("world.marker_margin_m", &r.marker_margin_m, d::MARKER_MARGIN_M, Interval::closed(0.0, 2.0))?;
    let boxes = ck.count_in("world.boxes", &r.boxes, d::BOXES, 0, 100_000)?;
    // At most the narrowest box's front (0.10 m) and a low box's height.
    let label_size_m = ck.f64_array::<2>("world.label_size_m", &r.label_size_m, d::LABEL_SIZE_M, Interval::new(Bound::Excl(0.0), Bound::Incl(0.10)))?;
    if rack_height_m > hall_m[2] {
        let p = r.rack_height_m.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("world.rack_height_m", p, rack_height_m, format!("must not exceed the hall height {} m", hall_m[2])));
    }
    if marker_side_m + marker_margin_m > rack_width_m.min(rack_height_m) {
        let p = r.marker_side_m.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid(
            "world.marker_side_m",
            p,
            marker_side_m,
            format!("marker side + margin must fit on the rack face ({} m x {} m)", rack_width_m, rack_height_m),
        ));
    }
    Ok(WorldConfig {
        hall_m,
        layout,
        island_faces,
        rack_width_m,
        rack_depth_m,
        rack_height_m,
        rack_bays,
        rack_levels,
        marker_side_m,
        marker_margin_m,
        boxes,
        label_size_m,
    })
}
