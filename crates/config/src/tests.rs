//! The configuration's parsing and checks: defaults, unknown keys, wrong types, bad values.

use super::*;

fn with(replace: &str, by: &str) -> Result<Config, ConfigError> {
    assert!(
        DEFAULT_TOML.contains(replace),
        "fixture text not found: {replace}"
    );
    Config::from_toml(&DEFAULT_TOML.replacen(replace, by, 1), "test.toml")
}

fn key_of(e: ConfigError) -> (String, String) {
    match e {
        ConfigError::Key { key, reason, file } => {
            assert_eq!(file, "test.toml");
            (key, reason)
        }
        other => panic!("expected a key error, got {other}"),
    }
}

#[test]
fn embedded_defaults_are_the_paper_gearbox() {
    let c = Config::embedded();
    assert_eq!((c.gears.driving.teeth, c.gears.driven.teeth), (55, 75));
    let g = c.gear_geometry(Which::Driven);
    assert!((g.pitch_radius() - 0.075).abs() < 1e-12);
}

#[test]
fn unknown_key_is_named() {
    let (key, reason) = key_of(
        with(
            "face_width_mm = 20.0",
            "face_width_mm = 20.0\nfacewidth = 3",
        )
        .unwrap_err(),
    );
    assert_eq!(key, "gears.facewidth");
    assert!(reason.contains("facewidth"), "{reason}");
}

#[test]
fn wrong_type_is_named() {
    let (key, reason) = key_of(with("teeth = 55", "teeth = \"55\"").unwrap_err());
    assert_eq!(key, "gears.driving.teeth");
    assert!(reason.contains("invalid type"), "{reason}");
}

#[test]
fn bad_values_are_named() {
    let cases = [
        (
            "face_width_mm = 20.0",
            "face_width_mm = -20.0",
            "gears.face_width_mm",
        ),
        ("teeth = 75", "teeth = 11", "gears.driven.teeth"),
        ("channel = \"\"", "channel = \"node99\"", "detector.channel"),
        (
            "noise_snr_db = 20.0",
            "noise_snr_db = -7000.0",
            "simulation.noise_snr_db",
        ),
        (
            "bore_radius_mm = 16.0",
            "bore_radius_mm = 60.0",
            "gears.driving.bore_radius_mm",
        ),
        (
            "gear_node = 8",
            "gear_node = 30",
            "shafts.driving.gear_node",
        ),
        (
            "poisson_ratio = 0.3",
            "poisson_ratio = 0.7",
            "gears.poisson_ratio",
        ),
        (
            "tooth_stiffness_scatter_pct = 2.0",
            "tooth_stiffness_scatter_pct = -1.0",
            "plant.tooth_stiffness_scatter_pct",
        ),
        (
            "load_profile_error_um = [1.0, 1.0]",
            "load_profile_error_um = [1.0, -1.0]",
            "plant.load_profile_error_um",
        ),
        (
            "load_profile_reference_nm = 50.0",
            "load_profile_reference_nm = 0.0",
            "plant.load_profile_reference_nm",
        ),
    ];
    for (a, b, k) in cases {
        let (key, _) = key_of(with(a, b).unwrap_err());
        assert_eq!(key, k, "{b}");
    }
}

#[test]
fn syntax_error_names_the_file() {
    let e = Config::from_toml("[gears\n", "broken.toml").unwrap_err();
    assert!(
        matches!(e, ConfigError::Syntax { ref file, .. } if file == "broken.toml"),
        "{e}"
    );
}
