//! The marker map: for every marker id, its four world corners in the
//! detector's order (clockwise from the top-left as the marker is seen upright
//! from the front, `observe::Detection`), and the marker's plane frame derived
//! from them once, when the marker is added.
//!
//! Owns: checking that a marker's corners describe a usable planar target
//! (finite, planar, convex, ordered clockwise as seen from the front) and the
//! plane frame IPPE works in. [`MarkerMap::from_world`] fills the map from the
//! simulated warehouse; [`MarkerMap::insert`] is what a map file reader would
//! call for each of its markers.
//!
//! Must not: know where the corners came from beyond `sim::Warehouse` (no
//! files, no configuration), or estimate poses (that is `ippe` and `refine`).

use std::collections::BTreeMap;

use crate::sim::geometry::{Pt3, Rot3, Vec3};
use crate::sim::Warehouse;

/// Largest distance of a corner from the marker's best plane, relative to the
/// marker's longer diagonal: a printed marker is flat; 1e-6 leaves room for
/// rounding in coordinates read from a file.
const PLANARITY_TOL: f64 = 1e-6;
/// Smallest quadrilateral area relative to the squared longer diagonal: below
/// it the corners are (nearly) collinear and no homography exists.
const MIN_AREA_RATIO: f64 = 1e-6;

/// Why a marker cannot be added to the map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    #[error("marker {id}: corner {corner} has a non-finite coordinate")]
    NonFinite { id: usize, corner: usize },
    #[error("marker {id}: the corners are (nearly) collinear or coincide (area {area_m2:e} m² for diagonals of {diag_m:e} m)")]
    Degenerate { id: usize, area_m2: f64, diag_m: f64 },
    #[error("marker {id}: the corners are not in one plane (a corner lies {off_m:e} m off it, more than {PLANARITY_TOL:e} of the diagonal)")]
    NotPlanar { id: usize, off_m: f64 },
    #[error("marker {id}: the corners do not form a convex quadrilateral ordered clockwise from the top-left as seen from the front")]
    NotConvex { id: usize },
    #[error("marker {id} is in the map twice")]
    Duplicate { id: usize },
}

/// One mapped marker.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMarker {
    pub id: usize,
    /// World corners in the detector's order.
    pub corners: [Pt3; 4],
    /// Origin of the plane frame: the mean of the corners.
    pub origin: Pt3,
    /// Plane frame → world rotation. Columns: x to the marker's right, y up,
    /// z out of its front face (towards a camera that can read it).
    pub frame: Rot3,
    /// The corners in the plane frame (z = 0), metres.
    pub plane: [[f64; 2]; 4],
    /// Longer diagonal (m): the marker's scale.
    pub diag_m: f64,
}

impl MapMarker {
    /// Check the corners and derive the plane frame.
    pub fn new(id: usize, corners: [Pt3; 4]) -> Result<MapMarker, MapError> {
        for (k, c) in corners.iter().enumerate() {
            if !(c.x.is_finite() && c.y.is_finite() && c.z.is_finite()) {
                return Err(MapError::NonFinite { id, corner: k });
            }
        }
        let [c0, c1, c2, c3] = corners;
        let (d02, d13) = (c2 - c0, c3 - c1);
        let diag_m = d02.norm().max(d13.norm());
        // Seen from the front, TL → BR crossed with TR → BL points into the
        // marker, so BL-TR × BR-TL points out of the front face.
        let n2 = d13.cross(&d02);
        let area_m2 = n2.norm() / 2.0;
        if !diag_m.is_finite() || !area_m2.is_finite() || diag_m <= 0.0 || area_m2 < MIN_AREA_RATIO * diag_m * diag_m {
            return Err(MapError::Degenerate { id, area_m2, diag_m });
        }
        let z = n2 / (2.0 * area_m2);
        let origin = Pt3::from((c0.coords + c1.coords + c2.coords + c3.coords) / 4.0);
        let off_m = corners.iter().map(|c| (c - origin).dot(&z).abs()).fold(0.0, f64::max);
        if off_m > PLANARITY_TOL * diag_m {
            return Err(MapError::NotPlanar { id, off_m });
        }
        // Right: along the top and bottom edges, in the plane.
        let right = (c1 - c0) + (c2 - c3);
        let x = right - z * right.dot(&z);
        let xn = x.norm();
        if xn.is_nan() || xn <= 1e-9 * diag_m {
            return Err(MapError::Degenerate { id, area_m2, diag_m });
        }
        let x = x / xn;
        let y = z.cross(&x);
        let frame = Rot3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        let plane = corners.map(|c| {
            let d: Vec3 = c - origin;
            [d.dot(&x), d.dot(&y)]
        });
        // Clockwise in (right, up): every turn negative.
        for i in 0..4 {
            let (a, b, c) = (plane[i], plane[(i + 1) % 4], plane[(i + 2) % 4]);
            let turn = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            if turn.is_nan() || turn >= -MIN_AREA_RATIO * diag_m * diag_m {
                return Err(MapError::NotConvex { id });
            }
        }
        Ok(MapMarker { id, corners, origin, frame, plane, diag_m })
    }
}

