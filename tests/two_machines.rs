//! One detector process watching two machines on one worker thread (`--cpu 0`: one CPU,
//! so one worker; `daemon::detect_worker`), the real binaries: a recording with the
//! 1.28 mm crack replayed into machine m1 and a healthy one into m2 at the same time.
//! m1 raises its alarm within 5 revolutions of the monitor that watched the original
//! run; m2, judged between m1's frames on the same thread, stays OK with no alarm. Each
//! machine judges with the committed baseline (its own copy, as `--baseline` names it
//! for several machines). Isolated iceoryx2 prefix; every process is stopped when the
//! test ends.

mod common;

use common::procs::{prefix, wait_exit};
use common::recorded::{
    FIXTURE, alarm_lines, alert_delay, detector_with_fixture_and, recorded_run, replay_into,
};
use gearwatch::detect::State;
use std::time::Duration;

const ONSET_S: f64 = 12.0;

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn two_machines_on_one_thread_are_judged_apart() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-two-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (cracked, healthy) = (dir.join("cracked.csv"), dir.join("healthy.csv"));
    let watched = recorded_run(&cracked, 20.0, ONSET_S);
    // An onset after the recording's end: healthy throughout.
    let _ = recorded_run(&healthy, 20.0, 1000.0);
    // With several machines `--baseline baseline.json` names baseline-<machine>.json.
    for m in ["m1", "m2"] {
        std::fs::copy(FIXTURE, dir.join(format!("baseline-{m}.json"))).unwrap();
    }
    let (det, log) = detector_with_fixture_and(&px, &dir, &["--machine", "m2", "--cpu", "0"]);
    let mut r1 = replay_into(&px, &cracked, "m1");
    let mut r2 = replay_into(&px, &healthy, "m2");
    for (r, m) in [(&mut r1, "m1"), (&mut r2, "m2")] {
        let status = wait_exit(r, Duration::from_secs(120)).expect("replay ended");
        assert!(status.success(), "replay into {m}: {}", r.log());
    }
    // The detector judges the last frame's revolutions when the stream goes stale.
    std::thread::sleep(Duration::from_secs(2));
    let lines = alarm_lines(&log);
    let of = |m: &str| {
        lines
            .iter()
            .filter(|c| c.machine == m)
            .cloned()
            .collect::<Vec<_>>()
    };
    let (l1, l2) = (of("m1"), of("m2"));
    let s1: Vec<State> = l1.iter().map(|c| c.state).collect();
    let s2: Vec<State> = l2.iter().map(|c| c.state).collect();
    let (w, r) = (alert_delay(&watched, ONSET_S), alert_delay(&l1, ONSET_S));
    eprintln!(
        "m1: ALERT {r:.1} revolutions after 1.28 mm (watched run {w:.1}), states {s1:?}; m2 states {s2:?}"
    );
    assert!((r - w).abs() <= 5.0, "m1 alarmed {r} against watched {w}");
    assert!(r >= 0.0, "m1: a false alarm before the onset: {s1:?}");
    assert!(s2.contains(&State::Ok), "m2 never judged OK: {s2:?}");
    assert!(
        !s2.iter().any(|s| matches!(s, State::Alert | State::Danger)),
        "m2, healthy, alarmed: {s2:?}"
    );
    drop(det);
    let _ = std::fs::remove_dir_all(&dir);
}
