//! The monitor's state machine driven frame by frame, without a reference build: the
//! NOT_OK reasons in their order of precedence, the reference request, the deadline, and
//! the status record's JSON round trip. (Judging, the latch and acknowledgements are in
//! `latch.rs`'s tests and, end to end with a model, in tests/detector_offline.rs.)

use super::*;
use crate::Reason;

/// The embedded `[detector]` section (read from the file: the detector layer does not
/// know the configuration module).
pub(crate) fn embedded_settings() -> DetectorConfig {
    let t: toml::Table = include_str!("../../../config/gearbox.toml")
        .parse()
        .unwrap();
    t["detector"].clone().try_into().unwrap()
}

fn frame(seq: u64, speed_rpm: f64, x: &[f32]) -> FrameIn<'_> {
    FrameIn {
        sequence: seq,
        first_sample: seq * x.len() as u64,
        sample_rate_hz: 10_000.0,
        speed_rpm,
        load_nm: 50.0,
        angle_driving_rad: seq as f64 * 0.1,
        angle_driven_rad: seq as f64 * 0.1 * 55.0 / 75.0,
        hunting_known: true,
        samples: x,
    }
}

fn reason(m: &Monitor) -> String {
    m.status().reason
}

#[test]
fn not_ok_reasons_follow_the_input_and_the_stage() {
    let mut m = Monitor::new("t", embedded_settings());
    let mut out = Vec::new();
    let x = vec![0.0f32; 64];
    assert_eq!(m.status().state, State::NotOk);
    assert_eq!(reason(&m), Reason::WaitingForFrames.to_string());
    assert_eq!(m.wanted_reference(), None);

    // The first frame names the operating point a reference is wanted for.
    m.push_frame(&frame(0, 1000.0, &x), 0.0, &mut out);
    assert_eq!(m.wanted_reference(), Some((1000.0, 50.0)));
    assert!(
        reason(&m).starts_with("reference not ready: preparing the healthy model at 1000 rpm"),
        "{}",
        reason(&m)
    );
    assert_eq!(m.feed(), Feed::Live);

    // A speed outside the modelled range outranks the stage.
    m.push_frame(&frame(1, 5000.0, &x), 0.1, &mut out);
    assert_eq!(m.feed(), Feed::OffRange { speed_rpm: 5000.0 });
    assert_eq!(
        reason(&m),
        "speed 5000.0 rpm outside the modelled range 300..3000 rpm"
    );
    // Back in range: the stage's reason again.
    m.push_frame(&frame(2, 1000.0, &x), 0.2, &mut out);
    assert!(
        reason(&m).starts_with("reference not ready"),
        "{}",
        reason(&m)
    );

    // No frame past the deadline outranks everything; a frame ends it.
    m.tick(0.2 + m.cfg.frame_deadline_s + 0.01, &mut out);
    assert_eq!(m.feed(), Feed::Stale);
    assert_eq!(reason(&m), "no frame for more than 1 s");
    m.push_frame(&frame(3, 1000.0, &x), 2.0, &mut out);
    assert_eq!(m.feed(), Feed::Live);
    assert!(
        reason(&m).starts_with("reference not ready"),
        "{}",
        reason(&m)
    );

    // Services removed underneath the daemon outrank everything; their return gives
    // the stage's reason back.
    m.set_services_lost(true, &mut out);
    assert_eq!(reason(&m), Reason::ServicesLost.to_string());
    m.push_frame(&frame(4, 1000.0, &x), 2.1, &mut out);
    assert_eq!(reason(&m), Reason::ServicesLost.to_string());
    m.set_services_lost(false, &mut out);
    assert!(
        reason(&m).starts_with("reference not ready"),
        "{}",
        reason(&m)
    );

    // Nothing left NOT_OK, so no state change was emitted.
    assert!(
        out.iter().all(|e| !matches!(e, Event::Change(_))),
        "{out:?}"
    );
    assert_eq!(m.status().frames_processed, 5);
}

#[test]
fn a_sustained_operating_point_change_asks_for_a_new_reference() {
    let mut m = Monitor::new("t", embedded_settings());
    let mut out = Vec::new();
    let x = vec![0.0f32; 64];
    m.push_frame(&frame(0, 1000.0, &x), 0.0, &mut out);
    // Within the 2 % tolerance: the same point.
    m.push_frame(&frame(1, 1010.0, &x), 0.1, &mut out);
    assert_eq!(m.wanted_reference(), Some((1000.0, 50.0)));
    // Beyond it for two frames: a new point.
    m.push_frame(&frame(2, 1200.0, &x), 0.2, &mut out);
    assert_eq!(m.wanted_reference(), Some((1000.0, 50.0)));
    m.push_frame(&frame(3, 1200.0, &x), 0.3, &mut out);
    assert_eq!(m.wanted_reference(), Some((1200.0, 50.0)));
}

#[test]
fn the_status_record_round_trips_through_json() {
    let mut m = Monitor::new("t", embedded_settings());
    let x = vec![0.0f32; 64];
    m.push_frame(&frame(0, 1000.0, &x), 0.0, &mut Vec::new());
    let s = m.status();
    let back: Status = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
    assert_eq!(back, s);
    let j: serde_json::Value = serde_json::to_value(&s).unwrap();
    assert_eq!(j["state"], "NOT_OK");
}

/// Record times come from the clock the owner gives, never from the monitor's own
/// reading of the time: by default the stream's position, so offline records repeat.
#[test]
fn record_times_come_from_the_given_clock() {
    assert_eq!(
        crate::state::stream_clock(12_345, 1000.0),
        "1970-01-01T00:00:12.345Z"
    );
    let m = Monitor::new("t", embedded_settings());
    assert_eq!(
        m.status().since.as_deref(),
        Some("1970-01-01T00:00:00.000Z")
    );
    let m = m.with_clock(|s, fs| format!("sample {s} at {fs} Hz"));
    assert_eq!(m.status().since.as_deref(), Some("sample 0 at 1 Hz"));
}
