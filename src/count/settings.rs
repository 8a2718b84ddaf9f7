//! The `count:` section of an inventory file: its raw YAML form, the checked
//! [`CountConfig`] with documented defaults, and its checker.
//!
//! Must not: count, or know other sections (`config::inventory` composes the file).

use serde::{Deserialize, Serialize};

use crate::check::{Bound, Checker, ConfigError, Interval, Sp};

/// Defaults and why.
pub mod defaults {
    /// Survey: one frame per rack, from straight in front of its centre.
    pub const MODE: &str = "survey";
    /// Stand-off from the rack face. The aisles between the wall racks and the ends
    /// of the centre island are 1.75 m wide in the paper layout; 1.5 m keeps the
    /// drone in them with 0.25 m to spare.
    pub const STANDOFF_M: f64 = 1.5;
    /// Camera height: the middle of a 2 m rack, so both levels are in one frame.
    pub const HEIGHT_M: f64 = 1.0;
    /// Counting camera: 12 MP (4000 × 3000), the still resolution of small
    /// inspection drones' cameras. At the 1.5 m stand-off, a 90° horizontal field
    /// of view shows the whole 2 m rack (vertical field 73.7°) and gives the
    /// 2.08 mm Data Matrix modules of a 25 mm label 2.8 px each, above the ≈ 1.5 px
    /// the reader needs (see `observe::barcode`). The positioning camera
    /// (320 × 240) gives 0.2 px per module: no label can be read with it.
    pub const RESOLUTION_PX: [u32; 2] = [4000, 3000];
    /// See `RESOLUTION_PX`.
    pub const HFOV_DEG: f64 = 90.0;
}

/// How the counter surveys the warehouse.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CountConfig {
    /// `survey`: one frame per rack (the only mode so far).
    pub mode: String,
    pub standoff_m: f64,
    pub height_m: f64,
    pub camera: CountCamera,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CountCamera {
    pub resolution_px: [u32; 2],
    pub hfov_deg: f64,
}

impl Default for CountConfig {
    fn default() -> Self {
        use defaults as d;
        CountConfig {
            mode: d::MODE.into(),
            standoff_m: d::STANDOFF_M,
            height_m: d::HEIGHT_M,
            camera: CountCamera { resolution_px: d::RESOLUTION_PX, hfov_deg: d::HFOV_DEG },
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCount {
    pub mode: Option<Sp<String>>,
    pub standoff_m: Option<Sp<f64>>,
    pub height_m: Option<Sp<f64>>,
    pub camera: Option<RawCountCamera>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCountCamera {
    pub resolution_px: Option<Sp<Vec<f64>>>,
    pub hfov_deg: Option<Sp<f64>>,
}

/// Largest counting image side: 16,384 px (a 268-megapixel frame is already
/// 0.8 GB of colour).
pub const MAX_SIDE_PX: f64 = 16_384.0;

pub fn check_count(raw: Option<&RawCount>, ck: &Checker) -> Result<CountConfig, ConfigError> {
    use defaults as d;
    let empty = RawCount::default();
    let r = raw.unwrap_or(&empty);
    let mode = ck.choice("count.mode", &r.mode, d::MODE, &["survey"])?.to_string();
    let standoff_m = ck.f64_in("count.standoff_m", &r.standoff_m, d::STANDOFF_M, Interval::new(Bound::Excl(0.1), Bound::Incl(20.0)))?;
    let height_m = ck.f64_in("count.height_m", &r.height_m, d::HEIGHT_M, Interval::new(Bound::Excl(0.0), Bound::Incl(50.0)))?;
    let cam = r.camera.as_ref();
    let res = ck.f64_array::<2>(
        "count.camera.resolution_px",
        cam.map_or(&None, |c| &c.resolution_px),
        d::RESOLUTION_PX.map(f64::from),
        Interval::closed(16.0, MAX_SIDE_PX),
    )?;
    if let Some(s) = cam.and_then(|c| c.resolution_px.as_ref()) {
        if res.iter().any(|v| v.fract() != 0.0) {
            return Err(ck.invalid("count.camera.resolution_px", crate::check::pos_of(s), format!("{:?}", s.value), "must be two whole numbers of pixels"));
        }
    }
    let hfov_deg = ck.f64_in("count.camera.hfov_deg", cam.map_or(&None, |c| &c.hfov_deg), d::HFOV_DEG, Interval::new(Bound::Excl(1.0), Bound::Excl(170.0)))?;
    Ok(CountConfig { mode, standoff_m, height_m, camera: CountCamera { resolution_px: [res[0] as u32, res[1] as u32], hfov_deg } })
}
