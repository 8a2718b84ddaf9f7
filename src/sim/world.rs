//! The warehouse of §2.1: a hall, 27 racks of 6 compartments around the walls and
//! in the centre, one 20 cm ArUco marker at the upper-right corner of each rack
//! (ids counter-clockwise), and boxes on the shelves.
//!
//! # The `paper` layout
//!
//! Seen from above (x east, y north), ids run counter-clockwise:
//!
//! ```text
//!   y=15 ┌──13──12──11──10──┐
//!        14                 │   NW: one rack across the corner (135° to both walls)
//!        15                 9   NE: 90° corner (north racks run into it)
//!        16      24 21      8
//!        17      25 22      7   centre: 3 back-to-back pairs; 21–23 face east,
//!        18      26 23      6           24–26 face west
//!        19                 5
//!        20                 4   SE: one rack across the corner (135°)
//!   y=0  └──0───1───2───3───┘   SW: 90° corner (south racks run into it)
//!       x=0                x=10
//! ```
//!
//! South wall 4 racks, south-east corner 1, east wall 5, north wall 4, north-west
//! corner 1, west wall 6, centre 6: 27 racks. The drawing shows the centre row
//! along y (`world.island_faces: x`, its faces look east and west);
//! `island_faces: y` turns it to a row along x whose faces look south (21–23, west
//! to east) and north (24–26, east to west). The paper says only "in the center". Racks are evenly spaced along each
//! wall segment; the corner racks stand with their back's two ends on the two
//! walls. With the default 1.5 × 0.5 × 2.0 m racks every aisle is ≥ 0.5 m and the
//! centre island leaves ≥ 3.9 m to the walls. Other hall or rack sizes scale the
//! same arrangement; [`check_layout`] says when it no longer fits.
//!
//! A rack is modelled as a solid box (its volume hides what is behind it); the
//! marker sits 2 mm in front of the rack face. "Upper right" is as seen by a
//! viewer facing the rack.

use crate::rng::{self, StreamRng};
use crate::sim::settings::{IslandFaces, WorldConfig};

use super::geometry::{footprints_overlap, Obb, Pt3, Vec3};

/// Distance of the marker plane in front of the rack face.
const MARKER_STANDOFF_M: f64 = 0.002;
/// Minimum free gap between neighbouring racks along a wall.
const MIN_GAP_M: f64 = 0.2;
/// Aisle left between a corner rack and the next rack along the wall.
const CORNER_AISLE_M: f64 = 0.5;
/// Pitch between the back-to-back pairs of the centre island, beyond the rack width.
const ISLAND_GAP_M: f64 = 0.5;
/// Shelf board thickness (boxes stand on it).
const SHELF_M: f64 = 0.03;

/// A rack: a solid box on the floor with its front face towards `normal`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rack {
    pub id: usize,
    /// Floor-plan centre (x, y) of the footprint.
    pub center_xy: [f64; 2],
    /// Direction the front face looks, degrees CCW from +x.
    pub facing_deg: f64,
    pub width_m: f64,
    pub depth_m: f64,
    pub height_m: f64,
    pub bays: usize,
    pub levels: usize,
}

impl Rack {
    /// Outward normal of the front face.
    pub fn normal(&self) -> Vec3 {
        let a = self.facing_deg.to_radians();
        Vec3::new(a.cos(), a.sin(), 0.0)
    }

    /// "Right" along the face, as seen by a viewer facing the rack.
    pub fn right(&self) -> Vec3 {
        (-self.normal()).cross(&Vec3::z())
    }

    /// The rack's volume (axes: right, normal, up).
    pub fn volume(&self) -> Obb {
        Obb {
            center: Pt3::new(self.center_xy[0], self.center_xy[1], self.height_m / 2.0),
            axes: [self.right(), self.normal(), Vec3::z()],
            half: [self.width_m / 2.0, self.depth_m / 2.0, self.height_m / 2.0],
        }
    }

