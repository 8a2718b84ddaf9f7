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
//! Where the work is done: each compartment in its own window of the frame (its
//! mask's bounding box, widened by the reach of the blur and the closing), the six
//! in parallel (rayon). Every step's value at a pixel depends only on the pixels
//! within that reach, the mask is drawn in frame coordinates (the same polygon
//! arithmetic), and the closing is kept inside the mask, so a window gives the
//! same blobs, bit for bit, as the whole frame would — provided no two
//! compartments' masks touch (else one blob could span two); when they do, and
//! for the Figure 6 panels, the whole frame is processed at once, as the paper's
//! steps read. A test checks both ways agree.
//!
//! Must not: see ground truth, or decode labels (that is `labels`).

use image::{GrayImage, Luma, Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_rect_mut, draw_line_segment_mut};
use imageproc::point::Point;
use imageproc::rect::Rect;
use rayon::prelude::*;

use super::filters::{self, Region, WindowMask};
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

/// A window `[x0, x1) × [y0, y1)` of the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Window {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

impl Window {
    fn width(&self) -> u32 {
        self.x1 - self.x0
    }
    fn height(&self) -> u32 {
        self.y1 - self.y0
    }
}

/// The intermediate images of one window (frame-sized for the Figure 6 panels).
struct Images {
    mask: GrayImage,
    masked: RgbImage,
    gray: GrayImage,
    thr: GrayImage,
    blurred: GrayImage,
    closed: GrayImage,
}

/// The settings every window shares.
struct Steps<'a> {
    frame: &'a RgbImage,
    /// Each compartment's mask polygon (frame pixels), by compartment index.
    quads: &'a [Option<Vec<Point<i32>>>],
    p: &'a CountParams,
    /// Hue and saturation of the rack's paint colours.
    paint: Vec<(f64, f64)>,
    /// Closing radius (px).
    k: u8,
}

