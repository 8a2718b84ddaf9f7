//! Hostile experiment files: random mutations of every shipped experiment
//! (deleted, duplicated, swapped and re-indented lines, values swapped for
//! other types, huge and tiny numbers, deep nesting, anchors and aliases, stray
//! and non-UTF-8 bytes, truncation), an alias bomb, and a 100 MB file.
//!
//! The bulk goes through the library's loader (`config::load`, microseconds a
//! case); a few cases, mutations of a small version of each shipped file (5
//! flights, 50 samples, 2 folds, one k-NN), go through the binary, whose refusal
//! must be the loader's message word for word and whose success must leave a
//! complete results folder.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::sample::Index;
use serde_json::{Map, Value};
use vfmbench::config;

use super::*;

/// Cases of the loader property.
pub const CASES_LOADER: u32 = 3000;
/// Cases of the binary property.
pub const CASES_BINARY: u32 = 36;

/// Every experiment file shipped under experiments/ (recursively; sweep files,
/// which are not experiments, are left out): (path, bytes).
pub fn shipped() -> Vec<(PathBuf, Vec<u8>)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).expect("experiments/ is readable").flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "yaml") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(&root().join("experiments"), &mut files);
    files.sort();
    let v: Vec<_> = files.into_iter().filter(|p| config::load(p).is_ok()).map(|p| (p.clone(), std::fs::read(&p).expect("readable"))).collect();
    assert!(v.len() >= 6, "the six shipped experiments at least, found {}", v.len());
    v
}

/// Values that replace a scalar: other types, extremes of every numeric kind,
/// YAML 1.1 spellings, tags, anchors, aliases, broken syntax.
#[rustfmt::skip]
fn values() -> Vec<String> {
    let fixed = [
        "0", "-0", "-1", "1", "2", "0.0", "-0.0", "3.5", "1e308", "-1e308", "1.7976931348623157e308", "1e309", "-1e309", "5e-324", "-5e-324",
        "2.2250738585072014e-308", "1e-9", "1e-300", "9223372036854775807", "9223372036854775808", "-9223372036854775808", "-9223372036854775809",
        "18446744073709551615", "18446744073709551616", "99999999999999999999999999999", "4294967296", "65536", "0x7fffffff", "0o777", "0b101", "1_000",
        "+3", ".5", "5.", "1e", ".nan", ".NaN", "NaN", ".inf", "-.inf", "+.inf", "inf", "~", "null", "Null", "", "\"\"", "''", "[]", "{}", "[1]",
        "[1, 2]", "[1, 2, 3]", "[1, 2, 3, 4]", "[.nan, 1]", "[1e308, 1e308, 1e308]", "[0, 0, 0]", "{a: 1}", "true", "false", "True", "yes", "no", "on",
        "off", "y", "n", "\"5\"", "'1e308'", "x", "yaw", "paper", "rendered", "projected", "edge_lines", "knn", "distance", "manhattan", "!!str 5",
        "!!int 5", "!!int x", "!!float 1", "!!float .nan", "!!binary aGVsbG8=", "!!null", "!!bool true", "!!seq [1]", "!!map {}", "!foo 1", "!<tag:x> 1",
        "&a 5", "*a", "*undefined", "&a [*a]", "|\n  block", ">-\n  folded", "|-", "\"\\u0000\"", "\"\\xff\"", "\"\\uD800\"", "\"é\"", "\"日本\"",
        "\u{202e}x", "\t1", "1 # comment", "#", "\"unterminated", "'unterminated", "[1, 2", "{a: ", "]", "}", "- 1", "? a", "a: b: c", "@reserved",
        "`backtick", "%", ",", "&", "*", "!", "|", ">", "\"a\\nb\"", "a\rb", "..", "/", "../..", "C:\\\\x", "\u{feff}1",
    ];
    let mut v: Vec<String> = fixed.iter().map(|s| s.to_string()).collect();
    v.push("x".repeat(5000));
    v.push("9".repeat(400));
    v.push(format!("0.{}1", "0".repeat(400)));
    v
}

