//! `gearctl tvms` end to end: JSON fields, CSV, crack flags, and errors that name what
//! was wrong (bad crack flags, bad config file and key).

mod common;
use common::{gearctl, json};

#[test]
fn healthy_json_has_the_documented_fields() {
    let v = json(&["tvms", "--json"]);
    for key in [
        "method",
        "contact_ratio",
        "q1_max_mm",
        "mean_n_per_m",
        "mesh_period_mean_n_per_m",
        "min_n_per_m",
        "max_n_per_m",
        "healthy_mean_n_per_m",
        "reduction_pct",
        "bore_radius_mm",
        "angle_deg",
        "stiffness_n_per_m",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["method"], "improved");
    assert_eq!(v["reduction_pct"].as_f64().unwrap(), 0.0);
    assert_eq!(v["bore_radius_mm"], serde_json::json!([16.0, 16.0]));
    let n = v["angle_deg"].as_array().unwrap().len();
    assert_eq!(n, 2 * 180);
    assert_eq!(v["stiffness_n_per_m"].as_array().unwrap().len(), n);
}

#[test]
fn crack_flags_reproduce_table_4_case_d_and_write_csv() {
    let dir = std::env::temp_dir().join(format!("gearwatch-cli-tvms-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("k.csv");
    let v = json(&[
        "tvms",
        "--depth-mm",
        "3.85",
        "--samples",
        "90",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let r = v["reduction_pct"].as_f64().unwrap();
    assert!((r - -17.39).abs() < 1.0, "{r}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("angle_deg,stiffness_n_per_m"));
    assert_eq!(lines.count(), 180);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn traditional_method_is_selectable() {
    let v = json(&["tvms", "--method", "traditional", "--json"]);
    assert_eq!(v["method"], "traditional");
}

#[test]
fn bad_crack_flags_fail_with_the_field_named() {
    for (args, needle) in [
        (vec!["tvms", "--depth-mm", "-1"], "depth_mm"),
        (vec!["tvms", "--depth-mm", "9"], "beyond the model's limit"),
        (
            vec!["tvms", "--depth-mm", "1", "--direction-deg", "95"],
            "direction_deg",
        ),
        (
            vec!["tvms", "--depth-mm", "1", "--position-deg", "5"],
            "position_deg",
        ),
        (
            vec!["tvms", "--depth-mm", "1", "--crack-width-mm", "25"],
            "crack_width_mm",
        ),
        (vec!["tvms", "--crack-width-mm", "5"], "--depth-mm"),
    ] {
        let out = gearctl(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn bad_config_names_file_and_key() {
    let dir = std::env::temp_dir().join(format!("gearwatch-cli-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    let text = gearwatch::config::DEFAULT_TOML.replacen("teeth = 75", "teeth = 8", 1);
    std::fs::write(&path, text).unwrap();
    let out = gearctl(&["tvms", "--config", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml")
            && err.contains("gears.driven.teeth")
            && err.contains("at least 12"),
        "{err}"
    );
    let out = gearctl(&[
        "tvms",
        "--config",
        dir.join("missing.toml").to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
    std::fs::remove_dir_all(&dir).ok();
}
