//! Parameter sweeps: one base experiment, a grid of overrides, every combination
//! run and its R² recorded — the evidence behind the calibration of the default
//! experiments (`docs/calibration.md`).
//!
//! A sweep file:
//!
//! ```yaml
//! name: calibration            # results/<name>/sweep.csv, sweep.md
//! base: ../experiments/paper.yaml   # relative to the sweep file
//! seeds: [2023, 7]             # optional: each setting once per seed
//! set:                          # optional: applied to every run
//!   protocol.cv_folds: 0
//! grid:                         # dotted keys; every combination is run
//!   camera.hfov_deg: [60, 70, 80]
//!   flights.altitude_m: [[1.0, 2.0], [1.0, 2.5]]
//! ```
//!
//! Keys are dotted paths into the experiment (`models.0.max_depth` indexes a
//! list). Each combination is turned back into an experiment and checked by the
//! same validator as any file, before anything runs.
//!
//! Size: a sweep has at most [`MAX_SETTINGS`] settings (grid combinations ×
//! seeds). The count is a product of list lengths, computed before anything is
//! expanded; a larger grid is refused with its count. Settings are never held all
//! at once: [`Settings`] builds one from its index on demand, so checking every
//! setting up front and running them both take memory for one setting at a time.
//! The name follows the experiments' rule (it names `results/<name>/`), and so do
//! the settings' names `<name>-<index>`.
//!
//! Owns: expanding the grid and applying overrides (pure). [`run`] runs the
//! settings and builds `sweep.csv` / `sweep.md`; the CLI writes and prints them.

pub mod run;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::Value;

use crate::config::{self, Experiment};

/// The most settings (grid combinations × seeds) one sweep may have. Each
/// setting is a full experiment run (seconds to minutes), so 10,000 is already
/// days of work; the limit exists so that a grid written by mistake (6 keys × 10
/// values is 10⁶ settings) is refused at once with its count instead of being
/// started.
pub const MAX_SETTINGS: usize = 10_000;

/// A sweep file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: String,
    base: String,
    #[serde(default)]
    seeds: Vec<u64>,
    #[serde(default)]
    set: BTreeMap<String, Value>,
    grid: BTreeMap<String, Vec<Value>>,
}

/// One combination of the grid.
#[derive(Debug, Clone)]
pub struct Setting {
    pub index: usize,
    /// `(key, value)` for each grid key, in key order.
    pub values: Vec<(String, Value)>,
    pub experiment: Experiment,
}

/// A checked sweep: every setting was built and validated once by [`load`].
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: String,
    pub base: PathBuf,
    pub keys: Vec<String>,
    pub settings: Settings,
    /// SHA-256 of the sweep file and its base experiment (their bytes, in that
    /// order, each followed by a NUL): what ties the shards of one sweep together.
    pub fingerprint: String,
}

/// The settings of a sweep, built one at a time from their index: seeds
/// outermost, then the grid's cartesian product with the last key fastest.
#[derive(Debug, Clone)]
pub struct Settings {
    file: PathBuf,
    name: String,
    base: PathBuf,
    base_doc: Value,
    set: BTreeMap<String, Value>,
    grid: Vec<(String, Vec<Value>)>,
    seeds: Vec<Option<u64>>,
    len: usize,
}

/// How many settings a grid with value lists of lengths `lens` has, times the
/// number of seeds (`None` when it does not fit in a `u128`). Nothing is expanded.
pub fn count(lens: impl IntoIterator<Item = usize>, seeds: usize) -> Option<u128> {
    lens.into_iter().try_fold(seeds.max(1) as u128, |acc, n| acc.checked_mul(n as u128))
}

impl Settings {
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Setting `index`, built and validated (the same checks as an experiment file).
    pub fn get(&self, index: usize) -> Result<Setting, String> {
        let path = &self.file;
        if index >= self.len {
            return Err(format!("{}: setting {index} does not exist (the sweep has {})", path.display(), self.len));
        }
        let per_seed = self.len / self.seeds.len();
        let seed = self.seeds[index / per_seed];
        // Mixed radix, last key fastest.
        let mut rest = index % per_seed;
        let mut picks = vec![0usize; self.grid.len()];
        for (k, (_, vals)) in self.grid.iter().enumerate().rev() {
            picks[k] = rest % vals.len();
            rest /= vals.len();
        }
        let values: Vec<(String, Value)> = self.grid.iter().zip(&picks).map(|((k, vals), &i)| (k.clone(), vals[i].clone())).collect();
        let mut doc = self.base_doc.clone();
        for (k, v) in &self.set {
            set_path(&mut doc, k, v.clone()).map_err(|e| format!("{}: set: {e}", path.display()))?;
        }
        for (k, v) in &values {
            set_path(&mut doc, k, v.clone()).map_err(|e| format!("{}: grid: {e}", path.display()))?;
        }
        set_path(&mut doc, "name", Value::String(format!("{}-{index}", self.name)))?;
        if let Some(s) = seed {
            set_path(&mut doc, "seed", Value::from(s))?;
        }
        // JSON is YAML: the combination goes through the normal validator.
        let json = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
        let shown: Vec<String> = values.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        let experiment =
            config::parse(&json, &self.base).map_err(|e| format!("{}: setting {index} ({}): {}", path.display(), shown.join(", "), e.kind_message()))?;
        Ok(Setting { index, values, experiment })
    }

