//! Every file in tests/fixtures/bad/ must be refused with a clear error (its
//! first line says what the message contains), exit code 2, and no results.

use crate::util::*;

#[test]
fn every_malformed_experiment_is_refused_cleanly() {
    let dir = fixture("bad");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "yaml")).collect();
    files.sort();
    assert!(files.len() >= 15, "at least 15 malformed fixtures, found {}", files.len());
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        let expect = src.lines().next().and_then(|l| l.strip_prefix("# expect: ")).unwrap_or_else(|| panic!("{} lacks an `# expect:` line", f.display()));
        // Run from a scratch folder holding a copy of the fixture folder, so the
        // relative dataset paths resolve and `results/` would appear there.
        let tmp = tempfile::tempdir().unwrap();
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, tmp.path().join(p.file_name().unwrap())).unwrap();
        }
        let name = f.file_name().unwrap().to_str().unwrap();
        // An inventory file (a `count:` section) is refused by `count`, an experiment by `experiment`.
        let cmd = if src.lines().any(|l| l.starts_with("count:")) { "count" } else { "experiment" };
        let out = run_in(tmp.path(), &["-q", cmd, name]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: exit code; stderr: {err}");
        assert!(err.starts_with("error: "), "{name}: {err}");
        assert!(err.contains(expect), "{name}: expected `{expect}` in:\n{err}");
        if !err.contains("cannot read the dataset") && !err.contains(".csv:") && !err.contains("sets no keys") {
            assert!(err.contains(&format!("{name}:")), "{name}: the message names the file and line: {err}");
        }
        assert!(out.stdout.is_empty(), "{name}: nothing on stdout");
        assert!(!tmp.path().join("results").exists(), "{name}: results/ must stay untouched");
    }
}