/// Marker id → mapped marker.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MarkerMap {
    markers: BTreeMap<usize, MapMarker>,
}

impl MarkerMap {
    pub fn new() -> MarkerMap {
        MarkerMap::default()
    }

    /// The markers of the simulated warehouse.
    pub fn from_world(world: &Warehouse) -> Result<MarkerMap, MapError> {
        let mut map = MarkerMap::new();
        for m in &world.markers {
            map.insert(m.id, m.corners)?;
        }
        Ok(map)
    }

    /// Add marker `id` with its world corners in the detector's order.
    pub fn insert(&mut self, id: usize, corners: [Pt3; 4]) -> Result<(), MapError> {
        if self.markers.contains_key(&id) {
            return Err(MapError::Duplicate { id });
        }
        self.markers.insert(id, MapMarker::new(id, corners)?);
        Ok(())
    }

    pub fn get(&self, id: usize) -> Option<&MapMarker> {
        self.markers.get(&id)
    }

    pub fn len(&self) -> usize {
        self.markers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    /// The mapped markers by increasing id.
    pub fn iter(&self) -> impl Iterator<Item = &MapMarker> {
        self.markers.values()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SeedTree;

    fn world() -> Warehouse {
        Warehouse::build(&crate::sim::settings::WorldConfig::default(), &mut SeedTree::new(1).stream("world")).expect("default world")
    }

    #[test]
    fn the_warehouse_markers_map_to_square_plane_frames() {
        let w = world();
        let map = MarkerMap::from_world(&w).unwrap();
        assert_eq!(map.len(), 27);
        for m in &w.markers {
            let mm = map.get(m.id).unwrap();
            // The frame's z is the marker's normal; x its right; y up.
            assert!((mm.frame * Vec3::z() - m.normal).norm() < 1e-12, "marker {}", m.id);
            assert!((mm.frame * Vec3::y() - Vec3::z()).norm() < 1e-12);
            assert!((mm.origin - m.center).norm() < 1e-12);
            let h = m.side_m / 2.0;
            let want = [[-h, h], [h, h], [h, -h], [-h, -h]];
            for (p, q) in mm.plane.iter().zip(want) {
                assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12, "{p:?} vs {q:?}");
            }
        }
        assert!(map.get(27).is_none());
    }

    #[test]
    fn bad_corners_are_refused_with_their_reason() {
        let w = world();
        let c = w.markers[3].corners;
        let mut map = MarkerMap::from_world(&w).unwrap();
        assert_eq!(map.insert(3, c), Err(MapError::Duplicate { id: 3 }));
        let mut nan = c;
        nan[2].y = f64::NAN;
        assert_eq!(MapMarker::new(40, nan), Err(MapError::NonFinite { id: 40, corner: 2 }));
        let mut inf = c;
        inf[0].z = f64::INFINITY;
        assert!(matches!(MapMarker::new(40, inf), Err(MapError::NonFinite { .. })));
        // Collinear: all four on the top edge's line.
        let e = c[1] - c[0];
        let line = [c[0], c[0] + e * 0.3, c[0] + e * 0.6, c[1]];
        assert!(matches!(MapMarker::new(40, line), Err(MapError::Degenerate { .. })));
        assert!(matches!(MapMarker::new(40, [c[0]; 4]), Err(MapError::Degenerate { .. })));
        // One corner pushed 1 cm out of the plane.
        let mut bent = c;
        bent[1] += w.markers[3].normal * 0.01;
        assert!(matches!(MapMarker::new(40, bent), Err(MapError::NotPlanar { .. })));
        // A dart (one corner pushed past the centre), a bow tie (two corners
        // swapped: for a square its "diagonals" are parallel edges) and the
        // mirror order (the marker seen from behind).
        let centre = w.markers[3].center;
        let dart = [c[0], c[1], centre + (c[0] - centre) * 0.5, c[3]];
        assert_eq!(MapMarker::new(40, dart), Err(MapError::NotConvex { id: 40 }));
        assert!(matches!(MapMarker::new(40, [c[0], c[2], c[1], c[3]]), Err(MapError::Degenerate { .. } | MapError::NotConvex { .. })));
        let mirrored = MapMarker::new(40, [c[1], c[0], c[3], c[2]]).unwrap();
        assert!((mirrored.frame * Vec3::z() + w.markers[3].normal).norm() < 1e-12, "the mirror order faces the other way");
        let mut e = MarkerMap::new();
        assert!(e.is_empty());
        e.insert(9, c).unwrap();
        assert_eq!(e.iter().map(|m| m.id).collect::<Vec<_>>(), [9]);
    }
}
