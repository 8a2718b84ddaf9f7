//! ArUco markers in pure Rust, compatible with OpenCV's `DICT_6X6_250`.
//!
//! Owns: the dictionary (`dictionary`: the 250 codes shipped in
//! `assets/aruco/DICT_6X6_250.txt`, their rotations, the Hamming match), the
//! detector (`detect`: OpenCV's `ArucoDetector` pipeline and defaults, grayscale
//! image → [`Detection`](crate::observe::Detection)s) and its optional sub-pixel
//! corner refinement (`refine`); the border following the detector runs on each
//! thresholded image (`contours`).
//!
//! Must not: do I/O (the CLI reads and writes images), know the scene (it sees only
//! pixels), or draw random numbers.
//!
//! Backed by `imageproc` for some image operations (Douglas–Peucker, Otsu) and by
//! plain Rust for the rest (adaptive threshold, contours, perspective warp, where
//! imageproc was slower or differed from OpenCV); see each module's header.

mod contours;
pub mod detect;
pub mod dictionary;
pub mod refine;
pub mod score;

#[cfg(test)]
mod hostile;
#[cfg(test)]
mod tests;

pub use detect::{for_each_rgb, gray_px, perimeter, to_gray, to_gray_into, to_gray_rect, CornerRefinement, Detector, DetectorParams};
pub use dictionary::Dictionary;
