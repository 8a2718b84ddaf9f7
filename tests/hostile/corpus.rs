//! The committed corpus of nasty files, tests/fixtures/hostile/: every file
//! listed in its `expect.tsv` with the outcome it must have (`ok`, `error` with
//! a text, or `clean` — either), every file there listed, every file run.

use std::collections::BTreeMap;

use super::*;

/// Where the corpus lives.
fn dir() -> PathBuf {
    fixture("hostile")
}

/// (file, outcome, text) from `expect.tsv`.
fn manifest() -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(dir().join("expect.tsv")).expect("tests/fixtures/hostile/expect.tsv");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut f = l.splitn(3, '\t');
            let file = f.next().unwrap_or_default().to_string();
            let outcome = f.next().unwrap_or_else(|| panic!("expect.tsv: `{l}` has no outcome")).to_string();
            (file, outcome, f.next().unwrap_or_default().to_string())
        })
        .collect()
}

/// The number of corpus files (for the battery's total).
pub fn size() -> usize {
    manifest().len()
}

fn check(file: &str, outcome: &str, expect: &str) -> Result<&'static str, String> {
    // A scratch copy of the corpus, so relative paths resolve and `results/`
    // would appear there.
    let tmp = scratch();
    for e in std::fs::read_dir(dir()).map_err(|e| e.to_string())?.flatten() {
        std::fs::copy(e.path(), tmp.path().join(e.file_name())).map_err(|e| e.to_string())?;
    }
    let run_file = match file.strip_suffix(".csv") {
        Some(stem) => {
            let f = format!("run-{stem}.yaml");
            let exp = format!("name: corpus\ndataset: {file}\nprotocol: {{cv_folds: 2}}\ntargets: [x, yaw]\nmodels:\n  - model: knn\n");
            std::fs::write(tmp.path().join(&f), exp).map_err(|e| e.to_string())?;
            f
        }
        None => file.to_string(),
    };
    let before = entries(tmp.path());
    let run = vfmbench(tmp.path(), &["experiment", &run_file, "--no-report"]);
    check_no_crash(&run).map_err(|why| format!("{why}; stderr: {:.300}", run.stderr))?;
    if run.stderr.len() > 4096 {
        return Err(format!("{} bytes on stderr: {:.300}", run.stderr.len(), run.stderr));
    }
    let refused = || -> Result<(), String> {
        if run.code() != Some(2) || !run.stderr.starts_with("error: ") || !run.stdout.is_empty() {
            return Err(format!("not a clean refusal (exit {:?})", run.code()));
        }
        if entries(tmp.path()) != before {
            return Err("a refused run wrote something".into());
        }
        Ok(())
    };
    let ran = || -> Result<(), String> {
        let name =
            if file.ends_with(".csv") { "corpus".to_string() } else { entries(&tmp.path().join("results")).into_iter().next().ok_or("no results folder")? };
        check_success(&run, &tmp.path().join("results"), &name)
    };
    let got = match outcome {
        "ok" => ran().map(|_| "ok"),
        "error" => {
            refused()?;
            if !run.stderr.contains(file) || !run.stderr.contains(expect) {
                return Err(format!("the message does not name `{file}` and say `{expect}`"));
            }
            Ok("error")
        }
        "clean" if run.code() == Some(0) => ran().map(|_| "clean: ran"),
        "clean" => refused().map(|_| "clean: refused"),
        other => Err(format!("expect.tsv: unknown outcome `{other}`")),
    };
    got.map_err(|why| format!("{why}; exit {:?}; stderr: {:.300}", run.code(), run.stderr))
}

#[test]
fn every_corpus_file_has_its_outcome() {
    let listed = manifest();
    let mut names: Vec<String> = listed.iter().map(|(f, _, _)| f.clone()).collect();
    names.sort();
    let on_disk: Vec<String> = entries(&dir()).into_iter().filter(|n| n != "expect.tsv" && n != "generate.py").collect();
    assert_eq!(names, on_disk, "expect.tsv lists exactly the corpus files");
    for f in &on_disk {
        let len = std::fs::metadata(dir().join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len < 50_000, "{f}: {len} bytes; corpus files stay small");
    }
    let mut failures = Vec::new();
    let mut tally: BTreeMap<&str, u32> = BTreeMap::new();
    for (file, outcome, expect) in &listed {
        match check(file, outcome, expect) {
            Ok(label) => *tally.entry(label).or_default() += 1,
            Err(why) => failures.push(format!("{file} (want {outcome} {expect}): {why}")),
        }
    }
    eprintln!("corpus: {} files, {tally:?}, {} failed", listed.len(), failures.len());
    assert!(failures.is_empty(), "{} of {} corpus files:\n{}", failures.len(), listed.len(), failures.join("\n"));
}
