//! The marker detector: a grayscale image → the dictionary markers in it, each
//! with its id and four pixel corners (clockwise from the marker's top-left).
//!
//! Owns: OpenCV's ArUco pipeline (`ArucoDetector::detectMarkers`, objdetect
//! module, 4.14 / 5.1) with its default parameters —
//! 1. adaptive mean thresholds, inverted (dark = foreground), windows 3, 13, 23,
//!    constant 7;
//! 2. contours of each thresholded image (all of them: `RETR_LIST`);
//! 3. closed polygon approximation (ε = 0.03 × contour points), keeping convex
//!    quadrilaterals whose contour length is within 0.03 … 4.0 × the image's larger
//!    side and whose shortest side is ≥ 0.05 × the contour length;
//! 4. corners put in clockwise order; near-duplicate candidates (the same square
//!    seen by several windows, the inner and outer edge of a border) grouped, the
//!    largest of each group kept and the others kept as fall-backs; groups whose
//!    corner is within 3 px of the image border dropped;
//! 5. candidates nested in each other ordered innermost first, and a candidate
//!    containing an identified marker skipped;
//! 6. perspective removal to 4 px per cell (nearest neighbour, evaluated as OpenCV
//!    4.11+ does: [`warp_marker`]), Otsu threshold
//!    unless the standard deviation is below 5, the white ratio of each cell, the
//!    border ring checked (at most 35 % of 6 × 6 = 12 erroneous border cells), and
//!    the 6 × 6 inner cells matched against the dictionary over 4 rotations with up
//!    to ⌊5 × 0.6⌋ = 3 corrected bits;
//! 7. corners rotated so that corner 0 is the marker's top-left;
//! 8. optional sub-pixel refinement ([`CornerRefinement`]; OpenCV's default is none).
//!
//! # Where it differs from OpenCV, and why
//!
//! - Contours are imageproc's (`find_contours`, reproduced in `contours`), which
//!   traces pixels on the image's outermost row and column too (OpenCV treats that
//!   frame as background). Only contours touching the image edge differ, and the
//!   3 px border rule drops those anyway.
//! - Identification: OpenCV 5.x marks the ancestors of an identified candidate but
//!   still reads them at their own depth, and stops once its visit counter reaches
//!   the candidate count (which the marked ancestors inflate). Here ancestors are
//!   skipped and every other candidate is read: the stated intent of that code, and
//!   order-independent.
//! - `isContourConvex` is taken strictly (a straight angle is not convex).
//! - Not implemented: inverted (white) markers, nested markers, the ArUco 3
//!   pyramid, AprilTag quads, `cornerSubPix` and `CORNER_REFINE_CONTOUR` (their
//!   defaults are off; [`CornerRefinement::EdgeLines`] is the refinement offered).
//! - Output is sorted by id (OpenCV returns candidates in its internal order).
//!
//! Steps 1–3 run per threshold window in parallel (rayon): box sums streamed
//! down the image row by row (no integral image), each window's threshold written straight into the
//! one-byte label buffer its contours are followed on; the windows'
//! candidates are joined in window order, so the result does not depend on
//! the thread count.
//!
//! Must not: do I/O, keep state between calls, or depend on anything about the
//! scene (it sees only pixels).
//!
//! Backed by `imageproc`: Douglas–Peucker (`geometry::approximate_polygon_dp`, run on the
//! two halves of a closed contour split where OpenCV's `approxPolyDP` splits it)
//! and Otsu's level (`contrast::otsu_level`). The adaptive threshold is written here
//! (see [`thresholds_inv`] for why), as is the contour following (`contours`:
//! imageproc's `find_contours`, Suzuki–Abe like OpenCV's `findContours`, with the
//! same output but about 5 × faster), the perspective removal (see
//! [`warp_marker`]: imageproc's homography was off by pixels for small markers) and
//! the bookkeeping between the steps, after OpenCV's documented and observed
//! behaviour (no OpenCV code is copied).

use image::GrayImage;
use imageproc::contrast::otsu_level;
use imageproc::geometry::approximate_polygon_dp;
use imageproc::point::Point;
use rayon::prelude::*;

use super::contours::Labels;
use super::dictionary::{CellMasks, Dictionary};
use super::refine;
use crate::observe::Detection;

/// How detected corners are refined after identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CornerRefinement {
    /// Corners as the polygon approximation found them: centres of the outermost
    /// dark pixels (OpenCV's default, `CORNER_REFINE_NONE`). They sit about half a
    /// pixel inside the true corner.
    None,
    /// Sub-pixel edge lines: each side's black-to-white edge located to sub-pixel
    /// accuracy at many points along it, a straight line fitted through them, and the
    /// corners taken where neighbouring lines cross. In spirit OpenCV's
    /// `CORNER_REFINE_CONTOUR` (line fits through the contour), but on grey-level edge
    /// positions rather than integer contour pixels.
    EdgeLines,
}

/// Detector parameters. Every default is OpenCV's `DetectorParameters()` default
/// (4.14 and 5.1); the field names follow OpenCV's in snake case.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorParams {
    /// Smallest adaptive-threshold window (px). Default 3.
    pub adaptive_thresh_win_size_min: u32,
    /// Largest adaptive-threshold window (px). Default 23.
    pub adaptive_thresh_win_size_max: u32,
    /// Step between windows (px). Default 10 (→ windows 3, 13, 23).
    pub adaptive_thresh_win_size_step: u32,
    /// Subtracted from the local mean: a pixel is foreground when it is at least this
    /// much darker than its window's mean. Default 7.
    pub adaptive_thresh_constant: f64,
    /// Shortest contour, as a fraction of the image's larger side. Default 0.03.
    pub min_marker_perimeter_rate: f64,
    /// Longest contour, as a multiple of the image's larger side. Default 4.0.
    pub max_marker_perimeter_rate: f64,
    /// Polygon approximation tolerance, as a fraction of the contour length. Default 0.03.
    pub polygonal_approx_accuracy_rate: f64,
    /// Shortest side, as a fraction of the contour length. Default 0.05.
    pub min_corner_distance_rate: f64,
    /// Corners closer than this to the image border reject the candidate (px). Default 3.
    pub min_distance_to_border: u32,
    /// Two candidates whose mean corner distance is below this fraction of the smaller
    /// one's perimeter are the same square. Default 0.125.
    pub min_marker_distance_rate: f64,
    /// A grouped candidate is kept as a fall-back when it differs from the previous
    /// fall-back by more than this many cells. Default 0.21.
    pub min_group_distance: f64,
    /// Border width in cells. Default 1.
    pub marker_border_bits: usize,
    /// Pixels per cell of the perspective-free marker image. Default 4.
    pub perspective_remove_pixel_per_cell: u32,
    /// Fraction of each cell's side ignored at its edges when counting. Default 0.13
    /// (with 4 px per cell, ⌊0.13 × 4⌋ = 0 px: the whole cell counts).
    pub perspective_remove_ignored_margin_per_cell: f64,
    /// Most border cells allowed to be white, as a fraction of the inner cell count.
    /// Default 0.35.
    pub max_erroneous_bits_in_border_rate: f64,
    /// Below this standard deviation the marker image is taken as uniform (no Otsu). Default 5.
    pub min_otsu_std_dev: f64,
    /// Fraction of the dictionary's correctable bits actually corrected. Default 0.6.
    pub error_correction_rate: f64,
    /// A cell whose white ratio is above this is not black, below 1 − this not white.
    /// Default 0.49 (OpenCV 5.1; 4.x counted a cell white above one half).
    pub valid_bit_id_threshold: f64,
    /// Sub-pixel corner refinement. Default [`CornerRefinement::None`], as OpenCV.
    pub corner_refinement: CornerRefinement,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            adaptive_thresh_win_size_min: 3,
            adaptive_thresh_win_size_max: 23,
            adaptive_thresh_win_size_step: 10,
            adaptive_thresh_constant: 7.0,
            min_marker_perimeter_rate: 0.03,
            max_marker_perimeter_rate: 4.0,
            polygonal_approx_accuracy_rate: 0.03,
            min_corner_distance_rate: 0.05,
            min_distance_to_border: 3,
            min_marker_distance_rate: 0.125,
            min_group_distance: 0.21,
            marker_border_bits: 1,
            perspective_remove_pixel_per_cell: 4,
            perspective_remove_ignored_margin_per_cell: 0.13,
            max_erroneous_bits_in_border_rate: 0.35,
            min_otsu_std_dev: 5.0,
            error_correction_rate: 0.6,
            valid_bit_id_threshold: 0.49,
            corner_refinement: CornerRefinement::None,
        }
    }
}

