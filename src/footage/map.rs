//! Marker-map files: every marker's id and its four world corners, in the
//! detector's order (clockwise from the marker's top-left as it is seen upright
//! from the front: top-left, top-right, bottom-right, bottom-left), metres.
//!
//! Two forms, chosen by the file's extension:
//!
//! - YAML (`.yaml`, `.yml`):
//!   ```yaml
//!   markers:
//!     - id: 0
//!       corners: [[x, y, z], [x, y, z], [x, y, z], [x, y, z]]  # TL, TR, BR, BL
//!   ```
//!   Only `markers`, `id` and `corners` are allowed (an unknown key is refused,
//!   so a misspelt one is not silently ignored).
//! - CSV (`.csv`): the header
//!   `id,tl_x_m,tl_y_m,tl_z_m,tr_x_m,tr_y_m,tr_z_m,br_x_m,br_y_m,br_z_m,bl_x_m,bl_y_m,bl_z_m`,
//!   then one line per marker.
//!
//! Ids are DICT_6X6_250 ids (0–249), each at most once; every marker is
//! checked by `pose::MarkerMap::insert` (finite, planar, convex, clockwise as
//! seen from the front). Numbers are written in Rust's shortest round-trip
//! form, so a written map reads back bit-identical.
//!
//! Must not: read files (the caller hands the text), or know the simulation.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::pose::MarkerMap;
use crate::sim::geometry::Pt3;

/// Ids the detector's dictionary (DICT_6X6_250) can report.
pub const MAX_ID: usize = 249;

/// The CSV form's header.
pub const CSV_HEADER: &str = "id,tl_x_m,tl_y_m,tl_z_m,tr_x_m,tr_y_m,tr_z_m,br_x_m,br_y_m,br_z_m,bl_x_m,bl_y_m,bl_z_m";

/// Why a map file was refused.
#[derive(Debug, thiserror::Error)]
pub enum MapFileError {
    #[error("{path}: {msg}")]
    Syntax { path: PathBuf, msg: String },
    #[error("{path}: {msg}")]
    Marker { path: PathBuf, msg: String },
    #[error("{path}: the map has no markers")]
    Empty { path: PathBuf },
    #[error("{path}: unknown map format; name the file .yaml, .yml or .csv")]
    Format { path: PathBuf },
}

/// The two file forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapFormat {
    Yaml,
    Csv,
}

impl MapFormat {
    /// The form a path's extension names.
    pub fn of(path: &Path) -> Option<MapFormat> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "yaml" | "yml" => Some(MapFormat::Yaml),
            "csv" => Some(MapFormat::Csv),
            _ => None,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    markers: Vec<RawMarker>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMarker {
    id: i64,
    corners: Vec<Vec<f64>>,
}

/// Parse a map file's text; the form follows `path`'s extension.
pub fn parse(text: &str, path: &Path) -> Result<MarkerMap, MapFileError> {
    let entries = match MapFormat::of(path) {
        Some(MapFormat::Yaml) => parse_yaml(text, path)?,
        Some(MapFormat::Csv) => parse_csv(text, path)?,
        None => return Err(MapFileError::Format { path: path.to_path_buf() }),
    };
    let mut map = MarkerMap::new();
    for (place, id, corners) in entries {
        let bad = |msg: String| MapFileError::Marker { path: path.to_path_buf(), msg: format!("{place}: {msg}") };
        let id = usize::try_from(id).ok().filter(|&i| i <= MAX_ID).ok_or_else(|| bad(format!("id {id} is outside [0, {MAX_ID}] (DICT_6X6_250)")))?;
        map.insert(id, corners).map_err(|e| bad(e.to_string()))?;
    }
    if map.is_empty() {
        return Err(MapFileError::Empty { path: path.to_path_buf() });
    }
    Ok(map)
}

type Entry = (String, i64, [Pt3; 4]);

fn parse_yaml(text: &str, path: &Path) -> Result<Vec<Entry>, MapFileError> {
    let raw: RawMap = serde_saphyr::from_str(text).map_err(|e| MapFileError::Syntax {
        path: path.to_path_buf(),
        msg: format!("{e}\n(expected `markers:`, a list of `{{id: N, corners: [[x, y, z] × 4]}}`)"),
    })?;
    raw.markers
        .into_iter()
        .enumerate()
        .map(|(k, m)| {
            let place = format!("markers[{k}] (id {})", m.id);
            let bad = |msg: String| MapFileError::Marker { path: path.to_path_buf(), msg: format!("{place}: {msg}") };
            if m.corners.len() != 4 {
                return Err(bad(format!("`corners` has {} points; expected 4 (top-left, top-right, bottom-right, bottom-left)", m.corners.len())));
            }
            let mut c = [Pt3::origin(); 4];
            for (j, p) in m.corners.iter().enumerate() {
                let [x, y, z] =
                    <[f64; 3]>::try_from(p.as_slice()).map_err(|_| bad(format!("corner {j} has {} coordinates; expected 3 (x, y, z in metres)", p.len())))?;
                c[j] = Pt3::new(x, y, z);
            }
            Ok((place, m.id, c))
        })
        .collect()
}

fn parse_csv(text: &str, path: &Path) -> Result<Vec<Entry>, MapFileError> {
    let syntax = |msg: String| MapFileError::Syntax { path: path.to_path_buf(), msg };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(text.as_bytes());
    let header: Vec<String> = rdr.headers().map_err(|e| syntax(e.to_string()))?.iter().map(|s| s.trim().to_string()).collect();
    if header.join(",") != CSV_HEADER {
        return Err(syntax(format!("the header must be `{CSV_HEADER}`; found `{}`", header.join(","))));
    }
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| syntax(e.to_string()))?;
        let line = rec.position().map_or(0, |p| p.line());
        let place = format!("line {line}");
        if rec.len() != 13 {
            return Err(syntax(format!("{place}: expected 13 fields, found {}", rec.len())));
        }
        let id: i64 = rec[0].trim().parse().map_err(|_| syntax(format!("{place}: column `id`: {:?} is not an integer", &rec[0])))?;
        let mut v = [0.0; 12];
        for (j, x) in v.iter_mut().enumerate() {
            let f = rec[j + 1].trim();
            *x = f.parse().map_err(|_| syntax(format!("{place}: column `{}`: {f:?} is not a number", header[j + 1])))?;
        }
        let c = [0, 1, 2, 3].map(|k| Pt3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]));
        out.push((place, id, c));
    }
    Ok(out)
}

