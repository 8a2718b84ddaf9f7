//! A dataset: one row per camera frame that saw at least one marker, with the
//! drone's true pose as targets and the encoded marker features.
//!
//! Owns: the in-memory table, and its CSV form — export (`write_csv`, the byte
//! layout is the reproducibility contract) and import (`read_csv`, which refuses
//! anything that does not match the expected schema).
//!
//! # CSV schema
//!
//! A header line, then one line per frame, comma-separated, no quoting:
//!
//! | columns | meaning |
//! |---|---|
//! | `flight`, `step` | metadata: flight index and step within it (non-negative integers; never features) |
//! | `x_m`, `y_m`, `z_m` | true drone position, metres, world frame |
//! | `yaw_deg` | true heading, degrees in [0, 360), counter-clockwise from +x (a value outside is refused, not wrapped) |
//! | `m{id}_present`, `m{id}_cx`, `m{id}_cy`, `m{id}_area` for each id | features (see `features`) |
//! | `compass_deg` | only with `features.compass: true` |
//!
//! Numbers are written in Rust's shortest round-trip form, so a written and
//! re-read dataset is bit-identical and the file is byte-identical across runs
//! and platforms.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::check::elide;
use crate::features::FeatureEncoder;
use crate::matrix::Matrix;
use crate::observe::Detection;
use crate::pose::MarkerMap;
use crate::sim::Camera;

/// A field longer than this many characters is shown cut in the middle in an
/// error message (an unclosed quote makes one field of the rest of the file).
pub const MAX_SHOWN_CHARS: usize = 80;

/// Largest accepted magnitude of a position target (`x_m`, `y_m`, `z_m`), in
/// metres: far beyond any flight, and small enough that every metric of
/// predictions in that range is finite (squared errors stay near 1e31, far
/// from f64's 1.8e308).
pub const MAX_POSITION_M: f64 = 1e15;

/// Metadata columns, first in every file.
pub const META_COLUMNS: [&str; 2] = ["flight", "step"];

/// Feature matrix, targets and metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    pub feature_names: Vec<String>,
    pub x: Matrix,
    /// Targets in `Target::ALL` order: x_m, y_m, z_m, yaw_deg.
    pub targets: [Vec<f64>; 4],
    pub flight: Vec<u32>,
    pub step: Vec<u32>,
    /// The detections behind each row (id and four pixel corners per marker),
    /// when the dataset was simulated: what geometric estimators (`pose`) read
    /// instead of the features. Not part of the CSV, so not of the SHA-256; a
    /// dataset read from CSV has none.
    pub observations: Option<Vec<Vec<Detection>>>,
    /// The camera and marker map those detections are read with, when they
    /// came from files beside a CSV (`geometry:`) rather than from a simulated
    /// world (whose camera and map the experiment gives). Not part of the CSV.
    pub scene: Option<Scene>,
}

/// A real setup's camera (pinhole intrinsics, mount) and marker map.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub map: MarkerMap,
    pub camera: Camera,
}

/// Why a dataset file was refused.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: cannot read the dataset: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{path}: the file is empty; expected a header line `{expected}…`")]
    Empty { path: PathBuf, expected: String },
    #[error("{path}: the header does not match the expected schema ({detail}); a dataset for this experiment has the columns: flight, step, x_m, y_m, z_m, yaw_deg, then {features} feature columns starting `{first_features}`")]
    Header { path: PathBuf, detail: String, features: usize, first_features: String },
    #[error("{path}: has a header but no data rows")]
    NoRows { path: PathBuf },
    #[error("{path}:{line}: expected {expected} fields, found {got}")]
    FieldCount { path: PathBuf, line: u64, expected: usize, got: usize },
    #[error("{path}:{line}: column `{column}`: {:?} is not a number", elide(.value, MAX_SHOWN_CHARS))]
    Parse { path: PathBuf, line: u64, column: String, value: String },
    #[error("{path}:{line}: column `{column}`: {} is not allowed (values must be finite)", elide(.value, MAX_SHOWN_CHARS))]
    NonFinite { path: PathBuf, line: u64, column: String, value: String },
    #[error("{path}:{line}: column `{column}`: {} is outside {allowed}", elide(.value, MAX_SHOWN_CHARS))]
    OutOfRange { path: PathBuf, line: u64, column: String, value: String, allowed: &'static str },
    #[error("{path}:{line}: column `{column}`: {:?} must be a non-negative integer", elide(.value, MAX_SHOWN_CHARS))]
    Meta { path: PathBuf, line: u64, column: String, value: String },
    #[error("{path}: malformed CSV: {err}")]
    Csv { path: PathBuf, err: String },
}

