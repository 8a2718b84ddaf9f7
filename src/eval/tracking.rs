//! Tracking along the held-out routes (issue 13 §2): fixes-only, IMU-only
//! dead reckoning and fused (ESKF) tracking, for each fix source, scored
//! against the simulated truth.
//!
//! # What is run
//!
//! 1. The experiment's dataset (handed in: `generate` sits above `eval`) and
//!    its usual run (`eval::run`: the by-flight
//!    split, every model fitted and cross-validated) — that gives the best
//!    regressor's held-out predictions and its CV metrics.
//! 2. The routes: each test flight again (`sim::flight`, stream
//!    `sim/flight/{i}`, the frames the dataset was drawn from), its time base
//!    (`sim::timing`) and IMU (`sim::imu`, stream `sim/imu/{i}`). A route's
//!    frames are its steps from its first dataset row to its last (every frame
//!    in between that saw a marker is a dataset row: the dataset takes a
//!    prefix of each flight's marker frames).
//! 3. The fixes, at the route's dataset rows:
//!    - `pnp`: `pose::estimate_level` on the row's detections, covariance
//!      diagonal from an error model fitted on the *training* rows only
//!      ([`PnpErrorModel`]): 1σ of channel c = s · k_{m,c} · d^{p_c}, d the
//!      distance from the fix to the nearest detected marker (at least
//!      [`PNP_MIN_DISTANCE_M`]), p = 2 for x, y, z (a single marker's depth
//!      error grows as d²/(f·L)) and 1 for yaw, m one marker or several;
//!      k = 1.4826 × the median of |error| / d^p per class and channel
//!      (robust to the ambiguity flips), then one scale s fitted so that the
//!      training rows' mean NEES is 4 (its dimension). The constant
//!      covariance it replaced (1.4826 × median |error| per channel) is
//!      `tracking.pnp_covariance: constant`, and its training NEES is
//!      reported either way;
//!    - the best regressor — of the non-`pnp` entries, the one with the lowest
//!      CV horizontal RMSE √(RMSE_x² + RMSE_y²), fold RMSEs pooled as the
//!      root mean square — its held-out predictions, covariance diagonal from
//!      the same CV residuals (σ² = mean over folds of RMSE², per target; yaw
//!      from the circular MAE, σ = MAE·√(π/2)).
//! 4. The filter's start biases: each flight's static alignment
//!    (`sim::imu::static_alignment`, `tracking.alignment_s` seconds at rest
//!    before take-off, stream `sim/imu/{i}/align`; 0: none) gives the
//!    gyro bias and the accelerometer's z bias with their 1σ (plus the bias
//!    walk up to the route's start); the horizontal accelerometer biases keep
//!    the datasheet's turn-on spread.
//! 5. Per source, from its first fix on the route that the next fix (within
//!    1 s) agrees with (3√2 σ in position and heading, plus what the time base
//!    allows in between): `fixes` (the latest fix held), `imu` (the ESKF
//!    started at that fix, no further fixes) and
//!    `fused` (every fix, gated at the χ²(4) quantile of
//!    `tracking.gate_probability`).
//!
//! # What is scored
//!
//! Per frame: the horizontal position error √(dx² + dy²) (as `report::routes`),
//! the absolute error per axis (pooled into the mean absolute error per axis,
//! the quantity of Table 6's "minimum error in x or y"),
//! the absolute yaw error (degrees, wrapped), and NEES — for `imu` and `fused`
//! the pose NEES (position and attitude, 6 degrees of freedom; consistent ≈ 6),
//! for `fixes` the fix's own NEES against its stated covariance at the frames
//! that have one (x, y, z, yaw: 4 degrees of freedom; consistent ≈ 4).
//! Statistics as `report::routes::ErrorStats` (median, p95, max).
//!
//! Gaps: for each `tracking.gaps_s` value g, the fixes of windows of g seconds
//! are withheld — one window every g + [`GAP_RECOVERY_S`] seconds from
//! [`GAP_RECOVERY_S`] after the source's first fix — and the error is taken at
//! the last frame of each window (g seconds, to within one frame, since the
//! last fix) for `fixes` and `fused`. Beside that, every frame's error is
//! binned by the time since the last fix it had ([`SINCE_FIX_BINS_S`]).
//!
//! Owns: the route assembly and the scores. Must not: write files or draw
//! (`report::tracking` does).

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::config::{Experiment, Target};
use crate::dataset::Dataset;
use crate::eval::metrics::quantile;
use crate::models::registry::PNP;
use crate::pose::{estimate_level, MarkerMap};
use crate::rng::SeedTree;
use crate::sim::flight::simulate_flight;
use crate::sim::imu::{gravity, simulate_imu, static_alignment, Alignment};
use crate::sim::timing::Trajectory;
use crate::sim::{Camera, SimError, Warehouse};
use crate::track::{
    chi2_4_quantile, diag_cov, hold_fixes, initial_state, run_route, wrap_pi, Fix, FixSource, PnpCovariance, ProcessNoise, RouteCounts, RouteInput,
    TrackingConfig,
};

