//! Fit time per family on the default training set (8,778 rows, target x), with
//! each family's defaults (scikit-learn's / xgboost's).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use std::time::Duration;

use vfmbench::config::Target;

#[allow(dead_code)] // each bench uses part of the shared set-up
mod common;

fn bench_fit(c: &mut Criterion) {
    let d = common::paper_data(Target::X);
    let mut g = c.benchmark_group("fit");
    g.sample_size(10).measurement_time(Duration::from_secs(20)).warm_up_time(Duration::from_secs(1));
    for (name, params) in common::bench_models() {
        g.bench_function(BenchmarkId::new("train_8778", &name), |b| b.iter(|| black_box(params.fit(&d.train, &d.y_train, 1).expect("fits"))));
    }
    g.finish();
}

criterion_group!(benches, bench_fit);
criterion_main!(benches);
