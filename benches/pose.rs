//! Per-frame time of the geometric pose estimator (`pose::estimate`): frames
//! with one marker and frames with three or more, from the default flights
//! (world and flights from seed 2023, the default camera with its 1 px corner
//! noise, projected observation).
//!
//! Each iteration estimates a batch of `BATCH` frames one after the other on
//! one thread; criterion's throughput is in frames, so the time per frame is
//! the reported time divided by `BATCH` (or 1 / "elem/s"). Inputs are built
//! outside the timed closures. Targets (issue 11): ≤ 20 µs per single-marker
//! frame, ≤ 100 µs per multi-marker frame.
//!
//! `cargo bench --bench pose`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use vfmbench::config::{CameraConfig, FlightConfig, WorldConfig};
use vfmbench::observe::{Detection, ProjectedObserver};
use vfmbench::pose::{self, MarkerMap};
use vfmbench::rng::SeedTree;
use vfmbench::sim::flight::simulate_flight;
use vfmbench::sim::Warehouse;

const BATCH: usize = 64;

/// `BATCH` frames with exactly one marker and `BATCH` with at least three.
fn inputs() -> (MarkerMap, ProjectedObserver, Vec<Vec<Detection>>, Vec<Vec<Detection>>) {
    let seeds = SeedTree::new(2023);
    let world = Warehouse::build(&WorldConfig::default(), &mut seeds.stream("sim/world")).expect("default world");
    let map = MarkerMap::from_world(&world).expect("the warehouse's markers map");
    let obs = ProjectedObserver::new(&CameraConfig::default());
    let (mut single, mut multi) = (Vec::new(), Vec::new());
    for i in 0..2000 {
        let flight = simulate_flight(&world, &FlightConfig::default(), &mut seeds.stream(&format!("sim/flight/{i}")), i).expect("default flight");
        let mut rng = seeds.stream(&format!("sim/observe/{i}"));
        for f in flight.frames.iter().step_by(3) {
            let dets = obs.observe(&world, &f.pose, &mut rng);
            match dets.len() {
                1 if single.len() < BATCH => single.push(dets),
                n if n >= 3 && multi.len() < BATCH => multi.push(dets),
                _ => {}
            }
        }
        if single.len() == BATCH && multi.len() == BATCH {
            break;
        }
    }
    assert_eq!((single.len(), multi.len()), (BATCH, BATCH), "the default flights give enough frames of both kinds");
    (map, obs, single, multi)
}

fn bench(c: &mut Criterion) {
    let (map, obs, single, multi) = inputs();
    let cam = &obs.camera;
    let markers: usize = multi.iter().map(Vec::len).sum();
    println!("multi-marker frames: {:.2} markers on average", markers as f64 / BATCH as f64);
    let mut g = c.benchmark_group("pose_estimate");
    g.throughput(Throughput::Elements(BATCH as u64));
    for (name, frames) in [("single_marker", &single), ("multi_marker", &multi)] {
        g.bench_function(name, |b| b.iter(|| frames.iter().filter_map(|d| pose::estimate(black_box(d), &map, cam)).map(|e| e.x_m).sum::<f64>()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
