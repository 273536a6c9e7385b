//! The second gearbox (`config/gearboxes/rig-19x48.toml`, a 19/48 pair that differs from
//! the paper's 55/75 in teeth, module, face width, masses and inertias) through the
//! offline commands with no code change: `tvms` inside the fillet-foundation fit's
//! validity range, `modes`, and the short evaluation (26 dB, no healthy hours) with the
//! default depth grid, which scales with the tooth (1, 2, 4, 6 mm: 10-60 % of its
//! crack path 2·q1_max = 10.0 mm). The targets are the default gearbox's, the depths
//! scaled: no false alarm (before the onsets, over the speed and load steps), 2 mm
//! (40 % of q1_max) within 20 revolutions, 1 mm (20 % of q1_max) within 100, every
//! depth range holding the truth, and 6 mm read within 20 % and raising DANGER.

use std::process::Command;

const RIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/config/gearboxes/rig-19x48.toml"
);

fn gearctl(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args(args)
        .output()
        .expect("run gearctl");
    assert!(
        out.status.success(),
        "gearctl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn tvms_and_modes_run_on_the_second_gearbox() {
    let t = gearctl(&["tvms", "--config", RIG]);
    assert!(t.contains("q1_max                5.002 mm"), "{t}");
    assert!(!t.contains("outside the fit's validity range"), "{t}");
    let m = gearctl(&["modes", "--config", RIG]);
    assert!(m.lines().filter(|l| l.contains(" Hz")).count() >= 10, "{m}");
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_short_evaluation_meets_the_default_targets_on_the_second_gearbox() {
    let out = Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args([
            "evaluate",
            "--config",
            RIG,
            "--hours",
            "0",
            "--snr-db",
            "26",
            "--revolutions",
            "120",
            "--json",
        ])
        .output()
        .expect("run gearctl");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cases = v["cases"].as_array().unwrap();
    let depths: Vec<f64> = cases
        .iter()
        .map(|c| c["depth_mm"].as_f64().unwrap())
        .collect();
    eprintln!(
        "second gearbox: {}",
        cases
            .iter()
            .map(|c| format!(
                "{} mm: delay {} revolutions, estimate {} ({})",
                c["depth_mm"], c["delay_revolutions"], c["estimated_depth_mm"], c["depth_range_mm"]
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    assert_eq!(depths, [1.0, 2.0, 4.0, 6.0]);
    assert_eq!(v["false_alarms_in_cases_before_onset"], 0);
    assert_eq!(v["speed_load_change_false_alarms"], 0);
    let delay = |i: usize| {
        cases[i]["delay_revolutions"]
            .as_f64()
            .unwrap_or(f64::INFINITY)
    };
    assert!(delay(0) <= 100.0, "1 mm after {} revolutions", delay(0));
    assert!(delay(1) <= 20.0, "2 mm after {} revolutions", delay(1));
    for c in cases {
        assert_eq!(c["range_holds_truth"], true, "{c}");
    }
    // 6 mm (60 % of the crack path) lies past where the amplitude on the 1 mm signature
    // stops rising on this gear (4.7 mm): it is read on the deep signature, so the
    // estimate follows the depth (it read 4.7 mm, the near sweep's end, on that
    // signature alone) and the range's lower end passes the DANGER depth (3.9 mm).
    let deep = &cases[3];
    let q = deep["estimated_depth_mm"].as_f64().unwrap();
    assert!((q - 6.0).abs() <= 0.2 * 6.0, "6 mm read as {q} mm");
    assert!(
        deep["danger_delay_revolutions"].as_f64().is_some(),
        "no DANGER at 6 mm: {deep}"
    );
}
