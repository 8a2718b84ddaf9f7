//! Steps (b) and (f)–(h) of the blob counter, the same results as imageproc
//! 0.27's `drawing::draw_polygon_mut` (on a window of the frame),
//! `filter::gaussian_blur_f32`, `morphology::close(_, Norm::LInf, k)` and
//! `region_labelling::connected_components(_, Four, _)` give, bit for bit
//! (parity tests below on random images, odd sizes and the edge cases), written
//! as row loops the compiler vectorises: imageproc reads each pixel through
//! per-pixel accessors, closes with two full two-pass distance transforms and
//! labels pixel by pixel; these took about half of the blob counter's time.
//!
//! - Polygon: imageproc's scanline fill (each row's edge crossings, rounded as
//!   it rounds them, sorted, filled pairwise) written as row-slice fills of the
//!   rows and columns inside the window only; the outline is then drawn by
//!   imageproc's own `draw_line_segment_mut`, as its `draw_polygon_mut` does.
//! - Blur: imageproc's kernel (radius ⌈2σ⌉, the Gaussian density normalised in
//!   f32), a horizontal then a vertical pass with edge pixels repeated, each pass
//!   summing the taps in kernel order from 0.0 in f32 and truncating to u8 —
//!   the same additions in the same order per pixel, so the same floats.
//! - Closing: dilation then erosion with the L∞ ball, i.e. "a foreground pixel
//!   within Chebyshev distance k" then "no background pixel within k", pixels
//!   outside the image counting as neither; done along rows then down columns with
//!   ORs of doubling windows. imageproc caps its distances at min(width + height, 255), so
//!   when that cap is ≤ k every pixel is within reach: reproduced as it is.
//! - Components: runs of nonzero pixels per row, joined to the overlapping runs
//!   of the row above (4-connectivity) by union–find over runs; each
//!   component's area, coordinate sums and bounding box, in the raster order of
//!   its first pixel (imageproc's numbering).
//! - Buffers: [`take`] and [`give`], a per-thread pool of window-sized buffers
//!   the steps reuse from frame to frame (fresh ones cost more in page faults
//!   than the steps' arithmetic).
//!
//! Must not: depend on anything but the image (no counter settings, no geometry).

use image::{GrayImage, Luma};
use imageproc::drawing::{draw_line_segment_mut, Canvas};
use imageproc::point::Point;

thread_local! {
    /// Buffers this thread gave back, for [`take`] to hand out again.
    static SPARE: std::cell::RefCell<Vec<Vec<u8>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// At most this many spare buffers are kept per thread.
const SPARE_KEPT: usize = 12;

/// A zeroed buffer of `len` bytes, made from one this thread gave back
/// ([`give`]) when it has one. The blob steps need a dozen window-sized
/// buffers per compartment and frame; freshly allocated, the allocator returns
/// them to the system between frames and every frame page-faults ~75 MB back
/// in, which cost more than the steps' arithmetic.
pub fn take(len: usize) -> Vec<u8> {
    let reused = SPARE.with(|s| {
        let mut s = s.borrow_mut();
        // The smallest spare that holds `len`, else the largest (it grows).
        let fit = (0..s.len()).filter(|&i| s[i].capacity() >= len).min_by_key(|&i| s[i].capacity());
        let pick = fit.or_else(|| (0..s.len()).max_by_key(|&i| s[i].capacity()));
        pick.map(|i| s.swap_remove(i))
    });
    let mut v = reused.unwrap_or_default();
    v.clear();
    v.resize(len, 0);
    v
}

/// Give a buffer back for [`take`] (kept only if large, up to [`SPARE_KEPT`]).
pub fn give(v: Vec<u8>) {
    if v.capacity() >= 64 * 1024 {
        SPARE.with(|s| {
            let mut s = s.borrow_mut();
            if s.len() < SPARE_KEPT {
                s.push(v);
            }
        });
    }
}

/// A mask image holding the window `[x0, x1) × [y0, y1)` of a `full`-sized
/// frame, drawn on in frame coordinates: pixels outside the window are dropped.
pub struct WindowMask {
    pub full: (u32, u32),
    pub x0: u32,
    pub y0: u32,
    pub img: GrayImage,
}

impl WindowMask {
    fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && y >= self.y0 && x - self.x0 < self.img.width() && y - self.y0 < self.img.height()
    }
}

