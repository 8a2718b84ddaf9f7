//! Configuration errors (of an experiment file, a sweep file or any section): every one names the file, line and column, the key, the
//! value and what is allowed, and shows the offending line with a caret.
//!
//! What is shown stays short whatever the input: a long source line is cut to a
//! window around the caret and a long value or message is cut in the middle, so
//! a hostile file (a 100 MB scalar on one line) cannot flood the terminal.

use std::fmt;
use std::path::{Path, PathBuf};

/// A position in a YAML file (1-based line and column; 0 = unknown).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pos {
    pub line: u64,
    pub col: u64,
}

impl Pos {
    pub const UNKNOWN: Pos = Pos { line: 0, col: 0 };

    pub fn from_location(l: &serde_saphyr::Location) -> Pos {
        Pos { line: l.line(), col: l.column() }
    }

    pub fn is_known(&self) -> bool {
        self.line > 0
    }
}

/// What went wrong in an experiment file.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io(String),
    /// The YAML is malformed, has an unknown key or a value of the wrong type
    /// (reported by the YAML parser, with its own location).
    Syntax(String),
    /// A well-formed value that is not allowed.
    Invalid { key: String, value: String, allowed: String },
}

/// What a [`ConfigError`] holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigErrorData {
    pub file: PathBuf,
    pub pos: Pos,
    pub kind: ConfigErrorKind,
    /// The offending source line with a caret under the column, if known.
    pub snippet: Option<String>,
}

/// An error in an experiment file, with where it is (boxed: errors are rare and
/// `Result<_, ConfigError>` stays small).
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(Box<ConfigErrorData>);

impl std::ops::Deref for ConfigError {
    type Target = ConfigErrorData;
    fn deref(&self) -> &ConfigErrorData {
        &self.0
    }
}

impl ConfigError {
    pub fn new(file: &Path, pos: Pos, kind: ConfigErrorKind, snippet: Option<String>) -> Self {
        ConfigError(Box::new(ConfigErrorData { file: file.to_path_buf(), pos, kind, snippet }))
    }

    pub fn io(file: &Path, err: &std::io::Error) -> Self {
        Self::new(file, Pos::UNKNOWN, ConfigErrorKind::Io(err.to_string()), None)
    }

    /// The message without the location and snippet (for errors whose location
    /// is not in a file the user wrote, e.g. a generated sweep setting).
    pub fn kind_message(&self) -> String {
        match &self.kind {
            ConfigErrorKind::Io(e) | ConfigErrorKind::Syntax(e) => elide(e, MAX_MESSAGE_CHARS).into_owned(),
            ConfigErrorKind::Invalid { key, value, allowed } => {
                format!("`{}` = {}: {}", elide(key, MAX_VALUE_CHARS), elide(value, MAX_VALUE_CHARS), elide(allowed, MAX_MESSAGE_CHARS))
            }
        }
    }

