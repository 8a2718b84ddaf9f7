//! Sub-pixel corner refinement by edge lines ([`super::CornerRefinement::EdgeLines`]).
//!
//! Owns: moving the four corners of an identified marker from the polygon
//! approximation's integer pixels to where the marker's outer black-to-white
//! edges cross. Along each side, away from the corners, the grey-level profile
//! across the edge is sampled (bilinear), the dark level (inside the black border
//! ring) and the bright level (the white quiet zone outside) taken, and the edge put
//! where the area under the normalised profile says it is (exact for area-sampled
//! edges, unbiased under a symmetric blur); a straight line is fitted through those
//! points (total least squares, one round of outlier rejection), and each corner
//! is where its two sides' lines meet. Two rounds, the second around the first's
//! lines. Straight lines stay straight under a pinhole camera, so this is exact up
//! to noise for an undistorted image.
//!
//! Must not: change which markers were found or their ids; it returns `None` (the
//! caller keeps the unrefined corners) whenever the edges are not clear enough.
//!
//! Backed by plain Rust over `image::GrayImage` (a bilinear sample and a 2×2
//! eigen-problem need no crate).

use image::GrayImage;

/// Bilinear sample with the coordinates clamped to the image.
fn sample(img: &GrayImage, x: f64, y: f64) -> f64 {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    // Clamped to ≥ 0 (a NaN stays NaN and casts to 0 either way): the cast's
    // truncation is the floor, without a libm call per sample.
    let (x0, y0) = (x as usize, y as usize);
    bilinear(img, (x0, (x0 + 1).min(w - 1), x - x0 as f64), (y0, (y0 + 1).min(h - 1), y - y0 as f64))
}

/// [`sample`] at a point with 0 ≤ x < w − 1 and 0 ≤ y < h − 1 (the caller
/// checks), where its clamps change nothing: the same value.
#[inline(always)]
fn sample_inside(img: &GrayImage, x: f64, y: f64) -> f64 {
    let (x0, y0) = (x as usize, y as usize);
    bilinear(img, (x0, x0 + 1, x - x0 as f64), (y0, y0 + 1, y - y0 as f64))
}

/// The pixels at columns `x0`, `x1` and rows `y0`, `y1` weighted by the
/// fractions `fx` and `fy`: each column pair along x, then the two rows along y.
#[inline(always)]
fn bilinear(img: &GrayImage, (x0, x1, fx): (usize, usize, f64), (y0, y1, fy): (usize, usize, f64)) -> f64 {
    let (raw, w) = (img.as_raw(), img.width() as usize);
    let p = |xx: usize, yy: usize| raw[yy * w + xx] as f64;
    let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
    let bot = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
    top * (1.0 - fy) + bot * fy
}

/// A line `n · p = d` with unit normal `n`.
#[derive(Debug, Clone, Copy)]
struct Line {
    n: [f64; 2],
    d: f64,
}

fn intersect(a: &Line, b: &Line) -> Option<[f64; 2]> {
    let det = a.n[0] * b.n[1] - a.n[1] * b.n[0];
    if det.abs() < 1e-9 {
        return None;
    }
    Some([(a.d * b.n[1] - b.d * a.n[1]) / det, (a.n[0] * b.d - b.n[0] * a.d) / det])
}

/// Total-least-squares line through points, or `None` for fewer than 3.
fn fit_line(pts: &[[f64; 2]]) -> Option<Line> {
    if pts.len() < 3 {
        return None;
    }
    let m = pts.len() as f64;
    let (cx, cy) = (pts.iter().map(|p| p[0]).sum::<f64>() / m, pts.iter().map(|p| p[1]).sum::<f64>() / m);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Normal = eigenvector of the smaller eigenvalue of the scatter matrix.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy); // direction of the larger one
    let n = [-theta.sin(), theta.cos()];
    Some(Line { n, d: n[0] * cx + n[1] * cy })
}

