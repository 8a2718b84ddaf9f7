//! Corner files: the undistorted marker corners behind a dataset's rows, as
//! `vfmbench features --corners` writes them (`super::corners_csv`), read back
//! and matched to the rows of the dataset they belong to.
//!
//! The header is [`super::CORNERS_HEADER`]; each line is one detected marker of
//! one row, keyed by the row's `flight` and `step` (non-negative integers), its
//! `id` (a marker of the map) and its four corners in pixels (finite). A row's
//! markers keep the file's order. Refused: a line whose flight and step are no
//! row of the dataset, a dataset row with no line (the files are from
//! different runs), two dataset rows with the same flight and step (the lines
//! could not be matched), an id twice in one row, an id the map does not know.
//!
//! Must not: read files (the caller hands the text and names the paths).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::CORNERS_HEADER;
use crate::observe::Detection;
use crate::pose::MarkerMap;

/// Why a corner file was refused.
#[derive(Debug, thiserror::Error)]
pub enum CornersError {
    #[error("{path}: the header must be `{CORNERS_HEADER}` (as `vfmbench features --corners` writes it); found `{found}`")]
    Header { path: PathBuf, found: String },
    #[error("{path}:{line}: {msg}")]
    Line { path: PathBuf, line: usize, msg: String },
    #[error("{path}: dataset rows {first} and {second} (0-based) both have flight {flight}, step {step}, so the corners cannot be matched to rows")]
    AmbiguousRows { path: PathBuf, first: usize, second: usize, flight: u32, step: u32 },
    #[error("{path}: no corners for {missing} of the dataset's {rows} rows (the first: flight {flight}, step {step}); the corners file must come from the `features --corners` run that wrote the dataset")]
    MissingRows { path: PathBuf, missing: usize, rows: usize, flight: u32, step: u32 },
}

/// Each dataset row's detections (rows given by their `flight` and `step`),
/// from the text of a corner file; ids must be in `map`.
pub fn parse(text: &str, path: &Path, flight: &[u32], step: &[u32], map: &MarkerMap) -> Result<Vec<Vec<Detection>>, CornersError> {
    let p = || path.to_path_buf();
    let mut rows: HashMap<(u32, u32), usize> = HashMap::with_capacity(flight.len());
    for (r, key) in flight.iter().copied().zip(step.iter().copied()).enumerate() {
        if let Some(first) = rows.insert(key, r) {
            return Err(CornersError::AmbiguousRows { path: p(), first, second: r, flight: key.0, step: key.1 });
        }
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate();
    let header = lines.next().map_or("", |(_, l)| l.trim_end_matches('\r'));
    if header != CORNERS_HEADER {
        return Err(CornersError::Header { path: p(), found: crate::check::elide(header, 80).into_owned() });
    }
    let mut out: Vec<Vec<Detection>> = vec![Vec::new(); flight.len()];
    for (i, raw) in lines {
        let line = raw.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        let bad = |msg: String| CornersError::Line { path: p(), line: i + 1, msg };
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != 11 {
            return Err(bad(format!("expected 11 fields (flight, step, id, 4 corners × u, v), found {}", fields.len())));
        }
        let int = |k: usize, name: &str| -> Result<u32, CornersError> {
            fields[k].trim().parse::<u32>().map_err(|_| bad(format!("`{name}`: {:?} is not a non-negative integer", crate::check::elide(fields[k], 40))))
        };
        let (f, s, id) = (int(0, "flight")?, int(1, "step")?, int(2, "id")? as usize);
        let Some(&r) = rows.get(&(f, s)) else {
            return Err(bad(format!(
                "flight {f}, step {s} is no row of the dataset; the corners file must come from the `features --corners` run that wrote the dataset"
            )));
        };
        if map.get(id).is_none() {
            return Err(bad(format!("marker {id} is not in the map file")));
        }
        if out[r].iter().any(|d| d.id == id) {
            return Err(bad(format!("marker {id} appears twice for flight {f}, step {s}")));
        }
        let mut corners = [[0.0; 2]; 4];
        for (k, c) in corners.iter_mut().flatten().enumerate() {
            let name = CORNERS_HEADER.split(',').nth(3 + k).unwrap_or("corner");
            let v = fields[3 + k].trim();
            *c = v
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(format!("`{name}`: {:?} is not a finite number", crate::check::elide(v, 40))))?;
        }
        out[r].push(Detection { id, corners });
    }
    if let Some(first) = out.iter().position(Vec::is_empty) {
        let missing = out.iter().filter(|d| d.is_empty()).count();
        return Err(CornersError::MissingRows { path: p(), missing, rows: out.len(), flight: flight[first], step: step[first] });
    }
    Ok(out)
}