impl DetectorParams {
    /// OpenCV's defaults with [`CornerRefinement::EdgeLines`]: what vfmbench uses for
    /// rendered frames, where corners must be within half a pixel.
    pub fn refined() -> Self {
        DetectorParams { corner_refinement: CornerRefinement::EdgeLines, ..DetectorParams::default() }
    }

    /// The adaptive-threshold windows, each made odd (OpenCV adds one to an even size).
    pub fn windows(&self) -> Vec<u32> {
        let (lo, hi, step) = (self.adaptive_thresh_win_size_min.max(3), self.adaptive_thresh_win_size_max, self.adaptive_thresh_win_size_step.max(1));
        (0..).map(|i| lo + i * step).take_while(|&w| w <= hi.max(lo)).map(|w| if w % 2 == 0 { w + 1 } else { w }).collect()
    }
}

/// A square candidate: four corners (clockwise in the image) and their perimeter.
#[derive(Debug, Clone)]
struct Candidate {
    corners: [[f64; 2]; 4],
    perimeter: f64,
}

/// A candidate after duplicate removal, with its fall-backs and nesting.
#[derive(Debug, Clone)]
struct Selected {
    cand: Candidate,
    fallbacks: Vec<Candidate>,
    parent: Option<usize>,
    depth: usize,
}

/// The ArUco detector for one dictionary.
#[derive(Debug, Clone)]
pub struct Detector {
    pub params: DetectorParams,
    dictionary: Dictionary,
}

impl Default for Detector {
    /// DICT_6X6_250 with OpenCV's default parameters.
    fn default() -> Self {
        Detector::new(DetectorParams::default())
    }
}

impl Detector {
    /// A DICT_6X6_250 detector.
    pub fn new(params: DetectorParams) -> Self {
        Detector { params, dictionary: Dictionary::dict_6x6_250().clone() }
    }

    /// A detector for another dictionary.
    pub fn with_dictionary(params: DetectorParams, dictionary: Dictionary) -> Self {
        Detector { params, dictionary }
    }

    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// The markers in `gray`, sorted by id (then by position). Corners are pixel
    /// coordinates with OpenCV's convention (centre of the top-left pixel = (0, 0)),
    /// clockwise from the marker's top-left.
    pub fn detect(&self, gray: &GrayImage) -> Vec<Detection> {
        let (w, h) = gray.dimensions();
        if w < 8 || h < 8 {
            return Vec::new();
        }
        // One thresholded image per window, their contours in parallel (as
        // OpenCV's parallel_for_ over the windows); concatenated in window
        // order, so the candidates are the same whatever the thread count.
        let windows = self.params.windows();
        let idelta = self.params.adaptive_thresh_constant.floor() as i32;
        let per_window: Vec<Vec<Candidate>> = windows
            .par_iter()
            .map(|&win| {
                let mut labels = Labels::new(w as usize, h as usize);
                if let Some(mut rows) = BoxRows::new(gray, win) {
                    for y in 0..h as usize {
                        rows.threshold_next(idelta, 1, labels.row_mut(y));
                    }
                }
                let mut found = Vec::new();
                self.find_marker_contours(&mut labels, &mut found);
                found
            })
            .collect();
        let mut candidates: Vec<Candidate> = per_window.into_iter().flatten().collect();
        for c in &mut candidates {
            reorder_clockwise(&mut c.corners);
        }
        let mut selected = self.filter_too_close(w, h, candidates);
        let found = self.identify(gray, &mut selected);
        let mut out: Vec<Detection> = found
            .into_iter()
            .map(|(i, id, rot)| {
                let c = &selected[i].cand.corners;
                // Rotate so that corner 0 is the marker's top-left: the grid read in the
                // candidate's order is the code turned anticlockwise `rot` times.
                let corners = [c[(4 - rot) % 4], c[(5 - rot) % 4], c[(6 - rot) % 4], c[(7 - rot) % 4]];
                Detection { id, corners }
            })
            .collect();
        if self.params.corner_refinement == CornerRefinement::EdgeLines {
            let cells = (self.dictionary.marker_size + 2 * self.params.marker_border_bits) as f64;
            for d in &mut out {
                if let Some(c) = refine::refine_corners(gray, &d.corners, cells) {
                    d.corners = c;
                }
            }
        }
        out.sort_by(|a, b| a.id.cmp(&b.id).then(a.corners[0][0].total_cmp(&b.corners[0][0])).then(a.corners[0][1].total_cmp(&b.corners[0][1])));
        out
    }

    /// Step 2–3: contours → convex quadrilaterals that pass the size rules.
    fn find_marker_contours(&self, bin: &mut Labels, out: &mut Vec<Candidate>) {
        let p = &self.params;
        let side = bin.width().max(bin.height()) as f64;
        let min_perimeter = (p.min_marker_perimeter_rate * side) as usize;
        let max_perimeter = (p.max_marker_perimeter_rate * side) as usize;
        bin.trace(|points| {
            let n = points.len();
            if n < min_perimeter.max(4) || n > max_perimeter {
                return;
            }
            let approx = approx_closed(points, (n as f64 * p.polygonal_approx_accuracy_rate).max(1e-6));
            if approx.len() != 4 || !is_convex(&approx) {
                return;
            }
            let min_d2 = (0..4)
                .map(|j| {
                    let (a, b) = (approx[j], approx[(j + 1) % 4]);
                    ((a.x - b.x) as f64).powi(2) + ((a.y - b.y) as f64).powi(2)
                })
                .fold(side * side, f64::min);
            let min_corner = n as f64 * p.min_corner_distance_rate;
            if min_d2 < min_corner * min_corner {
                return;
            }
            let corners = [0, 1, 2, 3].map(|j| [approx[j].x as f64, approx[j].y as f64]);
            out.push(Candidate { perimeter: perimeter(&corners), corners });
        });
    }

