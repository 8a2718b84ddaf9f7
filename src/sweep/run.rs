//! Running a sweep and building its tables: every setting in index order, each
//! an ordinary experiment run, its R² set beside the paper's published value.
//!
//! Owns: the run loop (one setting at a time, the dataset reused while seed,
//! source and features stay the same), `sweep.csv` (one row per setting ×
//! target × model) and `sweep.md` (settings ranked by RMS ΔR² over the cells
//! `paper_tables/tolerances.yaml` compares, then the settings that could not
//! run). A setting that cannot run (too few frames, a split the data cannot
//! make) is recorded with its error and the others go on. Must not: write
//! files or print (the CLI does both).
//!
//! # Shards
//!
//! `--shard K/N` runs the settings whose index is ≡ K − 1 (mod N) and keeps
//! each setting's outcome (its CSV rows and its ranking figures or its error)
//! in a [`Shard`]; [`merge`] checks that N shards of one sweep (same
//! fingerprint of the sweep and base files, same vfmbench version, every K
//! once, every setting once) are all there and assembles them with the same
//! function a single run uses ([`assemble`]), so the tables are the same bytes
//! apart from the time columns.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::eval::{self, record::DatasetInfo, RunOutput};
use crate::generate::source::experiment_dataset;
use crate::report::paper::{published_tables, Tolerances};

use super::{Setting, Sweep};

/// A setting's place in the ranking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ranked {
    pub index: usize,
    /// `key=value, …` in key order.
    pub values: String,
    /// Largest |ours − published| over the compared cells.
    pub max_abs_delta: f64,
    /// NaN (`null` in a shard file) without compared cells.
    #[serde(deserialize_with = "crate::eval::metrics::nan_if_null")]
    pub rms_delta: f64,
    /// Compared cells (NaN RMS when none).
    pub cells: usize,
}

/// A setting that could not run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failed {
    pub index: usize,
    pub values: String,
    /// The whole error chain, `outer: inner: …`.
    pub error: String,
}

/// A finished sweep: its two files and the figures the CLI prints.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    pub csv: String,
    pub md: String,
    /// Settings that ran, best (smallest RMS ΔR²) first.
    pub ranked: Vec<Ranked>,
    pub failed: Vec<Failed>,
}

/// What one setting gave: its `sweep.csv` rows and its ranking, or its error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingOutcome {
    pub index: usize,
    /// Its lines of `sweep.csv` (each ending in a newline); empty if it failed.
    pub rows: String,
    pub result: Result<Ranked, Failed>,
}

/// One shard's outcomes and what identifies the sweep they belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shard {
    pub sweep: String,
    /// The base experiment as `sweep.md` names it.
    pub base: String,
    pub keys: Vec<String>,
    pub settings: usize,
    pub fingerprint: String,
    pub vfmbench_version: String,
    /// `[K, N]`: this is shard K of N (1-based).
    pub shard: [usize; 2],
    pub outcomes: Vec<SettingOutcome>,
}

/// Run every setting of `sweep`; `on_setting(index)` is called after each.
/// Errors: a setting that cannot be built (the files changed since `load`
/// checked them) or the built-in paper tables unreadable; a setting that fails
/// to run is not an error (see [`Failed`]).
pub fn run(sweep: &Sweep, on_setting: &dyn Fn(usize)) -> Result<SweepOutcome, String> {
    let outcomes = run_settings(sweep, |_| true, on_setting)?;
    Ok(assemble(&sweep.name, &sweep.base.display().to_string(), &sweep.keys, sweep.settings.len(), outcomes))
}

/// Run shard `k` of `n` (1-based): the settings whose index is ≡ k − 1 (mod n).
pub fn run_shard(sweep: &Sweep, k: usize, n: usize, on_setting: &dyn Fn(usize)) -> Result<Shard, String> {
    if n == 0 || k == 0 || k > n || n > super::MAX_SETTINGS {
        return Err(format!("--shard {k}/{n}: must be K/N with 1 <= K <= N <= {}", super::MAX_SETTINGS));
    }
    let outcomes = run_settings(sweep, |i| i % n == k - 1, on_setting)?;
    Ok(Shard {
        sweep: sweep.name.clone(),
        base: sweep.base.display().to_string(),
        keys: sweep.keys.clone(),
        settings: sweep.settings.len(),
        fingerprint: sweep.fingerprint.clone(),
        vfmbench_version: env!("CARGO_PKG_VERSION").to_string(),
        shard: [k, n],
        outcomes,
    })
}

