//! Inference latency per family on the default dataset (target x): one sample,
//! and the whole 2,925-row test set as one batch. Models are fitted outside the
//! timed closures.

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

criterion_group!(benches, bench_inference);
criterion_main!(benches);
