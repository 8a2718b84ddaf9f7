//! Implementations as benchmark rows: `backend: vfmbench | smartcore | linfa`
//! on a `models:` entry (issue 15 §1). vfmbench's own families are the
//! default; the others run the same checked hyper-parameters through a crate
//! of the Rust ML ecosystem ([`super::ecosystem`], cargo feature `ecosystem`).
//!
//! Owns: which backend implements which family, and which hyper-parameter
//! values each backend can honour. A value a backend cannot honour is refused
//! when the experiment is checked (naming the key), never silently replaced;
//! a *default* it cannot honour (e.g. smartcore's SVR has no shrinking) is
//! listed in [`NOT_HONOURED`] and in the README.
//!
//! Must not: read the clock or do I/O (as every family).

use serde::Serialize;

use super::registry::ModelParams;
use super::{ModelError, Regressor};
use crate::matrix::Matrix;

/// Who implements a model entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// vfmbench's own implementation of the reference library's semantics.
    #[default]
    Vfmbench,
    /// smartcore 0.7.
    Smartcore,
    /// linfa 0.8 (linfa-nn, linfa-svm).
    Linfa,
}

/// Every `backend:` value.
pub const BACKENDS: [&str; 3] = ["vfmbench", "smartcore", "linfa"];

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Vfmbench => "vfmbench",
            Backend::Smartcore => "smartcore",
            Backend::Linfa => "linfa",
        }
    }

    pub fn parse(s: &str) -> Option<Backend> {
        match s {
            "vfmbench" => Some(Backend::Vfmbench),
            "smartcore" => Some(Backend::Smartcore),
            "linfa" => Some(Backend::Linfa),
            _ => None,
        }
    }

    /// The families this backend implements (vfmbench: all of them).
    pub fn families(self) -> &'static [&'static str] {
        match self {
            Backend::Vfmbench => super::FAMILIES,
            Backend::Smartcore => &["knn", "random_forest", "svr"],
            Backend::Linfa => &["knn", "svr"],
        }
    }
}

/// The backends that implement `family`, as a list for error messages.
pub fn backends_of(family: &str) -> Vec<&'static str> {
    [Backend::Vfmbench, Backend::Smartcore, Backend::Linfa].into_iter().filter(|b| b.families().contains(&family)).map(Backend::name).collect()
}

/// Reference defaults a backend runs differently, by (backend, family, key):
/// what the crate does instead. Set to another value, these keys are refused
/// (see [`check`]); at their defaults the row runs with the crate's behaviour.
pub const NOT_HONOURED: &[(&str, &str, &str, &str)] = &[
    ("smartcore", "knn", "algorithm", "cover tree search (exact, as scikit-learn's brute force; ties may fall differently)"),
    ("smartcore", "random_forest", "bootstrap", "always bootstraps (the default, true, is honoured; false is refused)"),
    ("smartcore", "random_forest", "seed", "its own generator seeded from the entry's seed: other trees than vfmbench's"),
    ("smartcore", "svr", "shrinking", "no shrinking"),
    ("smartcore", "svr", "cache_size", "caches every kernel row it computes, unbounded"),
    ("smartcore", "svr", "max_iter", "stops after 50,000 iterations whether converged or not"),
    ("smartcore", "svr", "working set", "first index by maximal violation, second by second-order gain among all (libsvm: the same rule, over the active set)"),
    ("linfa", "knn", "algorithm", "linfa-nn's k-d tree (exact; ties may fall differently)"),
    ("linfa", "svr", "shrinking", "never shrinks: linfa-svm 0.8.1's shrinking subtracts below zero (a panic with overflow checks) on the paper task"),
    ("linfa", "svr", "cache_size", "builds the whole n × n kernel matrix first (8 n² bytes)"),
    ("linfa", "svr", "max_iter", "its own cap, max(10⁷, 100 · 2n)"),
];

