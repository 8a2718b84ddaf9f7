# Table 5 (yaw) of Ekici et al. (Drones 2023): the paper's protocol on one target.
# Everything not written here is at its default (see experiments/paper.yaml and
# the README's "Experiment files" section).
name: yaw
seed: 2023
targets: [yaw]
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
