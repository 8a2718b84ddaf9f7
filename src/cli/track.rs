//! `vfmbench track FILE [--results DIR]`: the tracking run of issue 13 —
//! load the experiment (it must have a `tracking:` section), run
//! `generate::source::experiment_dataset` and `eval::tracking::track`, write `<results>/tracking/` atomically
//! (`report::tracking`), print the summary and the wall times.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};

use crate::eval::tracking::track;
use crate::generate::source::experiment_dataset;
use crate::io::write_dir_atomic;
use crate::rng::SeedTree;
use crate::sim::Warehouse;

use super::shared::load_experiment;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment YAML with a `tracking:` section (e.g. experiments/tracking.yaml).
    file: String,
    /// Results root; the run writes <DIR>/tracking/.
    #[arg(long, value_name = "DIR", default_value = "results")]
    results: PathBuf,
}

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    let t0 = Instant::now();
    let exp = load_experiment(&a.file)?;
    let Some(tc) = exp.tracking.clone() else { bail!("{}: has no `tracking:` section; see experiments/tracking.yaml", a.file) };
    let stage = |s: &str| {
        if !quiet {
            warn!("track: {s}");
        }
    };
    stage("simulating the dataset");
    let t1 = Instant::now();
    let (data, info) = experiment_dataset(&exp, &|| {}).with_context(|| format!("simulating {}", a.file))?;
    let r = track(&exp, &data, info, t1.elapsed().as_secs_f64(), &stage).with_context(|| format!("tracking {}", a.file))?;
    let world = exp.sim().and_then(|s| Warehouse::build(&s.world, &mut SeedTree::new(exp.seed).stream("sim/world")).ok());
    let files = crate::report::tracking::files(&r, &tc, world.as_ref(), &exp.name).map_err(anyhow::Error::msg)?;
    let dir = a.results.join("tracking");
    write_dir_atomic(&dir, &files).with_context(|| format!("writing {}", dir.display()))?;
    say!("{} routes, {} frames, {:.0} s of flight", r.routes, r.frames, r.route_seconds);
    for row in &r.summary {
        say!(
            "{:>16} {:>6}: median {:.3} m, p95 {:.3} m, max {:.3} m, yaw {:.2}°, NEES {:.2}",
            row.fix_source,
            row.method,
            row.error_m.median,
            row.error_m.p95,
            row.error_m.max,
            row.yaw_median_deg,
            row.mean_nees
        );
    }
    say!("wall time: dataset {:.1} s, models {:.1} s, tracking {:.1} s, total {:.1} s", r.dataset_s, r.models_s, r.tracking_s, t0.elapsed().as_secs_f64());
    say!("results: {}", dir.display());
    Ok(ExitCode::SUCCESS)
}
