//! A detector that leaves its operating point and comes back judges at once with the
//! baseline it already has, instead of relearning from a gear that may be cracked by
//! then (the 30-minute soak's false alarms came from such a relearning: a crack
//! injected while the detector relearnt at the old point went into its template). Its
//! `--baseline` file keeps one baseline per operating point, and a restarted detector
//! restores the one for the point it finds. Real binaries, isolated iceoryx2 prefix,
//! every process stopped.

mod common;

use common::json_lines as lines;
use common::procs::{ctl, detector, gearctl_px, prefix, sim};
use std::path::Path;
use std::time::{Duration, Instant};

/// Waits for a state change into one of `states` after line `after`; returns the count
/// of lines up to it.
fn wait_state(p: &Path, after: usize, states: &[&str], within: Duration) -> usize {
    let t0 = Instant::now();
    loop {
        let l = lines(p);
        if let Some(i) = l
            .iter()
            .skip(after)
            .position(|v| v["event"] == "state_change" && states.iter().any(|s| v["state"] == *s))
        {
            return after + i + 1;
        }
        assert!(
            t0.elapsed() < within,
            "no {states:?} within {within:?} after line {after}: {l:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn points(base: &Path) -> Vec<f64> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(base).unwrap()).unwrap();
    v["baselines"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["speed_rpm"].as_f64().unwrap())
        .collect()
}

/// How often `needle` is in the detector's log.
fn count(det: &common::procs::Proc, needle: &str) -> usize {
    det.log().matches(needle).count()
}

const SAVED: &str = "baseline saved to";

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn known_operating_points_are_restored_not_relearnt() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-baselines-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, base) = (dir.join("alarms.jsonl"), dir.join("baseline.json"));
    let args = [
        "--machine",
        "m1",
        "--alarm-log",
        log.to_str().unwrap(),
        "--baseline",
        base.to_str().unwrap(),
    ];
    let long = Duration::from_secs(300);
    let mut det = detector(&px, &args);
    let _s = sim(&px, &["--machine", "m1", "--pace", "max"]);
    det.wait_log(SAVED, 1, long);
    assert_eq!(points(&base).len(), 1, "the first point is learnt");

    // A new point: learnt, and added to the file.
    ctl(&px, &["inject", "--machine", "m1", "--speed-rpm", "1100"]);
    det.wait_log(SAVED, 2, long);
    let p = points(&base);
    assert!(p.len() == 2 && (p[1] / 1100.0 - 1.0).abs() < 0.01, "{p:?}");

    // Back to the first: restored at once, not relearnt; and it still judges.
    ctl(&px, &["inject", "--machine", "m1", "--speed-rpm", "1000"]);
    det.wait_log("baseline learnt earlier in this run restored", 1, long);
    let n = lines(&log).len();
    ctl(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
    let n = wait_state(&log, n, &["ALERT", "DANGER"], Duration::from_secs(60));
    ctl(&px, &["inject", "--machine", "m1", "--clear"]);
    std::thread::sleep(Duration::from_millis(500));
    ctl(&px, &["ack", "--machine", "m1"]);
    wait_state(&log, n, &["OK"], Duration::from_secs(60));
    assert_eq!(
        count(&det, SAVED),
        2,
        "relearnt at a known point: {}",
        det.log()
    );

    // A restarted detector at the second point restores it from the file.
    let _ = det.0.kill();
    let _ = det.0.wait();
    ctl(&px, &["inject", "--machine", "m1", "--speed-rpm", "1100"]);
    let n = lines(&log).len();
    let det2 = detector(&px, &args);
    det2.wait_log("baseline restored from", 1, long);
    wait_state(&log, n, &["OK"], long);
    assert_eq!(
        count(&det2, SAVED),
        0,
        "relearnt after the restart: {}",
        det2.log()
    );
    let out = gearctl_px(&px, &["status", "--machine", "m1", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let origin = v["detector"]["baseline_origin"].as_str().unwrap_or("");
    assert!(origin.starts_with("loaded from"), "{v}");
    assert_eq!(points(&base).len(), 2, "nothing relearnt, nothing added");
    let _ = std::fs::remove_dir_all(&dir);
}
