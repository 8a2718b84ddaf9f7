//! vfmbench — a benchmark and reproduction harness for indoor drone positioning
//! with virtual fiducial markers, after Ekici et al., "Warehouse Drone: Indoor
//! Positioning and Product Counter with Virtual Fiducial Markers", *Drones* 2023,
//! 7(1):3.
//!
//! The pipeline, one module per stage (data flows one way):
//!
//! ```text
//! config ─► sim (world, flight, camera) ─► observe ─► features ─► dataset
//!                                                                   │
//! report ◄── eval (metrics, timing, CV) ◄── models ◄── protocol (split, scale, folds)
//! ```
//!
//! `generate` strings the first half together (settings → dataset); `eval::run`
//! the second (dataset → run record). `pose` estimates the pose geometrically
//! from the detections (PnP with the marker map, no training); `eval` scores it
//! beside the models. `count` is the product counter (§2.4): from rendered
//! survey frames (`observe::render`) it counts the boxes per compartment (the
//! paper's blob pipeline, and the Data Matrix labels read with
//! `observe::barcode`), scored against the world in `count::score`. `footage`
//! is the way in for real recordings: camera, marker-map and pose files, and
//! images → detections → the same dataset schema. Only `cli`, `dataset`,
//! `footage` (its files) and `report` touch the
//! filesystem (writing through `io`); everything else is pure and deterministic
//! given the experiment seed (`rng`).
//!
//! Below the stages sit small shared modules that import nothing else of the
//! crate: `angle` (degree wrapping), `check` (the YAML checking helpers every
//! stage's section uses), `io` (atomic file and folder writes), `matrix` and
//! `rng`.

pub mod angle;
pub mod check;
pub mod cli;
pub mod config;
pub mod count;
pub mod dataset;
pub mod eval;
pub mod features;
pub mod footage;
pub mod generate;
pub mod io;
pub mod matrix;
pub mod models;
pub mod observe;
pub mod pose;
pub mod protocol;
pub mod report;
pub mod rng;
pub mod sim;
pub mod sweep;
pub mod track;
