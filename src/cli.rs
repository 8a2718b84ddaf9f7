//! Command-line interface: subcommands, experiment-file lookup, progress bars and
//! the console summary. The only place that decides what goes to stdout/stderr.
//!
//! Console output never decides what is written to disk: each command writes its
//! files first and prints afterwards. A reader that closes stdout early
//! (`| head -1`) ends the command quietly with exit 0, as ripgrep does — except
//! `verify`, whose exit code is its verdict and is kept. Nothing panics on a
//! closed stdout or stderr.

use std::ffi::OsString;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use crate::config::{self, Experiment, Source};
use crate::dataset::Dataset;
use crate::eval::{self, record::DatasetInfo};
use crate::features::FeatureEncoder;
use crate::generate::{self, SimOutput};
use crate::report;
use crate::rng::SeedTree;

/// The reader of stdout went away (EPIPE): not a failure; the command stops printing.
#[derive(Debug, thiserror::Error)]
#[error("stdout was closed by its reader")]
pub struct StdoutClosed;

/// Write one line to stdout; a closed pipe becomes [`StdoutClosed`], any other
/// failure (a full disk behind `>`) an error that says it was stdout.
fn say_line(args: std::fmt::Arguments) -> Result<()> {
    let mut out = io::stdout().lock();
    match writeln!(out, "{args}") {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Err(StdoutClosed.into()),
        Err(e) => Err(anyhow::Error::new(e).context("writing to stdout")),
    }
}

/// `println!` that returns `Err(StdoutClosed)` instead of panicking on a closed pipe.
macro_rules! say {
    ($($arg:tt)*) => {
        say_line(format_args!($($arg)*))?
    };
}

/// `eprintln!` that ignores a closed stderr (there is nowhere left to say it).
macro_rules! warn {
    ($($arg:tt)*) => {{
        let _ = writeln!(io::stderr().lock(), $($arg)*);
    }};
}

/// Whether `e` (or anything in its chain) is a closed stdout.
pub fn is_stdout_closed(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<StdoutClosed>())
}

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
    Experiment {
        /// Experiment YAML, or a bare name looked up in experiments/.
        file: String,
        /// Results root (overrides `outputs.dir`).
        #[arg(long, value_name = "DIR")]
        results: Option<PathBuf>,
        /// Do not write report.md, report.csv and plots/ after the run (the same
        /// as `vfmbench report` with the built-in tolerances).
        #[arg(long)]
        no_report: bool,
    },
    /// Set a run beside the paper's tables: write report.md, report.csv and plots/
    /// into its results folder (reads results only; never re-runs models).
    Report {
        /// A run folder, e.g. results/paper.
        dir: PathBuf,
        /// Tolerance file (default: the built-in paper_tables/tolerances.yaml).
        #[arg(long, value_name = "FILE")]
        tolerances: Option<PathBuf>,
        /// Another run folder to set beside this one (e.g. results/paper for
        /// results/paper_rendered: projected vs rendered R²).
        #[arg(long, value_name = "DIR")]
        baseline: Option<PathBuf>,
    },
    /// Exit 0 when every compared R² is within tolerance, 1 otherwise.
    Verify {
        /// A run folder, e.g. results/paper.
        dir: PathBuf,
        /// Tolerance file (default: the built-in paper_tables/tolerances.yaml).
        #[arg(long, value_name = "FILE")]
        tolerances: Option<PathBuf>,
    },
    /// Run every setting of a parameter sweep and record R² per setting
    /// (results/<name>/sweep.csv and sweep.md). At most 10,000 settings (grid
    /// combinations × seeds); every one is checked before the first runs.
    Sweep {
        /// Sweep YAML (see src/sweep.rs; e.g. experiments/sweeps/calibration_2.yaml).
        file: PathBuf,
        /// Results root.
        #[arg(long, value_name = "DIR", default_value = "results")]
        results: PathBuf,
    },
    /// Render the drone camera's view for the first frames of an experiment's
    /// flights that show a marker: PNGs plus truth.json (ground-truth corners).
    Render {
        /// Experiment YAML, or a bare name looked up in experiments/.
        file: String,
        /// How many frames.
        #[arg(long, default_value_t = 50)]
        frames: usize,
        /// Take every k-th frame that shows a marker.
        #[arg(long, default_value_t = 1)]
        every: usize,
        /// Output folder.
        #[arg(long, value_name = "DIR", default_value = "renders")]
        out: PathBuf,
    },
    /// Detect DICT_6X6_250 ArUco markers in PNG/JPEG images (rendered frames or
    /// real photos of printed markers).
    Detect {
        /// Image files.
        #[arg(required = true)]
        images: Vec<PathBuf>,
        /// One JSON object per image and line: {"image", "markers": [{"id", "corners"}]}.
        #[arg(long)]
        json: bool,
        /// Sub-pixel corner refinement (edge lines); OpenCV's default is off.
        #[arg(long)]
        refine: bool,
        /// Refuse images with more pixels than this (width × height, read from the
        /// file's header before decoding). The default, 64 million, is four times a
        /// 16 MP photo; detection costs about 8 bytes per pixel.
        #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_PIXELS)]
        max_pixels: u64,
    },
    /// Simulate an experiment's dataset and write it as CSV.
    Simulate {
        /// Experiment YAML, or a bare name looked up in experiments/.
        file: String,
        /// Where to write the dataset CSV.
        #[arg(long, value_name = "PATH")]
        out: Option<PathBuf>,
    },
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
    let res = match cli.cmd {
        Cmd::Experiment { file, results, no_report } => cmd_experiment(&file, results, !no_report, cli.quiet),
        Cmd::Simulate { file, out } => cmd_simulate(&file, out, cli.quiet),
        Cmd::Report { dir, tolerances, baseline } => cmd_report(&dir, tolerances.as_deref(), baseline.as_deref()),
        Cmd::Sweep { file, results } => cmd_sweep(&file, &results, cli.quiet),
        Cmd::Render { file, frames, every, out } => cmd_render(&file, frames, every, &out, cli.quiet),
        Cmd::Detect { images, json, refine, max_pixels } => cmd_detect(&images, json, refine, max_pixels),
        Cmd::Verify { dir, tolerances } => cmd_verify(&dir, tolerances.as_deref()),
    };
    match res {
        Err(e) if is_stdout_closed(&e) => Ok(ExitCode::SUCCESS),
        other => other,
    }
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