/// The map in the form `format`.
pub fn write(map: &MarkerMap, format: MapFormat) -> String {
    let mut s = String::new();
    match format {
        MapFormat::Yaml => {
            s.push_str("# vfmbench marker map: world corners (m) of each marker, top-left, top-right,\n# bottom-right, bottom-left as the marker is seen upright from the front.\nmarkers:\n");
            for m in map.iter() {
                let c: Vec<String> = m.corners.iter().map(|p| format!("[{}, {}, {}]", p.x, p.y, p.z)).collect();
                let _ = writeln!(s, "  - id: {}\n    corners: [{}]", m.id, c.join(", "));
            }
        }
        MapFormat::Csv => {
            s.push_str(CSV_HEADER);
            s.push('\n');
            for m in map.iter() {
                let _ = write!(s, "{}", m.id);
                for p in &m.corners {
                    let _ = write!(s, ",{},{},{}", p.x, p.y, p.z);
                }
                s.push('\n');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;
    use crate::sim::Warehouse;

    fn world_map() -> MarkerMap {
        let w = Warehouse::build(&crate::sim::settings::WorldConfig::default(), &mut SeedTree::new(1).stream("world")).expect("default world");
        MarkerMap::from_world(&w).unwrap()
    }

    #[test]
    fn both_forms_read_back_bit_identical() {
        let map = world_map();
        for (name, f) in [("m.yaml", MapFormat::Yaml), ("m.csv", MapFormat::Csv)] {
            let text = write(&map, f);
            assert_eq!(parse(&text, Path::new(name)).unwrap(), map, "{name}");
        }
        assert_eq!(MapFormat::of(Path::new("a/B.YML")), Some(MapFormat::Yaml));
    }

    #[test]
    fn bad_maps_are_refused_with_the_marker_named() {
        let map = world_map();
        let yaml = write(&map, MapFormat::Yaml);
        let csv = write(&map, MapFormat::Csv);
        let first_csv_row = csv.lines().nth(1).unwrap().to_string();
        let e = |t: &str, n: &str| match parse(t, Path::new(n)) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted:\n{t}"),
        };
        assert!(e(&yaml, "m.txt").contains("unknown map format"));
        assert!(e("markers: []\n", "m.yaml").contains("m.yaml: the map has no markers"));
        assert!(e(&yaml.replace("  - id: 3\n", "  - id: 3\n    size: 1\n"), "m.yaml").contains("unknown field `size`"));
        assert!(e(&yaml.replace("  - id: 3\n", "  - id: 300\n"), "m.yaml").contains("markers[3] (id 300): id 300 is outside [0, 249]"));
        assert!(e(&yaml.replace("  - id: 3\n", "  - id: 4\n"), "m.yaml").contains("markers[4] (id 4): marker 4 is in the map twice"));
        let m3 = map.get(3).unwrap();
        let line3 = format!("corners: [[{}, {}, {}], ", m3.corners[0].x, m3.corners[0].y, m3.corners[0].z);
        assert!(yaml.contains(&line3));
        assert!(e(&yaml.replacen(&line3, "corners: [", 1), "m.yaml").contains("markers[3] (id 3): `corners` has 3 points"));
        assert!(e(&yaml.replacen(&line3, "corners: [[1, 2], ", 1), "m.yaml").contains("corner 0 has 2 coordinates"));
        // Two corners swapped: a bow tie, not a marker.
        let c = m3.corners;
        let mirror = format!(
            "  - id: 3\n    corners: [{}]\n",
            [c[0], c[2], c[1], c[3]].iter().map(|p| format!("[{}, {}, {}]", p.x, p.y, p.z)).collect::<Vec<_>>().join(", ")
        );
        assert!(e(&format!("markers:\n{mirror}"), "m.yaml").contains("markers[0] (id 3): marker 3: "));
        assert!(e(&csv.replace("id,tl_x_m", "id,tlx"), "m.csv").contains("the header must be `id,tl_x_m"));
        assert!(e(&format!("{CSV_HEADER}\n{}\n", first_csv_row.replacen(',', ",abc,", 1)), "m.csv").contains("line 2: expected 13 fields"));
        let mut f: Vec<&str> = first_csv_row.split(',').collect();
        f[5] = "x";
        assert!(e(&format!("{CSV_HEADER}\n{}\n", f.join(",")), "m.csv").contains("line 2: column `tr_y_m`: \"x\" is not a number"));
        f[5] = "NaN";
        assert!(e(&format!("{CSV_HEADER}\n{}\n", f.join(",")), "m.csv").contains("line 2: marker 0: corner 1 has a non-finite coordinate"));
        assert!(e(&format!("{CSV_HEADER}\n-1{}\n", &first_csv_row[1..]), "m.csv").contains("id -1 is outside"));
    }
}
