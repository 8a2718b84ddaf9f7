//! `vfmbench sweep FILE`: load and check every setting (`sweep::load`), run them
//! (`sweep::run::run`), write `sweep.csv` and `sweep.md` atomically, print the
//! five best settings and the ones that could not run.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};

use crate::io::write_dir_atomic;
use crate::sweep;

use super::shared::bar;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sweep YAML (see src/sweep/mod.rs; e.g. experiments/sweeps/calibration_2.yaml).
    file: PathBuf,
    /// Results root.
    #[arg(long, value_name = "DIR", default_value = "results")]
    results: PathBuf,
}

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    let sw = sweep::load(&a.file).map_err(anyhow::Error::msg)?;
    let pb = bar(sw.settings.len() as u64, quiet, "sweep");
    let out = sweep::run::run(&sw, &|i| {
        pb.set_message(format!("setting {i}"));
        pb.inc(1);
    })
    .map_err(anyhow::Error::msg)?;
    pb.finish_and_clear();
    let dir = a.results.join(&sw.name);
    write_dir_atomic(&dir, &[("sweep.csv".into(), out.csv.into_bytes()), ("sweep.md".into(), out.md.into_bytes())])
        .with_context(|| format!("writing {}", dir.display()))?;
    for r in out.ranked.iter().take(5) {
        say!("setting {:>3}: RMS ΔR² {:.4}, max {:.4} over {} cells — {}", r.index, r.rms_delta, r.max_abs_delta, r.cells, r.values);
    }
    for f in &out.failed {
        warn!("setting {} ({}) could not run: {}", f.index, f.values, f.error);
    }
    say!("results: {}", dir.display());
    Ok(ExitCode::SUCCESS)
}
