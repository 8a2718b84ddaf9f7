//! Runs an experiment's models on a dataset: for every target and model, fit on
//! the standardised training rows and predict the test rows (timed), then the
//! same inside each cross-validation fold of the training rows, with a scaler
//! fitted on that fold's training rows only.
//!
//! Which rows train and test comes from `protocol::plan` (a split by rows or
//! by flight, then k-fold or group k-fold): the split from stream `split`, the
//! folds from `cv`. Model entry `name` on target `t` is seeded from
//! `model/{name}/{t}/holdout` and `model/{name}/{t}/fold/{k}` (under
//! `yaw_encoding: sin_cos`, the yaw fits from those names + `/sin` and `/cos`).
//! Models run one after another (each may use all threads inside), so their
//! timings do not compete.
//!
//! Before anything is fitted, the rows present are checked against the
//! protocol (`protocol::plan`: enough test and training rows — and flights,
//! under `split: by_flight` — and folds of at least 2 validation rows), against
//! each model's minimum training rows, and the standardised matrices against
//! overflow. Each failure is an [`EvalError`] naming the dataset, the key and
//! the counts — a sweep records it
//! and runs the next setting; nothing here panics on input.

use std::time::Instant;

use super::geometric::{fallback, Fixes, Geometry, GeometryError};
use super::metrics::{mean_std, Metrics};
use super::record::{DatasetInfo, Environment, FoldResult, ModelResult, ProtocolInfo, RunRecord, RECORD_VERSION};
use crate::angle::deg_from_sin_cos;
use crate::config::{Experiment, Target, YawEncoding};
use crate::dataset::Dataset;
use crate::matrix::Matrix;
use crate::models::{ModelError, ModelParams};
use crate::protocol::{plan, ProtocolError, Scaler, Split};
use crate::rng::SeedTree;

/// Why a run stopped. Every variant is an ordinary error (a sweep records it
/// and goes on with the next setting); none is a panic.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The rows at hand do not allow the configured split or folds.
    #[error("{dataset}: {rows} rows: {err}")]
    Protocol { dataset: String, rows: usize, err: ProtocolError },
    /// A model needs more training rows than the split or a fold leaves.
    #[error("{dataset}: {rows} rows: model `{model}` needs at least {needed} training rows{setting}, but {stage} has {got}")]
    ModelRows { dataset: String, rows: usize, model: String, needed: usize, setting: String, stage: String, got: usize },
    /// Standardising gives a value f64 cannot hold.
    #[error("{dataset}: feature `{column}`: standardising the value {value:e} of dataset row {row} (0-based, one of the {part} rows) with the training mean {mean:e} and scale {scale:e} overflows f64 in the scaler; rescale the feature or set `protocol.standardize: false`")]
    Scaler { dataset: String, column: String, part: &'static str, row: usize, value: f64, mean: f64, scale: f64 },
    /// A model failed to fit or predict.
    #[error("model `{model}` on target `{target}` ({stage}): {source}")]
    Model { model: String, target: String, stage: String, source: ModelError },
    /// A geometric entry (`model: pnp`) cannot run on this experiment.
    #[error("{dataset}: model `{model}` (pnp): {source}")]
    Geometric { dataset: String, model: String, source: GeometryError },
}

/// Test-row predictions of every target × model.
#[derive(Debug, Clone, PartialEq)]
pub struct Predictions {
    /// Dataset row index of each test row, in split order.
    pub rows: Vec<usize>,
    pub by_target: Vec<TargetPredictions>,
    /// Per test row, for sources with observations (simulated, or a CSV with
    /// `geometry:`): markers in view, and the distance
    /// (m) from the true position to the nearest one's centre (`geometric`).
    pub context: Option<(Vec<usize>, Vec<f64>)>,
}

/// The test rows' truth and each model's predictions for one target.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetPredictions {
    pub target: Target,
    pub truth: Vec<f64>,
    /// `(model name, predictions)` in model order.
    pub models: Vec<(String, Vec<f64>)>,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    pub record: RunRecord,
    pub predictions: Predictions,
}

