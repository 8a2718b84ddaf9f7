//! The product counter (§2.4, Figures 5–6): from one colour frame that shows a
//! rack's marker, the boxes in each of the rack's compartments, counted two ways.
//!
//! Where it sits: `sim ─► observe (render) ─► count ─► stock list ─► report`. It
//! reads an image and the rack's geometry ([`RackGeometry`], from the world's
//! parameters) and uses `observe::aruco` for the marker and `observe::barcode`
//! for the labels.
//!
//! Owns: finding the rack's marker fast (`marker`: a reduced copy, corners refined
//! at full resolution), the paper's steps (b)–(h) (`blobs`; its blur, closing and
//! components in `filters`, bit-identical to imageproc's), the label counter (`labels`), the
//! rack's plane ↔ image mapping from the marker's homography (`homography`),
//! which compartments are in view, and the intermediate images (Figure 6 panels).
//! Scoring against ground truth is `score`, the only part that sees it.
//!
//! Must not: import `config`, read ground truth (`Warehouse::box_counts`, box
//! positions, label ids) while counting, read or write files, or draw random
//! numbers.

pub mod blobs;
mod filters;
pub mod flight;
pub mod grid;
pub mod homography;
pub mod labels;
pub mod marker;
pub mod score;
pub mod settings;
pub mod survey;

use image::{GrayImage, RgbImage};

use crate::observe::barcode::Code;

pub use homography::Homography;

/// What the counter knows of a rack: its face size, its compartments and where its
/// marker sits (all from the world's parameters, none from the boxes).
#[derive(Debug, Clone, PartialEq)]
pub struct RackGeometry {
    pub width_m: f64,
    pub height_m: f64,
    pub bays: usize,
    pub levels: usize,
    pub marker_side_m: f64,
    pub marker_margin_m: f64,
    /// Box label size (width, height), for the label finder's size filter.
    pub label_size_m: [f64; 2],
}

impl RackGeometry {
    pub fn from_world(w: &crate::sim::settings::WorldConfig) -> RackGeometry {
        RackGeometry {
            width_m: w.rack_width_m,
            height_m: w.rack_height_m,
            bays: w.rack_bays,
            levels: w.rack_levels,
            marker_side_m: w.marker_side_m,
            marker_margin_m: w.marker_margin_m,
            label_size_m: w.label_size_m,
        }
    }

    /// The marker's corners on the rack face, in the face frame (metres; x right
    /// from the face's left edge as seen facing it, y up from the floor), in the
    /// detector's order (clockwise from the top-left).
    pub fn marker_plane_corners(&self) -> [[f64; 2]; 4] {
        let (r, t, s) = (self.width_m - self.marker_margin_m, self.height_m - self.marker_margin_m, self.marker_side_m);
        [[r - s, t], [r, t], [r, t - s], [r - s, t - s]]
    }

    /// Compartment (bay, level)'s rectangle on the face: [x0, y0, x1, y1] (metres).
    pub fn compartment(&self, bay: usize, level: usize) -> [f64; 4] {
        let (bw, lh) = (self.width_m / self.bays as f64, self.height_m / self.levels as f64);
        [bay as f64 * bw, level as f64 * lh, (bay + 1) as f64 * bw, (level + 1) as f64 * lh]
    }

    /// The compartment holding face point `p`, if any.
    pub fn compartment_at(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        if !(p[0] >= 0.0 && p[1] >= 0.0 && p[0] < self.width_m && p[1] < self.height_m) {
            return None;
        }
        let bay = ((p[0] / self.width_m * self.bays as f64) as usize).min(self.bays - 1);
        let level = ((p[1] / self.height_m * self.levels as f64) as usize).min(self.levels - 1);
        Some((bay, level))
    }
}

/// Counter settings (`count:` section of an inventory file, see `settings`).
#[derive(Debug, Clone, PartialEq)]
pub struct CountParams {
    /// Step (e): a pixel is "box" where its chroma (max − min of R, G, B) is at least this.
    pub chroma_threshold: u8,
    /// Step (f): Gaussian blur sigma, pixels.
    pub blur_sigma_px: f32,
    /// Step (g): closing radius, in metres on the rack face (converted with the
    /// homography's scale).
    pub close_m: f64,
    /// Step (h): smallest blob, as a fraction of the smallest box front (0.10 × 0.15 m).
    pub min_blob_frac: f64,
    /// Compartment insets (metres) that leave out the shelf board at the bottom
    /// and the uprights at the sides.
    pub inset_bottom_m: f64,
    pub inset_side_m: f64,
    /// The shelving's paint (uprights, beams): pixels of these hues (±12°) and at
    /// least their saturation less 0.05 are rack, not box, in step (e). Shading
    /// scales R, G and B alike, so hue and saturation survive it.
    pub rack_paint_rgb: Vec<[u8; 3]>,
}

