//! Multi-process tests of gearwatch-sim with the real binaries:
//! frames arrive contiguous at the configured rate, `gearctl record` writes them, a second
//! simulator for the same machine is refused, SIGTERM stops the simulator with exit 0.
//! Each test has its own iceoryx2 prefix (GEARWATCH_IOX_PREFIX), and every process it
//! starts is killed when the test ends, pass or fail.

mod common;

use common::procs::{gearctl_px as gearctl, prefix, sim, status_json, wait_exit};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn frames_are_recorded_contiguous_at_the_sample_rate() {
    let px = prefix();
    let _sim = sim(&px, &["--pace", "max", "--machine", "rec"]);
    let dir = std::env::temp_dir().join(format!("gearwatch-e2e-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("rec.csv");
    let out = gearctl(
        &px,
        &[
            "record",
            "--machine",
            "rec",
            "--seconds",
            "0.5",
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("time_s,angle_driving_rad,angle_driven_rad,driving_node2_x_m_s2"),
        "{header}"
    );
    let times: Vec<f64> = lines
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(times.len(), 5000);
    for w in times.windows(2) {
        assert!(
            (w[1] - w[0] - 1e-4).abs() < 1e-9,
            "samples not contiguous at 10 kHz: {} -> {}",
            w[0],
            w[1]
        );
    }
    // The same through --npy: rows × (time, two angles, 8 channels), time first.
    let npy = dir.join("rec.npy");
    let out = gearctl(
        &px,
        &[
            "record",
            "--machine",
            "rec",
            "--seconds",
            "0.1",
            "--npy",
            npy.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let arr = npyz::NpyFile::new(std::fs::File::open(&npy).unwrap()).unwrap();
    assert_eq!(arr.shape(), &[1000, 11]);
    let v: Vec<f64> = arr.into_vec().unwrap();
    for r in 1..1000 {
        let dt = v[r * 11] - v[(r - 1) * 11];
        assert!((dt - 1e-4).abs() < 1e-9, "row {r}: time step {dt}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_second_simulator_for_the_same_machine_is_refused() {
    let px = prefix();
    let _first = sim(&px, &["--pace", "realtime", "--machine", "dup"]);
    // Let the first one build its model and take the publisher.
    let t0 = Instant::now();
    loop {
        let out = gearctl(
            &px,
            &[
                "record",
                "--machine",
                "dup",
                "--seconds",
                "0.0001",
                "--csv",
                "/dev/null",
                "--timeout-s",
                "20",
            ],
        );
        if out.status.success() || t0.elapsed() > Duration::from_secs(30) {
            break;
        }
    }
    let out = Command::new(env!("CARGO_BIN_EXE_gearwatch-sim"))
        .args(["--machine", "dup"])
        .env("GEARWATCH_IOX_PREFIX", &px)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("another simulator already publishes on gearwatch/dup/accel"),
        "{err}"
    );
}

#[test]
fn sigterm_stops_the_simulator_with_exit_0() {
    let px = prefix();
    let mut s = sim(&px, &["--pace", "realtime", "--machine", "term"]);
    // Wait until it publishes.
    let out = gearctl(
        &px,
        &[
            "record",
            "--machine",
            "term",
            "--seconds",
            "0.0001",
            "--csv",
            "/dev/null",
            "--timeout-s",
            "30",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // SAFETY: sending a signal to our own child process.
    unsafe { libc::kill(s.0.id() as i32, libc::SIGTERM) };
    let status =
        wait_exit(&mut s, Duration::from_secs(5)).expect("simulator did not stop within 5 s");
    assert!(status.success(), "exit status {status:?}");
}

/// The parts of a status that a rejected command must leave alone.
fn state_of(v: &serde_json::Value) -> (serde_json::Value, serde_json::Value, serde_json::Value) {
    (
        v["crack"].clone(),
        v["crack_state_id"].clone(),
        v["applies_from_sample"].clone(),
    )
}

#[test]
fn injected_crack_is_acknowledged_and_rejected_commands_change_nothing() {
    let px = prefix();
    let _s = sim(&px, &["--pace", "max", "--machine", "inj"]);
    let before = status_json(&px, "inj");
    assert!(before["crack"].is_null());
    for k in [
        "machine",
        "speed_rpm",
        "load_nm",
        "noise_snr_db",
        "frames_published",
        "uptime_s",
        "pace_achieved",
    ] {
        assert!(before.get(k).is_some(), "status lacks {k}");
    }
    let out = gearctl(
        &px,
        &[
            "inject",
            "--machine",
            "inj",
            "--depth-mm",
            "3",
            "--crack-width-mm",
            "10",
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["crack"]["depth_mm"], 3.0);
    assert_eq!(r["crack"]["crack_width_mm"], 10.0);
    assert_eq!(r["crack"]["end_depth_mm"], 0.0);
    assert_eq!(r["crack_state_id"], 1);
    assert!(r["applies_from_sample"].as_u64().unwrap() > 0);
    // A whole crack state: a uniform crack after a width crack is uniform.
    let out = gearctl(
        &px,
        &["inject", "--machine", "inj", "--depth-mm", "3.5", "--json"],
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (
            r["crack"]["crack_width_mm"].clone(),
            r["crack"]["end_depth_mm"].clone()
        ),
        (20.0.into(), 3.5.into())
    );
    let good = state_of(&status_json(&px, "inj"));
    for (args, needle) in [
        (vec!["--depth-mm", "-1"], "depth_mm"),
        (vec!["--depth-mm", "9"], "beyond the model's limit"),
        (
            vec!["--depth-mm", "1", "--direction-deg", "120"],
            "direction_deg",
        ),
        (
            vec!["--depth-mm", "1", "--position-deg", "2"],
            "position_deg",
        ),
    ] {
        let mut a = vec!["inject", "--machine", "inj"];
        a.extend(args.iter().copied());
        let out = gearctl(&px, &a);
        assert!(!out.status.success(), "{args:?} accepted");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            state_of(&status_json(&px, "inj")),
            good,
            "{args:?} changed the state"
        );
    }
    let out = gearctl(
        &px,
        &[
            "inject",
            "--machine",
            "nobody",
            "--depth-mm",
            "1",
            "--timeout-s",
            "2",
        ],
    );
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no simulator serves machine \"nobody\"")
    );
}

/// Reads the measurement channel column (driving_node13_x) of a recorded CSV.
fn measurement_column(path: &std::path::Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let col = lines
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "driving_node13_x_m_s2")
        .unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

fn rms_of_difference(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

/// The ideal gearbox in steady state repeats every hunting period (9000 samples at 1000
/// rpm), so two healthy stretches a whole number of periods apart agree; after an injected
/// crack the same comparison shows the crack.
#[test]
fn an_injected_crack_changes_the_recorded_signal() {
    let px = prefix();
    let _s = sim(
        &px,
        &["--pace", "4", "--ideal", "--no-noise", "--machine", "chg"],
    );
    let dir = std::env::temp_dir().join(format!("gearwatch-e2e-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let rec = |name: &str, from: u64| {
        let p = dir.join(name);
        let from = from.to_string();
        let out = gearctl(
            &px,
            &[
                "record",
                "--machine",
                "chg",
                "--seconds",
                "0.3",
                "--from-sample",
                &from,
                "--csv",
                p.to_str().unwrap(),
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        measurement_column(&p)
    };
    let now = status_json(&px, "chg")["frames_published"]
        .as_u64()
        .unwrap()
        * 1024;
    let period = 9000;
    let s0 = now + 4096;
    let a = rec("a.csv", s0);
    let b = rec("b.csv", s0 + period);
    let healthy_diff = rms_of_difference(&a, &b);
    let out = gearctl(
        &px,
        &["inject", "--machine", "chg", "--depth-mm", "3", "--json"],
    );
    assert!(out.status.success());
    let from: u64 =
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()["applies_from_sample"]
            .as_u64()
            .unwrap();
    // A stretch after the change, a whole number of hunting periods after `a`.
    let k = (from + 4096 - s0).div_ceil(period);
    let c = rec("c.csv", s0 + k * period);
    let cracked_diff = rms_of_difference(&a, &c);
    let level = (a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64).sqrt();
    println!(
        "signal rms {level:.3}; healthy vs healthy {healthy_diff:.2e}; healthy vs cracked {cracked_diff:.3}"
    );
    assert!(
        healthy_diff < 1e-3 * level,
        "healthy stretches differ by {healthy_diff}"
    );
    assert!(
        cracked_diff > 0.05 * level,
        "the crack is not visible: {cracked_diff}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A scenario with steps and a ramp (crack, speed, load) runs against the simulator in
/// simulated time and leaves the last state in force; a file with a bad step is
/// rejected before anything is sent, with line and key.
#[test]
fn scenario_runs_and_bad_files_are_rejected_before_sending() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-e2e-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.toml");
    std::fs::write(
        &good,
        "description = \"test\"\n[[step]]\nat_s = 0.2\nspeed_rpm = 1100\n[[ramp]]\nfrom_s = 0.5\nto_s = 1.5\nsteps = 3\ndepth_mm = [1.0, 2.0]\n[[step]]\nat_s = 1.8\nload_nm = 60\n",
    )
    .unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[step]]\nat_s = 1\ndepth_mm = 1\n[[ramp]]\nfrom_s = 2\nsteps = 3\ndepth_mm = [1, 2]\n",
    )
    .unwrap();
    let _sim = sim(&px, &["--pace", "2", "--machine", "scn"]);
    let before = status_json(&px, "scn");
    let out = gearctl(
        &px,
        &["scenario", bad.to_str().unwrap(), "--machine", "scn"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:5: ramp[0].to_s"), "{err}");
    assert_eq!(state_of(&before), state_of(&status_json(&px, "scn")));
    let out = gearctl(
        &px,
        &["scenario", good.to_str().unwrap(), "--machine", "scn"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(text.matches("applies from sample").count(), 5, "{text}");
    let after = status_json(&px, "scn");
    assert!(
        (after["crack"]["depth_mm"].as_f64().unwrap() - 2.0).abs() < 1e-9,
        "{after}"
    );
    let speed = after["speed_rpm"].as_f64().unwrap();
    assert!((speed / 1100.0 - 1.0).abs() < 0.01, "{after}");
    let load = after["load_nm"].as_f64().unwrap();
    assert!((load / 60.0 - 1.0).abs() < 0.05, "{after}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `gearctl machines` finds a running simulator through service discovery, with its pid.
#[test]
fn machines_lists_the_running_simulator() {
    let px = prefix();
    let s = sim(&px, &["--pace", "1", "--machine", "disc"]);
    let t0 = Instant::now();
    loop {
        let out = gearctl(&px, &["machines", "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
        let found = v.as_array().and_then(|a| {
            a.iter()
                .find(|m| m["machine"] == "disc")
                .map(|m| m["simulator_pids"].clone())
        });
        if let Some(p) = found {
            assert_eq!(p, serde_json::json!([s.0.id()]));
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "not found: {v}");
        std::thread::sleep(Duration::from_millis(200));
    }
}
