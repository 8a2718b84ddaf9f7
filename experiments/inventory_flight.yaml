# The product counter's flight (§2.4, issue 12 §3; `vfmbench count experiments/inventory_flight.yaml`):
# the paper's warehouse (same seed as experiments/paper.yaml and inventory.yaml:
# the same 303 boxes), a route that passes every rack face at the survey's
# stand-off and height, frames at most `flight.spacing_m` apart, both counters
# on every rack the map puts in view, and one stock list from all frames,
# scored against the boxes. A separate file (not a key of inventory.yaml)
# because `name` names the results folder: results/inventory_flight/.
name: inventory_flight
seed: 2023
world:
  island_faces: y
  label_size_m: [0.050, 0.025]
count:
  mode: flight
  standoff_m: 1.5
  height_m: 1.0
  camera:
    resolution_px: [4000, 3000]
    hfov_deg: 90.0
  flight:
    spacing_m: 0.75
    range_m: 2.0
