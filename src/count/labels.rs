//! The label counter: one decoded label = one box. Decodes the Data Matrix labels
//! on the rack face (its bounding box from the marker's homography) with
//! `observe::barcode` (rxing's multi-code reader), keeps those whose centre lies
//! on the rack face, and assigns each to the compartment its centre falls in
//! (through the same homography).
//!
//! Where rxing looks: not the whole face (a few megapixels, most of them box
//! sides and shelving), but windows around the places a label can be. A printed
//! label is ink next to paper: black modules on white, the strongest contrast in
//! the scene. The face is cut into [`BLOCK_PX`]-pixel blocks, a block whose
//! darkest and brightest grey pixels differ by at least [`BLOCK_CONTRAST`] is a
//! candidate (from a colour frame without converting the face to grey: a block's
//! channel ranges bound its grey range, and only blocks the bound lets through
//! have their greys taken; in the renderer's frames a label's paper and ink differ by more
//! than 100 even at the least light; other strong edges pass too and only cost a
//! decode; a low-contrast photograph could fall below it), touching candidates are
//! grouped, and each group's box is widened on every side (rxing wants the quiet
//! zone and some surround) by 1.5 label heights ([`WIDENINGS`]); the windows
//! (overlapping ones too: merged, stacked labels grow into windows of megapixels)
//! are converted to grey and decoded in parallel (rayon). A window that read nothing
//! is decoded again at the next widening (1, 2, then 3 label heights). Duplicates (one
//! label read twice) are dropped as before.
//!
//! Must not: see ground truth (the decoded text is reported, never checked here).

use image::{GrayImage, RgbImage};
use rayon::prelude::*;

use super::{Homography, LabelRead, RackGeometry};
use crate::observe::aruco::{gray_px, to_gray_rect};
use crate::observe::barcode::{read_codes, Code, LABEL_FORMAT};

/// Side of the contrast blocks (px).
pub const BLOCK_PX: u32 = 4;
/// Smallest difference between a block's brightest and darkest pixel for it to
/// be part of a label candidate (grey levels).
pub const BLOCK_CONTRAST: u8 = 64;
/// Smallest window side handed to rxing (its local binarizer needs 40 px).
const MIN_WINDOW_PX: u32 = 48;

/// The rack face's bounding box in a `w × h` image, clipped: (x0, y0, x1, y1).
fn face_box(w: u32, hgt: u32, geom: &RackGeometry, h: &Homography) -> Option<(u32, u32, u32, u32)> {
    let face = [[0.0, 0.0], [geom.width_m, 0.0], [geom.width_m, geom.height_m], [0.0, geom.height_m]];
    let pts = face.iter().map(|p| h.to_image(*p)).collect::<Option<Vec<_>>>()?;
    let x0 = pts.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min).floor().clamp(0.0, w as f64) as u32;
    let x1 = pts.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max).ceil().clamp(0.0, w as f64) as u32;
    let y0 = pts.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min).floor().clamp(0.0, hgt as f64) as u32;
    let y1 = pts.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max).ceil().clamp(0.0, hgt as f64) as u32;
    (x1 > x0 + 1 && y1 > y0 + 1).then_some((x0, y0, x1, y1))
}

/// Decode the labels on the rack face of `gray` (luma frame).
pub fn read_labels(gray: &GrayImage, geom: &RackGeometry, h: &Homography) -> Vec<LabelRead> {
    let Some((x0, y0, x1, y1)) = face_box(gray.width(), gray.height(), geom, h) else { return Vec::new() };
    let face = image::imageops::crop_imm(gray, x0, y0, x1 - x0, y1 - y0).to_image();
    read_face(&face, (x0, y0), geom, h)
}