impl Dataset {
    pub fn len(&self) -> usize {
        self.x.rows()
    }

    pub fn is_empty(&self) -> bool {
        self.x.rows() == 0
    }

    pub fn target(&self, t: Target) -> &[f64] {
        &self.targets[t as usize]
    }

    /// The full header: metadata, targets, features.
    pub fn header(feature_names: &[String]) -> Vec<String> {
        META_COLUMNS.iter().map(|s| s.to_string()).chain(Target::ALL.iter().map(|t| t.column().to_string())).chain(feature_names.iter().cloned()).collect()
    }

    /// The CSV bytes (see the module docs for the schema).
    pub fn to_csv_string(&self) -> String {
        let mut s = String::with_capacity(self.len() * (self.x.cols() * 3 + 48));
        s.push_str(&Self::header(&self.feature_names).join(","));
        s.push('\n');
        for i in 0..self.len() {
            let _ = write!(s, "{},{}", self.flight[i], self.step[i]);
            for t in &self.targets {
                let _ = write!(s, ",{}", t[i]);
            }
            for v in self.x.row(i) {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
        s
    }

    /// SHA-256 of the CSV form, hex. Identical datasets have identical hashes
    /// whether simulated or imported.
    pub fn sha256(&self) -> String {
        hex(&Sha256::digest(self.to_csv_string().as_bytes()))
    }

    /// Write the CSV to `path` atomically (temporary file in the same folder,
    /// then rename), creating parent folders.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        crate::io::write_atomic(path, self.to_csv_string().as_bytes())
    }

    /// Read a dataset CSV whose features must be exactly `encoder`'s columns.
    pub fn read_csv(path: &Path, encoder: &FeatureEncoder) -> Result<Dataset, DatasetError> {
        let text = std::fs::read_to_string(path).map_err(|err| DatasetError::Io { path: path.to_path_buf(), err })?;
        Self::parse_csv(&text, path, encoder)
    }

    /// Parse CSV text (see `read_csv`); `path` names the source in errors.
    pub fn parse_csv(text: &str, path: &Path, encoder: &FeatureEncoder) -> Result<Dataset, DatasetError> {
        let p = || path.to_path_buf();
        let feature_names = encoder.names();
        let expected = Self::header(&feature_names);
        if text.trim().is_empty() {
            return Err(DatasetError::Empty { path: p(), expected: expected[..6].join(",") });
        }
        let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(text.as_bytes());
        let header: Vec<String> =
            rdr.headers().map_err(|e| DatasetError::Csv { path: p(), err: e.to_string() })?.iter().map(|s| s.trim().to_string()).collect();
        if header != expected {
            return Err(DatasetError::Header {
                path: p(),
                detail: header_diff(&header, &expected),
                features: feature_names.len(),
                first_features: feature_names.iter().take(4).cloned().collect::<Vec<_>>().join(","),
            });
        }
        let ncols = expected.len();
        let nf = feature_names.len();
        let mut data = Vec::new();
        let mut targets: [Vec<f64>; 4] = Default::default();
        let (mut flight, mut step) = (Vec::new(), Vec::new());
        for rec in rdr.records() {
            let rec = rec.map_err(|e| DatasetError::Csv { path: p(), err: e.to_string() })?;
            // The csv crate counts only `\n` in its line numbers, so a file with
            // `\r` line ends would put every fault on line 1: count the line
            // ends before the record (only when reporting a fault).
            let line = || line_at(text, rec.position().map_or(0, |q| q.byte()));
            if rec.len() != ncols {
                return Err(DatasetError::FieldCount { path: p(), line: line(), expected: ncols, got: rec.len() });
            }
            for (j, field) in rec.iter().enumerate() {
                let field = field.trim();
                if j < 2 {
                    let v: u32 =
                        field.parse().map_err(|_| DatasetError::Meta { path: p(), line: line(), column: expected[j].clone(), value: field.to_string() })?;
                    if j == 0 {
                        flight.push(v)
                    } else {
                        step.push(v)
                    }
                    continue;
                }
                let v: f64 =
                    field.parse().map_err(|_| DatasetError::Parse { path: p(), line: line(), column: expected[j].clone(), value: field.to_string() })?;
                if !v.is_finite() {
                    return Err(DatasetError::NonFinite { path: p(), line: line(), column: expected[j].clone(), value: field.to_string() });
                }
                if j == 5 && !(0.0..360.0).contains(&v) {
                    return Err(DatasetError::OutOfRange {
                        path: p(),
                        line: line(),
                        column: expected[j].clone(),
                        value: field.to_string(),
                        allowed: "[0, 360) (the true heading in degrees; wrap it before import)",
                    });
                }
                if (2..5).contains(&j) && v.abs() > MAX_POSITION_M {
                    return Err(DatasetError::OutOfRange {
                        path: p(),
                        line: line(),
                        column: expected[j].clone(),
                        value: field.to_string(),
                        allowed: "[-1e15, 1e15] (the true position in metres; a larger one would overflow the metrics)",
                    });
                }
                if j < 6 {
                    targets[j - 2].push(v);
                } else {
                    data.push(v);
                }
            }
        }
        if flight.is_empty() {
            return Err(DatasetError::NoRows { path: p() });
        }
        Ok(Dataset { feature_names, x: Matrix::from_vec(flight.len(), nf, data), targets, flight, step, observations: None, scene: None })
    }
}

/// The 1-based line of the record that starts at or after byte `byte` of `text`, counting `\n`, `\r\n` and a lone
/// `\r` each as one line end.
fn line_at(text: &str, byte: u64) -> u64 {
    let b = text.as_bytes();
    let mut end = usize::try_from(byte).map_or(b.len(), |x| x.min(b.len()));
    // The csv crate's record position can be before the blank lines it skips
    // (and a `\r\n`'s `\n`); a record never starts with a line end.
    while end < b.len() && (b[end] == b'\r' || b[end] == b'\n') {
        end += 1;
    }
    // A `\r\n` counts once, at its `\r`.
    let ends = b[..end].iter().enumerate().filter(|&(i, &c)| c == b'\r' || (c == b'\n' && (i == 0 || b[i - 1] != b'\r'))).count();
    u64::try_from(ends).map_or(u64::MAX, |n| n.saturating_add(1))
}

/// A short description of how `got` differs from `want`.
fn header_diff(got: &[String], want: &[String]) -> String {
    let missing: Vec<&str> = want.iter().filter(|w| !got.contains(w)).map(|s| s.as_str()).collect();
    let extra: Vec<&str> = got.iter().filter(|g| !want.contains(g)).map(|s| s.as_str()).collect();
    let list = |v: &[&str]| {
        let shown: Vec<std::borrow::Cow<'_, str>> = v.iter().take(6).map(|n| elide(n, MAX_SHOWN_CHARS)).collect();
        let more = if v.len() > 6 { format!(" and {} more", v.len() - 6) } else { String::new() };
        format!("{}{more}", shown.join(", "))
    };
    let mut parts = Vec::new();
    if !missing.is_empty() {
        parts.push(format!("missing columns: {}", list(&missing)));
    }
    if !extra.is_empty() {
        parts.push(format!("unexpected columns: {}", list(&extra)));
    }
    if parts.is_empty() {
        let i = got.iter().zip(want).position(|(a, b)| a != b).unwrap_or(0);
        let dup: Vec<&str> = got.iter().enumerate().filter(|(k, g)| got[..*k].contains(g)).map(|(_, g)| g.as_str()).collect();
        if !dup.is_empty() {
            parts.push(format!("duplicated columns: {}", list(&dup)));
        } else {
            parts.push(format!("columns out of order: position {} is `{}`, expected `{}`", i + 1, elide(&got[i], MAX_SHOWN_CHARS), want[i]));
        }
    }
    parts.join("; ")
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// A regression target: one column of the drone's ground-truth pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    X,
    Y,
    Z,
    Yaw,
}

impl Target {
    pub const ALL: [Target; 4] = [Target::X, Target::Y, Target::Z, Target::Yaw];