fn load_experiment(arg: &str) -> Result<Experiment> {
    let path = resolve_experiment(arg)?;
    Ok(config::load(&path)?)
}

fn bar(len: u64, quiet: bool, what: &str) -> ProgressBar {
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

fn simulate(exp: &Experiment, quiet: bool) -> Result<Option<SimOutput>> {
    let Source::Simulate(sim) = &exp.source else { return Ok(None) };
    let pb = bar(sim.flights.count as u64, quiet, "simulate");
    let out = generate::simulate(&SeedTree::new(exp.seed), sim, &exp.features, &|| pb.inc(1)).context("simulation failed")?;
    pb.finish_and_clear();
    Ok(Some(out))
}

/// Simulate or load the experiment's dataset.
fn obtain_dataset(exp: &Experiment, quiet: bool) -> Result<(Dataset, DatasetInfo)> {
    let t0 = Instant::now();
    let (data, source, simulation) = match &exp.source {
        Source::Simulate(_) => {
            let out = simulate(exp, quiet)?.expect("simulated source");
            (out.dataset, "simulated".to_string(), Some(serde_json::to_value(&out.stats)?))
        }
        Source::Dataset(path) => {
            let d = Dataset::read_csv(path, &FeatureEncoder::new(&exp.features))?;
            (d, path.display().to_string(), None)
        }
    };
    let info = DatasetInfo { source, sha256: data.sha256(), rows: data.len(), features: data.x.cols(), simulation, load_s: t0.elapsed().as_secs_f64() };
    Ok((data, info))
}

fn cmd_simulate(file: &str, out: Option<PathBuf>, quiet: bool) -> Result<ExitCode> {
    let exp = load_experiment(file)?;
    if !matches!(exp.source, Source::Simulate(_)) {
        bail!("experiment `{}` reads an existing dataset (`dataset:`); there is nothing to simulate", exp.name);
    }
    let t0 = Instant::now();
    let sim = simulate(&exp, quiet)?.expect("simulated source");
    let secs = t0.elapsed().as_secs_f64();
    let out = out.unwrap_or_else(|| PathBuf::from("data").join(format!("{}.csv", exp.name)));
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

fn cmd_experiment(file: &str, results: Option<PathBuf>, with_report: bool, quiet: bool) -> Result<ExitCode> {
    let mut exp = load_experiment(file)?;
    if let Some(r) = results {
        exp.outputs.dir = r;
    }
    let (data, info) = obtain_dataset(&exp, quiet)?;
    let fits_per_model = 1 + exp.protocol.cv_folds;
    let pb = bar((exp.targets.len() * exp.models.len() * fits_per_model) as u64, quiet, "fit");
    let out = eval::run(&exp, &data, info, &|what| {
        pb.set_message(what.to_string());
        pb.inc(1);
    })?;
    pb.finish_and_clear();
    let dir = exp.results_dir();
    let preds = exp.outputs.predictions.then_some((&out.predictions, &data));
    crate::report::write_run(&dir, &out.record, preds).with_context(|| format!("writing results to {}", dir.display()))?;
    // The run itself is complete and on disk; the report is written next, before
    // anything is printed, so a closed stdout cannot cost it. A report that cannot
    // be written is said, and `vfmbench report` can retry it.
    let report = with_report.then(|| report::build::load_tolerances(None).and_then(|tol| report::build::write_report(&dir, &tol, None)));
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

fn cmd_report(dir: &Path, tolerances: Option<&Path>, baseline: Option<&Path>) -> Result<ExitCode> {
    let tol = report::build::load_tolerances(tolerances).map_err(anyhow::Error::msg)?;
    let w = report::build::write_report(dir, &tol, baseline).map_err(anyhow::Error::msg)?;
    say!("{}: wrote {}", dir.display(), w.files.join(", "));
    if w.failures.is_empty() {
        say!("every compared R² is within tolerance");
    } else {
        say!("{} cell(s) outside tolerance or missing (see report.md; `vfmbench verify` exits 1)", w.failures.len());
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_verify(dir: &Path, tolerances: Option<&Path>) -> Result<ExitCode> {
    let tol = report::build::load_tolerances(tolerances).map_err(anyhow::Error::msg)?;
    let (_, cmp) = report::build::comparison(dir, &tol).map_err(anyhow::Error::msg)?;
    if cmp.cells.is_empty() {
        bail!("{}: the run has no target that the paper's Tables 2-5 report", dir.display());
    }
    let failures = cmp.failures();
    let code = if failures.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) };
    // The exit code is the verdict: a reader closing stdout early does not change it.
    match print_verdict(&cmp, &failures) {
        Err(e) if is_stdout_closed(&e) => Ok(code),
        Err(e) => Err(e),
        Ok(()) => Ok(code),
    }
}

fn print_verdict(cmp: &report::compare::Comparison, failures: &[String]) -> Result<()> {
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

fn cmd_sweep(file: &Path, results: &Path, quiet: bool) -> Result<ExitCode> {
    use std::fmt::Write as _;
    let sweep = crate::sweep::load(file).map_err(anyhow::Error::msg)?;
    let tol = report::paper::Tolerances::builtin().map_err(anyhow::Error::msg)?;
    let tables = report::paper::published_tables().map_err(anyhow::Error::msg)?;
    // Published R² by (target, run entry name).
    let mut paper: std::collections::BTreeMap<(String, String), f64> = Default::default();
    for t in &tables {
        for row in &t.rows {
            if let Some(model) = tol.compare.get(&row.model) {
                paper.insert((t.target.name().to_string(), model.clone()), row.r2);
            }
        }
    }
    let pb = bar(sweep.settings.len() as u64, quiet, "sweep");
    let mut csv = String::from("setting,seed");
    for k in &sweep.keys {
        let _ = write!(csv, ",{k}");
    }
    csv.push_str(",target,model,r2,mae,rmse,fit_s,predict_s,r2_paper,delta_r2\n");
    let mut summary: Vec<(usize, String, f64, f64, usize)> = Vec::new();
    let mut cache: Option<(String, Dataset, DatasetInfo)> = None;
    let mut failed: Vec<(usize, String, String)> = Vec::new();
    // One setting at a time: each is rebuilt from its index (load checked them all).
    for st in sweep.settings.iter() {
        let st = st.map_err(anyhow::Error::msg)?;
        let exp = &st.experiment;
        pb.set_message(format!("setting {}", st.index));
        let key = serde_json::to_string(&(exp.seed, &exp.source, &exp.features))?;
        // A setting that cannot run (e.g. too few frames see a marker) is recorded, not fatal.
        let attempt = (|| -> Result<eval::RunOutput> {
            if cache.as_ref().is_none_or(|c| c.0 != key) {
                let (d, i) = obtain_dataset(exp, true)?;
                cache = Some((key.clone(), d, i));
            }
            let (_, data, info) = cache.as_ref().expect("filled above");
            Ok(eval::run(exp, data, info.clone(), &|_| {})?)
        })();
        let out = match attempt {
            Ok(o) => o,
            Err(e) => {
                let shown = st.values.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ");
                failed.push((st.index, shown, format!("{e:#}")));
                pb.inc(1);
                continue;
            }
        };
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
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                st.index,
                exp.seed,
                vals.join(","),
                r.target,
                r.model,
                r.holdout.r2,
                r.holdout.mae,
                r.holdout.rmse,
                r.fit_s,
                r.predict_s,
                opt(p),
                opt(d)
            );
        }
        let rms = if n > 0 { (sq / n as f64).sqrt() } else { f64::NAN };
        summary.push((st.index, st.values.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", "), worst, rms, n));
        pb.inc(1);
    }
    pb.finish_and_clear();
    let mut md = format!("# Sweep `{}`\n\nBase experiment: `{}`. {} settings. ΔR² = ours − published, over the cells `paper_tables/tolerances.yaml` compares.\n\n| setting | values | max abs ΔR² | RMS ΔR² | cells |\n|---:|---|---:|---:|---:|\n", sweep.name, sweep.base.display(), sweep.settings.len());
    let mut ranked = summary.clone();
    ranked.sort_by(|a, b| a.3.total_cmp(&b.3));
    for (i, vals, worst, rms, n) in &ranked {
        let _ = writeln!(md, "| {i} | {vals} | {worst:.4} | {rms:.4} | {n} |");
    }
    if !failed.is_empty() {
        let _ = writeln!(md, "\n## Settings that could not run\n");
        for (i, vals, e) in &failed {
            let _ = writeln!(md, "- setting {i} ({vals}): {e}");
        }
    }
    let dir = results.join(&sweep.name);
    report::write_dir_atomic(&dir, &[("sweep.csv".into(), csv.into_bytes()), ("sweep.md".into(), md.into_bytes())])
        .with_context(|| format!("writing {}", dir.display()))?;
    for (i, vals, worst, rms, n) in ranked.iter().take(5) {
        say!("setting {i:>3}: RMS ΔR² {rms:.4}, max {worst:.4} over {n} cells — {vals}");
    }
    for (i, vals, e) in &failed {
        warn!("setting {i} ({vals}) could not run: {e}");
    }
    say!("results: {}", dir.display());
    Ok(ExitCode::SUCCESS)
}

fn cmd_render(file: &str, frames: usize, every: usize, out: &Path, quiet: bool) -> Result<ExitCode> {
    use crate::observe::render::{RenderOptions, Renderer, SensorNoise};
    use rayon::prelude::*;
    if frames == 0 || every == 0 {
        bail!("--frames and --every must be at least 1");
    }
    let exp = load_experiment(file)?;
    let Source::Simulate(sim) = &exp.source else { bail!("experiment `{}` reads an existing dataset; there is no world to render", exp.name) };
    let seeds = SeedTree::new(exp.seed);
    let world = crate::sim::Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).map_err(anyhow::Error::msg)?;
    let camera = crate::sim::Camera::new(&sim.camera);
    let opts = RenderOptions {
        sensor: SensorNoise { blur_sigma_px: sim.camera.blur_sigma_px, noise_sigma: sim.camera.sensor_noise_grey },
        ..RenderOptions::default()
    };
    let renderer = Renderer::new(&world, &camera, opts);
    // The experiment's own flights (same streams as the simulation), in order.
    let mut picked = Vec::new();
    let mut seen = 0usize;
    'flights: for i in 0..sim.flights.count {
        let fl =
            crate::sim::flight::simulate_flight(&world, &sim.flights, &mut seeds.stream(&format!("sim/flight/{i}")), i).context("simulating the flights")?;
        for fr in &fl.frames {
            if renderer.truth(&fr.pose).is_empty() {
                continue;
            }
            if seen % every == 0 {
                picked.push((i, *fr));
                if picked.len() == frames {
                    break 'flights;
                }
            }
            seen += 1;
        }
    }
    let pb = bar(picked.len() as u64, quiet, "render");
    let rendered: Vec<(Vec<u8>, serde_json::Value)> = picked
        .par_iter()
        .enumerate()
        .map(|(k, (flight, fr))| {
            let mut rng = seeds.stream(&format!("render/{flight}/{}", fr.step));
            let (img, truth) = renderer.render_rgb(&fr.pose, &mut rng);
            let mut png = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| anyhow::anyhow!("encoding frame {k}: {e}"))?;
            let p = &fr.pose;
            let meta = serde_json::json!({
                "image": format!("frame_{k:05}.png"),
                "flight": flight,
                "step": fr.step,
                "pose": {"x_m": p.position.x, "y_m": p.position.y, "z_m": p.position.z, "yaw_deg": p.yaw_deg(), "pitch_deg": p.pitch_rad.to_degrees(), "roll_deg": p.roll_rad.to_degrees()},
                "markers": truth.iter().map(|d| serde_json::json!({"id": d.id, "corners": d.corners})).collect::<Vec<_>>(),
            });
            pb.inc(1);
            Ok((png, meta))
        })
        .collect::<Result<_>>()?;
    pb.finish_and_clear();
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut metas = Vec::new();
    for (k, (png, meta)) in rendered.into_iter().enumerate() {
        files.push((format!("frame_{k:05}.png"), png));
        metas.push(meta);
    }
    let truth = serde_json::json!({"experiment": exp.name, "seed": exp.seed, "resolution_px": sim.camera.resolution_px, "corner_order": "clockwise from the marker's top-left, pixels (OpenCV convention: pixel centres at integers)", "frames": metas});
    files.push(("truth.json".into(), (serde_json::to_string_pretty(&truth)? + "\n").into_bytes()));
    report::write_dir_atomic(out, &files).with_context(|| format!("writing {}", out.display()))?;
    say!("{}: {} frames + truth.json", out.display(), files.len() - 1);
    Ok(ExitCode::SUCCESS)
}

