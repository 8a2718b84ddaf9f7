//! IMU propagation steps per second of the tracking filter (`track::Eskf::propagate`,
//! nominal state and the 15 × 15 covariance), one thread. Target (issue 13):
//! ≥ 200,000 steps per second on one core.
//!
//! Each iteration propagates `BATCH` consecutive 200 Hz samples of a simulated
//! BMI088 along a staircase route (built outside the timed closure, seed 2023);
//! criterion's throughput is in steps ("elem/s" = steps per second).
//!
//! `cargo bench --bench track -- --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{UnitQuaternion, Vector3};

use vfmbench::rng::SeedTree;
use vfmbench::sim::flight::FlightFrame;
use vfmbench::sim::geometry::{Pose, Pt3};
use vfmbench::sim::imu::{gravity, simulate_imu, ImuSample};
use vfmbench::sim::settings::ImuConfig;
use vfmbench::sim::timing::Trajectory;
use vfmbench::track::{Cov15, Eskf, Nominal, ProcessNoise};

const BATCH: usize = 1000;

fn inputs() -> (Vec<ImuSample>, Eskf) {
    let frames: Vec<FlightFrame> = (0..60)
        .map(|k| {
            let k32 = k as u32;
            let x = 0.05 * (k / 2) as f64;
            let y = 0.05 * (k - k / 2) as f64;
            FlightFrame { step: k32, pose: Pose { position: Pt3::new(2.0 + x, 3.0 + y, 1.5), yaw_rad: 0.01 * k as f64, pitch_rad: -0.03, roll_rad: 0.02 } }
        })
        .collect();
    let tr = Trajectory::with_step_s(&frames, 0.1).expect("a trajectory");
    let cfg = ImuConfig::default();
    let rec = simulate_imu(&tr, &cfg, &mut SeedTree::new(2023).stream("sim/imu/0"));
    let n = cfg.noise();
    let noise = ProcessNoise { accel_noise: n.accel_noise, gyro_noise: n.gyro_noise, accel_walk: n.accel_walk, gyro_walk: n.gyro_walk };
    let x = Nominal { p: Vector3::new(2.0, 3.0, 1.5), v: Vector3::zeros(), q: UnitQuaternion::identity(), ab: Vector3::zeros(), wb: Vector3::zeros() };
    (rec.samples, Eskf::new(x, Cov15::identity() * 1e-2, noise, gravity(cfg.gravity_m_s2)))
}

fn bench(c: &mut Criterion) {
    let (samples, start) = inputs();
    assert!(samples.len() >= BATCH);
    let dt = 1.0 / ImuConfig::default().rate_hz;
    let mut g = c.benchmark_group("track");
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function("imu_propagation", |b| {
        b.iter(|| {
            let mut f = start.clone();
            for s in &samples[..BATCH] {
                f.propagate(black_box(&s.accel), black_box(&s.gyro), dt);
            }
            black_box(f.x.p)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