impl Canvas for WindowMask {
    type Pixel = Luma<u8>;

    fn dimensions(&self) -> (u32, u32) {
        self.full
    }

    fn get_pixel(&self, x: u32, y: u32) -> Luma<u8> {
        if self.contains(x, y) {
            *self.img.get_pixel(x - self.x0, y - self.y0)
        } else {
            Luma([0])
        }
    }

    fn draw_pixel(&mut self, x: u32, y: u32, color: Luma<u8>) {
        if self.contains(x, y) {
            self.img.put_pixel(x - self.x0, y - self.y0, color);
        }
    }
}

/// `imageproc::drawing::draw_polygon_mut(mask, poly, Luma([value]))`, bit for
/// bit, filling only the part inside the window.
pub fn fill_polygon(mask: &mut WindowMask, poly: &[Point<i32>], value: u8) {
    if poly.is_empty() {
        return;
    }
    let (width, height) = (mask.full.0 as i32, mask.full.1 as i32);
    let clamp_y = |y: i32| y.min(height - 1).max(0);
    let y_min = clamp_y(poly.iter().map(|p| p.y).min().unwrap_or(0));
    let y_max = clamp_y(poly.iter().map(|p| p.y).max().unwrap_or(0));
    let mut closed = poly.to_vec();
    if poly[0] != poly[poly.len() - 1] {
        closed.push(poly[0]);
    }
    let (wx0, wy0) = (mask.x0 as i64, mask.y0 as i64);
    let (ww, wh) = (i64::from(mask.img.width()), i64::from(mask.img.height()));
    let mut crossings: Vec<i32> = Vec::new();
    // Only the rows inside the window: the others draw nothing that is kept.
    let (lo, hi) = (i64::from(y_min).max(wy0), i64::from(y_max).min(wy0 + wh - 1));
    for y in lo..=hi {
        let y = y as i32;
        crossings.clear();
        for e in closed.windows(2) {
            let (p0, p1) = (e[0], e[1]);
            if !(p0.y <= y && p1.y >= y || p1.y <= y && p0.y >= y) {
                continue;
            }
            if p0.y == p1.y {
                crossings.extend([p0.x, p1.x]);
            } else if p0.y == y || p1.y == y {
                if p1.y > y {
                    crossings.push(p0.x);
                }
                if p0.y > y {
                    crossings.push(p1.x);
                }
            } else {
                let fraction = (y - p0.y) as f32 / (p1.y - p0.y) as f32;
                crossings.push((p0.x as f32 + fraction * (p1.x - p0.x) as f32).round() as i32);
            }
        }
        crossings.sort_unstable();
        let row = (i64::from(y) - wy0) as usize * ww as usize;
        for pair in crossings.chunks_exact(2) {
            let (from, to) = (pair[0].min(width), pair[1].min(width - 1));
            if from >= width || to < 0 {
                continue;
            }
            // [from, to] on the canvas, then clipped to the window's columns.
            let (from, to) = (i64::from(from.max(0)).max(wx0), i64::from(to.max(0)).min(wx0 + ww - 1));
            if from <= to {
                mask.img.as_mut()[row + (from - wx0) as usize..=row + (to - wx0) as usize].fill(value);
            }
        }
    }
    for e in closed.windows(2) {
        draw_line_segment_mut(mask, (e[0].x as f32, e[0].y as f32), (e[1].x as f32, e[1].y as f32), Luma([value]));
    }
}

/// imageproc's `gaussian_pdf`, the same expression.
fn gaussian_pdf(x: f32, sigma: f32) -> f32 {
    (sigma * (2.0 * std::f32::consts::PI).sqrt()).recip() * (-x.powi(2) / (2.0 * sigma.powi(2))).exp()
}

/// imageproc's `gaussian_kernel_f32`: radius ⌈2σ⌉, normalised to sum 1 in f32.
fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let radius = (2.0 * sigma).ceil() as usize;
    let mut k = vec![0.0f32; 2 * radius + 1];
    for i in 0..=radius {
        let v = gaussian_pdf(i as f32, sigma);
        k[radius + i] = v;
        k[radius - i] = v;
    }
    let sum: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    k
}

