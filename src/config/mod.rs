//! Experiment configuration: the YAML file → a validated [`Experiment`] with every
//! default filled in.
//!
//! Owns: parsing (`raw`, serde types that deny unknown keys), checking (`check`,
//! ranges and cross-field rules, each rejection naming file:line:column, the key,
//! the value and what is allowed), and the defaults — each documented with its
//! source (a section of Ekici et al. 2023, a library's default, or a stated
//! engineering choice). Model hyper-parameters are checked by their own family in
//! `models/` with the same helpers.
//!
//! Must not: simulate, fit, or write anything. `load` reads the one file it is
//! given and nothing else (a `dataset:` path is resolved, not opened).

pub mod check;
pub mod error;
pub mod raw;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use check::{Checker, Interval};
pub use error::{ConfigError, ConfigErrorKind, Pos};

use check::{pos_of, Bound, Sp};
use raw::*;

use crate::models::registry::{check_entries, ModelEntry};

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

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones 2023, 7(1):3.
pub mod defaults {
    /// Arbitrary but fixed: the paper's year.
    pub const SEED: u64 = 2023;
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

    /// QVGA, the resolution of a low-cost simulated vision sensor (the paper does
    /// not give one); chosen by the calibration sweep (docs/calibration.md).
    pub const RESOLUTION_PX: [u32; 2] = [320, 240];
    /// Horizontal field of view: 82°, that of a DJI Tello-class small drone camera
    /// (82.6°); chosen by the calibration sweep (docs/calibration.md).
    pub const HFOV_DEG: f64 = 82.0;
    /// Camera mount pitch (negative looks down). Forward-looking by default.
    pub const MOUNT_PITCH_DEG: f64 = 0.0;
    /// Smallest marker side (px) counted as detected: 1.25 px per cell of the
    /// 8×8-cell marker, about where OpenCV's bit reading starts to fail; chosen
    /// by the calibration sweep (docs/calibration.md).
    pub const MIN_SIDE_PX: f64 = 10.0;
    /// Markers seen more obliquely than this are not detected.
    pub const MAX_INCIDENCE_DEG: f64 = 75.0;
    /// OpenCV `minDistanceToBorder` = 3 px: corners closer to the image edge are rejected.
    pub const BORDER_PX: f64 = 3.0;
    /// Gaussian corner noise (1σ, px): about the sub-pixel jitter of a detector
    /// without corner refinement on a small, low-resolution marker; chosen by the
    /// calibration sweep (docs/calibration.md).
    pub const PIXEL_NOISE_PX: f64 = 1.0;

    /// Value of `m{id}_cx`, `m{id}_cy`, `m{id}_area` for a marker not seen. The
    /// paper does not say; 0 is what a zero-initialised feature row holds.
    pub const ABSENT_FILL: f64 = 0.0;
    /// Compass noise (1σ) when `features.compass` is on.
    pub const COMPASS_NOISE_DEG: f64 = 2.0;

    /// §2: "The dataset was split into 75% training and 25% testing".
    pub const TEST_RATIO: f64 = 0.25;
    /// §2.3.2: k-fold cross-validation; k = 5 is scikit-learn's `cross_val_score` default.
    pub const CV_FOLDS: usize = 5;
    /// Results root, relative to the working directory.
    pub const OUTPUT_DIR: &str = "results";
}

/// A regression target: one column of the drone's ground-truth pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    X,
    Y,
    Z,
    Yaw,
}

impl Target {
    pub const ALL: [Target; 4] = [Target::X, Target::Y, Target::Z, Target::Yaw];

    /// The YAML / metrics name.
    pub fn name(self) -> &'static str {
        match self {
            Target::X => "x",
            Target::Y => "y",
            Target::Z => "z",
            Target::Yaw => "yaw",
        }
    }

    /// The dataset column (with unit).
    pub fn column(self) -> &'static str {
        match self {
            Target::X => "x_m",
            Target::Y => "y_m",
            Target::Z => "z_m",
            Target::Yaw => "yaw_deg",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Target::Yaw => "deg",
            _ => "m",
        }
    }

    /// Yaw is an angle: its errors also get a wrapped (circular) metric.
    pub fn is_angle(self) -> bool {
        matches!(self, Target::Yaw)
    }

    pub fn from_name(s: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == s)
    }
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