impl Default for CountParams {
    fn default() -> Self {
        CountParams {
            chroma_threshold: 24,
            blur_sigma_px: 1.5,
            close_m: 0.005,
            min_blob_frac: 0.3,
            inset_bottom_m: 0.035,
            inset_side_m: 0.015,
            // Blue uprights and orange beams, the usual pallet-racking colours (and
            // the renderer's).
            rack_paint_rgb: vec![[35, 75, 150], [215, 110, 35]],
        }
    }
}

/// Hue (degrees) and saturation (0–1) of an RGB colour.
pub fn hue_sat(rgb: [u8; 3]) -> (f64, f64) {
    let [r, g, b] = rgb.map(f64::from);
    let (mx, mn) = (r.max(g).max(b), r.min(g).min(b));
    if mx <= 0.0 || mx == mn {
        return (0.0, 0.0);
    }
    let d = mx - mn;
    let h = if mx == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if mx == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h, d / mx)
}

/// Smallest box front the world makes (width × height, m²), for the blob area filter.
pub const SMALLEST_BOX_FRONT_M2: f64 = 0.10 * 0.15;

/// One compartment's counts in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CompartmentCount {
    pub bay: usize,
    pub level: usize,
    /// Whether the whole compartment is inside the frame and (in a survey) not
    /// hidden by another rack (`survey::hide_occluded`); else its counts are not given.
    pub seen: bool,
    pub blobs: usize,
    pub labels: usize,
}

/// A decoded label and where it was.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelRead {
    pub code: Code,
    /// (bay, level) of the compartment its centre falls in, if any.
    pub compartment: Option<(usize, usize)>,
}

/// The intermediate images of Figure 6: (a) frame with the marker outlined, (b)
/// rack mask, (c) frame AND mask, (d) grey (chroma), (e) threshold, (f) blur,
/// (g) closing, (h) inverted with the blobs outlined.
#[derive(Debug, Clone)]
pub struct Panels {
    pub a_marker: RgbImage,
    pub b_mask: GrayImage,
    pub c_masked: RgbImage,
    pub d_gray: GrayImage,
    pub e_threshold: GrayImage,
    pub f_blur: GrayImage,
    pub g_close: GrayImage,
    pub h_blobs: RgbImage,
}

impl Panels {
    /// (file stem, image) for each panel, in order a–h.
    pub fn named(&self) -> Vec<(&'static str, image::DynamicImage)> {
        use image::DynamicImage as D;
        vec![
            ("a_marker", D::ImageRgb8(self.a_marker.clone())),
            ("b_mask", D::ImageLuma8(self.b_mask.clone())),
            ("c_masked", D::ImageRgb8(self.c_masked.clone())),
            ("d_gray", D::ImageLuma8(self.d_gray.clone())),
            ("e_threshold", D::ImageLuma8(self.e_threshold.clone())),
            ("f_blur", D::ImageLuma8(self.f_blur.clone())),
            ("g_close", D::ImageLuma8(self.g_close.clone())),
            ("h_blobs", D::ImageRgb8(self.h_blobs.clone())),
        ]
    }
}

/// What counting one rack in one frame gives.
#[derive(Debug, Clone)]
pub enum RackOutcome {
    /// The rack's marker was not detected: nothing is known (never "zero boxes").
    NotFound,
    Counted(Box<RackCount>),
}

#[derive(Debug, Clone)]
pub struct RackCount {
    pub marker_corners: [[f64; 2]; 4],
    pub homography: Homography,
    /// Bay-major: index bay · levels + level.
    pub compartments: Vec<CompartmentCount>,
    pub labels: Vec<LabelRead>,
    pub panels: Option<Panels>,
}