    /// Step 4–5: group near-duplicates, drop border groups, find the nesting.
    fn filter_too_close(&self, w: u32, h: u32, mut cands: Vec<Candidate>) -> Vec<Selected> {
        let p = &self.params;
        // Largest first; stable, so equal perimeters keep their detection order.
        cands.sort_by(|a, b| b.perimeter.total_cmp(&a.perimeter));
        let n = cands.len();
        let mut group_of: Vec<Option<usize>> = vec![None; n];
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut single = vec![true; n];
        for i in 0..n {
            for j in (i + 1)..n {
                if average_distance(&cands[i].corners, &cands[j].corners) < cands[j].perimeter * p.min_marker_distance_rate {
                    single[i] = false;
                    single[j] = false;
                    match (group_of[i], group_of[j]) {
                        (None, None) => {
                            group_of[i] = Some(groups.len());
                            group_of[j] = Some(groups.len());
                            groups.push(vec![i, j]);
                        }
                        (Some(g), None) => {
                            group_of[j] = Some(g);
                            groups[g].push(j);
                        }
                        (None, Some(g)) => {
                            group_of[i] = Some(g);
                            groups[g].push(i);
                        }
                        (Some(_), Some(_)) => {}
                    }
                }
            }
            if single[i] {
                single[i] = false;
                group_of[i] = Some(groups.len());
                groups.push(vec![i]);
            }
        }
        let border = p.min_distance_to_border as f64;
        let (wmax, hmax) = (w as f64 - 1.0 - border, h as f64 - 1.0 - border);
        let cells = (self.dictionary.marker_size + 2 * p.marker_border_bits) as f64;
        let mut selected = Vec::with_capacity(groups.len());
        for mut g in groups {
            g.sort_unstable();
            let lead = g[0];
            if cands[lead].corners.iter().any(|c| c[0] < border || c[1] < border || c[0] > wmax || c[1] > hmax) {
                continue;
            }
            let mut cur = lead;
            let mut fallbacks = Vec::new();
            for &id in &g[1..] {
                let module = cands[id].perimeter / (4.0 * cells);
                if average_distance(&cands[id].corners, &cands[cur].corners) > p.min_group_distance * module {
                    cur = id;
                    fallbacks.push(cands[id].clone());
                }
            }
            selected.push((lead, Selected { cand: cands[lead].clone(), fallbacks, parent: None, depth: 0 }));
        }
        // Keep the size order (largest first) for the nesting pass.
        selected.sort_by_key(|s| s.0);
        let mut selected: Vec<Selected> = selected.into_iter().map(|s| s.1).collect();
        for i in (0..selected.len()).rev() {
            for j in (0..i).rev() {
                if selected[i].cand.corners.iter().all(|c| inside_or_on(&selected[j].cand.corners, c)) {
                    selected[i].parent = Some(j);
                    let d = selected[i].depth + 1;
                    selected[j].depth = selected[j].depth.max(d);
                    break;
                }
            }
        }
        selected
    }

    /// Step 6: identify candidates innermost first; a candidate around an identified
    /// marker is not tried. Returns (index, id, rotation) in index order.
    fn identify(&self, gray: &GrayImage, selected: &mut [Selected]) -> Vec<(usize, usize, usize)> {
        let max_depth = selected.iter().map(|s| s.depth).max().unwrap_or(0);
        let mut skip = vec![false; selected.len()];
        let mut result: Vec<Option<(usize, usize)>> = vec![None; selected.len()];
        for depth in 0..=max_depth {
            for i in 0..selected.len() {
                if selected[i].depth != depth || skip[i] {
                    continue;
                }
                let mut got = self.identify_one(gray, &selected[i].cand.corners);
                if got.is_none() {
                    for k in 0..selected[i].fallbacks.len() {
                        if let Some(r) = self.identify_one(gray, &selected[i].fallbacks[k].corners) {
                            selected[i].cand = selected[i].fallbacks[k].clone();
                            got = Some(r);
                            break;
                        }
                    }
                }
                if got.is_some() {
                    let mut p = selected[i].parent;
                    while let Some(j) = p {
                        skip[j] = true;
                        p = selected[j].parent;
                    }
                }
                result[i] = got;
            }
        }
        result.into_iter().enumerate().filter_map(|(i, r)| r.map(|(id, rot)| (i, id, rot))).collect()
    }

    /// Read one candidate's cells and match them: `(id, rotation)`.
    fn identify_one(&self, gray: &GrayImage, corners: &[[f64; 2]; 4]) -> Option<(usize, usize)> {
        let p = &self.params;
        let n = self.dictionary.marker_size;
        let b = p.marker_border_bits;
        let ratios = self.cell_ratios(gray, corners)?;
        let cells = n + 2 * b;
        let thr = p.valid_bit_id_threshold;
        let mut border_errors = 0usize;
        for y in 0..cells {
            for x in 0..cells {
                let in_border = y < b || y >= cells - b || x < b || x >= cells - b;
                if in_border && ratios[y * cells + x] > thr {
                    border_errors += 1;
                }
            }
        }
        if border_errors > (n as f64 * n as f64 * p.max_erroneous_bits_in_border_rate) as usize {
            return None;
        }
        let mut masks = CellMasks { not_black: 0, not_white: 0 };
        for r in 0..n {
            for c in 0..n {
                let v = ratios[(r + b) * cells + c + b];
                if v > thr {
                    masks.not_black |= 1 << (r * n + c);
                }
                if v < 1.0 - thr {
                    masks.not_white |= 1 << (r * n + c);
                }
            }
        }
        let max_errors = (self.dictionary.max_correction_bits as f64 * p.error_correction_rate) as u32;
        self.dictionary.identify(&masks, max_errors)
    }

    /// The white ratio of every cell (border included), row-major, after removing the
    /// perspective and thresholding with Otsu's level.
    fn cell_ratios(&self, gray: &GrayImage, corners: &[[f64; 2]; 4]) -> Option<Vec<f64>> {
        let p = &self.params;
        let cells = self.dictionary.marker_size + 2 * p.marker_border_bits;
        let cell_px = p.perspective_remove_pixel_per_cell.max(1) as usize;
        let s = cells * cell_px;
        let warped = warp_marker(gray, corners, s)?;
        let total = cells * cells;
        // Uniform patch: all white or all black, by its mean (OpenCV skips Otsu there).
        let half = cell_px / 2;
        let (mut sum, mut sum2, mut cnt) = (0.0f64, 0.0f64, 0.0f64);
        for y in half..s - half {
            for x in half..s - half {
                let v = warped.get_pixel(x as u32, y as u32)[0] as f64;
                sum += v;
                sum2 += v * v;
                cnt += 1.0;
            }
        }
        let mean = sum / cnt;
        let std = (sum2 / cnt - mean * mean).max(0.0).sqrt();
        if std < p.min_otsu_std_dev {
            return Some(vec![if mean > 127.0 { 1.0 } else { 0.0 }; total]);
        }
        let level = otsu_level(&warped);
        let margin = (p.perspective_remove_ignored_margin_per_cell * cell_px as f64) as usize;
        let inner = cell_px.saturating_sub(2 * margin).max(1);
        let mut ratios = vec![0.0; total];
        for cy in 0..cells {
            for cx in 0..cells {
                let mut white = 0usize;
                for y in 0..inner {
                    for x in 0..inner {
                        let (px, py) = (cx * cell_px + margin + x, cy * cell_px + margin + y);
                        if warped.get_pixel(px as u32, py as u32)[0] > level {
                            white += 1;
                        }
                    }
                }
                ratios[cy * cells + cx] = white as f64 / (inner * inner) as f64;
            }
        }
        Some(ratios)
    }
}