use super::record::DatasetInfo;
use super::runner::{run, EvalError, RunOutput};

/// Seconds of fixes between two withheld windows (the filter re-converges).
pub const GAP_RECOVERY_S: f64 = 3.0;
/// Upper edges of the time-since-last-fix bins (s); the last bin is open.
pub const SINCE_FIX_BINS_S: [f64; 5] = [0.25, 0.5, 1.0, 2.0, 5.0];
/// Methods, in table order.
pub const METHODS: [&str; 3] = ["fixes", "imu", "fused"];
/// Powers of the distance in the PnP error model (x, y, z, yaw).
pub const PNP_DISTANCE_POWER: [f64; 4] = [2.0, 2.0, 2.0, 1.0];
/// The smallest distance the PnP error model uses (m).
pub const PNP_MIN_DISTANCE_M: f64 = 0.25;
/// Fewest training rows for a marker-count class to get its own factors
/// (fewer: the class uses the factors of all rows).
pub const PNP_MIN_CLASS_ROWS: usize = 20;

/// The PnP fixes' error model, fitted on the training rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpErrorModel {
    /// k per class (one marker, several) and channel (m / m^p, rad / m).
    pub k: [[f64; 4]; 2],
    /// The common scale s.
    pub scale: f64,
    /// Training rows per class.
    pub rows: [usize; 2],
    /// The constant 1σ (x, y, z m, yaw rad) the model replaces.
    pub constant_sigma: [f64; 4],
    /// The training rows' NEES (mean, median, p95) under the constant
    /// covariance and under this model.
    pub train_nees_constant: (f64, f64, f64),
    pub train_nees: (f64, f64, f64),
}

impl PnpErrorModel {
    /// 1σ (m, m, m, rad) of a fix from `markers` markers at distance `d` m.
    pub fn sigma(&self, markers: usize, d: f64) -> [f64; 4] {
        let class = usize::from(markers >= 2);
        let d = if d.is_finite() { d.max(PNP_MIN_DISTANCE_M) } else { PNP_MIN_DISTANCE_M };
        let mut out = [0.0; 4];
        for (c, o) in out.iter_mut().enumerate() {
            *o = (self.scale * self.k[class][c] * d.powf(PNP_DISTANCE_POWER[c])).max(1e-6);
        }
        out
    }
}

/// One PnP fix: (x, y, z, yaw°), markers used, distance to the nearest detected marker (m).
type PnpFix = ([f64; 4], usize, f64);

/// Why a tracking run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    #[error("the experiment has no `tracking:` section; add one (see experiments/tracking.yaml)")]
    NoSection,
    #[error(transparent)]
    Eval(#[from] Box<EvalError>),
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    #[error("the marker map: {0}")]
    Map(String),
    #[error("the dataset has no detections (observations); a tracking run needs a simulated source")]
    NoObservations,
    #[error("fix source `best`: no regressor has cross-validated metrics for x, y, z and yaw (protocol.cv_folds must be >= 2)")]
    NoBest,
    #[error("fix source `pnp`: no training row gave a PnP pose, so its covariance cannot be estimated")]
    NoPnpCovariance,
}

/// Median, p95, max of some values (finite ones), and their count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub n: usize,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl Stats {
    pub fn of(v: impl IntoIterator<Item = f64>) -> Stats {
        let mut v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        Stats { n: v.len(), median: quantile(&v, 0.5), p95: quantile(&v, 0.95), max: v.last().copied().unwrap_or(f64::NAN) }
    }
}

/// One summary row: a fix source × method.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub fix_source: String,
    pub method: &'static str,
    pub error_m: Stats,
    pub yaw_median_deg: f64,
    pub mean_nees: f64,
    /// Median and p95 of the same NEES values.
    pub nees_median: f64,
    pub nees_p95: f64,
    /// Mean absolute error per axis (x, y, z), metres.
    pub mae_xyz_m: [f64; 3],
    /// Fixes applied and rejected by the gate (fused), or available (fixes).
    pub applied: usize,
    pub rejected: usize,
}

/// The error at the end of withheld windows of one length.
#[derive(Debug, Clone, PartialEq)]
pub struct GapRow {
    pub fix_source: String,
    pub method: &'static str,
    pub gap_s: f64,
    pub error_m: Stats,
}

/// Errors binned by the time since the last fix (natural gaps).
#[derive(Debug, Clone, PartialEq)]
pub struct SinceFixRow {
    pub fix_source: String,
    pub method: &'static str,
    /// `[lo, hi)` seconds; `hi` infinite for the last bin.
    pub lo_s: f64,
    pub hi_s: f64,
    pub error_m: Stats,
}

