//! Camera files: intrinsics and radial-tangential distortion as the robotics
//! world writes them, and the undistortion of detected corners.
//!
//! Read (`CameraFile::parse`), whichever of these a file is:
//! - OpenCV's calibration YAML as `cv::FileStorage` writes it: a `%YAML:1.0`
//!   (OpenCV 4) or `%YAML 1.2` (OpenCV 5) header, `image_width`,
//!   `image_height`, and `camera_matrix` / `distortion_coefficients` as
//!   `!!opencv-matrix` maps (`rows`, `cols`, `dt`, `data`). ROS's
//!   `camera_calibration_parsers` YAML is the same layout without the tag, plus
//!   `distortion_model`;
//! - a ROS `sensor_msgs/CameraInfo` message as YAML: `width`, `height`,
//!   `distortion_model`, `K` (or ROS 2's `k`, 9 numbers) and `D` (`d`).
//!
//! Other keys (OpenCV's calibration sample writes `calibration_time`,
//! `avg_reprojection_error`, per-view extrinsics…; ROS writes `R`, `P`,
//! `header`, `roi`…) are skipped: they are not the camera, and refusing them
//! would refuse real calibration files. Distortion: `plumb_bob` /
//! radial-tangential (k1, k2, p1, p2[, k3]); 8, 12 or 14 OpenCV coefficients
//! are accepted only when every one past k3 is zero.
//!
//! Written (`to_opencv_yaml`): OpenCV's layout with the `%YAML:1.0` header,
//! which OpenCV 4 and 5 both read, plus `mount_pitch_deg` (vfmbench's camera
//! mount; OpenCV ignores it).
//!
//! Must not: read files (the caller hands the text and names the path), or
//! know about the simulation.

use std::path::{Path, PathBuf};

use serde_json::Value;

/// Most fixed-point iterations of the undistortion (OpenCV's default stops
/// after 5, before converging in a strongly distorted image's corners).
const UNDISTORT_MAX_ITER: usize = 100;
/// Undistortion stops when a step moves the normalised point by less than this.
const UNDISTORT_EPS: f64 = 1e-15;

/// Why a camera file was refused.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("{path}: not a YAML camera file: {msg}")]
    Syntax { path: PathBuf, msg: String },
    #[error("{path}: missing `{key}` ({expected})")]
    Missing { path: PathBuf, key: &'static str, expected: &'static str },
    #[error("{path}: `{key}`: {msg}")]
    Invalid { path: PathBuf, key: String, msg: String },
}

/// A camera read from a file: pinhole intrinsics and radial-tangential
/// distortion, in OpenCV's pixel convention (centre of the top-left pixel at
/// (0, 0)).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFile {
    pub width_px: u32,
    pub height_px: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// k1, k2, p1, p2, k3.
    pub dist: [f64; 5],
    /// The camera's mount pitch on the drone (degrees, negative looks down),
    /// when the file says (vfmbench's own files do).
    pub mount_pitch_deg: Option<f64>,
}

