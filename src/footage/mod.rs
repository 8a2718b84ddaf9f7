//! Real footage in: the files a real setup has (camera, marker map, ground-truth
//! poses) and the pipeline from images to a dataset in the paper's schema.
//!
//! Owns: reading and writing those files (`camera`, `map`, `poses`) and
//! turning detections in images into feature rows (`build`). Must not: run
//! the simulation, or decide what goes to the console.

pub mod camera;