/// Edge points along side `a → b`, the outside being `out` (unit normal). `cell_a`
/// and `cell_b` are the border-ring widths (px) at the two ends.
fn edge_points(img: &GrayImage, a: [f64; 2], b: [f64; 2], out: [f64; 2], cell_a: f64, cell_b: f64, shift: f64) -> Vec<[f64; 2]> {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let e = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
    let mut pts = Vec::new();
    let mut prof: Vec<f64> = Vec::new();
    let step = 0.5;
    let mut t = 0.0;
    while t <= len {
        let f = t / len;
        let cell = cell_a * (1.0 - f) + cell_b * f;
        // Keep clear of the corners, where the neighbouring side's edge is in the profile.
        let margin = 0.8 * cell + 1.0;
        if t < margin || t > len - margin {
            t += step;
            continue;
        }
        let base = [a[0] + e[0] * t + out[0] * shift, a[1] + e[1] * t + out[1] * shift];
        // Profile across the edge, from inside the black ring to inside the quiet zone,
        // sampled at bin centres.
        let reach = 0.7 * cell;
        let bins = ((2.0 * reach) / 0.125).ceil().max(8.0) as usize;
        let ds = 2.0 * reach / bins as f64;
        let at = |i: usize| {
            let s = -reach + (i as f64 + 0.5) * ds;
            (base[0] + out[0] * s, base[1] + out[1] * s)
        };
        prof.clear();
        // The sample points lie on a line, in order, so the first and the last
        // bound them all (each coordinate is a monotone function of i). When both
        // are inside [0, w − 1) × [0, h − 1), no clamp changes a coordinate and
        // every bilinear neighbour exists: the same arithmetic without the clamps.
        let ((fx, fy), (lx, ly)) = (at(0), at(bins - 1));
        let (wl, hl) = (f64::from(img.width()) - 1.0, f64::from(img.height()) - 1.0);
        if fx.min(lx) >= 0.0 && fx.max(lx) < wl && fy.min(ly) >= 0.0 && fy.max(ly) < hl {
            prof.extend((0..bins).map(|i| {
                let (x, y) = at(i);
                sample_inside(img, x, y)
            }));
        } else {
            prof.extend((0..bins).map(|i| {
                let (x, y) = at(i);
                sample(img, x, y)
            }));
        }
        // Plateau levels from the outer quarter at each end.
        let q = (bins / 6).max(1);
        let dark = prof[..q].iter().sum::<f64>() / q as f64;
        let bright = prof[bins - q..].iter().sum::<f64>() / q as f64;
        if bright - dark < 12.0 {
            t += step;
            continue;
        }
        // Area estimator: for a step at e, the normalised profile is 0 before e and 1
        // after, so e = end − ∫ profile. Exact for area-sampled (anti-aliased) edges
        // and unchanged by a symmetric blur, unlike a threshold crossing.
        let area: f64 = prof.iter().map(|&v| ((v - dark) / (bright - dark)).clamp(0.0, 1.0)).sum::<f64>() * ds;
        let e = reach - area;
        if e.abs() < 0.6 * reach {
            pts.push([base[0] + out[0] * e, base[1] + out[1] * e]);
        }
        t += step;
    }
    pts
}

