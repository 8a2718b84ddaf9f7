//! The list of model families, and the glue from a YAML `models:` entry to a
//! checked [`ModelParams`] and from there to a fitted [`Regressor`].
//!
//! A `models:` entry is a mapping whose first key is `model:` (the family);
//! `name:` (the row label in results, default: the family name, or
//! `{family}_{backend}` for a non-default backend) and `backend:` (who
//! implements it: `vfmbench` (default), `smartcore`, `linfa`; see
//! [`super::backend`]) may come anywhere; every other key is one of the
//! family's hyper-parameters:
//!
//! ```yaml
//! models:
//!   - model: knn
//!   - model: adaboost
//!     name: adaboost_full_depth
//!     max_depth: null
//! ```
//!
//! The hyper-parameters are handed to the family's own `Raw…` struct straight
//! from the YAML parser (no buffering), so unknown keys are rejected by that
//! struct and every value keeps its line and column.

use std::fmt;

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::backend::{self, Backend, BACKENDS};
use super::{ModelError, Regressor};
use crate::check::ConfigError;
use crate::check::{pos_of, valid_name, Checker, Sp, NAME_RULE};
use crate::matrix::Matrix;

/// One model family: its YAML name, its hyper-parameters and how to fit it.
pub trait Family {
    /// The YAML `model:` value, e.g. `"knn"`.
    const NAME: &'static str;
    /// The row label the paper uses, e.g. `"K-NN"`.
    const LABEL: &'static str;
    /// Hyper-parameters as written in YAML (deny unknown keys, spanned values).
    type Raw: DeserializeOwned + fmt::Debug;
    /// Checked hyper-parameters; `Default` is the reference library's default.
    type Params: fmt::Debug + Clone + PartialEq + Default + Serialize + Send + Sync;
    /// The fitted model.
    type Model: Regressor + 'static;

    /// Check `raw`, naming keys as `{key}.{field}` in errors.
    fn check(raw: &Self::Raw, ck: &Checker, key: &str) -> Result<Self::Params, ConfigError>;

    /// Fewest training rows `fit` accepts, and the hyper-parameter that sets
    /// that number, if one does (checked by `eval::run` before anything is fitted).
    fn min_rows(_params: &Self::Params) -> (usize, Option<&'static str>) {
        (2, None)
    }

    /// Fit on `x`, `y`. `seed` drives every random choice the family makes.
    fn fit(params: &Self::Params, x: &Matrix, y: &[f64], seed: u64) -> Result<Self::Model, ModelError>;
}