    /// Centre of the front face at floor level.
    pub fn face_base(&self) -> Pt3 {
        Pt3::new(self.center_xy[0], self.center_xy[1], 0.0) + self.normal() * (self.depth_m / 2.0)
    }
}

/// A square ArUco marker. Corners are in OpenCV order: clockwise from the
/// top-left as the marker is seen upright from the front.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub id: usize,
    pub rack: usize,
    pub center: Pt3,
    pub normal: Vec3,
    pub side_m: f64,
    pub corners: [Pt3; 4],
}

/// A box on a shelf (ground truth for the counting pipeline and the renderer).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxItem {
    pub rack: usize,
    pub bay: usize,
    pub level: usize,
    /// Centre of the box's volume.
    pub center: Pt3,
    /// Extents along the rack's (right, normal, up) axes.
    pub size_m: [f64; 3],
    pub rgb: [u8; 3],
    /// Position in its compartment, 0 = leftmost as seen facing the rack.
    pub slot: usize,
}

/// Margin between a label and its box's top and right edges.
pub const LABEL_MARGIN_M: f64 = 0.01;

impl BoxItem {
    /// The stock id printed on the box's label. All fields zero-based, as in
    /// `Warehouse::box_counts` and `counts.csv`: rack (= its marker id), bay (0 =
    /// left, facing the rack), level (0 = bottom), slot (0 = leftmost in the
    /// compartment). Compact form, 6 digits `RRBLSS` (rack 07, bay 2, level 1,
    /// slot 03 → `072103`), when every field fits (rack < 100, bay and level < 10,
    /// slot < 100), so the label fits the smallest Data Matrix (10 × 10 modules);
    /// otherwise `RR-BB-LL-SSS` with more digits as needed.
    pub fn stock_id(&self) -> String {
        if self.rack < 100 && self.bay < 10 && self.level < 10 && self.slot < 100 {
            format!("{:02}{}{}{:02}", self.rack, self.bay, self.level, self.slot)
        } else {
            format!("{:02}-{:02}-{:02}-{:03}", self.rack, self.bay, self.level, self.slot)
        }
    }
}

/// The whole warehouse.
#[derive(Debug, Clone, PartialEq)]
pub struct Warehouse {
    pub hall_m: [f64; 3],
    pub racks: Vec<Rack>,
    pub markers: Vec<Marker>,
    pub boxes: Vec<BoxItem>,
    /// Rack volumes, cached for ray casts.
    pub volumes: Vec<Obb>,
    /// Box label size (width, height), `world.label_size_m`.
    pub label_size_m: [f64; 2],
}

impl Warehouse {
    /// Build the warehouse. Racks and markers follow the layout exactly; box sizes,
    /// colours and shelf assignment are drawn from `rng`.
    pub fn build(cfg: &WorldConfig, rng: &mut StreamRng) -> Result<Warehouse, String> {
        let racks = layout(cfg)?;
        let markers = racks.iter().map(|r| marker_for(r, cfg)).collect();
        let boxes = place_boxes(&racks, cfg.boxes, rng)?;
        let volumes = racks.iter().map(Rack::volume).collect();
        Ok(Warehouse { hall_m: cfg.hall_m, racks, markers, boxes, volumes, label_size_m: cfg.label_size_m })
    }

