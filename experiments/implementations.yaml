# The paper's task (experiments/paper.yaml's world, flights, camera, features,
# split and seed) with every model family under every implementation that has
# one (issue 15 §1): vfmbench's own, smartcore 0.7's and linfa 0.8's. Rows of a
# non-default backend are named {family}_{backend}. The report adds a table per
# target: implementation, R², MAE, fit s, predict s, and the ratio to the
# scikit-learn/xgboost reference measured on the same dataset and split
# (paper_tables/sklearn_implementations.json, made by
# scripts/sklearn_reference.py; see README "Implementations").
# Which reference hyper-parameters each crate cannot honour: README, same section.
name: implementations
seed: 2023
world:
  hall_m: [10.0, 15.0, 5.0]
  layout: paper
  island_faces: y
  rack_width_m: 1.5
  rack_depth_m: 0.5
  rack_height_m: 2.0
  rack_bays: 3
  rack_levels: 2
  marker_side_m: 0.20
  marker_margin_m: 0.05
  boxes: 303
flights:
  count: 200
  samples: 11703
  step_m: 0.05
  yaw_step_deg: 5.0
  altitude_m: [1.0, 3.0]
  clearance_m: 0.3
  max_steps: 5000
  oscillation:
    position_sigma_m: 0.01
    attitude_sigma_deg: 1.0
    yaw_sigma_deg: 0.5
    correlation: 0.8
    tilt_deg: 3.0
camera:
  resolution_px: [320, 240]
  hfov_deg: 82.0
  mount_pitch_deg: 0.0
  observation: projected
  min_side_px: 10.0
  max_incidence_deg: 75.0
  border_px: 3.0
  pixel_noise_px: 1.0
  dropout: 0.0
features:
  encoding: paper
  absent_fill: 0.0
  compass: false
protocol:
  split: random
  test_ratio: 0.25
  standardize: true
  # Holdout only: the table compares implementations on one split (CV would
  # multiply a run that already fits 11 implementations per target by 6).
  cv_folds: 0
targets: [x, y, z, yaw]
models:
  - model: adaboost
  - model: mlp
  - model: knn
  - model: knn
    backend: smartcore
  - model: knn
    backend: linfa
  - model: random_forest
  - model: random_forest
    backend: smartcore
  - model: xgboost
  - model: svr
  - model: svr
    backend: smartcore
  - model: svr
    backend: linfa
outputs:
  dir: results
  predictions: true
