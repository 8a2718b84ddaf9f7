//! `vfmbench camera FILE`, `vfmbench map FILE` (an experiment's camera and
//! marker map as files, `footage::camera` and `footage::map`) and
//! `vfmbench features IMAGES…` (real footage → a dataset CSV that `dataset:`
//! accepts, `footage`).
//!
//! `features` refuses, before detecting anything: an unreadable camera, map or
//! pose file, two images with the same file name, an image without a pose.
//! While detecting, an unreadable or oversized image or one whose size is not
//! the camera's stops the command (exit 2, nothing written): a recording with
//! a broken file should be looked at, not silently shortened. Counted and
//! reported instead: frames with no mapped marker (left out, as in the
//! paper), detections of ids not in the map (dropped), and detections with a
//! corner the lens model cannot undistort (dropped).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{bail, Context, Result};
use rayon::prelude::*;

use crate::footage::map::MapFormat;
use crate::footage::{self, CameraFile, PoseRow};
use crate::io::write_atomic;
use crate::observe::aruco::{CornerRefinement, Detector, DetectorParams};
use crate::pose::MarkerMap;
use crate::rng::SeedTree;
use crate::sim::{Camera, Warehouse};

use super::shared::{bar, load_experiment};

#[derive(Debug, clap::Args)]
pub struct CameraArgs {
    /// Experiment YAML, or a bare name looked up in experiments/.
    file: String,
    /// Output file (OpenCV calibration YAML).
    #[arg(long, value_name = "FILE", default_value = "camera.yaml")]
    out: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct MapArgs {
    /// Experiment YAML, or a bare name looked up in experiments/.
    file: String,
    /// Output file: .yaml/.yml or .csv (see `footage::map` for the schema).
    #[arg(long, value_name = "FILE", default_value = "map.yaml")]
    out: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct FeaturesArgs {
    /// Image files (PNG or JPEG), one per frame; the rows keep this order.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// Camera file: OpenCV calibration YAML or ROS camera_info YAML.
    #[arg(long, value_name = "FILE")]
    camera: PathBuf,
    /// Marker map: .yaml/.yml or .csv (ids and world corners).
    #[arg(long, value_name = "FILE")]
    map: PathBuf,
    /// Ground truth: CSV with image, x_m, y_m, z_m, yaw_deg[, flight][, step].
    #[arg(long, value_name = "FILE")]
    poses: PathBuf,
    /// Output dataset CSV (the schema `dataset:` reads).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Also write each row's undistorted marker corners (flight, step, id,
    /// four corners) — what a geometric estimator needs besides the features
    /// (an experiment's `geometry.corners`, for `model: pnp`).
    #[arg(long, value_name = "FILE")]
    corners: Option<PathBuf>,
    /// Sub-pixel corner refinement (edge lines), as `camera.corner_refinement:
    /// edge_lines`; OpenCV's default is off.
    #[arg(long)]
    refine: bool,
    /// Corners closer than this to the image border reject a marker (px), as
    /// `camera.border_px`.
    #[arg(long, value_name = "PX", default_value_t = 3)]
    border_px: u32,
    /// Feature columns for ids 0 … N-1 (default: the map's largest id + 1);
    /// must equal the experiment's `features.markers`.
    #[arg(long, value_name = "N")]
    markers: Option<usize>,
    /// Refuse images with more pixels than this (from the header, before decoding).
    #[arg(long, value_name = "N", default_value_t = super::detect::DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
}

/// The camera and world of a simulated experiment.
fn simulated(file: &str) -> Result<(crate::config::Experiment, Camera, Warehouse)> {
    let exp = load_experiment(file)?;
    let Some(sim) = exp.sim() else { bail!("experiment `{}` reads an existing dataset; it has no simulated camera or world", exp.name) };
    let world = Warehouse::build(&sim.world, &mut SeedTree::new(exp.seed).stream("sim/world")).map_err(|e| anyhow::anyhow!("building the world: {e}"))?;
    let cam = Camera::new(&sim.camera);
    Ok((exp, cam, world))
}

pub fn camera(a: CameraArgs) -> Result<ExitCode> {
    let (exp, cam, _) = simulated(&a.file)?;
    let pitch = exp.sim().map_or(0.0, |s| s.camera.mount_pitch_deg);
    let file = CameraFile {
        width_px: cam.width_px,
        height_px: cam.height_px,
        fx: cam.fx,
        fy: cam.fy,
        cx: cam.cx,
        cy: cam.cy,
        dist: [0.0; 5],
        mount_pitch_deg: Some(pitch),
    };
    write_atomic(&a.out, file.to_opencv_yaml().as_bytes()).with_context(|| format!("writing {}", a.out.display()))?;
    say!("{}: camera of `{}` ({} × {} px, fx = fy = {:.3} px, no distortion)", a.out.display(), exp.name, cam.width_px, cam.height_px, cam.fx);
    Ok(ExitCode::SUCCESS)
}

pub fn map(a: MapArgs) -> Result<ExitCode> {
    let Some(format) = MapFormat::of(&a.out) else { bail!("{}: name the map file .yaml, .yml or .csv", a.out.display()) };
    let (exp, _, world) = simulated(&a.file)?;
    let map = MarkerMap::from_world(&world).map_err(|e| anyhow::anyhow!("the world's markers: {e}"))?;
    write_atomic(&a.out, footage::map::write(&map, format).as_bytes()).with_context(|| format!("writing {}", a.out.display()))?;
    say!("{}: {} markers of `{}`", a.out.display(), map.len(), exp.name);
    Ok(ExitCode::SUCCESS)
}

fn read(path: &std::path::Path, what: &str) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read the {what}", path.display()))
}

pub fn features(a: FeaturesArgs, quiet: bool) -> Result<ExitCode> {
    if a.max_pixels == 0 {
        bail!("--max-pixels must be at least 1");
    }
    let camera = CameraFile::parse(&read(&a.camera, "camera file")?, &a.camera)?;
    let map = footage::map::parse(&read(&a.map, "marker map")?, &a.map)?;
    let poses = footage::poses::parse(&read(&a.poses, "pose file")?, &a.poses)?;
    let enc = footage::encoder_for(&map, a.markers).map_err(anyhow::Error::msg)?;
    // Join every image to its pose before detecting anything.
    let mut names = HashSet::new();
    let mut joined: Vec<PoseRow> = Vec::with_capacity(a.images.len());
    let mut missing = Vec::new();
    for path in &a.images {
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else { bail!("{}: not an image file name", path.display()) };
        if !names.insert(name.to_string()) {
            bail!("two images are named {name:?}; the pose file joins on file names, so they must differ");
        }
        match poses.get(name) {
            Some(p) => joined.push(p.clone()),
            None => missing.push(name.to_string()),
        }
    }
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(5).map(String::as_str).collect();
        bail!(
            "{}: no pose for {} of {} image(s): {}{}",
            a.poses.display(),
            missing.len(),
            a.images.len(),
            shown.join(", "),
            if missing.len() > 5 { ", …" } else { "" }
        );
    }
    let mut seen_keys = HashMap::new();
    for (p, path) in joined.iter().zip(&a.images) {
        if let Some(other) = seen_keys.insert((p.flight, p.step), path) {
            bail!("{} and {} have the same flight and step ({}, {}) in {}", other.display(), path.display(), p.flight, p.step, a.poses.display());
        }
    }
    let params = DetectorParams {
        corner_refinement: if a.refine { CornerRefinement::EdgeLines } else { CornerRefinement::None },
        min_distance_to_border: a.border_px,
        ..DetectorParams::default()
    };
    let detector = Detector::new(params);
    let pb = bar(a.images.len() as u64, quiet, "features");
    let failed = AtomicUsize::new(0);
    let results: Vec<Result<footage::ImageDetections, String>> = a
        .images
        .par_iter()
        .map(|path| {
            // After a failure the rest is not worth decoding: the command stops.
            if failed.load(Ordering::Relaxed) > 0 {
                return Err(String::new());
            }
            let r = super::detect::open_gray(path, a.max_pixels)
                .and_then(|gray| footage::observe_image(&gray, &detector, &camera, &map).map_err(|e| format!("{}: {e}", path.display())));
            if r.is_err() {
                failed.fetch_add(1, Ordering::Relaxed);
            }
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    // The first real failure in argument order (skipped images carry an empty message).
    if let Some(e) = results.iter().filter_map(|r| r.as_ref().err()).find(|e| !e.is_empty()) {
        bail!("{e}; nothing written");
    }
    let mut frames = Vec::with_capacity(results.len());
    let mut unknown: BTreeMap<usize, usize> = BTreeMap::new();
    let mut not_undistortable = 0usize;
    for (r, pose) in results.into_iter().zip(joined) {
        let r = r.map_err(anyhow::Error::msg)?;
        for id in r.unknown_ids {
            *unknown.entry(id).or_insert(0) += 1;
        }
        not_undistortable += r.not_undistortable;
        frames.push((pose, r.dets));
    }
    let data = footage::assemble(&frames, &enc);
    if data.is_empty() {
        bail!("none of the {} image(s) shows a marker of the map; nothing written", frames.len());
    }
    if let Some(c) = &a.corners {
        write_atomic(c, footage::corners_csv(&data).as_bytes()).with_context(|| format!("writing {}", c.display()))?;
    }
    data.write_csv(&a.out).with_context(|| format!("writing {}", a.out.display()))?;
    say!(
        "{}: {} rows from {} images ({} without a mapped marker, left out); feature columns for ids 0–{} (features.markers: {})",
        a.out.display(),
        data.len(),
        frames.len(),
        frames.len() - data.len(),
        enc.markers - 1,
        enc.markers
    );
    if !unknown.is_empty() {
        let list: Vec<String> = unknown.iter().map(|(id, n)| format!("{id} ×{n}")).collect();
        say!("dropped {} detection(s) of ids not in the map: {}", unknown.values().sum::<usize>(), list.join(", "));
    }
    if not_undistortable > 0 {
        say!("dropped {not_undistortable} detection(s) with a corner the lens model cannot undistort");
    }
    if let Some(c) = &a.corners {
        say!("{}: the rows' undistorted corners", c.display());
    }
    Ok(ExitCode::SUCCESS)
}
