# Calibration sweep, round 2 (docs/calibration.md): around round 1's best
# settings, adding the centre row's orientation and stronger corner noise.
# 64 settings, ~10 s each on 2 cores.
#   vfmbench sweep experiments/sweeps/calibration_2.yaml
name: calibration_2
base: calibration_base.yaml
grid:
  world.island_faces: [x, y]
  camera.resolution_px: [[320, 240], [400, 300]]
  camera.hfov_deg: [70, 82]
  camera.min_side_px: [8, 10]
  flights.altitude_m: [[0.5, 3.0], [1.0, 3.0]]
  camera.pixel_noise_px: [0.5, 1.0]
