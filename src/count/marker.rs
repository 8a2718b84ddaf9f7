//! Step (a) fast: the rack's marker found on a reduced copy of the frame, its
//! corners then refined at full resolution.
//!
//! The marker is 0.20 m wide, a few hundred pixels in a 12 MP counting frame, so
//! the detector does not need every pixel to find it: [`find_marker`] averages
//! the frame's grey (BT.601, as `aruco::to_gray`) over `f × f` blocks
//! ([`reduction`]: the reduced copy keeps its larger side at about 1000 px),
//! runs `observe::aruco`'s detector on that, scales the corners back (block
//! centres) and refines them with `aruco::refine::refine_corners` on the full-
//! resolution grey of a crop around the marker — the same refinement, on the same
//! pixels, as a full-resolution detection would run. Whenever the reduced copy
//! does not show the marker, or the refinement gives up, it detects on the full
//! frame instead (exactly what the counter did before), so a marker that the
//! full-resolution detector finds is never lost here.
//!
//! Must not: change the detector (`observe::aruco`, only its public API), see
//! ground truth, or read files.

use image::{GrayImage, RgbImage};
use rayon::prelude::*;

use crate::observe::aruco::{refine::refine_corners, to_gray, to_gray_rect, Detector, DetectorParams};

/// Frames whose larger side is below this are searched at full resolution.
pub const REDUCED_SIDE_PX: u32 = 1000;

/// The block size of the reduced copy for a `w × h` frame: ⌊max(w, h) / 1000⌋,
/// at most 8 (1 = no reduction).
pub fn reduction(w: u32, h: u32) -> u32 {
    (w.max(h) / REDUCED_SIDE_PX).clamp(1, 8)
}

/// The frame's grey averaged over `f × f` blocks (the last partial row and
/// column of blocks dropped), rounded to the nearest integer.
pub fn reduced_gray(frame: &RgbImage, f: u32) -> GrayImage {
    let f = f.max(1);
    let (w, h) = frame.dimensions();
    let (rw, rh) = (w / f, h / f);
    let raw = frame.as_raw();
    let stride = w as usize * 3;
    let n = u64::from(f) * u64::from(f);
    let mut out = vec![0u8; rw as usize * rh as usize];
    if rw == 0 || rh == 0 {
        return GrayImage::new(rw, rh);
    }
    out.par_chunks_mut(rw as usize).enumerate().for_each(|(ry, row)| {
        // Per full-resolution column and channel: the bytes summed over the
        // block's rows (plain widening adds over the interleaved row, which
        // vectorise: in u16 over up to 257 rows at a time, at most 257 · 255 =
        // 65 535, then into u32, at most f · 255, below 2³² for any frame that
        // fits in memory: f ≤ height and f ≤ width), then per block
        // 299 ΣR + 587 ΣG + 114 ΣB — the same integer as summing each pixel's
        // 299 R + 587 G + 114 B, since integer sums in any order are the same sums.
        let bytes = rw as usize * f as usize * 3;
        let (mut colsum, mut part) = (vec![0u32; bytes], vec![0u16; bytes]);
        let (first, end) = (ry * f as usize, (ry + 1) * f as usize);
        for group in (first..end).step_by(257) {
            part.fill(0);
            for y in group..(group + 257).min(end) {
                for (a, &v) in part.iter_mut().zip(&raw[y * stride..y * stride + bytes]) {
                    *a = a.wrapping_add(u16::from(v));
                }
            }
            for (c, &p) in colsum.iter_mut().zip(&part) {
                *c = c.wrapping_add(u32::from(p));
            }
        }
        for (o, block) in row.iter_mut().zip(colsum.chunks_exact(3 * f as usize)) {
            let [mut r, mut g, mut b] = [0u64; 3];
            for px in block.chunks_exact(3) {
                r += u64::from(px[0]);
                g += u64::from(px[1]);
                b += u64::from(px[2]);
            }
            let a = 299 * r + 587 * g + 114 * b;
            *o = ((a + n * 500) / (n * 1000)).min(255) as u8;
        }
    });
    GrayImage::from_raw(rw, rh, out).unwrap_or_else(|| GrayImage::new(rw, rh))
}

