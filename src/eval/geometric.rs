//! The geometric baseline as a model row, and the per-frame context of the
//! test rows.
//!
//! A `model: pnp` entry is not fitted: for every test row (holdout and each
//! fold) its prediction is `pose::estimate` on that frame's detections (the
//! dataset's `observations`), with the marker map of the simulated world and
//! the experiment's camera — or, for a `dataset:` CSV with `geometry:`, the
//! camera and map read with its corners (the dataset's `scene`) — the same rows, targets and metrics as the
//! regressors. A frame the estimator cannot solve (no mapped marker, degenerate
//! corners) gets the training rows' mean of the target, the constant a
//! regressor without information would predict, and is counted (`no_fix`).
//! Its "predict" time is the wall time of the estimates (in parallel); its
//! "fit" time is 0.
//!
//! The same geometry gives the test rows' context for route evaluation: how
//! many markers the frame saw, and the distance from the drone's true position
//! to the centre of the nearest detected marker.
//!
//! Owns: building the map from the experiment's world (stream `sim/world`, as
//! the simulation does) and turning estimates into per-target predictions.
//! Must not: train, draw random numbers, or read files.

use std::time::Instant;

use rayon::prelude::*;

use crate::config::Experiment;
use crate::dataset::{Dataset, Target};
use crate::models::registry::PnpParams;
use crate::observe::Detection;
use crate::pose::{estimate_level, MarkerMap};
use crate::rng::SeedTree;
use crate::sim::{Camera, Warehouse};

/// The marker map and camera of an experiment, with its detections.
pub struct Geometry<'d> {
    map: MarkerMap,
    camera: Camera,
    observations: &'d [Vec<Detection>],
}

/// Why a geometric entry cannot run on this experiment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("it needs each frame's detected marker corners, the camera and the marker map; a `dataset:` CSV holds the paper's features only: add `geometry: {{corners: …, camera: …, map: …}}` beside `dataset:` (the corners from `vfmbench features --corners`), remove the entry, or simulate")]
    NoObservations,
    #[error("the marker map could not be built from the world: {0}")]
    Map(String),
}

impl<'d> Geometry<'d> {
    /// The geometry of `exp` over `data`: `Err(NoObservations)` for a dataset
    /// read from CSV without `geometry:` (or one whose observations do not
    /// cover every row).
    pub fn new(exp: &Experiment, data: &'d Dataset) -> Result<Geometry<'d>, GeometryError> {
        let Some(observations) = data.observations.as_deref() else { return Err(GeometryError::NoObservations) };
        if observations.len() != data.len() {
            return Err(GeometryError::NoObservations);
        }
        if let Some(scene) = &data.scene {
            return Ok(Geometry { map: scene.map.clone(), camera: scene.camera.clone(), observations });
        }
        let Some(sim) = exp.sim() else { return Err(GeometryError::NoObservations) };
        let world = Warehouse::build(&sim.world, &mut SeedTree::new(exp.seed).stream("sim/world")).map_err(GeometryError::Map)?;
        let map = MarkerMap::from_world(&world).map_err(|e| GeometryError::Map(e.to_string()))?;
        Ok(Geometry { map, camera: Camera::new(&sim.camera), observations })
    }

    /// The pose estimate (x, y, z, yaw) of each of `rows` under `params`,
    /// `None` where there is none, and the wall seconds it took.
    pub fn estimate_rows(&self, params: &PnpParams, rows: &[usize]) -> Fixes {
        let t0 = Instant::now();
        let poses = rows
            .par_iter()
            .map(|&r| estimate_level(&self.observations[r], &self.map, &self.camera, params.max_tilt_deg).map(|p| [p.x_m, p.y_m, p.z_m, p.yaw_deg]))
            .collect();
        Fixes { poses, secs: t0.elapsed().as_secs_f64() }
    }

    /// Markers in view and the distance (m) from the true position to the
    /// nearest one's centre, for each of `rows` (NaN when none is mapped).
    pub fn context(&self, data: &Dataset, rows: &[usize]) -> (Vec<usize>, Vec<f64>) {
        rows.iter()
            .map(|&r| {
                let dets = &self.observations[r];
                let (x, y, z) = (data.targets[0][r], data.targets[1][r], data.targets[2][r]);
                let nearest = dets
                    .iter()
                    .filter_map(|d| self.map.get(d.id))
                    .map(|m| ((m.origin.x - x).powi(2) + (m.origin.y - y).powi(2) + (m.origin.z - z).powi(2)).sqrt())
                    .fold(f64::NAN, f64::min);
                (dets.len(), nearest)
            })
            .unzip()
    }
}

/// Pose estimates of some rows.
pub struct Fixes {
    /// x, y, z (m) and yaw (degrees in [0, 360)), in row order.
    pub poses: Vec<Option<[f64; 4]>>,
    pub secs: f64,
}

impl Fixes {
    /// The predictions for target `t`, frames without a pose at `fallback`,
    /// and how many those were.
    pub fn predictions(&self, t: Target, fallback: f64) -> (Vec<f64>, usize) {
        let k = Target::ALL.iter().position(|&a| a == t).unwrap_or(0);
        let pred = self.poses.iter().map(|p| p.map_or(fallback, |p| p[k])).collect();
        (pred, self.poses.iter().filter(|p| p.is_none()).count())
    }
}

/// The mean of `y` over `rows` (the fallback of a frame without a fix). For
/// yaw, the circular mean in [0, 360).
pub fn fallback(y: &[f64], rows: &[usize], t: Target) -> f64 {
    let n = rows.len().max(1) as f64;
    if t.is_angle() {
        return crate::angle::wrap_deg_360(crate::angle::circular_mean_deg(rows.iter().map(|&r| y[r])));
    }
    rows.iter().map(|&r| y[r]).sum::<f64>() / n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_without_a_fix_fall_back_and_are_counted() {
        let f = Fixes { poses: vec![Some([1.0, 2.0, 3.0, 350.0]), None, Some([4.0, 5.0, 6.0, 10.0])], secs: 0.0 };
        assert_eq!(f.predictions(Target::X, 9.0), (vec![1.0, 9.0, 4.0], 1));
        assert_eq!(f.predictions(Target::Yaw, 0.0), (vec![350.0, 0.0, 10.0], 1));
        assert_eq!(fallback(&[1.0, 2.0, 6.0], &[0, 2], Target::X), 3.5);
        // 350° and 10° average to 0°, not 180°.
        assert!(fallback(&[350.0, 10.0], &[0, 1], Target::Yaw).min(360.0 - fallback(&[350.0, 10.0], &[0, 1], Target::Yaw)) < 1e-9);
    }
}
