//! Border following on a binary image: every border (outer and hole) of the
//! 8-connected foreground regions, as `imageproc::contours::find_contours`
//! (0.27) returns them — the same borders, in the same order, each with the
//! same points from the same starting pixel — but written for the detector's
//! hot loop: on a one-byte label buffer with a zero frame (no bounds checks,
//! no `i32` copy of the image), with neighbour offsets instead of a rotated
//! direction list, and handing each border to a callback as a slice of one
//! reused buffer instead of allocating a `Vec` per border.
//!
//! Owns: [`Labels`] (the framed 0/1 buffer the adaptive threshold writes into)
//! and [`Labels::trace`] (Suzuki–Abe border following with imageproc's rules,
//! including its quirks: an outer border never starts in column 0, a hole
//! border never in the last column, and a pixel in the last column is always
//! marked as a right-hand edge).
//!
//! Must not: know about markers (it returns every border; the detector filters
//! them), or keep state between images. Border types and parents are not
//! computed: the detector uses only the points (`RETR_LIST`).
//!
//! Why the labels fit in a byte: imageproc stores a border number per pixel,
//! but only uses the numbers for the parents; which border starts where and
//! which points it has depend only on whether a pixel is background, foreground
//! not yet on a border, on a border with a positive mark, or on one with a
//! negative mark (a right-hand edge). Those four states are kept here.
//! A test checks the borders equal imageproc's on random and rendered images.

use imageproc::point::Point;

/// Background.
const BG: u8 = 0;
/// Foreground, not yet on a border.
const FG: u8 = 1;
/// On a border, not as its right-hand edge (imageproc: a positive border number).
const POS: u8 = 2;
/// On a border as its right-hand edge (imageproc: a negative border number).
const NEG: u8 = 3;

/// Neighbour directions in imageproc's order: west, north-west, north,
/// north-east, east, south-east, south, south-west (clockwise on screen).
const DX: [i32; 8] = [-1, -1, 0, 1, 1, 1, 0, -1];
const DY: [i32; 8] = [0, -1, -1, -1, 0, 1, 1, 1];
const EAST: usize = 4;

/// A `w`×`h` binary image framed by one background pixel on every side:
/// pixel (x, y) is at `(y + 1) · (w + 2) + x + 1`.
pub(super) struct Labels {
    w: usize,
    h: usize,
    buf: Vec<u8>,
}

impl Labels {
    /// An all-background image.
    pub(super) fn new(w: usize, h: usize) -> Self {
        Labels { w, h, buf: vec![BG; (w + 2) * (h + 2)] }
    }

    /// Foreground where `img` is non-zero (as `find_contours`): for the tests
    /// that compare with imageproc (the detector writes its rows directly).
    #[cfg(test)]
    pub(super) fn from_image(img: &image::GrayImage) -> Self {
        let (w, h) = (img.width() as usize, img.height() as usize);
        let mut l = Labels::new(w, h);
        for (y, row) in img.as_raw().chunks_exact(w.max(1)).enumerate().take(h) {
            for (d, &v) in l.row_mut(y).iter_mut().zip(row) {
                *d = u8::from(v != 0);
            }
        }
        l
    }

    pub(super) fn width(&self) -> usize {
        self.w
    }

    pub(super) fn height(&self) -> usize {
        self.h
    }

    /// Row `y`'s `w` pixels, to be written 0 (background) or 1 (foreground).
    pub(super) fn row_mut(&mut self, y: usize) -> &mut [u8] {
        let s = (y + 1) * (self.w + 2) + 1;
        &mut self.buf[s..s + self.w]
    }

