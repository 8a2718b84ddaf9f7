//! Shared set-up for the model benchmarks: the default paper dataset (simulated
//! from the fixed seed of experiments/paper.yaml), split 8,778 / 2,925 and
//! standardised exactly as `vfmbench experiment` does.

use vfmbench::config::{FeatureConfig, FlightConfig, SimConfig, Target, WorldConfig};
use vfmbench::generate;
use vfmbench::matrix::Matrix;
use vfmbench::protocol::{train_test_split, Scaler};
use vfmbench::rng::SeedTree;

pub struct Data {
    pub train: Matrix,
    pub test: Matrix,
    pub y_train: Vec<f64>,
}

pub fn paper_data(target: Target) -> Data {
    let seeds = SeedTree::new(2023);
    let sim = SimConfig { world: WorldConfig::default(), flights: FlightConfig::default(), camera: Default::default() };
    let out = generate::simulate(&seeds, &sim, &FeatureConfig::default(), &|| {}).expect("the default simulation runs");
    let d = out.dataset;
    let split = train_test_split(d.len(), 0.25, &mut seeds.stream("split"));
    let train = d.x.select_rows(&split.train);
    let test = d.x.select_rows(&split.test);
    let scaler = Scaler::fit(&train);
    let y = d.target(target);
    Data { train: scaler.transform(&train), test: scaler.transform(&test), y_train: split.train.iter().map(|&i| y[i]).collect() }
}

/// The models the benchmarks time: every family at its defaults, plus AdaBoost
/// over full-depth trees (the variant that matches the paper's AdaBoost row).
pub fn bench_models() -> Vec<(String, vfmbench::models::ModelParams)> {
    use vfmbench::models::{adaboost::AdaBoostParams, ModelParams, FAMILIES};
    let mut v: Vec<(String, ModelParams)> = FAMILIES.iter().map(|f| (f.to_string(), ModelParams::default_for(f).expect("listed family"))).collect();
    v.push(("adaboost_full_depth".into(), ModelParams::AdaBoost(AdaBoostParams { max_depth: None, ..Default::default() })));
    v
}
