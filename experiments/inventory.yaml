# The product counter's survey (§2.4; `vfmbench count experiments/inventory.yaml`):
# the paper's warehouse (as experiments/paper.yaml builds it, same seed: the same
# 303 boxes), each rack photographed once by the counting camera from straight
# in front, both counters run, and their counts scored against the boxes.
# Every key is at its default; README "The product counter" gives each one's source.
name: inventory
seed: 2023
world:
  island_faces: y
  label_size_m: [0.050, 0.025]
count:
  mode: survey
  standoff_m: 1.5
  height_m: 1.0
  camera:
    resolution_px: [4000, 3000]
    hfov_deg: 90.0
  # The report's plots of label read rate and blob-count accuracy against
  # resolution and stand-off: these racks surveyed again at every pair
  # (`racks: []` turns it off).
  grid:
    racks: [5, 22]
    resolutions_px: [[1600, 1200], [2400, 1800], [3200, 2400], [4000, 3000]]
    standoffs_m: [1.5, 1.75]