    /// Follows every border, in imageproc's raster order, calling `f` with its
    /// points (image coordinates). Marks the buffer as it goes (call once).
    ///
    /// Only the two ends of a row's foreground runs can start a border (an outer
    /// one needs background on the left, a hole one on the right), and following
    /// a border never changes which pixels are background, so each row is
    /// scanned for its runs eight pixels at a time and only their ends are
    /// tried, in the order imageproc tries every pixel.
    pub(super) fn trace(&mut self, mut f: impl FnMut(&[Point<i32>])) {
        let (w, h) = (self.w, self.h);
        if w == 0 || h == 0 {
            return;
        }
        let stride = w + 2;
        let si = stride as isize;
        let off: [isize; 8] = [-1, -si - 1, -si, -si + 1, 1, si + 1, si, si - 1];
        let lab = &mut self.buf;
        let mut points: Vec<Point<i32>> = Vec::new();
        for y in 0..h {
            let row = (y + 1) * stride + 1;
            let mut x = 0;
            while x < w {
                // The next run: its first pixel `x`, its last `e`.
                x = next_run_edge(&lab[row..row + w], x, true);
                if x >= w {
                    break;
                }
                let e = next_run_edge(&lab[row..row + w], x, false) - 1;
                if border_from(lab, &off, w, x, y, &mut points) {
                    f(&points);
                }
                if e > x && border_from(lab, &off, w, e, y, &mut points) {
                    f(&points);
                }
                x = e + 1;
            }
        }
    }
}

/// The first index from `x` on whose pixel is foreground (`fg`) or background
/// (`!fg`), or `row.len()`; eight pixels per step where the row allows.
#[inline]
fn next_run_edge(row: &[u8], mut x: usize, fg: bool) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    while x + 8 <= row.len() {
        let mut b = [0u8; 8];
        b.copy_from_slice(&row[x..x + 8]);
        let v = u64::from_le_bytes(b);
        // Labels are 0…3: a zero byte is one with neither of its two low bits set.
        let zero_bytes = !(v | (v >> 1)) & ONES;
        let hits = if fg { !zero_bytes & ONES } else { zero_bytes };
        if hits != 0 {
            return x + (hits.trailing_zeros() / 8) as usize;
        }
        x += 8;
    }
    while x < row.len() && (row[x] != BG) != fg {
        x += 1;
    }
    x
}

/// Tries pixel (x, y) as imageproc does: follows the border starting there, if
/// one does, into `points` (true), else leaves the labels as they are (false).
#[inline]
fn border_from(lab: &mut [u8], off: &[isize; 8], w: usize, x: usize, y: usize, points: &mut Vec<Point<i32>>) -> bool {
    let idx = (y + 1) * (w + 2) + 1 + x;
    let v = lab[idx];
    // imageproc: an outer border starts at an unvisited pixel with background
    // on its left (never in column 0); a hole border at a pixel not on a
    // right-hand edge with background on its right (never in the last column).
    let start = if v == FG && x > 0 && lab[idx - 1] == BG {
        0
    } else if v != BG && v != NEG && x + 1 < w && lab[idx + 1] == BG {
        EAST
    } else {
        return false;
    };
    points.clear();
    // The first non-background neighbour clockwise from the start side.
    let first = (0..8).map(|k| (start + k) & 7).find(|&d| lab[at(idx, off[d])] != BG);
    let Some(d1) = first else {
        points.push(Point::new(x as i32, y as i32));
        lab[idx] = NEG;
        return true;
    };
    let pos1 = at(idx, off[d1]);
    let (mut p3, mut x3, mut y3) = (idx, x as i32, y as i32);
    let last = w as i32 - 1;
    // Direction from the current pixel to the previous one.
    let mut back = d1;
    loop {
        points.push(Point::new(x3, y3));
        // Counter-clockwise from just after the previous pixel (that one last);
        // a background east neighbour passed on the way makes this pixel a
        // right-hand edge.
        let mut right = false;
        let mut d4 = back;
        for k in 1..=8 {
            let d = (back + 8 - k) & 7;
            if lab[at(p3, off[d])] != BG {
                d4 = d;
                break;
            }
            right |= d == EAST;
        }
        if right || x3 == last {
            lab[p3] = NEG;
        } else if lab[p3] == FG {
            lab[p3] = POS;
        }
        let p4 = at(p3, off[d4]);
        if p4 == idx && p3 == pos1 {
            return true;
        }
        back = (d4 + 4) & 7;
        p3 = p4;
        x3 = x3.wrapping_add(DX[d4]);
        y3 = y3.wrapping_add(DY[d4]);
    }
}

