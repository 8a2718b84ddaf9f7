//! `vfmbench report DIR`: set a run beside the paper's tables (and optionally
//! another run, and a tracking run's Table 6 row) — `report::build::write_report`
//! — and say what was written.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use crate::report::build::{load_tolerances, write_report};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run folder, e.g. results/paper.
    dir: PathBuf,
    /// Tolerance file (default: the built-in paper_tables/tolerances.yaml).
    #[arg(long, value_name = "FILE")]
    tolerances: Option<PathBuf>,
    /// Another run folder to set beside this one (e.g. results/paper for
    /// results/paper_rendered: projected vs rendered R²).
    #[arg(long, value_name = "DIR")]
    baseline: Option<PathBuf>,
    /// A tracking run folder (`vfmbench track`'s, e.g. results/tracking): Table 6
    /// gains its fused "ArUco and IMU" row, read from its summary.csv.
    #[arg(long, value_name = "DIR")]
    tracking: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let tol = load_tolerances(a.tolerances.as_deref()).map_err(anyhow::Error::msg)?;
    let w = write_report(&a.dir, &tol, a.baseline.as_deref(), a.tracking.as_deref()).map_err(anyhow::Error::msg)?;
    say!("{}: wrote {}", a.dir.display(), w.files.join(", "));
    if w.failures.is_empty() {
        say!("every compared R² is within tolerance");
    } else {
        say!("{} cell(s) outside tolerance or missing (see report.md; `vfmbench verify` exits 1)", w.failures.len());
    }
    Ok(ExitCode::SUCCESS)
}