/// How marker observations are produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Observation {
    /// Marker corners projected through the camera model (fast, exact).
    Projected,
    /// Every frame rendered as an image and run through the ArUco detector (the
    /// paper's chain: camera image → detector → features).
    Rendered,
}

/// Corner refinement of the ArUco detector in rendered mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CornerRefinement {
    /// OpenCV's default (`CORNER_REFINE_NONE`): corners on the outermost dark pixels.
    None,
    /// Sub-pixel edge lines (see `observe::aruco`).
    EdgeLines,
}

/// The drone's camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraConfig {
    pub resolution_px: [u32; 2],
    pub hfov_deg: f64,
    pub mount_pitch_deg: f64,
    pub observation: Observation,
    pub min_side_px: f64,
    pub max_incidence_deg: f64,
    pub border_px: f64,
    pub pixel_noise_px: f64,
    pub dropout: f64,
    /// Rendered mode: Gaussian blur of the image (1σ, px).
    pub blur_sigma_px: f64,
    /// Rendered mode: additive Gaussian sensor noise (1σ, grey levels of 255).
    pub sensor_noise_grey: f64,
    /// Rendered mode: the detector's corner refinement.
    pub corner_refinement: CornerRefinement,
}

/// The simulation that produces the dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimConfig {
    pub world: WorldConfig,
    pub flights: FlightConfig,
    pub camera: CameraConfig,
}

/// Where the dataset comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    Simulate(Box<SimConfig>),
    /// An existing dataset CSV (resolved relative to the experiment file).
    Dataset(PathBuf),
}

/// Feature encoding (§2.3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureConfig {
    /// `paper`: per marker id `m{id}_present, m{id}_cx, m{id}_cy, m{id}_area`.
    pub encoding: String,
    /// Number of marker ids (columns = 4 × markers).
    pub markers: usize,
    pub absent_fill: f64,
    pub compass: bool,
    pub compass_noise_deg: f64,
}

/// Evaluation protocol (§2, §2.3.2).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolConfig {
    pub test_ratio: f64,
    pub standardize: bool,
    /// 0 = no cross-validation.
    pub cv_folds: usize,
}

/// What a run writes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputConfig {
    /// Results root; a run writes `dir/<name>/`.
    pub dir: PathBuf,
    pub predictions: bool,
}

/// A validated experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Experiment {
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub source: Source,
    pub features: FeatureConfig,
    pub protocol: ProtocolConfig,
    pub targets: Vec<Target>,
    pub models: Vec<ModelEntry>,
    pub outputs: OutputConfig,
}

impl Experiment {
    /// The simulation settings, if the dataset is simulated.
    pub fn sim(&self) -> Option<&SimConfig> {
        match &self.source {
            Source::Simulate(s) => Some(s),
            Source::Dataset(_) => None,
        }
    }

    /// `outputs.dir/<name>`.
    pub fn results_dir(&self) -> PathBuf {
        self.outputs.dir.join(&self.name)
    }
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
        }
    }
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

impl Default for CameraConfig {
    fn default() -> Self {
        use defaults as d;
        CameraConfig {
            resolution_px: d::RESOLUTION_PX,
            hfov_deg: d::HFOV_DEG,
            mount_pitch_deg: d::MOUNT_PITCH_DEG,
            observation: Observation::Projected,
            min_side_px: d::MIN_SIDE_PX,
            max_incidence_deg: d::MAX_INCIDENCE_DEG,
            border_px: d::BORDER_PX,
            pixel_noise_px: d::PIXEL_NOISE_PX,
            dropout: 0.0,
            blur_sigma_px: 0.0,
            sensor_noise_grey: 0.0,
            corner_refinement: CornerRefinement::None,
        }
    }
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            encoding: "paper".into(),
            markers: 27,
            absent_fill: defaults::ABSENT_FILL,
            compass: false,
            compass_noise_deg: defaults::COMPASS_NOISE_DEG,
        }
    }
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig { test_ratio: defaults::TEST_RATIO, standardize: true, cv_folds: defaults::CV_FOLDS }
    }
}