/// [`read_labels`] on the colour frame, with `aruco::to_gray`'s grey values (as
/// a whole-frame conversion gives) but no grey face made: the block contrast is
/// taken from the frame's rows ([`block_row_hot_rgb`], rows of blocks over
/// rayon's pool), and each window handed to rxing is converted from the frame
/// when it is decoded.
pub fn read_labels_rgb(frame: &RgbImage, geom: &RackGeometry, h: &Homography) -> Vec<LabelRead> {
    let Some((x0, y0, x1, y1)) = face_box(frame.width(), frame.height(), geom, h) else { return Vec::new() };
    let (fw, fh) = ((x1 - x0) as usize, (y1 - y0) as usize);
    let (stride, raw) = (frame.width() as usize * 3, frame.as_raw());
    let bp = BLOCK_PX as usize;
    let hot: Vec<bool> = (0..fh.div_ceil(bp))
        .into_par_iter()
        .with_min_len(16)
        .flat_map_iter(|i| {
            let rows: Vec<&[u8]> = (i * bp..((i + 1) * bp).min(fh))
                .map(|y| {
                    let at = (y0 as usize + y) * stride + x0 as usize * 3;
                    &raw[at..at + fw * 3]
                })
                .collect();
            block_row_hot_rgb(&rows, fw)
        })
        .collect();
    let groups = group_blocks(&hot, fw.div_ceil(bp), (fw as u32, fh as u32));
    let grey_of = |r: [u32; 4]| to_gray_rect(frame, x0 + r[0], y0 + r[1], r[2] - r[0], r[3] - r[1]);
    read_groups(&grey_of, (fw as u32, fh as u32), &groups, (x0, y0), geom, h, &WIDENINGS)
}

/// The candidate windows in `face` (its own pixels): (x0, y0, x1, y1).
/// `margin(x, y)` is the widening (px) for a group centred at face pixel (x, y).
pub fn candidate_windows(face: &GrayImage, margin: &dyn Fn(f64, f64) -> u32) -> Vec<[u32; 4]> {
    windows(&candidate_groups(face), face.dimensions(), margin)
}

/// Which blocks of one row of blocks are candidates: `rows` holds up to
/// [`BLOCK_PX`] rows of `w` grey pixels; a block is one when its brightest and
/// darkest pixels differ by at least [`BLOCK_CONTRAST`].
fn block_row_hot(rows: &[u8], w: usize) -> Vec<bool> {
    // Column minima and maxima over the rows (element-wise: vectorises), then
    // over each block's columns.
    let (mut lo, mut hi) = (rows[..w].to_vec(), rows[..w].to_vec());
    for row in rows.chunks_exact(w).skip(1) {
        for ((l, u), &v) in lo.iter_mut().zip(hi.iter_mut()).zip(row) {
            *l = (*l).min(v);
            *u = (*u).max(v);
        }
    }
    lo.chunks(BLOCK_PX as usize)
        .zip(hi.chunks(BLOCK_PX as usize))
        .map(|(l, u)| {
            let (l, u) = (l.iter().copied().min().unwrap_or(255), u.iter().copied().max().unwrap_or(0));
            u.saturating_sub(l) >= BLOCK_CONTRAST
        })
        .collect()
}

/// [`block_row_hot`] of the grey of `rows` (up to [`BLOCK_PX`] rows of `w`
/// interleaved RGB pixels), without converting every pixel: grey is
/// non-decreasing in each channel (`aruco::gray_px`), so a block's grey range is
/// at most grey(its channels' maxima) − grey(their minima). Only the blocks where
/// that bound reaches [`BLOCK_CONTRAST`] (edges of ink, paper, strong shading;
/// not flat or merely noisy surfaces) have their pixels' greys taken.
fn block_row_hot_rgb(rows: &[&[u8]], w: usize) -> Vec<bool> {
    let n = 3 * w;
    // Column minima and maxima of each byte (channel) over the rows: element-wise
    // on the interleaved bytes, which vectorises.
    let (mut lo, mut hi) = (rows[0][..n].to_vec(), rows[0][..n].to_vec());
    for row in &rows[1..] {
        for ((l, u), &v) in lo.iter_mut().zip(hi.iter_mut()).zip(&row[..n]) {
            *l = (*l).min(v);
            *u = (*u).max(v);
        }
    }
    let bp = BLOCK_PX as usize;
    lo.chunks(3 * bp)
        .zip(hi.chunks(3 * bp))
        .enumerate()
        .map(|(b, (l, u))| {
            let (mut mn, mut mx) = ([255u8; 3], [0u8; 3]);
            for (pl, pu) in l.chunks_exact(3).zip(u.chunks_exact(3)) {
                for c in 0..3 {
                    mn[c] = mn[c].min(pl[c]);
                    mx[c] = mx[c].max(pu[c]);
                }
            }
            if gray_px(mx[0], mx[1], mx[2]).saturating_sub(gray_px(mn[0], mn[1], mn[2])) < BLOCK_CONTRAST {
                return false;
            }
            let (mut gl, mut gh) = (255u8, 0u8);
            for row in rows {
                for p in row[3 * b * bp..(3 * (b + 1) * bp).min(n)].chunks_exact(3) {
                    let g = gray_px(p[0], p[1], p[2]);
                    (gl, gh) = (gl.min(g), gh.max(g));
                }
            }
            gh.saturating_sub(gl) >= BLOCK_CONTRAST
        })
        .collect()
}

