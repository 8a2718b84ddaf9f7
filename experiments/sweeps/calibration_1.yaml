# Calibration sweep, round 1 (docs/calibration.md): camera resolution, field of
# view, detection threshold, altitude band and corner noise, with the centre row
# facing x (the default before this sweep). 108 settings (38 cannot reach 11,703 frames and stop early), ~10 s each on 2 cores.
#   vfmbench sweep experiments/sweeps/calibration_1.yaml
name: calibration_1
base: calibration_base.yaml
set:
  world.island_faces: x
grid:
  camera.resolution_px: [[256, 192], [320, 240], [400, 300]]
  camera.hfov_deg: [60, 70, 82]
  camera.min_side_px: [10, 12, 16]
  flights.altitude_m: [[1.0, 2.5], [0.5, 3.0]]
  camera.pixel_noise_px: [0, 0.5]