/// Lines inserted between others.
#[rustfmt::skip]
fn lines() -> Vec<String> {
    [
        "unknown_key: 1", "  unknown_nested: 1", "    deeper: 1", "---", "...", "--- !!map", "%YAML 1.2", "%YAML 1.1", "%YAML 9.9", "%TAG ! tag:x,2000:",
        "<<: *a", "<<: {seed: 1}", "  <<: {count: 3}", "&a", "*a", "? [a, b]\n: c", "? name\n: x", "\t", "\ttab: 1", "- 1", "name: dup", "seed: 1",
        "seed: -1", "#", "!!map", "a: &a [*a]", "", "   ", "world: {}", "world: ~", "flights: []", "models: []", "models: ~", "targets: []",
        "targets: [x, x]", "models:\n  - model: knn\n    n_neighbors: 0", "dataset: missing.csv", "dataset: \"\"", "outputs: {dir: ''}", "description: *a",
        "name: &a n\nseed: *a", "{", "[", "\"", "'", "- - -", ": :", "key: value: x", "\u{feff}", "\r", "\u{85}", "\u{2028}",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[derive(Debug, Clone, Copy)]
enum Nest {
    FlowSeq,
    FlowMap,
    BlockMap,
    BlockSeq,
}

/// One edit of a file. Line and byte positions are `Index`es, taken modulo the
/// current length when applied.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(Index),
    DuplicateLine(Index),
    SwapLines(Index, Index),
    /// Replace what follows the line's `key:` or `- ` with a value.
    ReplaceValue(Index, String),
    /// Replace the n-th number on the line.
    ReplaceNumber(Index, Index, String),
    /// Add (> 0) or remove (< 0) leading spaces; 0 turns them into a tab.
    Reindent(Index, i8),
    InsertLine(Index, String),
    InsertBytes(Index, Vec<u8>),
    Truncate(Index),
    /// Replace the line's value with a structure `depth` levels deep.
    Deepen(Index, Nest, usize),
}

fn bytes_strategy() -> impl Strategy<Value = Vec<u8>> {
    let special: Vec<Vec<u8>> = vec![
        vec![0x00],
        vec![0xff],
        vec![0xfe, 0xff],
        vec![0xef, 0xbb, 0xbf],
        vec![0xc3, 0x28],
        vec![0xe2, 0x80, 0xa8],
        vec![0xc2, 0x85],
        vec![0xed, 0xa0, 0x80],
        vec![0xf4, 0x90, 0x80, 0x80],
        vec![b'\r'],
        vec![b'\t'],
        vec![0x1b],
        vec![0x7f],
        vec![b':'],
        vec![b'-', b' '],
        vec![b'"'],
        vec![b'\''],
        vec![b'#'],
        vec![b'&'],
        vec![b'*'],
        vec![b'!'],
        vec![b'{'],
        vec![b'['],
        vec![b'\n', b' '],
    ];
    prop_oneof![prop::sample::select(special), prop::collection::vec(any::<u8>(), 1..6)]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let depth = prop::sample::select(vec![2usize, 10, 63, 64, 65, 200, 254, 255, 256, 1000, 5000]);
    let nest = prop::sample::select(vec![Nest::FlowSeq, Nest::FlowMap, Nest::BlockMap, Nest::BlockSeq]);
    prop_oneof![
        3 => any::<Index>().prop_map(Mutation::DeleteLine),
        1 => any::<Index>().prop_map(Mutation::DuplicateLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        6 => (any::<Index>(), prop::sample::select(values())).prop_map(|(l, v)| Mutation::ReplaceValue(l, v)),
        4 => (any::<Index>(), any::<Index>(), prop::sample::select(values())).prop_map(|(l, k, v)| Mutation::ReplaceNumber(l, k, v)),
        1 => (any::<Index>(), -4i8..=4).prop_map(|(l, d)| Mutation::Reindent(l, d)),
        2 => (any::<Index>(), prop::sample::select(lines())).prop_map(|(l, s)| Mutation::InsertLine(l, s)),
        1 => (any::<Index>(), bytes_strategy()).prop_map(|(p, b)| Mutation::InsertBytes(p, b)),
        1 => any::<Index>().prop_map(Mutation::Truncate),
        1 => (any::<Index>(), nest, depth).prop_map(|(l, n, d)| Mutation::Deepen(l, n, d)),
    ]
}

fn deep(kind: Nest, depth: usize, indent: usize) -> String {
    match kind {
        Nest::FlowSeq => format!("{}1{}", "[".repeat(depth), "]".repeat(depth)),
        Nest::FlowMap => format!("{}1{}", "{a: ".repeat(depth), "}".repeat(depth)),
        Nest::BlockMap => (1..=depth).map(|d| format!("\n{}a{d}:", " ".repeat(indent + 2 * d))).collect::<String>() + " 1",
        Nest::BlockSeq => "- ".repeat(depth) + "1",
    }
}

/// Where a line's value starts: after `key: ` / `key:` at the end, or `- `.
fn value_start(line: &[u8]) -> Option<usize> {
    let s = std::str::from_utf8(line).ok()?;
    if let Some(i) = s.find(": ") {
        return Some(i + 2);
    }
    if s.trim_end().ends_with(':') {
        return Some(s.trim_end().len());
    }
    let t = s.trim_start();
    t.starts_with("- ").then(|| s.len() - t.len() + 2)
}

/// Byte ranges of the numbers on a line.
fn numbers(line: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut i = 0;
    while i < line.len() {
        let starts = line[i].is_ascii_digit() || (line[i] == b'-' && line.get(i + 1).is_some_and(u8::is_ascii_digit));
        let word_start = i == 0 || matches!(line[i - 1], b' ' | b'[' | b',' | b'{');
        if starts && word_start {
            let j = i + 1 + line[i + 1..].iter().take_while(|c| c.is_ascii_alphanumeric() || matches!(c, b'.' | b'_' | b'+' | b'-')).count();
            v.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    v
}

/// Apply `m` to `src`. Lines for which `keep` is true are left alone (the
/// binary cases keep their size-limiting lines), as is every byte before
/// `floor` for the byte-level edits.
fn apply(src: &[u8], m: &Mutation, keep: &dyn Fn(&[u8]) -> bool, floor: usize) -> Vec<u8> {
    let mut ls: Vec<Vec<u8>> = src.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
    let n = ls.len();
    let join = |ls: Vec<Vec<u8>>| ls.join(&b'\n');
    let free = |i: usize, ls: &[Vec<u8>]| !keep(&ls[i]);
    match m {
        Mutation::DeleteLine(i) => {
            let i = i.index(n);
            if free(i, &ls) {
                ls.remove(i);
            }
        }
        Mutation::DuplicateLine(i) => {
            let i = i.index(n);
            if free(i, &ls) {
                let l = ls[i].clone();
                ls.insert(i, l);
            }
        }
        Mutation::SwapLines(a, b) => {
            let (a, b) = (a.index(n), b.index(n));
            if free(a, &ls) && free(b, &ls) {
                ls.swap(a, b);
            }
        }
        Mutation::ReplaceValue(i, v) => {
            let i = i.index(n);
            if free(i, &ls) {
                if let Some(at) = value_start(&ls[i]) {
                    ls[i].truncate(at);
                    if !ls[i].ends_with(b" ") {
                        ls[i].push(b' ');
                    }
                    ls[i].extend_from_slice(v.as_bytes());
                }
            }
        }
        Mutation::ReplaceNumber(i, k, v) => {
            let i = i.index(n);
            let nums = numbers(&ls[i]);
            if free(i, &ls) && !nums.is_empty() {
                let (a, b) = nums[k.index(nums.len())];
                ls[i].splice(a..b, v.bytes());
            }
        }
        Mutation::Reindent(i, d) => {
            let i = i.index(n);
            if free(i, &ls) {
                let lead = ls[i].iter().take_while(|&&c| c == b' ').count();
                let rest = ls[i][lead..].to_vec();
                let new_lead = match *d {
                    0 => vec![b'\t'; lead.min(1)],
                    d if d > 0 => vec![b' '; lead + d as usize],
                    d => vec![b' '; lead.saturating_sub(d.unsigned_abs() as usize)],
                };
                ls[i] = [new_lead, rest].concat();
            }
        }
        Mutation::InsertLine(i, s) => {
            let i = i.index(n + 1);
            if i == n || free(i, &ls) {
                ls.insert(i, s.as_bytes().to_vec());
            }
        }
        Mutation::Deepen(i, kind, depth) => {
            let i = i.index(n);
            if free(i, &ls) {
                if let Some(at) = value_start(&ls[i]) {
                    let indent = ls[i].iter().take_while(|&&c| c == b' ').count();
                    ls[i].truncate(at);
                    ls[i].extend_from_slice(deep(*kind, *depth, indent).as_bytes());
                }
            }
        }
        Mutation::InsertBytes(p, b) => {
            let mut s = src.to_vec();
            let at = floor + p.index(s.len() - floor + 1);
            s.splice(at..at, b.iter().copied());
            return s;
        }
        Mutation::Truncate(p) => {
            let mut s = src.to_vec();
            s.truncate(floor + p.index(s.len() - floor + 1));
            return s;
        }
    }
    join(ls)
}

fn apply_all(src: &[u8], ms: &[Mutation], keep: &dyn Fn(&[u8]) -> bool, floor: usize) -> Vec<u8> {
    ms.iter().fold(src.to_vec(), |s, m| apply(&s, m, keep, floor.min(s.len())))
}

/// Write `bytes` as `dir/case.yaml` and load it with the library.
fn load_case(dir: &Path, bytes: &[u8]) -> (PathBuf, Result<config::Experiment, config::ConfigError>) {
    let path = dir.join("case.yaml");
    std::fs::write(&path, bytes).expect("writable");
    let res = config::load(&path);
    (path, res)
}

/// The loader's answer must be an experiment or an error that names the file
/// (and a line within it, when it gives one), in bounded words.
fn check_loader(path: &Path, bytes: &[u8], res: &Result<config::Experiment, config::ConfigError>) -> Result<(), String> {
    match res {
        Ok(exp) => {
            if exp.models.is_empty() || exp.targets.is_empty() {
                return Err("accepted with no models or no targets".into());
            }
            if exp.name.is_empty() || exp.name.contains(['/', '\\']) || exp.results_dir().file_name().is_none_or(|n| n != exp.name.as_str()) {
                return Err(format!("accepted name {:?} does not name one folder", exp.name));
            }
            Ok(())
        }
        Err(e) => {
            let msg = e.to_string();
            if !msg.starts_with(&path.display().to_string()) || e.file != path {
                return Err(format!("the error does not start with the file name: {msg}"));
            }
            let n_lines = bytes.split(|&b| b == b'\n').count() as u64;
            if e.pos.is_known() && e.pos.line > n_lines + 1 {
                return Err(format!("line {} of a {n_lines}-line file: {msg}", e.pos.line));
            }
            if msg.len() > 8 * 1024 {
                return Err(format!("a {}-byte message", msg.len()));
            }
            Ok(())
        }
    }
}

fn shown_case(bytes: &[u8]) -> String {
    let s = String::from_utf8_lossy(bytes);
    if s.len() > 3000 {
        format!("{}… ({} bytes)", &s[..s.char_indices().nth(3000).map_or(s.len(), |(i, _)| i)], bytes.len())
    } else {
        s.into_owned()
    }
}

/// Any mutation of any shipped experiment: the loader returns an experiment
/// or an error naming the file (and a line within it) — never a panic.
#[test]
fn loader_survives_mutated_experiments() {
    let files = shipped_cached();
    battery("yaml loader", CASES_LOADER, 0x9e37_79b9_7f4a_7c15, (any::<Index>(), prop::collection::vec(mutation(), 1..5)), |(file, ms)| {
        let (orig, src) = &files[file.index(files.len())];
        let bytes = apply_all(src, ms, &|_| false, 0);
        let tmp = scratch();
        let (path, res) = load_case(tmp.path(), &bytes);
        check_loader(&path, &bytes, &res).map_err(|why| format!("{} mutated: {why}\n--- file ---\n{}", shown(orig).display(), shown_case(&bytes)))?;
        Ok(if res.is_ok() { "accepted" } else { "refused" })
    });
}

fn shipped_cached() -> &'static [(PathBuf, Vec<u8>)] {
    static S: OnceLock<Vec<(PathBuf, Vec<u8>)>> = OnceLock::new();
    S.get_or_init(shipped)
}

/// Emit a JSON value as block YAML (flow lists of scalars), in key order.
fn emit(v: &Map<String, Value>, indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    for (k, val) in v {
        match val {
            Value::Object(m) if !m.is_empty() => {
                out.push_str(&format!("{pad}{k}:\n"));
                emit(m, indent + 2, out);
            }
            Value::Array(a) if a.iter().any(|x| x.is_object()) => {
                out.push_str(&format!("{pad}{k}:\n"));
                for item in a {
                    if let Value::Object(m) = item {
                        let mut body = String::new();
                        emit(m, indent + 4, &mut body);
                        out.push_str(&format!("{pad}  - {}", body.trim_start()));
                    }
                }
            }
            other => out.push_str(&format!("{pad}{k}: {}\n", scalar(other))),
        }
    }
}

fn scalar(v: &Value) -> String {
    match v {
        Value::String(s) => {
            let plain = s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && s.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
                && !matches!(s.to_ascii_lowercase().as_str(), "true" | "false" | "null" | "yes" | "no" | "on" | "off" | "y" | "n");
            if plain {
                s.clone()
            } else {
                serde_json::to_string(s).unwrap_or_default()
            }
        }
        Value::Array(a) => format!("[{}]", a.iter().map(scalar).collect::<Vec<_>>().join(", ")),
        Value::Object(m) if m.is_empty() => "{}".into(),
        Value::Null => "null".into(),
        other => other.to_string(),
    }
}

/// A small, fast version of a shipped experiment: its name and every key it
/// sets, but 5 flights of 50 samples, 2 folds and one k-NN (whose
/// hyper-parameters stay open to mutation).
fn small_version(src: &[u8]) -> String {
    let doc: Value = serde_saphyr::from_slice_with_options(src, config::yaml_options()).expect("a shipped experiment is YAML");
    let Value::Object(mut doc) = doc else { panic!("a shipped experiment is a mapping") };
    let mut out = Map::new();
    let name = doc.remove("name").unwrap_or(Value::String("small".into()));
    out.insert("name".into(), name);
    let knn = serde_json::json!({"model": "knn", "n_neighbors": 5, "weights": "uniform", "metric": "euclidean"});
    out.insert("models".into(), Value::Array(vec![knn]));
    doc.remove("models");
    let mut flights = Map::new();
    flights.insert("count".into(), 5.into());
    flights.insert("samples".into(), 50.into());
    if let Some(Value::Object(f)) = doc.remove("flights") {
        flights.extend(f.into_iter().filter(|(k, _)| k != "count" && k != "samples"));
    }
    out.insert("flights".into(), Value::Object(flights));
    let mut protocol = Map::new();
    protocol.insert("cv_folds".into(), 2.into());
    if let Some(Value::Object(p)) = doc.remove("protocol") {
        protocol.extend(p.into_iter().filter(|(k, _)| k != "cv_folds"));
    }
    out.insert("protocol".into(), Value::Object(protocol));
    out.extend(doc);
    let mut s = String::new();
    emit(&out, 0, &mut s);
    s
}

/// The lines of a small version that keep it small.
fn size_line(line: &[u8]) -> bool {
    let t = String::from_utf8_lossy(line);
    let t = t.trim();
    ["name:", "models:", "- model:", "flights:", "count:", "samples:", "protocol:", "cv_folds:"].iter().any(|p| t.starts_with(p))
}

/// Run one small-version case through the library and the binary and check
/// that they agree and that the outcome is one of the two classes.
fn check_binary(bytes: &[u8]) -> Result<&'static str, String> {
    let tmp = scratch();
    let (path, res) = load_case(tmp.path(), bytes);
    check_loader(&path, bytes, &res)?;
    let run = vfmbench(tmp.path(), &["experiment", "case.yaml", "--no-report"]);
    check_no_crash(&run)?;
    let prefix = format!("{}{}", tmp.path().display(), std::path::MAIN_SEPARATOR);
    let left: Vec<String> = entries(tmp.path()).into_iter().filter(|n| n != "case.yaml").collect();
    match res {
        Err(e) => {
            let want = format!("error: {}\n", e.to_string().replace(&prefix, ""));
            if run.stderr != want {
                return Err(format!("the binary's message differs from the loader's:\n  binary: {:?}\n  loader: {want:?}", run.stderr));
            }
            check_refusal(&run, "case.yaml")?;
            if !left.is_empty() {
                return Err(format!("a refused file left {left:?}"));
            }
            Ok("refused")
        }
        Ok(exp) => {
            if run.code() == Some(2) {
                // Valid, but it cannot run (e.g. too few frames see a marker):
                // a clean refusal that writes nothing.
                if !run.stderr.starts_with("error: ") || !left.is_empty() {
                    return Err(format!("a failed run: {:?}, left {left:?}", run.stderr));
                }
                eprintln!("note: valid but refused at run time: {}", run.stderr.lines().next().unwrap_or_default());
                return Ok("valid, refused at run time");
            }
            if exp.outputs.dir.as_os_str().is_empty() || exp.outputs.dir.is_absolute() {
                return Err(format!("accepted a results root of {:?}", exp.outputs.dir));
            }
            check_success(&run, &tmp.path().join(&exp.outputs.dir), &exp.name).map(|_| "ran")
        }
    }
}

/// Mutations of the small version of each shipped experiment, through
/// `vfmbench experiment`: the loader's refusal word for word (exit 2, no
/// results), or a complete run.
#[test]
fn binary_agrees_with_the_loader_on_mutated_experiments() {
    let files = shipped_cached();
    battery("yaml binary", CASES_BINARY, 0x2545_f491_4f6c_dd1d, (any::<Index>(), prop::collection::vec(mutation(), 1..4)), |(file, ms)| {
        let (orig, src) = &files[file.index(files.len())];
        let small = small_version(src);
        // Byte-level edits only after the last size-limiting line.
        let floor = small.lines().take_while(|l| !l.trim_start().starts_with("cv_folds:")).map(|l| l.len() + 1).sum::<usize>();
        let bytes = apply_all(small.as_bytes(), ms, &size_line, floor);
        check_binary(&bytes).map_err(|why| format!("small {} mutated: {why}\n--- file ---\n{}", shown(orig).display(), shown_case(&bytes)))
    });
}

#[test]
fn every_small_version_runs() {
    // The binary property's starting points are valid and fast: each shipped
    // experiment, made small, runs to a complete results folder.
    for (p, src) in shipped_cached() {
        let small = small_version(src);
        if let Err(why) = check_binary(small.as_bytes()) {
            panic!("small {}: {why}\n{small}", shown(p).display());
        }
    }
}

/// The billion-laughs bomb: nine levels of nine aliases (9⁹ leaves) under a
/// key that the loader reads; it must be refused at once, not expanded.
fn alias_bomb(indent: &str) -> String {
    let mut s = format!("{indent}l0: &l0 [\"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\"]\n");
    for i in 1..10 {
        s.push_str(&format!("{indent}l{i}: &l{i} [{}]\n", vec![format!("*l{}", i - 1); 9].join(", ")));
    }
    s
}

/// Hand-written cases of this module (the alias bombs, the deep nestings, the
/// encodings, five spellings and the small version of each shipped file, the
/// two 100 MB files).
pub fn hand_cases() -> usize {
    ALIAS_BOMBS + NESTS.len() * DEPTHS.len() + ENCODINGS + (SPELLINGS + 1) * shipped_cached().len() + 2
}

const ALIAS_BOMBS: usize = 6;
const NESTS: [Nest; 4] = [Nest::FlowSeq, Nest::FlowMap, Nest::BlockMap, Nest::BlockSeq];
const DEPTHS: [usize; 4] = [64, 65, 256, 10_000];
const ENCODINGS: usize = 5;
const SPELLINGS: usize = 5;

#[test]
fn alias_bombs_are_refused_without_expanding() {
    let tmp = scratch();
    let flow_targets = {
        let mut s = String::from("name: bomb\ntargets: [&l0 [x, x, x, x, x, x, x, x, x]");
        for i in 1..10 {
            s.push_str(&format!(", &l{i} [{}]", vec![format!("*l{}", i - 1); 9].join(", ")));
        }
        s + "]\n"
    };
    let cases: [(&str, String, &str); ALIAS_BOMBS] = [
        ("top.yaml", format!("name: bomb\n{}", alias_bomb("")), "unknown key `l0` at the top level"),
        ("model.yaml", format!("name: bomb\nmodels:\n  - model: knn\n{}", alias_bomb("    ")), "unknown key `l0` in `models[0]`"),
        ("world.yaml", format!("name: bomb\nworld:\n{}", alias_bomb("  ")), "unknown key `l0` in `world`"),
        ("targets.yaml", flow_targets, "`targets[0]`"),
        ("undefined.yaml", "name: x\ndescription: *nowhere\n".to_string(), "alias references unknown anchor"),
        ("hall.yaml", "name: bomb\nworld:\n  hall_m: &h [10, 15, 5]\nflights:\n  altitude_m: *h\n".to_string(), "flights.altitude_m"),
    ];
    for (name, src, expect) in cases {
        std::fs::write(tmp.path().join(name), &src).unwrap();
        let e = config::load(&tmp.path().join(name)).expect_err(name).to_string();
        assert!(e.contains(expect), "{name}: expected `{expect}` in: {e}");
        let run = vfmbench(tmp.path(), &["experiment", name]);
        check_refusal(&run, name).unwrap_or_else(|why| panic!("{name}: {why}; stderr: {}", run.stderr));
    }
    assert_eq!(entries(tmp.path()).len(), ALIAS_BOMBS, "nothing but the files: {:?}", entries(tmp.path()));
}

#[test]
fn deep_nesting_is_refused_without_overflowing_the_stack() {
    let tmp = scratch();
    for (i, kind) in NESTS.into_iter().enumerate() {
        for depth in DEPTHS {
            let name = format!("deep{i}_{depth}.yaml");
            let src = format!("name: deep\nseed: {}\n", deep(kind, depth, 0));
            std::fs::write(tmp.path().join(&name), &src).unwrap();
            // Through the binary: a stack overflow would kill the test process.
            let run = vfmbench(tmp.path(), &["experiment", &name]);
            check_refusal(&run, &format!("{name}:")).unwrap_or_else(|why| panic!("{name} ({kind:?}, {depth}): {why}; stderr: {}", run.stderr));
        }
    }
    assert!(!tmp.path().join("results").exists());
}

#[test]
fn non_utf8_and_other_encodings_are_refused_naming_the_file() {
    let tmp = scratch();
    let cases: [(&str, Vec<u8>); ENCODINGS] = [
        ("latin1.yaml", b"name: caf\xe9\n".to_vec()),
        ("comment.yaml", b"name: x\n# \xff\xfe\n".to_vec()),
        ("utf16le.yaml", "\u{feff}name: x\n".encode_utf16().flat_map(u16::to_le_bytes).collect()),
        ("surrogate.yaml", b"name: \xed\xa0\x80\n".to_vec()),
        ("overlong.yaml", b"name: \xc0\xaf\n".to_vec()),
    ];
    for (name, bytes) in cases {
        std::fs::write(tmp.path().join(name), &bytes).unwrap();
        let run = vfmbench(tmp.path(), &["experiment", name]);
        check_refusal(&run, name).unwrap_or_else(|why| panic!("{name}: {why}; stderr: {}", run.stderr));
        assert!(run.stderr.contains("UTF-8"), "{name}: says what is wrong: {}", run.stderr);
    }
    assert!(!tmp.path().join("results").exists());
}

#[test]
fn crlf_bom_and_trailing_noise_mean_the_same_experiment() {
    // Line endings, a byte-order mark, trailing blanks and a final document end
    // marker do not change what a shipped experiment says.
    let tmp = scratch();
    for (p, src) in shipped_cached() {
        let want = config::load(p).unwrap();
        let text = String::from_utf8(src.clone()).unwrap();
        let variants: [(&str, String); SPELLINGS] = [
            ("crlf", text.replace('\n', "\r\n")),
            ("bom", format!("\u{feff}{text}")),
            ("trailing", format!("{text}\n\n   \n# end\n")),
            ("end-marker", format!("{text}...\n")),
            ("no-final-newline", text.trim_end().to_string()),
        ];
        for (what, v) in variants {
            let f = tmp.path().join(p.file_name().unwrap());
            std::fs::write(&f, v).unwrap();
            match config::load(&f) {
                Ok(got) => {
                    let mut want = want.clone();
                    // A `dataset:` path resolves next to the file, which moved.
                    if let (config::Source::Dataset(_), config::Source::Dataset(p)) = (&want.source, &got.source) {
                        want.source = config::Source::Dataset(p.clone());
                    }
                    assert_eq!(got, want, "{} ({what}) means something else", shown(p).display());
                }
                Err(e) => panic!("{} ({what}) is refused: {e}", shown(p).display()),
            }
        }
    }
}

#[test]
fn a_100_mb_experiment_file_is_read_or_refused_in_bounded_time() {
    // Generated here, never committed: a small experiment padded to 100 MB,
    // once with comments (valid: it runs) and once with one 100 MB scalar (over
    // the parser's scalar budget: refused, and the message stays short).
    let tmp = scratch();
    let head = "name: big\nflights: {count: 5, samples: 50}\nprotocol: {cv_folds: 2}\nmodels: [{model: knn}]\ntargets: [x]\n";
    const SIZE: usize = 100 * 1024 * 1024;
    let mut s = String::with_capacity(SIZE + 200);
    s.push_str(head);
    let comment = format!("# {}\n", "x".repeat(97));
    while s.len() < SIZE {
        s.push_str(&comment);
    }
    std::fs::write(tmp.path().join("big.yaml"), &s).unwrap();
    drop(s);
    let run = vfmbench(tmp.path(), &["experiment", "big.yaml", "--no-report"]);
    check_success(&run, &tmp.path().join("results"), "big").unwrap_or_else(|why| panic!("100 MB of comments: {why}; stderr: {}", run.stderr));
    std::fs::remove_file(tmp.path().join("big.yaml")).unwrap();
    std::fs::remove_dir_all(tmp.path().join("results")).unwrap();

    let mut s = String::with_capacity(SIZE + 200);
    s.push_str(head);
    s.push_str("description: \"");
    s.extend(std::iter::repeat_n('y', SIZE));
    s.push_str("\"\n");
    std::fs::write(tmp.path().join("huge.yaml"), &s).unwrap();
    drop(s);
    let run = vfmbench(tmp.path(), &["experiment", "huge.yaml"]);
    check_refusal(&run, "huge.yaml:6:").unwrap_or_else(|why| panic!("a 100 MB scalar: {why}; stderr: {:.400}", run.stderr));
    assert!(run.stderr.len() < 2000, "a short message, not the scalar: {} bytes", run.stderr.len());
    assert_eq!(entries(tmp.path()), ["huge.yaml"]);
}
