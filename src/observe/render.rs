//! The drone camera's view as an image: a depth-buffered rasteriser of the
//! warehouse with the same pinhole model as the projected observation, and the
//! ground-truth corners of the markers it shows.
//!
//! Owns: the scene built from a [`Warehouse`] — floor, walls and ceiling; each rack
//! as an open-front shelving unit (back panel, side panels, bay dividers, the shelf
//! boards of its levels and a top board), the boxes on the shelves with their
//! stock-id label (a real Data Matrix from `barcode`, placed by
//! `Warehouse::label_quad`) at the upper right of their front, and the 27 markers drawn from the dictionary (6 × 6 data
//! cells, a one-cell black border, a white quiet zone around it) — flat (Lambert)
//! shading from one directional light plus ambient, the rasteriser (convex
//! polygons clipped at a near plane, scanline filled at pixel centres, 1/z depth
//! test: a rack in front hides what is behind), anti-aliasing of textured faces
//! (marker and label pixels that straddle a cell edge are supersampled on an
//! n × n grid, so edges and corners carry sub-pixel information), optional sensor
//! blur and noise, and the ground truth.
//!
//! Ground truth: a marker is listed when it faces the camera, its four corners
//! project inside the image, and no rack stands between the camera and any point
//! of a 5 × 5 grid over its black square (the racks' closed sides, back and top
//! make an open-front unit hide exactly what the solid box of `sim::world` hides).
//! Corners come from `Camera::project` of the marker's world corners, in the order
//! `sim::world` gives them (clockwise from the marker's top-left).
//!
//! Pixel convention (OpenCV's, as `sim::camera`): the centre of pixel (x, y) is at
//! (x, y); a pixel covers x − ½ … x + ½.
//!
//! Must not: read or write files, keep state between frames, or draw random numbers
//! other than from the stream it is handed (and only when noise is on).
//!
//! Backed by: plain Rust for the rasteriser (a scene of ~3,000 quads needs no GPU
//! or 3-D crate; a scanline fill of flat-shaded faces is a few ms a frame),
//! `nalgebra` (via `sim::geometry`) for the camera transforms, `image` for the
//! output buffers and `imageproc::filter::gaussian_blur_f32` for the optional blur.

use image::{GrayImage, RgbImage};

use crate::rng::{self, StreamRng};
use crate::sim::camera::CameraPose;
use crate::sim::geometry::{Obb, Pose, Pt3, Vec3};
use crate::sim::{Camera, Warehouse};

use super::aruco::Dictionary;
use super::barcode::{self, Modules, LABEL_FORMAT};
use super::Detection;

/// Sensor effects, applied in this order: blur (optics / defocus), then noise.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorNoise {
    /// Gaussian blur standard deviation in pixels; 0 = off. Default 0.
    pub blur_sigma_px: f64,
    /// Additive Gaussian noise standard deviation in grey levels (0–255), drawn
    /// independently per pixel and channel; 0 = off. Default 0.
    pub noise_sigma: f64,
}

/// What the renderer draws and how.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Width of the white quiet zone around each marker's black square, in cells.
    /// Default 1 (the minimum OpenCV's docs ask for; it fits the 5 cm margin of
    /// `world.marker_margin_m`).
    pub quiet_zone_cells: f64,
    /// Supersampling grid (n × n) for textured pixels that straddle a cell edge.
    /// Default 8 (edge coverage in steps of 1/64). 1 turns anti-aliasing off.
    pub supersample: u32,
    /// Draw the boxes' stock-id labels (decodable Data Matrix symbols; clutter for
    /// the marker detector). Default on.
    pub box_labels: bool,
    pub sensor: SensorNoise,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { quiet_zone_cells: 1.0, supersample: 8, box_labels: true, sensor: SensorNoise { blur_sigma_px: 0.0, noise_sigma: 0.0 } }
    }
}

/// Quiet zone around a label's symbol, in modules (Data Matrix asks for one).
const LABEL_QUIET_MODULES: i64 = 1;
/// Albedo of the marker's black ink and white paper (matte print).
const INK: f32 = 0.08;
const PAPER: f32 = 0.92;
/// Direction towards the light (unnormalised): from above, a little from the south-west.
const LIGHT: [f64; 3] = [0.35, 0.25, 1.0];
const AMBIENT: f32 = 0.55;
const DIFFUSE: f32 = 0.45;
/// Near clipping plane (m).
const NEAR_M: f64 = 0.02;
/// Rack part sizes (m): panel, divider and shelf-board thickness.
const PANEL_M: f64 = 0.01;
const DIVIDER_M: f64 = 0.02;
const BOARD_M: f64 = 0.03;
/// Colour seen where no face covers a pixel (never inside the closed hall).
const VOID: u8 = 0;