/// The homography taking the unit square's corners (0, 0), (1, 0), (1, 1), (0, 1) to
/// the quadrilateral `q` (in that order), row-major with the last entry 1: a point
/// (s, t) maps to ((h0 s + h1 t + h2) / w, (h3 s + h4 t + h5) / w), w = h6 s + h7 t + 1.
/// Closed form (the projective square-to-quad mapping), in f64. `None` for a
/// degenerate quadrilateral (three corners on a line).
pub(super) fn square_to_quad(q: &[[f64; 2]; 4]) -> Option<[f64; 9]> {
    let [[x0, y0], [x1, y1], [x2, y2], [x3, y3]] = *q;
    // How far the quadrilateral is from a parallelogram.
    let (sx, sy) = (x0 - x1 + x2 - x3, y0 - y1 + y2 - y3);
    let (dx1, dy1, dx2, dy2) = (x1 - x2, y1 - y2, x3 - x2, y3 - y2);
    let den = dx1 * dy2 - dx2 * dy1;
    if den == 0.0 || !den.is_finite() {
        return None;
    }
    let g = (sx * dy2 - dx2 * sy) / den;
    let h = (dx1 * sy - sx * dy1) / den;
    Some([x1 - x0 + g * x1, x3 - x0 + h * x3, x0, y1 - y0 + g * y1, y3 - y0 + h * y3, y0, g, h, 1.0])
}

/// The perspective-free `size`×`size` image of the quadrilateral `corners`
/// (clockwise from the one that lands at (0, 0)): pixel (u, v) takes the grey
/// value of the source pixel nearest to the preimage of (u, v) under the
/// homography that sends the corners to (0, 0), (size − 1, 0), (size − 1, size − 1),
/// (0, size − 1); black where that preimage is outside the image. `None` for a
/// degenerate quadrilateral.
///
/// This is `warpPerspective(INTER_NEAREST, BORDER_CONSTANT 0)` after
/// `getPerspectiveTransform` as OpenCV 4.11+ / 5.x evaluate it, reproduced from its
/// observed behaviour: the inverse map (scaled as the inverse of a matrix whose last
/// entry is 1) in single precision, each row's constant terms `y·m₁ + m₂` rounded
/// to f32, the x term fused (one rounding), an f32 division and rounding half to
/// even. On 3,000 random quadrilaterals over a photograph it gives OpenCV 5.1's
/// pixels except about 1 in 10⁵, near rounding ties, where OpenCV's own 8 × 8 solve
/// for the matrix has lost digits.
///
/// The matrix itself is computed here in f64 in closed form. (imageproc 0.27's
/// `Projection::from_control_points`, used before, returns a matrix off by several
/// pixels for some small quadrilaterals far from the origin — a marker of ~24 px at
/// (464, 141) mapped its corners up to 9 px away — so whether a marker was read
/// depended on where it sat in the image.)
fn warp_marker(gray: &GrayImage, corners: &[[f64; 2]; 4], size: usize) -> Option<GrayImage> {
    let h = square_to_quad(corners)?;
    let n = size.saturating_sub(1).max(1) as f64;
    // From warped pixels to the unit square: divide the s and t columns by n.
    let m = [h[0] / n, h[1] / n, h[2], h[3] / n, h[4] / n, h[5], h[6] / n, h[7] / n, h[8]];
    // OpenCV inverts the forward matrix normalised to a last entry of 1: that inverse
    // is this one times m₀m₄ − m₁m₃ over its determinant.
    let det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
    let k = (m[0] * m[4] - m[1] * m[3]) / det;
    if !k.is_finite() || k == 0.0 {
        return None;
    }
    let m: [f32; 9] = m.map(|v| (v * k) as f32);
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (w, hgt) = (gray.width() as i64, gray.height() as i64);
    let src = gray.as_raw();
    let fused = |a: f32, x: f32, c: f32| (a as f64 * x as f64 + c as f64) as f32;
    let mut out = vec![0u8; size * size];
    for (v, row) in out.chunks_exact_mut(size).enumerate() {
        let y = v as f32;
        let (rx, ry, rw) = (y * m[1] + m[2], y * m[4] + m[5], y * m[7] + m[8]);
        for (u, o) in row.iter_mut().enumerate() {
            let x = u as f32;
            let (sx, sy, sw) = (fused(m[0], x, rx), fused(m[3], x, ry), fused(m[6], x, rw));
            let (px, py) = ((sx / sw).round_ties_even(), (sy / sw).round_ties_even());
            // NaN and out-of-range preimages fall outside: black, as OpenCV's border.
            if px >= 0.0 && py >= 0.0 && (px as i64) < w && (py as i64) < hgt {
                *o = src[py as usize * w as usize + px as usize];
            }
        }
    }
    GrayImage::from_raw(size as u32, size as u32, out)
}

/// Grey from colour with OpenCV's `cvtColor(RGB2GRAY)` weights (ITU-R BT.601:
/// 0.299 R + 0.587 G + 0.114 B), the conversion the renderer's grey output uses.
/// (`image`'s `to_luma8` uses the BT.709 weights instead.)
///
/// The value is `(0.299 r + 0.587 g + 0.114 b).round()` in f32, bit for bit
/// (a test checks all 2²⁴ colours): the same f32 products summed in the same
/// order, rounded half away from zero by truncating and comparing the exact
/// remainder with 0.5 (no libm `roundf` call), in a branch-free loop over
/// blocks of pixels that the compiler partly vectorises (about 2 × the
/// per-pixel table lookups this replaced), in bands over rayon's pool.
pub fn to_gray(rgb: &image::RgbImage) -> GrayImage {
    let (w, h) = rgb.dimensions();
    let raw = rgb.as_raw();
    let mut out = vec![0u8; raw.len() / 3];
    // Bands of 64 K pixels over rayon's pool (a 16 MP photo is 250 bands).
    const BAND: usize = 1 << 16;
    out.par_chunks_mut(BAND).zip(raw.par_chunks(3 * BAND)).for_each(|(o, i)| to_gray_into(i, o));
    GrayImage::from_raw(w, h, out).unwrap_or_else(|| GrayImage::new(w, h))
}