/// imageproc's `Clamp<f32> for u8` (truncation inside (0, 255), 0 at or below
/// 0, 255 at or above 255) is what Rust's saturating `as u8` does for every
/// number (they differ only on NaN, which a blur of finite pixels cannot give);
/// `as` lets the row loops vectorise.
#[inline]
fn clamp_u8(x: f32) -> u8 {
    x as u8
}

/// Pixels per chunk of a blur pass: a chunk whose inputs are all one value
/// takes that value's precomputed result.
const CHUNK: usize = 32;

/// `out[x] = Σ_i kernel[i] · f32(tap(i)[x])` in tap order from 0.0, truncated:
/// `tap(i)` is the input row (or, for the horizontal pass, the row shifted) the
/// i-th tap reads, each at least `out.len()` long.
#[inline(always)]
fn correlate<'a>(kernel: &[f32], tap: impl Fn(usize) -> &'a [u8], acc: &mut [f32], out: &mut [u8]) {
    let n = out.len();
    let acc = &mut acc[..n];
    acc.fill(0.0);
    for (i, &k) in kernel.iter().enumerate() {
        for (a, &p) in acc.iter_mut().zip(&tap(i)[..n]) {
            *a += f32::from(p) * k;
        }
    }
    for (o, &a) in out.iter_mut().zip(acc.iter()) {
        *o = clamp_u8(a);
    }
}

/// Whether every byte of `s` equals `v` (branch-free, so it vectorises).
#[inline(always)]
fn all_eq(s: &[u8], v: u8) -> bool {
    s.iter().fold(0u8, |acc, &p| acc | (p ^ v)) == 0
}

/// `imageproc::filter::gaussian_blur_f32(img, sigma)`, bit for bit (σ > 0).
///
/// Each pass works in chunks of [`CHUNK`] output pixels. A chunk whose taps all
/// read one value v (a flat stretch of a row, or the same flat stretch down the
/// rows) gets `flat[v]`: the kernel's sum over v computed once, with the same
/// additions in the same order, so the same float as the full sum there. The
/// counter's thresholded image is flat almost everywhere.
pub fn gaussian_blur(img: &GrayImage, sigma: f32) -> GrayImage {
    assert!(sigma > 0.0, "sigma must be > 0.0");
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return img.clone();
    }
    let kernel = gaussian_kernel(sigma);
    let r = kernel.len() / 2;
    let flat: Vec<u8> = (0..=255u8).map(|v| clamp_u8(kernel.iter().fold(0.0f32, |a, &k| a + f32::from(v) * k))).collect();
    let src = img.as_raw();
    let mut acc = vec![0.0f32; CHUNK];
    // Horizontal: each row with its end pixels repeated r times.
    let mut mid = take(w * h);
    let mut padded = vec![0u8; w + 2 * r];
    for (row, out) in src.chunks_exact(w).zip(mid.chunks_exact_mut(w)) {
        padded[..r].fill(row[0]);
        padded[r + w..].fill(row[w - 1]);
        padded[r..r + w].copy_from_slice(row);
        for (c, o) in out.chunks_mut(CHUNK).enumerate() {
            let x0 = c * CHUNK;
            let taps = &padded[x0..x0 + o.len() + 2 * r];
            if all_eq(taps, taps[0]) {
                o.fill(flat[usize::from(taps[0])]);
            } else {
                correlate(&kernel, |i| &taps[i..], &mut acc, o);
            }
        }
    }
    // Vertical: the horizontal result, rows beyond the ends repeated.
    let mut out = take(w * h);
    for (y, orow) in out.chunks_exact_mut(w).enumerate() {
        let row_of = |i: usize| (y + i).saturating_sub(r).min(h - 1);
        for (c, o) in orow.chunks_mut(CHUNK).enumerate() {
            let (x0, n) = (c * CHUNK, o.len());
            let tap = |i: usize| &mid[row_of(i) * w + x0..row_of(i) * w + x0 + n];
            let v = tap(0)[0];
            if (0..kernel.len()).all(|i| all_eq(tap(i), v)) {
                o.fill(flat[usize::from(v)]);
            } else {
                correlate(&kernel, tap, &mut acc, o);
            }
        }
    }
    give(mid);
    GrayImage::from_raw(w as u32, h as u32, out).expect("the buffer is w × h")
}

