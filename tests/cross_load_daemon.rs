//! The daemons with a crack present before the detector starts: the detector learns it
//! as healthy at 50 N·m (nothing at one load can tell it from the gear's own errors),
//! then learns 80 N·m, compares the two baselines (`detect::cross_load`) and reads
//! ALERT "baseline suspect" (strong evidence) instead of OK. Real binaries, isolated iceoryx2 prefix,
//! every process stopped.
//!
//! The plant here has load-independent errors only (`load_profile_error_um = [0, 0]`):
//! the check's premise. With the default plant's load-dependent profile deviation the
//! healthy baselines of two loads differ by as much as a 3.85 mm crack makes them
//! (docs/detector.md, "Teeth that differ"), and the check catches neither.

mod common;

use common::procs::{ctl, detector, gearctl_px, prefix, sim};
use std::time::{Duration, Instant};

/// Starts a simulator (with the crack of `depth_mm` injected before the detector
/// starts, if any) and a detector, lets the detector learn at 50 N·m and then at 80,
/// and waits until it has compared the two baselines. Returns the detector's log, the
/// status JSON, the alarm log, and the status's baseline check after the first load.
fn learn_two_loads(depth_mm: Option<&str>) -> (String, serde_json::Value, String, String) {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-crossload-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, base) = (dir.join("alarms.jsonl"), dir.join("baseline.json"));
    let cfg = dir.join("gearbox.toml");
    let text = gearwatch::config::DEFAULT_TOML.replacen(
        "load_profile_error_um = [1.0, 1.0]",
        "load_profile_error_um = [0.0, 0.0]",
        1,
    );
    assert!(text != gearwatch::config::DEFAULT_TOML, "the key moved");
    std::fs::write(&cfg, text).unwrap();
    let cfg = cfg.to_str().unwrap().to_string();
    let long = Duration::from_secs(300);
    let _s = sim(&px, &["--config", &cfg, "--machine", "m1", "--pace", "max"]);
    if let Some(q) = depth_mm {
        ctl(&px, &["inject", "--machine", "m1", "--depth-mm", q]);
    }
    let det = detector(
        &px,
        &[
            "--config",
            &cfg,
            "--machine",
            "m1",
            "--alarm-log",
            log.to_str().unwrap(),
            "--baseline",
            base.to_str().unwrap(),
        ],
    );
    det.wait_log("baseline saved to", 1, long);
    let out = gearctl_px(&px, &["status", "--machine", "m1", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
    let first_check = v["detector"]["baseline_check_code"]
        .as_str()
        .unwrap_or("")
        .to_string();
    ctl(&px, &["inject", "--machine", "m1", "--load-nm", "80"]);
    det.wait_log("baseline saved to", 2, long);
    det.wait_log("baselines of two loads compared", 1, long);
    // The state follows within a few frames.
    let t0 = Instant::now();
    let status = loop {
        let out = gearctl_px(&px, &["status", "--machine", "m1", "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
        let code = v["detector"]["reason_code"]
            .as_str()
            .unwrap_or("")
            .to_string();
        let settled = !["learning", "preparing_reference", ""].contains(&code.as_str());
        if (settled && t0.elapsed() > Duration::from_secs(2))
            || t0.elapsed() > Duration::from_secs(60)
        {
            break v;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let alarms = std::fs::read_to_string(&log).unwrap_or_default();
    let text = det.log();
    let _ = std::fs::remove_dir_all(&dir);
    (text, status, alarms, first_check)
}

/// The z the detector logged for its comparison.
fn logged_z(log: &str) -> f64 {
    let line = log
        .lines()
        .find(|l| l.contains("baselines of two loads compared"))
        .expect("comparison logged");
    line.split("z=")
        .nth(1)
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no z in {line:?}"))
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_crack_learnt_as_healthy_is_found_when_a_second_load_is_learnt() {
    let (log, status, alarms, _) = learn_two_loads(Some("2.57"));
    let d = &status["detector"];
    assert_eq!(d["baseline_check_code"], "crack_signature", "{status}");
    let reason = d["reason"].as_str().unwrap_or("");
    println!(
        "2.57 mm present while learning: z {:.1}: {reason}",
        logged_z(&log)
    );
    // The evidence is strong (z about 45 against the ALERT setpoint of 16): ALERT, with
    // the evidence's depth in the alarm record.
    assert_eq!(d["state"], "ALERT", "{status}\n{log}");
    assert_eq!(d["reason_code"], "suspect_baseline", "{status}\n{log}");
    let rec: serde_json::Value = alarms
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|l| l["reason_code"] == "suspect_baseline")
        .unwrap_or_else(|| panic!("the state change is in the alarm log: {alarms}"));
    assert_eq!(rec["state"], "ALERT", "{rec}");
    let q = rec["estimated_depth_mm"].as_f64().expect("an estimate");
    let r = &rec["depth_range_mm"];
    let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
    println!("alarm record: {q:.2} mm ({lo:.2}-{hi:.2})");
    assert!(lo <= 2.57 && 2.57 <= hi, "{rec}");
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_healthy_gear_learnt_at_two_loads_stays_ok() {
    let (log, status, alarms, first_check) = learn_two_loads(None);
    // With one load learnt the status says the check could not be made yet.
    assert_eq!(first_check, "not_checked");
    assert_eq!(
        status["detector"]["baseline_check_code"], "agree",
        "{status}"
    );
    let z = logged_z(&log);
    println!("healthy: z {z:.1}");
    assert!(z < gearwatch::detect::cross_load::SUSPECT_Z, "{log}");
    assert_eq!(status["detector"]["state"], "OK", "{status}\n{log}");
    assert!(!alarms.contains("suspect_baseline"), "{alarms}");
}