/// [`to_gray`]'s values for the interleaved RGB pixels `rgb` written into `out`
/// (one byte per pixel, `rgb.len() / 3` of them): for callers that convert part
/// of a frame (a row's span) without copying it out first.
pub fn to_gray_into(rgb: &[u8], out: &mut [u8]) {
    for_each_rgb(rgb, out, |o, r, g, b| *o = gray_px(r, g, b));
}

/// [`to_gray`] of the `w × h` rectangle of `rgb` whose top-left pixel is
/// (`x0`, `y0`), converted row by row from the frame (the values a copied crop's
/// conversion gives, without the copy). The rectangle must lie inside the frame.
pub fn to_gray_rect(rgb: &image::RgbImage, x0: u32, y0: u32, w: u32, h: u32) -> GrayImage {
    let (stride, raw, cw) = (rgb.width() as usize * 3, rgb.as_raw(), w as usize);
    let mut out = vec![0u8; cw * h as usize];
    for (row, y) in out.chunks_exact_mut(cw.max(1)).zip(y0 as usize..) {
        let at = y * stride + x0 as usize * 3;
        to_gray_into(&raw[at..at + cw * 3], row);
    }
    GrayImage::from_raw(w, h, out).expect("w × h pixels")
}

/// `f(&mut out[x], r, g, b)` for each pixel `x` of the interleaved RGB row
/// `rgb`, in blocks of 16 pixels de-interleaved first, so that `f`'s arithmetic
/// runs on whole vectors (the grey conversions here and in `count::marker`).
#[inline(always)]
pub fn for_each_rgb<T>(rgb: &[u8], out: &mut [T], f: impl Fn(&mut T, u8, u8, u8)) {
    const BLOCK: usize = 16;
    let mut outs = out.chunks_exact_mut(BLOCK);
    let mut ins = rgb.chunks_exact(3 * BLOCK);
    for (o, px) in (&mut outs).zip(&mut ins) {
        let (mut r, mut g, mut b) = ([0u8; BLOCK], [0u8; BLOCK], [0u8; BLOCK]);
        for (k, p) in px.chunks_exact(3).enumerate() {
            (r[k], g[k], b[k]) = (p[0], p[1], p[2]);
        }
        for (k, o) in o.iter_mut().enumerate() {
            f(o, r[k], g[k], b[k]);
        }
    }
    for (o, p) in outs.into_remainder().iter_mut().zip(ins.remainder().chunks_exact(3)) {
        f(o, p[0], p[1], p[2]);
    }
}

/// One pixel of [`to_gray`]. Non-decreasing in each channel (each f32
/// product, sum and the rounding are monotone; a test checks every colour), which
/// `count::labels` relies on to bound a block's grey range by its channels' ranges.
#[inline(always)]
pub fn gray_px(r: u8, g: u8, b: u8) -> u8 {
    let v = 0.299f32 * r as f32 + 0.587f32 * g as f32 + 0.114f32 * b as f32;
    // v is in [0, 256): truncation is the floor, v − floor(v) is exact
    // (Sterbenz), and rounding half away from zero adds one from 0.5 up.
    let t = v as i32;
    let up = i32::from(v - t as f32 >= 0.5);
    t.wrapping_add(up).clamp(0, 255) as u8
}

/// Inverted adaptive mean thresholds for several windows at once: per window, 255
/// where a pixel is at least `constant` darker than the mean of its `win`×`win`
/// window, else 0 — OpenCV's `adaptiveThreshold(ADAPTIVE_THRESH_MEAN_C,
/// THRESH_BINARY_INV)`: the mean rounded to an integer, the image edge replicated,
/// foreground where `p ≤ mean − ⌊C⌋`.
///
/// Written here rather than taken from imageproc's `adaptive_threshold`, which
/// truncates the window at the image edge, floors the mean and runs about six times
/// slower (bounds-checked per-pixel access, one integral image per call); this one
/// streams each window's box sums down the edge-replicated image ([`BoxRows`]).
pub fn thresholds_inv(gray: &GrayImage, windows: &[u32], constant: f64) -> Vec<GrayImage> {
    let (w, h) = (gray.width() as usize, gray.height() as usize);
    let idelta = constant.floor() as i32;
    windows
        .par_iter()
        .map(|&win| {
            let mut out = vec![0u8; w * h];
            if let Some(mut rows) = BoxRows::new(gray, win) {
                for row in out.chunks_exact_mut(w) {
                    rows.threshold_next(idelta, 255, row);
                }
            }
            GrayImage::from_raw(w as u32, h as u32, out).unwrap_or_else(|| GrayImage::new(w as u32, h as u32))
        })
        .collect()
}

/// The `win` × `win` box sums of a grey image with its edges replicated, one row
/// at a time from the top ([`BoxRows::threshold_next`]): per column, the sum of
/// the window's rows (updated by one row in, one row out per step), then along
/// the row a prefix sum of those column sums with the end columns replicated.
/// Streaming, so no integral image of the whole picture (66 MB at 16 MP, and its
/// page faults) is built; the sums are the same integers.
struct BoxRows<'a> {
    src: &'a [u8],
    w: usize,
    h: usize,
    /// The window's radius: `win / 2`.
    r: usize,
    /// The next row to threshold.
    y: usize,
    /// Per column, the sum over rows y − r … y + r (clamped to the image).
    cols: Vec<u32>,
    /// Prefix sums of `cols` with its ends replicated `r` times (w + 2r + 1;
    /// wrapping: a window's sum is still exact modulo 2³²).
    prefix: Vec<u32>,
}

impl<'a> BoxRows<'a> {
    /// `None` for an empty image. `win` is odd.
    fn new(gray: &'a GrayImage, win: u32) -> Option<Self> {
        let (w, h) = (gray.width() as usize, gray.height() as usize);
        if w == 0 || h == 0 {
            return None;
        }
        let src = gray.as_raw();
        let r = (win / 2) as usize;
        // Rows −r … r of row 0's window: row 0 counted r + 1 times (the replicated
        // top edge), then rows 1 … r (each clamped to the last row).
        let mut cols: Vec<u32> = src[..w].iter().map(|&v| u32::from(v).wrapping_mul(r as u32 + 1)).collect();
        for dy in 1..=r {
            let sy = dy.min(h - 1);
            for (c, &v) in cols.iter_mut().zip(&src[sy * w..(sy + 1) * w]) {
                *c = c.wrapping_add(u32::from(v));
            }
        }
        Some(BoxRows { src, w, h, r, y: 0, cols, prefix: vec![0; w + 2 * r + 1] })
    }

