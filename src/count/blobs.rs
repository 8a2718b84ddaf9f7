//! The paper's blob counter, steps (b)–(h) of §2.4 (step (a), the marker, is the
//! caller's): (b) the rack mask, built to scale from the marker's homography (the
//! six compartments, inset to leave out the shelf boards and uprights); (c) the
//! colour frame AND the mask; (d) a grey image; (e) threshold; (f) blur; (g)
//! morphological closing; (h) invert and take the blobs (connected components
//! with an area filter), each assigned to the compartment its centroid falls in.
//!
//! One departure from the paper, measured: (d) is the pixel's chroma (max − min
//! of R, G, B), set to 0 on the shelving's own paint (its hues and saturation,
//! `CountParams::rack_paint_rgb`: the beams' tops and the uprights' inner sides
//! show inside an empty compartment), not its luma. In luma the grey back panel (≈ 160 × shade) lies
//! between the cardboard browns (≈ 140) and the light and yellow boxes (≈ 185–195),
//! so no single threshold separates boxes from the rack; in chroma the panel is
//! ≈ 2 and every box colour ≥ 33.
//!
//! Must not: see ground truth, or decode labels (that is `labels`).

use image::{GrayImage, Luma, Rgb, RgbImage};
use imageproc::contrast::{threshold, ThresholdType};
use imageproc::distance_transform::Norm;
use imageproc::drawing::{draw_hollow_rect_mut, draw_line_segment_mut, draw_polygon_mut};
use imageproc::point::Point;
use imageproc::rect::Rect;
use imageproc::region_labelling::{connected_components, Connectivity};

use super::{compartment_quad, CountParams, Homography, Panels, RackGeometry, SMALLEST_BOX_FRONT_M2};

/// What the blob counter found.
pub struct BlobResult {
    /// Blobs per compartment, bay-major (bay · levels + level).
    pub per_compartment: Vec<usize>,
    /// Each accepted blob's bounding box in the image: [x0, y0, x1, y1].
    pub blobs: Vec<[u32; 4]>,
    pub panels: Option<Panels>,
}

fn to_points(q: &[[f64; 2]; 4]) -> Vec<Point<i32>> {
    let mut v: Vec<Point<i32>> = q.iter().map(|p| Point::new(p[0].round() as i32, p[1].round() as i32)).collect();
    v.dedup();
    if v.len() > 1 && v.first() == v.last() {
        v.pop();
    }
    v
}

