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
    /// The modes: `survey` (one frame per rack) and `flight` (a route past every
    /// rack face, frames every `count.flight.spacing_m`, a stock list from all of them).
    pub const MODES: [&str; 2] = ["survey", "flight"];
    /// Flight: largest frame spacing along each rack's pass. 0.75 m gives a
    /// 1.5 m face two frames, 0.375 m either side of its centre: every label is
    /// then read in one frame at least (measured: 303 of 303, most twice), and a
    /// marker a neighbour hides from straight in front (rack 0's) is seen from
    /// the other frame. Halving it doubles the frames (the run time) for no
    /// label the default misses.
    pub const FLIGHT_SPACING_M: f64 = 0.75;
    /// Flight: racks whose marker is farther than this from the camera are not
    /// counted in a frame. From every frame of a pass at the defaults, the passed
    /// rack's marker is ≤ 1.98 m away and the neighbours' ≥ 2.1 m: 2 m counts the
    /// rack being passed only (the neighbours' labels are read in their own
    /// passes, more frontally), so each frame costs one count. At 12 MP a label
    /// module is ≈ 2.4 px at 1.75 m: beyond ≈ 2 m reads fail anyway.
    pub const FLIGHT_RANGE_M: f64 = 2.0;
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
    /// The resolution × stand-off grid of the report's plots (`count.grid`): two
    /// racks (a wall rack and an island rack, 12 boxes' compartments), four
    /// resolutions across the label-reading threshold (≈ 7.7 MP at 1.5 m) up to
    /// the default, and two stand-offs inside the 1.75 m aisles. 16 frames keep
    /// the whole default `count` run near 2 min (dev profile, 2 cores).
    pub const GRID_RACKS: [usize; 2] = [5, 22];
    pub const GRID_RESOLUTIONS_PX: [[u32; 2]; 4] = [[1600, 1200], [2400, 1800], [3200, 2400], [4000, 3000]];
    pub const GRID_STANDOFFS_M: [f64; 2] = [1.5, 1.75];
}

/// Most entries in each `count.grid` list.
pub const MAX_GRID_LIST: usize = 8;
/// Most frames the grid may take (racks × resolutions × stand-offs): 64 (a
/// 12 MP frame is ≈ 2.5 s of counting on one core).
pub const MAX_GRID_FRAMES: usize = 64;

/// The grid of (resolution, stand-off) settings the report plots label read
/// rate and blob-count accuracy against. No racks: no grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CountGrid {
    pub racks: Vec<usize>,
    pub resolutions_px: Vec<[u32; 2]>,
    pub standoffs_m: Vec<f64>,
}

impl Default for CountGrid {
    fn default() -> Self {
        CountGrid {
            racks: defaults::GRID_RACKS.to_vec(),
            resolutions_px: defaults::GRID_RESOLUTIONS_PX.to_vec(),
            standoffs_m: defaults::GRID_STANDOFFS_M.to_vec(),
        }
    }
}

/// The flight mode's route (`count.flight`, only with `count.mode: flight`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CountFlight {
    /// Largest spacing of the frames along each rack's pass (m): a pass of a
    /// `w`-wide face takes ⌈w / spacing⌉ frames, evenly spaced and centred.
    pub spacing_m: f64,
    /// Racks whose marker is farther than this from the camera are not counted.
    pub range_m: f64,
}

impl Default for CountFlight {
    fn default() -> Self {
        CountFlight { spacing_m: defaults::FLIGHT_SPACING_M, range_m: defaults::FLIGHT_RANGE_M }
    }
}

/// Bounds of `count.flight.spacing_m` (m): at least 5 cm (a 1.5 m face is then
/// 30 frames), at most 10 m.
pub const FLIGHT_SPACING_RANGE_M: [f64; 2] = [0.05, 10.0];
/// Most frames a flight may take (racks × frames per pass): 1000, about an
/// hour of rendering and counting at 12 MP on this project's 2-core machine.
pub const MAX_FLIGHT_FRAMES: usize = 1000;
/// Bounds of `count.flight.range_m` (m).
pub const FLIGHT_RANGE_RANGE_M: [f64; 2] = [0.5, 50.0];