    /// The next row of the inverted threshold into `out` (`w` long): `fg` where the
    /// pixel is at least `idelta` below its window's rounded mean, else 0.
    fn threshold_next(&mut self, idelta: i32, fg: u8, out: &mut [u8]) {
        let (w, h, r, y) = (self.w, self.h, self.r, self.y);
        debug_assert!(y < h);
        // Prefix sums along the row: r copies of the first column sum, the w
        // column sums, r copies of the last.
        let (first, last) = (self.cols[0], self.cols[w - 1]);
        let mut run = 0u32;
        let prefix = &mut self.prefix;
        let (head, rest) = prefix[1..].split_at_mut(r);
        for p in head {
            run = run.wrapping_add(first);
            *p = run;
        }
        let (mid, tail) = rest.split_at_mut(w);
        for (p, &c) in mid.iter_mut().zip(&self.cols) {
            run = run.wrapping_add(c);
            *p = run;
        }
        for p in tail {
            run = run.wrapping_add(last);
            *p = run;
        }
        let k = 2 * r + 1;
        let area = (k * k) as u32;
        let srow = &self.src[y * w..(y + 1) * w];
        let (lo, hi) = (&prefix[..w], &prefix[k..k + w]);
        // p ≤ round(sum / area) − δ  ⇔  (p + δ)·2·area ≤ 2·sum + area (the area
        // is odd, so the mean has no ties; no division per pixel). δ outside
        // [−256, 256] decides the same as its nearest end (0 ≤ p, mean ≤ 255), so
        // it is clamped there; then both sides fit in i32 (|lhs|, rhs ≤ 1,024 ×
        // area < 2³¹) for windows up to 1,447 px, and the loop is plain wrapping
        // arithmetic the compiler vectorises. Larger windows take i64.
        let delta = idelta.clamp(-256, 256);
        let out = &mut out[..w];
        if area <= 2_000_000 {
            let (two_area, area) = (2 * area as i32, area as i32);
            for (((o, &p), &a), &b) in out.iter_mut().zip(srow).zip(hi).zip(lo) {
                let sum = a.wrapping_sub(b) as i32;
                let lhs = (p as i32 + delta).wrapping_mul(two_area);
                *o = if lhs <= sum.wrapping_mul(2).wrapping_add(area) { fg } else { 0 };
            }
        } else {
            let (two_area, area) = (2 * area as i64, area as i64);
            for (((o, &p), &a), &b) in out.iter_mut().zip(srow).zip(hi).zip(lo) {
                let sum = a.wrapping_sub(b) as i64;
                *o = if (p as i64 + delta as i64) * two_area <= 2 * sum + area { fg } else { 0 };
            }
        }
        // Slide the column sums down a row: row y + r + 1 in, row y − r out (both
        // clamped to the image).
        if y + 1 < h {
            let (add, sub) = ((y + r + 1).min(h - 1), y.saturating_sub(r));
            let (add, sub) = (&self.src[add * w..(add + 1) * w], &self.src[sub * w..(sub + 1) * w]);
            for ((c, &a), &s) in self.cols.iter_mut().zip(add).zip(sub) {
                *c = c.wrapping_add(u32::from(a)).wrapping_sub(u32::from(s));
            }
        }
        self.y += 1;
    }
}

/// One inverted adaptive threshold (see [`thresholds_inv`]).
pub fn threshold_inv(gray: &GrayImage, win: u32, constant: f64) -> GrayImage {
    thresholds_inv(gray, &[win.max(3) | 1], constant).pop().unwrap_or_else(|| GrayImage::new(gray.width(), gray.height()))
}

/// Closed-curve Douglas–Peucker as OpenCV's `approxPolyDP(closed = true)` runs it:
/// the curve is split at two far-apart points (three farthest-point hops from the
/// first point), each half simplified with imageproc's Douglas–Peucker, and then
/// vertices that lie within ε/√2 of the line through their neighbours removed.
fn approx_closed(points: &[Point<i32>], eps: f64) -> Vec<Point<i32>> {
    let n = points.len();
    if n < 3 {
        return points.to_vec();
    }
    let d2 = |a: Point<i32>, b: Point<i32>| ((a.x - b.x) as f64).powi(2) + ((a.y - b.y) as f64).powi(2);
    let farthest = |from: usize| {
        let mut best = (0.0, from);
        for k in 1..n {
            let j = (from + k) % n;
            let d = d2(points[from], points[j]);
            if d > best.0 {
                best = (d, j);
            }
        }
        best
    };
    let mut a = 0;
    let mut far = farthest(a);
    for _ in 0..2 {
        a = far.1;
        far = farthest(a);
    }
    if far.0 <= eps * eps {
        return vec![points[a]];
    }
    let b = far.1;
    let half = |from: usize, to: usize| -> Vec<Point<i32>> {
        let len = (to + n - from) % n + 1;
        (0..len).map(|k| points[(from + k) % n]).collect()
    };
    let mut poly = approximate_polygon_dp(&half(a, b), eps, false);
    let second = approximate_polygon_dp(&half(b, a), eps, false);
    poly.pop();
    poly.extend_from_slice(&second[..second.len() - 1]);

    // Drop nearly collinear vertices.
    let mut i = 0;
    let mut checked = 0;
    while poly.len() > 3 && checked < poly.len() {
        let m = poly.len();
        let (s, pt, e) = (poly[(i + m - 1) % m], poly[i % m], poly[(i + 1) % m]);
        let (dx, dy) = ((e.x - s.x) as f64, (e.y - s.y) as f64);
        let cross = ((pt.x - s.x) as f64 * dy - (pt.y - s.y) as f64 * dx).abs();
        let between = (pt.x - s.x) as f64 * (e.x - pt.x) as f64 + (pt.y - s.y) as f64 * (e.y - pt.y) as f64;
        if cross * cross <= 0.5 * eps * eps * (dx * dx + dy * dy) && dx != 0.0 && dy != 0.0 && between >= 0.0 {
            poly.remove(i % m);
            checked = 0;
        } else {
            i += 1;
            checked += 1;
        }
    }
    poly
}

/// Whether a closed polygon turns the same way at every vertex (no straight angles).
fn is_convex(p: &[Point<i32>]) -> bool {
    let n = p.len();
    let mut sign = 0i64;
    for i in 0..n {
        let (a, b, c) = (p[i], p[(i + 1) % n], p[(i + 2) % n]);
        let cross = (b.x - a.x) as i64 * (c.y - b.y) as i64 - (b.y - a.y) as i64 * (c.x - b.x) as i64;
        if cross == 0 {
            return false;
        }
        if sign == 0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return false;
        }
    }
    true
}

/// Make the corner order clockwise as seen in the image (y down).
fn reorder_clockwise(c: &mut [[f64; 2]; 4]) {
    let (dx1, dy1) = (c[1][0] - c[0][0], c[1][1] - c[0][1]);
    let (dx2, dy2) = (c[2][0] - c[0][0], c[2][1] - c[0][1]);
    if dx1 * dy2 - dy1 * dx2 < 0.0 {
        c.swap(1, 3);
    }
}

/// Perimeter in pixels of a quadrilateral (the sum of its four sides): the
/// detector's size of a candidate, and the size `observe::rendered` screens
/// frames with before rendering them.
pub fn perimeter(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|i| ((c[i][0] - c[(i + 1) % 4][0]).powi(2) + (c[i][1] - c[(i + 1) % 4][1]).powi(2)).sqrt()).sum()
}