/// One fix source's paths on a route: its name, its fixes (frames that have
/// one) and the fused track, in the floor plan.
pub type SourcePaths = (String, Vec<[f64; 2]>, Vec<[f64; 2]>);

/// A fix source: its name and its fix per dataset row with that fix's 1σ (m, m, m, rad).
type SourceDef = (String, BTreeMap<usize, ([f64; 4], [f64; 4])>);

/// One route's paths for the plots.
#[derive(Debug, Clone, PartialEq)]
pub struct RoutePaths {
    pub flight: u32,
    pub truth: Vec<[f64; 2]>,
    /// Per fix source: the fixes (frames that have one) and the fused path.
    pub by_source: Vec<SourcePaths>,
}

/// Everything a tracking run produced.
pub struct TrackingRun {
    pub run: RunOutput,
    pub best: Option<(String, [f64; 4])>,
    pub pnp_model: Option<PnpErrorModel>,
    /// The hall the routes were flown in (x, y, z), metres.
    pub hall_m: [f64; 3],
    /// Seconds of static alignment before each flight.
    pub alignment_s: f64,
    pub routes: usize,
    pub frames: usize,
    pub route_seconds: f64,
    pub summary: Vec<SummaryRow>,
    pub gaps: Vec<GapRow>,
    pub since_fix: Vec<SinceFixRow>,
    pub paths: Vec<RoutePaths>,
    pub gate: f64,
    /// Wall seconds: dataset, models (eval::run), tracking (routes, fixes, filters).
    pub dataset_s: f64,
    pub models_s: f64,
    pub tracking_s: f64,
}

/// One fix source on one route: fixes per frame.
struct SourceFixes {
    name: String,
    fixes: Vec<Option<Fix>>,
}

/// The per-frame scores of one method on one route.
#[derive(Default)]
struct Scored {
    err: Vec<f64>,
    yaw_deg: Vec<f64>,
    nees: Vec<f64>,
    since_fix: Vec<f64>,
    /// |error| per axis.
    abs_xyz: Vec<[f64; 3]>,
}

