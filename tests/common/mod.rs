//! Helpers shared by the integration tests: the paper's tables (config/reference, a copy
//! of the project's reference file, also embedded in the report) and the paper's gear pair.

#![allow(dead_code)]

pub mod procs;
pub mod recorded;

use gearwatch::config::{Config, Which};
use gearwatch::gear::{CrackSpec, GearPair, MeshStiffness, Method};

/// A JSON-lines log (alarm or trend log) as values; a line that is not whole JSON fails
/// the test naming it (the daemons write whole lines only).
pub fn json_lines(path: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad log line {l:?}: {e}")))
        .collect()
}

/// The paper's numbers, parsed from config/reference/paper-tables.toml.
pub fn tables() -> toml::Table {
    let text = include_str!("../../config/reference/paper-tables.toml");
    text.parse().expect("paper tables parse")
}

/// Array of tables under `key`.
pub fn cases(t: &toml::Table, key: &str) -> Vec<toml::Table> {
    t[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_table().unwrap().clone())
        .collect()
}

/// A float field.
pub fn f(t: &toml::Table, key: &str) -> f64 {
    match &t[key] {
        toml::Value::Float(x) => *x,
        toml::Value::Integer(i) => *i as f64,
        other => panic!("{key}: not a number: {other:?}"),
    }
}

/// The paper's 55/75 pair from the embedded configuration.
pub fn paper_pair(method: Method) -> GearPair {
    let cfg = Config::embedded();
    GearPair::new(
        &cfg.gear_geometry(Which::Driving),
        &cfg.gear_geometry(Which::Driven),
        method,
    )
    .unwrap()
}

/// Crack with depth/width in mm and angles in degrees.
pub fn crack(
    q_mm: f64,
    nu_deg: f64,
    psi_deg: f64,
    width_mm: Option<f64>,
    end_mm: Option<f64>,
) -> CrackSpec {
    CrackSpec {
        depth: q_mm * 1e-3,
        direction: nu_deg.to_radians(),
        position: psi_deg.to_radians(),
        width: width_mm.map(|w| w * 1e-3),
        end_depth: end_mm.map(|e| e * 1e-3),
    }
}

/// Window mean (N/m) of the pair with an optional crack, 40 slices.
pub fn mean(pair: &GearPair, c: Option<&CrackSpec>) -> f64 {
    MeshStiffness::build(pair, c, 40).unwrap().window_mean()
}

/// Reduction (%) of the window mean relative to the healthy pair.
pub fn reduction(pair: &GearPair, c: &CrackSpec) -> f64 {
    (mean(pair, Some(c)) / mean(pair, None) - 1.0) * 100.0
}

/// Runs the gearctl binary.
pub fn gearctl(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args(args)
        .output()
        .expect("run gearctl")
}

/// Runs gearctl, expects success and one JSON object on stdout.
pub fn json(args: &[&str]) -> serde_json::Value {
    let out = gearctl(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}