    /// The YAML / metrics name.
    pub fn name(self) -> &'static str {
        match self {
            Target::X => "x",
            Target::Y => "y",
            Target::Z => "z",
            Target::Yaw => "yaw",
        }
    }

    /// The dataset column (with unit).
    pub fn column(self) -> &'static str {
        match self {
            Target::X => "x_m",
            Target::Y => "y_m",
            Target::Z => "z_m",
            Target::Yaw => "yaw_deg",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Target::Yaw => "deg",
            _ => "m",
        }
    }

    /// Yaw is an angle: its errors also get a wrapped (circular) metric.
    pub fn is_angle(self) -> bool {
        matches!(self, Target::Yaw)
    }

    pub fn from_name(s: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc() -> FeatureEncoder {
        FeatureEncoder { markers: 2, absent_fill: 0.0, compass: false }
    }

    fn small() -> Dataset {
        let x = Matrix::from_rows(&[[1.0, 320.5, 240.25, 1234.5, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0, 0.1, 479.0, 17.0]]);
        Dataset {
            feature_names: enc().names(),
            x,
            targets: [vec![1.5, 2.0], vec![3.25, 4.0], vec![1.0, 1.05], vec![359.5, 0.0]],
            flight: vec![0, 1],
            step: vec![3, 0],
            observations: None,
            scene: None,
        }
    }

    #[test]
    fn csv_round_trip_is_exact() {
        let d = small();
        let s = d.to_csv_string();
        assert!(s.starts_with("flight,step,x_m,y_m,z_m,yaw_deg,m0_present,m0_cx,m0_cy,m0_area,m1_present"));
        assert_eq!(s.lines().nth(1).unwrap(), "0,3,1.5,3.25,1,359.5,1,320.5,240.25,1234.5,0,0,0,0");
        let back = Dataset::parse_csv(&s, Path::new("t.csv"), &enc()).unwrap();
        assert_eq!(back, d);
        assert_eq!(back.sha256(), d.sha256());
        assert_eq!(d.sha256().len(), 64);
    }

    fn err(text: &str) -> String {
        Dataset::parse_csv(text, Path::new("data.csv"), &enc()).unwrap_err().to_string()
    }

    #[test]
    fn rejects_bad_files_with_clear_errors() {
        let good = small().to_csv_string();
        let header = good.lines().next().unwrap().to_string();
        let row = good.lines().nth(1).unwrap().to_string();
        assert!(err("").contains("empty"));
        assert!(err(&format!("{header}\n")).contains("no data rows"));
        let e = err(&format!("{},extra\n{row},1\n", header));
        assert!(e.contains("unexpected columns: extra"), "{e}");
        let e = err(&format!("{}\n{row}\n", header.replace(",m1_area", "")));
        assert!(e.contains("missing columns: m1_area"), "{e}");
        let e = err(&format!("{}\n{row}\n", header.replace("x_m,y_m", "y_m,x_m")));
        assert!(e.contains("out of order"), "{e}");
        let e = err(&format!("{header}\n{}\n", row.replacen("320.5", "abc", 1)));
        assert!(e.contains("data.csv:2: column `m0_cx`: \"abc\" is not a number"), "{e}");
        let e = err(&format!("{header}\n{}\n", row.replacen("320.5", "NaN", 1)));
        assert!(e.contains("column `m0_cx`: NaN is not allowed"), "{e}");
        let e = err(&format!("{header}\n{}\n", row.replacen("320.5", "inf", 1)));
        assert!(e.contains("not allowed"), "{e}");
        let e = err(&format!("{header}\n{row}\n1,2,3\n"));
        assert!(e.contains("data.csv:3: expected 14 fields, found 3"), "{e}");
        // Yaw outside [0, 360) was accepted silently (issue 9 §2).
        for bad in ["360", "-0.5", "720.25", "1e300"] {
            let e = err(&format!("{header}\n{row}\n{}\n", row.replacen(",359.5,", &format!(",{bad},"), 1)));
            assert!(e.contains(&format!("data.csv:3: column `yaw_deg`: {bad} is outside [0, 360)")), "{e}");
        }
        for ok in ["0", "-0", "359.99999999999994"] {
            assert!(Dataset::parse_csv(&format!("{header}\n{}\n", row.replacen(",359.5,", &format!(",{ok},"), 1)), Path::new("d.csv"), &enc()).is_ok(), "{ok}");
        }
        let e = err(&format!("{header}\n-1{}\n", &row[1..]));
        assert!(e.contains("`flight`") && e.contains("non-negative integer"), "{e}");
        let e = Dataset::read_csv(Path::new("/nonexistent/x.csv"), &enc()).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.csv: cannot read"), "{e}");
    }

    #[test]
    fn faults_are_on_the_right_line_whatever_the_line_ends() {
        // The csv crate counts only `\n`: with `\r` line ends every fault was on line 1.
        let good = small().to_csv_string();
        let row = good.lines().nth(1).unwrap().to_string();
        let bad = format!("{good}{}\n", row.replacen("320.5", "abc", 1));
        for (what, text) in [("lf", bad.clone()), ("crlf", bad.replace('\n', "\r\n")), ("cr", bad.replace('\n', "\r")), ("bom", format!("\u{feff}{bad}"))] {
            let e = err(&text);
            assert!(e.starts_with("data.csv:4: column `m0_cx`"), "{what}: {e}");
        }
        let e = err(&format!("{good}\r\r1,2,3\r"));
        assert!(e.starts_with("data.csv:6: expected 14 fields, found 3"), "{e}");
        assert_eq!((line_at("a\rb\r\nc\nd", 0), line_at("a\rb\r\nc\nd", 3), line_at("a\rb\r\nc\nd", 8)), (1, 3, 4));
    }

    #[test]
    fn a_long_field_is_cut_in_the_message() {
        // An unclosed quote made one field of the rest of the file, all of it in the message.
        let good = small().to_csv_string();
        let header = good.lines().next().unwrap();
        let row = good.lines().nth(1).unwrap();
        let tail: String = (0..200).map(|i| format!("{row}{i}\n")).collect();
        let e = err(&format!("{header}\n{}\"\n{tail}", &row[..row.len() - 1]));
        assert!(e.starts_with("data.csv:2: column `m1_area`: \"0,3,1.5,"), "{e}");
        assert!(e.len() < 300 && e.contains(" characters) … "), "{e}");
        let long = "9".repeat(400);
        let e = err(&format!("{header}\n{}\n", row.replacen("320.5", &long, 1)));
        assert!(e.contains("(400 characters)") && e.len() < 300, "{e}");
        assert_eq!(elide("abcdef", 6), "abcdef");
        assert_eq!(elide("abcdefg", 6), "abc … (7 characters) … efg");
    }

    #[test]
    fn positions_beyond_the_bound_are_refused() {
        // 1e308 in x_m gave infinite or NaN metrics and a run.json that could not be read back.
        let good = small().to_csv_string();
        let header = good.lines().next().unwrap();
        let row = good.lines().nth(1).unwrap();
        for (from, to, col) in [(",1.5,", ",1e308,", "x_m"), (",3.25,", ",-1e16,", "y_m"), (",1,359.5", ",1.0000000000000002e15,359.5", "z_m")] {
            let e = err(&format!("{header}\n{}\n", row.replacen(from, to, 1)));
            assert!(e.contains(&format!("data.csv:2: column `{col}`")) && e.contains("is outside [-1e15, 1e15]"), "{e}");
        }
        for ok in ["1e15", "-1e15"] {
            assert!(Dataset::parse_csv(&format!("{header}\n{}\n", row.replacen(",1.5,", &format!(",{ok},"), 1)), Path::new("d.csv"), &enc()).is_ok(), "{ok}");
        }
    }

    #[test]
    fn header_diff_reports_duplicates() {
        let want: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let got: Vec<String> = ["a", "b", "b", "c"].iter().map(|s| s.to_string()).collect();
        assert!(header_diff(&got, &want).contains("duplicated columns: b"));
        // A quote in the header made one name of the rest of the file, all of it in the message.
        let long: Vec<String> = ["a".to_string(), "b".repeat(10_000)].into();
        let d = header_diff(&long, &want);
        assert!(d.contains("(10000 characters)") && d.len() < 300, "{d}");
    }
}
