//! Experiment configuration: the YAML file → a validated [`Experiment`] with every
//! default filled in.
//!
//! `config` sits above the stages it composes: it parses the document
//! (`raw::RawExperiment`, whose sections are the stages' own `Raw…` types),
//! rewrites parser errors for people (`syntax`), checks the top-level keys
//! (`name`, `seed`, `description`, `dataset`, `geometry`, `targets`,
//! `yaw_encoding`, `outputs`) and calls
//! each stage's checker for its section:
//!
//! | section | owned by (raw type, checked type, defaults, checker) |
//! |---|---|
//! | `world`, `flights`, `camera` | `sim::settings` (one file each; cross-section rules in `check_sim`) |
//! | `features` | `features` |
//! | `protocol` | `protocol` |
//! | `models` | `models::registry` and each family's file |
//! | `tracking` (read by `vfmbench track` only) | `track` (its `timing` and `imu` in `sim::settings::motion`; cross-section rules in `check_tracking_fits`) |
//!
//! The checking helpers every stage uses (spans, `Checker`, `ConfigError`) are
//! in `check`, at the bottom. No pipeline stage imports `config`.
//!
//! Must not: simulate, fit, or write anything. `load` reads the one file it is
//! given and nothing else (a `dataset:` path, and the `geometry:` paths, are
//! resolved, not opened).

pub mod inventory;
pub mod raw;
mod syntax;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use crate::check::{Checker, ConfigError, ConfigErrorKind, Interval, Pos};
pub use crate::dataset::Target;
pub use crate::features::FeatureConfig;
pub use crate::protocol::ProtocolConfig;
pub use crate::sim::settings::{CameraConfig, CornerRefinement, FlightConfig, IslandFaces, Observation, OscillationConfig, SimConfig, WorldConfig};

use crate::check::{pos_of, valid_name, Sp, NAME_RULE};
use crate::features::check_features;
use crate::models::registry::{check_entries, ModelEntry};
use crate::protocol::{check_protocol, check_protocol_fits};
use crate::sim::settings::check_sim;
use crate::track::{check_tracking, FixSource, TrackingConfig};
use raw::*;

/// Defaults and where they come from. "§" = a section of Ekici et al., Drones
/// 2023, 7(1):3. The top-level keys' defaults are here; each section's are in
/// its stage, re-exported so that `config::defaults` lists them all.
pub mod defaults {
    pub use crate::features::defaults::*;
    pub use crate::protocol::defaults::*;
    pub use crate::sim::settings::camera::defaults::*;
    pub use crate::sim::settings::flights::defaults::*;
    pub use crate::sim::settings::world::defaults::*;

    /// Arbitrary but fixed: the paper's year.
    pub const SEED: u64 = 2023;
    /// The paper learns yaw as plain degrees (§2.3, Table 5).
    pub const YAW_ENCODING: super::YawEncoding = super::YawEncoding::Degrees;
    /// Results root, relative to the working directory.
    pub const OUTPUT_DIR: &str = "results";
}

/// Where the dataset comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    Simulate(Box<SimConfig>),
    /// An existing dataset CSV (resolved relative to the experiment file).
    Dataset(PathBuf),
}

/// `geometry:` — the files that let `model: pnp` run on a `dataset:`
/// experiment (paths resolved relative to the experiment file, as `dataset:`).
/// Read by `generate::source`, not here.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GeometryFiles {
    /// Each row's undistorted marker corners (`vfmbench features --corners`).
    pub corners: PathBuf,
    /// The camera file (`footage::camera`); PnP uses its pinhole intrinsics.
    pub camera: PathBuf,
    /// The marker map (`footage::map`, .yaml/.yml or .csv).
    pub map: PathBuf,
    /// The camera's mount pitch on the drone (degrees, negative looks down),
    /// when the experiment states it; else the camera file must.
    pub mount_pitch_deg: Option<f64>,
}

/// The keys of `geometry:`, for messages.
const GEOMETRY_KEYS: &str = "corners, camera, map (paths), mount_pitch_deg (optional)";

/// What a run writes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputConfig {
    /// Results root; a run writes `dir/<name>/`.
    pub dir: PathBuf,
    pub predictions: bool,
}