/// The corners (clockwise from the marker's top-left, full-resolution pixels) of
/// marker `marker_id` in `frame`, or `None` when the detector does not find it.
pub fn find_marker(frame: &RgbImage, marker_id: usize) -> Option<[[f64; 2]; 4]> {
    let params = DetectorParams::refined();
    let (w, h) = frame.dimensions();
    let f = reduction(w, h);
    if f > 1 {
        if let Some(c) = find_reduced(frame, marker_id, f, &params) {
            return Some(c);
        }
    }
    // Full resolution, as before: the same detector with the same refinement.
    let dets = Detector::new(params).detect(&to_gray(frame));
    dets.into_iter().find(|d| d.id == marker_id).map(|d| d.corners)
}

/// Detection on the `f`-reduced copy, refinement at full resolution; `None` if
/// either fails.
fn find_reduced(frame: &RgbImage, marker_id: usize, f: u32, params: &DetectorParams) -> Option<[[f64; 2]; 4]> {
    let small = reduced_gray(frame, f);
    // The refinement runs below, on the full-resolution pixels.
    let det = Detector::new(DetectorParams { corner_refinement: crate::observe::aruco::CornerRefinement::None, ..params.clone() });
    let cells = (det.dictionary().marker_size + 2 * params.marker_border_bits) as f64;
    let found = det.detect(&small).into_iter().find(|d| d.id == marker_id)?;
    // Block (i, j) covers full-resolution pixels f·i … f·i + f − 1: its centre is
    // f·i + (f − 1) / 2 (pixel centres at integers, OpenCV's convention).
    let (ff, half) = (f64::from(f), (f64::from(f) - 1.0) / 2.0);
    let coarse = found.corners.map(|p| [p[0] * ff + half, p[1] * ff + half]);
    // A crop around the marker with room for the refinement's edge profiles
    // (0.7 cell beyond the edge) and the reduced corners' error (< f px).
    let side = crate::observe::aruco::perimeter(&coarse) / 4.0;
    let pad = side / cells * 2.0 + 2.0 * ff + 4.0;
    let (w, h) = frame.dimensions();
    let lo = |v: f64| (v - pad).floor().clamp(0.0, f64::from(w.max(h))) as u32;
    let x0 = lo(coarse.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min)).min(w);
    let y0 = lo(coarse.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min)).min(h);
    let x1 = (coarse.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max) + pad).ceil().clamp(0.0, f64::from(w)) as u32;
    let y1 = (coarse.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max) + pad).ceil().clamp(0.0, f64::from(h)) as u32;
    if x1 <= x0 + 1 || y1 <= y0 + 1 {
        return None;
    }
    let crop = to_gray_rect(frame, x0, y0, x1 - x0, y1 - y0);
    let (ox, oy) = (f64::from(x0), f64::from(y0));
    let local = coarse.map(|p| [p[0] - ox, p[1] - oy]);
    let refined = refine_corners(&crop, &local, cells)?;
    Some(refined.map(|p| [p[0] + ox, p[1] + oy]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reduced_grey_is_the_block_mean_of_bt601_grey() {
        // 7 × 5 frame, blocks of 3: a 2 × 1 reduced copy (partial blocks dropped).
        let frame = RgbImage::from_fn(7, 5, |x, y| image::Rgb([(x * 30) as u8, (y * 50) as u8, ((x + y) * 20) as u8]));
        let g = reduced_gray(&frame, 3);
        assert_eq!(g.dimensions(), (2, 1));
        for bx in 0..2u32 {
            let mut s = 0.0;
            for y in 0..3u32 {
                for x in bx * 3..bx * 3 + 3 {
                    let p = frame.get_pixel(x, y).0.map(f64::from);
                    s += 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
                }
            }
            assert_eq!(f64::from(g.get_pixel(bx, 0)[0]), (s / 9.0).round(), "block {bx}");
        }
        assert_eq!(reduction(4000, 3000), 4);
        assert_eq!(reduction(1600, 1200), 1);
        assert_eq!(reduction(999, 20000), 8);
    }

    #[test]
    fn the_reduced_grey_equals_the_per_pixel_integer_block_sums() {
        // Odd sizes (partial blocks, a row remainder past the 16-pixel blocks).
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 24) as u8
        };
        for (w, h, f) in [(203u32, 61u32, 4u32), (203, 61, 8), (37, 9, 2), (16, 16, 4), (620, 530, 260)] {
            let frame = RgbImage::from_fn(w, h, |_, _| image::Rgb([next(), next(), next()]));
            let g = reduced_gray(&frame, f);
            let n = u64::from(f * f);
            for (bx, by, v) in g.enumerate_pixels() {
                let mut a = 0u64;
                for y in by * f..by * f + f {
                    for x in bx * f..bx * f + f {
                        let p = frame.get_pixel(x, y).0.map(u64::from);
                        a += 299 * p[0] + 587 * p[1] + 114 * p[2];
                    }
                }
                assert_eq!(u64::from(v[0]), ((a + n * 500) / (n * 1000)).min(255), "{w}x{h} f={f} block ({bx}, {by})");
            }
        }
    }

    /// The default survey frame of rack 22 (4000 × 3000).
    fn survey_frame() -> RgbImage {
        use crate::count::settings::CountConfig;
        use crate::count::survey::{build_world, counting_camera, survey_pose};
        use crate::observe::render::{RenderOptions, Renderer};
        let wc = crate::sim::settings::WorldConfig::default();
        let world = build_world(2023, &wc).unwrap();
        let cfg = CountConfig::default();
        let camera = crate::sim::Camera::new(&counting_camera(&cfg));
        let renderer = Renderer::new(&world, &camera, RenderOptions::default());
        renderer.render_rgb(&survey_pose(&world, 22, &cfg, 0.0), &mut crate::rng::SeedTree::new(0).stream("count/unused")).0
    }

    fn full_res(frame: &RgbImage, id: usize) -> Option<[[f64; 2]; 4]> {
        Detector::new(DetectorParams::refined()).detect(&to_gray(frame)).into_iter().find(|d| d.id == id).map(|d| d.corners)
    }

    #[test]
    fn reduced_detection_refined_at_full_resolution_matches_a_full_resolution_detection() {
        let frame = survey_frame();
        let params = DetectorParams::refined();
        let fast = find_reduced(&frame, 22, reduction(frame.width(), frame.height()), &params).expect("found on the reduced copy");
        let full = full_res(&frame, 22).expect("found at full resolution");
        for (a, b) in fast.iter().zip(&full) {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            assert!(d < 0.05, "corner {a:?} vs full resolution {b:?}: {d} px");
        }
        assert_eq!(find_marker(&frame, 22), Some(fast));
        // Another rack's marker id is not in this frame.
        assert_eq!(find_marker(&frame, 3), None);
    }

    #[test]
    fn a_marker_too_small_for_the_reduced_copy_is_found_at_full_resolution() {
        // The survey frame shrunk six times (marker ≈ 45 px, 11 px in the
        // quarter-scale copy: too few pixels per cell there) on a 4000 × 3000 grey card.
        let small = image::imageops::resize(&survey_frame(), 666, 500, image::imageops::FilterType::Triangle);
        let mut frame = RgbImage::from_pixel(4000, 3000, image::Rgb([128, 128, 128]));
        image::imageops::replace(&mut frame, &small, 1700, 1200);
        assert_eq!(find_reduced(&frame, 22, reduction(4000, 3000), &DetectorParams::refined()), None);
        let full = full_res(&frame, 22).expect("the full-resolution detector finds it");
        assert_eq!(find_marker(&frame, 22), Some(full));
    }
}