/// The groups of touching high-contrast blocks in `face`: their pixel boxes
/// (x0, y0, x1, y1).
fn candidate_groups(face: &GrayImage) -> Vec<[u32; 4]> {
    let (w, h) = face.dimensions();
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let bw = w.div_ceil(BLOCK_PX) as usize;
    // Block contrast, in parallel over rows of blocks.
    let hot: Vec<bool> = face.as_raw().par_chunks(BLOCK_PX as usize * w as usize).flat_map_iter(|rows| block_row_hot(rows, w as usize)).collect();
    group_blocks(&hot, bw, (w, h))
}

/// The groups of 8-connected candidate blocks (`hot`, `bw` blocks a row) of a
/// `w × h` face: their pixel boxes (x0, y0, x1, y1).
fn group_blocks(hot: &[bool], bw: usize, (w, h): (u32, u32)) -> Vec<[u32; 4]> {
    if bw == 0 || hot.is_empty() {
        return Vec::new();
    }
    let bh = hot.len() / bw;
    // Groups of 8-connected candidate blocks: their block bounding boxes.
    let mut seen = vec![false; bw * bh];
    let mut groups: Vec<[usize; 4]> = Vec::new();
    let mut stack = Vec::new();
    for start in 0..bw * bh {
        if !hot[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut b = [start % bw, start / bw, start % bw, start / bw];
        while let Some(i) = stack.pop() {
            let (x, y) = (i % bw, i / bw);
            b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
            for ny in y.saturating_sub(1)..=(y + 1).min(bh - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(bw - 1) {
                    let j = ny * bw + nx;
                    if hot[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        groups.push(b);
    }
    groups
        .iter()
        .map(|g| [g[0] as u32 * BLOCK_PX, g[1] as u32 * BLOCK_PX, ((g[2] as u32 + 1) * BLOCK_PX).min(w), ((g[3] as u32 + 1) * BLOCK_PX).min(h)])
        .collect()
}

/// The groups' boxes widened by `margin`, at least MIN_WINDOW_PX, clipped to
/// `size`, without those inside another, in raster order of their top-left corner.
fn windows(groups: &[[u32; 4]], (w, h): (u32, u32), margin: &dyn Fn(f64, f64) -> u32) -> Vec<[u32; 4]> {
    // Pixel windows, widened, at least MIN_WINDOW_PX, clipped.
    let mut wins: Vec<[u32; 4]> = groups
        .iter()
        .map(|g| {
            let [px0, py0, px1, py1] = *g;
            let m = margin(f64::from(px0 + px1) / 2.0, f64::from(py0 + py1) / 2.0);
            let grow = |lo: u32, hi: u32, size: u32| {
                let (mut lo, mut hi) = (lo.saturating_sub(m), (hi + m).min(size));
                let short = MIN_WINDOW_PX.min(size).saturating_sub(hi - lo);
                lo = lo.saturating_sub(short.div_ceil(2));
                hi = (hi + short.div_ceil(2)).min(size);
                (lo, hi)
            };
            let ((x0, x1), (y0, y1)) = (grow(px0, px1, w), grow(py0, py1, h));
            [x0, y0, x1, y1]
        })
        .collect();
    // Each group keeps its own window: merging overlapping ones (as this did
    // once) grows columns of stacked labels into windows of megapixels, on which
    // rxing spends ~8× as long (rack 10 of the survey: two windows of 2.4 and
    // 2.2 MP, 223 ms → 29 ms), and at low resolution reads fewer labels. A label
    // read in two overlapping windows is one read (`read_groups` drops the
    // duplicate). Equal windows are kept once, windows inside another dropped.
    wins.sort_unstable_by_key(|r| (r[1], r[0], r[3], r[2]));
    wins.dedup();
    let inside = |a: &[u32; 4], b: &[u32; 4]| a != b && b[0] <= a[0] && b[1] <= a[1] && a[2] <= b[2] && a[3] <= b[3];
    wins.iter().filter(|a| !wins.iter().any(|b| inside(a, b))).copied().collect()
}

/// Decode the labels in `face`, the rack face's bounding box of the frame, whose
/// top-left pixel is frame pixel `origin`.
fn read_face(face: &GrayImage, origin: (u32, u32), geom: &RackGeometry, h: &Homography) -> Vec<LabelRead> {
    read_face_with(face, origin, geom, h, &WIDENINGS)
}

/// The windows' widenings, in label heights, tried in turn: a window that read
/// nothing is decoded again widened by the next. rxing's reads of a marginal
/// label (about 2 px per module) depend on the surround it is given; on the
/// inventory's grid frames no one widening reads every label the whole face
/// gives, these four together do.
pub const WIDENINGS: [f64; 4] = [1.5, 1.0, 2.0, 3.0];

fn read_face_with(face: &GrayImage, origin: (u32, u32), geom: &RackGeometry, h: &Homography, factors: &[f64]) -> Vec<LabelRead> {
    let crop = |r: [u32; 4]| image::imageops::crop_imm(face, r[0], r[1], r[2] - r[0], r[3] - r[1]).to_image();
    read_groups(&crop, face.dimensions(), &candidate_groups(face), origin, geom, h, factors)
}

/// [`read_face_with`] given the face's size and candidate groups, and where each
/// window's grey comes from: `grey_of([x0, y0, x1, y1])`, in face pixels.
fn read_groups(
    grey_of: &(dyn Fn([u32; 4]) -> GrayImage + Sync),
    size: (u32, u32),
    groups: &[[u32; 4]],
    origin: (u32, u32),
    geom: &RackGeometry,
    h: &Homography,
    factors: &[f64],
) -> Vec<LabelRead> {
    let (ox, oy) = (f64::from(origin.0), f64::from(origin.1));
    // A label's height in pixels where the group is (the homography's local scale).
    let label_h = geom.label_size_m[1];
    let mut found: Vec<Code> = Vec::new();
    for &factor in factors {
        let margin = |x: f64, y: f64| -> u32 {
            let s = h.to_plane([x + ox, y + oy]).and_then(|p| h.area_scale(p)).unwrap_or(0.0).sqrt();
            (factor * s * label_h).ceil().clamp(8.0, 256.0) as u32
        };
        // Only windows holding no label read so far.
        let todo: Vec<[u32; 4]> = windows(groups, size, &margin)
            .into_iter()
            .filter(|r| {
                !found.iter().any(|c| {
                    let p = c.center();
                    p[0] >= f64::from(r[0]) + ox && p[0] < f64::from(r[2]) + ox && p[1] >= f64::from(r[1]) + oy && p[1] < f64::from(r[3]) + oy
                })
            })
            .collect();
        let more: Vec<Code> = todo
            .par_iter()
            .flat_map_iter(|r| {
                let crop = grey_of(*r);
                let (dx, dy) = (f64::from(r[0]) + ox, f64::from(r[1]) + oy);
                read_codes(&crop, Some(&[LABEL_FORMAT])).into_iter().map(move |mut c| {
                    for p in &mut c.corners {
                        *p = [p[0] + dx, p[1] + dy];
                    }
                    c
                })
            })
            .collect();
        found.extend(more);
    }
    let mut out: Vec<LabelRead> = Vec::new();
    for code in found {
        // Only labels on this rack's face (a neighbour's may show at the edges).
        let Some(pc) = h.to_plane(code.center()) else { continue };
        if !(pc[0] >= 0.0 && pc[0] <= geom.width_m && pc[1] >= 0.0 && pc[1] <= geom.height_m) {
            continue;
        }
        if out.iter().any(|o| o.code.text == code.text && dist(o.code.center(), code.center()) < 4.0) {
            continue;
        }
        let compartment = geom.compartment_at(pc);
        out.push(LabelRead { code, compartment });
    }
    out.sort_by(|a, b| a.code.text.cmp(&b.code.text).then(a.code.center()[0].total_cmp(&b.code.center()[0])));
    out
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_surround_each_high_contrast_patch_and_none_lies_inside_another() {
        // Grey 120 with two ink-on-paper patches close together and one far away.
        let mut img = GrayImage::from_pixel(400, 300, image::Luma([120]));
        for (x0, y0) in [(40u32, 40u32), (70, 50), (300, 200)] {
            for y in y0..y0 + 20 {
                for x in x0..x0 + 20 {
                    let ink = (x / 2 + y / 2) % 2 == 0;
                    img.put_pixel(x, y, image::Luma([if ink { 15 } else { 200 }]));
                }
            }
        }
        // A soft edge (contrast 40 < BLOCK_CONTRAST) is no candidate.
        for y in 0..300 {
            for x in 200..210 {
                img.put_pixel(x, y, image::Luma([160]));
            }
        }
        let wins = candidate_windows(&img, &|_, _| 10);
        // One window per patch (the first two overlap and are kept apart): the
        // patch's 4-px blocks widened by 10 px, then to MIN_WINDOW_PX = 48.
        assert_eq!(wins, vec![[26, 26, 74, 74], [56, 36, 104, 84], [286, 186, 334, 234]], "{wins:?}");
        for a in &wins {
            assert!(a[2] - a[0] >= MIN_WINDOW_PX && a[3] - a[1] >= MIN_WINDOW_PX);
        }
        // A window inside another is dropped; an equal one is kept once.
        // (the second widens to [96, 96, 144, 144]; the last is clipped at y = 0).
        let groups = [[100, 100, 140, 140], [110, 110, 130, 130], [100, 100, 140, 140], [300, 10, 320, 30]];
        assert_eq!(windows(&groups, (400, 300), &|_, _| 8), vec![[286, 0, 334, 44], [92, 92, 148, 148]]);
        // A flat image has none.
        assert!(candidate_windows(&GrayImage::from_pixel(64, 64, image::Luma([90])), &|_, _| 10).is_empty());
    }

    #[test]
    fn block_contrast_from_colour_rows_is_the_grey_blocks_contrast() {
        // Flat stretches, noise, spikes and a ramp, at odd sizes (partial blocks).
        let mut rng = crate::rng::SeedTree::new(3).stream("count/labels/test");
        let mut next = || crate::rng::below(&mut rng, 1 << 40);
        let (mut yes, mut no) = (0, 0);
        for (w, h) in [(203u32, 61u32), (5, 3), (64, 4), (1, 9)] {
            let img = RgbImage::from_fn(w, h, |x, y| {
                let v = next();
                let base = if x < w / 3 {
                    [90, 140, 40]
                } else if x < 2 * w / 3 {
                    [(x * 3) as u8, (y * 5) as u8, 200]
                } else {
                    [30, 30, 30]
                };
                match v % 11 {
                    0 => image::Rgb([(v >> 8) as u8, (v >> 16) as u8, (v >> 24) as u8]),
                    1..=4 => image::Rgb(base.map(|c: u8| c.saturating_add((v >> 8) as u8 % 7))),
                    _ => image::Rgb(base),
                }
            });
            let grey = crate::observe::aruco::to_gray(&img);
            let (wu, bp) = (w as usize, BLOCK_PX as usize);
            for by in 0..(h as usize).div_ceil(bp) {
                let rows: Vec<&[u8]> = (by * bp..((by + 1) * bp).min(h as usize)).map(|y| &img.as_raw()[y * wu * 3..(y + 1) * wu * 3]).collect();
                let want = block_row_hot(&grey.as_raw()[by * bp * wu..((by + 1) * bp).min(h as usize) * wu], wu);
                let got = block_row_hot_rgb(&rows, wu);
                assert_eq!(got, want, "{w}×{h} block row {by}");
                yes += got.iter().filter(|&&b| b).count();
                no += got.iter().filter(|&&b| !b).count();
            }
        }
        assert!(yes > 20 && no > 20, "both outcomes: {yes} hot, {no} not");
    }

    #[test]
    fn block_contrast_is_each_blocks_brightest_less_its_darkest() {
        // Odd sizes: partial blocks at the right and the bottom.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let img = GrayImage::from_fn(203, 61, |_, _| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            // Mostly flat with spikes, so both outcomes occur.
            image::Luma([if state % 7 == 0 { (state >> 40) as u8 } else { 100 }])
        });
        let (w, h) = img.dimensions();
        let bw = w.div_ceil(BLOCK_PX) as usize;
        let hot: Vec<bool> = img.as_raw().chunks(BLOCK_PX as usize * w as usize).flat_map(|rows| block_row_hot(rows, w as usize)).collect();
        assert_eq!(hot.len(), bw * h.div_ceil(BLOCK_PX) as usize);
        let (mut yes, mut no) = (0, 0);
        for (i, &got) in hot.iter().enumerate() {
            let (bx, by) = ((i % bw) as u32 * BLOCK_PX, (i / bw) as u32 * BLOCK_PX);
            let px: Vec<u8> =
                (by..(by + BLOCK_PX).min(h)).flat_map(|y| (bx..(bx + BLOCK_PX).min(w)).map(move |x| (x, y))).map(|(x, y)| img.get_pixel(x, y)[0]).collect();
            let want = px.iter().max().unwrap() - px.iter().min().unwrap() >= BLOCK_CONTRAST;
            assert_eq!(got, want, "block {i}");
            if want {
                yes += 1
            } else {
                no += 1
            }
        }
        assert!(yes > 10 && no > 10, "{yes} {no}");
    }

    #[test]
    fn the_colour_path_reads_what_the_grey_frame_gives() {
        use crate::count::settings::CountConfig;
        use crate::count::survey::{build_world, counting_camera, survey_pose};
        use crate::observe::render::{RenderOptions, Renderer};
        let wc = crate::sim::settings::WorldConfig::default();
        let world = build_world(2023, &wc).unwrap();
        let cfg = CountConfig::default();
        let camera = crate::sim::Camera::new(&counting_camera(&cfg));
        let img = Renderer::new(&world, &camera, RenderOptions::default())
            .render_rgb(&survey_pose(&world, 22, &cfg, 0.0), &mut crate::rng::SeedTree::new(0).stream("count/unused"))
            .0;
        let geom = RackGeometry::from_world(&wc);
        let c = crate::count::marker::find_marker(&img, 22).expect("marker");
        let h = Homography::from_points(&geom.marker_plane_corners(), &c).unwrap();
        let rgb = read_labels_rgb(&img, &geom, &h);
        assert!(rgb.len() >= 8, "{}", rgb.len());
        assert_eq!(rgb, read_labels(&crate::observe::aruco::to_gray(&img), &geom, &h));
    }

    /// Reads per window widening against the whole face (run with --ignored --nocapture).
    #[test]
    #[ignore]
    fn window_margin_scan() {
        use crate::count::settings::{CountCamera, CountConfig};
        use crate::count::survey::{build_world, counting_camera, survey_pose};
        use crate::observe::render::{RenderOptions, Renderer};
        let wc = crate::sim::settings::WorldConfig { island_faces: crate::sim::settings::IslandFaces::Y, ..Default::default() };
        let world = build_world(2023, &wc).unwrap();
        let geom = RackGeometry::from_world(&wc);
        for (res, standoff) in [([3200, 2400], 1.5), ([3200, 2400], 1.75), ([4000, 3000], 1.75)] {
            let cfg = CountConfig { standoff_m: standoff, camera: CountCamera { resolution_px: res, hfov_deg: 90.0 }, ..CountConfig::default() };
            let camera = crate::sim::Camera::new(&counting_camera(&cfg));
            let renderer = Renderer::new(&world, &camera, RenderOptions::default());
            for rack in [5usize, 22] {
                let img = renderer.render_rgb(&survey_pose(&world, rack, &cfg, 0.0), &mut crate::rng::SeedTree::new(0).stream("count/unused")).0;
                let Some(c) = crate::count::marker::find_marker(&img, rack) else {
                    println!("{res:?} {standoff} {rack}: not found");
                    continue;
                };
                let h = Homography::from_points(&geom.marker_plane_corners(), &c).unwrap();
                let gray = crate::observe::aruco::to_gray(&img);
                let (x0, y0, x1, y1) = face_box(gray.width(), gray.height(), &geom, &h).unwrap();
                let face = image::imageops::crop_imm(&gray, x0, y0, x1 - x0, y1 - y0).to_image();
                let whole: Vec<String> = read_codes(&face, Some(&[LABEL_FORMAT])).into_iter().map(|c| c.text).collect();
                let mut line = format!("{res:?} {standoff} rack {rack}: whole face {}", whole.len());
                let mut union = std::collections::BTreeSet::new();
                for f in [&[1.0][..], &[1.5], &[2.0], &[3.0], &WIDENINGS] {
                    let t = std::time::Instant::now();
                    let r: Vec<String> = read_face_with(&face, (x0, y0), &geom, &h, f).into_iter().map(|l| l.code.text).collect();
                    union.extend(r.iter().cloned());
                    line += &format!(", x{f:?}: {} ({:.0} ms)", r.len(), t.elapsed().as_secs_f64() * 1e3);
                }
                let wins = candidate_windows(&face, &|_, _| 33);
                println!("{line}, union {}, windows {}", union.len(), wins.len());
            }
        }
    }
}