/// Scaled copies of one split's feature matrices.
struct Prepared {
    train: Matrix,
    test: Matrix,
    train_rows: Vec<usize>,
    test_rows: Vec<usize>,
}

/// A finite value that standardises to a non-finite one: the scaler's
/// overflow, not bad data.
#[derive(Debug, Clone, PartialEq)]
struct Overflow {
    part: &'static str,
    /// Dataset row index.
    row: usize,
    col: usize,
    value: f64,
    mean: f64,
    scale: f64,
}

fn prepare(x: &Matrix, train_rows: Vec<usize>, test_rows: Vec<usize>, standardize: bool) -> Result<Prepared, Overflow> {
    let train = x.select_rows(&train_rows);
    let test = x.select_rows(&test_rows);
    let scaler = if standardize { Scaler::fit(&train) } else { Scaler::identity(x.cols()) };
    let (train_z, test_z) = (scaler.transform(&train), scaler.transform(&test));
    // Non-finite data itself is left to the models' own checks.
    for (part, rows, raw, z) in [("training", &train_rows, &train, &train_z), ("test", &test_rows, &test, &test_z)] {
        if let Some(nf) = z.first_non_finite() {
            let value = raw.get(nf.row, nf.col);
            if value.is_finite() {
                return Err(Overflow { part, row: rows[nf.row], col: nf.col, value, mean: scaler.mean[nf.col], scale: scaler.scale[nf.col] });
            }
        }
    }
    Ok(Prepared { train: train_z, test: test_z, train_rows, test_rows })
}

/// The scaler the holdout evaluation uses: fitted on the training rows only.
pub fn holdout_scaler(x: &Matrix, split: &Split) -> Scaler {
    Scaler::fit(&x.select_rows(&split.train))
}

fn pick(v: &[f64], rows: &[usize]) -> Vec<f64> {
    rows.iter().map(|&i| v[i]).collect()
}

