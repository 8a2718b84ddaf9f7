//! The label counter: one decoded label = one box. Decodes every Data Matrix in
//! the rack face's bounding box (from the marker's homography) with
//! `observe::barcode` (rxing's multi-code reader), keeps those whose centre lies
//! on the rack face, and assigns each to the compartment its centre falls in
//! (through the same homography).
//!
//! Must not: see ground truth (the decoded text is reported, never checked here).

use image::GrayImage;

use super::{Homography, LabelRead, RackGeometry};
use crate::observe::barcode::{read_codes, LABEL_FORMAT};

/// Decode the labels on the rack face of `gray` (luma frame).
pub fn read_labels(gray: &GrayImage, geom: &RackGeometry, h: &Homography) -> Vec<LabelRead> {
    let (w, hgt) = gray.dimensions();
    // The rack face's bounding box in the image, clipped.
    let face = [[0.0, 0.0], [geom.width_m, 0.0], [geom.width_m, geom.height_m], [0.0, geom.height_m]];
    let Some(pts) = face.iter().map(|p| h.to_image(*p)).collect::<Option<Vec<_>>>() else { return Vec::new() };
    let x0 = pts.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min).floor().clamp(0.0, w as f64) as u32;
    let x1 = pts.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max).ceil().clamp(0.0, w as f64) as u32;
    let y0 = pts.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min).floor().clamp(0.0, hgt as f64) as u32;
    let y1 = pts.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max).ceil().clamp(0.0, hgt as f64) as u32;
    if x1 <= x0 + 1 || y1 <= y0 + 1 {
        return Vec::new();
    }
    let roi = image::imageops::crop_imm(gray, x0, y0, x1 - x0, y1 - y0).to_image();
    let mut out: Vec<LabelRead> = Vec::new();
    for mut code in read_codes(&roi, Some(&[LABEL_FORMAT])) {
        for p in &mut code.corners {
            *p = [p[0] + x0 as f64, p[1] + y0 as f64];
        }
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