/// Root mean squared distance between corresponding corners, minimised over the
/// four cyclic shifts of `a`.
fn average_distance(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|s| (0..4).map(|c| (a[(c + s) % 4][0] - b[c][0]).powi(2) + (a[(c + s) % 4][1] - b[c][1]).powi(2)).sum::<f64>() / 4.0)
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// Whether `p` is inside or on the convex quadrilateral `q` (either orientation).
fn inside_or_on(q: &[[f64; 2]; 4], p: &[f64; 2]) -> bool {
    let (mut pos, mut neg) = (false, false);
    for i in 0..4 {
        let (a, b) = (q[i], q[(i + 1) % 4]);
        let cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
        pos |= cross > 0.0;
        neg |= cross < 0.0;
    }
    !(pos && neg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    fn pts(v: &[(i32, i32)]) -> Vec<Point<i32>> {
        v.iter().map(|&(x, y)| Point::new(x, y)).collect()
    }

    #[test]
    fn grey_equals_the_per_pixel_formula_for_every_colour() {
        // The formula `to_gray` used before its tables, on all 2²⁴ colours.
        let formula = |r: u8, g: u8, b: u8| (0.299 * r as f32 + 0.587 * g as f32 + 0.114 * b as f32).round().clamp(0.0, 255.0) as u8;
        let mut differ = 0u32;
        for r in 0..=255u8 {
            for g in 0..=255u8 {
                for b in 0..=255u8 {
                    differ += u32::from(gray_px(r, g, b) != formula(r, g, b));
                }
            }
        }
        assert_eq!(differ, 0);
        // Non-decreasing in each channel, on every colour.
        let mut falls = 0u32;
        for r in 0..=255u8 {
            for g in 0..=255u8 {
                for b in 0..=255u8 {
                    let v = gray_px(r, g, b);
                    falls += u32::from(r < 255 && gray_px(r + 1, g, b) < v)
                        + u32::from(g < 255 && gray_px(r, g + 1, b) < v)
                        + u32::from(b < 255 && gray_px(r, g, b + 1) < v);
                }
            }
        }
        assert_eq!(falls, 0);
        // Sizes around the 16-pixel blocks and past one 64 K band, so the remainders are checked too.
        for (w, h) in [(3, 2), (16, 1), (17, 3), (33, 5), (300, 250)] {
            let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 90 + y) as u8, (y * 200 + x * 7) as u8, (37 * x) as u8]));
            let g = to_gray(&img);
            assert_eq!(g.dimensions(), (w, h));
            assert!(img.enumerate_pixels().all(|(x, y, p)| g.get_pixel(x, y).0[0] == formula(p[0], p[1], p[2])));
            // A rectangle's grey is the copied crop's grey: inside, at the far
            // corner, one pixel, and the whole frame.
            for (x0, y0, rw, rh) in [(1, 0, w - 1, h), (w / 2, h / 2, w - w / 2, h - h / 2), (w - 1, h - 1, 1, 1), (0, 0, w, h)] {
                let crop = image::imageops::crop_imm(&img, x0, y0, rw, rh).to_image();
                assert_eq!(to_gray_rect(&img, x0, y0, rw, rh), to_gray(&crop), "{w}×{h} rect ({x0}, {y0}) {rw}×{rh}");
            }
        }
    }

    #[test]
    fn defaults_are_opencvs() {
        let p = DetectorParams::default();
        assert_eq!(p.windows(), vec![3, 13, 23]);
        assert_eq!(p.adaptive_thresh_constant, 7.0);
        assert_eq!((p.min_marker_perimeter_rate, p.max_marker_perimeter_rate), (0.03, 4.0));
        assert_eq!((p.polygonal_approx_accuracy_rate, p.min_corner_distance_rate), (0.03, 0.05));
        assert_eq!(p.min_distance_to_border, 3);
        assert_eq!((p.perspective_remove_pixel_per_cell, p.perspective_remove_ignored_margin_per_cell), (4, 0.13));
        assert_eq!((p.max_erroneous_bits_in_border_rate, p.min_otsu_std_dev, p.error_correction_rate), (0.35, 5.0, 0.6));
        assert_eq!(p.corner_refinement, CornerRefinement::None);
        let even = DetectorParams { adaptive_thresh_win_size_min: 4, adaptive_thresh_win_size_max: 14, ..DetectorParams::default() };
        assert_eq!(even.windows(), vec![5, 15], "even windows are made odd");
    }

    #[test]
    fn threshold_marks_pixels_at_least_c_darker_than_their_mean() {
        let mut img = GrayImage::from_pixel(9, 9, Luma([100]));
        // Mean of its 3×3 window: (8·100 + 80) / 9 → 97; 80 ≤ 97 − 7.
        img.put_pixel(2, 2, Luma([80]));
        // 95 is only 5 below its window's mean: background.
        img.put_pixel(6, 2, Luma([95]));
        let t = threshold_inv(&img, 3, 7.0);
        assert_eq!(t.get_pixel(2, 2)[0], 255);
        assert_eq!(t.get_pixel(6, 2)[0], 0);
        assert_eq!(t.get_pixel(6, 6)[0], 0, "uniform area is background");
    }

    #[test]
    fn threshold_matches_a_brute_force_replicated_border_mean() {
        let img = GrayImage::from_fn(37, 29, |x, y| Luma([((x * 37 + y * 91 + x * y * 7) % 251) as u8]));
        let outs = thresholds_inv(&img, &[3, 13, 23], 7.0);
        for (k, &win) in [3u32, 13, 23].iter().enumerate() {
            let r = (win / 2) as i64;
            for y in 0..29i64 {
                for x in 0..37i64 {
                    let mut sum = 0i64;
                    for dy in -r..=r {
                        for dx in -r..=r {
                            sum += img.get_pixel((x + dx).clamp(0, 36) as u32, (y + dy).clamp(0, 28) as u32)[0] as i64;
                        }
                    }
                    let mean = (sum as f64 / (win * win) as f64).round() as i64;
                    let fg = (img.get_pixel(x as u32, y as u32)[0] as i64) <= mean - 7;
                    assert_eq!(outs[k].get_pixel(x as u32, y as u32)[0] == 255, fg, "win {win} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn threshold_matches_brute_force_for_extreme_constants_and_a_huge_window() {
        // Constants beyond ±256 (clamped inside) and a window over 1,447 px (the
        // i64 path), against the replicated-border mean computed per source pixel:
        // pixel (j, i) counts as often as the window's rows and columns clamp to it.
        let (w, h) = (23usize, 17usize);
        let img = GrayImage::from_fn(w as u32, h as u32, |x, y| Luma([((x * 53 + y * 29 + x * y * 11) % 256) as u8]));
        for (win, constant) in [(3u32, 300.0), (13, -300.0), (23, 255.0), (23, -255.0), (1501, 7.0), (1501, -1.0)] {
            let out = threshold_inv(&img, win, constant);
            let r = (win / 2) as i64;
            let count = |c: i64, j: usize, n: usize| (-r..=r).filter(|&d| (c + d).clamp(0, n as i64 - 1) as usize == j).count() as i64;
            for y in 0..h {
                for x in 0..w {
                    let mut sum = 0i64;
                    for i in 0..h {
                        let cy = count(y as i64, i, h);
                        for j in 0..w {
                            sum += cy * count(x as i64, j, w) * img.get_pixel(j as u32, i as u32)[0] as i64;
                        }
                    }
                    let mean = (sum as f64 / (win as f64 * win as f64)).round() as i64;
                    let fg = (img.get_pixel(x as u32, y as u32)[0] as i64) <= mean - constant.floor() as i64;
                    assert_eq!(out.get_pixel(x as u32, y as u32)[0] == 255, fg, "win {win}, C {constant} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn threshold_of_thin_and_tiny_images_matches_the_replicated_border_mean() {
        // One-row, one-column and tiny images, where a window's rows and columns
        // are mostly replicated edge pixels (the streamed sums' start and end).
        for (w, h) in [(1u32, 1u32), (1, 9), (9, 1), (2, 2), (5, 3), (3, 40), (40, 2)] {
            let img = GrayImage::from_fn(w, h, |x, y| Luma([((x * 71 + y * 43 + x * y * 13) % 256) as u8]));
            for win in [3u32, 5, 13, 23] {
                let out = threshold_inv(&img, win, 5.0);
                let r = (win / 2) as i64;
                for y in 0..h as i64 {
                    for x in 0..w as i64 {
                        let mut sum = 0i64;
                        for dy in -r..=r {
                            for dx in -r..=r {
                                let (sx, sy) = ((x + dx).clamp(0, w as i64 - 1), (y + dy).clamp(0, h as i64 - 1));
                                sum += img.get_pixel(sx as u32, sy as u32)[0] as i64;
                            }
                        }
                        let mean = (sum as f64 / (win * win) as f64).round() as i64;
                        let fg = (img.get_pixel(x as u32, y as u32)[0] as i64) <= mean - 5;
                        assert_eq!(out.get_pixel(x as u32, y as u32)[0] == 255, fg, "{w}×{h} win {win} at ({x}, {y})");
                    }
                }
            }
        }
    }

    #[test]
    fn closed_approximation_of_a_square_outline_has_its_four_corners() {
        let mut v = Vec::new();
        for x in 0..20 {
            v.push((x, 0));
        }
        for y in 1..20 {
            v.push((19, y));
        }
        for x in (0..19).rev() {
            v.push((x, 19));
        }
        for y in (1..19).rev() {
            v.push((0, y));
        }
        // Start the contour mid-side: the corners must still come out.
        v.rotate_left(7);
        let p = pts(&v);
        let a = approx_closed(&p, p.len() as f64 * 0.03);
        assert_eq!(a.len(), 4, "{a:?}");
        let mut got: Vec<(i32, i32)> = a.iter().map(|q| (q.x, q.y)).collect();
        got.sort_unstable();
        assert_eq!(got, vec![(0, 0), (0, 19), (19, 0), (19, 19)]);
        assert!(is_convex(&a));
        assert!(!is_convex(&pts(&[(0, 0), (10, 0), (5, 2), (5, 10)])));
    }

    #[test]
    fn corner_order_and_distances() {
        let mut c = [[0.0, 0.0], [0.0, 10.0], [10.0, 10.0], [10.0, 0.0]];
        reorder_clockwise(&mut c);
        assert_eq!(c, [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]);
        let shifted = [c[2], c[3], c[0], c[1]];
        assert!(average_distance(&c, &shifted) < 1e-12, "cyclic shifts are the same square");
        assert!((perimeter(&c) - 40.0).abs() < 1e-12);
        assert!(inside_or_on(&c, &[5.0, 5.0]) && inside_or_on(&c, &[10.0, 3.0]) && !inside_or_on(&c, &[11.0, 5.0]));
    }

    /// Quadrilaterals of 12–60 px anywhere in a 640 × 480 image, convex, clockwise.
    fn random_quads(n: usize) -> Vec<[[f64; 2]; 4]> {
        let mut rng = crate::rng::SeedTree::new(17).stream("quads");
        let mut u = |lo: f64, hi: f64| crate::rng::uniform(&mut rng, lo, hi);
        (0..n)
            .map(|_| {
                let (cx, cy, side, turn) = (u(60.0, 580.0), u(60.0, 420.0), u(12.0, 60.0), u(0.0, std::f64::consts::TAU));
                let mut q = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]].map(|[a, b]| {
                    let (x, y) = (a * side + u(-0.1, 0.1) * side, b * side + u(-0.1, 0.1) * side);
                    [(cx + x * turn.cos() - y * turn.sin()).round(), (cy + x * turn.sin() + y * turn.cos()).round()]
                });
                reorder_clockwise(&mut q);
                q
            })
            .collect()
    }

    #[test]
    fn square_to_quad_sends_the_unit_square_to_the_quadrilateral() {
        for q in random_quads(500) {
            let h = square_to_quad(&q).expect("a convex quadrilateral");
            for (k, (s, t)) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].into_iter().enumerate() {
                let w = h[6] * s + h[7] * t + h[8];
                let (x, y) = ((h[0] * s + h[1] * t + h[2]) / w, (h[3] * s + h[4] * t + h[5]) / w);
                assert!((x - q[k][0]).abs() < 1e-9 && (y - q[k][1]).abs() < 1e-9, "{q:?} corner {k}: ({x}, {y})");
            }
        }
        assert!(square_to_quad(&[[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [5.0, 0.0]]).is_none(), "collinear corners");
        assert!(square_to_quad(&[[0.0, 0.0], [f64::NAN, 0.0], [1.0, 1.0], [0.0, 1.0]]).is_none(), "NaN corner");
    }

    #[test]
    fn marker_image_corners_sample_the_candidates_corner_pixels() {
        // The first quadrilateral is a real candidate (a ~3 px per cell marker in
        // m_contrib_calib_img_00.jpg) whose corners imageproc's
        // Projection::from_control_points mapped up to 9 px away: id 4 was lost there
        // and found when the photo was shifted by one pixel.
        let mut quads = vec![[[464.0, 141.0], [488.0, 149.0], [481.0, 168.0], [457.0, 159.0]]];
        quads.extend(random_quads(300));
        for q in quads {
            let mut img = GrayImage::new(640, 480);
            for c in &q {
                img.put_pixel(c[0] as u32, c[1] as u32, Luma([255]));
            }
            let warped = warp_marker(&img, &q, 32).expect("a convex quadrilateral");
            for (k, (u, v)) in [(0, 0), (31, 0), (31, 31), (0, 31)].into_iter().enumerate() {
                assert_eq!(warped.get_pixel(u, v)[0], 255, "{q:?}: corner {k} not sampled at ({u}, {v})");
            }
        }
        // Outside the image: black, as OpenCV's constant border.
        let white = GrayImage::from_pixel(20, 20, Luma([255]));
        let w = warp_marker(&white, &[[-40.0, -40.0], [-8.0, -40.0], [-8.0, -8.0], [-40.0, -8.0]], 32).expect("a square");
        assert!(w.pixels().all(|p| p[0] == 0));
        assert!(warp_marker(&white, &[[0.0, 0.0], [5.0, 5.0], [10.0, 10.0], [15.0, 15.0]], 32).is_none());
    }

    #[test]
    fn blank_and_tiny_images_give_nothing() {
        let d = Detector::default();
        assert!(d.detect(&GrayImage::from_pixel(64, 48, Luma([128]))).is_empty());
        assert!(d.detect(&GrayImage::new(4, 4)).is_empty());
    }
}
