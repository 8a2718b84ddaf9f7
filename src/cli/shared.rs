//! What the subcommands share: stdout that survives a closed pipe (`say!`,
//! [`StdoutClosed`]), stderr that never panics (`warn!`), progress bars, and
//! the lookup of an experiment argument.
//!
//! Must not: hold a subcommand's own logic.

use std::io::{self, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};

use crate::config::{self, Experiment};

/// The reader of stdout went away (EPIPE): not a failure; the command stops printing.
#[derive(Debug, thiserror::Error)]
#[error("stdout was closed by its reader")]
pub struct StdoutClosed;

/// Write one line to stdout; a closed pipe becomes [`StdoutClosed`], any other
/// failure (a full disk behind `>`) an error that says it was stdout.
pub(crate) fn say_line(args: std::fmt::Arguments) -> Result<()> {
    let mut out = io::stdout().lock();
    match writeln!(out, "{args}") {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Err(StdoutClosed.into()),
        Err(e) => Err(anyhow::Error::new(e).context("writing to stdout")),
    }
}

/// Whether `e` (or anything in its chain) is a closed stdout.
pub fn is_stdout_closed(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<StdoutClosed>())
}

/// A progress bar on stderr, hidden with `--quiet`.
pub(crate) fn bar(len: u64, quiet: bool, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>10} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// An experiment argument: an existing path, else `experiments/<arg>[.yaml]`.
pub fn resolve_experiment(arg: &str) -> Result<PathBuf> {
    let direct = PathBuf::from(arg);
    if direct.is_file() {
        return Ok(direct);
    }
    let mut tried = vec![direct.display().to_string()];
    if !arg.contains('/') && !arg.contains('\\') {
        for cand in [Path::new("experiments").join(arg), Path::new("experiments").join(format!("{arg}.yaml"))] {
            if cand.is_file() {
                return Ok(cand);
            }
            tried.push(cand.display().to_string());
        }
    }
    bail!("no experiment file {arg:?} (looked for: {})", tried.join(", "))
}

/// Find and load (parse and check) an experiment argument.
pub(crate) fn load_experiment(arg: &str) -> Result<Experiment> {
    let path = resolve_experiment(arg)?;
    Ok(config::load(&path)?)
}