/// Count the boxes of the rack whose marker id is `marker_id` in `frame`.
/// `panels` keeps the intermediate images.
///
/// (a) is `marker::find_marker` (reduced-scale detection, full-resolution
/// refinement); the blob and label counters then run side by side (`rayon::join`),
/// each parallel inside too.
pub fn count_rack(frame: &RgbImage, marker_id: usize, geom: &RackGeometry, params: &CountParams, panels: bool) -> RackOutcome {
    // (a) the marker.
    let Some(corners) = marker::find_marker(frame, marker_id) else { return RackOutcome::NotFound };
    let Some(h) = Homography::from_points(&geom.marker_plane_corners(), &corners) else { return RackOutcome::NotFound };
    let (w, hgt) = frame.dimensions();
    let mut compartments = Vec::with_capacity(geom.bays * geom.levels);
    for bay in 0..geom.bays {
        for level in 0..geom.levels {
            let seen = compartment_quad(geom, &h, bay, level, 0.0, 0.0)
                .is_some_and(|q| q.iter().all(|p| p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= (w - 1) as f64 && p[1] <= (hgt - 1) as f64));
            compartments.push(CompartmentCount { bay, level, seen, blobs: 0, labels: 0 });
        }
    }
    let (blob, labels) = rayon::join(|| blobs::count_blobs(frame, &corners, geom, &h, params, panels), || labels::read_labels_rgb(frame, geom, &h));
    for (c, &n) in compartments.iter_mut().zip(&blob.per_compartment) {
        c.blobs = n;
    }
    for l in &labels {
        if let Some((bay, level)) = l.compartment {
            if let Some(c) = compartments.get_mut(bay * geom.levels + level) {
                c.labels += 1;
            }
        }
    }
    for c in compartments.iter_mut().filter(|c| !c.seen) {
        c.blobs = 0;
        c.labels = 0;
    }
    RackOutcome::Counted(Box::new(RackCount { marker_corners: corners, homography: h, compartments, labels, panels: blob.panels }))
}

/// Compartment (bay, level)'s outline in the image, inset by `bottom` and `side`
/// metres, corners in the order bottom-left, bottom-right, top-right, top-left.
pub fn compartment_quad(geom: &RackGeometry, h: &Homography, bay: usize, level: usize, bottom: f64, side: f64) -> Option<[[f64; 2]; 4]> {
    let [x0, y0, x1, y1] = geom.compartment(bay, level);
    let (x0, x1, y0) = (x0 + side, x1 - side, y0 + bottom);
    Some([h.to_image([x0, y0])?, h.to_image([x1, y0])?, h.to_image([x1, y1])?, h.to_image([x0, y1])?])
}

#[cfg(test)]
mod tests {
    use super::settings::CountConfig;
    use super::survey::{build_world, survey};
    use super::*;
    use crate::sim::settings::WorldConfig;

    fn counted(o: &RackOutcome) -> &RackCount {
        match o {
            RackOutcome::Counted(rc) => rc,
            RackOutcome::NotFound => panic!("rack not found"),
        }
    }

    #[test]
    fn a_rendered_rack_counts_as_box_counts_says_and_its_labels_round_trip() {
        let wc = WorldConfig::default();
        let world = build_world(2023, &wc).unwrap();
        let frames = survey(&world, &wc, &CountConfig::default(), &[22], Some(22), &|| {});
        let f = &frames[0];
        let rc = counted(&f.outcome);
        let truth = world.box_counts();
        for c in &rc.compartments {
            assert!(c.seen, "compartment ({}, {}) in view", c.bay, c.level);
            assert_eq!(c.labels, truth[22][c.bay][c.level], "labels in ({}, {})", c.bay, c.level);
            assert!(c.blobs >= 1 && c.blobs <= truth[22][c.bay][c.level], "blobs merge, never split here: ({}, {})", c.bay, c.level);
        }
        // Encode → render → decode: every label read is the id printed on a box of
        // this rack, in the compartment the box stands in.
        let ids: Vec<(String, (usize, usize))> = world.boxes.iter().filter(|b| b.rack == 22).map(|b| (b.stock_id(), (b.bay, b.level))).collect();
        assert_eq!(rc.labels.len(), ids.len());
        for l in &rc.labels {
            let (_, comp) = ids.iter().find(|(t, _)| *t == l.code.text).unwrap_or_else(|| panic!("{} is no box of rack 22", l.code.text));
            assert_eq!(l.compartment, Some(*comp), "{}", l.code.text);
        }
        let panels = rc.panels.as_ref().expect("panels kept for the Figure 6 rack");
        assert_eq!(panels.named().len(), 8);
        assert!(panels.b_mask.pixels().any(|p| p[0] == 255) && panels.b_mask.pixels().any(|p| p[0] == 0));
    }