macro_rules! families {
    ($( $variant:ident => $module:ident :: $ty:ident ),* $(,)?) => {
        /// Checked hyper-parameters of one model, tagged by family.
        #[derive(Debug, Clone, PartialEq)]
        pub enum ModelParams {
            $( $variant(<super::$module::$ty as Family>::Params), )*
            /// The geometric baseline (`model: pnp`): no training and no
            /// hyper-parameters; `eval` evaluates it from the detections with
            /// `pose` (the marker map and intrinsics stay out of `models`).
            Pnp(PnpParams),
        }

        /// Raw hyper-parameters of one `models:` entry, tagged by family (boxed:
        /// families differ a lot in how many keys they have).
        #[derive(Debug)]
        pub enum RawParams {
            $( $variant(Box<<super::$module::$ty as Family>::Raw>), )*
            Pnp(RawPnp),
        }

        /// Every family's YAML name, in the order the paper's tables list them.
        pub const FAMILIES: &[&str] = &[ $( <super::$module::$ty as Family>::NAME, )* ];

        fn raw_from_map<'de, M: MapAccess<'de>>(family: &str, map: M) -> Result<Option<RawParams>, M::Error> {
            if family == PNP {
                return Ok(Some(RawParams::Pnp(RawPnp::deserialize(de::value::MapAccessDeserializer::new(map))?)));
            }
            $(
                if family == <super::$module::$ty as Family>::NAME {
                    let raw = <<super::$module::$ty as Family>::Raw as Deserialize>::deserialize(
                        de::value::MapAccessDeserializer::new(map),
                    )?;
                    return Ok(Some(RawParams::$variant(Box::new(raw))));
                }
            )*
            Ok(None)
        }

        impl RawParams {
            fn check(&self, ck: &Checker, key: &str) -> Result<ModelParams, ConfigError> {
                match self {
                    $( RawParams::$variant(r) => <super::$module::$ty as Family>::check(r, ck, key).map(ModelParams::$variant), )*
                    RawParams::Pnp(r) => r.check(ck, key).map(ModelParams::Pnp),
                }
            }
        }

        impl ModelParams {
            /// The family's defaults, by YAML name.
            pub fn default_for(family: &str) -> Option<ModelParams> {
                $( if family == <super::$module::$ty as Family>::NAME {
                    return Some(ModelParams::$variant(Default::default()));
                } )*
                (family == PNP).then(|| ModelParams::Pnp(PnpParams::default()))
            }

            /// The YAML `model:` value.
            pub fn family(&self) -> &'static str {
                match self { $( ModelParams::$variant(_) => <super::$module::$ty as Family>::NAME, )* ModelParams::Pnp(_) => PNP }
            }

            /// The paper's row label for this family.
            pub fn label(&self) -> &'static str {
                match self { $( ModelParams::$variant(_) => <super::$module::$ty as Family>::LABEL, )* ModelParams::Pnp(_) => "PnP (marker map)" }
            }

            /// The hyper-parameters as JSON (for run records).
            pub fn params_json(&self) -> serde_json::Value {
                match self {
                    $( ModelParams::$variant(p) => serde_json::to_value(p).unwrap_or(serde_json::Value::Null), )*
                    ModelParams::Pnp(p) => serde_json::to_value(p).unwrap_or(serde_json::Value::Null),
                }
            }

            /// Fewest training rows a fit accepts, and the key that sets it (see [`Family::min_rows`]).
            pub fn min_rows(&self) -> (usize, Option<&'static str>) {
                match self { $( ModelParams::$variant(p) => <super::$module::$ty as Family>::min_rows(p), )* ModelParams::Pnp(_) => (0, None) }
            }

            /// Fit this model on `x`, `y` with `seed`.
            pub fn fit(&self, x: &Matrix, y: &[f64], seed: u64) -> Result<Box<dyn Regressor>, ModelError> {
                match self {
                    $( ModelParams::$variant(p) => {
                        <super::$module::$ty as Family>::fit(p, x, y, seed).map(|m| Box::new(m) as Box<dyn Regressor>)
                    } )*
                    ModelParams::Pnp(_) => Err(ModelError::Backend { family: PNP, message: "a geometric estimator is never fitted; `eval` evaluates it from the detections".into() }),
                }
            }
        }
    };
}

// The one list of families. Order = the row order of the paper's Table 2.
families! {
    AdaBoost => adaboost::AdaBoost,
    Mlp => mlp::Mlp,
    Knn => knn::Knn,
    RandomForest => random_forest::RandomForest,
    XgBoost => xgboost::XgBoost,
    Svr => svr::Svr,
}

/// The families an experiment without `models:` runs: the paper's Table 2
/// rows. `svr` (the paper's SVM, §4, with no published row) is registered but
/// only runs when listed, so omitting `models:` keeps giving the same results.
pub const DEFAULT_FAMILIES: &[&str] = &["adaboost", "mlp", "knn", "random_forest", "xgboost"];

/// The geometric baseline's `model:` name (see [`ModelParams::Pnp`]).
pub const PNP: &str = "pnp";

/// Every `model:` value: the regressor families, then the geometric baseline.
pub fn model_names() -> String {
    FAMILIES.iter().chain(std::iter::once(&PNP)).copied().collect::<Vec<_>>().join(", ")
}

/// `model: pnp` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPnp {
    max_tilt_deg: Option<Sp<f64>>,
}

/// The geometric baseline's settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct PnpParams {
    /// Level-flight prior (`pose::estimate_level`): prefer the solution whose
    /// drone pitch and roll are within this many degrees. Default: none — plain
    /// PnP, as OpenCV's `solvePnP` (IPPE + Levenberg–Marquardt).
    pub max_tilt_deg: Option<f64>,
}

