# The paper's full chain: every camera frame rendered and run through the ArUco
# detector (camera.observation: rendered), the features taken from the
# detections. Otherwise identical to experiments/paper.yaml, so
#   vfmbench report results/paper_rendered --baseline results/paper
# sets projected and rendered R² side by side.
# The paper's full protocol (Ekici et al., Drones 2023, §2–§3): 11,703 frames from
# 200 random flights in the 10 x 15 x 5 m warehouse, 75/25 split, standardisation
# fitted on the training rows, 5-fold CV on the training part, all four targets.
# Every other key is at its default; see README "Experiment files" for each key's
# source.
name: paper_rendered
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
  observation: rendered
  border_px: 3.0
  blur_sigma_px: 0.0
  sensor_noise_grey: 0.0
  corner_refinement: none
features:
  encoding: paper
  absent_fill: 0.0
  compass: false
protocol:
  test_ratio: 0.25
  standardize: true
  cv_folds: 5
targets: [x, y, z, yaw]
models:
  # The five families at their reference defaults, plus AdaBoost over full-depth
  # trees: the variant that matches the paper's AdaBoost row (paper_tables/errata.md).
  - model: adaboost
  - model: adaboost
    name: adaboost_full_depth
    max_depth: null
  - model: mlp
  - model: knn
  - model: random_forest
  - model: xgboost
  # The geometric baseline on the detector's corners (see paper.yaml).
  - model: pnp
  - model: pnp
    name: pnp_level
    max_tilt_deg: 10
outputs:
  dir: results
  predictions: true
