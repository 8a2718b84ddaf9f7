//! `vfmbench simulate FILE`: simulate an experiment's dataset (`generate`) and
//! write it as CSV (`dataset`), with the simulation's figures on stdout.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};

use crate::config::Source;
use crate::generate;
use crate::rng::SeedTree;

use super::shared::{bar, load_experiment};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment YAML, or a bare name looked up in experiments/.
    file: String,
    /// Where to write the dataset CSV.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
}

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    let exp = load_experiment(&a.file)?;
    let Source::Simulate(sim) = &exp.source else {
        bail!("experiment `{}` reads an existing dataset (`dataset:`); there is nothing to simulate", exp.name);
    };
    let t0 = Instant::now();
    let pb = bar(sim.flights.count as u64, quiet, "simulate");
    let sim = generate::simulate(&SeedTree::new(exp.seed), sim, &exp.features, &|| pb.inc(1)).context("simulation failed")?;
    pb.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let out = a.out.unwrap_or_else(|| PathBuf::from("data").join(format!("{}.csv", exp.name)));
    sim.dataset.write_csv(&out).with_context(|| format!("writing {}", out.display()))?;
    let s = &sim.stats;
    say!(
        "{}: {} frames with a marker ({} simulated in {} flights, {} observed, {} contributing; {:.2} markers per row) in {:.2} s",
        out.display(),
        s.samples,
        s.frames_simulated,
        s.flights,
        s.frames_observed,
        s.flights_contributing,
        s.markers_per_row,
        secs
    );
    say!("sha256 {}", sim.dataset.sha256());
    Ok(ExitCode::SUCCESS)
}