impl RawPnp {
    fn check(&self, ck: &Checker, key: &str) -> Result<PnpParams, ConfigError> {
        let range = crate::check::Interval::new(crate::check::Bound::Excl(0.0), crate::check::Bound::Incl(90.0));
        let max_tilt_deg = self.max_tilt_deg.as_ref().map(|v| ck.f64_value(&format!("{key}.max_tilt_deg"), v, range)).transpose()?;
        Ok(PnpParams { max_tilt_deg })
    }
}

impl ModelParams {
    /// Whether this is the geometric baseline (evaluated, never fitted).
    pub fn is_geometric(&self) -> bool {
        matches!(self, ModelParams::Pnp(_))
    }
}

/// One validated `models:` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelEntry {
    /// Unique within the experiment; the row key in results.
    pub name: String,
    pub params: ModelParams,
    /// Who implements it ([`Backend::Vfmbench`] unless the entry says otherwise).
    pub backend: Backend,
}

impl ModelEntry {
    pub fn defaults(family: &str) -> Option<ModelEntry> {
        Some(ModelEntry { name: family.to_string(), params: ModelParams::default_for(family)?, backend: Backend::Vfmbench })
    }

    /// Fit this entry (its family, by its backend) on `x`, `y` with `seed`.
    pub fn fit(&self, x: &Matrix, y: &[f64], seed: u64) -> Result<Box<dyn Regressor>, ModelError> {
        backend::fit(self.backend, &self.params, x, y, seed)
    }
}

impl Serialize for ModelEntry {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let n = if self.backend == Backend::Vfmbench { 3 } else { 4 };
        let mut st = s.serialize_struct("ModelEntry", n)?;
        st.serialize_field("name", &self.name)?;
        st.serialize_field("model", self.params.family())?;
        // Only a non-default backend is written: records of vfmbench rows stay as they were.
        if self.backend != Backend::Vfmbench {
            st.serialize_field("backend", self.backend.name())?;
        }
        st.serialize_field("params", &self.params.params_json())?;
        st.end()
    }
}

/// A `models:` entry as written.
#[derive(Debug)]
pub struct RawModelEntry {
    pub model: Option<Sp<String>>,
    pub name: Option<Sp<String>>,
    pub backend: Option<Sp<String>>,
    /// `None` when the family is unknown (its keys were skipped) or absent.
    pub params: Option<RawParams>,
}

/// The rest of a `models:` entry as the family's struct sees it: hands back the
/// key that was already read, then delegates — but takes `name:` and
/// `backend:` out of the stream wherever they appear, so the family never sees them.
struct Tap<'n, A> {
    key: Option<String>,
    inner: A,
    name: &'n mut Option<Sp<String>>,
    backend: &'n mut Option<Sp<String>>,
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for Tap<'_, A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        loop {
            let key = match self.key.take() {
                Some(k) => k,
                None => match self.inner.next_key::<String>()? {
                    Some(k) => k,
                    None => return Ok(None),
                },
            };
            match key.as_str() {
                "name" if self.name.is_none() => *self.name = Some(self.inner.next_value()?),
                "backend" if self.backend.is_none() => *self.backend = Some(self.inner.next_value()?),
                "name" | "model" | "backend" => return Err(de::Error::duplicate_field(dup_name(&key))),
                _ => return seed.deserialize(IntoDeserializer::<A::Error>::into_deserializer(key)).map(Some),
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.inner.next_value_seed(seed)
    }
}

/// The `&'static` name of a duplicated entry key (`model`, `name` or `backend`).
fn dup_name(key: &str) -> &'static str {
    match key {
        "model" => "model",
        "name" => "name",
        _ => "backend",
    }
}