/// Check that `shards` are all the shards of one sweep, each once, and
/// assemble them as a single run would. `names[i]` names `shards[i]` in errors.
pub fn merge(shards: &[Shard], names: &[String]) -> Result<SweepOutcome, String> {
    let Some(first) = shards.first() else { return Err("no shard files given".into()) };
    let n = first.shard[1];
    // The files are input: bound what they can make us allocate or write.
    if n == 0 || n > super::MAX_SETTINGS || first.settings > super::MAX_SETTINGS {
        return Err(format!("{}: shard of {n} over {} settings; at most {} of either", names[0], first.settings, super::MAX_SETTINGS));
    }
    if !crate::check::valid_name(&first.sweep) {
        return Err(format!("{}: sweep name {:?} cannot name a results folder ({})", names[0], first.sweep, crate::check::NAME_RULE));
    }
    let mut seen: Vec<Option<&str>> = vec![None; n];
    for (s, name) in shards.iter().zip(names) {
        let same = s.sweep == first.sweep && s.fingerprint == first.fingerprint && s.keys == first.keys && s.settings == first.settings && s.base == first.base;
        if !same {
            return Err(format!(
                "{name}: shard of sweep `{}` (fingerprint {}), but {} is of `{}` ({}): not the same sweep file and base",
                s.sweep,
                &s.fingerprint[..12.min(s.fingerprint.len())],
                names[0],
                first.sweep,
                &first.fingerprint[..12.min(first.fingerprint.len())]
            ));
        }
        if s.vfmbench_version != first.vfmbench_version {
            return Err(format!(
                "{name}: written by vfmbench {}, but {} by {}: rerun the shards with one version",
                s.vfmbench_version, names[0], first.vfmbench_version
            ));
        }
        let [k, kn] = s.shard;
        if kn != n || k == 0 || k > n {
            return Err(format!("{name}: shard {k}/{kn}, but {} is one of {n}", names[0]));
        }
        if let Some(other) = seen[k - 1] {
            return Err(format!("{name}: shard {k}/{n} is given twice (also {other})"));
        }
        seen[k - 1] = Some(name);
        if let Some(o) = s.outcomes.iter().find(|o| o.index % n != k - 1 || o.index >= s.settings) {
            return Err(format!("{name}: setting {} does not belong to shard {k}/{n}", o.index));
        }
    }
    let missing: Vec<String> = seen.iter().enumerate().filter(|(_, s)| s.is_none()).map(|(k, _)| format!("{}/{n}", k + 1)).collect();
    if !missing.is_empty() {
        return Err(format!("missing shard(s) {} of sweep `{}`", missing.join(", "), first.sweep));
    }
    let mut outcomes: Vec<SettingOutcome> = shards.iter().flat_map(|s| s.outcomes.iter().cloned()).collect();
    outcomes.sort_by_key(|o| o.index);
    for (i, o) in outcomes.iter().enumerate() {
        if o.index != i {
            return Err(format!("sweep `{}`: setting {i} is missing from the shards or given twice", first.sweep));
        }
    }
    if outcomes.len() != first.settings {
        return Err(format!("sweep `{}`: the shards hold {} of its {} settings", first.sweep, outcomes.len(), first.settings));
    }
    Ok(assemble(&first.sweep, &first.base, &first.keys, first.settings, outcomes))
}

