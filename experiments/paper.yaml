# The paper's full protocol (Ekici et al., Drones 2023, §2–§3): 11,703 frames from
# 200 random flights in the 10 x 15 x 5 m warehouse, 75/25 split, standardisation
# fitted on the training rows, 5-fold CV on the training part, all four targets.
# Every key below is at its default; see README "Experiment files" for each key's
# source. Delete a key to get the default.
name: paper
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
  cv_folds: 5
targets: [x, y, z, yaw]
models:
  # The five families with the reference libraries' defaults (the paper, §3.2:
  # "default sub-parameters were used"), plus the variants that may be what the
  # paper actually ran (paper_tables/errata.md): full-depth AdaBoost base trees,
  # the 10-tree forest of scikit-learn < 0.22, and xgboost's defaults before 1.0.
  - model: adaboost
  - model: adaboost
    name: adaboost_full_depth
    max_depth: null
  - model: mlp
  - model: knn
  - model: random_forest
  - model: random_forest
    name: random_forest_10
    n_estimators: 10
  - model: xgboost
  - model: xgboost
    name: xgboost_pre1
    max_depth: 3
    learning_rate: 0.1
  # Beyond the paper: the geometric baseline, no training — PnP on the detected
  # corners with the marker map (as OpenCV's solvePnP), and the same with a
  # level-flight prior (pitch and roll within 10°, what the drone's IMU knows).
  - model: pnp
  - model: pnp
    name: pnp_level
    max_tilt_deg: 10
outputs:
  dir: results
  predictions: true