/// Run the tracking experiment `exp` (which must have a `tracking:` section)
/// on its simulated dataset `data` (`generate::source::experiment_dataset`,
/// which took `dataset_s` seconds).
pub fn track(exp: &Experiment, data: &Dataset, info: DatasetInfo, dataset_s: f64, on_stage: &dyn Fn(&str)) -> Result<TrackingRun, TrackError> {
    let tc = exp.tracking.as_ref().ok_or(TrackError::NoSection)?;
    let sim = exp.sim().ok_or(TrackError::NoObservations)?;
    let obs = data.observations.as_deref().filter(|o| o.len() == data.len()).ok_or(TrackError::NoObservations)?;
    on_stage("fitting and cross-validating the models");
    let t1 = Instant::now();
    let run_out = run(exp, data, info, &|_| {}).map_err(Box::new)?;
    let models_s = t1.elapsed().as_secs_f64();

    on_stage("tracking the held-out routes");
    let t2 = Instant::now();
    let seeds = SeedTree::new(exp.seed);
    let world = Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).map_err(SimError::Layout)?;
    let map = MarkerMap::from_world(&world).map_err(|e| TrackError::Map(e.to_string()))?;
    let camera = Camera::new(&sim.camera);
    let test_rows = &run_out.predictions.rows;
    let test_set: BTreeSet<usize> = test_rows.iter().copied().collect();
    let train_rows: Vec<usize> = (0..data.len()).filter(|r| !test_set.contains(r)).collect();
    let pnp_fix = |r: usize| -> Option<PnpFix> {
        let p = estimate_level(&obs[r], &map, &camera, Some(tc.pnp_max_tilt_deg))?;
        let d = obs[r]
            .iter()
            .filter_map(|det| map.get(det.id))
            .map(|m| ((p.x_m - m.origin.x).powi(2) + (p.y_m - m.origin.y).powi(2) + (p.z_m - m.origin.z).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        Some(([p.x_m, p.y_m, p.z_m, p.yaw_deg], p.markers_used, d))
    };

    // Fix sources and their covariances.
    let mut sources: Vec<SourceDef> = Vec::new();
    let mut best_out = None;
    let pnp_sigma = |model: &PnpErrorModel, markers: usize, d: f64| match tc.pnp_covariance {
        PnpCovariance::Distance => model.sigma(markers, d),
        PnpCovariance::Constant => model.constant_sigma,
    };
    let mut pnp_model = None;
    for src in &tc.fix_sources {
        match src {
            FixSource::Pnp => {
                let model = pnp_model_from(data, &train_rows, &pnp_fix).ok_or(TrackError::NoPnpCovariance)?;
                let fixes: BTreeMap<usize, ([f64; 4], [f64; 4])> =
                    test_rows.par_iter().filter_map(|&r| pnp_fix(r).map(|(f, m, d)| (r, (f, pnp_sigma(&model, m, d))))).collect();
                pnp_model = Some(model);
                sources.push(("pnp".to_string(), fixes));
            }
            FixSource::Best => {
                let (name, sigma) = best_regressor(&run_out).ok_or(TrackError::NoBest)?;
                let preds = predictions_of(&run_out, &name).ok_or(TrackError::NoBest)?;
                let fixes = test_rows.iter().enumerate().map(|(i, &r)| (r, ([preds[0][i], preds[1][i], preds[2][i], preds[3][i]], sigma))).collect();
                best_out = Some((name.clone(), sigma));
                sources.push((name, fixes));
            }
        }
    }

    // The routes: test flights, their rows by step.
    let mut rows_of: BTreeMap<u32, BTreeMap<u32, usize>> = BTreeMap::new();
    for &r in test_rows {
        rows_of.entry(data.flight[r]).or_default().insert(data.step[r], r);
    }
    let gate = chi2_4_quantile(tc.gate_probability);
    let noise = tc.imu.noise();
    let pn = ProcessNoise { accel_noise: noise.accel_noise, gyro_noise: noise.gyro_noise, accel_walk: noise.accel_walk, gyro_walk: noise.gyro_walk };
    let g = gravity(tc.imu.gravity_m_s2);
    let flights_cfg = &sim.flights;
    let routes: Vec<(u32, &BTreeMap<u32, usize>)> = rows_of.iter().map(|(f, m)| (*f, m)).collect();
    let per_route: Vec<Result<RouteResult, SimError>> = routes
        .par_iter()
        .map(|&(flight, rows)| {
            let fl = simulate_flight(&world, flights_cfg, &mut seeds.stream(&format!("sim/flight/{flight}")), flight as usize)?;
            let (Some((&first, _)), Some((&last, _))) = (rows.first_key_value(), rows.last_key_value()) else { return Ok(RouteResult::default()) };
            let frames = &fl.frames[..=(last as usize).min(fl.frames.len() - 1)];
            let Some(tr) = Trajectory::new(frames, &tc.timing, flights_cfg.step_m, flights_cfg.yaw_step_deg) else { return Ok(RouteResult::default()) };
            let imu = simulate_imu(&tr, &tc.imu, &mut seeds.stream(&format!("sim/imu/{flight}")));
            let align = static_alignment(&imu, &tc.imu.noise(), tc.alignment_s, &mut seeds.stream(&format!("sim/imu/{flight}/align")));
            let steps: Vec<u32> = (first..=last).collect();
            let frame_t: Vec<f64> = steps.iter().map(|&s| tr.time_of(s as usize)).collect();
            let truth: Vec<_> = frame_t.iter().map(|&t| tr.state(t)).collect();
            let src_fixes: Vec<SourceFixes> = sources
                .iter()
                .map(|(name, fx)| SourceFixes {
                    name: name.clone(),
                    fixes: steps
                        .iter()
                        .map(|s| {
                            rows.get(s).and_then(|r| fx.get(r)).map(|(f, sigma)| Fix {
                                position: Vector3::new(f[0], f[1], f[2]),
                                yaw_rad: f[3].to_radians(),
                                cov: diag_cov(*sigma),
                            })
                        })
                        .collect(),
                })
                .collect();
            let ctx = RouteCtx { frame_t: &frame_t, truth: &truth, imu: &imu.samples, noise: pn, g, gate, tc, align };
            Ok(score_route(flight, &ctx, &src_fixes))
        })
        .collect();
    let mut results = Vec::with_capacity(per_route.len());
    for r in per_route {
        results.push(r?);
    }
    let tracking_s = t2.elapsed().as_secs_f64();

    // Pool.
    let names: Vec<String> = sources.iter().map(|s| s.0.clone()).collect();
    let mut summary = Vec::new();
    let mut gaps = Vec::new();
    let mut since_fix = Vec::new();
    for (si, name) in names.iter().enumerate() {
        for (mi, method) in METHODS.iter().enumerate() {
            let all = |f: &dyn Fn(&Scored) -> &Vec<f64>| -> Vec<f64> {
                results.iter().filter_map(|r| r.scores.get(si)).flat_map(|s| f(&s[mi]).iter().copied()).collect()
            };
            let err = all(&|s| &s.err);
            let nees = all(&|s| &s.nees);
            let finite_nees: Vec<f64> = nees.iter().copied().filter(|v| v.is_finite()).collect();
            let nees_stats = Stats::of(finite_nees.iter().copied());
            let mut mae_xyz_m = [f64::NAN; 3];
            for (a, m) in mae_xyz_m.iter_mut().enumerate() {
                let v: Vec<f64> =
                    results.iter().filter_map(|r| r.scores.get(si)).flat_map(|s| s[mi].abs_xyz.iter().map(move |e| e[a])).filter(|v| v.is_finite()).collect();
                if !v.is_empty() {
                    *m = v.iter().sum::<f64>() / v.len() as f64;
                }
            }
            let counts = results.iter().filter_map(|r| r.counts.get(si)).fold(RouteCounts::default(), |a, c| RouteCounts {
                applied: a.applied + c.applied,
                rejected: a.rejected + c.rejected,
                singular: a.singular + c.singular,
                resets: a.resets + c.resets,
            });
            let (applied, rejected) = match *method {
                "fused" => (counts.applied, counts.rejected),
                "fixes" => (all(&|s| &s.nees).iter().filter(|v| v.is_finite()).count(), 0),
                _ => (0, 0),
            };
            summary.push(SummaryRow {
                fix_source: name.clone(),
                method,
                error_m: Stats::of(err.iter().copied()),
                yaw_median_deg: Stats::of(all(&|s| &s.yaw_deg)).median,
                mean_nees: if finite_nees.is_empty() { f64::NAN } else { finite_nees.iter().sum::<f64>() / finite_nees.len() as f64 },
                nees_median: nees_stats.median,
                nees_p95: nees_stats.p95,
                mae_xyz_m,
                applied,
                rejected,
            });
            if *method != "imu" {
                let since = all(&|s| &s.since_fix);
                let mut lo = 0.0;
                for hi in SINCE_FIX_BINS_S.iter().copied().chain([f64::INFINITY]) {
                    let e = err.iter().zip(&since).filter(|(_, &t)| t >= lo - 1e-9 && t < hi - 1e-9).map(|(e, _)| *e);
                    since_fix.push(SinceFixRow { fix_source: name.clone(), method, lo_s: lo, hi_s: hi, error_m: Stats::of(e) });
                    lo = hi;
                }
                for (gi, &gap) in tc.gaps_s.iter().enumerate() {
                    let e: Vec<f64> = results
                        .iter()
                        .filter_map(|r| r.gap_errors.get(si))
                        .flat_map(|gs| gs[gi][if *method == "fixes" { 0 } else { 1 }].iter().copied())
                        .collect();
                    gaps.push(GapRow { fix_source: name.clone(), method, gap_s: gap, error_m: Stats::of(e) });
                }
            }
        }
    }
    let frames = results.iter().map(|r| r.frames).sum();
    let route_seconds = results.iter().map(|r| r.seconds).sum();
    let mut paths: Vec<RoutePaths> = results.iter().filter_map(|r| r.paths.clone()).collect();
    paths.sort_by_key(|p| p.flight);
    Ok(TrackingRun {
        routes: results.iter().filter(|r| r.frames > 0).count(),
        run: run_out,
        best: best_out,
        pnp_model,
        hall_m: sim.world.hall_m,
        alignment_s: tc.alignment_s,
        frames,
        route_seconds,
        summary,
        gaps,
        since_fix,
        paths,
        gate,
        dataset_s,
        models_s,
        tracking_s,
    })
}

/// (mean, median, p95) of some values.
fn nees_summary(v: &[f64]) -> (f64, f64, f64) {
    let st = Stats::of(v.iter().copied());
    let mean = if st.n == 0 { f64::NAN } else { v.iter().filter(|x| x.is_finite()).sum::<f64>() / st.n as f64 };
    (mean, st.median, st.p95)
}

/// 1.4826 × the median of some absolute values (at least 1e-9).
fn robust_sigma(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    (1.4826 * quantile(&v, 0.5)).max(1e-9)
}

/// The PnP error model fitted on (at most 4000 of) the training `rows`.
fn pnp_model_from(data: &Dataset, rows: &[usize], pnp_fix: &(dyn Fn(usize) -> Option<PnpFix> + Sync)) -> Option<PnpErrorModel> {
    let stride = rows.len().div_ceil(4000).max(1);
    let picked: Vec<usize> = rows.iter().copied().step_by(stride).collect();
    // (error per channel, class, distance).
    let errs: Vec<([f64; 4], usize, f64)> = picked
        .par_iter()
        .filter_map(|&r| {
            let (f, markers, d) = pnp_fix(r)?;
            let t = [data.targets[0][r], data.targets[1][r], data.targets[2][r], data.targets[3][r]];
            let e = [f[0] - t[0], f[1] - t[1], f[2] - t[2], wrap_pi((f[3] - t[3]).to_radians())];
            let d = if d.is_finite() { d.max(PNP_MIN_DISTANCE_M) } else { PNP_MIN_DISTANCE_M };
            e.iter().all(|v| v.is_finite()).then_some((e, usize::from(markers >= 2), d))
        })
        .collect();
    if errs.is_empty() {
        return None;
    }
    let mut constant_sigma = [0.0; 4];
    for (c, o) in constant_sigma.iter_mut().enumerate() {
        *o = robust_sigma(errs.iter().map(|e| e.0[c].abs()).collect()).max(1e-6);
    }
    let rows_of = [errs.iter().filter(|e| e.1 == 0).count(), errs.iter().filter(|e| e.1 == 1).count()];
    let mut k = [[0.0; 4]; 2];
    for (class, kc) in k.iter_mut().enumerate() {
        let own = rows_of[class] >= PNP_MIN_CLASS_ROWS;
        for (c, kv) in kc.iter_mut().enumerate() {
            *kv = robust_sigma(errs.iter().filter(|e| !own || e.1 == class).map(|e| e.0[c].abs() / e.2.powf(PNP_DISTANCE_POWER[c])).collect());
        }
    }
    let nees_with = |sigma: &dyn Fn(usize, f64) -> [f64; 4]| -> Vec<f64> {
        errs.iter()
            .map(|(e, class, d)| {
                let s = sigma(*class, *d);
                (0..4).map(|c| (e[c] / s[c]).powi(2)).sum::<f64>()
            })
            .collect()
    };
    let unscaled = PnpErrorModel { k, scale: 1.0, rows: rows_of, constant_sigma, train_nees_constant: (0.0, 0.0, 0.0), train_nees: (0.0, 0.0, 0.0) };
    let raw = nees_with(&|class, d| unscaled.sigma(if class == 1 { 2 } else { 1 }, d));
    let mean_raw = nees_summary(&raw).0;
    let scale = if mean_raw.is_finite() && mean_raw > 0.0 { (mean_raw / 4.0).sqrt() } else { 1.0 };
    let model = PnpErrorModel { scale, ..unscaled };
    let train_nees = nees_summary(&nees_with(&|class, d| model.sigma(if class == 1 { 2 } else { 1 }, d)));
    let train_nees_constant = nees_summary(&nees_with(&|_, _| constant_sigma));
    Some(PnpErrorModel { train_nees, train_nees_constant, ..model })
}

/// The non-pnp entry with the lowest CV horizontal RMSE, and its 1σ per target (m, m, m, rad).
pub fn best_regressor(run: &RunOutput) -> Option<(String, [f64; 4])> {
    let results = &run.record.results;
    let mut names: Vec<&str> = Vec::new();
    for r in results.iter().filter(|r| r.family != PNP) {
        if !names.contains(&r.model.as_str()) {
            names.push(&r.model);
        }
    }
    let sigma_of = |name: &str| -> Option<[f64; 4]> {
        let mut out = [0.0; 4];
        for (k, t) in Target::ALL.iter().enumerate() {
            let r = results.iter().find(|r| r.model == name && r.target == t.name())?;
            if r.cv.is_empty() {
                return None;
            }
            let n = r.cv.len() as f64;
            out[k] = if t.is_angle() {
                let mae = r.cv.iter().map(|f| f.metrics.circular_mae.unwrap_or(f.metrics.mae)).sum::<f64>() / n;
                (mae * (std::f64::consts::PI / 2.0).sqrt()).to_radians()
            } else {
                (r.cv.iter().map(|f| f.metrics.rmse * f.metrics.rmse).sum::<f64>() / n).sqrt()
            };
        }
        out.iter().all(|v| v.is_finite() && *v > 0.0).then_some(out)
    };
    names.into_iter().filter_map(|n| sigma_of(n).map(|s| (n.to_string(), s))).fold(None, |b: Option<(String, [f64; 4])>, c| {
        if b.as_ref().is_none_or(|b| c.1[0].hypot(c.1[1]) < b.1[0].hypot(b.1[1])) {
            Some(c)
        } else {
            b
        }
    })
}

/// The held-out predictions (x, y, z, yaw in degrees) of entry `name`, in test-row order.
fn predictions_of(run: &RunOutput, name: &str) -> Option<[Vec<f64>; 4]> {
    let get = |t: Target| -> Option<Vec<f64>> {
        let tp = run.predictions.by_target.iter().find(|p| p.target == t)?;
        tp.models.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone())
    };
    Some([get(Target::X)?, get(Target::Y)?, get(Target::Z)?, get(Target::Yaw)?])
}