/// Read and validate an experiment file.
pub fn load(path: &Path) -> Result<Experiment, ConfigError> {
    let src = std::fs::read_to_string(path).map_err(|e| ConfigError::io(path, &e))?;
    parse(&src, path)
}

/// Validate experiment YAML `src`; `file` is used in messages, for the default
/// name and to resolve a relative `dataset:` path.
pub fn parse(src: &str, file: &Path) -> Result<Experiment, ConfigError> {
    if src.trim().is_empty() {
        return Err(ConfigError::new(
            file,
            Pos::UNKNOWN,
            ConfigErrorKind::Syntax("the experiment file is empty; see experiments/paper.yaml for the keys".into()),
            None,
        ));
    }
    let mut path = String::new();
    let parsed: Result<RawExperiment, serde_saphyr::Error> = serde_saphyr::with_deserializer_from_str_with_options(src, yaml_options(), |de| {
        let mut track = serde_path_to_error::Track::new();
        let res = serde::Deserialize::deserialize(serde_path_to_error::Deserializer::new(de, &mut track));
        if res.is_err() {
            path = track.path().to_string();
        }
        res
    });
    let raw = parsed.map_err(|e| syntax_error(file, src, &e, &path))?;
    if raw.is_empty() {
        return Err(ConfigError::new(
            file,
            Pos::UNKNOWN,
            ConfigErrorKind::Syntax("the experiment file sets no keys; see experiments/paper.yaml for the keys".into()),
            None,
        ));
    }
    check(&raw, &Checker::new(file, src))
}

/// YAML 1.2 booleans only (`true`/`false`): `y`, `n`, `yes`, `no`, `on`, `off` stay
/// strings, so `targets: [x, y]` means the targets x and y, never `[x, true]`.
pub fn yaml_options() -> serde_saphyr::Options {
    serde_saphyr::options! { strict_booleans: true }
}

/// A parser error, rewritten to name the key (from the serde path), the value
/// (the scalar at the error's position) and what is allowed.
fn syntax_error(file: &Path, src: &str, e: &serde_saphyr::Error, path: &str) -> ConfigError {
    let pos = e.location().map(|l| Pos::from_location(&l)).unwrap_or(Pos::UNKNOWN);
    let raw = e.without_snippet().to_string();
    let mut msg = raw.lines().next().unwrap_or("malformed YAML").trim().to_string();
    // The parser appends its own "at line x, column y"; we print ours in front.
    if let Some(i) = msg.rfind(" at line ") {
        msg.truncate(i);
    }
    let key = tidy_path(path);
    let snippet = error::render_snippet(src, pos);
    let value = scalar_at(src, pos);
    let rewrite = |m: &str| -> Option<String> {
        if key == "seed" && (m.starts_with("invalid i128") || m.starts_with("invalid floating point")) {
            return Some(SEED_RULE.into());
        }
        if m.starts_with("invalid i64") || m.starts_with("invalid u64") || m.starts_with("invalid integer") {
            return Some("must be an integer".into());
        }
        if m.starts_with("invalid floating point") || m.starts_with("invalid f64") {
            return Some("must be a number".into());
        }
        if m.starts_with("invalid bool") {
            return Some("must be true or false".into());
        }
        None
    };
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let (field, allowed) = rest.split_once(", expected ").unwrap_or((rest, ""));
        let allowed = allowed.trim_start_matches("one of ").replace('`', "").replace(" or ", ", ");
        let bare = field.trim_matches('`');
        let parent = key.strip_suffix(bare).map(|p| p.trim_end_matches('.')).unwrap_or(&key);
        let place = if parent.is_empty() { "at the top level".to_string() } else { format!("in `{parent}`") };
        return ConfigError::new(file, pos, ConfigErrorKind::Syntax(format!("unknown key {field} {place}; allowed keys: {allowed}")), snippet);
    }
    if msg.starts_with("expected mapping start") && key.is_empty() {
        return ConfigError::new(
            file,
            pos,
            ConfigErrorKind::Syntax("an experiment file is a mapping of keys (name:, seed:, world:, ...), not a list or a single value".into()),
            snippet,
        );
    }
    if msg.starts_with("multiple YAML documents") {
        return ConfigError::new(
            file,
            pos,
            ConfigErrorKind::Syntax("the file holds more than one YAML document (---); put one experiment per file".into()),
            snippet,
        );
    }
    if let Some(dup) = msg.strip_prefix("duplicate mapping key: ") {
        let name = dup.split(',').next().unwrap_or(dup).trim();
        return ConfigError::new(file, pos, ConfigErrorKind::Syntax(format!("duplicate key `{name}`: each key may appear once per section")), snippet);
    }
    match (key.is_empty(), rewrite(&msg)) {
        (false, Some(allowed)) => ConfigError::new(file, pos, ConfigErrorKind::Invalid { key, value: value.unwrap_or_default(), allowed }, snippet),
        (false, None) => ConfigError::new(file, pos, ConfigErrorKind::Syntax(format!("`{key}`: {msg}")), snippet),
        (true, _) => ConfigError::new(file, pos, ConfigErrorKind::Syntax(msg), snippet),
    }
}