    /// The label of `b`: its four corners (top-left, top-right, bottom-right,
    /// bottom-left as seen facing the box), 1 mm in front of the box's front, its
    /// top-right corner [`LABEL_MARGIN_M`] from the front's top and right edges
    /// (§2.1: "attached to the upper right corner of each box"). A label larger
    /// than the front (less the margins) is scaled down, keeping its aspect.
    pub fn label_quad(&self, b: &BoxItem) -> [Pt3; 4] {
        let r = &self.racks[b.rack];
        let (u, n, z) = (r.right(), r.normal(), Vec3::z());
        let [lw, lh] = self.label_size_m;
        let m = LABEL_MARGIN_M.min(0.25 * b.size_m[0].min(b.size_m[2]));
        let k = ((b.size_m[0] - 2.0 * m) / lw).min((b.size_m[2] - 2.0 * m) / lh).min(1.0);
        let (lw, lh) = (lw * k, lh * k);
        let tr = b.center + n * (b.size_m[1] / 2.0 + 0.001) + u * (b.size_m[0] / 2.0 - m) + z * (b.size_m[2] / 2.0 - m);
        let tl = tr - u * lw;
        [tl, tr, tr - z * lh, tl - z * lh]
    }

    /// Number of boxes per (rack, bay, level) compartment.
    pub fn box_counts(&self) -> Vec<Vec<Vec<usize>>> {
        let mut out: Vec<Vec<Vec<usize>>> = self.racks.iter().map(|r| vec![vec![0; r.levels]; r.bays]).collect();
        for b in &self.boxes {
            out[b.rack][b.bay][b.level] += 1;
        }
        out
    }

    /// Whether a point is inside the hall and outside every rack, keeping `clearance`.
    pub fn is_free(&self, p: &Pt3, clearance: f64) -> bool {
        let [hx, hy, hz] = self.hall_m;
        if p.x < clearance || p.y < clearance || p.z < clearance || p.x > hx - clearance || p.y > hy - clearance || p.z > hz - clearance {
            return false;
        }
        !self.volumes.iter().any(|v| v.inflated(clearance).contains(p))
    }

    /// Whether the segment from `a` to `b` (excluding its last `1e-6`) passes through a rack.
    pub fn occluded(&self, a: &Pt3, b: &Pt3) -> bool {
        self.volumes.iter().any(|v| v.hits_segment(a, b, 1.0 - 1e-6))
    }
}

/// Number of markers (= racks) the configured layout has.
pub fn marker_count(_cfg: &WorldConfig) -> usize {
    // `paper` is the only layout: one marker per rack.
    PAPER_RACKS
}

/// Racks (and markers) in the `paper` layout (§2.1).
pub const PAPER_RACKS: usize = 27;

/// Whether the configured racks fit the hall in the configured layout.
pub fn check_layout(cfg: &WorldConfig) -> Result<(), String> {
    layout(cfg).map(|_| ())
}

/// Evenly spaced centres of `n` racks of width `w` along `[a, b]`.
fn spread(a: f64, b: f64, n: usize, w: f64, wall: &str) -> Result<Vec<f64>, String> {
    let pitch = (b - a) / n as f64;
    if pitch < w + MIN_GAP_M {
        return Err(format!(
            "the paper layout puts {n} racks along the {wall} wall in {:.2} m, but {n} racks of {w} m with {MIN_GAP_M} m gaps need {:.2} m; enlarge world.hall_m or reduce world.rack_width_m",
            b - a,
            n as f64 * (w + MIN_GAP_M)
        ));
    }
    Ok((0..n).map(|i| a + pitch * (i as f64 + 0.5)).collect())
}