impl Steps<'_> {
    /// How far (px, L∞) a pixel's closed value reaches back into the thresholded
    /// image: the closing's dilation and erosion (k each) and the blur kernel's
    /// radius (imageproc's: ⌈2σ⌉).
    fn reach(&self) -> u32 {
        let blur = if self.p.blur_sigma_px > 0.0 { (2.0 * self.p.blur_sigma_px).ceil() as u32 } else { 0 };
        2 * u32::from(self.k) + blur + 2
    }

    fn is_paint(&self, rgb: [u8; 3]) -> bool {
        let (h, s) = super::hue_sat(rgb);
        self.paint.iter().any(|&(ph, ps)| {
            let dh = (h - ph).abs();
            dh.min(360.0 - dh) <= 12.0 && s >= ps - 0.05
        })
    }

    /// Steps (b)–(h) in `win`. The mask holds compartment index + 1; with `only`,
    /// the closing is kept inside that compartment's mask alone and `None` is
    /// returned if two compartments' masks touch in the window (their blobs could
    /// then join). Without it, the whole mask (the paper's steps as written).
    fn run(&self, win: Window, only: Option<usize>, keep: bool) -> Option<(Vec<Region>, Option<Images>)> {
        let (w, h) = (win.width(), win.height());
        let full = self.frame.dimensions();
        let pixels = w as usize * h as usize;
        let window_image = || GrayImage::from_raw(w, h, filters::take(pixels)).expect("w × h pixels");
        let mut canvas = WindowMask { full, x0: win.x0, y0: win.y0, img: window_image() };
        for (i, q) in self.quads.iter().enumerate() {
            let Some(pts) = q else { continue };
            // The fill stays inside the polygon's bounding box: skip those that miss the window.
            let (lo_x, hi_x) = (pts.iter().map(|p| p.x).min().unwrap_or(0), pts.iter().map(|p| p.x).max().unwrap_or(-1));
            let (lo_y, hi_y) = (pts.iter().map(|p| p.y).min().unwrap_or(0), pts.iter().map(|p| p.y).max().unwrap_or(-1));
            if hi_x < win.x0 as i32 || lo_x >= win.x1 as i32 || hi_y < win.y0 as i32 || lo_y >= win.y1 as i32 {
                continue;
            }
            let id = if only.is_some() { (i + 1).min(255) as u8 } else { 255 };
            filters::fill_polygon(&mut canvas, pts, id);
        }
        let mask = canvas.img;
        let own = only.map(|i| (i + 1).min(255) as u8);
        if own.is_some() && masks_touch(&mask) {
            filters::give(mask.into_raw());
            return None;
        }
        // (c) AND, (d) chroma (0 on the rack's paint), (e) threshold.
        let t = self.p.chroma_threshold.saturating_sub(1);
        let raw = self.frame.as_raw();
        let stride = full.0 as usize * 3;
        let mut thr = window_image();
        let (mut masked, mut gray) = if keep { (RgbImage::new(w, h), GrayImage::new(w, h)) } else { (RgbImage::new(0, 0), GrayImage::new(0, 0)) };
        // Flat-shaded frames repeat colours: remember the last paint test.
        let mut last: Option<([u8; 3], bool)> = None;
        let mut paint_at = |rgb: [u8; 3]| match last {
            Some((c, v)) if c == rgb => v,
            _ => {
                let v = self.is_paint(rgb);
                last = Some((rgb, v));
                v
            }
        };
        let mut chroma = vec![0u8; w as usize];
        let mut triple = vec![0u8; 3 * w as usize];
        for y in 0..h {
            let src = &raw[(win.y0 + y) as usize * stride + win.x0 as usize * 3..][..w as usize * 3];
            let mrow = &mask.as_raw()[(y * w) as usize..][..w as usize];
            let trow = &mut thr.as_mut()[(y * w) as usize..][..w as usize];
            if !keep {
                // The chroma inside the mask (0 outside), branch-free; then the
                // paint test only where the chroma passes (e) — at or below the
                // threshold a pixel is 0 in (e) whatever the paint test says.
                // Max − min of every run of three bytes of the interleaved row
                // (contiguous, so it vectorises); a pixel's chroma is the run at 3x.
                if let (Some(a), Some(b), Some(c)) = (src.get(..src.len().saturating_sub(2)), src.get(1..), src.get(2..)) {
                    for (((o, &a), &b), &c) in triple.iter_mut().zip(a).zip(b).zip(c) {
                        *o = a.max(b).max(c) - a.min(b).min(c);
                    }
                }
                for ((c, &m), &v) in chroma.iter_mut().zip(mrow).zip(triple.iter().step_by(3)) {
                    *c = if m != 0 { v } else { 0 };
                }
                for ((tv, &c), px) in trow.iter_mut().zip(&chroma).zip(src.chunks_exact(3)) {
                    if c > t && !paint_at([px[0], px[1], px[2]]) {
                        *tv = 255;
                    }
                }
                continue;
            }
            for (x, ((m, px), tv)) in mrow.iter().zip(src.chunks_exact(3)).zip(trow.iter_mut()).enumerate() {
                if *m == 0 {
                    continue;
                }
                let rgb = [px[0], px[1], px[2]];
                let chroma = rgb[0].max(rgb[1]).max(rgb[2]) - rgb[0].min(rgb[1]).min(rgb[2]);
                let g = if paint_at(rgb) { 0 } else { chroma };
                if g > t {
                    *tv = 255;
                }
                masked.put_pixel(x as u32, y, Rgb(rgb));
                gray.put_pixel(x as u32, y, Luma([g]));
            }
        }
        // (f) blur, (g) closing, kept inside the mask (it must not bridge across a shelf board).
        // imageproc's gaussian_blur_f32 and close(LInf), bit for bit (`filters`).
        // (Without panels, every window-sized buffer comes from and goes back to
        // `filters::take`/`give`: no fresh pages per frame.)
        let blurred = if self.p.blur_sigma_px > 0.0 { filters::gaussian_blur(&thr, self.p.blur_sigma_px) } else { thr.clone() };
        // The panels keep the thresholded and blurred images; else the blur's
        // output is thresholded in place.
        let kept = if keep {
            Some((thr, blurred.clone()))
        } else {
            filters::give(thr.into_raw());
            None
        };
        let mut closed = blurred;
        // imageproc's `threshold(_, 127, Binary)`: 255 above 127, else 0.
        closed.iter_mut().for_each(|p| *p = if *p > 127 { 255 } else { 0 });
        if self.k > 0 {
            let done = filters::close_linf(&closed, self.k);
            filters::give(std::mem::replace(&mut closed, done).into_raw());
        }
        let (cl, mk) = (closed.as_mut(), mask.as_raw());
        match own {
            Some(id) => cl.iter_mut().zip(mk).for_each(|(c, &m)| *c &= if m == id { 0xff } else { 0 }),
            None => cl.iter_mut().zip(mk).for_each(|(c, &m)| *c &= if m != 0 { 0xff } else { 0 }),
        }
        // (h) blobs: connected components of the closed image (= the dark blobs of its inverse).
        // In frame coordinates.
        let comps: Vec<Region> = filters::regions(&closed).into_iter().map(|r| r.shifted(win.x0, win.y0)).collect();
        let images = match kept {
            Some((thr, blurred)) => Some(Images { mask, masked, gray, thr, blurred, closed }),
            None => {
                filters::give(mask.into_raw());
                filters::give(closed.into_raw());
                None
            }
        };
        Some((comps, images))
    }
}

