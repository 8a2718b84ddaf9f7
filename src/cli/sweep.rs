//! `vfmbench sweep FILE`: load and check every setting (`sweep::load`), run them
//! (`sweep::run`), write `sweep.csv` and `sweep.md` atomically, print the five
//! best settings and the ones that could not run. With `--shard K/N`, run a
//! deterministic 1/N of the settings and write `<results>/<name>-shards/shard-K-of-N.json`;
//! `vfmbench sweep merge SHARD…` checks the shards and writes the tables a
//! single run would.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};

use crate::io::{write_atomic, write_dir_atomic};
use crate::sweep::{self, run::Shard, run::SweepOutcome};

use super::shared::bar;

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    /// Sweep YAML (see src/sweep/mod.rs; e.g. experiments/sweeps/calibration_2.yaml).
    #[arg(required = true)]
    file: Option<PathBuf>,
    /// Results root.
    #[arg(long, value_name = "DIR", default_value = "results")]
    results: PathBuf,
    /// Run only shard K of N (1-based: the settings whose index is K-1 modulo N)
    /// and write its outcomes to <results>/<name>-shards/shard-K-of-N.json.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    #[command(subcommand)]
    merge: Option<Merge>,
}

#[derive(Debug, clap::Subcommand)]
enum Merge {
    /// Check that the shard files are all N shards of one sweep (same sweep and
    /// base files, same vfmbench version, each shard once) and write
    /// <results>/<name>/sweep.csv and sweep.md as a single run would.
    Merge {
        /// Shard files written by `sweep FILE --shard K/N`.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Results root.
        #[arg(long, value_name = "DIR", default_value = "results")]
        results: PathBuf,
    },
}

/// `K/N` with 1 ≤ K ≤ N.
fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let parsed = s.split_once('/').and_then(|(k, n)| Some((k.trim().parse::<usize>().ok()?, n.trim().parse::<usize>().ok()?)));
    match parsed {
        Some((k, n)) if 1 <= k && k <= n => Ok((k, n)),
        _ => bail!("--shard {s:?}: must be K/N with whole numbers 1 <= K <= N (e.g. --shard 2/8)"),
    }
}

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    if let Some(Merge::Merge { shards, results }) = a.merge {
        return merge(&shards, &results);
    }
    let Some(file) = a.file else { bail!("sweep: give a sweep file, or `sweep merge SHARD...`") };
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let sw = sweep::load(&file).map_err(anyhow::Error::msg)?;
    let todo = shard.map_or(sw.settings.len(), |(k, n)| (sw.settings.len() + n - k) / n);
    let pb = bar(todo as u64, quiet, "sweep");
    let tick = |i: usize| {
        pb.set_message(format!("setting {i}"));
        pb.inc(1);
    };
    if let Some((k, n)) = shard {
        let out = sweep::run::run_shard(&sw, k, n, &tick).map_err(anyhow::Error::msg)?;
        pb.finish_and_clear();
        let path = a.results.join(format!("{}-shards", sw.name)).join(format!("shard-{k}-of-{n}.json"));
        let json = serde_json::to_string_pretty(&out)? + "\n";
        write_atomic(&path, json.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        let failed = out.outcomes.iter().filter(|o| o.result.is_err()).count();
        say!("{}: shard {k}/{n}, {} setting(s) ({failed} could not run)", path.display(), out.outcomes.len());
        return Ok(ExitCode::SUCCESS);
    }
    let out = sweep::run::run(&sw, &tick).map_err(anyhow::Error::msg)?;
    pb.finish_and_clear();
    finish(&a.results.join(&sw.name), out)
}

fn merge(files: &[PathBuf], results: &std::path::Path) -> Result<ExitCode> {
    let mut shards: Vec<Shard> = Vec::with_capacity(files.len());
    for f in files {
        let text = std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
        let s: Shard = serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: not a vfmbench sweep shard: {e}", f.display()))?;
        shards.push(s);
    }
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    let out = sweep::run::merge(&shards, &names).map_err(anyhow::Error::msg)?;
    finish(&results.join(&shards[0].sweep), out)
}

/// Write the two tables atomically, then say what ran.
fn finish(dir: &std::path::Path, out: SweepOutcome) -> Result<ExitCode> {
    write_dir_atomic(dir, &[("sweep.csv".into(), out.csv.into_bytes()), ("sweep.md".into(), out.md.into_bytes())])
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