    /// Every setting in order, each built when the iterator reaches it.
    pub fn iter(&self) -> impl Iterator<Item = Result<Setting, String>> + '_ {
        (0..self.len).map(|i| self.get(i))
    }
}

/// `name` checked by the experiments' own rule (a one-key experiment carrying
/// it); the error is that rule's message, e.g. "`name` = \"\": must be 1-64 ...".
fn check_name(name: &str) -> Result<(), String> {
    let doc = format!("name: {}\n", serde_json::to_string(name).map_err(|e| e.to_string())?);
    config::parse(&doc, Path::new("sweep.yaml")).map(|_| ()).map_err(|e| e.kind_message())
}

/// Set `value` at the dotted `path` inside `doc`, creating maps on the way.
pub fn set_path(doc: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let mut cur = doc;
    let segs: Vec<&str> = path.split('.').collect();
    for (k, seg) in segs.iter().enumerate() {
        if seg.is_empty() {
            return Err(format!("`{path}`: empty key segment"));
        }
        let last = k + 1 == segs.len();
        if let Ok(i) = seg.parse::<usize>() {
            let arr = cur.as_array_mut().ok_or_else(|| format!("`{path}`: `{seg}` indexes a list, but `{}` is not a list", segs[..k].join(".")))?;
            let len = arr.len();
            let slot = arr.get_mut(i).ok_or_else(|| format!("`{path}`: index {i} is past the end of a list of {len}"))?;
            if last {
                *slot = value;
                return Ok(());
            }
            cur = slot;
        } else {
            if cur.is_null() {
                *cur = Value::Object(Default::default());
            }
            let map = cur.as_object_mut().ok_or_else(|| format!("`{path}`: `{}` is not a section", segs[..k].join(".")))?;
            if last {
                map.insert(seg.to_string(), value);
                return Ok(());
            }
            cur = map.entry(seg.to_string()).or_insert(Value::Null);
        }
    }
    Ok(())
}

