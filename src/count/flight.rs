//! Flight mode (`count.mode: flight`, issue 12 §3): the stock list a warehouse
//! would get from one flight. The drone flies a route past every rack face (a
//! pass along each face at `count.standoff_m` from it and `count.height_m` up,
//! looking straight at it, frames at most `count.flight.spacing_m` apart); in
//! every frame, each rack whose marker the map says is in view within
//! `count.flight.range_m` is counted by both counters (`count_rack`, which
//! finds the marker itself, or reports "not found"). Every decoded label is a
//! sighting: its text, the rack whose marker homography put it on that rack's
//! face, and the compartment the label counter assigned from the same
//! homography. The stock list holds each decoded text once; where sightings
//! disagree on the place, the sighting with the largest label in the image
//! (the nearest, most frontal view) decides ([`stock_list`]).
//!
//! Owns: the route (`plan_route`: passes, transits, the frames' poses), which
//! racks a frame is counted for (the map: marker in the image, facing the
//! camera, within range, not behind another rack; no boxes), flying it
//! (`fly`: render, count, collect sightings) and the stock list
//! (deduplication, attribution). It collects, beside what the counter
//! reported, the labels truly in view of each frame, for `score` only.
//! Must not: read a box's place from its id (the id `RRBLSS` encodes the true
//! place; the stock list uses the image geometry only), pass ground truth to
//! the counter, write files (the CLI does), or depend on the thread count.

use std::collections::BTreeMap;

use rayon::prelude::*;

use crate::observe::render::{RenderOptions, Renderer};
use crate::rng::SeedTree;
use crate::sim::geometry::{Pose, Pt3, Vec3};
use crate::sim::settings::WorldConfig;
use crate::sim::{Camera, Warehouse};

use super::score::TrueLabel;
use super::settings::{CountConfig, CountFlight};
use super::survey::{counting_camera, hide_occluded, labels_in_view};
use super::{count_rack, CountParams, RackGeometry, RackOutcome};

/// One frame of the route.
#[derive(Debug, Clone, PartialEq)]
pub struct Shot {
    /// Frame number along the route, from 0.
    pub index: usize,
    /// The rack whose pass the frame belongs to.
    pub leg_rack: usize,
    pub pose: Pose,
    /// False when the pose is inside a rack or a wall (0.1 m clearance): no
    /// frame is taken there.
    pub free: bool,
}

/// The route: its frames, and its path on the floor plan (passes joined by
/// transits) for the plot and its length.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    pub shots: Vec<Shot>,
    /// Floor-plan polyline (x, y) of the whole route, passes and transits.
    pub path: Vec<[f64; 2]>,
    pub length_m: f64,
    /// Transits between passes that no straight or detoured line keeps clear of
    /// the racks (drawn straight; none in the paper layout).
    pub blocked_transits: usize,
}

/// Clearance the route keeps from racks and walls (m), as the frames do.
const TRANSIT_CLEARANCE_M: f64 = 0.1;
/// A blocked transit is tried again leaving the pass this far beyond its end and
/// entering the next this far before its start (m).
const DETOUR_M: f64 = 1.0;

/// Frames on a pass of a face `width_m` wide with at most `spacing_m` between
/// them: ⌈width / spacing⌉ (at least 1), evenly spaced and centred on the face.
/// Their offsets from the face centre, along the face's "right".
pub fn pass_offsets(width_m: f64, spacing_m: f64) -> Vec<f64> {
    let n = ((width_m / spacing_m) - 1e-9).ceil().max(1.0) as usize;
    (0..n).map(|k| (k as f64 + 0.5) * width_m / n as f64 - width_m / 2.0).collect()
}

/// The pose `offset_m` right of rack `rack`'s face centre, at the stand-off and
/// height of `cfg`, looking straight at the face.
fn pass_pose(world: &Warehouse, rack: usize, cfg: &CountConfig, offset_m: f64) -> Pose {
    super::survey::survey_pose(world, rack, cfg, offset_m)
}

