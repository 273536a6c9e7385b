//! SIGKILL of the detector during heavy alarm traffic, with the real
//! binaries: a large crack is toggled on and off (and acknowledged) while a
//! `gearctl alarms --follow --json` listens, and the detector is killed right after an
//! injection. Every line of the alarm log is complete JSON, every alarm the follower
//! received is in the log (lines are synced before they are published), and a restarted
//! detector appends after the last line, restores its baseline from `--baseline`
//! instead of relearning from the cracked gear (its log and status say so) and raises
//! the alarm the crack deserves. Isolated iceoryx2 prefix; every process is stopped.

mod common;

use common::procs::{ctl, detector, gearctl_child_to, gearctl_px, prefix, sim};
use std::path::Path;
use std::time::{Duration, Instant};

/// The log's lines, each parsed (a torn line fails the test).
fn lines(p: &Path) -> Vec<(String, serde_json::Value)> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let v = serde_json::from_str(l).unwrap_or_else(|e| panic!("torn line {l:?}: {e}"));
            (l.to_string(), v)
        })
        .collect()
}

fn wait_line(
    p: &Path,
    after: usize,
    within: Duration,
    f: impl Fn(&serde_json::Value) -> bool,
) -> usize {
    let t0 = Instant::now();
    loop {
        let l = lines(p);
        if let Some(i) = l.iter().skip(after).position(|(_, v)| f(v)) {
            return after + i + 1;
        }
        assert!(
            t0.elapsed() < within,
            "no such line within {within:?} after {after}: {:?}",
            l.iter().map(|x| &x.0).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn state_is(states: &'static [&'static str]) -> impl Fn(&serde_json::Value) -> bool {
    move |v| v["event"] == "state_change" && states.iter().any(|s| v["state"] == *s)
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_killed_detector_loses_no_alarm_and_restarts_from_its_baseline() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-crash-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, base, follow) = (
        dir.join("alarms.jsonl"),
        dir.join("baseline.json"),
        dir.join("follow.jsonl"),
    );
    let args = [
        "--machine",
        "m1",
        "--alarm-log",
        log.to_str().unwrap(),
        "--baseline",
        base.to_str().unwrap(),
    ];
    let mut det = detector(&px, &args);
    let _s = sim(&px, &["--machine", "m1", "--pace", "max"]);
    let mut n = wait_line(&log, 0, Duration::from_secs(240), state_is(&["OK"]));
    assert!(base.exists(), "baseline not saved");
    let follower = gearctl_child_to(
        &px,
        &["alarms", "--machine", "m1", "--follow", "--json"],
        &follow,
    );
    std::thread::sleep(Duration::from_millis(500));

    // Traffic: crack on (alarm), off, acknowledged (OK), three times; then on, and kill.
    for _ in 0..3 {
        ctl(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
        n = wait_line(
            &log,
            n,
            Duration::from_secs(60),
            state_is(&["ALERT", "DANGER"]),
        );
        ctl(&px, &["inject", "--machine", "m1", "--clear"]);
        std::thread::sleep(Duration::from_millis(300));
        ctl(&px, &["ack", "--machine", "m1"]);
        n = wait_line(&log, n, Duration::from_secs(60), state_is(&["OK"]));
    }
    ctl(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
    std::thread::sleep(Duration::from_millis(150));
    let _ = det.0.kill();
    let _ = det.0.wait();
    std::thread::sleep(Duration::from_millis(300));
    drop(follower);

    let before = lines(&log);
    assert!(before.len() >= 7, "little traffic: {} lines", before.len());
    let logged: std::collections::HashSet<&str> = before.iter().map(|(l, _)| l.as_str()).collect();
    let received = lines(&follow);
    assert!(!received.is_empty(), "the follower received nothing");
    for (l, _) in &received {
        assert!(
            logged.contains(l.as_str()),
            "published but not in the log: {l}"
        );
    }

    // Restart: appends, restores the baseline, judges the cracked gear at once.
    let det2 = detector(&px, &args);
    let m = wait_line(
        &log,
        before.len(),
        Duration::from_secs(120),
        state_is(&["ALERT", "DANGER"]),
    );
    let after = lines(&log);
    assert_eq!(&after[..before.len()], &before[..], "earlier lines changed");
    assert!(
        !after[before.len()..m]
            .iter()
            .any(|(_, v)| v["reason_code"] == "learning"),
        "relearnt after the restart: {:?}",
        &after[before.len()..m]
    );
    let log2 = det2.log();
    assert!(log2.contains("baseline restored from"), "{log2}");
    let out = gearctl_px(&px, &["status", "--machine", "m1", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let origin = v["detector"]["baseline_origin"].as_str().unwrap_or("");
    assert!(origin.starts_with("loaded from"), "{v}");
    eprintln!(
        "{} lines before the kill, {} received by the follower, all in the log; after the restart: {origin}, alarm again {} lines on",
        before.len(),
        received.len(),
        m - before.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