/// `detect --max-pixels` default: 64 MP, four times a 16 MP photo.
pub const DEFAULT_MAX_PIXELS: u64 = 64_000_000;

/// Decode `path` for `detect`: its dimensions are read from the header first and
/// an image over `max_pixels` is refused before any pixel buffer is allocated
/// (a small PNG can claim 100,000 × 100,000 px).
fn open_image(path: &Path, max_pixels: u64) -> Result<image::DynamicImage, String> {
    use image::ImageDecoder as _;
    let unreadable = |e: &dyn std::fmt::Display| format!("{}: cannot read the image: {e}", path.display());
    let mut reader = image::ImageReader::open(path).and_then(|r| r.with_guessed_format()).map_err(|e| unreadable(&e))?;
    // The decoder's own allocation cap (512 MiB by default) follows the pixel
    // limit: 8 bytes per pixel holds the widest format (16-bit RGBA).
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(limits.max_alloc.unwrap_or(0).max(max_pixels.saturating_mul(8)));
    reader.limits(limits);
    // Reads the header only.
    let decoder = reader.into_decoder().map_err(|e| unreadable(&e))?;
    let (w, h) = decoder.dimensions();
    let pixels = u64::from(w) * u64::from(h);
    if pixels > max_pixels {
        return Err(format!(
            "{}: the image is {w} × {h} px ({:.1} megapixels), over the limit of {:.1} megapixels; pass --max-pixels {pixels} (or more) to detect it",
            path.display(),
            pixels as f64 / 1e6,
            max_pixels as f64 / 1e6
        ));
    }
    image::DynamicImage::from_decoder(decoder).map_err(|e| unreadable(&e))
}

