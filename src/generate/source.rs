//! An experiment's dataset, whichever its source: simulated (this module's
//! parent) or read from a `dataset:` CSV — and the record's description of it.
//!
//! Owns: the choice by [`Source`], the [`DatasetInfo`] a run record carries
//! (source, SHA-256, size, simulation figures, load time), and reading a CSV's
//! `geometry:` files (corners, camera, map, through `footage`) into the
//! dataset's observations and scene, as a simulated dataset carries them, so
//! that `model: pnp` runs on it. Must not: print or draw progress (the caller
//! passes `on_flight`), or change the rows.
//!
//! The camera's mount: PnP finds the camera's pose; the drone's is the camera's
//! turned back through the mount, which `geometry.mount_pitch_deg` or the
//! camera file's `mount_pitch_deg` states (one of them, or both equal): the
//! camera at the drone's centre, looking along the body's forward axis pitched
//! by that angle, as `sim::camera` mounts it. The corners are undistorted, so
//! PnP uses the camera file's pinhole intrinsics (fx, fy, cx, cy).

use std::time::Instant;

use std::path::{Path, PathBuf};

use crate::config::{Experiment, GeometryFiles, Source};
use crate::dataset::{Dataset, DatasetError, Scene};
use crate::eval::record::DatasetInfo;
use crate::features::FeatureEncoder;
use crate::footage::{self, CameraError, CameraFile, CornersError, MapFileError};
use crate::rng::SeedTree;
use crate::sim::{Camera, SimError};

/// Why the dataset could not be had.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("simulation failed")]
    Simulation(#[source] SimError),
    #[error(transparent)]
    Read(#[from] DatasetError),
    #[error("`geometry:` of {experiment}: {err}")]
    Geometry { experiment: String, err: GeometryFileError },
}

/// Why the `geometry:` files could not be read with the dataset.
#[derive(Debug, thiserror::Error)]
pub enum GeometryFileError {
    #[error("{path}: cannot read the {what}: {err}")]
    Io { path: PathBuf, what: &'static str, err: std::io::Error },
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    Map(#[from] MapFileError),
    #[error(transparent)]
    Corners(#[from] CornersError),
    #[error("no camera mount stated: set `geometry.mount_pitch_deg` (degrees, negative looks down) or `mount_pitch_deg` in {camera}; the drone's pose is the camera's turned back through it")]
    NoMount { camera: PathBuf },
    #[error("the mount is stated twice and differently: `geometry.mount_pitch_deg` = {experiment}, `mount_pitch_deg` in {camera} = {file}; state it once")]
    MountConflict { experiment: f64, camera: PathBuf, file: f64 },
}

/// Simulate or read the experiment's dataset. `on_flight` is called once per
/// simulated flight (from worker threads), for progress; never for a CSV.
pub fn experiment_dataset(exp: &Experiment, on_flight: &(dyn Fn() + Sync)) -> Result<(Dataset, DatasetInfo), SourceError> {
    let t0 = Instant::now();
    let (data, source, simulation) = match &exp.source {
        Source::Simulate(sim) => {
            let out = super::simulate(&SeedTree::new(exp.seed), sim, &exp.features, on_flight).map_err(SourceError::Simulation)?;
            // Plain numbers and counts: serialising them cannot fail.
            (out.dataset, "simulated".to_string(), serde_json::to_value(&out.stats).ok())
        }
        Source::Dataset(path) => {
            let mut data = Dataset::read_csv(path, &FeatureEncoder::new(&exp.features))?;
            if let Some(g) = &exp.geometry {
                let name = exp.name.clone();
                read_geometry(g, &mut data).map_err(|err| SourceError::Geometry { experiment: name, err })?;
            }
            (data, path.display().to_string(), None)
        }
    };
    let info = DatasetInfo { source, sha256: data.sha256(), rows: data.len(), features: data.x.cols(), simulation, load_s: t0.elapsed().as_secs_f64() };
    Ok((data, info))
}

fn read_text(path: &Path, what: &'static str) -> Result<String, GeometryFileError> {
    std::fs::read_to_string(path).map_err(|err| GeometryFileError::Io { path: path.to_path_buf(), what, err })
}

/// Read `g`'s camera, map and corners and give `data` its observations and scene.
fn read_geometry(g: &GeometryFiles, data: &mut Dataset) -> Result<(), GeometryFileError> {
    let cam = CameraFile::parse(&read_text(&g.camera, "camera file")?, &g.camera)?;
    let mount_pitch_deg = match (g.mount_pitch_deg, cam.mount_pitch_deg) {
        (None, None) => return Err(GeometryFileError::NoMount { camera: g.camera.clone() }),
        (Some(e), Some(f)) if e != f => return Err(GeometryFileError::MountConflict { experiment: e, camera: g.camera.clone(), file: f }),
        (Some(m), _) | (None, Some(m)) => m,
    };
    let map = footage::map::parse(&read_text(&g.map, "marker map")?, &g.map)?;
    let obs = footage::corners::parse(&read_text(&g.corners, "corners file")?, &g.corners, &data.flight, &data.step, &map)?;
    let camera = Camera::with_intrinsics([cam.width_px, cam.height_px], [cam.fx, cam.fy], [cam.cx, cam.cy], mount_pitch_deg);
    data.observations = Some(obs);
    data.scene = Some(Scene { map, camera });
    Ok(())
}