/// `flights.count.value` → `flights.count` (the `value` segments are `Spanned`'s).
fn tidy_path(path: &str) -> String {
    if path == "." || path == "?" || path.is_empty() {
        return String::new();
    }
    let p = path.replace(".value", "");
    p.split('.').filter(|seg| !seg.is_empty() && *seg != "?").collect::<Vec<_>>().join(".")
}

/// The scalar text starting at `pos` (up to a comma, bracket, comment or line end).
fn scalar_at(src: &str, pos: Pos) -> Option<String> {
    if !pos.is_known() {
        return None;
    }
    let line = src.lines().nth(pos.line as usize - 1)?;
    let rest: String = line.chars().skip(pos.col.max(1) as usize - 1).collect();
    let end = rest.find([',', ']', '}', '#']).unwrap_or(rest.len());
    let v = rest[..end].trim();
    (!v.is_empty()).then(|| v.to_string())
}

/// Where a top-level key (`world:` …) starts, for errors about a whole section.
fn top_key_pos(src: &str, key: &str) -> Pos {
    src.lines()
        .position(|l| l.strip_prefix(key).is_some_and(|rest| rest.trim_start().starts_with(':')))
        .map_or(Pos::UNKNOWN, |i| Pos { line: i as u64 + 1, col: 1 })
}

/// Every `u64` is a seed (the seed tree's root is a `u64`).
const SEED_RULE: &str = "must be an integer >= 0 and <= 18446744073709551615 (2^64 - 1)";

const NAME_RULE: &str = "must be 1-64 characters of A-Z a-z 0-9 _ - . (not starting with '.'); it names the results folder";

