//! A config file that cannot be used gives an error naming the file and the field: unknown or
//! missing keys, wrong types, a link too short to reach, coplanar tracks.

use gantry_tau::{DEFAULT_TOML, GantryTauConfig};
use std::path::Path;

fn load(text: &str) -> Result<GantryTauConfig, String> {
    GantryTauConfig::from_toml_str(text, Path::new("robot.toml")).map_err(|e| e.to_string())
}

#[test]
fn the_shipped_config_loads() {
    let c = GantryTauConfig::default_config();
    assert_eq!(c.nominal.clusters.len(), 3);
    assert_eq!(c.modes.len(), 3);
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("gantry_tau.toml");
    assert_eq!(GantryTauConfig::from_file(&file).unwrap(), c);
}

#[test]
fn missing_field_is_named() {
    let text = DEFAULT_TOML.replace("gear_ratio_m_per_rad = 0.005", "");
    let err = load(&text).unwrap_err();
    assert!(
        err.starts_with("robot.toml: ") && err.contains("gear_ratio_m_per_rad"),
        "{err}"
    );
}

#[test]
fn unknown_key_and_wrong_type_are_named() {
    let err = load(&DEFAULT_TOML.replace("[servo]\n", "[servo]\nspeed = 3\n")).unwrap_err();
    assert!(err.contains("servo") && err.contains("speed"), "{err}");
    let err = load(&DEFAULT_TOML.replace("range_m = 0.030", "range_m = \"thirty\"")).unwrap_err();
    assert!(err.contains("gauges.range_m"), "{err}");
}

#[test]
fn bad_values_are_named() {
    let err = load(&DEFAULT_TOML.replace("length = 2.00", "length = -2.0")).unwrap_err();
    assert!(err.contains("nominal.clusters[1].length"), "{err}");
    let err = load(&DEFAULT_TOML.replace("true_poles = [0.970, 0.970, 0.970]", "true_poles = [0.970, 1.2, 0.970]"))
        .unwrap_err();
    assert!(err.contains("servo.true_poles[1]"), "{err}");
    let err = load(&DEFAULT_TOML.replace("frequency_hz = 7.4", "frequency_hz = 300.0")).unwrap_err();
    assert!(
        err.contains("modes[0].frequency_hz") && err.contains("Nyquist"),
        "{err}"
    );
}

#[test]
fn coplanar_tracks_are_refused() {
    // All three tracks in the plane z = -0.85: the forward kinematics has no unique solution.
    let text = DEFAULT_TOML
        .replace("offset = [-0.90, -0.30, 1.85]", "offset = [-0.90, -0.10, -0.85]")
        .replace("offset = [-0.90, 0.60, -0.25]", "offset = [-0.90, 0.60, -0.85]");
    let err = load(&text).unwrap_err();
    assert!(err.contains("nominal.clusters") && err.contains("coplanar"), "{err}");
}

#[test]
fn a_link_too_short_to_reach_the_work_area_is_named() {
    let err = load(&DEFAULT_TOML.replace("length = 1.87", "length = 1.20")).unwrap_err();
    assert!(
        err.contains("nominal.clusters[0].length") && err.contains("too short"),
        "{err}"
    );
}