/// Refine the corners of a marker `cells` cells wide (border included), corners in
/// clockwise image order. `None` if any side lacks a clear edge or a corner would
/// move implausibly far.
pub fn refine_corners(img: &GrayImage, corners: &[[f64; 2]; 4], cells: f64) -> Option<[[f64; 2]; 4]> {
    if img.width() < 2 || img.height() < 2 {
        return None;
    }
    let side = |c: &[[f64; 2]; 4], i: usize| ((c[i][0] - c[(i + 1) % 4][0]).powi(2) + (c[i][1] - c[(i + 1) % 4][1]).powi(2)).sqrt();
    let mut cur = *corners;
    let mean_cell = (0..4).map(|i| side(corners, i)).sum::<f64>() / (4.0 * cells);
    for round in 0..2 {
        let centre = [cur.iter().map(|c| c[0]).sum::<f64>() / 4.0, cur.iter().map(|c| c[1]).sum::<f64>() / 4.0];
        let mut lines = [Line { n: [0.0, 0.0], d: 0.0 }; 4];
        for i in 0..4 {
            let (a, b) = (cur[i], cur[(i + 1) % 4]);
            let len = side(&cur, i);
            if len < 4.0 {
                return None;
            }
            let e = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
            let mut out = [e[1], -e[0]];
            let m = [(a[0] + b[0]) / 2.0 - centre[0], (a[1] + b[1]) / 2.0 - centre[1]];
            if out[0] * m[0] + out[1] * m[1] < 0.0 {
                out = [-out[0], -out[1]];
            }
            // The border ring's width at each end: the neighbouring sides' cell size.
            let cell_a = side(&cur, (i + 3) % 4) / cells;
            let cell_b = side(&cur, (i + 1) % 4) / cells;
            // Unrefined corners are the centres of the outermost dark pixels, half a
            // pixel inside the edge: look half a pixel further out in the first round.
            let shift = if round == 0 { 0.5 } else { 0.0 };
            let pts = edge_points(img, a, b, out, cell_a, cell_b, shift);
            let line = fit_line(&pts)?;
            // One round of outlier rejection.
            let res: Vec<f64> = pts.iter().map(|p| (line.n[0] * p[0] + line.n[1] * p[1] - line.d).abs()).collect();
            let mut sorted = res.clone();
            sorted.sort_by(f64::total_cmp);
            let cut = (3.0 * sorted[sorted.len() / 2]).max(0.3);
            let kept: Vec<[f64; 2]> = pts.iter().zip(&res).filter(|(_, &r)| r <= cut).map(|(p, _)| *p).collect();
            lines[i] = fit_line(&kept)?;
        }
        let mut next = cur;
        for (i, c) in next.iter_mut().enumerate() {
            *c = intersect(&lines[(i + 3) % 4], &lines[i])?;
        }
        cur = next;
    }
    let limit = (0.6 * mean_cell).max(1.5);
    for (a, b) in cur.iter().zip(corners) {
        if ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() > limit {
            return None;
        }
    }
    Some(cur)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn the_unclamped_sample_is_the_clamped_one_inside() {
        let img = GrayImage::from_fn(37, 23, |x, y| Luma([((x * 53 + y * 29) % 256) as u8]));
        let mut rng = crate::rng::SeedTree::new(17).stream("aruco/refine/test");
        let mut n = 0;
        for _ in 0..20_000 {
            let (u, v) = (crate::rng::uniform01(&mut rng), crate::rng::uniform01(&mut rng));
            let (x, y) = (u * 36.0, v * 22.0);
            if x < 36.0 && y < 22.0 {
                assert_eq!(sample_inside(&img, x, y).to_bits(), sample(&img, x, y).to_bits(), "({x}, {y})");
                n += 1;
            }
        }
        // Integer coordinates and the last inside pixels.
        for (x, y) in [(0.0, 0.0), (35.0, 21.0), (35.999_999, 21.999_999), (17.0, 0.5)] {
            assert_eq!(sample_inside(&img, x, y).to_bits(), sample(&img, x, y).to_bits(), "({x}, {y})");
        }
        assert!(n > 19_000);
    }

    #[test]
    fn line_fit_and_intersection() {
        let l1 = fit_line(&[[0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]).unwrap();
        let l2 = fit_line(&[[2.0, 0.0], [2.0, 1.0], [2.0, 5.0]]).unwrap();
        let p = intersect(&l1, &l2).unwrap();
        assert!((p[0] - 2.0).abs() < 1e-9 && (p[1] - 1.0).abs() < 1e-9, "{p:?}");
        assert!(fit_line(&[[0.0, 0.0], [1.0, 1.0]]).is_none());
        assert!(intersect(&l1, &l1).is_none());
    }

    #[test]
    fn refines_an_anti_aliased_dark_square_to_a_few_hundredths_of_a_pixel() {
        // A dark square (8 "cells" of 4 px) from x, y = 10.3 … 42.3 on white, with
        // exact area coverage on its edge pixels (pixel p spans p − 0.5 … p + 0.5).
        let (lo, hi) = (10.3, 42.3);
        let cov = |p: f64| ((p + 0.5).min(hi) - (p - 0.5).max(lo)).clamp(0.0, 1.0);
        let img = GrayImage::from_fn(56, 56, |x, y| {
            let c = cov(x as f64) * cov(y as f64);
            Luma([(230.0 - 200.0 * c).round() as u8])
        });
        let rough = [[11.0, 11.0], [42.0, 11.0], [42.0, 42.0], [11.0, 42.0]];
        let r = refine_corners(&img, &rough, 8.0).unwrap();
        let truth = [[lo, lo], [hi, lo], [hi, hi], [lo, hi]];
        for (a, b) in r.iter().zip(&truth) {
            let e = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            assert!(e < 0.03, "corner {a:?} vs {b:?}: {e}");
        }
        // No edge at all: refusal, not a guess.
        assert!(refine_corners(&GrayImage::from_pixel(56, 56, Luma([128])), &rough, 8.0).is_none());
    }
}
