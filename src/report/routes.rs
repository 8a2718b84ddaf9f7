//! Route evaluation for held-out flights (issue 11 §4): when a run's split is
//! `by_flight` and x and y are targets, each test flight is a route never flown
//! in training; this module measures how far each model's predicted positions
//! lie from the true ones along every route, and writes the report section
//! "Routes (held-out flights)".
//!
//! # Definitions
//!
//! - **Position error** of a frame: the horizontal distance √(dx² + dy²) in
//!   metres between the predicted and the true (x, y). The floor plan is 2-D and
//!   z is not always a target; when it is, the pooled table adds the 3-D
//!   distance √(dx² + dy² + dz²).
//! - **Statistics** over a set of frames: median, p95 and max of the finite
//!   errors; quantiles interpolate linearly between order statistics (numpy's
//!   default: rank q·(n − 1)). Non-finite errors are left out and counted.
//! - **Models**: the *best regressor* is the entry, of any family but `pnp`,
//!   with the lowest median position error over all test frames (ties: the
//!   first in the experiment's order); beside it the entry of family `pnp`
//!   with the lowest median (ties: the first), when the run has one. No model name is assumed.
//! - **Routes**: a route is one test flight, its frames in step order.
//!
//! `predictions.csv` is read by header name: `flight`, `step`, `x_true`,
//! `y_true` (and `z_true`), `x_<model>`, `y_<model>` (`z_<model>`), and the
//! optional per-frame columns `markers_in_view` and `nearest_marker_m`; without
//! the latter two the error-vs plots are skipped and the section says so.
//!
//! The floor plan (hall, racks, markers and their ids) is the warehouse rebuilt
//! from `run.json`: the recorded `config.source.simulate.world` is checked again
//! by the world section's own checker and built with the record's seed on stream
//! `sim/world`, as the simulation builds it. A `dataset:` source has no world:
//! paths are drawn without the plan.
//!
//! Owns: the route statistics, the best-model rule, the rebuilt plan, the
//! markdown section and which figures it refers to. Must not: re-run models,
//! simulate flights or observations, draw (`route_plots`), or write files
//! (`build` writes what this returns).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::check::Checker;
use crate::eval::metrics::quantile;
use crate::eval::RunRecord;
use crate::rng::SeedTree;
use crate::sim::settings::world::{check_world, RawWorld, WorldConfig};
use crate::sim::Warehouse;

use super::markdown::f;
use super::route_plots::{error_vs_figure, route_figure, BinnedSeries, FloorPlan, RoutePanel};

/// Per-frame column: markers detected in the frame.
pub const IN_VIEW_COLUMN: &str = super::files::CONTEXT_COLUMNS[0];
/// Per-frame column: distance (m) from the true position to the nearest detected marker's centre.
pub const NEAREST_COLUMN: &str = super::files::CONTEXT_COLUMNS[1];
/// The family of the geometric baseline.
pub const PNP_FAMILY: &str = crate::models::registry::PNP;
/// Routes listed one by one in the table; beyond, the first ones by flight id and a summary.
pub const ROUTES_IN_TABLE: usize = 60;
/// Routes drawn on the floor plan: the first ones by flight id.
pub const ROUTES_DRAWN: usize = 12;
/// Panels (routes) per figure.
pub const ROUTES_PER_FIGURE: usize = 4;
/// Fewest frames a bin needs to be drawn in the error-vs plots (its p95 is noise below that).
pub const MIN_BIN_FRAMES: usize = 5;
/// `markers_in_view` of this many or more share one bin.
pub const IN_VIEW_CAP: u32 = 6;

/// Why the route section could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RouteError {
    #[error("{file}:{line}: {msg}")]
    Predictions { file: String, line: usize, msg: String },
    #[error("{file}: config.source.simulate.world cannot be rebuilt: {msg}")]
    World { file: String, msg: String },
    #[error("route figure: {0}")]
    Plot(String),
}

/// One model's predicted positions on the test frames.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelPositions {
    pub name: String,
    pub family: String,
    pub xy: Vec<[f64; 2]>,
    pub z: Option<Vec<f64>>,
}

/// The test frames of `predictions.csv`, as the route evaluation needs them.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteTable {
    pub flight: Vec<u32>,
    pub step: Vec<u32>,
    pub truth_xy: Vec<[f64; 2]>,
    pub truth_z: Option<Vec<f64>>,
    pub models: Vec<ModelPositions>,
    pub in_view: Option<Vec<u32>>,
    pub nearest_m: Option<Vec<f64>>,
}