/// Run every target × model of `exp` on `data`. `on_fit` is called before each
/// fit with a short description (for progress bars).
pub fn run(exp: &Experiment, data: &Dataset, dataset: DatasetInfo, on_fit: &dyn Fn(&str)) -> Result<RunOutput, EvalError> {
    let seeds = SeedTree::new(exp.seed);
    let p = &exp.protocol;
    let n = data.len();
    let source = if dataset.source == "simulated" { "simulated dataset".to_string() } else { dataset.source.clone() };
    let protocol_err = |err: ProtocolError| EvalError::Protocol { dataset: source.clone(), rows: n, err };
    let plan = plan(p, &data.flight, &mut seeds.stream("split"), &mut seeds.stream("cv")).map_err(protocol_err)?;
    let scaler_err = |o: Overflow| EvalError::Scaler {
        dataset: source.clone(),
        column: data.feature_names.get(o.col).cloned().unwrap_or_else(|| format!("#{}", o.col)),
        part: o.part,
        row: o.row,
        value: o.value,
        mean: o.mean,
        scale: o.scale,
    };
    let split = &plan.split;
    let holdout = prepare(&data.x, split.train.clone(), split.test.clone(), p.standardize).map_err(scaler_err)?;
    let mut folds: Vec<Prepared> = Vec::new();
    for f in &plan.folds {
        folds.push(prepare(&data.x, f.train.clone(), f.test.clone(), p.standardize).map_err(scaler_err)?);
    }
    // Every model must have enough training rows everywhere, before anything is fitted.
    for (i, m) in exp.models.iter().enumerate() {
        let (needed, key) = m.params.min_rows();
        let smallest = std::iter::once(("the training split".to_string(), holdout.train_rows.len()))
            .chain(folds.iter().enumerate().map(|(k, f)| (format!("cross-validation fold {k}"), f.train_rows.len())))
            .min_by_key(|s| s.1);
        if let Some((stage, got)) = smallest.filter(|s| s.1 < needed) {
            let setting = key.map_or(String::new(), |k| format!(" (`models[{i}].{k}` = {needed}; at most {got} here)"));
            return Err(EvalError::ModelRows { dataset: source.clone(), rows: n, model: m.name.clone(), needed, setting, stage, got });
        }
    }

    // The geometric baseline's estimates: once per test set, shared by every target.
    let geometric = exp.models.iter().find(|m| m.params.is_geometric());
    let geometry = match (Geometry::new(exp, data), geometric) {
        (Ok(g), _) => Some(g),
        (Err(e), Some(m)) => return Err(EvalError::Geometric { dataset: source.clone(), model: m.name.clone(), source: e }),
        (Err(_), None) => None,
    };
    // Per geometric entry: its estimates of the holdout test rows and of each fold's.
    let mut fixes: Vec<(&str, Fixes, Vec<Fixes>)> = Vec::new();
    if let Some(g) = &geometry {
        for m in &exp.models {
            if let ModelParams::Pnp(pp) = &m.params {
                fixes.push((&m.name, g.estimate_rows(pp, &holdout.test_rows), folds.iter().map(|f| g.estimate_rows(pp, &f.test_rows)).collect()));
            }
        }
    }
    let context = geometry.as_ref().map(|g| g.context(data, &holdout.test_rows));

    let mut results = Vec::new();
    let mut by_target = Vec::new();
    for &t in &exp.targets {
        let y = data.target(t);
        let truth = pick(y, &holdout.test_rows);
        // Under `yaw_encoding: sin_cos` the models learn the heading's sine and cosine.
        let sin_cos = (t == Target::Yaw && exp.yaw_encoding == YawEncoding::SinCos)
            .then(|| y.iter().map(|a| a.to_radians().sin_cos()).unzip::<f64, f64, Vec<f64>, Vec<f64>>());
        let mut preds = Vec::new();
        for m in &exp.models {
            let err = |stage: String| move |source: ModelError| EvalError::Model { model: m.name.clone(), target: t.name().into(), stage, source };
            on_fit(&format!("{} {} (holdout)", t.name(), m.name));
            if let Some((_, hold, per_fold)) = fixes.iter().find(|f| f.0 == m.name) {
                let (pred, no_fix) = hold.predictions(t, fallback(y, &holdout.train_rows, t));
                let cv: Vec<FoldResult> = per_fold
                    .iter()
                    .zip(&folds)
                    .enumerate()
                    .map(|(k, (fx, f))| {
                        let (fp, _) = fx.predictions(t, fallback(y, &f.train_rows, t));
                        let ft = pick(y, &f.test_rows);
                        FoldResult {
                            fold: k,
                            n_train: f.train_rows.len(),
                            n_test: f.test_rows.len(),
                            metrics: Metrics::compute(&ft, &fp, t.is_angle()),
                            fit_s: 0.0,
                            predict_s: fx.secs,
                        }
                    })
                    .collect();
                results.push(model_result(t, m, Metrics::compute(&truth, &pred, t.is_angle()), 0.0, hold.secs, cv, Some(no_fix)));
                preds.push((m.name.clone(), pred));
                continue;
            }
            let (pred, fit_s, predict_s) =
                fit_predict_target(m, &holdout, y, sin_cos.as_ref(), &|part| seeds.seed_u64(&format!("model/{}/{}/holdout{part}", m.name, t.name())))
                    .map_err(err("holdout".into()))?;
            let metrics = Metrics::compute(&truth, &pred, t.is_angle());
            let mut cv = Vec::with_capacity(folds.len());
            for (k, f) in folds.iter().enumerate() {
                on_fit(&format!("{} {} (fold {}/{})", t.name(), m.name, k + 1, folds.len()));
                let (fp, fs, ps) =
                    fit_predict_target(m, f, y, sin_cos.as_ref(), &|part| seeds.seed_u64(&format!("model/{}/{}/fold/{k}{part}", m.name, t.name())))
                        .map_err(err(format!("fold {k}")))?;
                let ft = pick(y, &f.test_rows);
                cv.push(FoldResult {
                    fold: k,
                    n_train: f.train_rows.len(),
                    n_test: f.test_rows.len(),
                    metrics: Metrics::compute(&ft, &fp, t.is_angle()),
                    fit_s: fs,
                    predict_s: ps,
                });
            }
            results.push(model_result(t, m, metrics, fit_s, predict_s, cv, None));
            preds.push((m.name.clone(), pred));
        }
        by_target.push(TargetPredictions { target: t, truth, models: preds });
    }

    let record = RunRecord {
        record_version: RECORD_VERSION,
        vfmbench_version: env!("CARGO_PKG_VERSION").to_string(),
        name: exp.name.clone(),
        seed: exp.seed,
        config: serde_json::to_value(exp).unwrap_or(serde_json::Value::Null),
        dataset,
        protocol: ProtocolInfo {
            n_train: split.train.len(),
            n_test: split.test.len(),
            cv_folds: p.cv_folds,
            standardize: p.standardize,
            train_flights: plan.flights.map(|f| f.0),
            test_flights: plan.flights.map(|f| f.1),
        },
        environment: Environment::current(),
        results,
    };
    Ok(RunOutput { record, predictions: Predictions { rows: holdout.test_rows.clone(), by_target, context } })
}