/// The settings `pick` selects, in index order, each run and recorded.
fn run_settings(sweep: &Sweep, pick: impl Fn(usize) -> bool, on_setting: &dyn Fn(usize)) -> Result<Vec<SettingOutcome>, String> {
    let paper = published_r2()?;
    let mut outcomes = Vec::new();
    let mut cache: Option<(String, Dataset, DatasetInfo)> = None;
    // One setting at a time: each is rebuilt from its index (load checked them all).
    for index in (0..sweep.settings.len()).filter(|&i| pick(i)) {
        let st = sweep.settings.get(index)?;
        let outcome = match run_setting(&st, &mut cache) {
            Ok(out) => {
                let mut rows = String::new();
                let ranked = add_rows(&mut rows, &st, &out, &paper);
                SettingOutcome { index, rows, result: Ok(ranked) }
            }
            Err(error) => SettingOutcome { index, rows: String::new(), result: Err(Failed { index, values: shown(&st), error }) },
        };
        outcomes.push(outcome);
        on_setting(index);
    }
    Ok(outcomes)
}

/// `sweep.csv` and `sweep.md` from the outcomes of every setting, in index order.
pub fn assemble(name: &str, base: &str, keys: &[String], settings: usize, outcomes: Vec<SettingOutcome>) -> SweepOutcome {
    let mut csv = String::from("setting,seed");
    for k in keys {
        let _ = write!(csv, ",{k}");
    }
    csv.push_str(",target,model,r2,mae,rmse,fit_s,predict_s,r2_paper,delta_r2\n");
    let (mut ranked, mut failed) = (Vec::new(), Vec::new());
    for o in outcomes {
        csv.push_str(&o.rows);
        match o.result {
            Ok(r) => ranked.push(r),
            Err(f) => failed.push(f),
        }
    }
    ranked.sort_by(|a, b| a.rms_delta.total_cmp(&b.rms_delta));
    let md = markdown(name, base, settings, &ranked, &failed);
    SweepOutcome { csv, md, ranked, failed }
}

/// Published R² by (target, run entry name), for the entries the tolerance file maps.
fn published_r2() -> Result<BTreeMap<(String, String), f64>, String> {
    let tol = Tolerances::builtin()?;
    let mut paper = BTreeMap::new();
    for t in &published_tables()? {
        for row in &t.rows {
            if let Some(model) = tol.compare.get(&row.model) {
                paper.insert((t.target.name().to_string(), model.clone()), row.r2);
            }
        }
    }
    Ok(paper)
}

/// Run one setting, reusing the cached dataset when seed, source and features match.
fn run_setting(st: &Setting, cache: &mut Option<(String, Dataset, DatasetInfo)>) -> Result<RunOutput, String> {
    let exp = &st.experiment;
    let key = serde_json::to_string(&(exp.seed, &exp.source, &exp.geometry, &exp.features)).map_err(|e| e.to_string())?;
    let (_, data, info) = match cache.take() {
        Some(hit) if hit.0 == key => cache.insert(hit),
        _ => {
            let (d, i) = experiment_dataset(exp, &|| {}).map_err(|e| chain(&e))?;
            cache.insert((key, d, i))
        }
    };
    eval::run(exp, data, info.clone(), &|_| {}).map_err(|e| chain(&e))
}

/// `key=value, …` of a setting.
fn shown(st: &Setting) -> String {
    st.values.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ")
}

/// An error and its sources joined by ": " (as `anyhow`'s `{:#}`).
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let _ = write!(s, ": {c}");
        cur = c.source();
    }
    s
}

/// Append a setting's rows to `csv`; its ranking figures.
fn add_rows(csv: &mut String, st: &Setting, out: &RunOutput, paper: &BTreeMap<(String, String), f64>) -> Ranked {
    // A value holding a comma (a list) keeps its column: commas become semicolons.
    let vals: Vec<String> = st.values.iter().map(|(_, v)| v.to_string().replace(',', ";")).collect();
    let (mut worst, mut sq, mut n) = (0.0f64, 0.0f64, 0usize);
    for r in &out.record.results {
        let p = paper.get(&(r.target.clone(), r.model.clone())).copied();
        let d = p.map(|p| r.holdout.r2 - p);
        if let Some(d) = d {
            worst = worst.max(d.abs());
            sq += d * d;
            n += 1;
        }
        let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        let h = &r.holdout;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            st.index,
            st.experiment.seed,
            vals.join(","),
            r.target,
            r.model,
            h.r2,
            h.mae,
            h.rmse,
            r.fit_s,
            r.predict_s,
            opt(p),
            opt(d)
        );
    }
    let rms_delta = if n > 0 { (sq / n as f64).sqrt() } else { f64::NAN };
    Ranked { index: st.index, values: shown(st), max_abs_delta: worst, rms_delta, cells: n }
}