/// Whether `backend` can run `params` as checked; `Err((key, why))` names the
/// hyper-parameter it cannot honour.
pub fn check(backend: Backend, params: &ModelParams) -> Result<(), (String, String)> {
    let family = params.family();
    if !backend.families().contains(&family) {
        return Err((
            "backend".into(),
            format!("{} has no `{family}` implementation here; backends with one: {}", backend.name(), backends_of(family).join(", ")),
        ));
    }
    if backend == Backend::Vfmbench {
        return Ok(());
    }
    if !cfg!(feature = "ecosystem") {
        return Err((
            "backend".into(),
            "this vfmbench was built without the `ecosystem` cargo feature (rebuild with default features for smartcore and linfa)".into(),
        ));
    }
    let refuse =
        |key: &str, why: &str| Err((key.to_string(), format!("{} cannot honour this entry's `{key}`: {why}; use the vfmbench backend for it", backend.name())));
    match (backend, params) {
        (Backend::Smartcore, ModelParams::RandomForest(p)) => {
            if !p.bootstrap {
                return refuse("bootstrap", "its forest always bootstraps");
            }
            if p.max_depth.is_some_and(|d| d > usize::from(u16::MAX)) {
                return refuse("max_depth", "its depth limit is a u16 (at most 65535)");
            }
        }
        (Backend::Smartcore, ModelParams::Svr(p)) if p.max_iter.is_some() => {
            return refuse("max_iter", "its solver stops after a fixed 50,000 iterations");
        }
        (Backend::Linfa, ModelParams::Svr(p)) => {
            use super::svr::Kernel;
            if matches!(p.kernel, Kernel::Sigmoid | Kernel::Poly) {
                return refuse(
                    "kernel",
                    "linfa-svm has rbf (as `Gaussian(1/gamma)`) and linear here; its polynomial kernel has no gamma and there is no sigmoid",
                );
            }
            if p.max_iter.is_some() {
                return refuse("max_iter", "linfa-svm has no iteration limit of its own to set");
            }
        }
        _ => {}
    }
    Ok(())
}

/// Fit `params` with `backend`.
pub fn fit(backend: Backend, params: &ModelParams, x: &Matrix, y: &[f64], seed: u64) -> Result<Box<dyn Regressor>, ModelError> {
    match backend {
        Backend::Vfmbench => params.fit(x, y, seed),
        #[cfg(feature = "ecosystem")]
        _ => super::ecosystem::fit(backend, params, x, y, seed),
        #[cfg(not(feature = "ecosystem"))]
        _ => Err(ModelError::Backend { family: "backend", message: format!("{} needs the `ecosystem` cargo feature", backend.name()) }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_backend_family_exists_and_names_round_trip() {
        for name in BACKENDS {
            let b = Backend::parse(name).unwrap();
            assert_eq!(b.name(), name);
            for f in b.families() {
                assert!(super::super::FAMILIES.contains(f), "{name}: {f}");
            }
        }
        assert_eq!(Backend::parse("sklearn"), None);
        assert_eq!(backends_of("svr"), vec!["vfmbench", "smartcore", "linfa"]);
        assert_eq!(backends_of("adaboost"), vec!["vfmbench"]);
        for (b, f, _, _) in NOT_HONOURED {
            assert!(Backend::parse(b).unwrap().families().contains(f), "{b} {f}");
        }
    }

    #[test]
    fn values_a_backend_cannot_honour_are_refused() {
        use super::super::random_forest::RandomForestParams;
        use super::super::svr::{Kernel, SvrParams};
        let ada = ModelParams::default_for("adaboost").unwrap();
        let (key, why) = check(Backend::Linfa, &ada).unwrap_err();
        assert_eq!(key, "backend");
        assert!(why.contains("linfa has no `adaboost` implementation") && why.contains("backends with one: vfmbench"), "{why}");
        assert!(check(Backend::Vfmbench, &ada).is_ok());
        if cfg!(feature = "ecosystem") {
            let rf = ModelParams::RandomForest(RandomForestParams { bootstrap: false, ..RandomForestParams::default() });
            assert_eq!(check(Backend::Smartcore, &rf).unwrap_err().0, "bootstrap");
            assert!(check(Backend::Smartcore, &ModelParams::default_for("random_forest").unwrap()).is_ok());
            let sig = ModelParams::Svr(SvrParams { kernel: Kernel::Sigmoid, ..SvrParams::default() });
            assert_eq!(check(Backend::Linfa, &sig).unwrap_err().0, "kernel");
            assert!(check(Backend::Smartcore, &sig).is_ok());
            let capped = ModelParams::Svr(SvrParams { max_iter: Some(10), ..SvrParams::default() });
            assert_eq!(check(Backend::Smartcore, &capped).unwrap_err().0, "max_iter");
            assert_eq!(check(Backend::Linfa, &capped).unwrap_err().0, "max_iter");
        } else {
            let (key, why) = check(Backend::Linfa, &ModelParams::default_for("knn").unwrap()).unwrap_err();
            assert_eq!(key, "backend");
            assert!(why.contains("without the `ecosystem` cargo feature"), "{why}");
        }
    }
}
