//! The bottom of the configuration: what every stage uses to check its own YAML
//! section — spans (`Sp`, [`Pos`]), the [`Checker`] that turns raw, span-carrying
//! values into checked ones or into a [`ConfigError`] naming the file, line,
//! column, key, value and what is allowed, and the shared name rule.
//!
//! Each stage owns its section (its `Raw…` type, its checked type with
//! documented defaults and its checker: `sim::settings`, `features`, `protocol`,
//! `models`); `config` composes them. So every rejection reads the same way.
//!
//! Must not: import any other module of the crate (it sits below all of them),
//! know any section's keys, or read files.

mod error;

pub use error::{elide, render_snippet, ConfigError, ConfigErrorData, ConfigErrorKind, Pos};

use std::fmt::Display;
use std::path::Path;

/// The rule for names that become folder or column names (`name:` of an
/// experiment, a sweep or a models entry).
pub const NAME_RULE: &str = "must be 1-64 characters of A-Z a-z 0-9 _ - . (not starting with '.')";

/// Whether `s` follows [`NAME_RULE`].
pub fn valid_name(s: &str) -> bool {
    !s.is_empty() && s.len() <= 64 && !s.starts_with('.') && s.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// A YAML value with its location.
pub type Sp<T> = serde_saphyr::Spanned<T>;

/// The location of a spanned value.
pub fn pos_of<T>(v: &Sp<T>) -> Pos {
    Pos::from_location(&v.referenced)
}

/// One end of an allowed interval.
#[derive(Debug, Clone, Copy)]
pub enum Bound {
    /// No bound on this side.
    Open,
    /// The value may equal the bound.
    Incl(f64),
    /// The value must be strictly beyond the bound.
    Excl(f64),
}

/// An allowed interval for a number, with the unit used in messages.
#[derive(Debug, Clone, Copy)]
pub struct Interval {
    pub lo: Bound,
    pub hi: Bound,
}

impl Interval {
    pub const fn new(lo: Bound, hi: Bound) -> Self {
        Interval { lo, hi }
    }
    /// `[lo, hi]`
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Interval { lo: Bound::Incl(lo), hi: Bound::Incl(hi) }
    }
    /// `(0, ∞)`
    pub const POSITIVE: Interval = Interval { lo: Bound::Excl(0.0), hi: Bound::Open };
    /// `[0, ∞)`
    pub const NON_NEGATIVE: Interval = Interval { lo: Bound::Incl(0.0), hi: Bound::Open };

    pub fn contains(&self, v: f64) -> bool {
        let lo_ok = match self.lo {
            Bound::Open => true,
            Bound::Incl(b) => v >= b,
            Bound::Excl(b) => v > b,
        };
        let hi_ok = match self.hi {
            Bound::Open => true,
            Bound::Incl(b) => v <= b,
            Bound::Excl(b) => v < b,
        };
        lo_ok && hi_ok
    }

    /// Human-readable, e.g. `a number in (0, 180)`.
    pub fn describe(&self, what: &str) -> String {
        let lo = match self.lo {
            Bound::Open => "(-inf".to_string(),
            Bound::Incl(b) => format!("[{}", fmt_num(b)),
            Bound::Excl(b) => format!("({}", fmt_num(b)),
        };
        let hi = match self.hi {
            Bound::Open => "inf)".to_string(),
            Bound::Incl(b) => format!("{}]", fmt_num(b)),
            Bound::Excl(b) => format!("{})", fmt_num(b)),
        };
        format!("must be {what} in {lo}, {hi}")
    }
}

fn fmt_num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// Checks values of one experiment file.
#[derive(Debug, Clone, Copy)]
pub struct Checker<'a> {
    pub file: &'a Path,
    pub src: &'a str,
}

impl<'a> Checker<'a> {
    pub fn new(file: &'a Path, src: &'a str) -> Self {
        Checker { file, src }
    }

    /// Where a top-level key (`world:` …) starts, for errors about a whole section.
    pub fn top_key_pos(&self, key: &str) -> Pos {
        self.src
            .lines()
            .position(|l| l.strip_prefix(key).is_some_and(|rest| rest.trim_start().starts_with(':')))
            .map_or(Pos::UNKNOWN, |i| Pos { line: i as u64 + 1, col: 1 })
    }

    /// An error about `key` at `pos`.
    pub fn invalid(&self, key: &str, pos: Pos, value: impl Display, allowed: impl Into<String>) -> ConfigError {
        ConfigError::new(
            self.file,
            pos,
            ConfigErrorKind::Invalid { key: key.to_string(), value: value.to_string(), allowed: allowed.into() },
            render_snippet(self.src, pos),
        )
    }

    /// A number in `range`; `default` when absent. NaN and infinities are rejected.
    pub fn f64_in(&self, key: &str, v: &Option<Sp<f64>>, default: f64, range: Interval) -> Result<f64, ConfigError> {
        match v {
            None => Ok(default),
            Some(s) => self.f64_value(key, s, range),
        }
    }

