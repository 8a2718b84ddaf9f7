#!/usr/bin/env python3
"""scikit-learn / xgboost reference run of the Ekici et al. (2023) protocol.

Reads a dataset CSV written by ``vfmbench simulate``, fits the paper's model
families with the libraries the paper used (scikit-learn, xgboost) and writes
the metrics as JSON, so that vfmbench's own implementations can be compared
with the originals. Run by hand; CI does not run it (it needs Python,
scikit-learn and xgboost, and takes minutes on a full dataset).

Usage
-----
::

    # Same split as a vfmbench run (read from its predictions.csv):
    python3 scripts/sklearn_reference.py DATASET.csv \\
        --test-rows results/NAME/predictions.csv --seeds 5 --out reference.json

    # Own seeded split (n_test = floor(0.25 n), as vfmbench), one seed, no CV:
    python3 scripts/sklearn_reference.py data/paper.csv --seeds 1 --cv 0 \\
        --out target/paper_reference.json

    # A subset of models / targets, with 5-fold CV on the training rows:
    python3 scripts/sklearn_reference.py DATASET.csv --models knn,rf --targets x,yaw --cv 5

Options: ``--models`` (comma list, default all: adaboost, adaboost_full_depth,
mlp, knn, rf, xgboost, svr, xgboost_pre1), ``--targets`` (x,y,z,yaw), ``--seeds N``,
``--model-seed S`` (first seed, default 0), ``--cv K`` (0 = none),
``--cv-seed``, ``--test-rows FILE``, ``--split-seed`` / ``--test-ratio`` (own
split only), ``--single-predictions M`` (default 200), ``--save-predictions``
(models whose test-row predictions go into the JSON; default ``knn``),
``--threads N`` (n_jobs for xgboost, rf and knn; default: library defaults),
``--paper-tables DIR`` (print the published values next to ours; default
``paper_tables/`` next to this script, if present), ``--out FILE``,
``--merge FILE`` (add this run's models to an existing reference JSON made on
the same dataset and test rows, keeping everything else; see Output).

Input
-----
The dataset header is ``flight,step,x_m,y_m,z_m,yaw_deg`` followed by the
feature columns: every column after ``yaw_deg`` is a feature; ``flight`` and
``step`` are metadata and never features. Every number must parse to the same
double that vfmbench (Rust, shortest round-trip printing) wrote and reads back:
pandas >= 3 parses correctly rounded by default (and deprecates
``float_precision``; checked on the paper dataset: identical to Python's
``float()`` for all 1.3 M values), older pandas gets
``float_precision="round_trip"``.

``--test-rows`` takes a vfmbench ``predictions.csv``: its first column ``row``
lists the dataset indices of the test rows (in vfmbench's split order). The
training rows are all other rows, in increasing index order; vfmbench keeps
its training rows in permutation order instead, which only matters where an
algorithm depends on row order (exact k-NN distance ties, which this script
counts as ``duplicate_feature_rows_train``). If the file has ``{t}_true``
columns they are checked against the dataset (``test_rows_check``).
Without ``--test-rows`` the script makes its own split:
``numpy.random.RandomState(split_seed).permutation(n)``, the first
``n_test = floor(test_ratio * n)`` entries are the test rows. That is the size
rule of vfmbench and of the paper's printed 8,778 / 2,925 split of 11,703
frames; scikit-learn's ``train_test_split(test_size=0.25)`` computes
``n_test = ceil(test_size * n)`` (``_validate_shuffle_split`` in scikit-learn
1.9.1) and gives 8,777 / 2,926 (``train_size=0.75`` gives the same, as
``n_train = floor(train_size * n)``), so it is deliberately not used.

Protocol
--------
* ``StandardScaler`` fitted on the training rows only, applied to training and
  test rows; targets are raw (metres, degrees).
* Families, default hyper-parameters (the paper, §3.3: "default
  sub-parameters were used"): ``AdaBoostRegressor()`` (50 trees of depth 3,
  linear loss), ``MLPRegressor()`` (one hidden layer of 100 ReLU units, Adam,
  ``max_iter=200``), ``KNeighborsRegressor()`` (k=5, uniform, Euclidean),
  ``RandomForestRegressor()`` (100 trees, all features), ``xgboost.XGBRegressor()``,
  ``SVR()`` (RBF, C=1, epsilon=0.1, gamma="scale", tol=1e-3, shrinking; the
  paper's fifth method, §4, with no published row).
* Variants: ``adaboost_full_depth`` =
  ``AdaBoostRegressor(estimator=DecisionTreeRegressor(max_depth=None))``;
  ``xgboost_pre1`` = ``XGBRegressor(max_depth=3, learning_rate=0.1)``.
* Randomised families (adaboost, adaboost_full_depth, mlp, rf) are fitted once
  per seed ``model_seed .. model_seed+N-1`` (``random_state``) and summarised
  as mean and population standard deviation (ddof=0) over the seeds.
  knn and svr are deterministic; xgboost with its defaults (``subsample=1``, no column
  sampling, CPU ``hist``) is deterministic too, so both are fitted once.
* ``--cv K``: ``KFold(K, shuffle=True, random_state=cv_seed)`` over the
  training rows, a new scaler fitted on each fold's training part; the same
  folds for every model and seed. Reported: per-fold R² and MAE, their mean
  and population std.
* Metrics on the test rows: R², MAE, RMSE; for yaw also the circular MAE
  (differences wrapped to [-180°, 180°)); ``fit_s`` (wall time of ``fit`` on
  the scaled training rows), ``predict_s`` (one batch ``predict`` of all test
  rows), ``predict_one_s`` (median wall time of single-row ``predict`` calls
  over ``--single-predictions`` test rows); MLP ``n_iter_`` and whether it
  stopped before ``max_iter``; AdaBoost's number of fitted estimators; the
  effective xgboost booster settings (``base_score``, updater, depth, eta).

XGBoost defaults (checked, with sources)
----------------------------------------
* Before 1.0 the scikit-learn wrapper had its own defaults: the constructor was
  ``XGBModel.__init__(self, max_depth=3, learning_rate=0.1, n_estimators=100,
  silent=True, objective="reg:linear", ...)`` (visible in the diff of
  dmlc/xgboost PR #4148, Feb 2019). PR #5130, "[Breaking] Remove Scikit-Learn
  default parameters" (Dec 2019), replaced them by ``None`` so that the native
  defaults apply; it shipped in v1.0.0 (2020-02-19), whose release notes
  (NEWS.md, now doc/changes/old.md) list it under "Improve Scikit-Learn
  interface (... #5130 ...)" and "[Breaking] De-duplicate parameters and
  docstrings in the constructors of Scikit-Learn models (#5130)". The native
  defaults are ``max_depth=6``, ``eta=0.3``; xgboost 3.2.0's ``save_config()``
  of a default ``XGBRegressor`` confirms ``max_depth 6``, ``eta 0.3``, 100
  trees. Hence ``xgboost_pre1`` = ``max_depth=3, learning_rate=0.1`` (100
  trees either way). It restores only those two: other pre-1.0/pre-2.0
  behaviour is not restored (see next points).
* ``base_score``: since 2.0.0 it is estimated from the training labels unless
  set (release notes 2.0.0, "Automatically estimated intercept"; tutorial
  "Intercept": "Since 2.0.0, XGBoost supports estimating the model intercept
  (named base_score) automatically based on targets upon training"). With
  ``reg:squarederror`` the estimate is the mean of the training targets (one
  Newton step from 0); on xgboost 3.2.0 ``learner_model_param.base_score``
  equals the float32 label mean, which this script records per fit. Before
  2.0 the default was the constant 0.5.
* ``tree_method``: ``hist`` is the default since 2.0.0 (release notes 2.0.0,
  "hist is now the default tree method"); before, ``auto`` chose ``exact`` or
  ``approx``.

Output
------
JSON (``--out``): ``versions`` (python, numpy, pandas, scikit-learn, xgboost),
``machine`` (CPU count, usable CPUs, platform, thread settings), ``dataset``
(path, sha256 of the file bytes — equal to vfmbench's dataset sha256, which is
the SHA-256 of the CSV it writes — rows, features), ``split`` (source,
``n_train``, ``n_test``, ``test_rows`` in the order given), ``protocol``,
``models`` (constructor and full ``get_params()``), ``results[target][model]``
with ``summary`` (mean/std over runs) and ``runs`` (one per seed), and
``predictions[target][model]`` for ``--save-predictions`` models (first run,
in ``test_rows`` order). A readable table is printed as well.

``--merge FILE``: FILE must hold the same ``dataset.sha256`` and
``split.test_rows``; this run's ``results``, ``predictions``, ``models`` and
``warnings`` entries are added to FILE's (a model already in FILE is replaced),
``generator.merged`` lists this run (argv, start, wall time, versions), and the
result is written to ``--out`` (which may be FILE itself). The models run before
stay as they were: nothing of theirs is recomputed.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import math
import os
import platform
import statistics
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import sklearn
import xgboost
from sklearn.ensemble import AdaBoostRegressor, RandomForestRegressor
from sklearn.exceptions import ConvergenceWarning
from sklearn.metrics import mean_absolute_error, mean_squared_error, r2_score
from sklearn.model_selection import KFold
from sklearn.neighbors import KNeighborsRegressor
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVR
from sklearn.tree import DecisionTreeRegressor

SCRIPT_VERSION = 1

META = ["flight", "step"]
TARGET_COLUMNS = {"x": "x_m", "y": "y_m", "z": "z_m", "yaw": "yaw_deg"}
TARGET_UNITS = {"x": "m", "y": "m", "z": "m", "yaw": "deg"}
PAPER_FILES = {"x": "table2_x.csv", "y": "table3_y.csv", "z": "table4_z.csv", "yaw": "table5_yaw.csv"}


# --------------------------------------------------------------------------- models

class Family:
    """One model entry: how to build it and whether its result depends on a seed."""

    def __init__(self, name, paper_name, randomised, constructor, build, threads_param=None):
        self.name = name
        self.paper_name = paper_name  # the row of Tables 2-5 it corresponds to
        self.randomised = randomised
        self.constructor = constructor  # how it is built, as text
        self._build = build
        self.threads_param = threads_param

    def build(self, seed, threads):
        kw = {}
        if self.randomised:
            kw["random_state"] = seed
        if threads is not None and self.threads_param:
            kw[self.threads_param] = threads
        return self._build(**kw)


FAMILIES = {
    f.name: f
    for f in [
        Family("adaboost", "AdaBoost", True, "AdaBoostRegressor()", lambda **kw: AdaBoostRegressor(**kw)),
        Family(
            "adaboost_full_depth",
            "AdaBoost",
            True,
            "AdaBoostRegressor(estimator=DecisionTreeRegressor(max_depth=None))",
            lambda **kw: AdaBoostRegressor(estimator=DecisionTreeRegressor(max_depth=None), **kw),
        ),
        Family("mlp", "MLP", True, "MLPRegressor()", lambda **kw: MLPRegressor(**kw)),
        Family("knn", "K-NN", False, "KNeighborsRegressor()", lambda **kw: KNeighborsRegressor(**kw), "n_jobs"),
        Family("rf", "RF", True, "RandomForestRegressor()", lambda **kw: RandomForestRegressor(**kw), "n_jobs"),
        Family("xgboost", "XGBoost", False, "xgboost.XGBRegressor()", lambda **kw: xgboost.XGBRegressor(**kw), "n_jobs"),
        Family("svr", "SVM", False, "SVR()", lambda **kw: SVR(**kw)),
        Family(
            "xgboost_pre1",
            "XGBoost",
            False,
            "xgboost.XGBRegressor(max_depth=3, learning_rate=0.1)",
            lambda **kw: xgboost.XGBRegressor(max_depth=3, learning_rate=0.1, **kw),
            "n_jobs",
        ),
    ]
}


def jsonable(v):
    """A JSON-friendly rendering of a hyper-parameter value."""
    if v is None or isinstance(v, (bool, int, str)):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else str(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return jsonable(float(v))
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    return repr(v)


def model_info(model, name):
    """What a fitted model reveals about how it was actually trained."""
    info = {}
    if isinstance(model, MLPRegressor):
        info["n_iter"] = int(model.n_iter_)
        info["max_iter"] = int(model.max_iter)
        info["converged"] = bool(model.n_iter_ < model.max_iter)
        info["final_loss"] = float(model.loss_)
    elif isinstance(model, AdaBoostRegressor):
        info["n_estimators_fitted"] = len(model.estimators_)
        info["tree_depths"] = sorted({int(e.get_depth()) for e in model.estimators_})
    elif isinstance(model, RandomForestRegressor):
        depths = [int(e.get_depth()) for e in model.estimators_]
        info["tree_depth_mean"] = float(np.mean(depths))
        info["tree_depth_max"] = int(max(depths))
    elif isinstance(model, SVR):
        info["n_support"] = int(len(model.support_))
        info["n_iter"] = int(np.asarray(model.n_iter_).ravel()[0])
        info["gamma"] = float(model._gamma)
        info["intercept"] = float(model.intercept_[0])
    elif isinstance(model, xgboost.XGBRegressor):
        cfg = json.loads(model.get_booster().save_config())
        learner = cfg["learner"]
        gb = learner["gradient_booster"]
        tp = gb.get("tree_train_param", {})
        base = learner["learner_model_param"]["base_score"]
        info["base_score"] = float(base.strip("[]").split(",")[0])
        info["updater"] = gb.get("gbtree_train_param", {}).get("updater")
        info["tree_method"] = gb.get("gbtree_train_param", {}).get("tree_method")
        info["max_depth"] = int(tp["max_depth"]) if "max_depth" in tp else None
        info["eta"] = float(tp["eta"]) if "eta" in tp else None
        info["max_bin"] = int(tp["max_bin"]) if "max_bin" in tp else None
        info["num_trees"] = int(gb.get("gbtree_model_param", {}).get("num_trees", -1))
    return info


# --------------------------------------------------------------------------- data

def _csv_kwargs():
    """Exact float parsing: pandas >= 3 does it by default, older needs round_trip."""
    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def load_dataset(path: Path):
    raw = path.read_bytes()
    sha = hashlib.sha256(raw).hexdigest()
    df = pd.read_csv(path, **_csv_kwargs())
    head = list(df.columns[:6])
    want = META + list(TARGET_COLUMNS.values())
    if head != want:
        sys.exit(f"{path}: the header must start with {','.join(want)} (found {','.join(head)})")
    features = list(df.columns[6:])
    if not features:
        sys.exit(f"{path}: no feature columns after yaw_deg")
    X = df[features].to_numpy(dtype=np.float64)
    if not np.isfinite(X).all():
        sys.exit(f"{path}: non-finite feature values")
    Y = {t: df[c].to_numpy(dtype=np.float64) for t, c in TARGET_COLUMNS.items()}
    return df, X, Y, features, sha


def read_test_rows(path: Path, n: int, Y):
    pf = pd.read_csv(path, **_csv_kwargs())
    if pf.columns[0] != "row":
        sys.exit(f"{path}: the first column must be `row` (a vfmbench predictions.csv); found {pf.columns[0]!r}")
    rows = pf["row"].to_numpy()
    if rows.dtype.kind not in "iu":
        sys.exit(f"{path}: `row` must hold integers")
    rows = rows.astype(np.int64)
    if len(rows) == 0 or rows.min() < 0 or rows.max() >= n:
        sys.exit(f"{path}: `row` values must lie in 0..{n - 1}")
    if len(np.unique(rows)) != len(rows):
        sys.exit(f"{path}: `row` has duplicates")
    checked = {}
    for t in TARGET_COLUMNS:
        col = f"{t}_true"
        if col in pf.columns:
            same = bool(np.array_equal(pf[col].to_numpy(dtype=np.float64), Y[t][rows]))
            checked[t] = "identical" if same else "DIFFERENT"
            if not same:
                sys.exit(f"{path}: column {col} does not equal the dataset's {TARGET_COLUMNS[t]} at those rows; wrong dataset?")
    return rows, checked


# --------------------------------------------------------------------------- metrics

def wrap180(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def metrics(target, y_true, y_pred):
    m = {
        "r2": float(r2_score(y_true, y_pred)),
        "mae": float(mean_absolute_error(y_true, y_pred)),
        "rmse": float(math.sqrt(mean_squared_error(y_true, y_pred))),
    }
    if target == "yaw":
        w = wrap180(np.asarray(y_pred) - np.asarray(y_true))
        m["circular_mae"] = float(np.mean(np.abs(w)))
        m["circular_rmse"] = float(math.sqrt(np.mean(w * w)))
    return m


def mean_std(values):
    vals = [v for v in values if v is not None]
    if not vals:
        return None, None
    return float(statistics.fmean(vals)), float(statistics.pstdev(vals)) if len(vals) > 1 else 0.0


# --------------------------------------------------------------------------- runs

class WarningLog:
    def __init__(self):
        self.counts = Counter()

    def add(self, caught, where):
        for w in caught:
            msg = str(w.message).split("\n")[0][:160]
            self.counts[(where, w.category.__name__, msg)] += 1

    def as_list(self):
        return [{"where": k[0], "category": k[1], "message": k[2], "count": c} for k, c in sorted(self.counts.items())]


def fit_predict(fam, seed, threads, Xtr, ytr, Xte, wlog, where):
    model = fam.build(seed, threads)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        t0 = time.perf_counter()
        model.fit(Xtr, ytr)
        fit_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        pred = np.asarray(model.predict(Xte), dtype=np.float64)
        predict_s = time.perf_counter() - t0
    wlog.add(caught, where)
    return model, pred, fit_s, predict_s


def single_row_time(model, Xte, m):
    if m <= 0:
        return None
    times = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(m):
            row = Xte[i % len(Xte)][None, :]
            t0 = time.perf_counter()
            model.predict(row)
            times.append(time.perf_counter() - t0)
    return float(statistics.median(times))


def run_cv(fam, seed, threads, X, y, train_rows, folds, wlog, where):
    out = []
    for k, (tr_pos, te_pos) in enumerate(folds):
        tr, te = train_rows[tr_pos], train_rows[te_pos]
        sc = StandardScaler().fit(X[tr])
        _, pred, fit_s, _ = fit_predict(fam, seed, threads, sc.transform(X[tr]), y[tr], sc.transform(X[te]), wlog, f"{where} cv{k}")
        out.append({"fold": k, "n_train": len(tr), "n_test": len(te), "r2": float(r2_score(y[te], pred)), "mae": float(mean_absolute_error(y[te], pred)), "fit_s": fit_s})
    r2m, r2s = mean_std([f["r2"] for f in out])
    maem, maes = mean_std([f["mae"] for f in out])
    return {"folds": out, "r2_mean": r2m, "r2_std": r2s, "mae_mean": maem, "mae_std": maes}


SUMMARY_KEYS = ["r2", "mae", "rmse", "circular_mae", "circular_rmse", "fit_s", "predict_s", "predict_one_s", "cv_r2_mean", "cv_mae_mean", "n_iter"]


def summarise(runs):
    s = {"n_runs": len(runs)}
    for key in SUMMARY_KEYS:
        vals = []
        for r in runs:
            if key in r:
                vals.append(r[key])
            elif key.startswith("cv_") and r.get("cv"):
                vals.append(r["cv"][key[3:]])
            elif key == "n_iter" and "n_iter" in r.get("model_info", {}):
                vals.append(r["model_info"]["n_iter"])
        vals = [v for v in vals if v is not None]
        if vals:
            m, sd = mean_std(vals)
            s[key] = {"mean": m, "std": sd}
    return s


# --------------------------------------------------------------------------- paper

def load_paper(dirpath):
    if dirpath is None or not Path(dirpath).is_dir():
        return None
    paper = {}
    for t, f in PAPER_FILES.items():
        p = Path(dirpath) / f
        if p.is_file():
            df = pd.read_csv(p)
            paper[t] = {r["model"]: r for r in df.to_dict("records")}
    return paper or None


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def print_table(results, targets, models, paper, out=sys.stdout):
    for t in targets:
        unit = TARGET_UNITS[t]
        hdr = f"{'model':<20} {'runs':>4} {'R2':>7} {'±':>6} {'MAE':>8} {'RMSE':>8}"
        if t == "yaw":
            hdr += f" {'circMAE':>8}"
        hdr += f" {'fit s':>8} {'pred s':>7} {'pred1 ms':>8} {'n_iter':>6}"
        if paper and t in paper:
            hdr += f" | {'paper R2':>8} {'MAE':>7} {'train s':>7} {'test s':>6}"
        print(f"\n== target {t} ({unit})", file=out)
        print(hdr, file=out)
        for name in models:
            s = results[t][name]["summary"]
            g = lambda k: s.get(k, {}).get("mean")
            line = f"{name:<20} {s['n_runs']:>4} {fmt(g('r2'), '7.4f')} {fmt(s['r2']['std'], '6.4f')} {fmt(g('mae'), '8.4f')} {fmt(g('rmse'), '8.4f')}"
            if t == "yaw":
                line += f" {fmt(g('circular_mae'), '8.3f')}"
            p1 = g("predict_one_s")
            line += f" {fmt(g('fit_s'), '8.3f')} {fmt(g('predict_s'), '7.3f')} {fmt(None if p1 is None else p1 * 1e3, '8.3f')} {fmt(g('n_iter'), '6.0f')}"
            if paper and t in paper:
                row = paper[t].get(FAMILIES[name].paper_name)
                if row:
                    line += f" | {float(row['r2']):>8.3f} {float(row['mae']):>7.3f} {float(row['train_s']):>7.3f} {float(row['test_s']):>6.3f}"
            print(line, file=out)
            cv = g("cv_r2_mean")
            if cv is not None:
                print(f"{'':<20} CV R2 {cv:.4f}, CV MAE {g('cv_mae_mean'):.4f}", file=out)


# --------------------------------------------------------------------------- merge

def merge_into(base, new, path):
    """`new`'s models added to `base` (same dataset and test rows, checked)."""
    if base.get("dataset", {}).get("sha256") != new["dataset"]["sha256"]:
        sys.exit(f"{path}: made on another dataset (sha256 {base.get('dataset', {}).get('sha256')} vs {new['dataset']['sha256']})")
    if base.get("split", {}).get("test_rows") != new["split"]["test_rows"]:
        sys.exit(f"{path}: made with other test rows; --merge needs the same split")
    for t, models in new["results"].items():
        base.setdefault("results", {}).setdefault(t, {}).update(models)
    for t, preds in new["predictions"].items():
        base.setdefault("predictions", {}).setdefault(t, {}).update(preds)
    base.setdefault("models", {}).update(new["models"])
    base["warnings"] = base.get("warnings", []) + new["warnings"]
    base["generator"].setdefault("merged", []).append({"argv": new["generator"]["argv"], "started_utc": new["generator"]["started_utc"], "wall_s": new["generator"]["wall_s"], "versions": new["versions"], "models": list(new["models"])})
    return base


