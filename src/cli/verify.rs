//! `vfmbench verify DIR`: compare a run with the paper's Tables 2–5
//! (`report::build::comparison`); exit 0 when every compared R² is within
//! tolerance, 1 otherwise. The exit code is the verdict, kept even when the
//! reader closes stdout early.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};

use crate::report::build::{comparison, load_tolerances};
use crate::report::compare::Comparison;

use super::shared::is_stdout_closed;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run folder, e.g. results/paper.
    dir: PathBuf,
    /// Tolerance file (default: the built-in paper_tables/tolerances.yaml).
    #[arg(long, value_name = "FILE")]
    tolerances: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let tol = load_tolerances(a.tolerances.as_deref()).map_err(anyhow::Error::msg)?;
    let (_, cmp) = comparison(&a.dir, &tol).map_err(anyhow::Error::msg)?;
    if cmp.cells.is_empty() {
        bail!("{}: the run has no target that the paper's Tables 2-5 report", a.dir.display());
    }
    let failures = cmp.failures();
    let code = if failures.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) };
    match print_verdict(&cmp, &failures) {
        Err(e) if is_stdout_closed(&e) => Ok(code),
        Err(e) => Err(e),
        Ok(()) => Ok(code),
    }
}

fn print_verdict(cmp: &Comparison, failures: &[String]) -> Result<()> {
    for c in &cmp.cells {
        let status = match c.within() {
            Some(true) => "ok  ",
            Some(false) => "FAIL",
            None => "MISS",
        };
        let ours = c.ours.as_ref().map_or("   -  ".to_string(), |o| format!("{:.4}", o.holdout.r2));
        say!("{status} table {} {:<4} {:<9} R² {ours} vs {:.3} (±{})", c.table, c.target.name(), c.paper.model, c.paper.r2, c.tolerance);
    }
    if failures.is_empty() {
        say!("verify: {} cells within tolerance", cmp.cells.len());
    } else {
        for f in failures {
            warn!("verify: {f}");
        }
        warn!("verify: {} of {} checks failed", failures.len(), cmp.cells.len());
    }
    Ok(())
}