impl<'de> Deserialize<'de> for RawModelEntry {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct EntryVisitor;
        impl<'de> Visitor<'de> for EntryVisitor {
            type Value = RawModelEntry;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a mapping with `model:` (one of: {}) and its hyper-parameters", model_names())
            }

            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawModelEntry, A::Error> {
                let mut model: Option<Sp<String>> = None;
                let mut name: Option<Sp<String>> = None;
                let mut backend: Option<Sp<String>> = None;
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "model" if model.is_none() => model = Some(map.next_value()?),
                        "name" if name.is_none() => name = Some(map.next_value()?),
                        "backend" if backend.is_none() => backend = Some(map.next_value()?),
                        "model" | "name" | "backend" => return Err(de::Error::duplicate_field(dup_name(&key))),
                        _ => {
                            let Some(family) = model.as_ref() else {
                                return Err(de::Error::custom(format!("`model:` must be the first key of a models entry (found `{key}` before it)")));
                            };
                            let family = family.value.clone();
                            let rest = Tap { key: Some(key), inner: map, name: &mut name, backend: &mut backend };
                            return match raw_from_map(&family, rest)? {
                                Some(params) => Ok(RawModelEntry { model, name, backend, params: Some(params) }),
                                None => Err(de::Error::custom(format!("unknown model family {family:?}: must be one of: {}", model_names()))),
                            };
                        }
                    }
                }
                // No hyper-parameters: the family's defaults (or an unknown family,
                // reported with the `model:` location by `check_entries`).
                let params = match &model {
                    Some(m) => {
                        let empty = de::value::MapDeserializer::<_, A::Error>::new(std::iter::empty::<((), ())>());
                        raw_from_map(&m.value, empty)?
                    }
                    None => None,
                };
                Ok(RawModelEntry { model, name, backend, params })
            }
        }
        d.deserialize_map(EntryVisitor)
    }
}

/// Check the `models:` list. Absent → every [`DEFAULT_FAMILIES`] family with its defaults.
pub fn check_entries(raw: &Option<Sp<Vec<Sp<RawModelEntry>>>>, ck: &Checker) -> Result<Vec<ModelEntry>, ConfigError> {
    let Some(list) = raw else {
        return Ok(DEFAULT_FAMILIES.iter().filter_map(|f| ModelEntry::defaults(f)).collect());
    };
    if list.value.is_empty() {
        return Err(ck.invalid("models", pos_of(list), "[]", format!("must list at least one model (families: {})", model_names())));
    }
    let mut out: Vec<ModelEntry> = Vec::with_capacity(list.value.len());
    for (i, entry) in list.value.iter().enumerate() {
        let key = format!("models[{i}]");
        let e = &entry.value;
        let Some(model) = &e.model else {
            return Err(ck.invalid(
                &format!("{key}.model"),
                pos_of(entry),
                "(missing)",
                format!("every models entry needs `model:`, one of: {}", model_names()),
            ));
        };
        let Some(params) = &e.params else {
            return Err(ck.invalid(&format!("{key}.model"), pos_of(model), format!("{:?}", model.value), format!("must be one of: {}", model_names())));
        };
        let params = params.check(ck, &key)?;
        let backend = match &e.backend {
            None => Backend::Vfmbench,
            Some(b) => {
                let Some(parsed) = Backend::parse(&b.value) else {
                    return Err(ck.invalid(&format!("{key}.backend"), pos_of(b), format!("{:?}", b.value), format!("must be one of: {}", BACKENDS.join(", "))));
                };
                if let Err((_, why)) = backend::check(parsed, &params) {
                    return Err(ck.invalid(&format!("{key}.backend"), pos_of(b), format!("{:?}", b.value), why));
                }
                parsed
            }
        };
        let name = match &e.name {
            None if backend != Backend::Vfmbench => format!("{}_{}", params.family(), backend.name()),
            None => params.family().to_string(),
            Some(n) => {
                if !valid_name(&n.value) {
                    return Err(ck.invalid(&format!("{key}.name"), pos_of(n), format!("{:?}", n.value), NAME_RULE));
                }
                n.value.clone()
            }
        };
        if let Some(j) = out.iter().position(|m| m.name == name) {
            let p = e.name.as_ref().map_or_else(|| pos_of(model), pos_of);
            return Err(ck.invalid(
                &format!("{key}.name"),
                p,
                format!("{name:?}"),
                format!("must be unique: models[{j}] already has this name; give one of them a distinct `name:`"),
            ));
        }
        out.push(ModelEntry { name, params, backend });
    }
    Ok(out)
}
