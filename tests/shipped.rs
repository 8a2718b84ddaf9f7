//! The shipped experiment and sweep files: every one validates, and
//! `experiments/paper.yaml` — which claims to write every key at its default —
//! really is the defaults (so recalibrating a default cannot leave it behind).

use std::path::{Path, PathBuf};

use vfmbench::config::{self, FeatureConfig, ProtocolConfig, SimConfig, Source};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn yaml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "yaml")).collect();
    v.sort();
    v
}

#[test]
fn every_shipped_experiment_validates() {
    let files = yaml_files(&root().join("experiments"));
    assert!(files.len() >= 6, "{files:?}");
    for f in files {
        // Inventory files (`vfmbench count`) have a top-level `count:` section.
        let is_inventory = std::fs::read_to_string(&f).unwrap().lines().any(|l| l.starts_with("count:"));
        let name = if is_inventory {
            config::inventory::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display())).name
        } else {
            config::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display())).name
        };
        assert_eq!(name, f.file_stem().unwrap().to_string_lossy(), "{}: name matches the file", f.display());
    }
}

#[test]
fn the_shipped_flight_flies_the_surveys_world_with_the_surveys_camera() {
    let survey = config::inventory::load(&root().join("experiments/inventory.yaml")).unwrap();
    let flight = config::inventory::load(&root().join("experiments/inventory_flight.yaml")).unwrap();
    assert_eq!((flight.world, flight.seed), (survey.world, survey.seed), "the same warehouse and boxes");
    assert_eq!(flight.count.mode, "flight");
    assert_eq!((flight.count.standoff_m, flight.count.height_m, flight.count.camera), (survey.count.standoff_m, survey.count.height_m, survey.count.camera));
    assert!(flight.count.flight.is_some() && flight.count.grid.racks.is_empty());
}

#[test]
fn the_shipped_inventory_is_the_count_defaults_on_the_paper_world() {
    let inv = config::inventory::load(&root().join("experiments/inventory.yaml")).unwrap();
    assert_eq!(inv.count, vfmbench::count::settings::CountConfig::default());
    let paper = config::load(&root().join("experiments/paper.yaml")).unwrap();
    let Source::Simulate(sim) = &paper.source else { panic!("paper.yaml simulates") };
    assert_eq!(inv.world, sim.world, "the inventory surveys the paper's world");
    assert_eq!(inv.seed, paper.seed, "and the same boxes");
}

#[test]
fn every_shipped_sweep_validates_every_setting() {
    let dir = root().join("experiments/sweeps");
    let sweeps: Vec<PathBuf> = yaml_files(&dir).into_iter().filter(|p| !p.ends_with("calibration_base.yaml")).collect();
    assert!(sweeps.len() >= 3, "{sweeps:?}");
    config::load(&dir.join("calibration_base.yaml")).expect("the sweeps' base experiment validates");
    for f in sweeps {
        let s = vfmbench::sweep::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(!s.settings.is_empty(), "{}", f.display());
    }
}

#[test]
fn paper_yaml_is_the_defaults() {
    let exp = config::load(&root().join("experiments/paper.yaml")).unwrap();
    let Source::Simulate(sim) = &exp.source else { panic!("paper.yaml simulates") };
    let defaults = SimConfig { world: Default::default(), flights: Default::default(), camera: Default::default() };
    assert_eq!(**sim, defaults, "experiments/paper.yaml's world/flights/camera differ from src/config defaults");
    assert_eq!(exp.features, FeatureConfig::default());
    assert_eq!(exp.protocol, ProtocolConfig::default());
    assert_eq!(exp.seed, config::defaults::SEED);
}

#[test]
fn implementations_is_the_paper_task_holdout_only() {
    let paper = config::load(&root().join("experiments/paper.yaml")).unwrap();
    let mut imp = config::load(&root().join("experiments/implementations.yaml")).unwrap();
    assert_eq!(imp.protocol.cv_folds, 0);
    // Every family under every backend that has it, once.
    let mut pairs: Vec<(&str, &str)> = imp.models.iter().map(|m| (m.params.family(), m.backend.name())).collect();
    let n = pairs.len();
    pairs.sort();
    pairs.dedup();
    assert_eq!(pairs.len(), n, "no family × backend twice");
    for b in vfmbench::models::backend::BACKENDS {
        for f in vfmbench::models::backend::Backend::parse(b).unwrap().families() {
            assert!(pairs.contains(&(f, b)), "{f} under {b} is missing");
        }
    }
    imp.protocol.cv_folds = paper.protocol.cv_folds;
    imp.name = paper.name.clone();
    imp.description = paper.description.clone();
    imp.models = paper.models.clone();
    assert_eq!(imp, paper, "every other key as in paper.yaml");
}

#[test]
fn paper_by_flight_is_paper_with_held_out_flights() {
    let paper = config::load(&root().join("experiments/paper.yaml")).unwrap();
    let mut held_out = config::load(&root().join("experiments/paper_by_flight.yaml")).unwrap();
    assert_eq!(held_out.protocol.split, vfmbench::protocol::SplitMode::ByFlight);
    assert_eq!(held_out.name, "paper_by_flight");
    held_out.protocol.split = paper.protocol.split;
    held_out.name = paper.name.clone();
    held_out.description = paper.description.clone();
    assert_eq!(held_out, paper, "every other key as in paper.yaml");
}

#[test]
fn the_sin_cos_experiments_are_paper_on_yaw_learned_as_an_angle() {
    use vfmbench::config::{Target, YawEncoding};
    let paper = config::load(&root().join("experiments/paper.yaml")).unwrap();
    for (file, split) in [("yaw_sin_cos", "paper.yaml"), ("yaw_sin_cos_by_flight", "paper_by_flight.yaml")] {
        let base = config::load(&root().join("experiments").join(split)).unwrap();
        let mut e = config::load(&root().join(format!("experiments/{file}.yaml"))).unwrap();
        assert_eq!((e.name.as_str(), e.yaw_encoding, e.targets.as_slice()), (file, YawEncoding::SinCos, &[Target::Yaw][..]));
        assert!(e.models.iter().all(|m| !m.params.is_geometric()), "{file}: the regressors only (PnP does not learn yaw)");
        assert_eq!(e.models[..], base.models[..e.models.len()], "{file}: the paper's eight regressors");
        assert_eq!(e.protocol, base.protocol, "{file}: the protocol of {split}");
        // Everything else is paper.yaml's.
        (e.name, e.yaw_encoding, e.targets, e.models, e.description) =
            (paper.name.clone(), paper.yaw_encoding, paper.targets.clone(), paper.models.clone(), paper.description.clone());
        e.protocol = paper.protocol.clone();
        let p = &paper;
        assert_eq!(&e, p, "{file}: every other key as in paper.yaml");
    }
}
