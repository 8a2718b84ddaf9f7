# Base experiment of the calibration sweeps (docs/calibration.md): the defaults,
# holdout only (the sweeps compare holdout R² with the published tables), and the
# five families as compared by paper_tables/tolerances.yaml.
name: calibration_base
seed: 2023
protocol: {cv_folds: 0}
models:
  - model: adaboost
    name: adaboost_full_depth
    max_depth: null
  - model: mlp
  - model: knn
  - model: random_forest
  - model: xgboost