/// `dst[i] = src[i] | src[i + span]` over `dst`'s length.
fn or_shifted(src: &[u8], span: usize, dst: &mut [u8]) {
    let n = dst.len();
    for ((d, &a), &b) in dst.iter_mut().zip(&src[..n]).zip(&src[span..span + n]) {
        *d = a | b;
    }
}

/// For each pixel, 1 if any nonzero `set` pixel lies within Chebyshev distance
/// `k` (the square window clipped to the image), else 0 (`set` holds 0 or 1).
/// Separable: a window of 2k + 1 along each row, then down each column, each
/// as the OR of two overlapping windows of the largest power of two ≤ 2k + 1,
/// built by doubling (log₂ passes of byte ORs over zero-padded copies).
fn any_within(set: &[u8], w: usize, h: usize, k: usize) -> Vec<u8> {
    let len = 2 * k + 1;
    // Along rows, in units of 1; down columns, in units of a row (w).
    let mut rows = take(w * h);
    let (pw, mut a, mut b) = (w + 2 * k, vec![0u8; w + 2 * k], vec![0u8; w + 2 * k]);
    for (src, dst) in set.chunks_exact(w).zip(rows.chunks_exact_mut(w)) {
        a.fill(0);
        a[k..k + w].copy_from_slice(src);
        let mut span = 1;
        while 2 * span <= len {
            or_shifted(&a, span, &mut b[..pw - span]);
            std::mem::swap(&mut a, &mut b);
            span *= 2;
        }
        // a[i] = any over [i, i + span) of the padded row; x's window is [x, x + len).
        or_shifted(&a, len - span, dst);
    }
    let ph = h + 2 * k;
    let mut a = take(ph * w);
    a[k * w..(k + h) * w].copy_from_slice(&rows);
    give(rows);
    let mut b = take(ph * w);
    let mut span = 1;
    while 2 * span <= len {
        or_shifted(&a, span * w, &mut b[..(ph - span) * w]);
        std::mem::swap(&mut a, &mut b);
        span *= 2;
    }
    let mut out = take(w * h);
    or_shifted(&a, (len - span) * w, &mut out);
    give(a);
    give(b);
    out
}

/// `imageproc::morphology::close(img, Norm::LInf, k)`, bit for bit: 255 where
/// the closing keeps or adds foreground (any nonzero pixel), else 0.
pub fn close_linf(img: &GrayImage, k: u8) -> GrayImage {
    let (w, h) = (img.width() as usize, img.height() as usize);
    // imageproc's distance cap: every pixel's capped distance is ≤ k.
    let cap = (w + h).min(255);
    let out = if w == 0 || h == 0 {
        Vec::new()
    } else if cap <= usize::from(k) {
        // Dilation sets every pixel, then erosion clears every pixel.
        vec![0u8; w * h]
    } else {
        let mut fg = take(w * h);
        fg.iter_mut().zip(img.as_raw()).for_each(|(f, &v)| *f = u8::from(v != 0));
        let mut background = any_within(&fg, w, h, usize::from(k));
        give(fg);
        background.iter_mut().for_each(|d| *d = 1 - *d);
        let mut out = any_within(&background, w, h, usize::from(k));
        give(background);
        out.iter_mut().for_each(|near_bg| *near_bg = if *near_bg != 0 { 0 } else { 255 });
        out
    };
    GrayImage::from_raw(w as u32, h as u32, out).expect("the buffer is w × h")
}

/// A 4-connected component of a binary image's nonzero pixels (step (h)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    /// Its first pixel in raster order, (y, x).
    pub first: (u32, u32),
    pub area: u64,
    /// Sums of its pixels' x and y.
    pub sum_x: u64,
    pub sum_y: u64,
    /// [x_min, y_min, x_max, y_max].
    pub bbox: [u32; 4],
}