/// One target × model row of the record, with its CV summary.
fn model_result(
    t: Target,
    m: &crate::models::ModelEntry,
    holdout: Metrics,
    fit_s: f64,
    predict_s: f64,
    cv: Vec<FoldResult>,
    no_fix: Option<usize>,
) -> ModelResult {
    let (r2s, maes): (Vec<f64>, Vec<f64>) = cv.iter().map(|f| (f.metrics.r2, f.metrics.mae)).unzip();
    let has_cv = !cv.is_empty();
    let (r2m, r2s_) = mean_std(&r2s);
    let (maem, maes_) = mean_std(&maes);
    ModelResult {
        target: t.name().into(),
        model: m.name.clone(),
        family: m.params.family().into(),
        backend: m.backend.name().into(),
        label: m.params.label().into(),
        params: m.params.params_json(),
        holdout,
        fit_s,
        predict_s,
        cv,
        cv_r2_mean: has_cv.then_some(r2m),
        cv_r2_std: has_cv.then_some(r2s_),
        cv_mae_mean: has_cv.then_some(maem),
        cv_mae_std: has_cv.then_some(maes_),
        no_fix,
    }
}

/// Fit and predict one target: directly, or — given the target's sines and
/// cosines — one fit to each, decoded by atan2 to degrees in [0, 360) (times
/// summed). `seed(part)` is the seed of a fit: part "" for a direct fit (the
/// seeds every `degrees` run has always used), "/sin" and "/cos" otherwise.
fn fit_predict_target(
    m: &crate::models::ModelEntry,
    prep: &Prepared,
    y: &[f64],
    sin_cos: Option<&(Vec<f64>, Vec<f64>)>,
    seed: &dyn Fn(&str) -> u64,
) -> Result<(Vec<f64>, f64, f64), ModelError> {
    let Some((sin, cos)) = sin_cos else { return fit_predict(m, prep, y, seed("")) };
    let (ps, fit_sin, predict_sin) = fit_predict(m, prep, sin, seed("/sin"))?;
    let (pc, fit_cos, predict_cos) = fit_predict(m, prep, cos, seed("/cos"))?;
    let pred = ps.iter().zip(&pc).map(|(&s, &c)| deg_from_sin_cos(s, c)).collect();
    Ok((pred, fit_sin + fit_cos, predict_sin + predict_cos))
}