fn valid_name(s: &str) -> bool {
    !s.is_empty() && s.len() <= 64 && !s.starts_with('.') && s.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

fn check(raw: &RawExperiment, ck: &Checker) -> Result<Experiment, ConfigError> {
    let name = match &raw.name {
        Some(n) => {
            if !valid_name(&n.value) {
                return Err(ck.invalid("name", pos_of(n), format!("{:?}", n.value), NAME_RULE));
            }
            n.value.clone()
        }
        None => {
            let stem = ck.file.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            if !valid_name(stem) {
                return Err(ck.invalid(
                    "name",
                    Pos::UNKNOWN,
                    "(missing)",
                    format!("the file name {stem:?} cannot serve as the name; add `name:` ({NAME_RULE})"),
                ));
            }
            stem.to_string()
        }
    };
    let seed = match &raw.seed {
        None => defaults::SEED,
        Some(s) => u64::try_from(s.value).map_err(|_| ck.invalid("seed", pos_of(s), s.value, SEED_RULE))?,
    };
    let description = raw.description.as_ref().map(|d| d.value.clone()).unwrap_or_default();

    let source = match &raw.dataset {
        Some(ds) => {
            for (key, present) in [("world", raw.world.is_some()), ("flights", raw.flights.is_some()), ("camera", raw.camera.is_some())] {
                if present {
                    return Err(ck.invalid(
                        key,
                        top_key_pos(ck.src, key),
                        "(a section)",
                        format!("cannot be combined with `dataset:` (line {}): a dataset replaces the simulation; remove `{key}`", pos_of(ds).line),
                    ));
                }
            }
            if ds.value.trim().is_empty() {
                return Err(ck.invalid("dataset", pos_of(ds), "\"\"", "must be the path of a dataset CSV written by `vfmbench simulate`"));
            }
            let p = PathBuf::from(&ds.value);
            let resolved = if p.is_absolute() { p } else { ck.file.parent().unwrap_or(Path::new("")).join(p) };
            Source::Dataset(resolved)
        }
        None => Source::Simulate(Box::new(SimConfig {
            world: check_world(raw.world.as_ref().map(|s| &s.value), ck)?,
            flights: check_flights(raw.flights.as_ref().map(|s| &s.value), ck)?,
            camera: check_camera(raw.camera.as_ref().map(|s| &s.value), ck)?,
        })),
    };

    // Cross-section rules for the simulation.
    if let Source::Simulate(sim) = &source {
        let hall_z = sim.world.hall_m[2];
        let alt = sim.flights.altitude_m;
        if alt[1] > hall_z - sim.flights.clearance_m || alt[0] < sim.flights.clearance_m {
            let p = raw.flights.as_ref().and_then(|f| f.value.altitude_m.as_ref()).map_or(Pos::UNKNOWN, pos_of);
            return Err(ck.invalid(
                "flights.altitude_m",
                p,
                format!("{alt:?}"),
                format!("must lie within [clearance, hall height - clearance] = [{}, {}] m", sim.flights.clearance_m, hall_z - sim.flights.clearance_m),
            ));
        }
        if let Err(msg) = crate::sim::world::check_layout(&sim.world) {
            let p = top_key_pos(ck.src, "world");
            return Err(ck.invalid("world", p, "(rack settings)", msg));
        }
        check_planner_grid(sim, raw, ck)?;
    }

    let n_markers_sim = source_markers(&source);
    let features = check_features(raw.features.as_ref(), n_markers_sim, ck)?;
    let protocol = check_protocol(raw.protocol.as_ref(), ck)?;
    if let Source::Simulate(sim) = &source {
        check_protocol_fits(&protocol, sim.flights.samples, raw, ck)?;
    }
    let targets = check_targets(&raw.targets, ck)?;
    let models = check_entries(&raw.models, ck)?;
    let outputs = check_outputs(raw.outputs.as_ref(), ck)?;

    Ok(Experiment { name, description, seed, source, features, protocol, targets, models, outputs })
}

fn source_markers(source: &Source) -> Option<usize> {
    match source {
        Source::Simulate(sim) => Some(crate::sim::world::marker_count(&sim.world)),
        Source::Dataset(_) => None,
    }
}

fn check_world(raw: Option<&RawWorld>, ck: &Checker) -> Result<WorldConfig, ConfigError> {
    use defaults as d;
    let empty = RawWorld {
        hall_m: None,
        layout: None,
        island_faces: None,
        rack_width_m: None,
        rack_depth_m: None,
        rack_height_m: None,
        rack_bays: None,
        rack_levels: None,
        marker_side_m: None,
        marker_margin_m: None,
        boxes: None,
    };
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
    Ok(WorldConfig { hall_m, layout, island_faces, rack_width_m, rack_depth_m, rack_height_m, rack_bays, rack_levels, marker_side_m, marker_margin_m, boxes })
}

fn check_flights(raw: Option<&RawFlights>, ck: &Checker) -> Result<FlightConfig, ConfigError> {
    use defaults as d;
    let empty =
        RawFlights { count: None, samples: None, step_m: None, yaw_step_deg: None, altitude_m: None, clearance_m: None, max_steps: None, oscillation: None };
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
fn check_planner_grid(sim: &SimConfig, raw: &RawExperiment, ck: &Checker) -> Result<(), ConfigError> {
    use crate::sim::flight::{planner_cells, planner_side_cells, MAX_PLANNER_CELLS};
    let ([hx, hy, _], step, cl) = (sim.world.hall_m, sim.flights.step_m, sim.flights.clearance_m);
    let cells = planner_cells(sim.world.hall_m, step, cl);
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
    let step_pos = raw.flights.as_ref().and_then(|f| f.value.step_m.as_ref()).map(pos_of);
    let hall_pos = raw.world.as_ref().and_then(|w| w.value.hall_m.as_ref()).map(pos_of);
    // Blame the step when it was set (or nothing was), else the hall.
    Err(match (step_pos, hall_pos) {
        (None, Some(p)) => ck.invalid("world.hall_m", p, format!("{:?}", sim.world.hall_m), why),
        (p, _) => ck.invalid("flights.step_m", p.unwrap_or(Pos::UNKNOWN), step, why),
    })
}

/// `v` rounded up to 3 significant digits.
fn round_up_3(v: f64) -> f64 {
    let scale = 10f64.powi(2 - v.abs().log10().floor() as i32);
    (v * scale).ceil() / scale
}

fn check_camera(raw: Option<&RawCamera>, ck: &Checker) -> Result<CameraConfig, ConfigError> {
    use defaults as d;
    let empty = RawCamera {
        resolution_px: None,
        hfov_deg: None,
        mount_pitch_deg: None,
        observation: None,
        min_side_px: None,
        max_incidence_deg: None,
        border_px: None,
        pixel_noise_px: None,
        dropout: None,
        blur_sigma_px: None,
        sensor_noise_grey: None,
        corner_refinement: None,
    };
    let r = raw.unwrap_or(&empty);
    let res =
        ck.f64_array::<2>("camera.resolution_px", &r.resolution_px, [d::RESOLUTION_PX[0] as f64, d::RESOLUTION_PX[1] as f64], Interval::closed(16.0, 16384.0))?;
    if res.iter().any(|v| v.fract() != 0.0) {
        let p = r.resolution_px.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("camera.resolution_px", p, format!("{res:?}"), "must be two whole numbers [width, height] in [16, 16384]"));
    }
    let hfov_deg = ck.f64_in("camera.hfov_deg", &r.hfov_deg, d::HFOV_DEG, Interval::new(Bound::Excl(0.0), Bound::Excl(180.0)))?;
    let mount_pitch_deg = ck.f64_in("camera.mount_pitch_deg", &r.mount_pitch_deg, d::MOUNT_PITCH_DEG, Interval::closed(-90.0, 90.0))?;
    let observation = match ck.choice("camera.observation", &r.observation, "projected", &["projected", "rendered"])? {
        "rendered" => Observation::Rendered,
        _ => Observation::Projected,
    };
    // Keys that belong to the other observation mode would be silently ignored: refuse them.
    let f = |v: &Option<Sp<f64>>| v.as_ref().map(pos_of);
    let projected_only = [
        ("min_side_px", f(&r.min_side_px)),
        ("max_incidence_deg", f(&r.max_incidence_deg)),
        ("pixel_noise_px", f(&r.pixel_noise_px)),
        ("dropout", f(&r.dropout)),
    ];
    let rendered_only = [
        ("blur_sigma_px", f(&r.blur_sigma_px)),
        ("sensor_noise_grey", f(&r.sensor_noise_grey)),
        ("corner_refinement", r.corner_refinement.as_ref().map(pos_of)),
    ];
    let (mode, other, wrong) =
        if observation == Observation::Rendered { ("rendered", "projected", &projected_only[..]) } else { ("projected", "rendered", &rendered_only[..]) };
    if let Some((k, Some(p))) = wrong.iter().find(|(_, p)| p.is_some()) {
        return Err(ck.invalid(
            &format!("camera.{k}"),
            *p,
            "(set)",
            format!("applies to `observation: {other}` only; this experiment uses `observation: {mode}` — remove `{k}` or change the mode"),
        ));
    }
    let min_side_px = ck.f64_in("camera.min_side_px", &r.min_side_px, d::MIN_SIDE_PX, Interval::closed(0.0, 10_000.0))?;
    let max_incidence_deg =
        ck.f64_in("camera.max_incidence_deg", &r.max_incidence_deg, d::MAX_INCIDENCE_DEG, Interval::new(Bound::Excl(0.0), Bound::Incl(90.0)))?;
    let border_px = ck.f64_in("camera.border_px", &r.border_px, d::BORDER_PX, Interval::closed(0.0, 1000.0))?;
    let pixel_noise_px = ck.f64_in("camera.pixel_noise_px", &r.pixel_noise_px, d::PIXEL_NOISE_PX, Interval::closed(0.0, 100.0))?;
    let dropout = ck.f64_in("camera.dropout", &r.dropout, 0.0, Interval::new(Bound::Incl(0.0), Bound::Excl(1.0)))?;
    let blur_sigma_px = ck.f64_in("camera.blur_sigma_px", &r.blur_sigma_px, 0.0, Interval::closed(0.0, 20.0))?;
    let sensor_noise_grey = ck.f64_in("camera.sensor_noise_grey", &r.sensor_noise_grey, 0.0, Interval::closed(0.0, 128.0))?;
    let corner_refinement = match ck.choice("camera.corner_refinement", &r.corner_refinement, "none", &["none", "edge_lines"])? {
        "edge_lines" => CornerRefinement::EdgeLines,
        _ => CornerRefinement::None,
    };
    let resolution_px = [res[0] as u32, res[1] as u32];
    if 2.0 * border_px >= res[0].min(res[1]) {
        let p = r.border_px.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("camera.border_px", p, border_px, "must be less than half the image's smaller side"));
    }
    Ok(CameraConfig {
        resolution_px,
        hfov_deg,
        mount_pitch_deg,
        observation,
        min_side_px,
        max_incidence_deg,
        border_px,
        pixel_noise_px,
        dropout,
        blur_sigma_px,
        sensor_noise_grey,
        corner_refinement,
    })
}