    /// The dotted key this error is about, if it is a value error.
    pub fn key(&self) -> Option<&str> {
        match &self.kind {
            ConfigErrorKind::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// Longest value (or key) shown in a message, in characters.
const MAX_VALUE_CHARS: usize = 120;
/// Longest message text shown, in characters.
const MAX_MESSAGE_CHARS: usize = 1000;
/// Characters of a long source line shown on each side of the caret.
const SNIPPET_CONTEXT_CHARS: usize = 60;

/// `s` itself, or its start and end around `…` when it is over `max` characters
/// (shared by every message that may echo user input: config and dataset errors).
pub fn elide(s: &str, max: usize) -> std::borrow::Cow<'_, str> {
    let n = s.chars().count();
    if n <= max {
        return s.into();
    }
    let keep = max / 2;
    let head: String = s.chars().take(keep).collect();
    let tail: String = s.chars().skip(n - keep).collect();
    format!("{head} … ({n} characters) … {tail}").into()
}

/// The source line `pos.line` with a caret under `pos.col`, formatted like rustc.
/// A line longer than about two windows is cut to a window around the caret.
pub fn render_snippet(src: &str, pos: Pos) -> Option<String> {
    if !pos.is_known() {
        return None;
    }
    let line = src.lines().nth(usize::try_from(pos.line - 1).ok()?)?;
    let num = pos.line.to_string();
    let pad = " ".repeat(num.len());
    let caret_at = usize::try_from(pos.col.max(1) - 1).unwrap_or(usize::MAX);
    let ctx = SNIPPET_CONTEXT_CHARS;
    let (start, shown): (usize, String) = if line.len() <= 2 * ctx + 20 {
        (0, line.to_string())
    } else {
        let start = caret_at.saturating_sub(ctx);
        let body: String = line.chars().skip(start).take(2 * ctx).collect();
        let more_after = line.chars().nth(start.saturating_add(2 * ctx)).is_some();
        (start, format!("{}{body}{}", if start > 0 { "…" } else { "" }, if more_after { "…" } else { "" }))
    };
    let lead = usize::from(start > 0);
    let caret_pad: String = std::iter::repeat_n(' ', lead)
        .chain(line.chars().skip(start).take(caret_at.saturating_sub(start)).map(|c| if c == '\t' { '\t' } else { ' ' }))
        .collect();
    Some(format!("{pad} |\n{num} | {shown}\n{pad} | {caret_pad}^"))
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file.display();
        let at = if self.pos.is_known() { format!("{file}:{}:{}", self.pos.line, self.pos.col) } else { file.to_string() };
        match &self.kind {
            ConfigErrorKind::Io(e) => write!(f, "{at}: cannot read the experiment file: {}", elide(e, MAX_MESSAGE_CHARS))?,
            _ => write!(f, "{at}: {}", self.kind_message())?,
        }
        if let Some(s) = &self.snippet {
            write!(f, "\n{s}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_line_is_shown_whole_with_the_caret_under_the_column() {
        let s = render_snippet("name: x\nseed: -1\n", Pos { line: 2, col: 7 }).unwrap();
        assert_eq!(s, "  |\n2 | seed: -1\n  |       ^");
    }

    #[test]
    fn a_long_line_is_cut_to_a_window_around_the_caret() {
        let line = format!("description: \"{}\"", "y".repeat(100_000));
        let s = render_snippet(&line, Pos { line: 1, col: 50_000 }).unwrap();
        assert!(s.len() < 400, "{} bytes", s.len());
        let lines: Vec<&str> = s.lines().collect();
        let (text, caret) = (lines[1].strip_prefix("1 | ").unwrap(), lines[2].strip_prefix("  | ").unwrap());
        assert!(text.starts_with('…') && text.ends_with('…'), "{text}");
        // The caret sits under the 50,000th character, which the window starts 60 before.
        assert_eq!(caret.chars().count(), 1 + 60 + 1);
        assert!(caret.ends_with('^'));
        // At the start of the line: no leading ellipsis, caret in place.
        let s = render_snippet(&line, Pos { line: 1, col: 3 }).unwrap();
        assert!(s.lines().nth(1).unwrap().starts_with("1 | description") && s.lines().nth(2).unwrap() == "  |   ^", "{s}");
    }

    #[test]
    fn long_values_and_messages_are_cut_in_the_middle() {
        let e = ConfigError::new(
            Path::new("e.yaml"),
            Pos { line: 1, col: 7 },
            ConfigErrorKind::Invalid { key: "seed".into(), value: "9".repeat(10_000), allowed: "must be an integer".into() },
            None,
        );
        let m = e.to_string();
        assert!(m.len() < 300 && m.starts_with("e.yaml:1:7: `seed` = 999") && m.contains("(10000 characters)") && m.ends_with(": must be an integer"), "{m}");
        let e = ConfigError::new(
            Path::new("e.yaml"),
            Pos::UNKNOWN,
            ConfigErrorKind::Syntax(format!("unknown key `{}`; allowed keys: name", "k".repeat(5000))),
            None,
        );
        let m = e.to_string();
        assert!(m.len() < 1100 && m.ends_with("allowed keys: name"), "{m}");
        // Short ones are untouched.
        assert_eq!(elide("abc", 3), "abc");
    }
}