/// How the counter surveys the warehouse.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CountConfig {
    /// `survey`: one frame per rack; `flight`: a route past every rack face.
    pub mode: String,
    pub standoff_m: f64,
    pub height_m: f64,
    pub camera: CountCamera,
    /// The survey's resolution × stand-off grid (survey mode; empty in flight mode).
    pub grid: CountGrid,
    /// The flight's route settings (flight mode; `None` in survey mode).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight: Option<CountFlight>,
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
            grid: CountGrid::default(),
            flight: None,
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
    pub grid: Option<Sp<RawCountGrid>>,
    pub flight: Option<Sp<RawCountFlight>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCountFlight {
    pub spacing_m: Option<Sp<f64>>,
    pub range_m: Option<Sp<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCountGrid {
    pub racks: Option<Sp<Vec<f64>>>,
    pub resolutions_px: Option<Sp<Vec<Vec<f64>>>>,
    pub standoffs_m: Option<Sp<Vec<f64>>>,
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
    let mode = ck.choice("count.mode", &r.mode, d::MODE, &d::MODES)?.to_string();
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
    let (grid, flight) = if mode == "flight" {
        // The grid re-surveys racks one frame each: a survey's figure, not a flight's.
        if let Some(g) = &r.grid {
            return Err(ck.invalid("count.grid", crate::check::pos_of(g), "(a grid)", "applies to count.mode: survey only; remove it for count.mode: flight"));
        }
        (CountGrid { racks: Vec::new(), ..CountGrid::default() }, Some(check_flight(r.flight.as_ref().map(|f| &f.value), ck)?))
    } else {
        if let Some(f) = &r.flight {
            return Err(ck.invalid(
                "count.flight",
                crate::check::pos_of(f),
                "(flight settings)",
                "applies to count.mode: flight only; set count.mode: flight or remove it",
            ));
        }
        (check_grid(r.grid.as_ref().map(|g| &g.value), ck)?, None)
    };
    Ok(CountConfig { mode, standoff_m, height_m, camera: CountCamera { resolution_px: [res[0] as u32, res[1] as u32], hfov_deg }, grid, flight })
}

fn check_flight(raw: Option<&RawCountFlight>, ck: &Checker) -> Result<CountFlight, ConfigError> {
    use defaults as d;
    let empty = RawCountFlight::default();
    let f = raw.unwrap_or(&empty);
    let [lo, hi] = FLIGHT_SPACING_RANGE_M;
    let spacing_m = ck.f64_in("count.flight.spacing_m", &f.spacing_m, d::FLIGHT_SPACING_M, Interval::closed(lo, hi))?;
    let [lo, hi] = FLIGHT_RANGE_RANGE_M;
    let range_m = ck.f64_in("count.flight.range_m", &f.range_m, d::FLIGHT_RANGE_M, Interval::closed(lo, hi))?;
    Ok(CountFlight { spacing_m, range_m })
}

fn check_grid(raw: Option<&RawCountGrid>, ck: &Checker) -> Result<CountGrid, ConfigError> {
    let d = CountGrid::default();
    let Some(g) = raw else { return Ok(d) };
    let list_len = |key: &str, s: &Sp<Vec<f64>>, len: usize, min: usize| {
        if len < min || len > MAX_GRID_LIST {
            return Err(ck.invalid(key, crate::check::pos_of(s), format!("{} entries", len), format!("must list {min} to {MAX_GRID_LIST} entries")));
        }
        Ok(())
    };
    let racks = match &g.racks {
        None => d.racks,
        Some(s) => {
            list_len("count.grid.racks", s, s.value.len(), 0)?;
            let n = crate::sim::world::PAPER_RACKS;
            let mut out = Vec::new();
            for (i, &x) in s.value.iter().enumerate() {
                if !(x.is_finite() && x.fract() == 0.0 && x >= 0.0 && x < n as f64) {
                    return Err(ck.invalid(
                        &format!("count.grid.racks[{i}]"),
                        crate::check::pos_of(s),
                        format!("{:?}", s.value),
                        format!("each must be a rack id in 0–{}", n - 1),
                    ));
                }
                out.push(x as usize);
            }
            out
        }
    };
    let resolutions_px = match &g.resolutions_px {
        None => d.resolutions_px,
        Some(s) => {
            let key = "count.grid.resolutions_px";
            let p = crate::check::pos_of(s);
            if s.value.is_empty() || s.value.len() > MAX_GRID_LIST {
                return Err(ck.invalid(key, p, format!("{} entries", s.value.len()), format!("must list 1 to {MAX_GRID_LIST} entries")));
            }
            let mut out = Vec::new();
            for (i, r) in s.value.iter().enumerate() {
                let ok = r.len() == 2 && r.iter().all(|&v| v.is_finite() && v.fract() == 0.0 && (16.0..=MAX_SIDE_PX).contains(&v));
                if !ok {
                    return Err(ck.invalid(
                        &format!("{key}[{i}]"),
                        p,
                        format!("{r:?}"),
                        format!("each must be [width, height], whole numbers of pixels in [16, {MAX_SIDE_PX}]"),
                    ));
                }
                out.push([r[0] as u32, r[1] as u32]);
            }
            out
        }
    };
    let standoffs_m = match &g.standoffs_m {
        None => d.standoffs_m,
        Some(s) => {
            let key = "count.grid.standoffs_m";
            list_len(key, s, s.value.len(), 1)?;
            let range = Interval::new(Bound::Excl(0.1), Bound::Incl(20.0));
            for (i, &x) in s.value.iter().enumerate() {
                if !x.is_finite() || !range.contains(x) {
                    let what = if x.is_finite() { "each value a number" } else { "each value a finite number" };
                    return Err(ck.invalid(&format!("{key}[{i}]"), crate::check::pos_of(s), format!("{:?}", s.value), range.describe(what)));
                }
            }
            s.value.clone()
        }
    };
    let frames = racks.len().saturating_mul(resolutions_px.len()).saturating_mul(standoffs_m.len());
    if frames > MAX_GRID_FRAMES {
        let p = g.racks.as_ref().map_or(crate::check::Pos::UNKNOWN, crate::check::pos_of);
        return Err(ck.invalid(
            "count.grid",
            p,
            format!("{frames} frames"),
            format!("racks × resolutions_px × standoffs_m must be at most {MAX_GRID_FRAMES} frames"),
        ));
    }
    Ok(CountGrid { racks, resolutions_px, standoffs_m })
}
