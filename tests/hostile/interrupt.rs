//! Interrupted runs: a `vfmbench experiment` child killed (SIGKILL, SIGTERM,
//! SIGINT) while it fits, or at moments spread over a whole short run, must
//! leave the previous `results/<name>/` byte for byte as it was — or, if the
//! kill came after the new run was complete, the complete new run; never a mix,
//! never nothing. A later run must still work.
//!
//! Unix only (signals).
#![cfg(unix)]

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::time::{Duration, Instant};

use super::*;

/// Runs in the scan: killed at moments spread over a whole run, and the last
/// one left to finish.
const KILLS: u32 = 24;

/// Interrupted runs: one SIGKILL, one SIGTERM, one SIGINT while fitting, and
/// the scan.
pub fn hand_cases() -> usize {
    3 + KILLS as usize
}

/// Every file under `dir` (relative path → bytes).
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                let rel = p.strip_prefix(base).unwrap_or(&p).display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// A scratch folder with the smoke dataset and `name: victim` experiments:
/// `old.yaml` (quick, seed 1, which writes the results to protect), `quick.yaml`
/// (quick, seed 2) and `slow.yaml` (seed 2, a forest of 3000 trees on four
/// targets with 5-fold CV: minutes of fitting, which the tests cut short).
fn setup() -> tempfile::TempDir {
    let tmp = scratch();
    std::fs::write(tmp.path().join("data.csv"), smoke_csv()).unwrap();
    let exp = |seed: u32, models: &str, folds: u32| {
        format!("name: victim\nseed: {seed}\ndataset: data.csv\nprotocol: {{cv_folds: {folds}}}\ntargets: [x, y, z, yaw]\nmodels:\n{models}")
    };
    let quick = "  - model: knn\n  - model: knn\n    name: knn_distance\n    weights: distance\n";
    std::fs::write(tmp.path().join("old.yaml"), exp(1, quick, 2)).unwrap();
    std::fs::write(tmp.path().join("quick.yaml"), exp(2, quick, 2)).unwrap();
    std::fs::write(tmp.path().join("slow.yaml"), exp(2, "  - model: random_forest\n    n_estimators: 3000\n", 5)).unwrap();
    let run = vfmbench(tmp.path(), &["experiment", "old.yaml"]);
    check_success(&run, &tmp.path().join("results"), "victim").unwrap_or_else(|why| panic!("the first run: {why}: {}", run.stderr));
    assert!(tmp.path().join("results/victim/report.md").exists(), "the first run wrote its report");
    tmp
}

/// CPU time (user + system) the process has used, from /proc (Linux); `None`
/// elsewhere or once it is gone.
fn cpu_time(pid: u32) -> Option<Duration> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the `(comm)`; utime and stime are the 14th and 15th overall.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split(' ').collect();
    let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    // USER_HZ is 100 on every Linux configuration Rust supports.
    Some(Duration::from_millis(ticks * 10))
}

/// Start `slow.yaml` and return once it is fitting: it has used 0.3 s of CPU
/// (loading the 500-row dataset takes milliseconds), or, without /proc, after
/// 1.5 s. It must still be running then.
fn start_slow(dir: &Path) -> std::process::Child {
    let mut child = vfmbench_command(dir, &["experiment", "slow.yaml"]).spawn().expect("the binary starts");
    let t0 = Instant::now();
    loop {
        assert!(child.try_wait().expect("waitable").is_none(), "the slow run ended by itself before it could be interrupted");
        match cpu_time(child.id()) {
            Some(cpu) if cpu >= Duration::from_millis(300) => break,
            None if t0.elapsed() >= Duration::from_millis(1500) => break,
            _ if t0.elapsed() > HANG_GUARD => panic!("the slow run made no progress"),
            _ => std::thread::sleep(Duration::from_millis(20)),
        }
    }
    child
}

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill").arg(format!("-{sig}")).arg(pid.to_string()).status().expect("kill(1) runs").success();
    assert!(ok, "kill -{sig} {pid}");
}

/// After an interrupted run: the old results byte for byte, nothing else in
/// `results/`, and a later run that works.
fn check_intact(dir: &Path, before: &BTreeMap<String, Vec<u8>>, what: &str) {
    let results = dir.join("results");
    let after = snapshot(&results.join("victim"));
    assert!(after == *before, "{what}: results/victim changed: {:?} → {:?}", before.keys().collect::<Vec<_>>(), after.keys().collect::<Vec<_>>());
    assert_eq!(entries(&results), ["victim"], "{what}: nothing beside the old results (no temporary folder)");
    let run = vfmbench(dir, &["experiment", "quick.yaml", "--no-report"]);
    check_success(&run, &results, "victim").unwrap_or_else(|why| panic!("{what}: the next run: {why}: {}", run.stderr));
}

#[test]
fn sigkill_while_fitting_leaves_the_previous_results_intact() {
    let tmp = setup();
    let before = snapshot(&tmp.path().join("results/victim"));
    let mut child = start_slow(tmp.path());
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("waitable");
    assert_eq!(status.signal(), Some(9), "killed by SIGKILL: {status:?}");
    check_intact(tmp.path(), &before, "SIGKILL");
}

