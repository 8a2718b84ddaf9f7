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

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::dataset::Dataset;
use crate::eval::{self, record::DatasetInfo, RunOutput};
use crate::generate::source::experiment_dataset;
use crate::report::paper::{published_tables, Tolerances};

use super::{Setting, Sweep};

/// A setting's place in the ranking.
#[derive(Debug, Clone, PartialEq)]
pub struct Ranked {
    pub index: usize,
    /// `key=value, …` in key order.
    pub values: String,
    /// Largest |ours − published| over the compared cells.
    pub max_abs_delta: f64,
    pub rms_delta: f64,
    /// Compared cells (NaN RMS when none).
    pub cells: usize,
}

/// A setting that could not run.
#[derive(Debug, Clone, PartialEq)]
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

/// Run every setting of `sweep`; `on_setting(index)` is called after each.
/// Errors: a setting that cannot be built (the files changed since `load`
/// checked them) or the built-in paper tables unreadable; a setting that fails
/// to run is not an error (see [`Failed`]).
pub fn run(sweep: &Sweep, on_setting: &dyn Fn(usize)) -> Result<SweepOutcome, String> {
    let paper = published_r2()?;
    let mut csv = String::from("setting,seed");
    for k in &sweep.keys {
        let _ = write!(csv, ",{k}");
    }
    csv.push_str(",target,model,r2,mae,rmse,fit_s,predict_s,r2_paper,delta_r2\n");
    let mut ranked = Vec::new();
    let mut failed = Vec::new();
    let mut cache: Option<(String, Dataset, DatasetInfo)> = None;
    // One setting at a time: each is rebuilt from its index (load checked them all).
    for st in sweep.settings.iter() {
        let st = st?;
        match run_setting(&st, &mut cache) {
            Ok(out) => ranked.push(add_rows(&mut csv, &st, &out, &paper)),
            Err(error) => failed.push(Failed { index: st.index, values: shown(&st), error }),
        }
        on_setting(st.index);
    }
    ranked.sort_by(|a, b| a.rms_delta.total_cmp(&b.rms_delta));
    let md = markdown(sweep, &ranked, &failed);
    Ok(SweepOutcome { csv, md, ranked, failed })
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
    let key = serde_json::to_string(&(exp.seed, &exp.source, &exp.features)).map_err(|e| e.to_string())?;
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

fn markdown(sweep: &Sweep, ranked: &[Ranked], failed: &[Failed]) -> String {
    let mut md = format!(
        "# Sweep `{}`\n\nBase experiment: `{}`. {} settings. ΔR² = ours − published, over the cells `paper_tables/tolerances.yaml` compares.\n\n| setting | values | max abs ΔR² | RMS ΔR² | cells |\n|---:|---|---:|---:|---:|\n",
        sweep.name,
        sweep.base.display(),
        sweep.settings.len()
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

    #[test]
    fn an_error_chain_is_joined_as_anyhow_shows_it() {
        assert_eq!(chain(&Outer(Inner)), "outer: inner");
        assert_eq!(format!("{:#}", anyhow::Error::new(Outer(Inner))), "outer: inner");
    }
}