fn segment_free(world: &Warehouse, a: [f64; 2], b: [f64; 2], z: f64) -> bool {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let n = (len / 0.05).ceil().max(1.0) as usize;
    (0..=n).all(|k| {
        let t = k as f64 / n as f64;
        world.is_free(&Pt3::new(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), z), TRANSIT_CLEARANCE_M)
    })
}

fn xy(p: &Pt3) -> [f64; 2] {
    [p.x, p.y]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// The route past `racks` (in the order given): for each, a pass along its face
/// from left to right (as seen facing it) through the frames of
/// [`pass_offsets`]; consecutive passes joined by a straight transit, or, if that
/// would come within 0.1 m of a rack or wall, by one leaving [`DETOUR_M`] beyond
/// the pass's end and entering the next pass [`DETOUR_M`] before its start.
pub fn plan_route(world: &Warehouse, cfg: &CountConfig, flight: &CountFlight, racks: &[usize]) -> Route {
    let (mut shots, mut path, mut blocked) = (Vec::new(), Vec::<[f64; 2]>::new(), 0);
    // The pass just flown: its last point and its direction (the rack's "right").
    let mut prev: Option<([f64; 2], Vec3)> = None;
    for &rack in racks.iter().filter(|&&r| r < world.racks.len()) {
        let r = &world.racks[rack];
        let first = shots.len();
        for off in pass_offsets(r.width_m, flight.spacing_m) {
            let pose = pass_pose(world, rack, cfg, off);
            let free = world.is_free(&pose.position, 0.1);
            shots.push(Shot { index: shots.len(), leg_rack: rack, pose, free });
        }
        // The drone flies from the pass's first frame to its last (frames inside
        // a rack or wall are left out of the path).
        let taken: Vec<[f64; 2]> = shots[first..].iter().filter(|s| s.free).map(|s| xy(&s.pose.position)).collect();
        let (Some(&start), Some(&end)) = (taken.first(), taken.last()) else { continue };
        let ru: Vec3 = r.right();
        if let Some((last, dir)) = prev {
            if !segment_free(world, last, start, cfg.height_m) {
                let out = [last[0] + dir.x * DETOUR_M, last[1] + dir.y * DETOUR_M];
                let inn = [start[0] - ru.x * DETOUR_M, start[1] - ru.y * DETOUR_M];
                if segment_free(world, last, out, cfg.height_m) && segment_free(world, out, inn, cfg.height_m) && segment_free(world, inn, start, cfg.height_m)
                {
                    path.push(out);
                    path.push(inn);
                } else {
                    blocked += 1;
                }
            }
        }
        path.push(start);
        if end != start {
            path.push(end);
        }
        prev = Some((end, ru));
    }
    let length_m = path.windows(2).map(|w| dist(w[0], w[1])).sum();
    Route { shots, path, length_m, blocked_transits: blocked }
}

/// The racks (of `allowed`) a frame from `pose` is counted for, from the map
/// only: the rack's marker centre projects inside the image, the marker faces
/// the camera, is at most `range_m` from it, and no other rack stands between.
/// Sorted by id.
pub fn racks_in_view(world: &Warehouse, camera: &Camera, pose: &Pose, range_m: f64, allowed: &[usize]) -> Vec<usize> {
    let cam = camera.pose(pose);
    let mut out: Vec<usize> = world
        .markers
        .iter()
        .filter(|m| allowed.contains(&m.rack))
        .filter(|m| {
            let to_cam = cam.center - m.center;
            m.normal.dot(&to_cam) > 0.0
                && to_cam.norm() <= range_m
                && camera.project(&cam, &m.center).is_some_and(|p| camera.inside(p.u, p.v, 0.0))
                && !world.occluded(&cam.center, &m.center)
        })
        .map(|m| m.rack)
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// A decoded label in one frame: the text, and where the counter put it.
#[derive(Debug, Clone, PartialEq)]
pub struct Sighting {
    pub shot: usize,
    /// The rack on whose face (through its marker's homography) the label lies.
    pub rack: usize,
    /// (bay, level) the label counter assigned it to; `None` if on no compartment.
    pub compartment: Option<(usize, usize)>,
    pub text: String,
    /// Centre of the decoded symbol (pixels).
    pub center: [f64; 2],
    /// Area of the decoded symbol's bounding box (pixels²): the larger, the nearer
    /// and more frontal the view.
    pub area_px: f64,
}

/// What one rack's count in one frame gave (a row of `frames.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct RackInShot {
    pub rack: usize,
    pub found: bool,
    /// Compartments wholly in the frame and not hidden by another rack.
    pub compartments_seen: usize,
    /// Boxes over the seen compartments, per counter.
    pub blob_count: usize,
    pub label_count: usize,
    /// Labels decoded on this rack's face (seen compartments or not).
    pub labels_read: usize,
}

/// One frame of the flight: what the counter reported, and (for `score` only)
/// the labels truly in view.
#[derive(Debug, Clone)]
pub struct FlightShot {
    pub shot: Shot,
    pub racks: Vec<RackInShot>,
    pub sightings: Vec<Sighting>,
    /// Every label facing the camera, inside the image and not hidden by another
    /// rack (ground truth, any rack's).
    pub labels_in_view: Vec<TrueLabel>,
    /// Of those, the ids on the racks counted in this frame.
    pub counted_labels_in_view: Vec<String>,
}

/// Fly `route`: render each free shot with the counting camera, count every rack
/// of `allowed` in view (map) and collect the sightings. Frames are independent
/// (rendered and counted in parallel, returned in route order), so the result
/// does not depend on the thread count. `on_frame` ticks once per shot.
pub fn fly(
    world: &Warehouse,
    world_cfg: &WorldConfig,
    cfg: &CountConfig,
    flight: &CountFlight,
    route: &Route,
    allowed: &[usize],
    on_frame: &(dyn Fn() + Sync),
) -> Vec<FlightShot> {
    let camera = Camera::new(&counting_camera(cfg));
    let renderer = Renderer::new(world, &camera, RenderOptions::default());
    let geom = RackGeometry::from_world(world_cfg);
    let params = CountParams::default();
    route
        .shots
        .par_iter()
        .map(|shot| {
            let (mut racks, mut sightings) = (Vec::new(), Vec::new());
            let (mut in_view, mut counted_in_view) = (Vec::new(), Vec::new());
            if shot.free {
                let candidates = racks_in_view(world, &camera, &shot.pose, flight.range_m, allowed);
                if !candidates.is_empty() {
                    // No sensor noise is configured, so the stream is never drawn from.
                    let (image, _) = renderer.render_rgb(&shot.pose, &mut SeedTree::new(0).stream("count/unused"));
                    let eye = camera.pose(&shot.pose).center;
                    for &rack in &candidates {
                        match count_rack(&image, rack, &geom, &params, false) {
                            RackOutcome::NotFound => {
                                racks.push(RackInShot { rack, found: false, compartments_seen: 0, blob_count: 0, label_count: 0, labels_read: 0 })
                            }
                            RackOutcome::Counted(mut rc) => {
                                hide_occluded(world, rack, &eye, &geom, &mut rc.compartments);
                                let seen: Vec<_> = rc.compartments.iter().filter(|c| c.seen).collect();
                                racks.push(RackInShot {
                                    rack,
                                    found: true,
                                    compartments_seen: seen.len(),
                                    blob_count: seen.iter().map(|c| c.blobs).sum(),
                                    label_count: seen.iter().map(|c| c.labels).sum(),
                                    labels_read: rc.labels.len(),
                                });
                                for l in &rc.labels {
                                    let b = l.code.bounds();
                                    sightings.push(Sighting {
                                        shot: shot.index,
                                        rack,
                                        compartment: l.compartment,
                                        text: l.code.text.clone(),
                                        center: l.code.center(),
                                        area_px: (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0),
                                    });
                                }
                            }
                        }
                    }
                    for l in labels_in_view(world, &camera, &shot.pose) {
                        if candidates.contains(&l.rack) {
                            counted_in_view.push(l.label.text.clone());
                        }
                        in_view.push(l.label);
                    }
                }
            }
            on_frame();
            FlightShot { shot: shot.clone(), racks, sightings, labels_in_view: in_view, counted_labels_in_view: counted_in_view }
        })
        .collect()
}

/// One entry of the stock list: a decoded text, once, at the place the
/// deciding sighting gave it.
#[derive(Debug, Clone, PartialEq)]
pub struct StockEntry {
    pub text: String,
    pub rack: usize,
    pub compartment: Option<(usize, usize)>,
    /// The first frame it was read in, and the deciding one (largest label).
    pub first_shot: usize,
    pub best_shot: usize,
    /// Sightings in all, and how many distinct places (rack, compartment) they gave.
    pub sightings: usize,
    pub places: usize,
}

/// The stock list from all sightings: one entry per decoded text (sorted by
/// text). Its place is that of the sighting with the largest label area (the
/// nearest, most frontal view, where the homography maps the label's centre
/// best); ties go to the earlier frame, then the lower rack id. The id's
/// digits are never read.
pub fn stock_list<'a>(sightings: impl IntoIterator<Item = &'a Sighting>) -> Vec<StockEntry> {
    let mut by_text: BTreeMap<&str, Vec<&Sighting>> = BTreeMap::new();
    for s in sightings {
        by_text.entry(s.text.as_str()).or_default().push(s);
    }
    by_text
        .into_iter()
        .filter_map(|(text, ss)| {
            let best = ss.iter().copied().reduce(|a, b| {
                let better = b.area_px > a.area_px || (b.area_px == a.area_px && (b.shot, b.rack) < (a.shot, a.rack));
                if better {
                    b
                } else {
                    a
                }
            })?;
            let mut places: Vec<(usize, Option<(usize, usize)>)> = ss.iter().map(|s| (s.rack, s.compartment)).collect();
            places.sort_unstable();
            places.dedup();
            Some(StockEntry {
                text: text.to_string(),
                rack: best.rack,
                compartment: best.compartment,
                first_shot: ss.iter().map(|s| s.shot).min().unwrap_or(best.shot),
                best_shot: best.shot,
                sightings: ss.len(),
                places: places.len(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::count::survey::build_world;

    fn sighting(shot: usize, rack: usize, comp: (usize, usize), text: &str, area: f64) -> Sighting {
        Sighting { shot, rack, compartment: Some(comp), text: text.into(), center: [0.0, 0.0], area_px: area }
    }

    #[test]
    fn a_label_seen_in_two_frames_is_listed_once_at_its_largest_view() {
        let s = [
            sighting(3, 7, (1, 0), "071002", 900.0),
            sighting(4, 7, (2, 0), "071002", 1600.0),
            sighting(4, 7, (0, 1), "070100", 400.0),
            sighting(5, 8, (0, 1), "070100", 400.0),
        ];
        let list = stock_list(&s);
        assert_eq!(list.len(), 2);
        // Sorted by text: 070100 first. Equal areas: the earlier frame decides.
        assert_eq!((list[0].text.as_str(), list[0].rack, list[0].compartment), ("070100", 7, Some((0, 1))));
        assert_eq!((list[0].first_shot, list[0].best_shot, list[0].sightings, list[0].places), (4, 4, 2, 2));
        // The larger view (frame 4) overrides the first one (frame 3); the id's
        // digits ("bay 1") are not what places it.
        assert_eq!((list[1].rack, list[1].compartment, list[1].first_shot, list[1].best_shot, list[1].places), (7, Some((2, 0)), 3, 4, 2));
        assert!(stock_list(&[]).is_empty());
    }

    #[test]
    fn passes_cover_the_face_evenly_and_the_route_avoids_the_racks() {
        assert_eq!(pass_offsets(1.5, 0.5), vec![-0.5, 0.0, 0.5]);
        assert_eq!(pass_offsets(1.5, 0.75), vec![-0.375, 0.375]);
        assert_eq!(pass_offsets(1.5, 10.0), vec![0.0]);
        assert_eq!(pass_offsets(1.5, 0.6).len(), 3);
        let wc = WorldConfig { island_faces: crate::sim::settings::IslandFaces::Y, ..WorldConfig::default() };
        let world = build_world(2023, &wc).unwrap();
        let cfg = CountConfig::default();
        let all: Vec<usize> = (0..world.racks.len()).collect();
        let route = plan_route(&world, &cfg, &CountFlight { spacing_m: 0.75, range_m: 2.0 }, &all);
        assert_eq!(route.shots.len(), 27 * 2);
        assert!(route.shots.iter().enumerate().all(|(i, s)| s.index == i));
        assert_eq!(route.blocked_transits, 0, "every transit of the paper layout is clear");
        for w in route.path.windows(2) {
            assert!(segment_free(&world, w[0], w[1], cfg.height_m), "{:?} → {:?}", w[0], w[1]);
        }
        assert!(route.shots.iter().all(|s| s.free));
        // From the middle of rack 22's pass, rack 22 is counted; racks on the far
        // side of the island are not (they face away or stand behind).
        let cam = Camera::new(&counting_camera(&cfg));
        let mid = pass_pose(&world, 22, &cfg, 0.0);
        let v = racks_in_view(&world, &cam, &mid, 3.0, &all);
        assert!(v.contains(&22) && !v.contains(&25), "{v:?}");
        assert!(racks_in_view(&world, &cam, &mid, 3.0, &[5]).is_empty());
        assert!(racks_in_view(&world, &cam, &mid, 1.0, &all).is_empty(), "rack 22's marker is ≈ 1.8 m away");
        // A 0.5 m spacing puts rack 0's third frame 0.01 m from rack 20's face: not taken.
        let dense = plan_route(&world, &cfg, &CountFlight { spacing_m: 0.5, range_m: 2.0 }, &[0]);
        assert_eq!(dense.shots.iter().map(|s| s.free).collect::<Vec<_>>(), [true, true, false]);
        assert_eq!(dense.path.len(), 2);
    }

    #[test]
    fn a_box_is_placed_where_its_label_is_seen_not_where_its_id_says() {
        // Swap the printed ids of two boxes of rack 22 in different compartments:
        // each label now names the other box's compartment. The flight must list
        // each where it stands (one frame from the pass's middle, 12 MP).
        let wc = WorldConfig { island_faces: crate::sim::settings::IslandFaces::Y, ..WorldConfig::default() };
        let mut world = build_world(2023, &wc).unwrap();
        let idx: Vec<usize> = (0..world.boxes.len()).filter(|&i| world.boxes[i].rack == 22).collect();
        let i = idx[0];
        let j = *idx.iter().find(|&&j| (world.boxes[j].bay, world.boxes[j].level) != (world.boxes[i].bay, world.boxes[i].level)).unwrap();
        let (ci, cj) = ((world.boxes[i].bay, world.boxes[i].level), (world.boxes[j].bay, world.boxes[j].level));
        let (bi, bj) = (world.boxes[i].clone(), world.boxes[j].clone());
        for (k, from) in [(i, &bj), (j, &bi)] {
            let b = &mut world.boxes[k];
            (b.bay, b.level, b.slot) = (from.bay, from.level, from.slot);
        }
        let (ti, tj) = (world.boxes[i].stock_id(), world.boxes[j].stock_id());
        assert_eq!((ti.clone(), tj.clone()), (bj.stock_id(), bi.stock_id()));
        let cfg = CountConfig { mode: "flight".into(), ..CountConfig::default() };
        let fl = CountFlight { spacing_m: 10.0, range_m: 3.0 };
        let route = plan_route(&world, &cfg, &fl, &[22]);
        assert_eq!(route.shots.len(), 1);
        let shots = fly(&world, &wc, &cfg, &fl, &route, &[22], &|| {});
        let list = stock_list(shots.iter().flat_map(|s| &s.sightings));
        let at = |t: &str| list.iter().find(|e| e.text == t).map(|e| (e.rack, e.compartment));
        assert_eq!(at(&ti), Some((22, Some(ci))), "{ti}: printed for {cj:?}, standing in {ci:?}");
        assert_eq!(at(&tj), Some((22, Some(cj))), "{tj}: printed for {ci:?}, standing in {cj:?}");
        assert_eq!(crate::count::score::wrong_sightings(&shots[0].sightings, &shots[0].labels_in_view), 0);
    }
}
