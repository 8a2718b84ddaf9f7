//! Throughput of the image chain at 640×480 (the default camera): rendering a
//! frame, detecting markers in it, and both, on frames of the default flights;
//! and detection alone on one 16 MP frame (4608×3456, the size of the largest
//! real photo `scripts/aruco_speed.py` compares with OpenCV).
//!
//! Each iteration processes a batch of `BATCH` frames in parallel over rayon's
//! pool (as a dataset run would, one frame per task); criterion's throughput is in
//! frames, so its "elem/s" is frames per second. Inputs (world, poses, and for the
//! detection bench the rendered images) are built outside the timed closures from
//! fixed seeds.
//!
//! `cargo bench --bench observe`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rayon::prelude::*;

use vfmbench::config::{CameraConfig, FlightConfig, WorldConfig};
use vfmbench::observe::aruco::{Detector, DetectorParams};
use vfmbench::observe::render::{RenderOptions, Renderer};
use vfmbench::rng::SeedTree;
use vfmbench::sim::flight::simulate_flight;
use vfmbench::sim::geometry::Pose;
use vfmbench::sim::{Camera, Warehouse};

const BATCH: usize = 32;

fn inputs() -> (Renderer, Vec<Pose>) {
    let seeds = SeedTree::new(2023);
    let world = Warehouse::build(&WorldConfig::default(), &mut seeds.stream("sim/world")).expect("default world");
    let camera = Camera::new(&CameraConfig::default());
    let renderer = Renderer::new(&world, &camera, RenderOptions::default());
    let fc = FlightConfig::default();
    let mut poses = Vec::new();
    for i in 0.. {
        let flight = simulate_flight(&world, &fc, &mut seeds.stream(&format!("sim/flight/{i}")), i).expect("default flight");
        poses.extend(flight.frames.iter().step_by(23).map(|f| f.pose).filter(|p| !renderer.truth(p).is_empty()));
        if poses.len() >= BATCH {
            break;
        }
    }
    poses.truncate(BATCH);
    (renderer, poses)
}

fn bench(c: &mut Criterion) {
    let (renderer, poses) = inputs();
    let detector = Detector::new(DetectorParams::refined());
    let noise = SeedTree::new(0);
    let images: Vec<_> = poses.iter().map(|p| renderer.render_gray(p, &mut noise.stream("n")).0).collect();

    let mut g = c.benchmark_group("observe_640x480");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.sample_size(20);
    g.bench_function("render", |b| b.iter(|| poses.par_iter().map(|p| renderer.render_gray(p, &mut noise.stream("n")).0.width()).sum::<u32>()));
    g.bench_function("detect", |b| b.iter(|| images.par_iter().map(|img| detector.detect(img).len()).sum::<usize>()));
    g.bench_function("render_detect", |b| {
        b.iter(|| poses.par_iter().map(|p| detector.detect(&renderer.render_gray(p, &mut noise.stream("n")).0).len()).sum::<usize>())
    });
    g.finish();
}

fn bench_16mp(c: &mut Criterion) {
    let seeds = SeedTree::new(2023);
    let world = Warehouse::build(&WorldConfig::default(), &mut seeds.stream("sim/world")).expect("default world");
    let camera = Camera::new(&CameraConfig { resolution_px: [4608, 3456], ..CameraConfig::default() });
    let renderer = Renderer::new(&world, &camera, RenderOptions::default());
    let flight = simulate_flight(&world, &FlightConfig::default(), &mut seeds.stream("sim/flight/0"), 0).expect("default flight");
    let pose = flight.frames.iter().map(|f| f.pose).find(|p| !renderer.truth(p).is_empty()).expect("a frame with a marker");
    let image = renderer.render_gray(&pose, &mut SeedTree::new(0).stream("n")).0;
    let detector = Detector::default();
    let mut g = c.benchmark_group("observe_16mp");
    g.throughput(Throughput::Elements(1));
    g.sample_size(10);
    g.bench_function("detect", |b| b.iter(|| detector.detect(&image).len()));
    g.finish();
}

criterion_group!(benches, bench, bench_16mp);
criterion_main!(benches);