const FLOOR_RGB: [u8; 3] = [128, 126, 120];
const WALL_RGB: [u8; 3] = [205, 203, 196];
const CEILING_RGB: [u8; 3] = [225, 225, 222];
const UPRIGHT_RGB: [u8; 3] = [35, 75, 150];
const BOARD_RGB: [u8; 3] = [215, 110, 35];
const BACK_RGB: [u8; 3] = [160, 160, 158];

/// A planar texture on a face: what colour class the point (s, t) has.
#[derive(Debug, Clone, PartialEq)]
enum Texture {
    /// An ArUco marker: (s, t) in cells from the black square's top-left, the
    /// square spanning 0 … `cells`; `code` bit r·n + c = inner cell (r, c) white.
    Marker { code: u64, inner: usize },
    /// A box label: (s, t) in modules from the label's top-left; the symbol's
    /// modules start one module (the quiet zone) in from the top-left, the rest of
    /// the label is white paper.
    Label { modules: std::sync::Arc<Modules> },
}

impl Texture {
    /// (cell id, white fraction 0/1) at texture point (s, t).
    #[inline]
    fn at(&self, s: f64, t: f64) -> (i64, f32) {
        match *self {
            Texture::Marker { code, inner } => {
                let (cs, ct) = (s.floor() as i64, t.floor() as i64);
                let n = inner as i64 + 2;
                let id = (ct + 64) * 256 + (cs + 64);
                if cs < 0 || ct < 0 || cs >= n || ct >= n {
                    return (id, 1.0); // quiet zone
                }
                if cs == 0 || ct == 0 || cs == n - 1 || ct == n - 1 {
                    return (id, 0.0); // black border ring
                }
                let bit = ((ct - 1) * inner as i64 + (cs - 1)) as u32;
                (id, (code >> bit & 1) as f32)
            }
            Texture::Label { ref modules } => {
                let (cs, ct) = (s.floor() as i64 - LABEL_QUIET_MODULES, t.floor() as i64 - LABEL_QUIET_MODULES);
                if cs < 0 || ct < 0 || cs >= modules.width as i64 || ct >= modules.height as i64 {
                    return (-1, 1.0); // paper
                }
                (ct * modules.width as i64 + cs, if modules.get(cs as usize, ct as usize) { 0.0 } else { 1.0 })
            }
        }
    }
}

/// How a face is coloured.
#[derive(Debug, Clone, PartialEq)]
enum Paint {
    /// Shaded colour, as 8-bit RGB and its luma.
    Flat { rgb: [u8; 3], gray: u8 },
    /// Textured: origin and unit axes in the world, texture units per metre, the
    /// shade factor and the black / white albedo.
    Textured { origin: Pt3, es: Vec3, et: Vec3, per_m: f64, shade: f32, dark: f32, light: f32, tex: Texture },
}

/// A convex planar polygon of the scene.
#[derive(Debug, Clone, PartialEq)]
struct Face {
    verts: Vec<Pt3>,
    /// Outward normal (the side it is seen from).
    normal: Vec3,
    paint: Paint,
}

/// A marker's place in the scene, for the ground truth.
#[derive(Debug, Clone, PartialEq)]
struct MarkerGeom {
    id: usize,
    center: Pt3,
    normal: Vec3,
    corners: [Pt3; 4],
}

/// The rasteriser and its scene for one world and camera. Build once, render many
/// frames (`&self`: frames can be rendered in parallel).
#[derive(Debug, Clone)]
pub struct Renderer {
    pub camera: Camera,
    pub opts: RenderOptions,
    faces: Vec<Face>,
    markers: Vec<MarkerGeom>,
    volumes: Vec<Obb>,
}

fn shade(n: &Vec3) -> f32 {
    let l = Vec3::new(LIGHT[0], LIGHT[1], LIGHT[2]).normalize();
    AMBIENT + DIFFUSE * n.dot(&l).max(0.0) as f32
}

fn lin(rgb: [u8; 3]) -> [f32; 3] {
    rgb.map(|c| c as f32 / 255.0)
}