fn markdown(name: &str, base: &str, settings: usize, ranked: &[Ranked], failed: &[Failed]) -> String {
    let mut md = format!(
        "# Sweep `{}`\n\nBase experiment: `{}`. {} settings. ΔR² = ours − published, over the cells `paper_tables/tolerances.yaml` compares.\n\n| setting | values | max abs ΔR² | RMS ΔR² | cells |\n|---:|---|---:|---:|---:|\n",
        name, base, settings
    );
    for r in ranked {
        let _ = writeln!(md, "| {} | {} | {:.4} | {:.4} | {} |", r.index, r.values, r.max_abs_delta, r.rms_delta, r.cells);
    }
    if !failed.is_empty() {
        let _ = writeln!(md, "\n## Settings that could not run\n");
        for f in failed {
            let _ = writeln!(md, "- setting {} ({}): {}", f.index, f.values, f.error);
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("outer")]
    struct Outer(#[source] Inner);
    #[derive(Debug, thiserror::Error)]
    #[error("inner")]
    struct Inner;

    fn shard(k: usize, n: usize, settings: usize, indices: &[usize]) -> Shard {
        let outcomes = indices
            .iter()
            .map(|&index| SettingOutcome {
                index,
                rows: format!("{index},1,v,x,knn,0.5,0.1,0.2,0,0,,\n"),
                result: Ok(Ranked { index, values: format!("k={index}"), max_abs_delta: 0.0, rms_delta: f64::NAN, cells: 0 }),
            })
            .collect();
        Shard {
            sweep: "s".into(),
            base: "b.yaml".into(),
            keys: vec!["k".into()],
            settings,
            fingerprint: "f".repeat(64),
            vfmbench_version: "1".into(),
            shard: [k, n],
            outcomes,
        }
    }

    #[test]
    fn merge_assembles_in_index_order_and_refuses_what_does_not_fit() {
        let names: Vec<String> = (1..=3).map(|k| format!("s{k}.json")).collect();
        // 5 settings in 2 shards, given in either order: one table, rows by index.
        let (a, b) = (shard(1, 2, 5, &[0, 2, 4]), shard(2, 2, 5, &[1, 3]));
        let one = merge(&[b.clone(), a.clone()], &names).unwrap();
        let rows: Vec<&str> = one.csv.lines().skip(1).map(|l| &l[..1]).collect();
        assert_eq!(rows, ["0", "1", "2", "3", "4"]);
        assert_eq!(one.csv, merge(&[a.clone(), b.clone()], &names).unwrap().csv);
        let err = |shards: &[Shard]| merge(shards, &names).unwrap_err();
        assert!(err(&[shard(1, 2, 5, &[0, 1]), b.clone()]).contains("setting 1 does not belong to shard 1/2"));
        assert!(err(&[a.clone(), shard(2, 2, 5, &[1])]).contains("setting 3 is missing from the shards or given twice"));
        assert!(err(&[shard(1, 2, 5, &[0, 2]), b.clone()]).contains("the shards hold 4 of its 5 settings"));
        assert!(err(&[a.clone(), shard(2, 3, 5, &[1, 3])]).contains("shard 2/3, but s1.json is one of 2"));
        assert!(err(&[shard(1, usize::MAX, 5, &[])]).contains("at most 10000"));
        assert!(err(&[]).contains("no shard files given"));
        let mut other = b.clone();
        other.keys = vec!["j".into()];
        assert!(err(&[a.clone(), other]).contains("not the same sweep file and base"));
        // NaN figures survive the shard file.
        let back: Shard = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        assert!(matches!(&back.outcomes[0].result, Ok(r) if r.rms_delta.is_nan()));
    }

    #[test]
    fn an_error_chain_is_joined_as_anyhow_shows_it() {
        assert_eq!(chain(&Outer(Inner)), "outer: inner");
        assert_eq!(format!("{:#}", anyhow::Error::new(Outer(Inner))), "outer: inner");
    }
}