impl RouteTable {
    /// Parse `text` (the file `file`) by header name; `models` are the
    /// (entry name, family) pairs of the run, in experiment order.
    pub fn parse(text: &str, file: &str, models: &[(String, String)]) -> Result<RouteTable, RouteError> {
        let err = |line: usize, msg: String| RouteError::Predictions { file: file.to_string(), line, msg };
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().ok_or_else(|| err(1, "empty file".into()))?.split(',').collect();
        let mut index: BTreeMap<&str, usize> = BTreeMap::new();
        for (j, h) in header.iter().enumerate() {
            if index.insert(h, j).is_some() {
                return Err(err(1, format!("column `{h}` appears twice")));
            }
        }
        let need = |name: &str| index.get(name).copied().ok_or_else(|| err(1, format!("no column `{name}` (route evaluation needs it)")));
        let (c_flight, c_step, c_x, c_y) = (need("flight")?, need("step")?, need("x_true")?, need("y_true")?);
        let c_z = index.get("z_true").copied();
        let mut model_cols = Vec::new();
        for (name, family) in models {
            let cx = need(&format!("x_{name}"))?;
            let cy = need(&format!("y_{name}"))?;
            let cz = match c_z {
                Some(_) => Some(need(&format!("z_{name}"))?),
                None => None,
            };
            model_cols.push((name, family, cx, cy, cz));
        }
        let (c_view, c_near) = (index.get(IN_VIEW_COLUMN).copied(), index.get(NEAREST_COLUMN).copied());
        let mut t = RouteTable {
            flight: Vec::new(),
            step: Vec::new(),
            truth_xy: Vec::new(),
            truth_z: c_z.map(|_| Vec::new()),
            models: model_cols.iter().map(|m| ModelPositions { name: m.0.clone(), family: m.1.clone(), xy: Vec::new(), z: m.4.map(|_| Vec::new()) }).collect(),
            in_view: c_view.map(|_| Vec::new()),
            nearest_m: c_near.map(|_| Vec::new()),
        };
        for (i, line) in lines.enumerate() {
            let ln = i + 2;
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != header.len() {
                return Err(err(ln, format!("expected {} fields, found {}", header.len(), fields.len())));
            }
            let num = |j: usize| fields[j].parse::<f64>().map_err(|_| err(ln, format!("column `{}`: `{}` is not a number", header[j], fields[j])));
            let int = |j: usize| {
                fields[j].parse::<u32>().map_err(|_| err(ln, format!("column `{}`: `{}` is not an integer in [0, {}]", header[j], fields[j], u32::MAX)))
            };
            t.flight.push(int(c_flight)?);
            t.step.push(int(c_step)?);
            t.truth_xy.push([num(c_x)?, num(c_y)?]);
            if let (Some(z), Some(c)) = (t.truth_z.as_mut(), c_z) {
                z.push(num(c)?);
            }
            for (m, (_, _, cx, cy, cz)) in t.models.iter_mut().zip(&model_cols) {
                m.xy.push([num(*cx)?, num(*cy)?]);
                if let (Some(z), Some(c)) = (m.z.as_mut(), cz) {
                    z.push(num(*c)?);
                }
            }
            if let (Some(v), Some(c)) = (t.in_view.as_mut(), c_view) {
                v.push(int(c)?);
            }
            if let (Some(v), Some(c)) = (t.nearest_m.as_mut(), c_near) {
                v.push(num(c)?);
            }
        }
        Ok(t)
    }

    pub fn len(&self) -> usize {
        self.flight.len()
    }

    pub fn is_empty(&self) -> bool {
        self.flight.is_empty()
    }

    /// Horizontal position error of every frame for model `m`.
    pub fn horizontal_errors(&self, m: &ModelPositions) -> Vec<f64> {
        self.truth_xy.iter().zip(&m.xy).map(|(t, p)| (p[0] - t[0]).hypot(p[1] - t[1])).collect()
    }

    /// 3-D position error of every frame for model `m`, when z is a target.
    pub fn spatial_errors(&self, m: &ModelPositions) -> Option<Vec<f64>> {
        let (tz, pz) = (self.truth_z.as_ref()?, m.z.as_ref()?);
        Some(self.horizontal_errors(m).iter().zip(tz.iter().zip(pz)).map(|(h, (t, p))| h.hypot(p - t)).collect())
    }

    /// The routes: flight id → its frame indices in step order (ties: file order).
    pub fn routes(&self) -> BTreeMap<u32, Vec<usize>> {
        let mut out: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (i, &fl) in self.flight.iter().enumerate() {
            out.entry(fl).or_default().push(i);
        }
        for frames in out.values_mut() {
            frames.sort_by_key(|&i| self.step[i]);
        }
        out
    }
}

