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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Dataset;
    use crate::sim::geometry::Pt3;

    fn map() -> MarkerMap {
        let mut m = MarkerMap::new();
        let c = |y: f64, z: f64| Pt3::new(0.0, y, z);
        m.insert(3, [c(0.1, 1.1), c(-0.1, 1.1), c(-0.1, 0.9), c(0.1, 0.9)]).unwrap();
        m.insert(5, [c(1.1, 1.1), c(0.9, 1.1), c(0.9, 0.9), c(1.1, 0.9)]).unwrap();
        m
    }

    const LINE: &str = "1,2,3,10,10,20,10,20,20,10,20";

    fn read(body: &str, flight: &[u32], step: &[u32]) -> Result<Vec<Vec<Detection>>, String> {
        parse(&format!("{CORNERS_HEADER}\n{body}"), Path::new("c.csv"), flight, step, &map()).map_err(|e| e.to_string())
    }

    #[test]
    fn lines_go_to_their_rows_in_file_order() {
        let body = format!("0,7,5,1,2,3,4,5,6,7,8\n{LINE}\r\n0,7,3,1.5,2,3,4,5,6,7,8.25\n");
        let got = read(&body, &[0, 1], &[7, 2]).unwrap();
        assert_eq!(got[0].iter().map(|d| d.id).collect::<Vec<_>>(), [5, 3]);
        assert_eq!(got[0][1].corners, [[1.5, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.25]]);
        assert_eq!(got[1], [Detection { id: 3, corners: [[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]] }]);
        // What `corners_csv` writes reads back.
        let data = Dataset { observations: Some(got.clone()), ..crate::footage::assemble(&[], &crate::footage::encoder_for(&map(), None).unwrap()) };
        let data = Dataset { flight: vec![0, 1], step: vec![7, 2], ..data };
        let text = crate::footage::corners_csv(&data);
        assert_eq!(parse(&text, Path::new("c.csv"), &[0, 1], &[7, 2], &map()).unwrap(), got);
    }

    #[test]
    fn what_does_not_fit_the_rows_or_the_map_is_refused() {
        let rows = (&[1u32][..], &[2u32][..]);
        for (body, want) in [
            ("1,2,4,10,10,20,10,20,20,10,20\n", "c.csv:2: marker 4 is not in the map file"),
            ("1,3,3,10,10,20,10,20,20,10,20\n", "c.csv:2: flight 1, step 3 is no row of the dataset"),
            ("1,2,3,10,10,20,10,20,20,10\n", "c.csv:2: expected 11 fields"),
            ("1,-2,3,10,10,20,10,20,20,10,20\n", "c.csv:2: `step`: \"-2\" is not a non-negative integer"),
            ("1,2,3,10,10,20,NaN,20,20,10,20\n", "c.csv:2: `tr_v`: \"NaN\" is not a finite number"),
            ("", "c.csv: no corners for 1 of the dataset's 1 rows (the first: flight 1, step 2)"),
        ] {
            let e = read(body, rows.0, rows.1).unwrap_err();
            assert!(e.contains(want), "{body:?}: want {want:?} in {e}");
        }
        let e = read(&format!("{LINE}\n{LINE}\n"), rows.0, rows.1).unwrap_err();
        assert!(e.contains("c.csv:3: marker 3 appears twice for flight 1, step 2"), "{e}");
        let e = read(LINE, &[1, 1], &[2, 2]).unwrap_err();
        assert!(e.contains("dataset rows 0 and 1 (0-based) both have flight 1, step 2"), "{e}");
        let e = parse("flight,step,id\n", Path::new("c.csv"), rows.0, rows.1, &map()).unwrap_err().to_string();
        assert!(e.contains("the header must be `flight,step,id,tl_u"), "{e}");
    }
}
