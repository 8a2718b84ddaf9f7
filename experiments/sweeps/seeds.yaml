# Seed spread of the chosen defaults (docs/calibration.md): the same experiment
# under five root seeds — a new warehouse fill, new flights, a new split and new
# model seeds each time. The spread says how much of a ΔR² is chance.
#   vfmbench sweep experiments/sweeps/seeds.yaml
name: seeds
base: calibration_base.yaml
seeds: [2023, 1, 2, 3, 4]
grid:
  camera.hfov_deg: [82]