fn flat(rgb: [u8; 3], n: &Vec3) -> Paint {
    let s = shade(n);
    let c = lin(rgb).map(|c| c * s);
    Paint::Flat { rgb: c.map(to_u8), gray: to_u8(luma(c)) }
}

/// ITU-R BT.601 luma, as OpenCV's `cvtColor(RGB2GRAY)`.
#[inline]
fn luma(c: [f32; 3]) -> f32 {
    0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]
}

/// The six faces of a box with centre `c`, unit axes `ax` and half extents `h`.
fn box_faces(c: &Pt3, ax: &[Vec3; 3], h: [f64; 3], rgb: [u8; 3], out: &mut Vec<Face>) {
    for k in 0..3 {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        for sign in [-1.0, 1.0] {
            let n = ax[k] * sign;
            let fc = c + n * h[k];
            let (a, b) = (ax[i] * h[i], ax[j] * h[j]);
            out.push(Face { verts: vec![fc - a - b, fc + a - b, fc + a + b, fc - a + b], normal: n, paint: flat(rgb, &n) });
        }
    }
}

/// A box given by local ranges along a rack's (right, normal, up) axes about `base`.
fn part(base: &Pt3, ax: &[Vec3; 3], x: [f64; 2], y: [f64; 2], z: [f64; 2], rgb: [u8; 3], out: &mut Vec<Face>) {
    let c = base + ax[0] * ((x[0] + x[1]) / 2.0) + ax[1] * ((y[0] + y[1]) / 2.0) + ax[2] * ((z[0] + z[1]) / 2.0);
    box_faces(&c, ax, [(x[1] - x[0]) / 2.0, (y[1] - y[0]) / 2.0, (z[1] - z[0]) / 2.0], rgb, out);
}

impl Renderer {
    /// Build the scene of `world` for `camera`, markers drawn from DICT_6X6_250.
    pub fn new(world: &Warehouse, camera: &Camera, opts: RenderOptions) -> Renderer {
        Self::with_dictionary(world, camera, opts, Dictionary::dict_6x6_250())
    }