/// The rack placements of the configured layout, ids in counter-clockwise order.
fn layout(cfg: &WorldConfig) -> Result<Vec<Rack>, String> {
    let [hx, hy, _] = cfg.hall_m;
    let (w, d) = (cfg.rack_width_m, cfg.rack_depth_m);
    let cut = (w + d) * std::f64::consts::FRAC_1_SQRT_2 + CORNER_AISLE_M;
    let mut placements: Vec<([f64; 2], f64)> = Vec::with_capacity(27);

    // South wall, west → east, facing north.
    for x in spread(0.0, hx - cut, 4, w, "south")? {
        placements.push(([x, d / 2.0], 90.0));
    }
    // South-east corner, facing north-west.
    let s = std::f64::consts::FRAC_1_SQRT_2 * (w + d) / 2.0;
    placements.push(([hx - s, s], 135.0));
    // East wall, south → north, facing west.
    for y in spread(cut, hy - d, 5, w, "east")? {
        placements.push(([hx - d / 2.0, y], 180.0));
    }
    // North wall, east → west, facing south.
    for x in spread(cut, hx, 4, w, "north")?.into_iter().rev() {
        placements.push(([x, hy - d / 2.0], 270.0));
    }
    // North-west corner, facing south-east.
    placements.push(([s, hy - s], 315.0));
    // West wall, north → south, facing east.
    for y in spread(d, hy - cut, 6, w, "west")?.into_iter().rev() {
        placements.push(([d / 2.0, y], 0.0));
    }
    // Centre island: 3 back-to-back pairs, ids counter-clockwise around it.
    let pitch = w + ISLAND_GAP_M;
    let along: Vec<f64> = (0..3).map(|k| (k as f64 - 1.0) * pitch).collect();
    match cfg.island_faces {
        IslandFaces::X => {
            // A row along y: the east faces south → north, then the west faces north → south.
            for &o in &along {
                placements.push(([hx / 2.0 + d / 2.0, hy / 2.0 + o], 0.0));
            }
            for &o in along.iter().rev() {
                placements.push(([hx / 2.0 - d / 2.0, hy / 2.0 + o], 180.0));
            }
        }
        IslandFaces::Y => {
            // A row along x: the south faces west → east, then the north faces east → west.
            for &o in &along {
                placements.push(([hx / 2.0 + o, hy / 2.0 - d / 2.0], 270.0));
            }
            for &o in along.iter().rev() {
                placements.push(([hx / 2.0 + o, hy / 2.0 + d / 2.0], 90.0));
            }
        }
    }

    let racks: Vec<Rack> = placements
        .into_iter()
        .enumerate()
        .map(|(id, (center_xy, facing_deg))| Rack {
            id,
            center_xy,
            facing_deg,
            width_m: w,
            depth_m: d,
            height_m: cfg.rack_height_m,
            bays: cfg.rack_bays,
            levels: cfg.rack_levels,
        })
        .collect();

    // Every rack inside the hall, no two overlapping (back-to-back pairs touch).
    let vols: Vec<Obb> = racks.iter().map(Rack::volume).collect();
    for (i, v) in vols.iter().enumerate() {
        for c in v.corners() {
            if c.x < -1e-9 || c.y < -1e-9 || c.x > hx + 1e-9 || c.y > hy + 1e-9 {
                return Err(format!("rack {i} of the paper layout does not fit inside the {hx} x {hy} m hall; enlarge world.hall_m or shrink the racks"));
            }
        }
        for (j, u) in vols.iter().enumerate().skip(i + 1) {
            if footprints_overlap(v, u) {
                return Err(format!("racks {i} and {j} of the paper layout overlap; enlarge world.hall_m or shrink the racks"));
            }
        }
    }
    Ok(racks)
}

fn marker_for(r: &Rack, cfg: &WorldConfig) -> Marker {
    let s = cfg.marker_side_m;
    let (u, n, z) = (r.right(), r.normal(), Vec3::z());
    let center =
        r.face_base() + n * MARKER_STANDOFF_M + u * (r.width_m / 2.0 - cfg.marker_margin_m - s / 2.0) + z * (r.height_m - cfg.marker_margin_m - s / 2.0);
    let h = s / 2.0;
    let corners = [center - u * h + z * h, center + u * h + z * h, center + u * h - z * h, center - u * h - z * h];
    Marker { id: r.id, rack: r.id, center, normal: n, side_m: s, corners }
}

/// Cardboard browns and a few printed colours.
const BOX_COLOURS: [[u8; 3]; 8] =
    [[176, 132, 84], [196, 154, 108], [150, 111, 70], [210, 180, 140], [70, 110, 170], [180, 60, 50], [90, 140, 80], [220, 200, 90]];

