//! Long-running daemons under faults, with the real binaries:
//! - 20 SIGKILL/restart cycles of the simulator under one detector: the detector never
//!   exits, goes NOT_OK within 2 s of each kill (its frame deadline is 1 s), returns to
//!   OK after each restart without manual cleanup of shared memory, never raises a crack
//!   alarm for the healthy gear, and its resident memory after the last cycle is within
//!   10 % of after the first (both printed);
//! - a detector stopped (SIGSTOP) for 5 s, with a `gearctl record` stopped beside it
//!   that never reads: the simulator's pace across the stall is its pace before it
//!   (both printed); the detector reports the frames it lost, goes NOT_OK and recovers
//!   with no crack alarm.
//!
//! Isolated iceoryx2 prefix; every process is stopped when the test ends. The deadlines
//! asserted are the requirement's (2 s for NOT_OK) or generous ones that catch hangs.

mod common;

use common::procs::{Proc, detector, gearctl_child, gearctl_px, prefix, rss_kib, signal, sim};
use std::path::Path;
use std::time::{Duration, Instant};

fn states(log: &Path) -> Vec<String> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let v: serde_json::Value =
                serde_json::from_str(l).unwrap_or_else(|e| panic!("torn alarm line {l:?}: {e}"));
            v["state"].as_str().unwrap_or("").to_string()
        })
        .collect()
}

/// The alarm log's lines from `after` on (reasons included), for a failure's message.
fn lines_from(log: &Path, after: usize) -> String {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .skip(after.saturating_sub(1))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Waits until the alarm log has more than `after` lines and line `after..` contains
/// `state`; the time it took and the new line count.
fn wait_state(log: &Path, after: usize, state: &str, within: Duration) -> (Duration, usize) {
    let t0 = Instant::now();
    loop {
        let s = states(log);
        if let Some(i) = s.iter().skip(after).position(|x| x == state) {
            return (t0.elapsed(), after + i + 1);
        }
        assert!(
            t0.elapsed() < within,
            "no {state} within {within:?} after line {after}: {s:?}; the lines from {after}: {}",
            lines_from(log, after)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The simulator's (frames published, uptime s) from `gearctl status --json`.
fn sim_progress(px: &str) -> (f64, f64) {
    let out = gearctl_px(
        px,
        &["status", "--machine", "m1", "--json", "--timeout-s", "5"],
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("status: {e}: {}", String::from_utf8_lossy(&out.stderr)));
    (
        v["frames_published"].as_f64().expect("frames_published"),
        v["uptime_s"].as_f64().expect("uptime_s"),
    )
}

/// Frames per second over a `secs` window.
fn pace(px: &str, secs: f64, during: impl FnOnce()) -> f64 {
    let (f0, u0) = sim_progress(px);
    during();
    std::thread::sleep(Duration::from_secs_f64(secs));
    let (f1, u1) = sim_progress(px);
    (f1 - f0) / (u1 - u0)
}

fn alive(p: &mut Proc, who: &str) {
    assert!(
        p.0.try_wait().unwrap().is_none(),
        "{who} exited: {}",
        p.log()
    );
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn detector_survives_kills_of_the_simulator_and_its_own_stall() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-faults-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("alarms.jsonl");
    let mut det = detector(
        &px,
        &["--machine", "m1", "--alarm-log", log.to_str().unwrap()],
    );
    let start = |pace: &str| sim(&px, &["--machine", "m1", "--pace", pace]);
    let mut s = start("max");
    let (_, mut seen) = wait_state(&log, 0, "OK", Duration::from_secs(240));

    let (mut rss_first, mut worst) = (0, Duration::ZERO);
    for cycle in 1..=20 {
        let _ = s.0.kill();
        let _ = s.0.wait();
        let (t, n) = wait_state(&log, seen, "NOT_OK", Duration::from_secs(10));
        worst = worst.max(t);
        s = start("max");
        (_, seen) = wait_state(&log, n, "OK", Duration::from_secs(120));
        alive(&mut det, "detector");
        if cycle == 1 {
            rss_first = rss_kib(&det);
        }
    }
    let rss_last = rss_kib(&det);
    eprintln!(
        "20 kill/restart cycles: NOT_OK at most {:.2} s after a kill; detector RSS {rss_first} KiB after the first, {rss_last} KiB after the last",
        worst.as_secs_f64()
    );
    assert!(
        worst < Duration::from_secs(2),
        "NOT_OK {worst:?} after a kill"
    );
    assert!(
        (rss_last as f64) <= 1.10 * rss_first as f64,
        "detector RSS grew from {rss_first} to {rss_last} KiB"
    );
    let st = states(&log);
    assert!(
        !st.iter().any(|x| x == "ALERT" || x == "DANGER"),
        "a crack alarm for the healthy gear: {st:?}: {}",
        lines_from(&log, 0)
    );

    // The stall: real-time pace, a recorder that never reads, the detector stopped 5 s.
    let _ = s.0.kill();
    let _ = s.0.wait();
    let (_, n) = wait_state(&log, seen, "NOT_OK", Duration::from_secs(10));
    let _s = start("1");
    (_, seen) = wait_state(&log, n, "OK", Duration::from_secs(120));
    let csv = dir.join("stuck.csv");
    let rec = gearctl_child(
        &px,
        &[
            "record",
            "--machine",
            "m1",
            "--seconds",
            "3600",
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    signal(&rec, libc::SIGSTOP);
    let lost_before = status_lost(&px);
    let before = pace(&px, 5.0, || {});
    let across = pace(&px, 5.0, || signal(&det, libc::SIGSTOP));
    signal(&det, libc::SIGCONT);
    let (_, n) = wait_state(&log, seen, "NOT_OK", Duration::from_secs(10));
    wait_state(&log, n, "OK", Duration::from_secs(120));
    let st = states(&log);
    assert!(
        !st.iter().any(|x| x == "ALERT" || x == "DANGER"),
        "a crack alarm for the healthy gear across the stall: {}",
        lines_from(&log, seen)
    );
    let lost = status_lost(&px) - lost_before;
    eprintln!(
        "detector stalled 5 s beside a stopped recorder: simulator {before:.3} frames/s before, {across:.3} across; the detector lost {lost} frames"
    );
    assert!(
        (across - before).abs() <= 0.05 * before,
        "pace changed: {before} -> {across}"
    );
    assert!(lost > 0, "the stall's gap not reported");
    alive(&mut det, "detector");
    signal(&rec, libc::SIGCONT);
    drop(rec);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Frames the detector reports lost (from sequence numbers).
fn status_lost(px: &str) -> u64 {
    let t0 = Instant::now();
    loop {
        let out = gearctl_px(
            px,
            &["status", "--machine", "m1", "--json", "--timeout-s", "5"],
        );
        if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&out.stdout)
            && let Some(n) = v["detector"]["frames_lost"].as_u64()
        {
            return n;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "no detector status");
        std::thread::sleep(Duration::from_millis(200));
    }
}