fn check_features(raw: Option<&RawFeatures>, sim_markers: Option<usize>, ck: &Checker) -> Result<FeatureConfig, ConfigError> {
    use defaults as d;
    let empty = RawFeatures { encoding: None, markers: None, absent_fill: None, compass: None, compass_noise_deg: None };
    let r = raw.unwrap_or(&empty);
    let encoding = ck.choice("features.encoding", &r.encoding, "paper", &["paper"])?.to_string();
    let default_markers = sim_markers.unwrap_or(27);
    let markers = ck.count_in("features.markers", &r.markers, default_markers, 1, 1000)?;
    if let (Some(m), Some(s)) = (sim_markers, r.markers.as_ref()) {
        if m != markers {
            return Err(ck.invalid(
                "features.markers",
                pos_of(s),
                markers,
                format!("must equal the number of markers in the simulated world ({m}), or be left out"),
            ));
        }
    }
    let absent_fill = ck.f64_in("features.absent_fill", &r.absent_fill, d::ABSENT_FILL, Interval::new(Bound::Open, Bound::Open))?;
    let compass = ck.bool_or(&r.compass, false);
    let compass_noise_deg = ck.f64_in("features.compass_noise_deg", &r.compass_noise_deg, d::COMPASS_NOISE_DEG, Interval::closed(0.0, 180.0))?;
    Ok(FeatureConfig { encoding, markers, absent_fill, compass, compass_noise_deg })
}