    /// As [`Renderer::new`] with another dictionary (marker `id` → code `id`).
    pub fn with_dictionary(world: &Warehouse, camera: &Camera, opts: RenderOptions, dict: &Dictionary) -> Renderer {
        let mut faces = Vec::new();
        let [hx, hy, hz] = world.hall_m;
        // Hall: normals point inwards.
        let z = Vec3::z();
        let hall: [(Vec<Pt3>, Vec3, [u8; 3]); 6] = [
            (vec![Pt3::new(0.0, 0.0, 0.0), Pt3::new(hx, 0.0, 0.0), Pt3::new(hx, hy, 0.0), Pt3::new(0.0, hy, 0.0)], z, FLOOR_RGB),
            (vec![Pt3::new(0.0, 0.0, hz), Pt3::new(hx, 0.0, hz), Pt3::new(hx, hy, hz), Pt3::new(0.0, hy, hz)], -z, CEILING_RGB),
            (vec![Pt3::new(0.0, 0.0, 0.0), Pt3::new(hx, 0.0, 0.0), Pt3::new(hx, 0.0, hz), Pt3::new(0.0, 0.0, hz)], Vec3::y(), WALL_RGB),
            (vec![Pt3::new(0.0, hy, 0.0), Pt3::new(hx, hy, 0.0), Pt3::new(hx, hy, hz), Pt3::new(0.0, hy, hz)], -Vec3::y(), WALL_RGB),
            (vec![Pt3::new(0.0, 0.0, 0.0), Pt3::new(0.0, hy, 0.0), Pt3::new(0.0, hy, hz), Pt3::new(0.0, 0.0, hz)], Vec3::x(), WALL_RGB),
            (vec![Pt3::new(hx, 0.0, 0.0), Pt3::new(hx, hy, 0.0), Pt3::new(hx, hy, hz), Pt3::new(hx, 0.0, hz)], -Vec3::x(), WALL_RGB),
        ];
        for (verts, n, rgb) in hall {
            faces.push(Face { verts, normal: n, paint: flat(rgb, &n) });
        }
        // Racks: open-front shelving units.
        for r in &world.racks {
            let ax = [r.right(), r.normal(), Vec3::z()];
            let base = Pt3::new(r.center_xy[0], r.center_xy[1], 0.0);
            let (w2, d2, h) = (r.width_m / 2.0, r.depth_m / 2.0, r.height_m);
            part(&base, &ax, [-w2, w2], [-d2, -d2 + PANEL_M], [0.0, h], BACK_RGB, &mut faces);
            part(&base, &ax, [-w2, -w2 + PANEL_M], [-d2, d2], [0.0, h], UPRIGHT_RGB, &mut faces);
            part(&base, &ax, [w2 - PANEL_M, w2], [-d2, d2], [0.0, h], UPRIGHT_RGB, &mut faces);
            let bay_w = r.width_m / r.bays as f64;
            for k in 1..r.bays {
                let x = -w2 + k as f64 * bay_w;
                part(&base, &ax, [x - DIVIDER_M / 2.0, x + DIVIDER_M / 2.0], [-d2, d2], [0.0, h], UPRIGHT_RGB, &mut faces);
            }
            let level_h = h / r.levels as f64;
            for l in 0..r.levels {
                let z0 = l as f64 * level_h;
                part(&base, &ax, [-w2, w2], [-d2, d2], [z0, z0 + BOARD_M], BOARD_RGB, &mut faces);
            }
            part(&base, &ax, [-w2, w2], [-d2, d2], [h - BOARD_M, h], BOARD_RGB, &mut faces);
        }
        // Boxes, with their stock-id label at the upper right of the front.
        for b in &world.boxes {
            let r = &world.racks[b.rack];
            let ax = [r.right(), r.normal(), Vec3::z()];
            box_faces(&b.center, &ax, b.size_m.map(|s| s / 2.0), b.rgb, &mut faces);
            if !opts.box_labels {
                continue;
            }
            // A 6-digit id always encodes; were one refused, its box goes unlabelled.
            let Ok(modules) = barcode::encode(&b.stock_id(), LABEL_FORMAT) else { continue };
            let q = world.label_quad(b);
            let (lw, lh) = ((q[1] - q[0]).norm(), (q[3] - q[0]).norm());
            let span = (2 * LABEL_QUIET_MODULES) as f64;
            let module_m = (lh / (modules.height as f64 + span)).min(lw / (modules.width as f64 + span));
            let (es, et) = ((q[1] - q[0]) / lw, (q[3] - q[0]) / lh);
            let n = ax[1];
            let tex = Texture::Label { modules: std::sync::Arc::new(modules) };
            faces.push(Face {
                verts: q.to_vec(),
                normal: n,
                paint: Paint::Textured { origin: q[0], es, et, per_m: 1.0 / module_m, shade: shade(&n), dark: INK, light: PAPER, tex },
            });
        }
        // Markers: the quiet-zone card with the code on it.
        let mut markers = Vec::new();
        let cells = (dict.marker_size + 2) as f64;
        for m in &world.markers {
            let Some(code) = dict.code(m.id, 0) else { continue };
            let side = m.side_m;
            let es = (m.corners[1] - m.corners[0]) / side;
            let et = (m.corners[3] - m.corners[0]) / side;
            let cell = side / cells;
            let q = opts.quiet_zone_cells.max(0.0) * cell;
            let (o, s) = (m.corners[0] - es * q - et * q, side + 2.0 * q);
            let verts = vec![o, o + es * s, o + es * s + et * s, o + et * s];
            let tex = Texture::Marker { code, inner: dict.marker_size };
            let paint = Paint::Textured { origin: m.corners[0], es, et, per_m: 1.0 / cell, shade: shade(&m.normal), dark: INK, light: PAPER, tex };
            faces.push(Face { verts, normal: m.normal, paint });
            markers.push(MarkerGeom { id: m.id, center: m.center, normal: m.normal, corners: m.corners });
        }
        Renderer { camera: camera.clone(), opts, faces, markers, volumes: world.volumes.clone() }
    }

    /// The markers visible and unoccluded from `pose`, by increasing id, with their
    /// exact projected corners.
    pub fn truth(&self, pose: &Pose) -> Vec<Detection> {
        let cam = self.camera.pose(pose);
        self.markers
            .iter()
            .filter_map(|m| {
                let corners = self.facing_corners(&cam, m)?;
                if !corners.iter().all(|c| self.camera.inside(c[0], c[1], 0.0)) {
                    return None;
                }
                let (es, et) = (m.corners[1] - m.corners[0], m.corners[3] - m.corners[0]);
                let hidden = (0..25).any(|g| {
                    let p = m.corners[0] + es * ((g / 5) as f64 / 4.0) + et * ((g % 5) as f64 / 4.0);
                    self.volumes.iter().any(|v| v.hits_segment(&cam.center, &p, 1.0 - 1e-6))
                });
                (!hidden).then_some(Detection { id: m.id, corners })
            })
            .collect()
    }

