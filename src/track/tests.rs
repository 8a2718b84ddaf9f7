//! The `tracking:` section's checks: defaults, and one rejection per key and
//! per cross-section rule, each naming the key.

use std::path::Path;

use crate::config::parse;

const BASE: &str = "name: t\nprotocol: {split: by_flight}\nmodels:\n  - model: knn\n";

fn load(tracking: &str) -> Result<crate::config::Experiment, String> {
    parse(&format!("{BASE}tracking:\n{tracking}"), Path::new("t.yaml")).map_err(|e| e.to_string())
}

#[test]
fn an_empty_section_is_all_defaults_and_no_section_is_none() {
    let e = parse(&format!("{BASE}tracking: {{}}\n"), Path::new("t.yaml")).unwrap();
    assert_eq!(e.tracking, Some(super::TrackingConfig::default()));
    let none = parse(BASE, Path::new("t.yaml")).unwrap();
    assert_eq!(none.tracking, None);
    // The run record of an experiment without the section does not change.
    assert!(!serde_json::to_string(&none).unwrap().contains("tracking"));
}

#[test]
fn every_key_is_checked_and_named() {
    let cases: &[(&str, &str)] = &[
        ("  timing: {speed_m_s: 0}\n", "tracking.timing.speed_m_s"),
        ("  timing: {speed_m_s: 21}\n", "tracking.timing.speed_m_s"),
        ("  timing: {yaw_rate_deg_s: -1}\n", "tracking.timing.yaw_rate_deg_s"),
        ("  timing: {camera_hz: 0.5}\n", "tracking.timing.camera_hz"),
        ("  timing: {camera_hz: .nan}\n", "tracking.timing.camera_hz"),
        ("  imu: {rate_hz: 10}\n", "tracking.imu.rate_hz"),
        ("  imu: {gyro_noise_dps_rthz: -0.1}\n", "tracking.imu.gyro_noise_dps_rthz"),
        ("  imu: {gyro_bias_instability_dph: 4000}\n", "tracking.imu.gyro_bias_instability_dph"),
        ("  imu: {gyro_turn_on_bias_dps: 101}\n", "tracking.imu.gyro_turn_on_bias_dps"),
        ("  imu: {accel_noise_ug_rthz: -1}\n", "tracking.imu.accel_noise_ug_rthz"),
        ("  imu: {accel_bias_instability_ug: .inf}\n", "tracking.imu.accel_bias_instability_ug"),
        ("  imu: {accel_turn_on_bias_mg: 2000}\n", "tracking.imu.accel_turn_on_bias_mg"),
        ("  imu: {gravity_m_s2: 1.62}\n", "tracking.imu.gravity_m_s2"),
        ("  imu: {rate: 200}\n", "unknown key `rate` in `tracking.imu`"),
        ("  gate_probability: 0\n", "tracking.gate_probability"),
        ("  init_velocity_sigma_m_s: 0\n", "tracking.init_velocity_sigma_m_s"),
        ("  init_tilt_sigma_deg: 46\n", "tracking.init_tilt_sigma_deg"),
        ("  pnp_max_tilt_deg: 0\n", "tracking.pnp_max_tilt_deg"),
        ("  reset_after_rejections: 0\n", "tracking.reset_after_rejections"),
        ("  fix_sources: []\n", "tracking.fix_sources"),
        ("  fix_sources: [gps]\n", "tracking.fix_sources[0]"),
        ("  fix_sources: [pnp, pnp]\n", "must not repeat a fix source"),
        ("  gaps_s: []\n", "tracking.gaps_s"),
        ("  gaps_s: [1, 0]\n", "tracking.gaps_s[1]"),
        ("  gaps_s: [1, 2, 3, 4, 5, 6, 7, 8, 9]\n", "tracking.gaps_s"),
        ("  gaps_s: [61]\n", "tracking.gaps_s[0]"),
        ("  alignment_s: -1\n", "tracking.alignment_s"),
        ("  alignment_s: 601\n", "tracking.alignment_s"),
        ("  alignment_s: .nan\n", "tracking.alignment_s"),
        ("  pnp_covariance: jacobian\n", "tracking.pnp_covariance"),
    ];
    for (yaml, want) in cases {
        let e = load(yaml).expect_err(yaml);
        assert!(e.contains(want), "{yaml}: expected `{want}` in {e}");
    }
    // And valid values pass through.
    let e = load("  timing: {speed_m_s: 1.5, camera_hz: 30}\n  imu: {rate_hz: 400}\n  fix_sources: [best]\n  gaps_s: [0.5]\n").unwrap();
    let t = e.tracking.unwrap();
    assert_eq!((t.timing.speed_m_s, t.timing.camera_hz, t.imu.rate_hz), (1.5, 30.0, 400.0));
    assert_eq!((t.fix_sources, t.gaps_s), (vec![super::FixSource::Best], vec![0.5]));
    let t = load("  alignment_s: 0\n  pnp_covariance: constant\n").unwrap().tracking.unwrap();
    assert_eq!((t.alignment_s, t.pnp_covariance), (0.0, super::PnpCovariance::Constant));
}

#[test]
fn the_cross_section_rules_are_checked() {
    let with = |head: &str, tracking: &str| parse(&format!("name: t\n{head}tracking:\n{tracking}"), Path::new("t.yaml")).map_err(|e| e.to_string());
    let e = with("models:\n  - model: knn\n", "  gaps_s: [1]\n").unwrap_err();
    assert!(e.contains("protocol.split") && e.contains("by_flight"), "{e}");
    let e = with("protocol: {split: by_flight}\ntargets: [x, y]\nmodels:\n  - model: knn\n", "  gaps_s: [1]\n").unwrap_err();
    assert!(e.contains("`targets`") && e.contains("x, y, z and yaw"), "{e}");
    let e = with("protocol: {split: by_flight}\nmodels:\n  - model: pnp\n", "  fix_sources: [pnp, best]\n").unwrap_err();
    assert!(e.contains("tracking.fix_sources") && e.contains("regressor"), "{e}");
    // PnP alone needs no regressor.
    with("protocol: {split: by_flight}\nmodels:\n  - model: pnp\n", "  fix_sources: [pnp]\n").unwrap();
    let e = with("protocol: {split: by_flight, cv_folds: 0}\nmodels:\n  - model: knn\n", "  fix_sources: [best]\n").unwrap_err();
    assert!(e.contains("protocol.cv_folds"), "{e}");
}