fn check_protocol(raw: Option<&RawProtocol>, ck: &Checker) -> Result<ProtocolConfig, ConfigError> {
    use defaults as d;
    let empty = RawProtocol { test_ratio: None, standardize: None, cv_folds: None };
    let r = raw.unwrap_or(&empty);
    let test_ratio = ck.f64_in("protocol.test_ratio", &r.test_ratio, d::TEST_RATIO, Interval::new(Bound::Excl(0.0), Bound::Excl(1.0)))?;
    let standardize = ck.bool_or(&r.standardize, true);
    let cv_folds = ck.count_in("protocol.cv_folds", &r.cv_folds, d::CV_FOLDS, 0, 100)?;
    if cv_folds == 1 {
        let p = r.cv_folds.as_ref().map_or(Pos::UNKNOWN, pos_of);
        return Err(ck.invalid("protocol.cv_folds", p, 1, "must be 0 (no cross-validation) or an integer in [2, 100]"));
    }
    Ok(ProtocolConfig { test_ratio, standardize, cv_folds })
}

/// The split and the folds must leave rows to train and to test on. For a
/// simulated source the row count (`flights.samples`) is known here, so the
/// rules of `protocol::check_sizes` are applied now, pointing at the key in the
/// file; `eval::run` applies them again to the rows actually present (the only
/// check a `dataset:` source gets).
fn check_protocol_fits(p: &ProtocolConfig, samples: usize, raw: &RawExperiment, ck: &Checker) -> Result<(), ConfigError> {
    let Err(e) = crate::protocol::check_sizes(samples, p.test_ratio, p.cv_folds) else { return Ok(()) };
    let pr = raw.protocol.as_ref();
    let pos = match e.key() {
        "protocol.cv_folds" => pr.and_then(|r| r.cv_folds.as_ref()).map_or(Pos::UNKNOWN, pos_of),
        _ => pr.and_then(|r| r.test_ratio.as_ref()).map_or(Pos::UNKNOWN, pos_of),
    };
    Err(ck.invalid(e.key(), pos, e.value(), format!("{} (`flights.samples` = {samples})", e.detail())))
}

