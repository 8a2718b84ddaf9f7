//! Inference latency per family on the default dataset (target x): one sample,
//! and the whole 2,925-row test set as one batch. Models are fitted outside the
//! timed closures. Group `implementations`: the same for every entry of
//! experiments/implementations.yaml (each family under vfmbench, smartcore and
//! linfa), e.g. `cargo bench --bench inference -- implementations --measurement-time 2`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

use vfmbench::config::Target;

#[allow(dead_code)] // each bench uses part of the shared set-up
mod common;

fn bench_inference(c: &mut Criterion) {
    let d = common::paper_data(Target::X);
    let mut g = c.benchmark_group("predict");
    g.sample_size(20);
    for (name, params) in common::bench_models() {
        let model = params.fit(&d.train, &d.y_train, 1).expect("fits");
        let row = d.test.row(17).to_vec();
        g.bench_with_input(BenchmarkId::new("one_sample", &name), &row, |b, r| b.iter(|| black_box(model.predict_row(black_box(r)))));
        g.bench_with_input(BenchmarkId::new("batch_2925", &name), &d.test, |b, x| b.iter(|| black_box(model.predict_batch(black_box(x)))));
    }
    g.finish();
}

fn bench_implementations(c: &mut Criterion) {
    let d = common::paper_data(Target::X);
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/implementations.yaml");
    let exp = vfmbench::config::load(&file).expect("experiments/implementations.yaml validates");
    let mut g = c.benchmark_group("implementations");
    g.sample_size(10);
    let row = d.test.row(17).to_vec();
    for entry in exp.models {
        let model = entry.fit(&d.train, &d.y_train, 1).expect("fits");
        g.bench_with_input(BenchmarkId::new("one_sample", &entry.name), &row, |b, r| b.iter(|| black_box(model.predict_row(black_box(r)))));
        g.bench_with_input(BenchmarkId::new("batch_2925", &entry.name), &d.test, |b, x| b.iter(|| black_box(model.predict_batch(black_box(x)))));
    }
    g.finish();
}

criterion_group!(benches, bench_inference, bench_implementations);
criterion_main!(benches);
