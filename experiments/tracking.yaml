# Tracking along held-out routes (issue 13): `vfmbench track experiments/tracking.yaml`
# writes results/tracking/. A smaller by-flight experiment than paper_by_flight.yaml
# (40 flights, 3000 frames, 3-fold group CV, two regressors) so that the whole run —
# simulation, models, PnP and the filters — takes well under a minute in the dev
# profile. The `tracking:` section is read by `vfmbench track` only; every key is
# shown at its default (see src/track/mod.rs and src/sim/settings/motion.rs for
# where each default comes from).
name: tracking
seed: 2023
flights:
  count: 40
  samples: 3000
protocol:
  split: by_flight
  test_ratio: 0.25
  cv_folds: 3
targets: [x, y, z, yaw]
models:
  - model: knn
  - model: random_forest
    n_estimators: 30
tracking:
  timing:
    speed_m_s: 0.5
    yaw_rate_deg_s: 45.0
    camera_hz: 10.0
  imu:
    rate_hz: 200.0
    gyro_noise_dps_rthz: 0.014
    gyro_bias_instability_dph: 2.0
    gyro_turn_on_bias_dps: 1.0
    accel_noise_ug_rthz: 175.0
    accel_bias_instability_ug: 40.0
    accel_turn_on_bias_mg: 20.0
    gravity_m_s2: 9.80665
  gate_probability: 0.999
  init_velocity_sigma_m_s: 0.5
  init_tilt_sigma_deg: 4.0
  reset_after_rejections: 5
  fix_sources: [pnp, best]
  gaps_s: [1.0, 2.0, 5.0]
  pnp_max_tilt_deg: 10.0
  alignment_s: 10.0
  pnp_covariance: distance