fn check_targets(raw: &Option<Sp<Vec<Sp<String>>>>, ck: &Checker) -> Result<Vec<Target>, ConfigError> {
    let Some(list) = raw else { return Ok(Target::ALL.to_vec()) };
    let names: Vec<&str> = Target::ALL.iter().map(|t| t.name()).collect();
    if list.value.is_empty() {
        return Err(ck.invalid("targets", pos_of(list), "[]", format!("must list at least one of: {}", names.join(", "))));
    }
    let mut out = Vec::new();
    for (i, t) in list.value.iter().enumerate() {
        let key = format!("targets[{i}]");
        let name = ck.choice_value(&key, t, &names)?;
        let target = Target::from_name(name).expect("checked above");
        if out.contains(&target) {
            return Err(ck.invalid(&key, pos_of(t), format!("{name:?}"), "must not repeat a target"));
        }
        out.push(target);
    }
    Ok(out)
}

fn check_outputs(raw: Option<&RawOutputs>, ck: &Checker) -> Result<OutputConfig, ConfigError> {
    let dir = match raw.and_then(|r| r.dir.as_ref()) {
        None => PathBuf::from(defaults::OUTPUT_DIR),
        Some(d) if d.value.trim().is_empty() => return Err(ck.invalid("outputs.dir", pos_of(d), "\"\"", "must be a directory path (default: results)")),
        Some(d) => PathBuf::from(&d.value),
    };
    let predictions = ck.bool_or(&raw.and_then(|r| r.predictions.clone()), true);
    Ok(OutputConfig { dir, predictions })
}

#[cfg(test)]
mod tests;