impl CameraFile {
    /// Parse the text of a camera file; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<CameraFile, CameraError> {
        let p = || path.to_path_buf();
        let body = strip_header(text);
        let root: Value = serde_saphyr::from_str(&body).map_err(|e| CameraError::Syntax { path: p(), msg: e.to_string() })?;
        let Value::Object(map) = root else {
            return Err(CameraError::Syntax { path: p(), msg: "the top level is not a map of keys".into() });
        };
        let get = |k: &str| map.get(k).filter(|v| !v.is_null());
        let invalid = |key: &str, msg: String| CameraError::Invalid { path: p(), key: key.to_string(), msg };
        let (wk, hk, kk, dk) = if get("camera_matrix").is_some() {
            ("image_width", "image_height", "camera_matrix", "distortion_coefficients")
        } else if get("K").is_some() || get("k").is_some() {
            ("width", "height", if get("K").is_some() { "K" } else { "k" }, if get("D").is_some() || get("K").is_some() { "D" } else { "d" })
        } else {
            return Err(CameraError::Missing {
                path: p(),
                key: "camera_matrix",
                expected: "an OpenCV calibration file has `camera_matrix`; a ROS CameraInfo has `K` (or `k`)",
            });
        };
        let size = |key: &'static str| -> Result<u32, CameraError> {
            let v = get(key).ok_or(CameraError::Missing { path: p(), key, expected: "the image size in pixels, a positive integer" })?;
            v.as_u64().filter(|&n| (1..=1_000_000).contains(&n)).map(|n| n as u32).ok_or_else(|| invalid(key, format!("{v} is not an integer in [1, 1000000]")))
        };
        let (width_px, height_px) = (size(wk)?, size(hk)?);
        let k = numbers(get(kk).unwrap_or(&Value::Null), Some((3, 3))).map_err(|m| invalid(kk, m))?;
        let dist_v = match get(dk) {
            Some(v) => numbers(v, None).map_err(|m| invalid(dk, m))?,
            None => return Err(CameraError::Missing { path: p(), key: dk, expected: "k1, k2, p1, p2[, k3] (zeros for none)" }),
        };
        if let Some(model) = get("distortion_model") {
            let m = model.as_str().unwrap_or("");
            if !matches!(m, "plumb_bob" | "radtan" | "radial-tangential" | "rational_polynomial") {
                return Err(invalid(
                    "distortion_model",
                    format!("{model} is not supported; allowed: plumb_bob (radial-tangential k1, k2, p1, p2, k3), rational_polynomial with zero k4–k6"),
                ));
            }
        }
        let [fx, s, cx, z0, fy, cy, z1, z2, one] =
            <[f64; 9]>::try_from(k.as_slice()).map_err(|_| invalid(kk, format!("has {} numbers; expected 9 (3 × 3)", k.len())))?;
        if s != 0.0 || z0 != 0.0 || z1 != 0.0 || z2 != 0.0 || one != 1.0 {
            return Err(invalid(kk, format!("must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew); got {k:?}")));
        }
        for (name, v, pos) in [("fx", fx, true), ("fy", fy, true), ("cx", cx, false), ("cy", cy, false)] {
            if !v.is_finite() || (pos && v <= 0.0) {
                return Err(invalid(kk, format!("{name} = {v} must be finite{}", if pos { " and positive" } else { "" })));
            }
        }
        let dist = match dist_v.len() {
            4 | 5 | 8 | 12 | 14 => {
                if let Some(x) = dist_v.iter().find(|x| !x.is_finite()) {
                    return Err(invalid(dk, format!("{x} is not finite")));
                }
                if dist_v.iter().skip(5).any(|&x| x != 0.0) {
                    return Err(invalid(
                        dk,
                        format!("{dist_v:?}: only radial-tangential distortion (k1, k2, p1, p2, k3) is supported; the coefficients past k3 must be zero"),
                    ));
                }
                [dist_v[0], dist_v[1], dist_v[2], dist_v[3], dist_v.get(4).copied().unwrap_or(0.0)]
            }
            0 => [0.0; 5],
            n => return Err(invalid(dk, format!("has {n} coefficients; expected 4, 5, 8, 12 or 14 (k1, k2, p1, p2[, k3, …])"))),
        };
        let mount_pitch_deg = match get("mount_pitch_deg") {
            None => None,
            Some(v) => {
                Some(v.as_f64().filter(|x| (-90.0..=90.0).contains(x)).ok_or_else(|| invalid("mount_pitch_deg", format!("{v} is not a number in [-90, 90]")))?)
            }
        };
        Ok(CameraFile { width_px, height_px, fx, fy, cx, cy, dist, mount_pitch_deg })
    }

    /// Whether every distortion coefficient is zero (then undistortion is the identity).
    pub fn is_pinhole(&self) -> bool {
        self.dist.iter().all(|&d| d == 0.0)
    }

    /// The file in OpenCV's calibration layout (readable by `cv::FileStorage`).
    pub fn to_opencv_yaml(&self) -> String {
        let f = |x: f64| format!("{x:?}");
        let k = [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0].map(f).join(", ");
        let d = self.dist.map(f).join(", ");
        let mut s = format!(
            "%YAML:1.0\n---\nimage_width: {}\nimage_height: {}\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ {k} ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ {d} ]\n",
            self.width_px, self.height_px
        );
        if let Some(m) = self.mount_pitch_deg {
            s.push_str(&format!("mount_pitch_deg: {}\n", f(m)));
        }
        s
    }

    /// Where pixel (u, v) of an ideal pinhole with the same intrinsics would
    /// be (as `cv::undistortPoints(src, K, D, noArray(), K)`, iterated to
    /// convergence). `None` when the fixed-point iteration leaves the region
    /// where the distortion can be inverted, or does not converge.
    pub fn undistort(&self, u: f64, v: f64) -> Option<[f64; 2]> {
        if self.is_pinhole() {
            return Some([u, v]);
        }
        let [k1, k2, p1, p2, k3] = self.dist;
        let (x0, y0) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let (mut x, mut y) = (x0, y0);
        for _ in 0..UNDISTORT_MAX_ITER {
            let r2 = x * x + y * y;
            let radial = 1.0 + ((k3 * r2 + k2) * r2 + k1) * r2;
            if radial.is_nan() || radial <= 0.0 {
                return None;
            }
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            let (nx, ny) = ((x0 - dx) / radial, (y0 - dy) / radial);
            let step = (nx - x).abs().max((ny - y).abs());
            (x, y) = (nx, ny);
            if step < UNDISTORT_EPS {
                break;
            }
        }
        // Accept only a fixed point: distorting it again gives the input back.
        let [du, dv] = self.distort_normalized(x, y);
        let (ru, rv) = (du * self.fx + self.cx, dv * self.fy + self.cy);
        if !((ru - u).abs() < 1e-6 && (rv - v).abs() < 1e-6) {
            return None;
        }
        Some([x * self.fx + self.cx, y * self.fy + self.cy])
    }

    /// Where an ideal pinhole pixel (u, v) appears through the lens (the
    /// forward model, `cv::projectPoints`' distortion).
    pub fn distort(&self, u: f64, v: f64) -> [f64; 2] {
        let [x, y] = self.distort_normalized((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        [x * self.fx + self.cx, y * self.fy + self.cy]
    }

    fn distort_normalized(&self, x: f64, y: f64) -> [f64; 2] {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + ((k3 * r2 + k2) * r2 + k1) * r2;
        [x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x), y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y]
    }
}