struct RouteCtx<'a> {
    frame_t: &'a [f64],
    truth: &'a [crate::sim::timing::MotionState],
    imu: &'a [crate::sim::imu::ImuSample],
    noise: ProcessNoise,
    g: Vector3<f64>,
    gate: f64,
    tc: &'a TrackingConfig,
    /// The flight's static alignment, if it has one.
    align: Option<Alignment>,
}

#[derive(Default)]
struct RouteResult {
    frames: usize,
    seconds: f64,
    /// Per source: the three methods' scores.
    scores: Vec<[Scored; 3]>,
    counts: Vec<RouteCounts>,
    /// Per source, per gap: [fixes, fused] errors at window ends.
    gap_errors: Vec<Vec<[Vec<f64>; 2]>>,
    paths: Option<RoutePaths>,
}

fn score_route(flight: u32, ctx: &RouteCtx, sources: &[SourceFixes]) -> RouteResult {
    let n = ctx.frame_t.len();
    let mut out =
        RouteResult { frames: n, seconds: ctx.frame_t.last().copied().unwrap_or(0.0) - ctx.frame_t.first().copied().unwrap_or(0.0), ..RouteResult::default() };
    let truth_xy: Vec<[f64; 2]> = ctx.truth.iter().map(|s| [s.position.x, s.position.y]).collect();
    let mut paths = RoutePaths { flight, truth: truth_xy, by_source: Vec::new() };
    let tc = ctx.tc;
    for src in sources {
        // The start: the first fix that the next fix (within a second) agrees
        // with — a first fix that is an outlier (a PnP ambiguity flip turns the
        // heading by ~180°) would start the filter on a wrong heading, and the
        // staircase's accelerations, rotated by it, would run the track away.
        let agrees = |k: usize| -> bool {
            let Some(a) = src.fixes[k].as_ref() else { return false };
            src.fixes
                .iter()
                .enumerate()
                .skip(k + 1)
                .take_while(|(j, _)| ctx.frame_t[*j] - ctx.frame_t[k] <= 1.0)
                .find_map(|(j, b)| b.as_ref().map(|b| (j, b)))
                .is_some_and(|(j, b)| {
                    let dt = ctx.frame_t[j] - ctx.frame_t[k];
                    let sxy = a.cov[(0, 0)].max(a.cov[(1, 1)]).sqrt();
                    let dxy = (a.position.x - b.position.x).hypot(a.position.y - b.position.y);
                    let dyaw = wrap_pi(a.yaw_rad - b.yaw_rad).abs();
                    dxy <= 3.0 * std::f64::consts::SQRT_2 * sxy + tc.timing.speed_m_s * dt
                        && dyaw <= 3.0 * std::f64::consts::SQRT_2 * a.cov[(3, 3)].sqrt() + tc.timing.yaw_rate_deg_s.to_radians() * dt
                })
        };
        let Some(start) = (0..src.fixes.len()).find(|&k| agrees(k)) else {
            out.scores.push(Default::default());
            out.counts.push(RouteCounts::default());
            out.gap_errors.push(tc.gaps_s.iter().map(|_| [Vec::new(), Vec::new()]).collect());
            paths.by_source.push((src.name.clone(), Vec::new(), Vec::new()));
            continue;
        };
        let fixes = &src.fixes[start..];
        let frame_t = &ctx.frame_t[start..];
        let truth = &ctx.truth[start..];
        let Some(f0) = fixes[0].as_ref() else { continue };
        let n = ctx.tc.imu.noise();
        let (mut x0, mut p0) = initial_state(f0, tc.init_velocity_sigma_m_s, tc.init_tilt_sigma_deg.to_radians(), n.gyro_turn_on, n.accel_turn_on);
        if let Some(a) = &ctx.align {
            // The alignment's estimates, their 1σ grown by the bias walk since take-off.
            let t0 = frame_t[0].max(0.0);
            x0.wb = a.gyro_bias;
            x0.ab.z = a.accel_bias_z;
            for i in 0..3 {
                p0[(crate::track::eskf::WB + i, crate::track::eskf::WB + i)] = a.gyro_sigma * a.gyro_sigma + n.gyro_walk * n.gyro_walk * t0;
            }
            p0[(crate::track::eskf::AB + 2, crate::track::eskf::AB + 2)] = a.accel_sigma_z * a.accel_sigma_z + n.accel_walk * n.accel_walk * t0;
        }
        let input = RouteInput {
            imu: ctx.imu,
            frame_t,
            fixes,
            init: x0,
            init_cov: p0,
            noise: ctx.noise,
            gravity: ctx.g,
            gate: ctx.gate,
            reset_after: tc.reset_after_rejections,
            reset_sigmas: (tc.init_velocity_sigma_m_s, tc.init_tilt_sigma_deg.to_radians()),
        };
        let all = |_: usize| true;
        let (fused, counts) = run_route(&input, &all);
        let (imu_only, _) = run_route(&input, &|_| false);
        let held = hold_fixes(fixes, &all);
        // Time since the last fix at each frame.
        let mut since = Vec::with_capacity(fixes.len());
        let mut last_t = frame_t[0];
        for (k, f) in fixes.iter().enumerate() {
            if f.is_some() {
                last_t = frame_t[k];
            }
            since.push(frame_t[k] - last_t);
        }
        let err = |p: &Vector3<f64>, k: usize| (p.x - truth[k].position.x).hypot(p.y - truth[k].position.y);
        let abs_xyz = |p: &Vector3<f64>, k: usize| -> [f64; 3] {
            let d = p - truth[k].position;
            [d.x.abs(), d.y.abs(), d.z.abs()]
        };
        let yaw_err = |y: f64, k: usize| wrap_pi(y - truth[k].euler.x).to_degrees().abs();
        let q_true = |k: usize| UnitQuaternion::from_rotation_matrix(&truth[k].rotation);
        let mut s_fix = Scored::default();
        for (k, h) in held.iter().enumerate() {
            let (p, y) = h.unwrap_or((Vector3::repeat(f64::NAN), f64::NAN));
            s_fix.err.push(err(&p, k));
            s_fix.yaw_deg.push(yaw_err(y, k));
            s_fix.since_fix.push(since[k]);
            s_fix.abs_xyz.push(abs_xyz(&p, k));
            s_fix.nees.push(fixes[k].as_ref().map_or(f64::NAN, |f| fix_nees(f, &truth[k].position, truth[k].euler.x)));
        }
        let score_filter = |est: &[crate::track::FrameEstimate], with_since: bool| {
            let mut s = Scored::default();
            for (k, e) in est.iter().enumerate() {
                s.err.push(err(&e.position, k));
                s.abs_xyz.push(abs_xyz(&e.position, k));
                s.yaw_deg.push(yaw_err(e.yaw_rad, k));
                if with_since {
                    s.since_fix.push(since[k]);
                }
                let nees = e.filter.and_then(|(x, p)| crate::track::Eskf::new(x, p, ctx.noise, ctx.g).pose_nees(&truth[k].position, &q_true(k)));
                s.nees.push(if k == 0 { f64::NAN } else { nees.unwrap_or(f64::NAN) });
            }
            s
        };
        let s_fused = score_filter(&fused, true);
        let s_imu = score_filter(&imu_only, false);
        // Withheld windows.
        let mut gap_errs = Vec::new();
        for &gap in &tc.gaps_s {
            let t_first = frame_t[0];
            let period = gap + GAP_RECOVERY_S;
            let withheld = |k: usize| {
                let u = frame_t[k] - t_first - GAP_RECOVERY_S;
                u >= 0.0 && u.rem_euclid(period) < gap
            };
            let keep = |k: usize| !withheld(k);
            // Time since the last fix the gapped run had, per frame.
            let mut last = frame_t[0];
            let since_g: Vec<f64> = (0..fixes.len())
                .map(|k| {
                    if fixes[k].is_some() && keep(k) {
                        last = frame_t[k];
                    }
                    frame_t[k] - last
                })
                .collect();
            // Window ends: the last withheld frame of each window that ran (nearly) its full length.
            let step = frame_t.get(1).map_or(0.0, |t1| t1 - frame_t[0]);
            let ends: Vec<usize> =
                (0..fixes.len()).filter(|&k| withheld(k) && (k + 1 == fixes.len() || !withheld(k + 1)) && since_g[k] >= gap - 1.5 * step).collect();
            let (g_fused, _) = run_route(&input, &keep);
            let g_held = hold_fixes(fixes, &keep);
            let e_fix: Vec<f64> = ends.iter().map(|&k| g_held[k].map_or(f64::NAN, |(p, _)| err(&p, k))).collect();
            let e_fused: Vec<f64> = ends.iter().map(|&k| err(&g_fused[k].position, k)).collect();
            gap_errs.push([e_fix, e_fused]);
        }
        out.gap_errors.push(gap_errs);
        paths.by_source.push((
            src.name.clone(),
            fixes.iter().flatten().map(|f| [f.position.x, f.position.y]).collect(),
            fused.iter().map(|e| [e.position.x, e.position.y]).collect(),
        ));
        out.scores.push([s_fix, s_imu, s_fused]);
        out.counts.push(counts);
    }
    out.paths = Some(paths);
    out
}

/// The fix's NEES against its own covariance (x, y, z, yaw).
fn fix_nees(f: &Fix, p: &Vector3<f64>, yaw: f64) -> f64 {
    let e = nalgebra::Vector4::new(f.position.x - p.x, f.position.y - p.y, f.position.z - p.z, wrap_pi(f.yaw_rad - yaw));
    f.cov.try_inverse().map_or(f64::NAN, |ci| (e.transpose() * ci * e)[(0, 0)])
}