/// Steps (b)–(h) on `frame`, given the marker's corners and homography.
pub fn count_blobs(frame: &RgbImage, marker: &[[f64; 2]; 4], geom: &RackGeometry, h: &Homography, p: &CountParams, keep_panels: bool) -> BlobResult {
    let (w, hgt) = frame.dimensions();
    let n_comp = geom.bays * geom.levels;
    // (b) the rack mask: the compartments' interiors.
    let mut mask = GrayImage::new(w, hgt);
    for bay in 0..geom.bays {
        for level in 0..geom.levels {
            if let Some(q) = compartment_quad(geom, h, bay, level, p.inset_bottom_m, p.inset_side_m) {
                let pts = to_points(&q);
                if pts.len() >= 3 {
                    draw_polygon_mut(&mut mask, &pts, Luma([255]));
                }
            }
        }
    }
    // (c) AND, (d) chroma.
    let paint: Vec<(f64, f64)> = p.rack_paint_rgb.iter().map(|c| super::hue_sat(*c)).collect();
    let is_paint = |rgb: [u8; 3]| {
        let (h, s) = super::hue_sat(rgb);
        paint.iter().any(|&(ph, ps)| {
            let dh = (h - ph).abs();
            dh.min(360.0 - dh) <= 12.0 && s >= ps - 0.05
        })
    };
    let mut masked = RgbImage::new(w, hgt);
    let mut gray = GrayImage::new(w, hgt);
    for ((m, src), (dst, g)) in mask.pixels().zip(frame.pixels()).zip(masked.pixels_mut().zip(gray.pixels_mut())) {
        if m[0] > 0 {
            *dst = *src;
            let [r, gg, b] = src.0;
            // The rack's own paint is no box: chroma 0.
            g[0] = if is_paint(src.0) { 0 } else { r.max(gg).max(b) - r.min(gg).min(b) };
        }
    }
    // (e) threshold, (f) blur, (g) closing.
    let thr = threshold(&gray, p.chroma_threshold.saturating_sub(1), ThresholdType::Binary);
    let blurred = if p.blur_sigma_px > 0.0 { imageproc::filter::gaussian_blur_f32(&thr, p.blur_sigma_px) } else { thr.clone() };
    let centre = [geom.width_m / 2.0, geom.height_m / 2.0];
    let px_per_m2 = h.area_scale(centre).unwrap_or(0.0);
    let px_per_m = px_per_m2.sqrt();
    let k = (p.close_m * px_per_m).round().clamp(0.0, 255.0) as u8;
    let mut closed = threshold(&blurred, 127, ThresholdType::Binary);
    if k > 0 {
        closed = imageproc::morphology::close(&closed, Norm::LInf, k);
    }
    // Keep the closing inside the mask (it must not bridge across a shelf board).
    for (c, m) in closed.pixels_mut().zip(mask.pixels()) {
        if m[0] == 0 {
            c[0] = 0;
        }
    }
    // (h) blobs: connected components of the closed image (= the dark blobs of its inverse).
    let labels = connected_components(&closed, Connectivity::Four, Luma([0u8]));
    let mut stats: Vec<(u64, f64, f64, [u32; 4])> = Vec::new(); // area, sum x, sum y, bbox
    for (x, y, l) in labels.enumerate_pixels() {
        let l = l[0] as usize;
        if l == 0 {
            continue;
        }
        if stats.len() < l {
            stats.resize(l, (0, 0.0, 0.0, [u32::MAX, u32::MAX, 0, 0]));
        }
        let s = &mut stats[l - 1];
        s.0 += 1;
        s.1 += x as f64;
        s.2 += y as f64;
        s.3 = [s.3[0].min(x), s.3[1].min(y), s.3[2].max(x), s.3[3].max(y)];
    }
    let mut per_compartment = vec![0usize; n_comp];
    let mut blobs = Vec::new();
    for &(area, sx, sy, bbox) in &stats {
        if area == 0 {
            continue;
        }
        let c = [sx / area as f64, sy / area as f64];
        let Some(pc) = h.to_plane(c) else { continue };
        let scale = h.area_scale(pc).unwrap_or(px_per_m2);
        if (area as f64) < p.min_blob_frac * SMALLEST_BOX_FRONT_M2 * scale {
            continue;
        }
        let Some((bay, level)) = geom.compartment_at(pc) else { continue };
        per_compartment[bay * geom.levels + level] += 1;
        blobs.push(bbox);
    }
    let panels = keep_panels.then(|| {
        let mut a = frame.clone();
        let red = Rgb([255, 0, 0]);
        for k in 0..4 {
            let (s, e) = (marker[k], marker[(k + 1) % 4]);
            draw_line_segment_mut(&mut a, (s[0] as f32, s[1] as f32), (e[0] as f32, e[1] as f32), red);
        }
        let inv = GrayImage::from_fn(w, hgt, |x, y| Luma([255 - closed.get_pixel(x, y)[0]]));
        let mut hb = image::DynamicImage::ImageLuma8(inv).to_rgb8();
        for b in &blobs {
            let r = Rect::at(b[0] as i32, b[1] as i32).of_size((b[2] - b[0] + 1).max(1), (b[3] - b[1] + 1).max(1));
            draw_hollow_rect_mut(&mut hb, r, red);
        }
        Panels { a_marker: a, b_mask: mask, c_masked: masked, d_gray: gray, e_threshold: thr, f_blur: blurred, g_close: closed.clone(), h_blobs: hb }
    });
    BlobResult { per_compartment, blobs, panels }
}
