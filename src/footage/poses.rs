//! Ground-truth pose files: one CSV line per image, the drone's pose when the
//! image was taken (a motion-capture or total-station log, joined to the
//! camera's frames).
//!
//! Columns, in any order, named in a header line:
//!
//! | column | meaning |
//! |---|---|
//! | `image` | the image's file name (no folder), each at most once |
//! | `x_m`, `y_m`, `z_m` | drone position, metres, world frame (the marker map's) |
//! | `yaw_deg` | heading, degrees counter-clockwise from +x; any finite value, wrapped to [0, 360) |
//! | `flight` | optional: flight (sequence) index, a non-negative integer, for the by-flight split; 0 when absent |
//! | `step` | optional: frame index within its flight; when absent, the line's rank among its flight's lines |
//!
//! Any other column is refused (a misspelt `flight` must not silently put every
//! frame in flight 0). Positions are bounded like a dataset's
//! (`dataset::MAX_POSITION_M`).
//!
//! Must not: read files (the caller hands the text).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use crate::dataset::MAX_POSITION_M;

/// Why a pose file was refused.
#[derive(Debug, thiserror::Error)]
pub enum PosesError {
    #[error("{path}: {msg}")]
    Header { path: PathBuf, msg: String },
    #[error("{path}:{line}: {msg}")]
    Row { path: PathBuf, line: u64, msg: String },
    #[error("{path}: has a header but no poses")]
    NoRows { path: PathBuf },
}

/// One image's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRow {
    pub flight: u32,
    pub step: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    /// In [0, 360).
    pub yaw_deg: f64,
}

/// Largest accepted |yaw_deg| before wrapping (beyond it f64 degrees lose
/// sub-degree precision).
pub const MAX_YAW_DEG: f64 = 1e9;

const REQUIRED: [&str; 5] = ["image", "x_m", "y_m", "z_m", "yaw_deg"];
const OPTIONAL: [&str; 2] = ["flight", "step"];

