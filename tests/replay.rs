//! A recording replayed into a live detector (`gearctl replay` → `gearwatch-detect`,
//! the real binaries): the detector, started with the committed healthy baseline as its
//! `--baseline` file, raises the same alarm as the monitor that watched the original
//! run, its first ALERT within 5 revolutions of that monitor's, with no false alarm
//! before the onset. The recording (`common::recorded`) is 20 s with the 1.28 mm crack
//! from 12 s on: the daemon builds its healthy reference from the first frames it sees,
//! in a worker, so its judgement starts a few seconds into the replay (at pace 1). A
//! bad recording publishes nothing. Isolated iceoryx2 prefix; every process is stopped
//! when the test ends.

mod common;

use common::procs::{gearctl_px, prefix, wait_exit};
use common::recorded::{
    alarm_lines, alert_delay, detector_with_fixture, recorded_run, replay_into,
};
use gearwatch::detect::State;
use std::time::Duration;

const ONSET_S: f64 = 12.0;

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_replayed_recording_raises_the_alarm_of_the_original_run_in_a_live_detector() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-replay-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.csv");
    let watched = recorded_run(&file, 20.0, ONSET_S);
    let (det, log) = detector_with_fixture(&px, &dir);
    let mut replay = replay_into(&px, &file, "m1");
    let status = wait_exit(&mut replay, Duration::from_secs(120)).expect("replay ended");
    assert!(status.success(), "replay: {}", replay.log());
    // The detector judges the last frame's revolutions when the stream goes stale.
    std::thread::sleep(Duration::from_secs(2));
    let lines = alarm_lines(&log);
    let states: Vec<State> = lines.iter().map(|c| c.state).collect();
    let (w, r) = (alert_delay(&watched, ONSET_S), alert_delay(&lines, ONSET_S));
    eprintln!(
        "ALERT after 1.28 mm: {w:.1} revolutions in the watched run, {r:.1} replayed into the daemon; daemon states {states:?}"
    );
    assert!((r - w).abs() <= 5.0, "replayed {r} against watched {w}");
    assert!(r >= 0.0, "a false alarm before the onset: {states:?}");
    assert!(states.contains(&State::Ok), "never judged OK: {states:?}");
    drop(det);

    // A bad file publishes nothing: refused before the service is opened.
    let bad = dir.join("bad.csv");
    std::fs::write(
        &bad,
        "time_s,angle_driving_rad,angle_driven_rad,x_m_s2\n0,0,0,NaN\n",
    )
    .unwrap();
    let out = gearctl_px(
        &px,
        &[
            "replay",
            bad.to_str().unwrap(),
            "--machine",
            "m1",
            "--wait-s",
            "1",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("not a finite number"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