/// Read and check a sweep file: its size first (without expanding the grid),
/// then every setting, one at a time, before anything runs.
pub fn load(path: &Path) -> Result<Sweep, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let raw: RawSweep = serde_saphyr::from_str_with_options(&text, config::yaml_options()).map_err(|e| format!("{}: {e}", path.display()))?;
    if raw.grid.is_empty() {
        return Err(format!("{}: `grid` must list at least one key", path.display()));
    }
    for (k, v) in &raw.grid {
        if v.is_empty() {
            return Err(format!("{}: grid key `{k}` has no values", path.display()));
        }
    }
    let n = count(raw.grid.values().map(Vec::len), raw.seeds.len());
    let len = match n {
        Some(n) if n <= MAX_SETTINGS as u128 => n as usize,
        _ => {
            let mut factors: Vec<String> = raw.grid.iter().map(|(k, v)| format!("{} ({k})", v.len())).collect();
            if !raw.seeds.is_empty() {
                factors.push(format!("{} (seeds)", raw.seeds.len()));
            }
            let shown = n.map_or_else(|| "more than 3.4e38".to_string(), |n| n.to_string());
            return Err(format!(
                "{}: the sweep has {shown} settings ({}); at most {MAX_SETTINGS} are allowed — split it into several sweeps or list fewer values",
                path.display(),
                factors.join(" × ")
            ));
        }
    };
    check_name(&raw.name).map_err(|m| format!("{}: {m}", path.display()))?;
    let longest = format!("{}-{}", raw.name, len - 1);
    check_name(&longest)
        .map_err(|m| format!("{}: `name` = {:?} is too long for {len} settings, named `<name>-<index>` up to {longest:?} ({m})", path.display(), raw.name))?;
    let base = path.parent().unwrap_or(Path::new("")).join(&raw.base);
    let base_text = std::fs::read_to_string(&base).map_err(|e| format!("{}: base experiment {}: {e}", path.display(), base.display()))?;
    // Validate the base itself first, for a clear error in its own terms.
    config::parse(&base_text, &base).map_err(|e| e.to_string())?;
    let base_doc: Value = serde_saphyr::from_str_with_options(&base_text, config::yaml_options()).map_err(|e| format!("{}: {e}", base.display()))?;
    let keys: Vec<String> = raw.grid.keys().cloned().collect();
    let seeds: Vec<Option<u64>> = if raw.seeds.is_empty() { vec![None] } else { raw.seeds.iter().copied().map(Some).collect() };
    let settings = Settings {
        file: path.to_path_buf(),
        name: raw.name.clone(),
        base: base.clone(),
        base_doc,
        set: raw.set,
        grid: raw.grid.into_iter().collect(),
        seeds,
        len,
    };
    for st in settings.iter() {
        st?;
    }
    let fingerprint = {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        for part in [text.as_bytes(), base_text.as_bytes()] {
            h.update(part);
            h.update([0u8]);
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    };
    Ok(Sweep { name: raw.name, base, keys, settings, fingerprint })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn dotted_paths() {
        let mut d = json!({"camera": {"hfov_deg": 70}, "models": [{"model": "knn"}]});
        set_path(&mut d, "camera.hfov_deg", json!(60)).unwrap();
        set_path(&mut d, "flights.oscillation.tilt_deg", json!(1.5)).unwrap();
        set_path(&mut d, "models.0.n_neighbors", json!(3)).unwrap();
        assert_eq!(d, json!({"camera": {"hfov_deg": 60}, "flights": {"oscillation": {"tilt_deg": 1.5}}, "models": [{"model": "knn", "n_neighbors": 3}]}));
        assert!(set_path(&mut d, "models.3.x", json!(1)).unwrap_err().contains("past the end"));
        assert!(set_path(&mut d, "camera.hfov_deg.x", json!(1)).unwrap_err().contains("not a section"));
        assert!(set_path(&mut d, "camera..x", json!(1)).unwrap_err().contains("empty"));
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn grid_expands_and_validates_every_setting() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), "base.yaml", "name: base\nflights: {count: 5, samples: 50}\ntargets: [x, y]\nmodels:\n  - model: knn\n");
        let s = write(
            tmp.path(),
            "s.yaml",
            "name: sw\nbase: base.yaml\nseeds: [1, 2]\nset: {protocol.cv_folds: 0}\ngrid:\n  camera.hfov_deg: [60, 80]\n  models.0.n_neighbors: [1, 3, 5]\n",
        );
        let sw = load(&s).unwrap();
        assert_eq!(sw.settings.len(), 12);
        assert_eq!(sw.keys, ["camera.hfov_deg", "models.0.n_neighbors"]);
        // Seeds outermost, then the grid with the last key fastest (the order of the
        // expansion this replaced, so sweep.csv rows keep their indices).
        let mut want = Vec::new();
        for seed in [1u64, 2] {
            for h in [60.0, 80.0] {
                for k in [1usize, 3, 5] {
                    want.push((seed, h, k));
                }
            }
        }
        let got: Vec<(u64, f64, usize)> = sw
            .settings
            .iter()
            .map(|st| {
                let e = st.unwrap().experiment;
                let crate::models::ModelParams::Knn(p) = &e.models[0].params else { panic!("knn") };
                (e.seed, e.sim().unwrap().camera.hfov_deg, p.n_neighbors)
            })
            .collect();
        assert_eq!(got, want);
        assert!(sw.settings.get(12).unwrap_err().contains("setting 12 does not exist"));
        let first = sw.settings.get(1).unwrap();
        let e = &first.experiment;
        assert_eq!(e.name, "sw-1");
        assert_eq!(e.seed, 1);
        assert_eq!(e.protocol.cv_folds, 0);
        assert_eq!(e.sim().unwrap().camera.hfov_deg, 60.0);
        assert_eq!(e.models[0].params, crate::models::ModelParams::Knn(crate::models::knn::KnnParams { n_neighbors: 3, ..Default::default() }));
        assert_eq!(sw.settings.get(11).unwrap().experiment.seed, 2);
        assert_eq!(e.targets, [crate::config::Target::X, crate::config::Target::Y], "`y` stays a string (YAML 1.2 booleans)");
        // A value the validator refuses is reported with its setting, before anything runs.
        let bad = write(tmp.path(), "bad.yaml", "name: sw\nbase: base.yaml\ngrid:\n  camera.hfov_deg: [60, 200]\n");
        let e = load(&bad).unwrap_err();
        assert!(e.contains("setting 1 (camera.hfov_deg = 200)") && e.contains("camera.hfov_deg"), "{e}");
        let unknown = write(tmp.path(), "u.yaml", "name: sw\nbase: base.yaml\ngrid:\n  camera.hfov: [60]\n");
        assert!(load(&unknown).unwrap_err().contains("unknown key `hfov`"));
        let empty = write(tmp.path(), "e.yaml", "name: sw\nbase: base.yaml\ngrid: {}\n");
        assert!(load(&empty).unwrap_err().contains("at least one key"));
        let nobase = write(tmp.path(), "n.yaml", "name: sw\nbase: nope.yaml\ngrid: {seed: [1]}\n");
        assert!(load(&nobase).unwrap_err().contains("nope.yaml"));
    }

    #[test]
    fn the_count_is_a_product_computed_without_expanding() {
        assert_eq!(count([10; 6], 0), Some(1_000_000));
        assert_eq!(count([2, 3], 2), Some(12));
        assert_eq!(count([usize::MAX; 6], 1), None, "overflow is `None`, not a wrapped count");
    }

    #[test]
    fn a_grid_above_the_limit_is_refused_with_its_count() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), "base.yaml", "name: base\nflights: {count: 5, samples: 50}\nmodels:\n  - model: knn\n");
        let ten = "[1, 2, 3, 4, 5, 6, 7, 8, 9, 10]";
        let keys = ["models.0.n_neighbors", "camera.hfov_deg", "camera.min_side_px", "camera.border_px", "flights.count", "world.boxes"];
        let grid: String = keys.iter().map(|k| format!("  {k}: {ten}\n")).collect();
        let big = write(tmp.path(), "big.yaml", &format!("name: big\nbase: base.yaml\ngrid:\n{grid}"));
        let t0 = std::time::Instant::now();
        let e = load(&big).unwrap_err();
        assert!(e.contains("big.yaml") && e.contains("the sweep has 1000000 settings") && e.contains("at most 10000"), "{e}");
        assert!(e.contains("10 (camera.border_px) × 10 (camera.hfov_deg)"), "{e}");
        assert!(t0.elapsed().as_secs() < 10, "refused from the count, not after expanding");
        // Seeds multiply: 2 × 5001 = 10002 > 10000.
        let values: Vec<String> = (0..5001).map(|i| i.to_string()).collect();
        let seeds = write(tmp.path(), "seeds.yaml", &format!("name: s\nbase: base.yaml\nseeds: [1, 2]\ngrid:\n  seed: [{}]\n", values.join(", ")));
        let e = load(&seeds).unwrap_err();
        assert!(e.contains("10002 settings (5001 (seed) × 2 (seeds))"), "{e}");
        // Exactly the limit is allowed, and the last setting is the last combination.
        let values: Vec<String> = (0..MAX_SETTINGS).map(|i| i.to_string()).collect();
        let at = write(tmp.path(), "at.yaml", &format!("name: at\nbase: base.yaml\ngrid:\n  seed: [{}]\n", values.join(", ")));
        let sw = load(&at).unwrap();
        assert_eq!(sw.settings.len(), MAX_SETTINGS);
        let last = sw.settings.get(MAX_SETTINGS - 1).unwrap();
        assert_eq!((last.experiment.seed, last.experiment.name.as_str()), (MAX_SETTINGS as u64 - 1, "at-9999"));
    }

    #[test]
    fn the_sweep_name_follows_the_experiment_rule() {
        let tmp = tempfile::tempdir().unwrap();
        write(tmp.path(), "base.yaml", "name: base\nflights: {count: 5, samples: 50}\nmodels:\n  - model: knn\n");
        for name in ["\"\"", "\"../up\"", "\".hidden\"", "\"a b\""] {
            let f = write(tmp.path(), "n.yaml", &format!("name: {name}\nbase: base.yaml\ngrid:\n  seed: [1, 2]\n"));
            let e = load(&f).unwrap_err();
            assert!(e.contains("n.yaml: `name` = ") && e.contains("must be 1-64 characters") && e.contains("it names the results folder"), "{name}: {e}");
        }
        // 62 characters + "-10" for the 11th setting is 65: too long for the settings' names.
        let long = "a".repeat(62);
        let values: Vec<String> = (0..11).map(|i| i.to_string()).collect();
        let f = write(tmp.path(), "l.yaml", &format!("name: {long}\nbase: base.yaml\ngrid:\n  seed: [{}]\n", values.join(", ")));
        let e = load(&f).unwrap_err();
        assert!(e.contains("is too long for 11 settings") && e.contains(&format!("{long}-10")), "{e}");
        let f = write(tmp.path(), "ok.yaml", &format!("name: {long}\nbase: base.yaml\ngrid:\n  seed: [1, 2]\n"));
        assert_eq!(load(&f).unwrap().name, long);
    }
}
