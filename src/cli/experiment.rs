//! `vfmbench experiment FILE`: simulate (or load) the dataset, fit and evaluate
//! every model on every target (`eval::run`), write `results/<name>/`
//! (`report::write_run`), then the report, then the console summary.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};

use crate::eval;
use crate::generate::source::experiment_dataset;
use crate::report;

use super::shared::{bar, load_experiment, resolve_experiment};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment YAML, or a bare name looked up in experiments/.
    file: String,
    /// Results root (overrides `outputs.dir`).
    #[arg(long, value_name = "DIR")]
    results: Option<PathBuf>,
    /// Do not write report.md, report.csv and plots/ after the run (the same
    /// as `vfmbench report` with the built-in tolerances).
    #[arg(long)]
    no_report: bool,
}

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    let mut exp = match load_experiment(&a.file) {
        Ok(e) => e,
        // A valid inventory file (a top-level `count:`) is `vfmbench count`'s: say so.
        Err(e) => match resolve_experiment(&a.file).map(|p| (std::fs::read_to_string(&p).unwrap_or_default(), crate::config::inventory::load(&p))) {
            Ok((text, Ok(_))) if text.lines().any(|l| l.starts_with("count:")) => {
                bail!("{}: is an inventory file (a `count:` section), not an experiment; run `vfmbench count {}`", a.file, a.file)
            }
            _ => return Err(e),
        },
    };
    // A tracking experiment's results folder is `results/tracking/` too: the
    // run would overwrite `vfmbench track`'s files with another kind of run.
    if exp.tracking.is_some() {
        bail!(
            "{}: is a tracking experiment (it has a `tracking:` section); run `vfmbench track {}` — `experiment` would write {} over the tracking results",
            a.file,
            a.file,
            exp.results_dir().display()
        );
    }
    if let Some(r) = a.results {
        exp.outputs.dir = r;
    }
    let flights = match &exp.source {
        crate::config::Source::Simulate(sim) => sim.flights.count as u64,
        crate::config::Source::Dataset(_) => 0,
    };
    let pb = bar(flights, quiet || flights == 0, "simulate");
    let (data, info) = experiment_dataset(&exp, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let fits_per_model = 1 + exp.protocol.cv_folds;
    let pb = bar((exp.targets.len() * exp.models.len() * fits_per_model) as u64, quiet, "fit");
    let out = eval::run(&exp, &data, info, &|what| {
        pb.set_message(what.to_string());
        pb.inc(1);
    })?;
    pb.finish_and_clear();
    let dir = exp.results_dir();
    let preds = exp.outputs.predictions.then_some((&out.predictions, &data));
    report::write_run(&dir, &out.record, preds).with_context(|| format!("writing results to {}", dir.display()))?;
    // The run itself is complete and on disk; the report is written next, before
    // anything is printed, so a closed stdout cannot cost it. A report that cannot
    // be written is said, and `vfmbench report` can retry it.
    let report = (!a.no_report).then(|| report::build::load_tolerances(None).and_then(|tol| report::build::write_report(&dir, &tol, None, None)));
    print_summary(&out.record)?;
    say!("results: {}", dir.display());
    match report {
        None => {}
        Some(Ok(w)) if w.failures.is_empty() => say!("report: {} — every compared R² is within tolerance", dir.join("report.md").display()),
        Some(Ok(w)) => say!("report: {} — {} cell(s) outside tolerance or missing", dir.join("report.md").display(), w.failures.len()),
        Some(Err(e)) => warn!("warning: report not written: {e}"),
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(rec: &eval::RunRecord) -> Result<()> {
    say!(
        "{} — {} rows ({} train / {} test), {} features, dataset sha256 {}",
        rec.name,
        rec.dataset.rows,
        rec.protocol.n_train,
        rec.protocol.n_test,
        rec.dataset.features,
        &rec.dataset.sha256[..12]
    );
    say!("{:<6} {:<22} {:>8} {:>10} {:>10} {:>9} {:>10} {:>18}", "target", "model", "R²", "MAE", "RMSE", "fit s", "predict s", "CV R² (mean±std)");
    for r in &rec.results {
        let cv = match (r.cv_r2_mean, r.cv_r2_std) {
            (Some(m), Some(s)) => format!("{m:.4} ± {s:.4}"),
            _ => "-".to_string(),
        };
        say!(
            "{:<6} {:<22} {:>8.4} {:>10.4} {:>10.4} {:>9.3} {:>10.4} {:>18}",
            r.target,
            r.model,
            r.holdout.r2,
            r.holdout.mae,
            r.holdout.rmse,
            r.fit_s,
            r.predict_s,
            cv
        );
    }
    Ok(())
}