/// Whether two different nonzero mask values are 4-neighbours anywhere.
fn masks_touch(mask: &GrayImage) -> bool {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let raw = mask.as_raw();
    // Two nonzero, different values (branch-free, so the row loops vectorise).
    let clash = |acc: u8, (&a, &b): (&u8, &u8)| acc | (u8::from(a != 0) & u8::from(b != 0) & u8::from(a != b));
    for y in 0..h {
        let row = &raw[y * w..(y + 1) * w];
        let mut any = row.iter().zip(&row[1.min(w)..]).fold(0, clash);
        if y + 1 < h {
            any |= row.iter().zip(&raw[(y + 1) * w..(y + 2) * w]).fold(0, clash);
        }
        if any != 0 {
            return true;
        }
    }
    false
}

/// Steps (b)–(h) on `frame`, given the marker's corners and homography.
/// `keep_panels` keeps the Figure 6 images (the whole frame is processed then).
pub fn count_blobs(frame: &RgbImage, marker: &[[f64; 2]; 4], geom: &RackGeometry, h: &Homography, p: &CountParams, keep_panels: bool) -> BlobResult {
    count_blobs_with(frame, marker, geom, h, p, keep_panels, !keep_panels)
}

/// [`count_blobs`] with the choice of windows made by the caller: `windowed`
/// processes each compartment in its own window (in parallel), else the whole frame.
fn count_blobs_with(
    frame: &RgbImage,
    marker: &[[f64; 2]; 4],
    geom: &RackGeometry,
    h: &Homography,
    p: &CountParams,
    keep_panels: bool,
    windowed: bool,
) -> BlobResult {
    let (w, hgt) = frame.dimensions();
    let n_comp = geom.bays * geom.levels;
    // (b) the rack mask: the compartments' interiors.
    let quads: Vec<Option<Vec<Point<i32>>>> = (0..geom.bays)
        .flat_map(|bay| (0..geom.levels).map(move |level| (bay, level)))
        .map(|(bay, level)| compartment_quad(geom, h, bay, level, p.inset_bottom_m, p.inset_side_m).map(|q| to_points(&q)).filter(|pts| pts.len() >= 3))
        .collect();
    let centre = [geom.width_m / 2.0, geom.height_m / 2.0];
    let px_per_m2 = h.area_scale(centre).unwrap_or(0.0);
    let px_per_m = px_per_m2.sqrt();
    let k = (p.close_m * px_per_m).round().clamp(0.0, 255.0) as u8;
    let steps = Steps { frame, quads: &quads, p, paint: p.rack_paint_rgb.iter().map(|c| super::hue_sat(*c)).collect(), k };
    let whole = Window { x0: 0, y0: 0, x1: w, y1: hgt };
    let windowed_run = || -> Option<Vec<Region>> {
        let reach = steps.reach() as i64;
        let wins: Vec<(usize, Window)> = quads
            .iter()
            .enumerate()
            .filter_map(|(i, q)| {
                let pts = q.as_ref()?;
                let lo_x = (i64::from(pts.iter().map(|p| p.x).min()?) - reach).clamp(0, i64::from(w)) as u32;
                let hi_x = (i64::from(pts.iter().map(|p| p.x).max()?) + 1 + reach).clamp(0, i64::from(w)) as u32;
                let lo_y = (i64::from(pts.iter().map(|p| p.y).min()?) - reach).clamp(0, i64::from(hgt)) as u32;
                let hi_y = (i64::from(pts.iter().map(|p| p.y).max()?) + 1 + reach).clamp(0, i64::from(hgt)) as u32;
                (hi_x > lo_x && hi_y > lo_y).then_some((i, Window { x0: lo_x, y0: lo_y, x1: hi_x, y1: hi_y }))
            })
            .collect();
        let parts: Vec<Option<Vec<Region>>> = wins.par_iter().map(|&(i, win)| steps.run(win, Some(i), false).map(|(c, _)| c)).collect();
        let mut all: Vec<Region> = parts.into_iter().collect::<Option<Vec<_>>>()?.into_iter().flatten().collect();
        // The whole frame's numbering: raster order of each component's first pixel.
        all.sort_by_key(|c| c.first);
        Some(all)
    };
    let (comps, images) = match windowed.then(windowed_run).flatten() {
        Some(c) => (c, None),
        None => steps.run(whole, None, keep_panels).unwrap_or_default(),
    };
    let mut per_compartment = vec![0usize; n_comp];
    let mut blobs = Vec::new();
    for c in &comps {
        if c.area == 0 {
            continue;
        }
        // The sums are exact integers, and exact as f64 below 2⁵³.
        let centroid = [c.sum_x as f64 / c.area as f64, c.sum_y as f64 / c.area as f64];
        let Some(pc) = h.to_plane(centroid) else { continue };
        let scale = h.area_scale(pc).unwrap_or(px_per_m2);
        if (c.area as f64) < p.min_blob_frac * SMALLEST_BOX_FRONT_M2 * scale {
            continue;
        }
        let Some((bay, level)) = geom.compartment_at(pc) else { continue };
        per_compartment[bay * geom.levels + level] += 1;
        blobs.push(c.bbox);
    }
    let panels = images.filter(|_| keep_panels).map(|im| {
        let mut a = frame.clone();
        let red = Rgb([255, 0, 0]);
        for k in 0..4 {
            let (s, e) = (marker[k], marker[(k + 1) % 4]);
            draw_line_segment_mut(&mut a, (s[0] as f32, s[1] as f32), (e[0] as f32, e[1] as f32), red);
        }
        let inv = GrayImage::from_fn(w, hgt, |x, y| Luma([255 - im.closed.get_pixel(x, y)[0]]));
        let mut hb = image::DynamicImage::ImageLuma8(inv).to_rgb8();
        for b in &blobs {
            let r = Rect::at(b[0] as i32, b[1] as i32).of_size((b[2] - b[0] + 1).max(1), (b[3] - b[1] + 1).max(1));
            draw_hollow_rect_mut(&mut hb, r, red);
        }
        Panels { a_marker: a, b_mask: im.mask, c_masked: im.masked, d_gray: im.gray, e_threshold: im.thr, f_blur: im.blurred, g_close: im.closed, h_blobs: hb }
    });
    BlobResult { per_compartment, blobs, panels }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::count::settings::CountConfig;
    use crate::count::survey::{build_world, counting_camera, survey_pose};
    use crate::observe::render::{RenderOptions, Renderer};
    use crate::rng::SeedTree;
    use crate::sim::settings::WorldConfig;

    /// Rack `rack`'s survey frame with `cfg`'s camera, its geometry and homography.
    fn frame(rack: usize, cfg: &CountConfig) -> (RgbImage, RackGeometry, [[f64; 2]; 4], Homography) {
        let wc = WorldConfig::default();
        let world = build_world(2023, &wc).unwrap();
        let camera = crate::sim::Camera::new(&counting_camera(cfg));
        let renderer = Renderer::new(&world, &camera, RenderOptions::default());
        let geom = RackGeometry::from_world(&wc);
        // The survey's first sideways shift that shows the marker.
        let (img, corners) = crate::count::survey::SHIFTS_M
            .iter()
            .find_map(|&s| {
                let img = renderer.render_rgb(&survey_pose(&world, rack, cfg, s), &mut SeedTree::new(0).stream("count/unused")).0;
                crate::count::marker::find_marker(&img, rack).map(|c| (img, c))
            })
            .expect("marker in view");
        let h = Homography::from_points(&geom.marker_plane_corners(), &corners).unwrap();
        (img, geom, corners, h)
    }

    fn same(a: &BlobResult, b: &BlobResult) {
        assert_eq!(a.per_compartment, b.per_compartment);
        assert_eq!(a.blobs, b.blobs, "the same blobs, in the same order");
    }

    #[test]
    fn compartment_windows_give_the_whole_frames_blobs() {
        let p = CountParams::default();
        // The default survey frame, and a narrow lens from close up whose left bay
        // leaves the frame (windows clipped at the frame's edge).
        let narrow = CountConfig {
            standoff_m: 1.2,
            height_m: 1.5,
            camera: crate::count::settings::CountCamera { resolution_px: [1600, 1200], hfov_deg: 60.0 },
            ..CountConfig::default()
        };
        for (rack, cfg) in [(22, CountConfig::default()), (22, narrow)] {
            let (img, geom, corners, h) = frame(rack, &cfg);
            let whole = count_blobs_with(&img, &corners, &geom, &h, &p, false, false);
            let windowed = count_blobs_with(&img, &corners, &geom, &h, &p, false, true);
            assert!(whole.per_compartment.iter().sum::<usize>() >= 3, "{:?}", whole.per_compartment);
            same(&whole, &windowed);
            // The panels' run is the whole frame's, and counts the same.
            let panels = count_blobs(&img, &corners, &geom, &h, &p, true);
            same(&whole, &panels);
            assert_eq!(panels.panels.as_ref().map(|p| p.b_mask.dimensions()), Some(img.dimensions()));
        }
    }

    #[test]
    fn touching_compartment_masks_fall_back_to_the_whole_frame() {
        // No insets: neighbouring compartments' masks share their edges, so a
        // window could cut a blob the whole frame keeps in one piece.
        let p = CountParams { inset_bottom_m: 0.0, inset_side_m: 0.0, ..CountParams::default() };
        let cfg = CountConfig { camera: crate::count::settings::CountCamera { resolution_px: [1600, 1200], hfov_deg: 90.0 }, ..CountConfig::default() };
        let (img, geom, corners, h) = frame(22, &cfg);
        let quads: Vec<Option<Vec<Point<i32>>>> = (0..geom.bays)
            .flat_map(|bay| (0..geom.levels).map(move |level| (bay, level)))
            .map(|(bay, level)| compartment_quad(&geom, &h, bay, level, 0.0, 0.0).map(|q| to_points(&q)))
            .collect();
        let steps = Steps { frame: &img, quads: &quads, p: &p, paint: Vec::new(), k: 3 };
        let (w, hgt) = img.dimensions();
        assert!(steps.run(Window { x0: 0, y0: 0, x1: w, y1: hgt }, Some(0), false).is_none(), "the masks touch");
        same(&count_blobs_with(&img, &corners, &geom, &h, &p, false, false), &count_blobs(&img, &corners, &geom, &h, &p, false));
    }
}