    /// Every marker facing the camera with its four corners in front of it, visible
    /// or not, by increasing id (for telling a misread id from a hidden marker).
    pub fn projected(&self, pose: &Pose) -> Vec<Detection> {
        let cam = self.camera.pose(pose);
        self.markers.iter().filter_map(|m| Some(Detection { id: m.id, corners: self.facing_corners(&cam, m)? })).collect()
    }

    /// Marker `m`'s projected corners if it faces the camera and all four corners
    /// are in front of it (anywhere on the image plane).
    fn facing_corners(&self, cam: &CameraPose, m: &MarkerGeom) -> Option<[[f64; 2]; 4]> {
        if m.normal.dot(&(cam.center - m.center)) <= 0.0 {
            return None;
        }
        let mut corners = [[0.0; 2]; 4];
        for (k, c) in m.corners.iter().enumerate() {
            let p = self.camera.project(cam, c)?;
            corners[k] = [p.u, p.v];
        }
        Some(corners)
    }

    /// Rasterise the view from `pose`: per pixel, the index of the nearest face
    /// (`u32::MAX` where none is).
    fn raster(&self, pose: &Pose) -> Vec<u32> {
        let (w, h) = (self.camera.width_px as usize, self.camera.height_px as usize);
        let cam = self.camera.pose(pose);
        let rt = cam.rot.inverse();
        let (fx, fy, cx, cy) = (self.camera.fx, self.camera.fy, self.camera.cx, self.camera.cy);
        let mut inv_z = vec![0.0f32; w * h];
        let mut face_at = vec![u32::MAX; w * h];
        let mut xl = vec![0.0f64; h];
        let mut xr = vec![0.0f64; h];
        let mut poly: Vec<[f64; 3]> = Vec::with_capacity(8);
        let mut clipped: Vec<[f64; 3]> = Vec::with_capacity(8);
        for (fi, f) in self.faces.iter().enumerate() {
            // Back faces are not drawn.
            if f.normal.dot(&(cam.center - f.verts[0])) <= 0.0 {
                continue;
            }
            poly.clear();
            for v in &f.verts {
                let q = rt * (v - cam.center);
                poly.push([q.x, q.y, q.z]);
            }
            clip_near(&poly, &mut clipped);
            if clipped.len() < 3 {
                continue;
            }
            // 1/z over the image: affine in (u, v) for a plane n·X = d (camera frame).
            let n = rt * f.normal;
            let d = n.x * clipped[0][0] + n.y * clipped[0][1] + n.z * clipped[0][2];
            if d.abs() < 1e-12 {
                continue;
            }
            let (a, b) = (n.x / (fx * d), n.y / (fy * d));
            let c = (n.z - n.x * cx / fx - n.y * cy / fy) / d;
            let pts: Vec<[f64; 2]> = clipped.iter().map(|q| [fx * q[0] / q[2] + cx, fy * q[1] / q[2] + cy]).collect();
            let (ymin, ymax) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |acc, p| (acc.0.min(p[1]), acc.1.max(p[1])));
            let (xmin, xmax) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |acc, p| (acc.0.min(p[0]), acc.1.max(p[0])));
            if ymax < -0.5 || ymin > h as f64 - 0.5 || xmax < -0.5 || xmin > w as f64 - 0.5 {
                continue;
            }
            // Rows whose centre v satisfies ymin ≤ v < ymax.
            let r0 = (ymin.ceil().max(0.0)) as usize;
            let r1 = ((ymax.ceil() - 1.0).min(h as f64 - 1.0)) as i64;
            if (r1 as f64) < r0 as f64 {
                continue;
            }
            let r1 = r1 as usize;
            for r in r0..=r1 {
                xl[r] = f64::INFINITY;
                xr[r] = f64::NEG_INFINITY;
            }
            for k in 0..pts.len() {
                let (p, q) = (pts[k], pts[(k + 1) % pts.len()]);
                let (lo, hi) = if p[1] < q[1] { (p, q) } else { (q, p) };
                if hi[1] - lo[1] < 1e-12 {
                    continue;
                }
                let e0 = (lo[1].ceil().max(r0 as f64)) as usize;
                let e1 = ((hi[1].ceil() - 1.0).min(r1 as f64)) as i64;
                if e1 < e0 as i64 {
                    continue;
                }
                let slope = (hi[0] - lo[0]) / (hi[1] - lo[1]);
                for r in e0..=e1 as usize {
                    let x = lo[0] + (r as f64 - lo[1]) * slope;
                    xl[r] = xl[r].min(x);
                    xr[r] = xr[r].max(x);
                }
            }
            for r in r0..=r1 {
                if xl[r] > xr[r] {
                    continue;
                }
                let c0 = xl[r].ceil().max(0.0) as usize;
                let c1 = (xr[r].ceil() - 1.0).min(w as f64 - 1.0);
                if c1 < c0 as f64 {
                    continue;
                }
                let row = r * w;
                let base = (b * r as f64 + c) as f32;
                let a32 = a as f32;
                for col in c0..=c1 as usize {
                    let iz = base + a32 * col as f32;
                    let i = row + col;
                    if iz > inv_z[i] {
                        inv_z[i] = iz;
                        face_at[i] = fi as u32;
                    }
                }
            }
        }
        face_at
    }

    /// Colour the rasterised faces: `C` = 3 writes RGB, `C` = 1 luma.
    fn resolve<const C: usize>(&self, pose: &Pose, face_at: &[u32], out: &mut [u8]) {
        let w = self.camera.width_px as usize;
        let cam = self.camera.pose(pose);
        let rt = cam.rot.inverse();
        let ss = self.opts.supersample.max(1) as usize;
        // Per-frame image → texture maps of textured faces, made when first needed.
        let mut maps: Vec<Option<TexMap>> = vec![None; self.faces.len()];
        for (i, (&fi, px)) in face_at.iter().zip(out.chunks_exact_mut(C)).enumerate() {
            let Some(f) = self.faces.get(fi as usize) else {
                px.fill(VOID);
                continue;
            };
            match &f.paint {
                Paint::Flat { rgb, gray } => {
                    if C == 3 {
                        px.copy_from_slice(rgb);
                    } else {
                        px[0] = *gray;
                    }
                }
                Paint::Textured { origin, es, et, per_m, shade, dark, light, tex } => {
                    let map = maps[fi as usize].get_or_insert_with(|| TexMap::new(&self.camera, &cam.center, &rt, origin, es, et, *per_m));
                    let (u, v) = ((i % w) as f64, (i / w) as f64);
                    let white = textured_pixel(map, tex, u, v, ss);
                    px.fill(to_u8(shade * (dark + (light - dark) * white)));
                }
            }
        }
    }

    /// The view from `pose` in colour, and the ground-truth markers. `rng` is drawn
    /// from only when sensor noise is on.
    pub fn render_rgb(&self, pose: &Pose, rng: &mut StreamRng) -> (RgbImage, Vec<Detection>) {
        let (w, h) = (self.camera.width_px, self.camera.height_px);
        let faces = self.raster(pose);
        let mut buf = vec![0u8; 3 * faces.len()];
        self.resolve::<3>(pose, &faces, &mut buf);
        let img = RgbImage::from_raw(w, h, buf).unwrap_or_else(|| RgbImage::new(w, h));
        let img = self.apply_sensor(img, rng);
        (img, self.truth(pose))
    }

    /// The view from `pose` in grey (ITU-R BT.601 luma, as OpenCV's `cvtColor`), and
    /// the ground-truth markers. `rng` is drawn from only when sensor noise is on.
    pub fn render_gray(&self, pose: &Pose, rng: &mut StreamRng) -> (GrayImage, Vec<Detection>) {
        let (w, h) = (self.camera.width_px, self.camera.height_px);
        let faces = self.raster(pose);
        let mut buf = vec![0u8; faces.len()];
        self.resolve::<1>(pose, &faces, &mut buf);
        let img = GrayImage::from_raw(w, h, buf).unwrap_or_else(|| GrayImage::new(w, h));
        let img = self.apply_sensor(img, rng);
        (img, self.truth(pose))
    }

    fn apply_sensor<P>(&self, img: image::ImageBuffer<P, Vec<u8>>, rng: &mut StreamRng) -> image::ImageBuffer<P, Vec<u8>>
    where
        P: image::Pixel<Subpixel = u8>,
    {
        let s = &self.opts.sensor;
        let mut img = if s.blur_sigma_px > 0.0 { imageproc::filter::gaussian_blur_f32(&img, s.blur_sigma_px as f32) } else { img };
        if s.noise_sigma > 0.0 {
            for v in img.iter_mut() {
                *v = (*v as f64 + s.noise_sigma * rng::normal(rng)).round().clamp(0.0, 255.0) as u8;
            }
        }
        img
    }
}