/// The text without OpenCV's `%YAML:1.0` directive (not valid YAML 1.2) and
/// with the `!!opencv-matrix` tags dropped (the map under them is the matrix).
fn strip_header(text: &str) -> String {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        if i == 0 && line.starts_with("%YAML") {
            out.push('\n');
            continue;
        }
        out.push_str(&line.replace("!!opencv-matrix", ""));
        out.push('\n');
    }
    out
}

/// The numbers of a matrix value: an OpenCV matrix map (`rows`, `cols`,
/// `data`; `shape` checks rows × cols when given) or a plain list.
fn numbers(v: &Value, shape: Option<(u64, u64)>) -> Result<Vec<f64>, String> {
    let list = match v {
        Value::Array(a) => a,
        Value::Object(m) => {
            let (rows, cols) = (m.get("rows").and_then(Value::as_u64), m.get("cols").and_then(Value::as_u64));
            let Some(Value::Array(a)) = m.get("data") else { return Err("a matrix needs `data: [...]` (with `rows` and `cols`)".into()) };
            let (Some(r), Some(c)) = (rows, cols) else { return Err("a matrix needs integer `rows` and `cols`".into()) };
            if r.checked_mul(c) != Some(a.len() as u64) {
                return Err(format!("`rows` × `cols` = {r} × {c} but `data` has {} numbers", a.len()));
            }
            if let Some((er, ec)) = shape {
                if (r, c) != (er, ec) {
                    return Err(format!("is {r} × {c}; expected {er} × {ec}"));
                }
            }
            if let Some(dt) = m.get("dt").and_then(Value::as_str) {
                if !matches!(dt, "d" | "f") {
                    return Err(format!("`dt: {dt}` is not a floating-point type; expected d or f"));
                }
            }
            a
        }
        other => return Err(format!("{other} is not a matrix (`rows`, `cols`, `data`) or a list of numbers")),
    };
    list.iter().enumerate().map(|(i, x)| x.as_f64().filter(|f| f.is_finite()).ok_or_else(|| format!("element {i} ({x}) is not a finite number"))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> (String, PathBuf) {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/camera").join(name);
        (std::fs::read_to_string(&p).expect("fixture"), p)
    }

    fn parse(text: &str) -> Result<CameraFile, String> {
        CameraFile::parse(text, Path::new("cam.yaml")).map_err(|e| e.to_string())
    }

    #[test]
    fn reads_the_file_opencv_wrote_with_both_headers() {
        for name in ["opencv_calibration.yaml", "opencv4_calibration.yaml"] {
            let (text, path) = fixture(name);
            let c = CameraFile::parse(&text, &path).unwrap();
            assert_eq!((c.width_px, c.height_px), (640, 480), "{name}");
            assert_eq!((c.fx, c.fy, c.cx, c.cy), (612.5, 610.25, 319.75, 241.5));
            assert_eq!(c.dist, [-0.28, 0.09, 0.0012, -0.0008, -0.012]);
            assert_eq!(c.mount_pitch_deg, None);
        }
    }

    #[test]
    fn reads_ros_camera_info_and_calibration_yaml() {
        let info = "header:\n  seq: 0\n  frame_id: cam\nheight: 480\nwidth: 640\ndistortion_model: \"plumb_bob\"\nD: [-0.1, 0.01, 0.0, 0.001, 0.0]\nK: [500.0, 0.0, 320.0, 0.0, 501.0, 240.0, 0.0, 0.0, 1.0]\nR: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\nP: [500.0, 0.0, 320.0, 0.0, 0.0, 501.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0]\nbinning_x: 0\nbinning_y: 0\nroi: {x_offset: 0, y_offset: 0, height: 0, width: 0, do_rectify: false}\n";
        let c = parse(info).unwrap();
        assert_eq!((c.width_px, c.height_px, c.fx, c.fy, c.cx, c.cy), (640, 480, 500.0, 501.0, 320.0, 240.0));
        assert_eq!(c.dist, [-0.1, 0.01, 0.0, 0.001, 0.0]);
        // ROS 2 spells the message fields in lower case.
        let ros2 = info.replace("\nD:", "\nd:").replace("\nK:", "\nk:");
        assert_eq!(parse(&ros2).unwrap(), c);
        // camera_calibration_parsers' file: OpenCV's layout without tags.
        let calib = "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [500.0, 0.0, 320.0, 0.0, 501.0, 240.0, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.1, 0.01, 0.0, 0.001, 0.0]\n";
        assert_eq!(parse(calib).unwrap(), c);
    }

    #[test]
    fn written_files_read_back_bit_identical() {
        let c = CameraFile {
            width_px: 320,
            height_px: 240,
            fx: 184.07786427391137,
            fy: 184.07786427391137,
            cx: 159.5,
            cy: 119.5,
            dist: [0.0; 5],
            mount_pitch_deg: Some(-12.5),
        };
        let text = c.to_opencv_yaml();
        assert!(text.starts_with("%YAML:1.0\n---\n") && text.contains("camera_matrix: !!opencv-matrix\n"));
        assert_eq!(parse(&text).unwrap(), c);
    }

    #[test]
    fn bad_files_are_refused_naming_the_key() {
        let (good, _) = fixture("opencv_calibration.yaml");
        let cases = [
            (good.replace("image_width: 640\n", ""), "missing `image_width`"),
            (good.replace("image_height: 480", "image_height: -4"), "`image_height`: -4 is not an integer"),
            (good.replace("rows: 3\n   cols: 3", "rows: 2\n   cols: 3"), "`camera_matrix`: `rows` × `cols` = 2 × 3 but `data` has 9"),
            (good.replace("612.5, 0., 319.75", "612.5, 1., 319.75"), "`camera_matrix`: must be [fx, 0, cx"),
            (good.replace("612.5,", "-612.5,"), "fx = -612.5 must be finite and positive"),
            (good.replace("612.5,", ".nan,"), "non-finite float `.nan` rejected"),
            (good.replace("612.5,", "\"x\","), "`camera_matrix`: element 0 (\"x\") is not a finite number"),
            (good.replace("cols: 5", "cols: 3").replace("-0.28000000000000003, 0.089999999999999997,\n", ""), "`distortion_coefficients`: has 3 coefficients"),
            (good.replace("-0.012 ]", "-0.012, 0.1, 0., 0. ]").replace("cols: 5", "cols: 8"), "only radial-tangential"),
            (good.replace("camera_matrix:", "camera_matrx:"), "missing `camera_matrix`"),
            (good.replace("dt: d\n   data: [ 612.5", "dt: u\n   data: [ 612.5"), "`dt: u` is not a floating-point type"),
            ("- 1\n- 2\n".to_string(), "the top level is not a map"),
            ("camera_matrix: [1, 2\n".to_string(), "not a YAML camera file"),
            (format!("{good}distortion_model: equidistant\n"), "`distortion_model`: \"equidistant\" is not supported"),
            (format!("{good}mount_pitch_deg: 120\n"), "`mount_pitch_deg`: 120 is not a number in [-90, 90]"),
        ];
        for (text, want) in cases {
            let e = parse(&text).unwrap_err();
            assert!(e.starts_with("cam.yaml: ") && e.contains(want), "want {want:?}, got {e}");
        }
    }

    #[test]
    fn undistortion_matches_opencv() {
        let (text, _) = fixture("undistort.json");
        let r: Value = serde_json::from_str(&text).unwrap();
        let (cam, _) = fixture("opencv_calibration.yaml");
        let c = CameraFile::parse(&cam, Path::new("c")).unwrap();
        let pts = |k: &str| -> Vec<[f64; 2]> { serde_json::from_value(r[k].clone()).unwrap() };
        let (src, conv, dflt) = (pts("distorted"), pts("undistorted_converged"), pts("undistorted_default"));
        let mut worst_default = 0.0f64;
        for ((s, want), d) in src.iter().zip(&conv).zip(&dflt) {
            let got = c.undistort(s[0], s[1]).expect("invertible");
            assert!((got[0] - want[0]).abs() < 1e-6 && (got[1] - want[1]).abs() < 1e-6, "{s:?}: {got:?} vs OpenCV {want:?}");
            worst_default = worst_default.max((got[0] - d[0]).abs().max((got[1] - d[1]).abs()));
            // And back through the lens.
            let back = c.distort(got[0], got[1]);
            assert!((back[0] - s[0]).abs() < 1e-6 && (back[1] - s[1]).abs() < 1e-6);
        }
        // OpenCV's 5-iteration default is off by up to ~0.05 px in the corners.
        assert!(worst_default > 1e-3 && worst_default < 0.1, "{worst_default}");
        // A pinhole is the identity, bit for bit.
        let pin = CameraFile { dist: [0.0; 5], ..c.clone() };
        assert_eq!(pin.undistort(12.3456789, 400.1), Some([12.3456789, 400.1]));
        // Far outside the image a strong barrel distortion has no inverse.
        let strong = CameraFile { dist: [-0.9, 0.0, 0.0, 0.0, 0.0], ..c };
        assert_eq!(strong.undistort(-5000.0, -5000.0), None);
    }
}