/// How the models learn the yaw target. The metrics are computed on degrees
/// either way (plain and circular, `eval::metrics`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum YawEncoding {
    /// Fit each model to the heading in degrees, as the paper does: 359° and 1°
    /// are 358° apart for the model.
    Degrees,
    /// Fit one model to sin(yaw) and one to cos(yaw) (the same entry, its own
    /// seed streams `…/sin` and `…/cos`), and predict atan2(sin, cos) in [0, 360).
    SinCos,
}

impl YawEncoding {
    pub const NAMES: [&'static str; 2] = ["degrees", "sin_cos"];
}

/// A validated experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Experiment {
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub source: Source,
    /// `geometry:` (only with `dataset:`); none when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub geometry: Option<GeometryFiles>,
    pub features: FeatureConfig,
    pub protocol: ProtocolConfig,
    pub targets: Vec<Target>,
    pub yaw_encoding: YawEncoding,
    pub models: Vec<ModelEntry>,
    pub outputs: OutputConfig,
    /// The `tracking:` section (`vfmbench track`), when the file has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingConfig>,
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

/// Every `u64` is a seed (the seed tree's root is a `u64`).
const SEED_RULE: &str = "must be an integer >= 0 and <= 18446744073709551615 (2^64 - 1)";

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
    let raw = parsed.map_err(|e| syntax::syntax_error(file, src, &e, &path))?;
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

fn check(raw: &RawExperiment, ck: &Checker) -> Result<Experiment, ConfigError> {
    let name = match &raw.name {
        Some(n) => {
            if !valid_name(&n.value) {
                return Err(ck.invalid("name", pos_of(n), format!("{:?}", n.value), format!("{NAME_RULE}; it names the results folder")));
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
                    format!("the file name {stem:?} cannot serve as the name; add `name:` ({NAME_RULE}; it names the results folder)"),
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
                        ck.top_key_pos(key),
                        "(a section)",
                        format!("cannot be combined with `dataset:` (line {}): a dataset replaces the simulation; remove `{key}`", pos_of(ds).line),
                    ));
                }
            }
            if ds.value.trim().is_empty() {
                return Err(ck.invalid("dataset", pos_of(ds), "\"\"", "must be the path of a dataset CSV written by `vfmbench simulate`"));
            }
            Source::Dataset(resolve(&ds.value, ck))
        }
        None => Source::Simulate(Box::new(check_sim(raw.world.as_ref(), raw.flights.as_ref(), raw.camera.as_ref(), ck)?)),
    };
    let geometry = check_geometry(raw, ck)?;

    let n_markers_sim = source_markers(&source);
    let features = check_features(raw.features.as_ref(), n_markers_sim, ck)?;
    let protocol = check_protocol(raw.protocol.as_ref(), ck)?;
    if let Source::Simulate(sim) = &source {
        check_protocol_fits(&protocol, sim.flights.samples, sim.flights.count, raw.protocol.as_ref(), ck)?;
    }
    let targets = check_targets(&raw.targets, ck)?;
    let yaw_encoding = check_yaw_encoding(&raw.yaw_encoding, &targets, ck)?;
    let models = check_entries(&raw.models, ck)?;
    let outputs = check_outputs(raw.outputs.as_ref(), ck)?;
    let tracking = match &raw.tracking {
        None => None,
        Some(t) => Some(check_tracking_fits(check_tracking(&t.value, ck)?, &source, &protocol, &targets, &models, ck)?),
    };

    Ok(Experiment { name, description, seed, source, geometry, features, protocol, targets, yaw_encoding, models, outputs, tracking })
}