    #[test]
    fn an_empty_rack_counts_zero_and_a_frame_without_its_marker_is_not_found() {
        let wc = WorldConfig { boxes: 0, ..WorldConfig::default() };
        let world = build_world(1, &wc).unwrap();
        let cfg = CountConfig { camera: settings::CountCamera { resolution_px: [1600, 1200], hfov_deg: 90.0 }, ..CountConfig::default() };
        let f = &survey(&world, &wc, &cfg, &[22], None, &|| {})[0];
        let rc = counted(&f.outcome);
        assert_eq!(rc.compartments.len(), 6);
        assert!(rc.compartments.iter().all(|c| c.seen && c.blobs == 0 && c.labels == 0), "{:?}", rc.compartments);
        // The frame shows rack 22's marker, not rack 3's; a blank frame shows none.
        assert!(matches!(count_rack(&f.image, 3, &RackGeometry::from_world(&wc), &CountParams::default(), false), RackOutcome::NotFound));
        let blank = RgbImage::from_pixel(640, 480, image::Rgb([128, 128, 128]));
        assert!(matches!(count_rack(&blank, 22, &RackGeometry::from_world(&wc), &CountParams::default(), false), RackOutcome::NotFound));
    }

    #[test]
    fn a_compartment_another_rack_hides_is_not_seen() {
        use crate::sim::geometry::Pt3;
        let wc = WorldConfig::default();
        let world = build_world(2023, &wc).unwrap();
        let geom = RackGeometry::from_world(&wc);
        let all_seen = || -> Vec<CompartmentCount> {
            (0..geom.bays).flat_map(|bay| (0..geom.levels).map(move |level| CompartmentCount { bay, level, seen: true, blobs: 2, labels: 3 })).collect()
        };
        let cfg = CountConfig::default();
        let cam = crate::sim::Camera::new(&survey::counting_camera(&cfg));
        // From rack 22's survey pose nothing is in the way.
        let eye = cam.pose(&survey::survey_pose(&world, 22, &cfg, 0.0)).center;
        let mut c = all_seen();
        survey::hide_occluded(&world, 22, &eye, &geom, &mut c);
        assert!(c.iter().all(|c| c.seen && c.blobs == 2 && c.labels == 3), "{c:?}");
        // An eye behind rack 10, on the line through its centre to the centre of
        // rack 22's compartment (0, 0): rack 10 hides that compartment.
        let r = &world.racks[22];
        let [x0, y0, x1, y1] = geom.compartment(0, 0);
        let p = r.face_base() + r.right() * ((x0 + x1) / 2.0 - geom.width_m / 2.0) + crate::sim::geometry::Vec3::z() * ((y0 + y1) / 2.0);
        let q = world.racks[10].volume().center;
        let eye = Pt3::from(q.coords + (q - p).normalize() * 3.0);
        let mut c = all_seen();
        survey::hide_occluded(&world, 22, &eye, &geom, &mut c);
        let c00 = &c[0];
        assert!(!c00.seen && c00.blobs == 0 && c00.labels == 0, "{c00:?}");
    }

    #[test]
    fn compartments_outside_the_frame_are_not_seen_and_counting_is_deterministic() {
        let wc = WorldConfig::default();
        let world = build_world(2023, &wc).unwrap();
        // A narrow lens from close up: the marker (upper right) is in view, the left bay is not.
        let cfg = CountConfig {
            standoff_m: 1.2,
            height_m: 1.5,
            camera: settings::CountCamera { resolution_px: [1600, 1200], hfov_deg: 60.0 },
            ..CountConfig::default()
        };
        let a = survey(&world, &wc, &cfg, &[22], None, &|| {});
        let rc = counted(&a[0].outcome);
        assert!(rc.compartments.iter().any(|c| !c.seen), "{:?}", rc.compartments);
        assert!(rc.compartments.iter().filter(|c| !c.seen).all(|c| c.blobs == 0 && c.labels == 0));
        let rows = score::rack_rows(22, &a[0].outcome, &a[0].truth);
        assert!(rows.iter().filter(|r| r.seen == 0).all(|r| r.blob_count.is_none() && r.label_count.is_none()), "not seen is not zero");
        let b = survey(&world, &wc, &cfg, &[22], None, &|| {});
        assert_eq!(a[0].image, b[0].image);
        assert_eq!(rc.compartments, counted(&b[0].outcome).compartments);
        assert_eq!(rc.labels, counted(&b[0].outcome).labels);
    }
}