# --------------------------------------------------------------------------- main

def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset", type=Path, help="dataset CSV written by `vfmbench simulate`")
    ap.add_argument("--test-rows", type=Path, help="vfmbench predictions.csv whose `row` column lists the test rows")
    ap.add_argument("--test-ratio", type=float, default=0.25, help="own split only: n_test = floor(ratio * n) (default 0.25)")
    ap.add_argument("--split-seed", type=int, default=0, help="own split only: numpy RandomState seed (default 0)")
    ap.add_argument("--models", default=",".join(FAMILIES), help=f"comma list from {','.join(FAMILIES)} (default all)")
    ap.add_argument("--targets", default="x,y,z,yaw", help="comma list from x,y,z,yaw (default all)")
    ap.add_argument("--seeds", type=int, default=1, help="runs of each randomised family (default 1)")
    ap.add_argument("--model-seed", type=int, default=0, help="first random_state (default 0)")
    ap.add_argument("--cv", type=int, default=0, help="K of KFold(K, shuffle=True) on the training rows; 0 = none (default)")
    ap.add_argument("--cv-seed", type=int, default=0, help="KFold random_state (default 0)")
    ap.add_argument("--single-predictions", type=int, default=200, help="single-row predict calls timed (default 200)")
    ap.add_argument("--save-predictions", default="knn", help="comma list of models whose test predictions go into the JSON ('' = none; default knn)")
    ap.add_argument("--threads", type=int, help="n_jobs for xgboost, rf, knn (default: each library's default)")
    ap.add_argument("--paper-tables", type=Path, default=Path(__file__).resolve().parent.parent / "paper_tables", help="folder with table2_x.csv ... (printed next to the results)")
    ap.add_argument("--merge", type=Path, help="existing reference JSON (same dataset and test rows) to add this run's models to")
    ap.add_argument("--out", type=Path, default=Path("sklearn_reference.json"), help="JSON output (default sklearn_reference.json)")
    a = ap.parse_args(argv)
    a.models = [m for m in a.models.split(",") if m]
    a.targets = [t for t in a.targets.split(",") if t]
    a.save_predictions = [m for m in a.save_predictions.split(",") if m]
    bad = [m for m in a.models + a.save_predictions if m not in FAMILIES]
    if bad:
        ap.error(f"unknown model(s) {bad}; known: {list(FAMILIES)}")
    bad = [t for t in a.targets if t not in TARGET_COLUMNS]
    if bad:
        ap.error(f"unknown target(s) {bad}; known: {list(TARGET_COLUMNS)}")
    if a.seeds < 1:
        ap.error("--seeds must be at least 1")
    if a.cv == 1 or a.cv < 0:
        ap.error("--cv must be 0 or at least 2")
    if not 0.0 < a.test_ratio < 1.0:
        ap.error("--test-ratio must lie in (0, 1)")
    return a


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    started = _dt.datetime.now(_dt.timezone.utc)
    df, X, Y, features, sha = load_dataset(args.dataset)
    n = len(df)

    if args.test_rows:
        test_rows, checked = read_test_rows(args.test_rows, n, Y)
        mask = np.ones(n, dtype=bool)
        mask[test_rows] = False
        train_rows = np.flatnonzero(mask)
        split = {"source": "test-rows", "file": str(args.test_rows), "test_rows_check": checked, "train_order": "increasing dataset index"}
    else:
        n_test = int(math.floor(args.test_ratio * n + 1e-9))
        perm = np.random.RandomState(args.split_seed).permutation(n)
        test_rows, train_rows = perm[:n_test], perm[n_test:]
        split = {"source": "seeded shuffle", "rule": "numpy.random.RandomState(split_seed).permutation(n); first floor(test_ratio*n) are test rows", "split_seed": args.split_seed, "test_ratio": args.test_ratio, "train_order": "permutation order"}
    if len(train_rows) < 2 or len(test_rows) < 1:
        sys.exit("the split leaves too few rows")
    split.update({"n_train": int(len(train_rows)), "n_test": int(len(test_rows)), "test_rows": [int(r) for r in test_rows]})

    Xtr_raw, Xte_raw = X[train_rows], X[test_rows]
    dup = int(len(train_rows) - len(np.unique(Xtr_raw, axis=0)))
    scaler = StandardScaler().fit(Xtr_raw)
    Xtr, Xte = scaler.transform(Xtr_raw), scaler.transform(Xte_raw)
    folds = list(KFold(args.cv, shuffle=True, random_state=args.cv_seed).split(train_rows)) if args.cv else None

    seeds = list(range(args.model_seed, args.model_seed + args.seeds))
    wlog = WarningLog()
    results = {t: {} for t in args.targets}
    predictions = {t: {} for t in args.targets}
    total = sum(len(seeds) if FAMILIES[m].randomised else 1 for m in args.models) * len(args.targets)
    done = 0
    t_all = time.perf_counter()
    for t in args.targets:
        ytr, yte = Y[t][train_rows], Y[t][test_rows]
        for name in args.models:
            fam = FAMILIES[name]
            runs = []
            for seed in seeds if fam.randomised else [None]:
                where = f"{t}/{name}" + ("" if seed is None else f"/seed{seed}")
                model, pred, fit_s, predict_s = fit_predict(fam, seed, args.threads, Xtr, ytr, Xte, wlog, where)
                run = {"seed": seed, **metrics(t, yte, pred), "fit_s": fit_s, "predict_s": predict_s, "predict_one_s": single_row_time(model, Xte, args.single_predictions), "model_info": model_info(model, name)}
                if folds is not None:
                    run["cv"] = run_cv(fam, seed, args.threads, X, Y[t], train_rows, folds, wlog, where)
                runs.append(run)
                if name in args.save_predictions and name not in predictions[t]:
                    predictions[t][name] = [float(v) for v in pred]
                done += 1
                print(f"[{done}/{total}] {where}: R2 {run['r2']:.4f} MAE {run['mae']:.4f} fit {fit_s:.2f}s", file=sys.stderr, flush=True)
            results[t][name] = {"summary": summarise(runs), "runs": runs}

    doc = {
        "generator": {"script": "scripts/sklearn_reference.py", "version": SCRIPT_VERSION, "argv": sys.argv[1:] if argv is None else list(argv), "started_utc": started.isoformat(timespec="seconds"), "wall_s": time.perf_counter() - t_all},
        "versions": {"python": platform.python_version(), "numpy": np.__version__, "pandas": pd.__version__, "scikit-learn": sklearn.__version__, "xgboost": xgboost.__version__},
        "machine": {"cpu_count": os.cpu_count(), "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None, "platform": platform.platform(), "processor": platform.processor() or platform.machine(), "threads_option": args.threads, "env": {k: os.environ.get(k) for k in ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"]}},
        "dataset": {"path": str(args.dataset), "sha256": sha, "rows": n, "features": len(features), "first_features": features[:4], "duplicate_feature_rows_train": dup},
        "split": split,
        "protocol": {"scaler": "StandardScaler fitted on the training rows only", "targets_scaled": False, "cv_folds": args.cv, "cv": "KFold(K, shuffle=True, random_state=cv_seed) over training rows; scaler refit per fold" if args.cv else None, "cv_seed": args.cv_seed if args.cv else None, "model_seeds": seeds, "std": "population (ddof=0) over runs / folds", "single_predictions": args.single_predictions, "yaw_circular": "differences wrapped to [-180, 180) degrees"},
        "models": {name: {"constructor": FAMILIES[name].constructor, "family": FAMILIES[name].paper_name, "randomised": FAMILIES[name].randomised, "params": {k: jsonable(v) for k, v in FAMILIES[name].build(seeds[0], args.threads).get_params().items()}} for name in args.models},
        "targets": {t: {"column": TARGET_COLUMNS[t], "unit": TARGET_UNITS[t]} for t in args.targets},
        "results": results,
        "predictions": {t: p for t, p in predictions.items() if p},
        "warnings": wlog.as_list(),
    }
    if args.merge:
        doc = merge_into(json.loads(args.merge.read_text()), doc, args.merge)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(args.out)

    print(f"{args.dataset}: {n} rows, {len(features)} features, sha256 {sha[:12]}; {len(train_rows)} train / {len(test_rows)} test ({split['source']}); seeds {seeds}; cv {args.cv or 'none'}")
    print(f"python {doc['versions']['python']}, scikit-learn {sklearn.__version__}, xgboost {xgboost.__version__}, numpy {np.__version__}; {os.cpu_count()} CPUs")
    print_table(results, args.targets, args.models, load_paper(args.paper_tables))
    if wlog.counts:
        print("\nwarnings:")
        for w in wlog.as_list()[:12]:
            print(f"  {w['where']}: {w['category']} x{w['count']}: {w['message']}")
        if len(wlog.counts) > 12:
            print(f"  ... {len(wlog.counts) - 12} more in the JSON")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