/// The rules between `tracking:` and the rest: routes need simulated flights
/// (a time base, an IMU, the detections), held-out flights, every target,
/// and, for the `best` fix source, a regressor.
fn check_tracking_fits(
    t: TrackingConfig,
    source: &Source,
    protocol: &ProtocolConfig,
    targets: &[Target],
    models: &[ModelEntry],
    ck: &Checker,
) -> Result<TrackingConfig, ConfigError> {
    let at = crate::track::section_pos(ck);
    if matches!(source, Source::Dataset(_)) {
        return Err(ck.invalid(
            "tracking",
            at,
            "(a section)",
            "needs simulated flights (a time base, an IMU and each frame's detections); remove `dataset:` or the `tracking:` section",
        ));
    }
    if protocol.split != crate::protocol::SplitMode::ByFlight {
        return Err(ck.invalid(
            "protocol.split",
            at,
            protocol.split.name(),
            "must be by_flight with a `tracking:` section: the routes tracked are the held-out flights",
        ));
    }
    if Target::ALL.iter().any(|t| !targets.contains(t)) {
        return Err(ck.invalid(
            "targets",
            at,
            format!("{:?}", targets.iter().map(|t| t.name()).collect::<Vec<_>>()),
            "must list x, y, z and yaw with a `tracking:` section: a fix is a position and a heading",
        ));
    }
    if t.fix_sources.contains(&FixSource::Best) && models.iter().all(|m| m.params.family() == crate::models::registry::PNP) {
        return Err(ck.invalid("tracking.fix_sources", at, "best", "needs at least one regressor (a `models` entry that is not pnp) to choose the best from"));
    }
    if t.fix_sources.contains(&FixSource::Best) && protocol.cv_folds < 2 {
        return Err(ck.invalid(
            "protocol.cv_folds",
            at,
            protocol.cv_folds,
            "must be >= 2 for the `best` fix source: its covariance comes from the cross-validated residuals",
        ));
    }
    Ok(t)
}

/// `p` relative to the experiment file's folder (unless absolute).
fn resolve(p: &str, ck: &Checker) -> PathBuf {
    let p = PathBuf::from(p);
    if p.is_absolute() {
        p
    } else {
        ck.file.parent().unwrap_or(Path::new("")).join(p)
    }
}

fn check_geometry(raw: &RawExperiment, ck: &Checker) -> Result<Option<GeometryFiles>, ConfigError> {
    let Some(g) = &raw.geometry else { return Ok(None) };
    if raw.dataset.is_none() {
        return Err(ck.invalid(
            "geometry",
            ck.top_key_pos("geometry"),
            "(a section)",
            "applies to a `dataset:` experiment only (a simulated one has its own camera and marker map); add `dataset:` or remove `geometry`",
        ));
    }
    let path = |key: &str, v: &Option<Sp<String>>| -> Result<PathBuf, ConfigError> {
        let full = format!("geometry.{key}");
        match v {
            None => Err(ck.invalid(&full, ck.top_key_pos("geometry"), "(missing)", format!("`geometry:` needs {GEOMETRY_KEYS}"))),
            Some(s) if s.value.trim().is_empty() => Err(ck.invalid(&full, pos_of(s), "\"\"", "must be a file path (relative to the experiment file)")),
            Some(s) => Ok(resolve(&s.value, ck)),
        }
    };
    let corners = path("corners", &g.value.corners)?;
    let camera = path("camera", &g.value.camera)?;
    let map = path("map", &g.value.map)?;
    let mount_pitch_deg = g.value.mount_pitch_deg.as_ref().map(|v| ck.f64_value("geometry.mount_pitch_deg", v, Interval::closed(-90.0, 90.0))).transpose()?;
    Ok(Some(GeometryFiles { corners, camera, map, mount_pitch_deg }))
}

fn source_markers(source: &Source) -> Option<usize> {
    match source {
        Source::Simulate(sim) => Some(crate::sim::world::marker_count(&sim.world)),
        Source::Dataset(_) => None,
    }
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

fn check_yaw_encoding(raw: &Option<Sp<String>>, targets: &[Target], ck: &Checker) -> Result<YawEncoding, ConfigError> {
    let enc = match ck.choice("yaw_encoding", raw, YawEncoding::NAMES[0], &YawEncoding::NAMES)? {
        "sin_cos" => YawEncoding::SinCos,
        _ => defaults::YAW_ENCODING,
    };
    if let (YawEncoding::SinCos, Some(v)) = (enc, raw) {
        if !targets.contains(&Target::Yaw) {
            return Err(ck.invalid(
                "yaw_encoding",
                pos_of(v),
                "\"sin_cos\"",
                "applies to the yaw target, which `targets` does not list; add yaw to `targets` or remove `yaw_encoding`",
            ));
        }
    }
    Ok(enc)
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
