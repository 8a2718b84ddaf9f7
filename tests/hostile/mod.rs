//! The hostile-input battery (issue 9 §3): mutated experiment files, mutated
//! dataset CSVs, interrupted runs and a committed corpus of nasty files.
//!
//! Every case must end in one of two outcome classes, never a third: a clean
//! refusal (exit 2, `error: …` on stderr naming the file, nothing written) or a
//! run that succeeds with finite metrics. A panic, an abort, a signal, a hang
//! (the wall-clock guard below) or a half-written result fails the test.
//!
//! The properties draw their inputs from proptest strategies with a fixed seed
//! and a fixed number of cases ([`battery`]), so every run tries the same
//! inputs; every case is checked (a failure does not stop the others) and all
//! failures are listed together, each with its input and, for a panic, where it
//! panicked. The counts are constants in each module (`CASES_*`).
//!
//! Owns: only tests. Must not: write outside its temporary folders.

pub mod corpus;
pub mod csv;
pub mod interrupt;
pub mod yaml;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::{Config, RngSeed, TestRunner};

use crate::util::*;

/// The size of the battery as stated in the README's reliability section:
/// property cases + corpus files + hand-written cases. Adding cases changes
/// it; then update both.
pub const STATED_SIZE: usize = 4803;

/// (what, how many) for each part of the battery.
pub fn size() -> Vec<(&'static str, usize)> {
    #[cfg(unix)]
    let interrupts = interrupt::hand_cases();
    #[cfg(not(unix))]
    let interrupts = 0;
    vec![
        ("YAML mutations through the loader", yaml::CASES_LOADER as usize),
        ("YAML mutations through the binary", yaml::CASES_BINARY as usize),
        ("CSV mutations through the library", csv::CASES_LIBRARY as usize),
        ("CSV mutations through the binary", csv::CASES_BINARY as usize),
        ("corpus files", corpus::size()),
        ("hand-written YAML cases", yaml::hand_cases()),
        ("hand-written CSV cases", csv::hand_cases()),
        ("interrupted runs", interrupts),
    ]
}

#[test]
fn the_battery_is_the_size_the_readme_states() {
    let parts = size();
    let total: usize = parts.iter().map(|(_, n)| n).sum();
    let shown: Vec<String> = parts.iter().map(|(w, n)| format!("{n} {w}")).collect();
    eprintln!("hostile-input battery: {total} cases = {}", shown.join(" + "));
    assert_eq!(total, STATED_SIZE, "the battery has {total} cases ({}); update STATED_SIZE and the README's reliability section", shown.join(", "));
}

/// A run slower than this is taken for a hang. Generous on purpose (a shared
/// 2-core machine, the dev profile): it is a guard, not a speed target.
pub const HANG_GUARD: Duration = Duration::from_secs(120);

/// The proptest configuration of every property here: `cases` cases from a
/// fixed seed, no failure files written into the source tree, bounded shrinking.
pub fn proptest_config(cases: u32, seed: u64) -> Config {
    Config { cases, rng_seed: RngSeed::Fixed(seed), failure_persistence: None, max_shrink_iters: 200, ..Config::default() }
}

/// Where the last panic happened (any thread), for the failure list.
static LAST_PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

fn record_panics() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if let Ok(mut last) = LAST_PANIC.lock() {
                *last = Some(info.location().map_or("?".to_string(), |l| l.to_string()));
            }
            prev(info);
        }));
    });
}

/// Check `cases` inputs drawn from `strategy` (seed `seed`) with `check`; every
/// case runs, a panic counts as a failure, and all failures are reported at the
/// end, with a tally of the outcome classes (`check`'s `Ok` labels). Returns
/// how many cases there were.
pub fn battery<S: Strategy>(name: &str, cases: u32, seed: u64, strategy: S, check: impl Fn(&S::Value) -> Result<&'static str, String>) -> u32
where
    S::Value: std::fmt::Debug,
{
    record_panics();
    let mut runner = TestRunner::new(proptest_config(cases, seed));
    let mut failures: Vec<String> = Vec::new();
    let mut tally: std::collections::BTreeMap<&'static str, u32> = Default::default();
    for i in 0..cases {
        let input = strategy.new_tree(&mut runner).expect("the strategy draws a value").current();
        let got = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(&input)));
        let why = match got {
            Ok(Ok(label)) => {
                *tally.entry(label).or_default() += 1;
                continue;
            }
            Ok(Err(why)) => why,
            Err(payload) => {
                let msg = payload.downcast_ref::<String>().cloned().or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
                let at = LAST_PANIC.lock().ok().and_then(|l| l.clone()).unwrap_or_default();
                format!("PANIC at {at}: {msg}")
            }
        };
        let mut shown_input = format!("{input:?}");
        if shown_input.len() > 600 {
            let cut = shown_input.char_indices().nth(600).map_or(shown_input.len(), |(i, _)| i);
            shown_input.truncate(cut);
            shown_input.push('…');
        }
        failures.push(format!(
            "case {i}: {why}
  input: {shown_input}"
        ));
    }
    eprintln!("{name}: {cases} cases, {tally:?}, {} failed", failures.len());
    assert!(failures.is_empty(), "{name}: {} of {cases} cases failed:\n{}", failures.len(), failures.join("\n"));
    cases
}

/// What a finished child process did.
#[derive(Debug)]
pub struct Run {
    pub status: Option<ExitStatus>,
    pub stdout: String,
    pub stderr: String,
    pub timed_out: bool,
}

impl Run {
    pub fn code(&self) -> Option<i32> {
        self.status.and_then(|s| s.code())
    }
}

/// Read a pipe to its end on a thread (so a chatty child never blocks).
fn drain<R: Read + Send + 'static>(r: Option<R>) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        if let Some(mut r) = r {
            let _ = r.read_to_end(&mut buf);
        }
        buf
    })
}

