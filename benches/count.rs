//! Time of the product counter per survey frame at the default counting camera
//! (4000 × 3000, 90°, 1.5 m from the rack): the whole `count_rack` (marker,
//! blob counter a–h and label counter), and its three parts on their own, to
//! show where the time goes (`marker` = `count::marker::find_marker`, `labels`
//! = `labels::read_labels_rgb`, the block contrast and window greys included;
//! `marker_full_res` = the full-frame grey and detection the counter used before,
//! for comparison). The frame (rack 22 of the inventory world, seed
//! 2023) is rendered outside the timed closures. `two_frames_par` counts two
//! racks' frames at once over rayon's pool (the machine's throughput on 2 cores).
//!
//! `cargo bench --bench count -- --measurement-time 3 --sample-size 10` (the
//! bench profile, a release build: the README's figures);
//! `cargo bench --profile dev --bench count …` times the dev profile, whose
//! integer-overflow checks cost about 10 % here.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rayon::prelude::*;

use vfmbench::count::settings::CountConfig;
use vfmbench::count::survey::{build_world, counting_camera, survey_pose};
use vfmbench::count::{blobs, count_rack, labels, marker, CountParams, Homography, RackGeometry, RackOutcome};
use vfmbench::observe::aruco::{to_gray, Detector, DetectorParams};
use vfmbench::observe::render::{RenderOptions, Renderer};
use vfmbench::rng::SeedTree;
use vfmbench::sim::settings::{IslandFaces, WorldConfig};
use vfmbench::sim::Camera;

fn bench(c: &mut Criterion) {
    let wc = WorldConfig { island_faces: IslandFaces::Y, ..WorldConfig::default() };
    let world = build_world(2023, &wc).expect("default world");
    let cfg = CountConfig::default();
    let camera = Camera::new(&counting_camera(&cfg));
    let renderer = Renderer::new(&world, &camera, RenderOptions::default());
    let frames: Vec<_> =
        [22usize, 10].iter().map(|&r| (r, renderer.render_rgb(&survey_pose(&world, r, &cfg, 0.0), &mut SeedTree::new(0).stream("count/unused")).0)).collect();
    let geom = RackGeometry::from_world(&wc);
    let params = CountParams::default();
    let (rack, frame) = (&frames[0].0, &frames[0].1);
    let RackOutcome::Counted(rc) = count_rack(frame, *rack, &geom, &params, false) else { panic!("rack 22 is found at the defaults") };
    let corners = rc.marker_corners;
    let h: Homography = rc.homography;
    let detector = Detector::new(DetectorParams::refined());

    let mut g = c.benchmark_group("count_4000x3000");
    g.throughput(Throughput::Elements(1));
    g.bench_function("count_rack", |b| b.iter(|| matches!(count_rack(frame, *rack, &geom, &params, false), RackOutcome::Counted(_))));
    let (rack10, frame10) = (&frames[1].0, &frames[1].1);
    g.bench_function("count_rack_10", |b| b.iter(|| matches!(count_rack(frame10, *rack10, &geom, &params, false), RackOutcome::Counted(_))));
    g.bench_function("marker_10", |b| b.iter(|| marker::find_marker(frame10, *rack10).is_some()));
    g.bench_function("marker", |b| b.iter(|| marker::find_marker(frame, *rack).is_some()));
    g.bench_function("marker_full_res", |b| b.iter(|| detector.detect(&to_gray(frame)).len()));
    g.bench_function("blobs", |b| b.iter(|| blobs::count_blobs(frame, &corners, &geom, &h, &params, false).per_compartment.len()));
    g.bench_function("labels", |b| b.iter(|| labels::read_labels_rgb(frame, &geom, &h).len()));
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("two_frames_par", |b| {
        b.iter(|| frames.par_iter().filter(|(r, f)| matches!(count_rack(f, *r, &geom, &params, false), RackOutcome::Counted(_))).count())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
