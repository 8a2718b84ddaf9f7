//! An experiment's dataset, whichever its source: simulated (this module's
//! parent) or read from a `dataset:` CSV — and the record's description of it.
//!
//! Owns: the choice by [`Source`] and the [`DatasetInfo`] a run record carries
//! (source, SHA-256, size, simulation figures, load time). Must not: print or
//! draw progress (the caller passes `on_flight`), or touch the data.

use std::time::Instant;

use crate::config::{Experiment, Source};
use crate::dataset::{Dataset, DatasetError};
use crate::eval::record::DatasetInfo;
use crate::features::FeatureEncoder;
use crate::rng::SeedTree;
use crate::sim::SimError;

/// Why the dataset could not be had.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("simulation failed")]
    Simulation(#[source] SimError),
    #[error(transparent)]
    Read(#[from] DatasetError),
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
        Source::Dataset(path) => (Dataset::read_csv(path, &FeatureEncoder::new(&exp.features))?, path.display().to_string(), None),
    };
    let info = DatasetInfo { source, sha256: data.sha256(), rows: data.len(), features: data.x.cols(), simulation, load_s: t0.elapsed().as_secs_f64() };
    Ok((data, info))
}