/// `idx + off` for a pixel inside the frame (its neighbours always exist).
#[inline(always)]
fn at(idx: usize, off: isize) -> usize {
    idx.wrapping_add_signed(off)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma};

    fn ours(img: &GrayImage) -> Vec<Vec<Point<i32>>> {
        let mut out = Vec::new();
        Labels::from_image(img).trace(|p| out.push(p.to_vec()));
        out
    }

    fn theirs(img: &GrayImage) -> Vec<Vec<Point<i32>>> {
        imageproc::contours::find_contours::<i32>(img).into_iter().map(|c| c.points).collect()
    }

    #[test]
    fn borders_equal_imageprocs_on_random_images() {
        let mut rng = crate::rng::SeedTree::new(5).stream("contours");
        let mut u = |lo: f64, hi: f64| crate::rng::uniform(&mut rng, lo, hi);
        let mut total = 0;
        for case in 0..400 {
            // Widths past several eight-pixel words, so the run scan's words and tails both run.
            let (w, h) = (u(1.0, if case % 4 == 0 { 90.0 } else { 40.0 }) as u32, u(1.0, 30.0) as u32);
            let density = u(0.05, 0.95);
            // Some images as blobs (a coarse random grid upsampled), most as noise.
            let cell = if case % 3 == 0 { u(2.0, 6.0) as u32 } else { 1 };
            let coarse: Vec<bool> = (0..(w / cell + 1) * (h / cell + 1)).map(|_| u(0.0, 1.0) < density).collect();
            let img = GrayImage::from_fn(w, h, |x, y| Luma([if coarse[((y / cell) * (w / cell + 1) + x / cell) as usize] { 255 } else { 0 }]));
            let (a, b) = (ours(&img), theirs(&img));
            assert_eq!(a, b, "case {case}: {w}×{h}, density {density}");
            total += a.len();
        }
        assert!(total > 5000, "the cases should have many borders: {total}");
        // Edge cases: empty, full, a single pixel, single rows and columns.
        for img in [
            GrayImage::new(1, 1),
            GrayImage::from_pixel(1, 1, Luma([9])),
            GrayImage::from_pixel(7, 5, Luma([255])),
            GrayImage::from_fn(9, 1, |x, _| Luma([(x % 2 * 255) as u8])),
            GrayImage::from_fn(1, 9, |_, y| Luma([(y % 3 / 2 * 255) as u8])),
            GrayImage::new(0, 0),
        ] {
            assert_eq!(ours(&img), theirs(&img), "{:?}", img.dimensions());
        }
    }

    #[test]
    fn borders_equal_imageprocs_on_thresholded_rendered_frames() {
        use crate::observe::render::{RenderOptions, Renderer};
        use crate::rng::SeedTree;
        let seeds = SeedTree::new(2023);
        let world = crate::sim::Warehouse::build(&crate::config::WorldConfig::default(), &mut seeds.stream("sim/world")).expect("default world");
        let camera = crate::sim::Camera::new(&crate::config::CameraConfig::default());
        let renderer = Renderer::new(&world, &camera, RenderOptions::default());
        let flight =
            crate::sim::flight::simulate_flight(&world, &crate::config::FlightConfig::default(), &mut seeds.stream("sim/flight/0"), 0).expect("a flight");
        let mut frames = 0;
        for f in flight.frames.iter().step_by((flight.frames.len() / 6).max(1)).take(6) {
            let gray = renderer.render_gray(&f.pose, &mut seeds.stream("noise")).0;
            for bin in super::super::detect::thresholds_inv(&gray, &[3, 13, 23], 7.0) {
                let (a, b) = (ours(&bin), theirs(&bin));
                assert!(a.len() > 10);
                assert_eq!(a, b);
            }
            frames += 1;
        }
        assert_eq!(frames, 6);
    }
}