/// Wait for `child` up to `limit`; kill it (and say so) past that.
pub fn wait_limited(mut child: Child, limit: Duration) -> Run {
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    let t0 = Instant::now();
    let mut timed_out = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if t0.elapsed() > limit => {
                timed_out = true;
                let _ = child.kill();
                break child.wait().ok();
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(_) => break None,
        }
    };
    let stdout = text(&out.join().unwrap_or_default());
    let stderr = text(&err.join().unwrap_or_default());
    Run { status, stdout, stderr, timed_out }
}

/// `vfmbench -q --threads 1 <args>` in `cwd`, under the hang guard.
pub fn vfmbench(cwd: &Path, args: &[&str]) -> Run {
    wait_limited(vfmbench_command(cwd, args).spawn().expect("the vfmbench binary starts"), HANG_GUARD)
}

/// A clean refusal: exit 2, one `error: ` message naming `names`, no panic,
/// nothing on stdout. `Err` says what is wrong with it.
pub fn check_refusal(run: &Run, names: &str) -> Result<(), String> {
    check_no_crash(run)?;
    if run.code() != Some(2) {
        return Err(format!("exit {:?} (want 2)", run.code()));
    }
    if !run.stderr.starts_with("error: ") {
        return Err("stderr does not start with `error: `".into());
    }
    if !run.stderr.contains(names) {
        return Err(format!("the message does not name `{names}`"));
    }
    if !run.stdout.is_empty() {
        return Err(format!("stdout not empty: {:?}", run.stdout));
    }
    Ok(())
}

/// No hang, no signal, no panic, no abort, no flood of output.
pub fn check_no_crash(run: &Run) -> Result<(), String> {
    if run.timed_out {
        return Err(format!("no answer within {HANG_GUARD:?} (killed)"));
    }
    match run.code() {
        Some(0) | Some(2) => {}
        other => return Err(format!("exit {other:?} (status {:?}) — a crash", run.status)),
    }
    if run.stderr.contains("panicked") || run.stderr.contains("RUST_BACKTRACE") {
        return Err("a panic message on stderr".into());
    }
    if run.stderr.len() > 64 * 1024 {
        return Err(format!("{} bytes on stderr", run.stderr.len()));
    }
    Ok(())
}

/// A successful run: exit 0, `results/<name>/` holds a readable `run.json` and a
/// `metrics.csv` whose metrics pass [`check_metrics`], and `results/` holds
/// nothing else (no temporary folder left beside it).
pub fn check_success(run: &Run, results: &Path, name: &str) -> Result<(), String> {
    check_no_crash(run)?;
    if run.code() != Some(0) {
        return Err(format!("exit {:?} (want 0)", run.code()));
    }
    let dir = results.join(name);
    vfmbench::report::read_record(&dir)?;
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).map_err(|e| format!("metrics.csv: {e}"))?;
    check_metrics(&metrics)?;
    let names = entries(results);
    if names != [name] {
        return Err(format!("{} holds {names:?}, not only {name}", results.display()));
    }
    Ok(())
}

/// `metrics.csv` text of a successful run: every row has test rows, and finite
/// MAE and RMSE, and a finite R² where it is defined (two test rows or more).
pub fn check_metrics(metrics: &str) -> Result<(), String> {
    let cols: Vec<&str> = metrics.lines().next().unwrap_or_default().split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name).ok_or_else(|| format!("metrics.csv has no `{name}` column"));
    let (r2, mae, rmse, n_test) = (at("r2")?, at("mae")?, at("rmse")?, at("n_test")?);
    for line in metrics.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
        let n = num(n_test).unwrap_or(0.0);
        if n < 1.0 {
            return Err(format!("metrics.csv: a success with no test rows: `{line}`"));
        }
        let mut need = vec![("mae", mae), ("rmse", rmse)];
        if n >= 2.0 {
            need.push(("r2", r2));
        }
        for (col, i) in need {
            if !num(i).is_some_and(f64::is_finite) {
                return Err(format!("metrics.csv: {col} = {:?} in `{line}` (exit 0 with a non-finite metric)", f.get(i)));
            }
        }
    }
    Ok(())
}

/// The names in a folder, sorted (empty if it does not exist).
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect()).unwrap_or_default();
    v.sort();
    v
}

/// The dataset CSV of `tests/fixtures/smoke.yaml` (500 rows, 108 features), as
/// `vfmbench simulate` writes it — simulated once per test process.
pub fn smoke_csv() -> &'static [u8] {
    static CSV: OnceLock<Vec<u8>> = OnceLock::new();
    CSV.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("a temporary folder");
        let smoke = fixture("smoke.yaml");
        let run = vfmbench(tmp.path(), &["simulate", smoke.to_str().expect("UTF-8 path"), "--out", "smoke.csv"]);
        assert_eq!(run.code(), Some(0), "simulate smoke.yaml: {}", run.stderr);
        std::fs::read(tmp.path().join("smoke.csv")).expect("the simulated CSV")
    })
}

/// A fresh scratch folder (removed when dropped).
pub fn scratch() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary folder")
}

/// `path` relative to the crate root, for messages.
pub fn shown(path: &Path) -> PathBuf {
    path.strip_prefix(root()).map(Path::to_path_buf).unwrap_or_else(|_| path.to_path_buf())
}

/// A `Command` for the binary with the battery's fixed flags (for tests that
/// need the `Child`, e.g. to kill it).
pub fn vfmbench_command(cwd: &Path, args: &[&str]) -> Command {
    let mut c = bin();
    c.current_dir(cwd).arg("-q").arg("--threads").arg("1").args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}