/// Median, p95 and max of a set of errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    /// Frames with a finite error.
    pub n: usize,
    /// Frames left out: their error is not finite.
    pub non_finite: usize,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl ErrorStats {
    pub fn of(errors: impl IntoIterator<Item = f64>) -> ErrorStats {
        let all: Vec<f64> = errors.into_iter().collect();
        let mut v: Vec<f64> = all.iter().copied().filter(|e| e.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        ErrorStats {
            n: v.len(),
            non_finite: all.len() - v.len(),
            median: quantile(&v, 0.5),
            p95: quantile(&v, 0.95),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The models the section shows: the best regressor by the module's rule (its
/// index in `t.models` and its median error over all test frames), then the
/// `pnp` entry with the lowest median (the first if several tie). Also returns every regressor's median (the rule's inputs).
pub fn chosen_models(t: &RouteTable) -> (Vec<usize>, Vec<(String, f64)>) {
    let medians = |geometric: bool| -> Vec<(usize, f64)> {
        t.models
            .iter()
            .enumerate()
            .filter(|(_, m)| (m.family == PNP_FAMILY) == geometric)
            .map(|(i, m)| (i, ErrorStats::of(t.horizontal_errors(m)).median))
            .collect()
    };
    // The lowest defined median; ties: the first.
    let best = |meds: &[(usize, f64)]| {
        meds.iter().filter(|m| !m.1.is_nan()).fold(None, |b: Option<(usize, f64)>, &m| if b.is_none_or(|b| m.1 < b.1) { Some(m) } else { b })
    };
    let regressors = medians(false);
    let chosen = [best(&regressors), best(&medians(true))].into_iter().flatten().map(|b| b.0).collect();
    (chosen, regressors.into_iter().map(|(i, m)| (t.models[i].name.clone(), m)).collect())
}

/// The warehouse a simulated run flew in, rebuilt from its record's validated
/// experiment `config` and `seed`; `None` for a `dataset:` source. `file`
/// names `run.json` in errors.
pub fn world_from_record(config: &serde_json::Value, seed: u64, file: &str) -> Result<Option<Warehouse>, RouteError> {
    let Some(section) = config.pointer("/source/simulate/world") else { return Ok(None) };
    let werr = |msg: String| RouteError::World { file: file.to_string(), msg };
    // The recorded section has the raw section's keys; JSON is YAML, so the
    // world checker reads it as it reads an experiment file.
    let src = serde_json::to_string(section).map_err(|e| werr(e.to_string()))?;
    let raw: RawWorld = serde_saphyr::from_str_with_options(&src, crate::config::yaml_options()).map_err(|e| werr(e.to_string()))?;
    let cfg: WorldConfig = check_world(Some(&raw), &Checker::new(Path::new(file), &src)).map_err(|e| werr(e.kind_message()))?;
    crate::sim::world::check_layout(&cfg).map_err(werr)?;
    Warehouse::build(&cfg, &mut SeedTree::new(seed).stream("sim/world")).map(Some).map_err(werr)
}

/// The floor plan of a warehouse: hall, rack footprints, marker centres and ids.
pub fn floor_plan(w: &Warehouse) -> FloorPlan {
    let racks = w
        .racks
        .iter()
        .map(|r| {
            let (u, n) = (r.right() * (r.width_m / 2.0), r.normal() * (r.depth_m / 2.0));
            let c = r.center_xy;
            [
                [c[0] - u.x - n.x, c[1] - u.y - n.y],
                [c[0] + u.x - n.x, c[1] + u.y - n.y],
                [c[0] + u.x + n.x, c[1] + u.y + n.y],
                [c[0] - u.x + n.x, c[1] - u.y + n.y],
            ]
        })
        .collect();
    let markers = w.markers.iter().map(|m| (m.id, [m.center.x, m.center.y], [m.normal.x, m.normal.y])).collect();
    FloorPlan { hall: [w.hall_m[0], w.hall_m[1]], racks, markers }
}

/// One bin of an error-vs plot: its label, the value it is drawn at, and the
/// errors of its frames per model.
struct Bin {
    label: String,
    at: f64,
    frames: Vec<usize>,
}

/// Bins of `nearest_marker_m`: 0.5 m wide (wider, in 0.5 m multiples, when the
/// distances would need more than 20 bins); non-finite or negative distances
/// are left out.
fn distance_bins(d: &[f64]) -> Vec<Bin> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    let max = d.iter().copied().filter(|&v| ok(v)).fold(0.0f64, f64::max);
    let width = (max / 20.0 / 0.5).ceil().max(1.0) * 0.5;
    let mut bins: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (i, &v) in d.iter().enumerate().filter(|(_, &v)| ok(v)) {
        // At most 21 bins (max / width <= 20), so the cast cannot saturate.
        bins.entry((v / width).floor() as u64).or_default().push(i);
    }
    bins.into_iter()
        .map(|(k, frames)| {
            let lo = k as f64 * width;
            Bin { label: format!("{lo:.1}–{:.1}", lo + width), at: lo + width / 2.0, frames }
        })
        .collect()
}

/// Bins of `markers_in_view`: one per count, counts ≥ [`IN_VIEW_CAP`] together.
fn count_bins(c: &[u32]) -> Vec<Bin> {
    let mut bins: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, &v) in c.iter().enumerate() {
        bins.entry(v.min(IN_VIEW_CAP)).or_default().push(i);
    }
    bins.into_iter().map(|(k, frames)| Bin { label: if k == IN_VIEW_CAP { format!("≥ {k}") } else { k.to_string() }, at: f64::from(k), frames }).collect()
}

/// What the section adds to the report.
pub struct RoutesOutput {
    pub markdown: String,
    /// (path under the run folder, bytes).
    pub files: Vec<(String, Vec<u8>)>,
}

fn split_of(rec: &RunRecord) -> &str {
    rec.config.pointer("/protocol/split").and_then(|v| v.as_str()).unwrap_or("random")
}

fn targets_of(rec: &RunRecord) -> Vec<&str> {
    rec.config.pointer("/targets").and_then(|v| v.as_array()).map(|a| a.iter().filter_map(|t| t.as_str()).collect()).unwrap_or_default()
}

/// Whether a run gets the section: split `by_flight` with x and y among its targets.
pub fn applies(rec: &RunRecord) -> bool {
    let t = targets_of(rec);
    split_of(rec) == "by_flight" && t.contains(&"x") && t.contains(&"y")
}

/// The section "Routes (held-out flights)" and its figures, for a run that
/// [`applies`]; `None` otherwise. `predictions` is the text and name of
/// `predictions.csv` (`None` when the run wrote none); `record_file` names
/// `run.json` in errors.
pub fn routes_section(rec: &RunRecord, record_file: &str, predictions: Option<(&str, &str)>) -> Result<Option<RoutesOutput>, RouteError> {
    if !applies(rec) {
        return Ok(None);
    }
    let mut s = String::from("## Routes (held-out flights)\n\n");
    let Some((text, preds_file)) = predictions else {
        s.push_str("No `predictions.csv` in this run (`outputs.predictions: false`): no route evaluation.\n\n");
        return Ok(Some(RoutesOutput { markdown: s, files: Vec::new() }));
    };
    // The entries predicting both x and y, in experiment order, with their families.
    let mut models: Vec<(String, String)> = Vec::new();
    for r in rec.results.iter().filter(|r| r.target == "x") {
        if rec.results.iter().any(|o| o.target == "y" && o.model == r.model) && !models.iter().any(|m| m.0 == r.model) {
            models.push((r.model.clone(), r.family.clone()));
        }
    }
    let table = RouteTable::parse(text, preds_file, &models)?;
    let world = world_from_record(&rec.config, rec.seed, record_file)?;
    let routes = table.routes();
    let (chosen, medians) = chosen_models(&table);
    let _ = writeln!(
        s,
        "Each test flight is a route none of whose frames was trained on: {} routes, {} test frames. **Position error** of a frame = horizontal distance √(dx² + dy²) between predicted and true (x, y), in metres; per route its median, p95 and max over the route's frames (quantiles interpolated linearly between order statistics, numpy's default). Non-finite predictions are left out of the statistics and counted.\n",
        routes.len(),
        table.len()
    );
    let rule = "the entry of any family but `pnp` with the lowest median position error over all test frames (ties: the first in the experiment)";
    if medians.is_empty() {
        let _ = writeln!(s, "Models: no regressor predicts both x and y in this run.");
    } else {
        let list: Vec<String> = medians.iter().map(|(m, v)| format!("`{m}` {} m", f(*v, 3))).collect();
        let _ = writeln!(
            s,
            "Models: the best regressor — {rule}; the candidates' medians: {} — and the geometric baseline (of the family `pnp` entries, the one with the lowest median) when the run has one.",
            list.join(", ")
        );
    }
    if !table.models.iter().any(|m| m.family == PNP_FAMILY) {
        let _ = writeln!(s, "This run has no `pnp` entry.");
    }
    s.push('\n');
    if chosen.is_empty() || table.is_empty() {
        s.push_str("No model or no test frame to evaluate.\n\n");
        return Ok(Some(RoutesOutput { markdown: s, files: Vec::new() }));
    }
    let shown: Vec<&ModelPositions> = chosen.iter().map(|&i| &table.models[i]).collect();
    let errors: Vec<Vec<f64>> = shown.iter().map(|m| table.horizontal_errors(m)).collect();

    // The per-route table.
    let _ = write!(s, "| route (flight) | frames |");
    for m in &shown {
        let _ = write!(s, " `{0}` median | `{0}` p95 | `{0}` max |", m.name);
    }
    let _ = write!(s, "\n|---:|---:|");
    for _ in &shown {
        s.push_str("---:|---:|---:|");
    }
    s.push('\n');
    let row = |s: &mut String, label: &str, frames: &[usize]| {
        let _ = write!(s, "| {label} | {} |", frames.len());
        let mut left_out = Vec::new();
        for (m, e) in shown.iter().zip(&errors) {
            let st = ErrorStats::of(frames.iter().map(|&i| e[i]));
            let _ = write!(s, " {} | {} | {} |", f(st.median, 3), f(st.p95, 3), f(st.max, 3));
            if st.non_finite > 0 {
                left_out.push(format!("`{}` {}", m.name, st.non_finite));
            }
        }
        s.push('\n');
        left_out
    };
    let mut notes = Vec::new();
    for (fl, frames) in routes.iter().take(ROUTES_IN_TABLE) {
        for n in row(&mut s, &fl.to_string(), frames) {
            notes.push(format!("flight {fl}: {n}"));
        }
    }
    let all: Vec<usize> = (0..table.len()).collect();
    let pooled_notes = row(&mut s, "**all test frames**", &all);
    s.push('\n');
    if routes.len() > ROUTES_IN_TABLE {
        let _ = writeln!(s, "The table lists the first {ROUTES_IN_TABLE} of the {} routes by flight id; the last row pools every test frame.\n", routes.len());
    }
    if !pooled_notes.is_empty() {
        let _ = writeln!(
            s,
            "Frames left out (non-finite prediction): {}{}.\n",
            pooled_notes.join(", "),
            if notes.is_empty() { String::new() } else { format!(" ({})", notes.join("; ")) }
        );
    }
    // Per-route spread, and the 3-D error when z is a target.
    let per_route: Vec<String> = shown
        .iter()
        .zip(&errors)
        .map(|(m, e)| {
            let meds = ErrorStats::of(routes.values().map(|fr| ErrorStats::of(fr.iter().map(|&i| e[i])).median));
            format!("`{}` {} m (worst route {} m)", m.name, f(meds.median, 3), f(meds.max, 3))
        })
        .collect();
    let _ = writeln!(s, "Median over routes of the per-route median: {}.", per_route.join(", "));
    let spatial: Vec<String> = shown
        .iter()
        .filter_map(|m| {
            let st = ErrorStats::of(table.spatial_errors(m)?);
            Some(format!("`{}` median {} m, p95 {} m, max {} m", m.name, f(st.median, 3), f(st.p95, 3), f(st.max, 3)))
        })
        .collect();
    if !spatial.is_empty() {
        let _ = writeln!(s, "With z a target, the 3-D error √(dx² + dy² + dz²) over all test frames: {}.", spatial.join("; "));
    }
    s.push('\n');

    // Paths on the floor plan.
    let mut files = Vec::new();
    let plan = world.as_ref().map(floor_plan);
    let drawn: Vec<(&u32, &Vec<usize>)> = routes.iter().take(ROUTES_DRAWN).collect();
    let _ = writeln!(s, "### Paths on the floor plan\n");
    let _ = writeln!(
        s,
        "{} The first {} route(s) by flight id, {ROUTES_PER_FIGURE} per figure: the true path (black, a dot at its start) and each model's predicted path, frames in step order, a dot per predicted frame; a prediction outside the drawn area (the hall, or the true path, and 1 m around it) is drawn on its edge.\n",
        if plan.is_some() {
            "The warehouse is rebuilt from `run.json` (the recorded `world` section, checked again, and the run's seed): hall outline, racks (grey), markers (red) with their ids."
        } else {
            "The data came from a dataset file, which carries no warehouse: the paths are drawn without the floor plan."
        },
        drawn.len()
    );
    for (k, chunk) in drawn.chunks(ROUTES_PER_FIGURE).enumerate() {
        let panels: Vec<RoutePanel> = chunk
            .iter()
            .map(|(fl, frames)| RoutePanel {
                title: format!("flight {fl} ({} frames)", frames.len()),
                truth: frames.iter().map(|&i| table.truth_xy[i]).collect(),
                models: shown.iter().map(|m| (m.name.clone(), frames.iter().map(|&i| m.xy[i]).collect())).collect(),
            })
            .collect();
        let fig = route_figure(&format!("Held-out routes, predicted vs true path ({})", rec.name), plan.as_ref(), &panels).map_err(RouteError::Plot)?;
        let stem = format!("plots/routes_{}", k + 1);
        let _ = writeln!(s, "![routes {}]({stem}.png)\n", k + 1);
        files.push((format!("{stem}.png"), fig.png));
        files.push((format!("{stem}.svg"), fig.svg.into_bytes()));
    }

    // Error against the nearest marker's distance and the number of markers in view.
    // (figure key, title, bins — None when the column is absent —, column, axis label).
    type Vs<'a> = (&'a str, &'a str, Option<Vec<Bin>>, &'a str, &'a str);
    let vs: [Vs; 2] = [
        (
            "nearest",
            "Error vs distance to the nearest visible marker",
            table.nearest_m.as_deref().map(distance_bins),
            NEAREST_COLUMN,
            "distance to the nearest detected marker (m)",
        ),
        ("in_view", "Error vs number of markers in view", table.in_view.as_deref().map(count_bins), IN_VIEW_COLUMN, "markers in view"),
    ];
    for (key, title, bins, column, axis) in vs {
        let _ = writeln!(s, "### {title}\n");
        let Some(bins) = bins else {
            let _ = writeln!(s, "Skipped: `predictions.csv` has no `{column}` column (written by a vfmbench before it recorded the frame's markers).\n");
            continue;
        };
        let _ = write!(s, "| {column} | frames |");
        for m in &shown {
            let _ = write!(s, " `{0}` median | `{0}` p95 |", m.name);
        }
        let _ = write!(s, "\n|---:|---:|");
        for _ in &shown {
            s.push_str("---:|---:|");
        }
        s.push('\n');
        let mut series: Vec<BinnedSeries> =
            shown.iter().map(|m| BinnedSeries { model: m.name.clone(), at: Vec::new(), median: Vec::new(), p95: Vec::new() }).collect();
        for b in &bins {
            let _ = write!(s, "| {} | {} |", b.label, b.frames.len());
            for (e, ser) in errors.iter().zip(series.iter_mut()) {
                let st = ErrorStats::of(b.frames.iter().map(|&i| e[i]));
                let _ = write!(s, " {} | {} |", f(st.median, 3), f(st.p95, 3));
                if st.n >= MIN_BIN_FRAMES {
                    ser.at.push(b.at);
                    ser.median.push(st.median);
                    ser.p95.push(st.p95);
                }
            }
            s.push('\n');
        }
        let fig = error_vs_figure(&format!("{title} ({})", rec.name), axis, &series, key == "in_view").map_err(RouteError::Plot)?;
        let stem = format!("plots/routes_error_vs_{key}");
        let _ = writeln!(s, "\nPer bin: median (line) and p95 (triangles) of the position error; bins with fewer than {MIN_BIN_FRAMES} frames are not drawn.\n\n![{title}]({stem}.png)\n");
        files.push((format!("{stem}.png"), fig.png));
        files.push((format!("{stem}.svg"), fig.svg.into_bytes()));
    }
    Ok(Some(RoutesOutput { markdown: s, files }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn models() -> Vec<(String, String)> {
        [("reg_a", "knn"), ("reg_b", "random_forest"), ("pnp", "pnp")].iter().map(|(n, f)| (n.to_string(), f.to_string())).collect()
    }

    /// Two routes. Flight 7 (file order = step order): `reg_a` errors 0, 1, 2,
    /// 3, 10 along x. Flight 2 (steps 3, 1, 2, 0 in the file): `reg_a` errors
    /// 5 (dx 3, dy 4), 1, 2, 3. `reg_b` is 1 m further off in x everywhere;
    /// `pnp` is exact. The per-frame columns sit between the targets and the
    /// models are out of order: columns are found by name.
    const TABLE: &str = "\
row,flight,step,markers_in_view,x_true,x_reg_b,x_pnp,x_reg_a,y_true,y_reg_a,y_reg_b,y_pnp,nearest_marker_m
0,7,0,1,1,2,1,1,1,1,1,1,0.2
1,7,1,1,1,3,1,2,1,1,1,1,0.7
2,7,2,2,1,4,1,3,1,1,1,1,1.2
3,7,3,2,1,5,1,4,1,1,1,1,1.3
4,7,4,9,1,12,1,11,1,1,1,1,NaN
5,2,3,1,0,4,0,3,0,4,4,0,2.0
6,2,1,1,0,2,0,1,0,0,0,0,0.1
7,2,2,3,0,3,0,2,0,0,0,0,0.3
8,2,0,1,0,4,0,3,0,0,0,0,0.4
";

    fn table() -> RouteTable {
        RouteTable::parse(TABLE, "p.csv", &models()).unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn per_route_statistics_match_the_hand_computed_ones() {
        let t = table();
        let routes = t.routes();
        assert_eq!(routes.keys().copied().collect::<Vec<_>>(), [2, 7], "routes by flight id");
        assert_eq!(routes[&2], [8, 6, 7, 5], "frames in step order");
        let e = t.horizontal_errors(&t.models[0]);
        assert_eq!(t.models[0].name, "reg_a", "models in experiment order, whatever the columns' order");
        let st = |fl: u32| ErrorStats::of(routes[&fl].iter().map(|&i| e[i]));
        // Flight 7: sorted 0, 1, 2, 3, 10 → median 2; p95 at rank 3.8 = 3 + 0.8·7; max 10.
        let s7 = st(7);
        assert!(close(s7.median, 2.0) && close(s7.p95, 8.6) && close(s7.max, 10.0) && s7.n == 5 && s7.non_finite == 0, "{s7:?}");
        // Flight 2: sorted 1, 2, 3, 5 → median 2.5; p95 at rank 2.85 = 3 + 0.85·2; max 5 (the 3-4-5 frame).
        let s2 = st(2);
        assert!(close(s2.median, 2.5) && close(s2.p95, 4.7) && close(s2.max, 5.0), "{s2:?}");
        // All nine frames: 0 1 1 2 2 3 3 5 10 → median 2, p95 at rank 7.6 = 5 + 0.6·5.
        let all = ErrorStats::of(e.iter().copied());
        assert!(close(all.median, 2.0) && close(all.p95, 8.0) && close(all.max, 10.0), "{all:?}");
        assert!(t.truth_z.is_none() && t.spatial_errors(&t.models[0]).is_none(), "no z target: no 3-D error");
        // Non-finite errors are counted, not used.
        let s = ErrorStats::of([1.0, f64::NAN, 3.0, f64::INFINITY]);
        assert!(s.n == 2 && s.non_finite == 2 && close(s.median, 2.0) && close(s.max, 3.0), "{s:?}");
        let none = ErrorStats::of([]);
        assert!(none.n == 0 && none.median.is_nan() && none.max.is_nan());
        assert!(close(quantile(&[4.0], 0.95), 4.0));
    }

    #[test]
    fn the_best_regressor_has_the_lowest_median_and_is_never_pnp() {
        let t = table();
        let (chosen, medians) = chosen_models(&t);
        // reg_b's errors are reg_a's + 1 m in x (except the 3-4-5 frame): its median is higher.
        let names: Vec<&str> = chosen.iter().map(|&i| t.models[i].name.as_str()).collect();
        assert_eq!(names, ["reg_a", "pnp"], "pnp (exact here) is shown beside the best regressor, never chosen as it");
        assert_eq!(medians.iter().map(|m| m.0.as_str()).collect::<Vec<_>>(), ["reg_a", "reg_b"], "the candidates, in experiment order");
        assert!(close(medians[0].1, 2.0) && close(medians[1].1, 3.0), "{medians:?}");
        // A tie goes to the first in the experiment's order; a model with no finite error is no candidate.
        let mut tie = t.clone();
        tie.models[0].xy = tie.models[1].xy.clone();
        let (chosen, _) = chosen_models(&tie);
        assert_eq!(tie.models[chosen[0]].name, "reg_a");
        tie.models.swap(0, 1);
        assert_eq!(tie.models[chosen_models(&tie).0[0]].name, "reg_b", "the first of equals, whichever it is");
        let mut nan = t.clone();
        nan.models[0].xy.iter_mut().for_each(|p| p[0] = f64::NAN);
        assert_eq!(nan.models[chosen_models(&nan).0[0]].name, "reg_b");
        // Without a pnp entry only the best regressor is shown; with no regressor only pnp.
        let only: Vec<(String, String)> = models().into_iter().take(2).collect();
        let t2 = RouteTable::parse(TABLE, "p.csv", &only).unwrap();
        assert_eq!(chosen_models(&t2).0, [0]);
        let t3 = RouteTable::parse(TABLE, "p.csv", &models()[2..]).unwrap();
        assert_eq!(chosen_models(&t3).0, [0]);
    }

    #[test]
    fn columns_are_read_by_name_and_the_per_frame_ones_are_optional() {
        let t = table();
        assert_eq!(t.in_view.as_deref(), Some(&[1, 1, 2, 2, 9, 1, 1, 3, 1][..]));
        assert!(t.nearest_m.as_ref().is_some_and(|d| d[4].is_nan() && d[0] == 0.2));
        // An older file without the two per-frame columns.
        let old: String = TABLE
            .lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                [&f[..3], &f[4..12]].concat().join(",") + "\n"
            })
            .collect();
        let t2 = RouteTable::parse(&old, "p.csv", &models()).unwrap();
        assert!(t2.in_view.is_none() && t2.nearest_m.is_none());
        assert_eq!((t2.truth_xy.clone(), t2.models.clone()), (t.truth_xy.clone(), t.models.clone()));
        // Bins: 0.5 m wide; the NaN distance is left out; counts of 6 or more share one bin.
        let d = distance_bins(t.nearest_m.as_deref().unwrap());
        assert_eq!(
            d.iter().map(|b| (b.label.as_str(), b.frames.clone())).collect::<Vec<_>>(),
            [("0.0–0.5", vec![0, 6, 7, 8]), ("0.5–1.0", vec![1]), ("1.0–1.5", vec![2, 3]), ("2.0–2.5", vec![5])]
        );
        let c = count_bins(t.in_view.as_deref().unwrap());
        assert_eq!(c.iter().map(|b| b.label.as_str()).collect::<Vec<_>>(), ["1", "2", "3", "≥ 6"]);
        assert_eq!(distance_bins(&[100.0, 0.0])[1].label, "100.0–105.0", "wide distances get wider bins (≤ 21)");
    }

    #[test]
    fn malformed_tables_name_the_file_line_and_column() {
        for (body, want) in [
            ("", "p.csv:1: empty file"),
            ("row,flight,step,x_true,x_true\n", "p.csv:1: column `x_true` appears twice"),
            ("row,flight,step,x_true,y_true\n", "p.csv:1: no column `x_reg_a`"),
            ("row,step,x_true,y_true\n", "p.csv:1: no column `flight`"),
        ] {
            let e = RouteTable::parse(body, "p.csv", &models()).unwrap_err().to_string();
            assert!(e.contains(want), "{body:?}: {e}");
        }
        let cut: String = TABLE.lines().take(3).collect::<Vec<_>>().join("\n") + "\n1,7\n";
        assert!(RouteTable::parse(&cut, "p.csv", &models()).unwrap_err().to_string().contains("p.csv:4: expected 13 fields, found 2"));
        let bad = TABLE.replace("4,7,4,9,1,12", "4,7,4,-9,1,12");
        let e = RouteTable::parse(&bad, "p.csv", &models()).unwrap_err().to_string();
        assert!(e.contains("p.csv:6: column `markers_in_view`: `-9` is not an integer"), "{e}");
        let bad = TABLE.replace("5,2,3,1,0,4", "5,2,3,1,zero,4");
        assert!(RouteTable::parse(&bad, "p.csv", &models()).unwrap_err().to_string().contains("p.csv:7: column `x_true`: `zero` is not a number"));
    }

    fn experiment(yaml: &str) -> crate::config::Experiment {
        crate::config::parse(yaml, Path::new("t.yaml")).unwrap()
    }

    #[test]
    fn the_world_rebuilt_from_a_record_is_the_simulated_one() {
        let yaml = "name: w\nseed: 77\nworld: {island_faces: x, rack_width_m: 1.4, marker_side_m: 0.25, boxes: 120}\n";
        let exp = experiment(yaml);
        let sim = exp.sim().unwrap();
        // What the simulation builds (generate::simulate) and what a run records (eval::runner).
        let simulated = Warehouse::build(&sim.world, &mut SeedTree::new(exp.seed).stream("sim/world")).unwrap();
        let config = serde_json::to_value(&exp).unwrap();
        // Through the JSON text, as `run.json` stores it.
        let config: serde_json::Value = serde_json::from_str(&serde_json::to_string_pretty(&config).unwrap()).unwrap();
        let rebuilt = world_from_record(&config, exp.seed, "run.json").unwrap().unwrap();
        assert_eq!(rebuilt, simulated, "racks, markers (corners, ids) and the seeded boxes");
        assert!((rebuilt.markers[3].corners[0] - simulated.markers[3].corners[0]).norm() == 0.0);
        let plan = floor_plan(&rebuilt);
        assert_eq!(plan.markers.len(), 27);
        assert_eq!(plan.markers[21].1, [simulated.markers[21].center.x, simulated.markers[21].center.y]);
        // Another seed moves the boxes, not the layout.
        let other = world_from_record(&config, 78, "run.json").unwrap().unwrap();
        assert!(other.markers == simulated.markers && other.boxes != simulated.boxes);
        // A dataset source has no world.
        let data = serde_json::to_value(experiment("name: d\ndataset: d.csv\nfeatures: {markers: 1}\ntargets: [x]\n")).unwrap();
        assert!(world_from_record(&data, 1, "run.json").unwrap().is_none());
    }

    #[test]
    fn a_doctored_world_section_is_refused_with_the_checkers_reason() {
        let mut config = serde_json::to_value(experiment("name: w\n")).unwrap();
        let world = config.pointer_mut("/source/simulate/world").unwrap();
        world["rack_width_m"] = serde_json::json!(-1.0);
        let e = world_from_record(&config, 1, "results/w/run.json").unwrap_err().to_string();
        assert!(
            e.contains("results/w/run.json: config.source.simulate.world cannot be rebuilt") && e.contains("world.rack_width_m") && e.contains("-1"),
            "{e}"
        );
        let world = config.pointer_mut("/source/simulate/world").unwrap();
        world["rack_width_m"] = serde_json::json!(1.5);
        world["extra"] = serde_json::json!(1);
        let e = world_from_record(&config, 1, "run.json").unwrap_err().to_string();
        assert!(e.contains("extra"), "unknown keys are refused as in an experiment file: {e}");
        let world = config.pointer_mut("/source/simulate/world").unwrap();
        world.as_object_mut().unwrap().remove("extra");
        world["hall_m"] = serde_json::json!([4.0, 15.0, 5.0]);
        let e = world_from_record(&config, 1, "run.json").unwrap_err().to_string();
        assert!(e.contains("south wall"), "a layout that does not fit: {e}");
    }
}
