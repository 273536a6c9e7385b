//! The detector daemon with the real binaries: it waits for a simulator started
//! after it, learns the baseline, raises an alarm for an injected crack (logged as a
//! complete JSON line before it is published), goes NOT_OK when the simulator is killed,
//! resumes when it is restarted, and clears after `gearctl ack`. Isolated iceoryx2
//! prefix; every process is stopped when the test ends.

mod common;

use common::json_lines as lines;
use common::procs::{detector, gearctl_px, prefix, sim};
use std::time::{Duration, Instant};

fn wait_for(
    path: &std::path::Path,
    within: Duration,
    what: &str,
    f: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        if let Some(l) = lines(path).into_iter().rev().find(|l| f(l)) {
            return l;
        }
        assert!(
            t0.elapsed() < within,
            "no {what} within {within:?}: {:?}",
            lines(path)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn detector_alarms_goes_not_ok_on_kill_and_resumes() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-e2e-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("alarms.jsonl");
    let trend = dir.join("trend.jsonl");
    let mut det = detector(
        &px,
        &[
            "--machine",
            "m1",
            "--alarm-log",
            log.to_str().unwrap(),
            "--trend-log",
            trend.to_str().unwrap(),
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    let mut s = sim(&px, &["--machine", "m1", "--pace", "max"]);
    let is = |st: &'static str| {
        move |l: &serde_json::Value| l["event"] == "state_change" && l["state"] == st
    };
    let ok = wait_for(
        &log,
        Duration::from_secs(240),
        "OK (baseline learnt)",
        is("OK"),
    );
    assert_eq!(ok["previous_state"], "NOT_OK");
    let out = gearctl_px(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let alarm = wait_for(&log, Duration::from_secs(60), "ALERT/DANGER", |l| {
        l["event"] == "state_change" && (l["state"] == "ALERT" || l["state"] == "DANGER")
    });
    assert!(alarm["estimated_depth_mm"].as_f64().is_some(), "{alarm}");
    // The alarm is published too: `gearctl alarms` prints it from the service's history.
    let out = gearctl_px(&px, &["alarms", "--machine", "m1", "--json"]);
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("\"ALERT\"")
            || String::from_utf8_lossy(&out.stdout).contains("\"DANGER\"")
    );
    // Kill the simulator: NOT_OK (deadline 1 s).
    let t_kill = Instant::now();
    let _ = s.0.kill();
    let _ = s.0.wait();
    wait_for(
        &log,
        Duration::from_secs(10),
        "NOT_OK after the kill",
        |l| l["state"] == "NOT_OK" && l["reason_code"] == "no_frames",
    );
    println!(
        "NOT_OK logged {:.2} s after the kill",
        t_kill.elapsed().as_secs_f64()
    );
    // Restart: monitoring resumes without restarting the detector; the alarm is still
    // latched (not acknowledged), so the state returns to it.
    let _s2 = sim(&px, &["--machine", "m1", "--pace", "max"]);
    let back = wait_for(
        &log,
        Duration::from_secs(60),
        "alarm state after the restart",
        |l| l["previous_state"] == "NOT_OK" && (l["state"] == "ALERT" || l["state"] == "DANGER"),
    );
    assert!(back["sequence"].as_u64().unwrap() < 1000, "{back}");
    // The restarted gear is healthy: after acknowledgement the alarm clears to OK.
    let out = gearctl_px(&px, &["ack", "--machine", "m1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    wait_for(&log, Duration::from_secs(60), "OK after ack", |l| {
        l["state"] == "OK" && l["previous_state"] != "NOT_OK"
    });
    assert!(lines(&log).iter().any(|l| l["event"] == "acknowledge"));
    // Trend records were written, one complete JSON object per line.
    let t = lines(&trend);
    assert!(
        !t.is_empty() && t.iter().all(|l| l["indicators"]["revolution"].is_i64()),
        "{t:?}"
    );
    // SIGHUP: settings reloaded, logs reopened, still serving; SIGTERM: exit 0.
    // SAFETY: signalling our own child.
    unsafe { libc::kill(det.0.id() as i32, libc::SIGHUP) };
    std::thread::sleep(Duration::from_millis(300));
    let out = gearctl_px(&px, &["status", "--machine", "m1", "--json"]);
    let st: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        st["detector"]["frames_processed"].as_u64().unwrap() > 0,
        "{st}"
    );
    unsafe { libc::kill(det.0.id() as i32, libc::SIGTERM) };
    let code = common::procs::wait_exit(&mut det, Duration::from_secs(10))
        .expect("detector exits on SIGTERM");
    assert_eq!(code.code(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}
