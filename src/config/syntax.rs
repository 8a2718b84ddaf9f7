//! YAML parser errors rewritten for people: the key (from the serde path), the
//! value (the scalar at the error's position) and what is allowed, instead of
//! the parser's own wording.
//!
//! Must not: check values (each stage's checker does that).

use std::path::Path;

use crate::check::{render_snippet, ConfigError, ConfigErrorKind, Pos};

/// A parser error, rewritten to name the key (from the serde path), the value
/// (the scalar at the error's position) and what is allowed.
pub(super) fn syntax_error(file: &Path, src: &str, e: &serde_saphyr::Error, path: &str) -> ConfigError {
    let pos = e.location().map(|l| Pos::from_location(&l)).unwrap_or(Pos::UNKNOWN);
    let raw = e.without_snippet().to_string();
    let mut msg = raw.lines().next().unwrap_or("malformed YAML").trim().to_string();
    // The parser appends its own "at line x, column y"; we print ours in front.
    if let Some(i) = msg.rfind(" at line ") {
        msg.truncate(i);
    }
    let key = tidy_path(path);
    let snippet = render_snippet(src, pos);
    let value = scalar_at(src, pos);
    let rewrite = |m: &str| -> Option<String> {
        if key == "seed" && (m.starts_with("invalid i128") || m.starts_with("invalid floating point")) {
            return Some(super::SEED_RULE.into());
        }
        if m.starts_with("invalid i64") || m.starts_with("invalid u64") || m.starts_with("invalid integer") {
            return Some("must be an integer".into());
        }
        if m.starts_with("invalid floating point") || m.starts_with("invalid f64") {
            return Some("must be a number".into());
        }
        if m.starts_with("invalid bool") {
            return Some("must be true or false".into());
        }
        None
    };
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        let (field, allowed) = rest.split_once(", expected ").unwrap_or((rest, ""));
        let allowed = allowed.trim_start_matches("one of ").replace('`', "").replace(" or ", ", ");
        let bare = field.trim_matches('`');
        let parent = key.strip_suffix(bare).map(|p| p.trim_end_matches('.')).unwrap_or(&key);
        let place = if parent.is_empty() { "at the top level".to_string() } else { format!("in `{parent}`") };
        return ConfigError::new(file, pos, ConfigErrorKind::Syntax(format!("unknown key {field} {place}; allowed keys: {allowed}")), snippet);
    }
    if msg.starts_with("expected mapping start") && key.is_empty() {
        return ConfigError::new(
            file,
            pos,
            ConfigErrorKind::Syntax("an experiment file is a mapping of keys (name:, seed:, world:, ...), not a list or a single value".into()),
            snippet,
        );
    }
    if msg.starts_with("multiple YAML documents") {
        return ConfigError::new(
            file,
            pos,
            ConfigErrorKind::Syntax("the file holds more than one YAML document (---); put one experiment per file".into()),
            snippet,
        );
    }
    if let Some(dup) = msg.strip_prefix("duplicate mapping key: ") {
        let name = dup.split(',').next().unwrap_or(dup).trim();
        return ConfigError::new(file, pos, ConfigErrorKind::Syntax(format!("duplicate key `{name}`: each key may appear once per section")), snippet);
    }
    match (key.is_empty(), rewrite(&msg)) {
        (false, Some(allowed)) => ConfigError::new(file, pos, ConfigErrorKind::Invalid { key, value: value.unwrap_or_default(), allowed }, snippet),
        (false, None) => ConfigError::new(file, pos, ConfigErrorKind::Syntax(format!("`{key}`: {msg}")), snippet),
        (true, _) => ConfigError::new(file, pos, ConfigErrorKind::Syntax(msg), snippet),
    }
}

/// `flights.count.value` → `flights.count` (the `value` segments are `Spanned`'s).
fn tidy_path(path: &str) -> String {
    if path == "." || path == "?" || path.is_empty() {
        return String::new();
    }
    let p = path.replace(".value", "");
    p.split('.').filter(|seg| !seg.is_empty() && *seg != "?").collect::<Vec<_>>().join(".")
}

/// The scalar text starting at `pos` (up to a comma, bracket, comment or line end).
fn scalar_at(src: &str, pos: Pos) -> Option<String> {
    if !pos.is_known() {
        return None;
    }
    let line = src.lines().nth(pos.line as usize - 1)?;
    let rest: String = line.chars().skip(pos.col.max(1) as usize - 1).collect();
    let end = rest.find([',', ']', '}', '#']).unwrap_or(rest.len());
    let v = rest[..end].trim();
    (!v.is_empty()).then(|| v.to_string())
}