#[inline]
fn to_u8(c: f32) -> u8 {
    (c * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Pixel (u, v) → texture (s, t): s = S·r / D·r, t = T·r / D·r with r the pixel's
/// ray in the camera frame, r = ((u − cx)/fx, (v − cy)/fy, 1).
#[derive(Debug, Clone, Copy)]
struct TexMap {
    s: [f64; 3],
    t: [f64; 3],
    d: [f64; 3],
}

impl TexMap {
    #[allow(clippy::too_many_arguments)]
    fn new(camera: &Camera, center: &Pt3, rt: &crate::sim::geometry::Rot3, origin: &Pt3, es: &Vec3, et: &Vec3, per_m: f64) -> TexMap {
        let o = rt * (origin - center);
        let (es, et) = (rt * es, rt * et);
        let n = es.cross(&et);
        let k = n.dot(&o);
        let sv = (es * k - n * es.dot(&o)) * per_m;
        let tv = (et * k - n * et.dot(&o)) * per_m;
        // Fold the pixel → ray affine map into the coefficients.
        let fold = |v: Vec3| [v.x / camera.fx, v.y / camera.fy, v.z - v.x * camera.cx / camera.fx - v.y * camera.cy / camera.fy];
        TexMap { s: fold(sv), t: fold(tv), d: fold(n) }
    }

    #[inline]
    fn at(&self, u: f64, v: f64) -> (f64, f64) {
        let d = self.d[0] * u + self.d[1] * v + self.d[2];
        ((self.s[0] * u + self.s[1] * v + self.s[2]) / d, (self.t[0] * u + self.t[1] * v + self.t[2]) / d)
    }
}

/// White fraction of pixel (u, v): exact when its footprint lies in one texture
/// cell, else the mean over an `ss` × `ss` grid of sub-pixel samples.
fn textured_pixel(map: &TexMap, tex: &Texture, u: f64, v: f64, ss: usize) -> f32 {
    let corner = |du: f64, dv: f64| {
        let (s, t) = map.at(u + du, v + dv);
        tex.at(s, t)
    };
    let c = [corner(-0.5, -0.5), corner(0.5, -0.5), corner(0.5, 0.5), corner(-0.5, 0.5)];
    if ss <= 1 || c.iter().all(|x| x.0 == c[0].0) {
        let (s, t) = map.at(u, v);
        return tex.at(s, t).1;
    }
    let mut sum = 0.0f32;
    let inv = 1.0 / ss as f64;
    for j in 0..ss {
        let dv = (j as f64 + 0.5) * inv - 0.5;
        for i in 0..ss {
            let du = (i as f64 + 0.5) * inv - 0.5;
            let (s, t) = map.at(u + du, v + dv);
            sum += tex.at(s, t).1;
        }
    }
    sum / (ss * ss) as f32
}

/// Clip a camera-frame polygon to z ≥ NEAR_M (Sutherland–Hodgman, one plane).
fn clip_near(poly: &[[f64; 3]], out: &mut Vec<[f64; 3]>) {
    out.clear();
    let n = poly.len();
    for k in 0..n {
        let (p, q) = (poly[k], poly[(k + 1) % n]);
        let (pin, qin) = (p[2] >= NEAR_M, q[2] >= NEAR_M);
        if pin {
            out.push(p);
        }
        if pin != qin {
            let t = (NEAR_M - p[2]) / (q[2] - p[2]);
            out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]), NEAR_M]);
        }
    }
}

