//! The module graph of `src/`: the `crate::` edges between top-level modules
//! (non-test code only) have no cycle, and no pipeline stage imports `config`.
//!
//! Edges are read from the source text: every `crate::name` path, including the
//! grouped form `use crate::{a, b::c}`, outside comments and outside
//! `#[cfg(test)]` items and `tests.rs` files (test code may build fixtures from
//! any module; it is not part of the architecture). Run with
//! `cargo test --test main architecture -- --nocapture` to print the edges.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::util::root;

/// Stages of the pipeline: they take plain data and never the whole experiment.
const PIPELINE_STAGES: &[&str] = &["sim", "observe", "features", "dataset", "protocol", "models", "pose", "count", "track", "matrix", "rng"];

/// The top-level module a file under `src/` belongs to (`src/a.rs`, `src/a/…`).
fn top_module(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "lib" | "main")).then(|| name.to_string())
}

/// The source without comments and without test-only code.
fn production_code(src: &str) -> String {
    let mut out = String::new();
    let mut skip_depth: Option<i64> = None;
    let mut depth: i64 = 0;
    let mut pending_cfg_test = false;
    for line in src.lines() {
        let code = line.split("//").next().unwrap_or("");
        let trimmed = code.trim();
        if trimmed.starts_with("#[cfg(test)]") {
            pending_cfg_test = true;
            continue;
        }
        let opens = code.matches('{').count() as i64;
        let closes = code.matches('}').count() as i64;
        if pending_cfg_test && skip_depth.is_none() && !trimmed.is_empty() {
            pending_cfg_test = false;
            if trimmed.ends_with(';') {
                continue; // `#[cfg(test)] mod tests;` or a one-line item
            }
            skip_depth = Some(depth);
        }
        depth += opens - closes;
        if let Some(d) = skip_depth {
            if depth <= d && (opens > 0 || closes > 0) {
                skip_depth = None;
            }
            continue;
        }
        out.push_str(code);
        out.push('\n');
    }
    out
}

/// Top-level modules named after `crate::` in `code`.
fn crate_refs(code: &str) -> BTreeSet<String> {
    let mut refs = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue; // `$crate::` or an identifier ending in "crate"
        }
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a, b::{c, d}, e}`: the names at nesting level 0.
            let mut level = 0;
            let mut name = String::new();
            let mut at_start = true;
            for c in group.chars() {
                match c {
                    '{' => level += 1,
                    '}' if level == 0 => break,
                    '}' => level -= 1,
                    ',' if level == 0 => {
                        if !name.is_empty() {
                            refs.insert(std::mem::take(&mut name));
                        }
                        at_start = true;
                    }
                    c if level == 0 && at_start && (c.is_alphanumeric() || c == '_') => name.push(c),
                    _ if level == 0 && at_start && !name.is_empty() => {
                        refs.insert(std::mem::take(&mut name));
                        at_start = false;
                    }
                    _ => {}
                }
            }
            if !name.is_empty() {
                refs.insert(name);
            }
        } else {
            let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                refs.insert(name);
            }
        }
    }
    refs
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Edges `from → to` between distinct top-level modules of `src/`.
fn module_edges() -> BTreeMap<String, BTreeSet<String>> {
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let Some(from) = top_module(rel) else { continue };
        if f.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let code = production_code(&std::fs::read_to_string(&f).unwrap());
        let entry = edges.entry(from.clone()).or_default();
        for to in crate_refs(&code) {
            if to != from {
                entry.insert(to);
            }
        }
    }
    edges
}

/// One cycle of the graph, if there is any (depth-first search).
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(n: &str, edges: &BTreeMap<String, BTreeSet<String>>, state: &mut BTreeMap<String, u8>, stack: &mut Vec<String>) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let start = stack.iter().position(|s| s == m).unwrap();
                    let mut cycle = stack[start..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_reader_finds_grouped_and_plain_paths_but_not_comments_or_tests() {
    let src = "use crate::{a, b::{c, d}, e as f};\nuse crate::g::h;\nfn x() { crate::i::j(); } // crate::k\n#[cfg(test)]\nmod tests {\n    use crate::l;\n}\nconst Y: u8 = 0; $crate::m\n";
    let refs = crate_refs(&production_code(src));
    assert_eq!(refs.into_iter().collect::<Vec<_>>(), ["a", "b", "e", "g", "i"]);
    let mut edges = BTreeMap::new();
    edges.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    edges.insert("b".to_string(), BTreeSet::from(["c".to_string()]));
    assert_eq!(find_cycle(&edges), None);
    edges.insert("c".to_string(), BTreeSet::from(["a".to_string()]));
    assert_eq!(find_cycle(&edges), Some(vec!["a".into(), "b".into(), "c".into(), "a".into()]));
}

#[test]
fn top_level_modules_form_no_cycle() {
    let edges = module_edges();
    for (from, tos) in &edges {
        println!("{from} -> {}", tos.iter().cloned().collect::<Vec<_>>().join(", "));
    }
    assert!(edges.len() >= 10, "the reader found the modules of src/: {edges:?}");
    if let Some(cycle) = find_cycle(&edges) {
        panic!("import cycle between top-level modules of src/: {}", cycle.join(" -> "));
    }
}

#[test]
fn no_pipeline_stage_imports_config() {
    let edges = module_edges();
    let bad: Vec<String> = PIPELINE_STAGES.iter().filter(|s| edges.get(**s).is_some_and(|t| t.contains("config"))).map(|s| s.to_string()).collect();
    assert!(bad.is_empty(), "pipeline stages that import config (they must take plain data): {bad:?}");
}