    /// A present number in `range`.
    pub fn f64_value(&self, key: &str, s: &Sp<f64>, range: Interval) -> Result<f64, ConfigError> {
        let x = s.value;
        if !x.is_finite() {
            return Err(self.invalid(key, pos_of(s), x, range.describe("a finite number")));
        }
        if !range.contains(x) {
            return Err(self.invalid(key, pos_of(s), fmt_num(x), range.describe("a number")));
        }
        Ok(x)
    }

    /// An integer in `[lo, hi]`; `default` when absent.
    pub fn int_in(&self, key: &str, v: &Option<Sp<i64>>, default: i64, lo: i64, hi: i64) -> Result<i64, ConfigError> {
        match v {
            None => Ok(default),
            Some(s) => self.int_value(key, s, lo, hi),
        }
    }

    pub fn int_value(&self, key: &str, s: &Sp<i64>, lo: i64, hi: i64) -> Result<i64, ConfigError> {
        if s.value < lo || s.value > hi {
            let allowed = if hi == i64::MAX { format!("must be an integer >= {lo}") } else { format!("must be an integer in [{lo}, {hi}]") };
            return Err(self.invalid(key, pos_of(s), s.value, allowed));
        }
        Ok(s.value)
    }

    /// An unsigned count in `[lo, hi]`.
    pub fn count_in(&self, key: &str, v: &Option<Sp<i64>>, default: usize, lo: usize, hi: usize) -> Result<usize, ConfigError> {
        Ok(self.int_in(key, v, default as i64, lo as i64, hi.min(i64::MAX as usize) as i64)? as usize)
    }

    /// One of `allowed` (exact, case-sensitive); `default` when absent.
    pub fn choice<'s>(&self, key: &str, v: &'s Option<Sp<String>>, default: &'s str, allowed: &[&str]) -> Result<&'s str, ConfigError> {
        match v {
            None => Ok(default),
            Some(s) => self.choice_value(key, s, allowed),
        }
    }

    pub fn choice_value<'s>(&self, key: &str, s: &'s Sp<String>, allowed: &[&str]) -> Result<&'s str, ConfigError> {
        if allowed.contains(&s.value.as_str()) {
            Ok(&s.value)
        } else {
            Err(self.invalid(key, pos_of(s), format!("{:?}", s.value), format!("must be one of: {}", allowed.join(", "))))
        }
    }

    pub fn bool_or(&self, v: &Option<Sp<bool>>, default: bool) -> bool {
        v.as_ref().map_or(default, |s| s.value)
    }

    /// A list of exactly `N` numbers, each in `range`.
    pub fn f64_array<const N: usize>(&self, key: &str, v: &Option<Sp<Vec<f64>>>, default: [f64; N], range: Interval) -> Result<[f64; N], ConfigError> {
        let Some(s) = v else { return Ok(default) };
        if s.value.len() != N {
            return Err(self.invalid(key, pos_of(s), format!("{:?}", s.value), format!("must be a list of {N} numbers")));
        }
        let mut out = [0.0; N];
        for (i, &x) in s.value.iter().enumerate() {
            if !x.is_finite() || !range.contains(x) {
                return Err(self.invalid(&format!("{key}[{i}]"), pos_of(s), format!("{:?}", s.value), range.describe("each value a number")));
            }
            out[i] = x;
        }
        Ok(out)
    }

    /// A `[min, max]` pair with `min <= max`, each in `range`.
    pub fn f64_range(&self, key: &str, v: &Option<Sp<Vec<f64>>>, default: [f64; 2], range: Interval) -> Result<[f64; 2], ConfigError> {
        let r = self.f64_array::<2>(key, v, default, range)?;
        if r[0] > r[1] {
            let p = v.as_ref().map_or(Pos::UNKNOWN, pos_of);
            return Err(self.invalid(key, p, format!("{r:?}"), "must be [min, max] with min <= max"));
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        for ok in ["paper", "x_axis", "a.b-c_1", &"n".repeat(64)] {
            assert!(valid_name(ok), "{ok}");
        }
        for bad in ["", ".hidden", "a/b", "a b", "é", &"n".repeat(65)] {
            assert!(!valid_name(bad), "{bad}");
        }
    }

    #[test]
    fn top_keys() {
        let ck = Checker::new(
            Path::new("e.yaml"),
            "name: x
world:
  hall_m: [1, 2, 3]
",
        );
        assert_eq!(ck.top_key_pos("world"), Pos { line: 2, col: 1 });
        assert_eq!(ck.top_key_pos("flights"), Pos::UNKNOWN);
    }

    #[test]
    fn intervals() {
        let i = Interval::new(Bound::Excl(0.0), Bound::Incl(1.0));
        assert!(!i.contains(0.0));
        assert!(i.contains(1.0));
        assert!(!i.contains(1.0001));
        assert_eq!(i.describe("a number"), "must be a number in (0, 1]");
        assert_eq!(Interval::POSITIVE.describe("x"), "must be x in (0, inf)");
    }

    #[test]
    fn snippet_points_at_column() {
        let src = "a: 1\nb:   22\n";
        let s = render_snippet(src, Pos { line: 2, col: 6 }).unwrap();
        assert_eq!(s, "  |\n2 | b:   22\n  |      ^");
        assert!(render_snippet(src, Pos::UNKNOWN).is_none());
        assert!(render_snippet(src, Pos { line: 9, col: 1 }).is_none());
    }
}