/// Image file name → its pose.
pub fn parse(text: &str, path: &Path) -> Result<HashMap<String, PoseRow>, PosesError> {
    let hdr = |msg: String| PosesError::Header { path: path.to_path_buf(), msg };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(text.as_bytes());
    let header: Vec<String> = rdr.headers().map_err(|e| hdr(e.to_string()))?.iter().map(|s| s.trim().to_string()).collect();
    let allowed = || format!("allowed: {}, and optionally {}", REQUIRED.join(", "), OPTIONAL.join(", "));
    let mut col: HashMap<&str, usize> = HashMap::new();
    for (j, h) in header.iter().enumerate() {
        let Some(name) = REQUIRED.iter().chain(&OPTIONAL).find(|n| **n == h.as_str()) else {
            return Err(hdr(format!("unknown column `{h}` ({})", allowed())));
        };
        if col.insert(name, j).is_some() {
            return Err(hdr(format!("column `{h}` appears twice")));
        }
    }
    if let Some(m) = REQUIRED.iter().find(|n| !col.contains_key(**n)) {
        return Err(hdr(format!("missing column `{m}` ({})", allowed())));
    }
    let mut out = HashMap::new();
    let mut next_step: BTreeMap<u32, u32> = BTreeMap::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| hdr(format!("malformed CSV: {e}")))?;
        let line = rec.position().map_or(0, |p| p.line());
        let row = |msg: String| PosesError::Row { path: path.to_path_buf(), line, msg };
        if rec.len() != header.len() {
            return Err(row(format!("expected {} fields, found {}", header.len(), rec.len())));
        }
        let field = |name: &str| col.get(name).map(|&j| rec[j].trim());
        let num = |name: &str, bound: f64| -> Result<f64, PosesError> {
            let s = field(name).unwrap_or("");
            let v: f64 = s.parse().map_err(|_| row(format!("column `{name}`: {s:?} is not a number")))?;
            if !v.is_finite() || v.abs() > bound {
                return Err(row(format!("column `{name}`: {s} is outside [-{bound:e}, {bound:e}] (values must be finite)")));
            }
            Ok(v)
        };
        let int = |name: &str| -> Result<Option<u32>, PosesError> {
            field(name).map(|s| s.parse::<u32>().map_err(|_| row(format!("column `{name}`: {s:?} must be a non-negative integer")))).transpose()
        };
        let image = field("image").unwrap_or("").to_string();
        if image.is_empty() || image.contains(['/', '\\']) {
            return Err(row(format!("column `image`: {image:?} must be an image file name without a folder")));
        }
        let flight = int("flight")?.unwrap_or(0);
        let rank = next_step.entry(flight).or_insert(0);
        let step = match int("step")? {
            Some(s) => s,
            None => *rank,
        };
        *rank = rank.saturating_add(1);
        let pose = PoseRow {
            flight,
            step,
            x_m: num("x_m", MAX_POSITION_M)?,
            y_m: num("y_m", MAX_POSITION_M)?,
            z_m: num("z_m", MAX_POSITION_M)?,
            yaw_deg: crate::angle::wrap_deg_360(num("yaw_deg", MAX_YAW_DEG)?),
        };
        if out.insert(image.clone(), pose).is_some() {
            return Err(row(format!("image {image:?} has a second pose")));
        }
    }
    if out.is_empty() {
        return Err(PosesError::NoRows { path: path.to_path_buf() });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(t: &str) -> Result<HashMap<String, PoseRow>, String> {
        parse(t, Path::new("poses.csv")).map_err(|e| e.to_string())
    }

    #[test]
    fn reads_columns_in_any_order_with_defaults() {
        let m = p("yaw_deg,image,x_m,y_m,z_m\n-90,a.png,1,2,3\n370,b.png,4,5,6.5\n").unwrap();
        assert_eq!(m["a.png"], PoseRow { flight: 0, step: 0, x_m: 1.0, y_m: 2.0, z_m: 3.0, yaw_deg: 270.0 });
        assert_eq!((m["b.png"].step, m["b.png"].yaw_deg), (1, 10.0));
        let m = p("image,x_m,y_m,z_m,yaw_deg,flight\na.png,1,2,3,0,2\nb.png,1,2,3,0,1\nc.png,1,2,3,0,2\n").unwrap();
        assert_eq!([m["a.png"].step, m["b.png"].step, m["c.png"].step], [0, 0, 1]);
        assert_eq!(m["c.png"].flight, 2);
        let m = p("image,x_m,y_m,z_m,yaw_deg,step\na.png,1,2,3,0,17\n").unwrap();
        assert_eq!(m["a.png"].step, 17);
        // Yaw already in [0, 360) is kept bit for bit.
        let m = p("image,x_m,y_m,z_m,yaw_deg\na.png,1,2,3,359.99999999999994\n").unwrap();
        assert_eq!(m["a.png"].yaw_deg, 359.99999999999994);
    }

    #[test]
    fn bad_pose_files_are_refused_naming_line_and_column() {
        let h = "image,x_m,y_m,z_m,yaw_deg";
        for (text, want) in [
            (
                format!("{h},flihgt\na.png,1,2,3,0,1\n"),
                "poses.csv: unknown column `flihgt` (allowed: image, x_m, y_m, z_m, yaw_deg, and optionally flight, step)",
            ),
            ("image,x_m,y_m,yaw_deg\na.png,1,2,0\n".to_string(), "missing column `z_m`"),
            (format!("{h},x_m\n"), "column `x_m` appears twice"),
            (format!("{h}\n"), "has a header but no poses"),
            (format!("{h}\na.png,1,2,3,0\na.png,1,2,3,0\n"), "poses.csv:3: image \"a.png\" has a second pose"),
            (format!("{h}\na.png,1,2,3\n"), "poses.csv:2: expected 5 fields, found 4"),
            (format!("{h}\na.png,1,x,3,0\n"), "poses.csv:2: column `y_m`: \"x\" is not a number"),
            (format!("{h}\na.png,1,2,NaN,0\n"), "column `z_m`: NaN is outside"),
            (format!("{h}\na.png,1e16,2,3,0\n"), "column `x_m`: 1e16 is outside [-1e15, 1e15]"),
            (format!("{h}\na.png,1,2,3,inf\n"), "column `yaw_deg`: inf is outside"),
            (format!("{h}\nimg/a.png,1,2,3,0\n"), "must be an image file name without a folder"),
            (format!("{h},flight\na.png,1,2,3,0,-1\n"), "column `flight`: \"-1\" must be a non-negative integer"),
        ] {
            let e = p(&text).unwrap_err();
            assert!(e.contains(want), "want {want:?}, got {e}");
        }
    }
}