impl Region {
    /// The same region with its pixels moved by (`dx`, `dy`) (a window's origin in the frame).
    pub fn shifted(self, dx: u32, dy: u32) -> Region {
        Region {
            first: (self.first.0 + dy, self.first.1 + dx),
            area: self.area,
            sum_x: self.sum_x + self.area * u64::from(dx),
            sum_y: self.sum_y + self.area * u64::from(dy),
            bbox: [self.bbox[0] + dx, self.bbox[1] + dy, self.bbox[2] + dx, self.bbox[3] + dy],
        }
    }
}

/// The 4-connected components of `img`'s nonzero pixels in raster order of
/// their first pixel — imageproc's `connected_components(img, Four, Luma([0]))`
/// numbering when the foreground has one value (the closed image's 255) —
/// from runs of each row joined to the overlapping runs of the row above
/// (union–find over runs, not pixels).
pub fn regions(img: &GrayImage) -> Vec<Region> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    // Runs: (y, x_start, x_end exclusive); row_start[y] = first run of row y.
    let mut runs: Vec<(u32, u32, u32)> = Vec::new();
    let mut row_start = Vec::with_capacity(h + 1);
    for (y, row) in img.as_raw().chunks_exact(w.max(1)).take(h).enumerate() {
        row_start.push(runs.len());
        let mut x = 0;
        while x < w {
            if row[x] == 0 {
                x += 1;
                continue;
            }
            let s = x;
            while x < w && row[x] != 0 {
                x += 1;
            }
            runs.push((y as u32, s as u32, x as u32));
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for y in 1..h {
        let (above, here) = (row_start[y - 1]..row_start[y], row_start[y]..row_start[y + 1]);
        let mut a = above.start;
        for r in here {
            let (_, s, e) = runs[r];
            // Skip the runs above that end before this one starts.
            while a < above.end && runs[a].2 <= s {
                a += 1;
            }
            let mut b = a;
            while b < above.end && runs[b].1 < e {
                let (ra, rb) = (root(&mut parent, r), root(&mut parent, b));
                // The smaller index (earlier in raster order) stays the root.
                if ra != rb {
                    let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                    parent[hi] = lo;
                }
                b += 1;
            }
        }
    }
    // Roots are each component's first run (the smallest index in it).
    let mut index = vec![usize::MAX; runs.len()];
    let mut out: Vec<Region> = Vec::new();
    for r in 0..runs.len() {
        let top = root(&mut parent, r);
        let (y, s, e) = runs[r];
        let len = u64::from(e - s);
        let i = if top == r {
            index[r] = out.len();
            out.push(Region { first: (y, s), area: 0, sum_x: 0, sum_y: 0, bbox: [s, y, e - 1, y] });
            out.len() - 1
        } else {
            index[top]
        };
        let g = &mut out[i];
        g.area += len;
        // s + (s + 1) + … + (e − 1).
        g.sum_x += (u64::from(s) + u64::from(e - 1)) * len / 2;
        g.sum_y += u64::from(y) * len;
        g.bbox = [g.bbox[0].min(s), g.bbox[1].min(y), g.bbox[2].max(e - 1), g.bbox[3].max(y)];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{below, uniform01, SeedTree, StreamRng as ChaCha8Rng};
    use imageproc::distance_transform::Norm;

    fn random_image(rng: &mut ChaCha8Rng, w: u32, h: u32, p_fg: f64, binary: bool) -> GrayImage {
        GrayImage::from_fn(w, h, |_, _| {
            image::Luma([if binary {
                if uniform01(rng) < p_fg {
                    255
                } else {
                    0
                }
            } else {
                below(rng, 256) as u8
            }])
        })
    }

    /// A binary image of a few filled rectangles (blob-like structure, unlike noise).
    fn rectangles(rng: &mut ChaCha8Rng, w: u32, h: u32) -> GrayImage {
        let mut img = GrayImage::new(w, h);
        for _ in 0..below(rng, 6) {
            let (x0, y0) = (below(rng, w.into()) as u32, below(rng, h.into()) as u32);
            let (x1, y1) = ((x0 + 1 + below(rng, w.into()) as u32).min(w), (y0 + 1 + below(rng, h.into()) as u32).min(h));
            for y in y0..y1 {
                for x in x0..x1 {
                    img.put_pixel(x, y, image::Luma([255]));
                }
            }
        }
        img
    }

    const SIZES: [(u32, u32); 9] = [(1, 1), (1, 7), (7, 1), (2, 3), (5, 5), (13, 4), (31, 17), (64, 48), (97, 3)];

    #[test]
    fn the_cast_is_imageprocs_clamp_on_every_number() {
        use imageproc::definitions::Clamp;
        let mut xs =
            vec![f32::NEG_INFINITY, -1e30, -256.0, -1.0, -0.5, -0.0, 0.0, 1e-30, 0.5, 0.999_999_9, 1.0, 127.5, 254.999_98, 255.0, 255.5, 1e30, f32::INFINITY];
        xs.extend((0..=2600).map(|i| i as f32 * 0.1 - 2.0));
        for x in xs {
            assert_eq!(clamp_u8(x), <u8 as Clamp<f32>>::clamp(x), "{x}");
        }
    }

    #[test]
    fn a_taken_buffer_is_zeroed_and_of_the_asked_length_whatever_was_given_back() {
        give(vec![7u8; 300_000]);
        give(vec![9u8; 100]); // too small to keep
        let a = take(200_000);
        assert_eq!(a.len(), 200_000);
        assert!(a.iter().all(|&v| v == 0));
        assert!(a.capacity() >= 300_000, "the spare was reused");
        give(a);
        // Larger than any spare: the largest grows.
        let b = take(500_000);
        assert_eq!((b.len(), b.iter().all(|&v| v == 0)), (500_000, true));
        // More than SPARE_KEPT given back: the rest are dropped, nothing breaks.
        for _ in 0..SPARE_KEPT + 3 {
            give(vec![1u8; 70_000]);
        }
        assert_eq!(SPARE.with(|s| s.borrow().len()), SPARE_KEPT);
        assert!(take(70_000).iter().all(|&v| v == 0));
    }

    #[test]
    fn the_polygon_fill_is_imageprocs_bit_for_bit_in_any_window() {
        let mut rng = SeedTree::new(5).stream("count/filters/test");
        let (fw, fh) = (90u32, 70u32);
        let coord = |rng: &mut ChaCha8Rng, n: u32| below(rng, u64::from(n) + 40) as i32 - 20;
        for case in 0..300 {
            // Convex quads as the counter draws (a rectangle under a homography:
            // here jittered corners), some partly off the frame; every 5th a
            // random quad (possibly self-crossing); a triangle and a degenerate one.
            let poly: Vec<Point<i32>> = match case % 5 {
                4 => (0..4).map(|_| Point::new(coord(&mut rng, fw), coord(&mut rng, fh))).collect(),
                3 if case % 2 == 1 => vec![Point::new(coord(&mut rng, fw), 5), Point::new(coord(&mut rng, fw), 5), Point::new(coord(&mut rng, fw), 40)],
                _ => {
                    let (x0, y0) = (coord(&mut rng, fw), coord(&mut rng, fh));
                    let (dx, dy) = (1 + below(&mut rng, 60) as i32, 1 + below(&mut rng, 50) as i32);
                    let j = |rng: &mut ChaCha8Rng| below(rng, 7) as i32 - 3;
                    vec![
                        Point::new(x0 + j(&mut rng), y0 + j(&mut rng)),
                        Point::new(x0 + dx + j(&mut rng), y0 + j(&mut rng)),
                        Point::new(x0 + dx + j(&mut rng), y0 + dy + j(&mut rng)),
                        Point::new(x0 + j(&mut rng), y0 + dy + j(&mut rng)),
                    ]
                }
            };
            let (x0, y0) = (below(&mut rng, u64::from(fw)) as u32, below(&mut rng, u64::from(fh)) as u32);
            let (w, h) = (1 + below(&mut rng, u64::from(fw - x0)) as u32, 1 + below(&mut rng, u64::from(fh - y0)) as u32);
            let mut ours = WindowMask { full: (fw, fh), x0, y0, img: GrayImage::from_pixel(w, h, Luma([3])) };
            let mut theirs = WindowMask { full: (fw, fh), x0, y0, img: GrayImage::from_pixel(w, h, Luma([3])) };
            fill_polygon(&mut ours, &poly, 200);
            imageproc::drawing::draw_polygon_mut(&mut theirs, &poly, Luma([200]));
            assert_eq!(ours.img, theirs.img, "case {case}: {poly:?} in window ({x0}, {y0}) {w}×{h}");
            // The whole frame as the window.
            let mut whole = WindowMask { full: (fw, fh), x0: 0, y0: 0, img: GrayImage::new(fw, fh) };
            fill_polygon(&mut whole, &poly, 9);
            assert_eq!(whole.img, imageproc::drawing::draw_polygon(&GrayImage::new(fw, fh), &poly, Luma([9])), "case {case}: {poly:?}");
        }
    }

    #[test]
    fn the_blur_is_imageprocs_bit_for_bit() {
        let mut rng = SeedTree::new(7).stream("count/filters/test");
        for &(w, h) in &SIZES {
            for sigma in [0.3f32, 0.5, 1.0, 1.7, 2.5, 4.0, 9.0] {
                for binary in [false, true] {
                    let img = random_image(&mut rng, w, h, 0.4, binary);
                    let want = imageproc::filter::gaussian_blur_f32(&img, sigma);
                    assert_eq!(gaussian_blur(&img, sigma), want, "{w}×{h} σ={sigma} binary={binary}");
                }
            }
        }
        // Blob-like input (flat stretches: the precomputed flat values, and chunks
        // that straddle an edge or the end of a row), at the counter's σ and others.
        for (w, h) in [(120, 90), (31, 40), (33, 17), (65, 70), (200, 9)] {
            for sigma in [1.5f32, 2.0, 0.4, 6.0] {
                for _ in 0..4 {
                    let img = rectangles(&mut rng, w, h);
                    assert_eq!(gaussian_blur(&img, sigma), imageproc::filter::gaussian_blur_f32(&img, sigma), "rectangles {w}×{h} σ={sigma}");
                    // Flat patches of every grey level, not only 0 and 255.
                    let level = below(&mut rng, 256) as u8;
                    let grey = GrayImage::from_fn(w, h, |x, y| image::Luma([if img.get_pixel(x, y)[0] != 0 { level } else { (x / 40 * 97) as u8 }]));
                    assert_eq!(gaussian_blur(&grey, sigma), imageproc::filter::gaussian_blur_f32(&grey, sigma), "grey rectangles {w}×{h} σ={sigma}");
                }
            }
        }
        // Uniform images of each value take only the flat path.
        for v in [0u8, 1, 127, 128, 200, 254, 255] {
            let img = GrayImage::from_pixel(70, 45, image::Luma([v]));
            assert_eq!(gaussian_blur(&img, 1.5), imageproc::filter::gaussian_blur_f32(&img, 1.5), "flat {v}");
        }
    }

    #[test]
    fn the_closing_is_imageprocs_bit_for_bit() {
        let mut rng = SeedTree::new(11).stream("count/filters/test");
        for &(w, h) in &SIZES {
            for k in [0u8, 1, 2, 3, 5, 8, 20, 255] {
                for p in [0.0, 0.05, 0.5, 0.95, 1.0] {
                    let img = random_image(&mut rng, w, h, p, true);
                    let want = imageproc::morphology::close(&img, Norm::LInf, k);
                    assert_eq!(close_linf(&img, k), want, "{w}×{h} k={k} p={p}");
                }
            }
        }
        // Structured images, and grey (nonzero = foreground) input.
        for k in [1u8, 4, 9] {
            for _ in 0..10 {
                let img = rectangles(&mut rng, 150, 110);
                assert_eq!(close_linf(&img, k), imageproc::morphology::close(&img, Norm::LInf, k), "rectangles k={k}");
                let grey = random_image(&mut rng, 40, 30, 0.0, false);
                assert_eq!(close_linf(&grey, k), imageproc::morphology::close(&grey, Norm::LInf, k), "grey k={k}");
            }
        }
        // imageproc's distance cap: 100 + 100 = 200 ≤ k = 255, so the closing is all 0.
        let img = random_image(&mut rng, 100, 100, 0.5, true);
        assert_eq!(close_linf(&img, 255), imageproc::morphology::close(&img, Norm::LInf, 255));
        assert!(close_linf(&img, 255).pixels().all(|p| p[0] == 0));
    }

    /// The old per-pixel statistics from imageproc's labels.
    fn regions_from_imageproc(img: &GrayImage) -> Vec<Region> {
        let labels = imageproc::region_labelling::connected_components(img, imageproc::region_labelling::Connectivity::Four, image::Luma([0u8]));
        let mut out: Vec<Region> = Vec::new();
        for (x, y, l) in labels.enumerate_pixels() {
            let l = l[0] as usize;
            if l == 0 {
                continue;
            }
            if out.len() < l {
                out.resize(l, Region { first: (u32::MAX, u32::MAX), area: 0, sum_x: 0, sum_y: 0, bbox: [u32::MAX, u32::MAX, 0, 0] });
            }
            let g = &mut out[l - 1];
            if g.area == 0 {
                g.first = (y, x);
            }
            g.area += 1;
            g.sum_x += u64::from(x);
            g.sum_y += u64::from(y);
            g.bbox = [g.bbox[0].min(x), g.bbox[1].min(y), g.bbox[2].max(x), g.bbox[3].max(y)];
        }
        out
    }

    #[test]
    fn the_components_are_imageprocs_in_its_order() {
        let mut rng = SeedTree::new(13).stream("count/filters/test");
        // imageproc 0.27's labelling panics on a 1 × 1 foreground image (an index
        // assertion in its union–find); ours gives the one region.
        let one = GrayImage::from_pixel(1, 1, image::Luma([255]));
        assert_eq!(regions(&one), vec![Region { first: (0, 0), area: 1, sum_x: 0, sum_y: 0, bbox: [0, 0, 0, 0] }]);
        for &(w, h) in SIZES.iter().filter(|&&(w, h)| w * h > 1) {
            for p in [0.0, 0.2, 0.45, 0.6, 0.9, 1.0] {
                let img = random_image(&mut rng, w, h, p, true);
                assert_eq!(regions(&img), regions_from_imageproc(&img), "{w}×{h} p={p}");
            }
        }
        for _ in 0..30 {
            let img = rectangles(&mut rng, 90, 70);
            assert_eq!(regions(&img), regions_from_imageproc(&img));
        }
        // A U shape: two runs in the top rows that only join at the bottom, so
        // the component's first run is not the one that reaches the last row.
        let mut u = GrayImage::new(7, 5);
        for y in 0..5 {
            for x in [1, 5] {
                u.put_pixel(x, y, image::Luma([255]));
            }
        }
        for x in 1..6 {
            u.put_pixel(x, 4, image::Luma([255]));
        }
        let r = regions(&u);
        assert_eq!(r, regions_from_imageproc(&u));
        assert_eq!(r.len(), 1);
        assert_eq!((r[0].first, r[0].area, r[0].bbox), ((0, 1), 13, [1, 0, 5, 4]));
        assert_eq!((r[0].sum_x, r[0].sum_y), (4 + 4 * 5 + (1 + 2 + 3 + 4 + 5), 2 * (1 + 2 + 3) + 5 * 4));
    }

    #[test]
    fn a_closing_fills_a_gap_narrower_than_twice_its_radius_and_keeps_a_wider_one() {
        // Two 10 × 10 squares 3 px apart in a 40 × 20 image: k = 2 bridges the gap
        // (dilation reaches 2 from each side), k = 1 does not.
        let mut img = GrayImage::new(40, 20);
        for y in 5..15 {
            for x in (5..15).chain(18..28) {
                img.put_pixel(x, y, image::Luma([255]));
            }
        }
        let bridged = close_linf(&img, 2);
        assert!((15..18).all(|x| bridged.get_pixel(x, 10)[0] == 255));
        let kept = close_linf(&img, 1);
        assert!((15..18).all(|x| kept.get_pixel(x, 10)[0] == 0));
        // The squares themselves survive both.
        assert_eq!(kept.get_pixel(5, 5)[0], 255);
        assert_eq!(bridged.get_pixel(27, 14)[0], 255);
    }
}