#[test]
fn sigterm_and_sigint_while_fitting_leave_the_previous_results_intact() {
    for (sig, num) in [("TERM", 15), ("INT", 2)] {
        let tmp = setup();
        let before = snapshot(&tmp.path().join("results/victim"));
        let child = start_slow(tmp.path());
        signal(child.id(), sig);
        let run = wait_limited(child, Duration::from_secs(30));
        assert!(!run.timed_out, "SIG{sig}: the run stops");
        let status = run.status.expect("an exit status");
        // No handler: the default action ends the process; a handler that
        // cleans up and exits non-zero would do as well.
        assert!(status.signal() == Some(num) || status.code().is_some_and(|c| c != 0), "SIG{sig}: {status:?}");
        assert!(!run.stderr.contains("panicked"), "SIG{sig}: {}", run.stderr);
        check_intact(tmp.path(), &before, &format!("SIG{sig}"));
    }
}

#[test]
fn a_kill_at_any_moment_leaves_the_old_or_the_new_results_whole() {
    // SIGKILL at moments spread over a whole quick run (including the writing of
    // the results and of the report): results/victim is then the old run byte
    // for byte, or a complete new run — never a mix, never missing.
    let tmp = setup();
    let results = tmp.path().join("results");
    let old = snapshot(&results.join("victim"));
    // How long a whole quick run takes here (with its report).
    let t0 = Instant::now();
    let run = vfmbench(tmp.path(), &["experiment", "quick.yaml"]);
    let full = t0.elapsed();
    check_success(&run, &results, "victim").unwrap_or_else(|why| panic!("the quick run: {why}"));
    let (mut old_kept, mut new_whole, mut finished, mut no_report, mut stale) = (0, 0, 0, 0, Vec::new());
    for k in 0..KILLS {
        // Restore the old results.
        std::fs::remove_dir_all(&results).unwrap();
        for (rel, bytes) in &old {
            let p = results.join("victim").join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, bytes).unwrap();
        }
        // Denser early on, where the fitting ends and the results are written.
        let at = full.mul_f64((f64::from(k) / f64::from(KILLS - 1)).powf(1.5));
        let mut child = vfmbench_command(tmp.path(), &["experiment", "quick.yaml"]).spawn().unwrap();
        // The first kill comes at once, the last never (that run completes), so
        // both outcomes occur whatever the machine's speed.
        if k + 1 < KILLS {
            std::thread::sleep(at);
            let _ = child.kill();
        }
        let status = child.wait().unwrap();
        if status.code() == Some(0) {
            finished += 1;
        }
        let now = snapshot(&results.join("victim"));
        if now == old {
            old_kept += 1;
        } else {
            let rec = vfmbench::report::read_record(&results.join("victim"));
            let metrics = std::fs::read_to_string(results.join("victim/metrics.csv")).unwrap_or_default();
            let whole =
                rec.as_ref().is_ok_and(|r| r.seed == 2) && check_metrics(&metrics).is_ok() && !metrics.is_empty() && now.contains_key("predictions.csv");
            assert!(
                whole,
                "kill {k} at {at:?} (status {status:?}): results/victim is neither the old run nor a complete new one: {:?}",
                now.keys().collect::<Vec<_>>()
            );
            new_whole += 1;
            if !now.contains_key("report.md") {
                no_report += 1;
            }
        }
        let extra: Vec<String> = entries(&results).into_iter().filter(|n| n != "victim").collect();
        let inside: Vec<String> = now.keys().filter(|n| n.starts_with('.') || n.contains("/.")).cloned().collect();
        if !extra.is_empty() || !inside.is_empty() {
            stale.push(format!("kill {k} at {at:?}: beside {extra:?}, inside {inside:?}"));
        }
    }
    eprintln!(
        "interrupt scan: {KILLS} runs, all but the last killed, at moments over a {full:?} run: {old_kept} left the old results, {new_whole} a complete new run ({finished} had finished, {no_report} without report.md); stale temporary entries after {} kills{}",
        stale.len(),
        if stale.is_empty() { String::new() } else { format!(":\n  {}", stale.join("\n  ")) }
    );
    assert!(old_kept > 0 && new_whole > 0 && finished > 0, "the kills span the run: {old_kept} old, {new_whole} new, {finished} finished");
    // What a kill inside the folder swap would leave — the hidden temporary
    // folders `.victim.tmp-…` (the new run, half written) and `.victim.old-…`
    // (the previous one) — is never taken for results and does not stop a
    // later run.
    for stale in [".victim.tmp-1-1", ".victim.old-1-1"] {
        std::fs::create_dir_all(results.join(stale)).unwrap();
        std::fs::write(results.join(stale).join("run.json"), "{").unwrap();
    }
    let run = vfmbench(tmp.path(), &["experiment", "quick.yaml", "--no-report"]);
    check_no_crash(&run).unwrap();
    assert_eq!(run.code(), Some(0), "a later run works: {}", run.stderr);
    let rec = vfmbench::report::read_record(&results.join("victim")).unwrap();
    assert_eq!(rec.seed, 2, "results/victim is the later run");
    let report = vfmbench(tmp.path(), &["report", "results/victim"]);
    assert_eq!(report.code(), Some(0), "the report reads results/victim: {}", report.stderr);
}
