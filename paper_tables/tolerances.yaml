# Allowed |R²(vfmbench) − R²(paper)| per cell of Tables 2–5, checked by
# `vfmbench verify results/paper/`. A cell wider than 0.05 must carry a reason
# (the evidence is in docs/calibration.md: 134 settings of two calibration
# sweeps, and the chosen defaults under five root seeds).
#
# A cell whose |ΔR²| in the default run (seed 2023) exceeds 0.015 is listed, with
# the bound |ΔR²| + 0.01 rounded up to the next 0.01; its reason says how far the
# cell moved across seeds and over the sweeps. The other cells are within
# ±0.015 and held to the default ±0.02.
default_r2: 0.02
# Whether each table's ranking of the models by R² must match the paper's. It
# cannot with any setting of the sweeps (docs/calibration.md, "Rankings").
ranking_must_match: false
# Which entry of the run (models[].name) stands for each published row.
compare:
  AdaBoost: adaboost_full_depth
  MLP: mlp
  K-NN: knn
  RF: random_forest
  XGBoost: xgboost
cells:
  x:
    AdaBoost: {r2: 0.04, reason: "ΔR² −0.029 (seeds: −0.029…−0.050); reaches −0.002 only at 256×192 px, where yaw MLP falls to −0.24"}
    MLP: {r2: 0.07, reason: "ΔR² −0.053 (seeds: −0.051…−0.067); best −0.006 of 134 settings only at min_side 16 px, where yaw MLP falls to −0.30"}
    K-NN: {r2: 0.03, reason: "ΔR² −0.019 (seeds: −0.017…−0.031)"}
    XGBoost: {r2: 0.04, reason: "ΔR² −0.028 (seeds: −0.028…−0.038); reaches 0 only at settings where yaw MLP is −0.17…−0.23"}
  y:
    K-NN: {r2: 0.04, reason: "ΔR² +0.027 (seeds: +0.024…+0.033); below +0.01 only at settings where yaw MLP is −0.11 or worse"}
    RF: {r2: 0.04, reason: "ΔR² +0.024 (seeds: +0.018…+0.028); below +0.01 only at settings where yaw MLP is −0.11 or worse"}
    XGBoost: {r2: 0.04, reason: "ΔR² +0.025 (seeds: +0.019…+0.031); near 0 only at settings where yaw MLP is −0.11 or worse"}
  z:
    MLP: {r2: 0.03, reason: "ΔR² −0.020 (seeds: −0.013…−0.025)"}
    XGBoost: {r2: 0.18, reason: "ΔR² +0.164; never below +0.133 in 134 settings (range +0.133…+0.178): the published 0.795 is 0.17 below every other z row (errata E2)"}
  yaw:
    AdaBoost: {r2: 0.06, reason: "ΔR² +0.048 (seeds: +0.015…+0.048); within ±0.02 only at settings where yaw MLP is −0.22 or worse"}
    RF: {r2: 0.06, reason: "ΔR² +0.047 (seeds: +0.037…+0.047); within ±0.02 only at settings where yaw MLP is −0.17 or worse"}
    MLP: {r2: 0.10, reason: "ΔR² −0.088 (seeds: −0.080…−0.185, the least stable cell); reaching 0 costs yaw K-NN +0.15 — the two trade off in every setting"}
    K-NN: {r2: 0.13, reason: "ΔR² +0.120 (seeds: +0.075…+0.121); never below +0.052 in 134 settings, and there yaw MLP is −0.23"}
