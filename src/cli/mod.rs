//! Command-line interface: one file per subcommand, each a thin adapter from
//! its arguments to a library call and a printout; `shared` holds what they
//! share (stdout/stderr handling, progress bars, experiment lookup). The only
//! place that decides what goes to stdout/stderr.
//!
//! Console output never decides what is written to disk: each command writes its
//! files first and prints afterwards. A reader that closes stdout early
//! (`| head -1`) ends the command quietly with exit 0, as ripgrep does — except
//! `verify`, whose exit code is its verdict and is kept. Nothing panics on a
//! closed stdout or stderr.
//!
//! Adding a subcommand: a file here with its `Args` (clap) and `run`, one
//! variant in [`Cmd`], one arm in [`main`].

use std::ffi::OsString;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};

/// `println!` that returns `Err(StdoutClosed)` instead of panicking on a closed pipe.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::shared::say_line(format_args!($($arg)*))?
    };
}

/// `eprintln!` that ignores a closed stderr (there is nowhere left to say it).
macro_rules! warn {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

mod count;
mod count_flight;
mod detect;
mod experiment;
mod footage;
mod labels;
mod render;
mod report;
mod shared;
mod simulate;
mod sweep;
mod track;
mod verify;

pub use detect::DEFAULT_MAX_PIXELS;
pub use shared::{is_stdout_closed, resolve_experiment, StdoutClosed};

#[derive(Debug, Parser)]
#[command(
    name = "vfmbench",
    version,
    about = "Benchmark and reproduction harness for drone positioning with virtual fiducial markers (Ekici et al., Drones 2023)"
)]
struct Cli {
    /// Worker threads (default: all cores; RAYON_NUM_THREADS also works).
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    /// No progress bars.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run an experiment: simulate (or load) the dataset, fit and evaluate every
    /// model on every target, write results/<name>/.
    Experiment(experiment::Args),
    /// Set a run beside the paper's tables: write report.md, report.csv and plots/
    /// into its results folder (reads results only; never re-runs models).
    Report(report::Args),
    /// Exit 0 when every compared R² is within tolerance, 1 otherwise.
    Verify(verify::Args),
    /// Run every setting of a parameter sweep and record R² per setting
    /// (results/<name>/sweep.csv and sweep.md). At most 10,000 settings (grid
    /// combinations × seeds); every one is checked before the first runs.
    /// `--shard K/N` runs 1/N of them; `sweep merge` joins the shards.
    Sweep(sweep::Args),
    /// Render the drone camera's view for the first frames of an experiment's
    /// flights that show a marker: PNGs plus truth.json (ground-truth corners).
    Render(render::Args),
    /// Detect DICT_6X6_250 ArUco markers in PNG/JPEG images (rendered frames or
    /// real photos of printed markers).
    Detect(detect::Args),
    /// Decode the Code 128, QR Code and Data Matrix symbols in PNG/JPEG images
    /// (rendered frames, survey frames or photographs).
    Labels(labels::Args),
    /// Count the boxes on every rack from a survey (inventory file): both
    /// counters, scored against the world's ground truth, into results/<name>/.
    Count(count::Args),
    /// Simulate an experiment's dataset and write it as CSV.
    Simulate(simulate::Args),
    /// Write an experiment's camera as an OpenCV calibration YAML.
    Camera(footage::CameraArgs),
    /// Write an experiment's marker map (ids and world corners) as YAML or CSV.
    Map(footage::MapArgs),
    /// Real footage → dataset CSV: detect markers in images, undistort, build
    /// the paper's feature rows, join the ground-truth poses.
    Features(footage::FeaturesArgs),
    /// Track the held-out routes with fixes, IMU dead reckoning and the fused
    /// ESKF (an experiment with a `tracking:` section); write results/tracking/.
    Track(track::Args),
}

/// Entry point for the binary; returns the exit code on success.
pub fn main<I: IntoIterator<Item = OsString>>(args: I) -> Result<ExitCode> {
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(ExitCode::from(code));
        }
    };
    if let Some(n) = cli.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("setting up the thread pool")?;
    }
    let quiet = cli.quiet;
    let res = match cli.cmd {
        Cmd::Experiment(a) => experiment::run(a, quiet),
        Cmd::Simulate(a) => simulate::run(a, quiet),
        Cmd::Report(a) => report::run(a),
        Cmd::Sweep(a) => sweep::run(a, quiet),
        Cmd::Render(a) => render::run(a, quiet),
        Cmd::Detect(a) => detect::run(a),
        Cmd::Labels(a) => labels::run(a),
        Cmd::Count(a) => count::run(a, quiet),
        Cmd::Verify(a) => verify::run(a),
        Cmd::Camera(a) => footage::camera(a),
        Cmd::Map(a) => footage::map(a),
        Cmd::Features(a) => footage::features(a, quiet),
        Cmd::Track(a) => track::run(a, quiet),
    };
    match res {
        Err(e) if is_stdout_closed(&e) => Ok(ExitCode::SUCCESS),
        other => other,
    }
}