fn cmd_detect(images: &[PathBuf], json: bool, refine: bool, max_pixels: u64) -> Result<ExitCode> {
    use crate::observe::aruco::{to_gray, Detector, DetectorParams};
    if max_pixels == 0 {
        bail!("--max-pixels must be at least 1");
    }
    let detector = Detector::new(if refine { DetectorParams::refined() } else { DetectorParams::default() });
    let mut failed = 0usize;
    for path in images {
        let img = match open_image(path, max_pixels) {
            Ok(i) => i,
            Err(e) => {
                warn!("error: {e}");
                failed += 1;
                continue;
            }
        };
        let gray = match img {
            image::DynamicImage::ImageLuma8(g) => g,
            other => to_gray(&other.to_rgb8()),
        };
        let dets = detector.detect(&gray);
        if json {
            let markers: Vec<serde_json::Value> = dets.iter().map(|d| serde_json::json!({"id": d.id, "corners": d.corners})).collect();
            say!("{}", serde_json::json!({"image": path.display().to_string(), "markers": markers}));
        } else {
            say!("{}: {} marker(s)", path.display(), dets.len());
            for d in &dets {
                let c: Vec<String> = d.corners.iter().map(|p| format!("({:.2}, {:.2})", p[0], p[1])).collect();
                say!("  id {:>3}  corners {}", d.id, c.join(" "));
            }
        }
    }
    if failed > 0 {
        bail!("{failed} of {} image(s) could not be read or were refused", images.len());
    }
    Ok(ExitCode::SUCCESS)
}