/// Fit on `prep.train`, predict `prep.test`; returns predictions and wall times.
fn fit_predict(m: &crate::models::ModelEntry, prep: &Prepared, y: &[f64], seed: u64) -> Result<(Vec<f64>, f64, f64), ModelError> {
    let ytr = pick(y, &prep.train_rows);
    let t0 = Instant::now();
    let model = m.fit(&prep.train, &ytr, seed)?;
    let fit_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let pred = model.predict(&prep.test)?;
    let predict_s = t1.elapsed().as_secs_f64();
    Ok((pred, fit_s, predict_s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::train_test_split;

    fn experiment(yaml: &str) -> Experiment {
        crate::config::parse(&format!("name: t\ndataset: d.csv\nfeatures: {{markers: 1}}\ntargets: [x]\n{yaml}"), std::path::Path::new("t.yaml")).unwrap()
    }

    /// `n` one-marker rows, `cx(i)` in the m0_cx column, x = i.
    fn dataset(n: usize, cx: impl Fn(usize) -> f64) -> (Dataset, DatasetInfo) {
        let x = Matrix::from_vec(n, 4, (0..n).flat_map(|i| [1.0, cx(i), 100.0 + i as f64, 50.0]).collect());
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let names = ["m0_present", "m0_cx", "m0_cy", "m0_area"].map(String::from).to_vec();
        let d = Dataset {
            feature_names: names,
            x,
            targets: [t.clone(), t.clone(), t.clone(), t],
            flight: vec![0; n],
            step: (0..n as u32).collect(),
            observations: None,
            scene: None,
        };
        let info = DatasetInfo { source: "d.csv".into(), sha256: String::new(), rows: n, features: 4, simulation: None, load_s: 0.0 };
        (d, info)
    }

    fn run_err(yaml: &str, n: usize, cx: impl Fn(usize) -> f64) -> EvalError {
        let (d, info) = dataset(n, cx);
        run(&experiment(yaml), &d, info, &|_| {}).expect_err("refused")
    }

    #[test]
    fn impossible_protocols_are_errors_not_panics() {
        // issue 9 §2.1: fewer training rows than folds panicked in kfold.
        let e = run_err("protocol: {cv_folds: 5, test_ratio: 0.5}\nmodels: [{model: knn, n_neighbors: 2}]\n", 8, |i| i as f64);
        assert!(matches!(e, EvalError::Protocol { err: ProtocolError::TooManyFolds { cv_folds: 5, n_train: 4 }, .. }), "{e:?}");
        // Folds of one validation row each (R² undefined on every fold).
        let e = run_err("protocol: {cv_folds: 5}\nmodels: [{model: knn, n_neighbors: 2}]\n", 8, |i| i as f64);
        assert!(matches!(e, EvalError::Protocol { err: ProtocolError::TooManyFolds { cv_folds: 5, n_train: 6 }, .. }), "{e:?}");
        assert!(e.to_string().starts_with("d.csv: 8 rows: `protocol.cv_folds` = 5: the split leaves 6 training rows"), "{e}");
        // issue 9 §2.2: no test rows reported R² 1 with NaN MAE.
        let e = run_err("protocol: {cv_folds: 0, test_ratio: 0.01}\nmodels: [{model: knn, n_neighbors: 2}]\n", 15, |i| i as f64);
        assert!(matches!(e, EvalError::Protocol { err: ProtocolError::TooFewTest { n_test: 0, .. }, .. }), "{e:?}");
        // A fold too small for the model: said before anything is fitted.
        let e = run_err("protocol: {cv_folds: 3}\nmodels: [{model: knn, n_neighbors: 2}, {model: knn, name: k5}]\n", 8, |i| i as f64);
        assert_eq!(
            e.to_string(),
            "d.csv: 8 rows: model `k5` needs at least 5 training rows (`models[1].n_neighbors` = 5; at most 4 here), but cross-validation fold 0 has 4"
        );
        let (d, info) = dataset(8, |i| i as f64);
        let ok = run(&experiment("protocol: {cv_folds: 3}\nmodels: [{model: knn, n_neighbors: 4}]\n"), &d, info, &|_| {}).unwrap();
        assert_eq!((ok.record.protocol.n_train, ok.record.protocol.n_test, ok.record.results[0].cv.len()), (6, 2, 3));
    }

    #[test]
    fn sin_cos_recovers_headings_exactly_on_noise_free_input() {
        // 20 distinct feature values, each seen 4 times, each with its own heading,
        // half of them within 30° of the wrap at 0°/360°; a 1-nearest-neighbour
        // model finds an identical training row for every test row.
        let n = 80;
        let yaw = |i: usize| ((i % 20) as f64 * 3.0 + 345.0).rem_euclid(360.0) + 0.25 * (i % 20) as f64;
        let (mut d, info) = dataset(n, |i| (i % 20) as f64);
        d.x = Matrix::from_vec(n, 4, (0..n).flat_map(|i| [1.0, (i % 20) as f64, 100.0 + (i % 20) as f64, 50.0]).collect());
        d.targets[3] = (0..n).map(yaw).collect();
        let exp = |enc: &str| {
            crate::config::parse(
                &format!("name: t\ndataset: d.csv\nfeatures: {{markers: 1}}\ntargets: [yaw]\nyaw_encoding: {enc}\nprotocol: {{cv_folds: 2}}\nmodels: [{{model: knn, n_neighbors: 1}}]\n"),
                std::path::Path::new("t.yaml"),
            )
            .unwrap()
        };
        let out = run(&exp("sin_cos"), &d, info.clone(), &|_| {}).unwrap();
        let tp = &out.predictions.by_target[0];
        for (t, p) in tp.truth.iter().zip(&tp.models[0].1) {
            assert!((p - t).abs() < 1e-9, "{t} -> {p}");
            assert!((0.0..360.0).contains(p));
        }
        let h = &out.record.results[0].holdout;
        assert!(h.mae < 1e-9 && h.circular_mae.unwrap() < 1e-9 && (h.circular_r2.unwrap() - 1.0).abs() < 1e-12, "{h:?}");
        // The degrees encoding fits the same rows with the same (plain) seeds it always had.
        let plain = run(&exp("degrees"), &d, info, &|_| {}).unwrap();
        assert_eq!(plain.record.results[0].holdout.mae, 0.0);
        assert_eq!(plain.record.config["yaw_encoding"], "degrees");
        assert_eq!(out.record.config["yaw_encoding"], "sin_cos");
    }

    #[test]
    fn by_flight_runs_on_whole_flights() {
        // 12 flights of 10 rows from a dataset file (its `flight` column).
        let (mut d, info) = dataset(120, |i| i as f64);
        d.flight = (0..120u32).map(|i| 100 + i / 10).collect();
        let exp = experiment("protocol: {split: by_flight, cv_folds: 3}\nmodels: [{model: knn, n_neighbors: 2}]\n");
        let out = run(&exp, &d, info.clone(), &|_| {}).unwrap();
        let p = &out.record.protocol;
        assert_eq!((p.n_train, p.n_test, p.train_flights, p.test_flights), (90, 30, Some(9), Some(3)));
        let test: std::collections::BTreeSet<u32> = out.predictions.rows.iter().map(|&r| d.flight[r]).collect();
        assert_eq!(test.len(), 3);
        assert!(out.record.results[0].cv.iter().all(|f| (f.n_train, f.n_test) == (60, 30)), "3 training flights per fold");
        // One flight: refused with the counts, as a sweep would record it.
        d.flight = vec![7; 120];
        let e = run(&exp, &d, info, &|_| {}).unwrap_err();
        assert!(matches!(e, EvalError::Protocol { err: ProtocolError::TooFewFlights { rows: 120, flights: 1 }, .. }), "{e:?}");
        assert!(e.to_string().starts_with("d.csv: 120 rows: `protocol.split` = \"by_flight\": 120 row(s) from 1 flight(s)"), "{e}");
    }

    #[test]
    fn pnp_is_a_model_row_exact_on_exact_corners_and_refused_without_them() {
        // Projected corners without pixel noise: PnP must give the true pose.
        let exp = crate::config::parse(
            "name: t\nseed: 5\nflights: {count: 8, samples: 120}\ncamera: {pixel_noise_px: 0}\nprotocol: {cv_folds: 2}\nmodels:\n  - model: pnp\n  - model: pnp\n    name: pnp_level\n    max_tilt_deg: 10\n",
            std::path::Path::new("t.yaml"),
        )
        .unwrap();
        let sim = crate::generate::simulate(&SeedTree::new(exp.seed), exp.sim().unwrap(), &exp.features, &|| {}).unwrap();
        let info = DatasetInfo { source: "simulated".into(), sha256: String::new(), rows: 120, features: sim.dataset.x.cols(), simulation: None, load_s: 0.0 };
        let out = run(&exp, &sim.dataset, info, &|_| {}).unwrap();
        assert_eq!(out.record.results.len(), 8, "4 targets x 2 entries");
        for r in &out.record.results {
            assert_eq!((r.family.as_str(), r.fit_s, r.no_fix), ("pnp", 0.0, Some(0)), "{}", r.model);
            let bound = if r.target == "yaw" { 1e-4 } else { 1e-6 };
            assert!(r.holdout.mae < bound, "{} {}: MAE {}", r.model, r.target, r.holdout.mae);
            assert!(r.cv.iter().all(|f| f.metrics.mae < bound), "{} {}", r.model, r.target);
        }
        // The context columns: every test frame saw a marker, at a plausible distance.
        let (n, d) = out.predictions.context.as_ref().unwrap();
        assert_eq!(n.len(), out.predictions.rows.len());
        assert!(n.iter().all(|&k| k >= 1) && d.iter().all(|&m| m > 0.0 && m < 20.0), "{n:?} {d:?}");
        // A dataset read from CSV has no corners: refused, naming the entry.
        let (d, info) = dataset(40, |i| i as f64);
        let e = run(&experiment("protocol: {cv_folds: 0}\nmodels: [{model: pnp}]\n"), &d, info, &|_| {}).unwrap_err();
        assert!(matches!(e, EvalError::Geometric { source: GeometryError::NoObservations, .. }), "{e:?}");
        assert!(e.to_string().starts_with("d.csv: model `pnp` (pnp): it needs each frame's detected marker corners"), "{e}");
    }

    #[test]
    fn a_scaler_overflow_names_the_feature() {
        // Training values 1e-14 apart (scale 5e-15) and a test value of 1e300:
        // (1e300 − mean) / 5e-15 does not fit in f64. That is the scaler's
        // overflow, reported as such, not a non-finite value "in the data".
        let split = train_test_split(40, 0.25, &mut SeedTree::new(defaults_seed()).stream("split"));
        let hot = split.test[0];
        let e = run_err("protocol: {cv_folds: 0}\nmodels: [{model: knn}]\n", 40, |i| if i == hot { 1e300 } else { (i % 2) as f64 * 1e-14 });
        assert!(matches!(&e, EvalError::Scaler { column, row, part: "test", .. } if column == "m0_cx" && *row == hot), "{e:?}");
        assert!(
            e.to_string().contains(&format!("d.csv: feature `m0_cx`: standardising the value 1e300 of dataset row {hot} (0-based, one of the test rows)")),
            "{e}"
        );
        assert!(e.to_string().contains("overflows f64 in the scaler"), "{e}");
    }

    fn defaults_seed() -> u64 {
        crate::config::defaults::SEED
    }

    #[test]
    fn test_rows_do_not_influence_the_scaler() {
        let mut r = SeedTree::new(1).stream("x");
        let x = Matrix::from_vec(40, 3, (0..120).map(|_| crate::rng::uniform01(&mut r)).collect());
        let split = train_test_split(40, 0.25, &mut SeedTree::new(2).stream("split"));
        let a = holdout_scaler(&x, &split);
        let mut x2 = x.clone();
        for &i in &split.test {
            x2.row_mut(i).iter_mut().for_each(|v| *v = 1e9);
        }
        assert_eq!(holdout_scaler(&x2, &split), a);
        // And the scaled training rows have mean 0 and sd 1.
        let p = prepare(&x, split.train.clone(), split.test.clone(), true).unwrap();
        for j in 0..3 {
            let c = p.train.column(j);
            let (m, s) = mean_std(&c);
            assert!(m.abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        }
    }
}