/// Render one frame in colour with its ground truth: a one-shot convenience over
/// [`Renderer`] (which is what to use for many frames: it builds the scene once).
pub fn render_frame(world: &Warehouse, camera: &Camera, pose: &Pose, opts: &RenderOptions, rng: &mut StreamRng) -> (RgbImage, Vec<Detection>) {
    Renderer::new(world, camera, opts.clone()).render_rgb(pose, rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;
    use crate::sim::settings::CameraConfig;

    use crate::observe::test_scene::{facing_pose, world};

    #[test]
    fn marker_straight_ahead_is_drawn_where_it_projects() {
        let w = world();
        let cam = Camera::new(&crate::sim::settings::fixtures::camera());
        let r = Renderer::new(&w, &cam, RenderOptions::default());
        let pose = facing_pose(&w, 22, 1.5);
        let (img, truth) = r.render_gray(&pose, &mut SeedTree::new(0).stream("n"));
        let t = truth.iter().find(|d| d.id == 22).expect("marker 22 in the truth");
        // Inside the black border ring (half a cell in from the top-left corner): dark.
        let cell = (t.corners[1][0] - t.corners[0][0]) / 8.0;
        let (u, v) = ((t.corners[0][0] + cell * 0.5).round() as u32, (t.corners[0][1] + cell * 0.5).round() as u32);
        assert!(img.get_pixel(u, v)[0] < 40, "border ring is black");
        // In the quiet zone, half a cell outside: white.
        let (u, v) = ((t.corners[0][0] - cell * 0.5).round() as u32, (t.corners[0][1] + cell * 2.0).round() as u32);
        assert!(img.get_pixel(u, v)[0] > 150, "quiet zone is white");
        // Corner order as sim::world: clockwise from the top-left in the image.
        assert!(t.corners[0][0] < t.corners[1][0] && t.corners[0][1] < t.corners[3][1]);
    }

    #[test]
    fn marker_behind_a_rack_is_hidden_in_the_image_and_the_truth() {
        let w = world();
        let cam = Camera::new(&crate::sim::settings::fixtures::camera());
        let r = Renderer::new(&w, &cam, RenderOptions::default());
        // As in `projected`: marker 17 on the west wall, the island in between.
        let m = &w.markers[17];
        let from = Pt3::new(6.2, 7.5, m.center.z);
        let d = m.center - from;
        let pose = Pose::level(from, d.y.atan2(d.x));
        let (img, truth) = r.render_gray(&pose, &mut SeedTree::new(0).stream("n"));
        assert!(truth.iter().all(|t| t.id != 17));
        // Where marker 17 would be, the island's back panel (grey, not black/white) is drawn.
        let cp = cam.pose(&pose);
        let p = cam.project(&cp, &m.center).unwrap();
        let g = img.get_pixel(p.u.round() as u32, p.v.round() as u32)[0];
        let expect = (0.299 * 160.0 + 0.587 * 160.0 + 0.114 * 158.0) / 255.0;
        assert!(g > 60 && g < 200, "{g} (back panel luma ≈ {:.0} × shade)", expect * 255.0);
    }

    #[test]
    fn rendering_is_deterministic_and_noise_follows_the_stream() {
        let w = world();
        let cam = Camera::new(&CameraConfig { resolution_px: [160, 120], ..crate::sim::settings::fixtures::camera() });
        let pose = facing_pose(&w, 5, 2.0);
        let opts = RenderOptions { sensor: SensorNoise { blur_sigma_px: 0.8, noise_sigma: 4.0 }, ..RenderOptions::default() };
        let (a, ta) = render_frame(&w, &cam, &pose, &opts, &mut SeedTree::new(3).stream("n"));
        let (b, tb) = render_frame(&w, &cam, &pose, &opts, &mut SeedTree::new(3).stream("n"));
        assert_eq!(a, b);
        assert_eq!(ta, tb);
        let (c, _) = render_frame(&w, &cam, &pose, &opts, &mut SeedTree::new(4).stream("n"));
        assert_ne!(a, c);
        assert_eq!(a.dimensions(), (160, 120));
        // Without noise, the grey render is the colour render through OpenCV's weights.
        let r = Renderer::new(&w, &cam, RenderOptions::default());
        let (rgb, _) = r.render_rgb(&pose, &mut SeedTree::new(3).stream("n"));
        let (gray, _) = r.render_gray(&pose, &mut SeedTree::new(3).stream("n"));
        let conv = crate::observe::aruco::to_gray(&rgb);
        assert!(conv.pixels().zip(gray.pixels()).all(|(p, q)| (p[0] as i32 - q[0] as i32).abs() <= 1));
    }

    #[test]
    fn textures_and_clipping() {
        let code = 0b1u64; // inner cell (0, 0) white
        let t = Texture::Marker { code, inner: 6 };
        assert_eq!(t.at(-0.5, 3.0).1, 1.0, "quiet zone");
        assert_eq!(t.at(0.5, 3.0).1, 0.0, "border");
        assert_eq!(t.at(1.5, 1.5).1, 1.0, "cell (0,0)");
        assert_eq!(t.at(2.5, 1.5).1, 0.0, "cell (0,1)");
        let mut out = Vec::new();
        clip_near(&[[0.0, 0.0, -1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], &mut out);
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|p| p[2] >= NEAR_M - 1e-12));
    }
}