/// Narrowest and widest box (along the shelf), and the gap left between boxes.
const BOX_WIDTH_M: [f64; 2] = [0.10, 0.24];
const BOX_GAP_M: f64 = 0.02;

/// Distribute `n` boxes over the compartments: one per compartment first (in a
/// random order, while boxes last), then each further box into a random
/// compartment that still has room for it. Fails if the shelves run out of room.
fn place_boxes(racks: &[Rack], n: usize, rng: &mut StreamRng) -> Result<Vec<BoxItem>, String> {
    struct Slot {
        rack: usize,
        bay: usize,
        level: usize,
        used_w: f64,
        items: Vec<(f64, f64, f64, [u8; 3])>,
    }
    let mut slots: Vec<Slot> = Vec::new();
    for r in racks {
        for bay in 0..r.bays {
            for level in 0..r.levels {
                slots.push(Slot { rack: r.id, bay, level, used_w: 0.0, items: Vec::new() });
            }
        }
    }
    let room = |s: &Slot| racks[s.rack].width_m / racks[s.rack].bays as f64 - s.used_w;
    let draw_box = |rng: &mut StreamRng, r: &Rack| {
        let bay_w = r.width_m / r.bays as f64;
        let level_h = r.height_m / r.levels as f64;
        let w = rng::uniform(rng, BOX_WIDTH_M[0], BOX_WIDTH_M[1]).min(bay_w - BOX_GAP_M);
        let dpt = rng::uniform(rng, 0.2, 0.45).min(r.depth_m * 0.9);
        let h = rng::uniform(rng, 0.15, 0.55).min((level_h - SHELF_M) * 0.85);
        let rgb = BOX_COLOURS[rng::below(rng, BOX_COLOURS.len() as u64) as usize];
        (w, dpt, h, rgb)
    };
    let mut order: Vec<usize> = (0..slots.len()).collect();
    rng::shuffle(rng, &mut order);
    let mut placed = 0usize;
    while placed < n {
        let si = if placed < slots.len() {
            order[placed]
        } else {
            let open: Vec<usize> = (0..slots.len()).filter(|&i| room(&slots[i]) >= BOX_WIDTH_M[0] + BOX_GAP_M).collect();
            if open.is_empty() {
                return Err(format!("the shelves hold only {placed} boxes, fewer than world.boxes = {n}; lower world.boxes or enlarge the racks"));
            }
            open[rng::below(rng, open.len() as u64) as usize]
        };
        let r = &racks[slots[si].rack];
        let mut b = draw_box(rng, r);
        b.0 = b.0.min(room(&slots[si]) - BOX_GAP_M);
        if b.0 < BOX_WIDTH_M[0] - 1e-12 {
            return Err(format!(
                "a compartment of {:.2} m is too narrow for a {} m box; enlarge world.rack_width_m or reduce world.rack_bays",
                r.width_m / r.bays as f64,
                BOX_WIDTH_M[0]
            ));
        }
        slots[si].used_w += b.0 + BOX_GAP_M;
        slots[si].items.push(b);
        placed += 1;
    }
    let mut out = Vec::with_capacity(placed);
    for s in &slots {
        let r = &racks[s.rack];
        let (u, nrm) = (r.right(), r.normal());
        let bay_w = r.width_m / r.bays as f64;
        let level_h = r.height_m / r.levels as f64;
        let back = Pt3::new(r.center_xy[0], r.center_xy[1], 0.0) - nrm * (r.depth_m / 2.0);
        let mut a = -r.width_m / 2.0 + s.bay as f64 * bay_w + BOX_GAP_M / 2.0;
        for (slot, &(w, dpt, h, rgb)) in s.items.iter().enumerate() {
            let center = back + u * (a + w / 2.0) + nrm * (r.depth_m - dpt / 2.0 - 0.01) + Vec3::z() * (s.level as f64 * level_h + SHELF_M + h / 2.0);
            out.push(BoxItem { rack: s.rack, bay: s.bay, level: s.level, center, size_m: [w, dpt, h], rgb, slot });
            a += w + BOX_GAP_M;
        }
    }
    out.sort_by_key(|b| (b.rack, b.bay, b.level, b.slot));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;

    fn default_world() -> WorldConfig {
        crate::sim::settings::fixtures::world()
    }

    fn build() -> Warehouse {
        Warehouse::build(&default_world(), &mut SeedTree::new(1).stream("world")).unwrap()
    }

    #[test]
    fn twenty_seven_racks_and_markers_with_ids_in_order() {
        let w = build();
        assert_eq!(w.racks.len(), 27);
        assert_eq!(w.markers.len(), 27);
        for (i, m) in w.markers.iter().enumerate() {
            assert_eq!(m.id, i);
            assert_eq!(m.rack, i);
        }
        assert_eq!(marker_count(&default_world()), 27);
    }

    #[test]
    fn walls_and_corners_as_documented() {
        let w = build();
        let facing: Vec<f64> = w.racks.iter().map(|r| r.facing_deg).collect();
        assert!(facing[0..4].iter().all(|&f| f == 90.0), "south wall faces north");
        assert_eq!(facing[4], 135.0, "south-east corner rack at 135°");
        assert!(facing[5..10].iter().all(|&f| f == 180.0), "east wall faces west");
        assert!(facing[10..14].iter().all(|&f| f == 270.0), "north wall faces south");
        assert_eq!(facing[14], 315.0, "north-west corner rack at 135° to both walls");
        assert!(facing[15..21].iter().all(|&f| f == 0.0), "west wall faces east");
        assert!(facing[21..24].iter().all(|&f| f == 0.0) && facing[24..27].iter().all(|&f| f == 180.0));
        // Counter-clockwise order along the walls.
        assert!(w.racks[0].center_xy[0] < w.racks[3].center_xy[0]);
        assert!(w.racks[5].center_xy[1] < w.racks[9].center_xy[1]);
        assert!(w.racks[10].center_xy[0] > w.racks[13].center_xy[0]);
        assert!(w.racks[15].center_xy[1] > w.racks[20].center_xy[1]);
        // Racks stand against their walls.
        assert!((w.racks[0].center_xy[1] - 0.25).abs() < 1e-12);
        assert!((w.racks[7].center_xy[0] - 9.75).abs() < 1e-12);
        // The corner racks' back ends touch both walls.
        let v = w.racks[4].volume();
        let cs = v.corners();
        let min_y = cs.iter().map(|c| c.y).fold(f64::INFINITY, f64::min);
        let max_x = cs.iter().map(|c| c.x).fold(f64::NEG_INFINITY, f64::max);
        assert!(min_y.abs() < 1e-9 && (max_x - 10.0).abs() < 1e-9, "SE corner rack touches x=10 and y=0: {min_y} {max_x}");
    }

    #[test]
    fn markers_sit_at_the_upper_right_of_the_face_and_face_out() {
        let w = build();
        for (r, m) in w.racks.iter().zip(&w.markers) {
            assert!((m.normal - r.normal()).norm() < 1e-12);
            let rel = m.center - r.face_base();
            // On the right half, near the top, just in front of the face.
            assert!(rel.dot(&r.right()) > r.width_m / 2.0 - 0.2);
            assert!((m.center.z - (2.0 - 0.05 - 0.10)).abs() < 1e-12);
            assert!((rel.dot(&r.normal()) - MARKER_STANDOFF_M).abs() < 1e-12);
            // Side lengths 0.20 m, corners clockwise from top-left as seen from the front.
            for k in 0..4 {
                assert!(((m.corners[k] - m.corners[(k + 1) % 4]).norm() - 0.2).abs() < 1e-12);
            }
            let tl_to_tr = m.corners[1] - m.corners[0];
            assert!(tl_to_tr.dot(&r.right()) > 0.0 && m.corners[0].z > m.corners[3].z);
        }
        // A concrete one: rack 0 (south wall, first from the west) has its marker's
        // right edge 5 cm from the rack's right edge — west, seen from the north.
        let r0 = &w.racks[0];
        let m0 = &w.markers[0];
        assert!((m0.center.x - (r0.center_xy[0] - 0.75 + 0.05 + 0.10)).abs() < 1e-12);
        assert!((m0.center.y - 0.502).abs() < 1e-12);
    }

    #[test]
    fn boxes_total_and_fit_their_compartments() {
        let w = build();
        assert_eq!(w.boxes.len(), 303);
        let counts = w.box_counts();
        let total: usize = counts.iter().flatten().flatten().sum();
        assert_eq!(total, 303);
        assert!(counts.iter().flatten().flatten().all(|&c| c >= 1), "162 compartments, 303 boxes: none empty");
        for b in &w.boxes {
            assert!(w.volumes[b.rack].inflated(1e-9).contains(&b.center));
        }
        let again = Warehouse::build(&default_world(), &mut SeedTree::new(1).stream("world")).unwrap();
        assert_eq!(w, again);
    }

    #[test]
    fn free_space_and_occlusion() {
        let w = build();
        assert!(w.is_free(&Pt3::new(3.0, 7.5, 1.5), 0.3));
        assert!(!w.is_free(&Pt3::new(0.1, 7.5, 1.5), 0.3), "too close to the wall");
        let r = &w.racks[22];
        assert!(!w.is_free(&Pt3::new(r.center_xy[0], r.center_xy[1], 1.0), 0.0));
        // Over the racks is free.
        assert!(w.is_free(&Pt3::new(r.center_xy[0], r.center_xy[1], 2.5), 0.3));
        // A line across the island at 1 m height is blocked; one above it is not.
        assert!(w.occluded(&Pt3::new(2.0, 7.5, 1.0), &Pt3::new(8.0, 7.5, 1.0)));
        assert!(!w.occluded(&Pt3::new(2.0, 7.5, 3.0), &Pt3::new(8.0, 7.5, 3.0)));
    }

    #[test]
    fn island_can_face_y() {
        let cfg = WorldConfig { island_faces: IslandFaces::Y, ..default_world() };
        let w = Warehouse::build(&cfg, &mut SeedTree::new(1).stream("world")).unwrap();
        let f: Vec<f64> = w.racks[21..].iter().map(|r| r.facing_deg).collect();
        assert_eq!(f, [270.0, 270.0, 270.0, 90.0, 90.0, 90.0]);
        assert!(w.racks[21].center_xy[0] < w.racks[23].center_xy[0], "south faces west → east");
        assert!(w.racks[24].center_xy[0] > w.racks[26].center_xy[0], "north faces east → west");
        assert!((w.racks[21].center_xy[1] - 7.25).abs() < 1e-12 && (w.racks[24].center_xy[1] - 7.75).abs() < 1e-12);
        // The wall racks do not move.
        let x = Warehouse::build(&default_world(), &mut SeedTree::new(1).stream("world")).unwrap();
        assert_eq!(w.racks[..21], x.racks[..21]);
    }

    #[test]
    fn too_many_boxes_is_an_error() {
        let cfg = WorldConfig { boxes: 5000, ..WorldConfig::default() };
        let e = Warehouse::build(&cfg, &mut SeedTree::new(1).stream("world")).unwrap_err();
        assert!(e.contains("world.boxes"), "{e}");
    }

    #[test]
    fn too_small_hall_is_rejected() {
        let mut cfg = default_world();
        cfg.hall_m = [5.0, 15.0, 5.0];
        let e = check_layout(&cfg).unwrap_err();
        assert!(e.contains("south wall"), "{e}");
        cfg.hall_m = [10.0, 15.0, 5.0];
        cfg.rack_width_m = 3.0;
        assert!(check_layout(&cfg).is_err());
    }
}
