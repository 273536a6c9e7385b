//! Bad input never crashes and never changes state, as property tests
//! (proptest, fixed seed, so a run is repeatable):
//! - frames with inconsistent headers or values, fed through the detector daemon's own
//!   frame path to a monitor past learning: every one makes it NOT_OK with a reason that
//!   names the field, none ever raises ALERT or DANGER, and healthy frames bring it back
//!   to OK;
//! - sequence gaps and rewinds and one-frame speed glitches, likewise, each named in the
//!   reason (its size, the sequence numbers, the speed). Both checks stop at the return
//!   to OK; what the judged revolutions after a restart do is checked on the real
//!   simulator's stream in tests/faults.rs and in the soak (tools/soak.sh).
//! - simulator control requests with any field NaN, infinite, negative or huge and any
//!   kind: a refused one names its field and leaves the machine exactly as it was, and
//!   whatever is accepted is finite;
//! - config files with a numeric key made NaN, infinite, a string, removed, or an unknown
//!   key added: refused naming the key.

use gearwatch::bench::replay::Replay;
use gearwatch::bench::steady::SteadyMonitor;
use gearwatch::config::{Config, DEFAULT_TOML};
use gearwatch::daemon::frame_path::FramePath;
use gearwatch::daemon::sim::{Requested, SimCore, SimSettings};
use gearwatch::detect::{ReasonCode, State};
use gearwatch::ipc::FrameHeader;
use gearwatch::ipc::control::{ControlRequest, kind};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config as PtConfig, RngAlgorithm, TestRng, TestRunner};

/// `n` values drawn from `s` with a fixed seed. Drawn up front (no shrinking): the
/// checks drive one long-lived monitor or machine, which proptest's `Fn` runner cannot
/// mutate; a failure message prints the offending input in full instead.
fn draw<S: Strategy>(s: S, n: usize) -> Vec<S::Value> {
    let cfg = PtConfig {
        failure_persistence: None,
        ..PtConfig::default()
    };
    let mut r = TestRunner::new_with_rng(cfg, TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]));
    (0..n)
        .map(|_| s.new_tree(&mut r).expect("a value").current())
        .collect()
}

/// A value no physical field may take.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-1.0),
        Just(0.0),
        Just(1e300),
        Just(-1e300),
        any::<f64>(),
    ]
}

/// One fault of a frame, and the field its reason must name.
#[derive(Debug, Clone)]
enum Fault {
    SampleRate(f64),
    Speed(f64),
    Load(f64),
    Angle(f64),
    PayloadShort(usize),
    PayloadLong(usize),
    Channels(u32),
    Version(u32),
    NoSamples,
    Sample(usize, f32),
}

fn fault() -> impl Strategy<Value = Fault> {
    let bad_rate = prop_oneof![Just(0.0), Just(-1e4), Just(f64::NAN), Just(f64::INFINITY)];
    let bad_speed = prop_oneof![Just(-1.0), Just(f64::NAN), Just(f64::NEG_INFINITY)];
    let non_finite = prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)];
    let non_finite32 = prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)];
    prop_oneof![
        bad_rate.prop_map(Fault::SampleRate),
        bad_speed.prop_map(Fault::Speed),
        non_finite.clone().prop_map(Fault::Load),
        non_finite.prop_map(Fault::Angle),
        (1usize..5000).prop_map(Fault::PayloadShort),
        (1usize..5000).prop_map(Fault::PayloadLong),
        (0u32..2).prop_map(Fault::Channels),
        (2u32..u32::MAX).prop_map(Fault::Version),
        Just(Fault::NoSamples),
        ((0usize..1024), non_finite32).prop_map(|(i, v)| Fault::Sample(i, v)),
    ]
}

/// Applies `f` to a healthy frame; the word its reason must contain.
fn apply(f: &Fault, h: &mut FrameHeader, p: &mut Vec<f32>) -> &'static str {
    let n = h.samples as usize;
    let m = h.measurement_channel as usize;
    match *f {
        Fault::SampleRate(v) => (h.sample_rate_hz = v, "sample_rate_hz").1,
        Fault::Speed(v) => (h.speed_rpm = v, "speed_rpm").1,
        Fault::Load(v) => (h.load_nm = v, "load_nm").1,
        Fault::Angle(v) => (h.angle_driven_rad = v, "angle_").1,
        Fault::PayloadShort(k) => (p.truncate(p.len().saturating_sub(k)), "payload").1,
        Fault::PayloadLong(k) => (p.extend(std::iter::repeat_n(0.0, k)), "payload").1,
        Fault::Channels(c) => {
            // Fewer channels than the monitored one, payload consistent with the header.
            h.channels = c.min(m as u32);
            p.truncate(h.channels as usize * n);
            "channel"
        }
        Fault::Version(v) => (h.version = h.version.wrapping_add(v), "version").1,
        Fault::NoSamples => (h.samples = 0, "samples = 0").1,
        Fault::Sample(i, v) => (p[m * n + i] = v, "sample").1,
    }
}

/// The daemon's frame path around a monitor past learning, the replay that feeds it,
/// and the next sequence number.
fn steady_path() -> (FramePath, Replay, u64) {
    let (monitor, replay, seq) = SteadyMonitor::new(&Config::embedded(), 1024)
        .expect("steady")
        .into_parts();
    let cfg = Config::embedded();
    let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
    (FramePath::new(monitor, None, teeth), replay, seq)
}

/// The replay's healthy frame `seq`: header and payload.
fn healthy(replay: &Replay, seq: u64) -> (FrameHeader, Vec<f32>) {
    let p = (0..replay.values()).map(|i| replay.value(seq, i)).collect();
    (replay.header(seq), p)
}

#[test]
fn malformed_frames_make_the_detector_not_ok_naming_the_field_never_alarm() {
    let (mut path, replay, mut seq) = steady_path();
    let frame = |seq: u64| healthy(&replay, seq);
    let never_alarm = |path: &FramePath, after: &dyn std::fmt::Debug| {
        let s = path.monitor.status().state;
        assert!(
            !matches!(s, State::Alert | State::Danger),
            "{s:?} after {after:?}: {}",
            path.monitor.status().reason
        );
    };
    assert_eq!(path.monitor.status().state, State::Ok);
    let mut recovered_after = Vec::new();
    for f in draw(fault(), 48) {
        let (mut h, mut p) = frame(seq);
        let word = apply(&f, &mut h, &mut p);
        path.on_frame(&h, &p, 0);
        seq += 1;
        let st = path.monitor.status();
        assert_eq!(st.state, State::NotOk, "{f:?}: {}", st.reason);
        assert_eq!(
            st.reason_code,
            ReasonCode::MalformedFrame,
            "{f:?}: {}",
            st.reason
        );
        assert!(st.reason.contains(word), "{:?}: {}", f, st.reason);
        path.events.clear();
        // Healthy frames bring it back.
        let mut n = 0;
        while path.monitor.status().state != State::Ok {
            let (h, p) = frame(seq);
            path.on_frame(&h, &p, 0);
            never_alarm(&path, &f);
            seq += 1;
            n += 1;
            assert!(
                n < 3000,
                "not OK again after {} frames: {}",
                n,
                path.monitor.status().reason
            );
        }
        recovered_after.push(n);
    }
    recovered_after.sort_unstable();
    eprintln!(
        "malformed frames: OK again after a median {} healthy frames (max {})",
        recovered_after[recovered_after.len() / 2],
        recovered_after.last().unwrap()
    );
}

/// A fault of the stream rather than of one frame's contents.
#[derive(Debug, Clone)]
enum StreamFault {
    /// This many frames skipped.
    Gap(u64),
    /// The sequence goes back by this many (a restarted publisher).
    Rewind(u64),
    /// One frame at another speed inside the modelled range, beyond the re-learning
    /// tolerance (2 %): a tachometer glitch.
    SpeedGlitch(f64),
    /// One frame at a speed outside the modelled range.
    OffRange(f64),
}

fn stream_fault() -> impl Strategy<Value = StreamFault> {
    prop_oneof![
        (1u64..50).prop_map(StreamFault::Gap),
        (1u64..500).prop_map(StreamFault::Rewind),
        prop_oneof![300.0..970.0, 1030.0..3000.0].prop_map(StreamFault::SpeedGlitch),
        prop_oneof![0.0..299.0, 3001.0..1e6].prop_map(StreamFault::OffRange),
    ]
}

/// Sequence gaps and rewinds and one-frame speed glitches: NOT_OK with a reason naming
/// the interruption (its size, the sequence numbers, the speed), never ALERT or DANGER,
/// and OK again on the healthy frames that follow. As for malformed frames, the check
/// stops at the return to OK (see this file's header).
#[test]
fn stream_faults_make_the_detector_not_ok_naming_the_cause_never_alarm() {
    let (mut path, replay, mut seq) = steady_path();
    let frame = |seq: u64| healthy(&replay, seq);
    assert_eq!(path.monitor.status().state, State::Ok);
    let mut recovered_after = Vec::new();
    for f in draw(stream_fault(), 32) {
        let want = match f {
            StreamFault::Gap(k) => {
                seq += k;
                let (h, p) = frame(seq);
                path.on_frame(&h, &p, 0);
                format!("resynchronising after a sequence gap ({k} frames lost)")
            }
            StreamFault::Rewind(k) => {
                let back = seq.saturating_sub(k);
                let (h, p) = frame(back);
                path.on_frame(&h, &p, 0);
                let w = format!(
                    "resynchronising after the stream restarted (sequence {back} after {})",
                    seq - 1
                );
                seq = back;
                w
            }
            StreamFault::SpeedGlitch(v) | StreamFault::OffRange(v) => {
                let (mut h, p) = frame(seq);
                h.speed_rpm = v;
                path.on_frame(&h, &p, 0);
                if matches!(f, StreamFault::SpeedGlitch(_)) {
                    // Judged off the operating point when the next frame comes.
                    seq += 1;
                    let (h, p) = frame(seq);
                    path.on_frame(&h, &p, 0);
                    format!(
                        "resynchronising after a frame off the reference's operating point ({v:.1} rpm"
                    )
                } else {
                    format!("speed {v:.1} rpm outside the modelled range")
                }
            }
        };
        seq += 1;
        let st = path.monitor.status();
        assert_eq!(st.state, State::NotOk, "{f:?}: {}", st.reason);
        assert!(
            st.reason.starts_with(&want),
            "{f:?}: {} (wanted {want})",
            st.reason
        );
        path.events.clear();
        let mut n = 0;
        while path.monitor.status().state != State::Ok {
            let (h, p) = frame(seq);
            path.on_frame(&h, &p, 0);
            let s = path.monitor.status();
            assert!(
                !matches!(s.state, State::Alert | State::Danger),
                "{:?} after {f:?}: {}",
                s.state,
                s.reason
            );
            seq += 1;
            n += 1;
            assert!(n < 3000, "not OK again after {n} frames: {}", s.reason);
        }
        recovered_after.push(n);
    }
    recovered_after.sort_unstable();
    eprintln!(
        "stream faults: OK again after a median {} healthy frames (max {})",
        recovered_after[recovered_after.len() / 2],
        recovered_after.last().unwrap()
    );
}

fn request() -> impl Strategy<Value = ControlRequest> {
    (
        0u32..8,
        0u32..3,
        0u32..3,
        wild(),
        wild(),
        wild(),
        wild(),
        wild(),
        wild(),
    )
        .prop_map(
            |(k, hw, he, depth, dir, pos, width, end, value)| ControlRequest {
                kind: k,
                has_width: hw,
                has_end_depth: he,
                reserved: 0,
                depth_mm: depth,
                direction_deg: dir,
                position_deg: pos,
                crack_width_mm: width,
                end_depth_mm: end,
                value,
            },
        )
}

#[test]
fn control_requests_with_any_field_wild_are_refused_naming_it_and_change_nothing() {
    let mut core = SimCore::new(SimSettings {
        frame_samples: 256,
        ..SimSettings::default()
    })
    .expect("core");
    let fields = [
        "depth_mm",
        "direction",
        "position",
        "width",
        "end_depth",
        "speed",
        "load",
        "snr",
        "noise",
        "kind",
    ];
    let (mut refused, mut accepted) = (0, 0);
    for q in draw(request(), 256) {
        if q.kind == kind::STATUS {
            continue;
        }
        let before = core.status();
        match core.check(&q) {
            Err(e) => {
                refused += 1;
                assert!(fields.iter().any(|f| e.contains(f)), "{q:?}: {e}");
                match core.request(&q) {
                    Requested::Reply(reply) => {
                        assert_eq!(reply.ok, 0);
                        assert_eq!(reply.error_text(), e.as_str());
                    }
                    Requested::Started => panic!("a refused request was started: {q:?}"),
                }
                let mut after = core.status();
                after.error_len = before.error_len;
                after.error = before.error;
                after.uptime_s = before.uptime_s;
                assert_eq!(after, before, "{q:?} changed the machine");
            }
            Ok(_) => {
                accepted += 1;
                let used = match q.kind {
                    kind::SET_CRACK => vec![q.depth_mm, q.direction_deg, q.position_deg],
                    kind::SET_SPEED | kind::SET_LOAD => vec![q.value],
                    _ => vec![],
                };
                assert!(used.iter().all(|v| v.is_finite()), "accepted {q:?}");
            }
        }
    }
    eprintln!("control requests: {refused} refused, {accepted} accepted");
    assert!(refused > 100, "the generator hardly produced bad requests");
}

/// The numeric keys of the embedded config, as (section path, key).
fn numeric_keys() -> Vec<(Vec<String>, String)> {
    fn walk(t: &toml::Table, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, String)>) {
        for (k, v) in t {
            match v {
                toml::Value::Table(s) => {
                    path.push(k.clone());
                    walk(s, path, out);
                    path.pop();
                }
                toml::Value::Float(_) | toml::Value::Integer(_) => {
                    out.push((path.clone(), k.clone()))
                }
                _ => {}
            }
        }
    }
    let t: toml::Table = DEFAULT_TOML.parse().unwrap();
    let mut out = Vec::new();
    walk(&t, &mut Vec::new(), &mut out);
    out
}

/// Numeric keys a config file may leave out (files written before they existed), with
/// the default they then take.
const OPTIONAL_KEYS: [(&str, f64); 3] = [
    ("detector.false_alarms_per_year", 1.0),
    ("plant.tooth_stiffness_scatter_pct", 0.0),
    ("plant.load_profile_reference_nm", 50.0),
];

#[derive(Debug, Clone)]
enum Mutation {
    Value(f64),
    Text,
    Remove,
    Unknown,
}

#[test]
fn config_files_with_a_wild_key_are_refused_naming_it() {
    let keys = numeric_keys();
    assert!(keys.len() > 40, "{} numeric keys", keys.len());
    let m = prop_oneof![
        prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]
            .prop_map(Mutation::Value),
        Just(Mutation::Text),
        Just(Mutation::Remove),
        Just(Mutation::Unknown),
    ];
    for (i, m) in draw(((0..keys.len()), m), 256) {
        let (path, key) = &keys[i];
        let mut t: toml::Table = DEFAULT_TOML.parse().unwrap();
        let mut sec = &mut t;
        for p in path {
            sec = sec.get_mut(p).and_then(|v| v.as_table_mut()).unwrap();
        }
        let name = match &m {
            Mutation::Value(v) => (sec.insert(key.clone(), toml::Value::Float(*v)), key.clone()).1,
            Mutation::Text => {
                (
                    sec.insert(key.clone(), toml::Value::String("ten".into())),
                    key.clone(),
                )
                    .1
            }
            Mutation::Remove => (sec.remove(key), key.clone()).1,
            Mutation::Unknown => {
                (
                    sec.insert(format!("{key}_typo"), toml::Value::Integer(1)),
                    format!("{key}_typo"),
                )
                    .1
            }
        };
        let text = toml::to_string(&t).unwrap();
        let dotted = format!("{}.{key}", path.join("."));
        if let (Mutation::Remove, Some((_, default))) = (
            &m,
            OPTIONAL_KEYS.iter().find(|(k, _)| *k == dotted.as_str()),
        ) {
            // An optional key left out takes its documented default.
            let c = Config::from_toml(&text, "mutated.toml").expect(&dotted);
            let got = match dotted.as_str() {
                "detector.false_alarms_per_year" => c.detector.false_alarms_per_year,
                "plant.load_profile_reference_nm" => c.plant.load_profile_reference_nm,
                _ => c.plant.tooth_stiffness_scatter_pct,
            };
            assert_eq!(got, *default, "{dotted}");
            continue;
        }
        match Config::from_toml(&text, "mutated.toml") {
            Ok(_) => panic!("accepted {}.{key} {m:?}", path.join(".")),
            Err(e) => {
                let msg = format!("{e:#}");
                assert!(
                    msg.contains(&name),
                    "{}.{} {:?}: {}",
                    path.join("."),
                    key,
                    m,
                    msg
                );
            }
        }
    }
}

/// Physically impossible values in a config file are refused naming the key: zero
/// teeth, a negative bearing stiffness, a bore larger than the root circle, a Newmark
/// step that does not divide the output period.
#[test]
fn physically_impossible_configs_are_refused_naming_the_key() {
    let cases = [
        ("teeth = 55", "teeth = 0", "teeth"),
        (
            "k_xx_mn_per_m = 200.0",
            "k_xx_mn_per_m = -200.0",
            "k_xx_mn_per_m",
        ),
        (
            "bore_radius_mm = 16.0",
            "bore_radius_mm = 80.0",
            "bore_radius_mm",
        ),
        (
            "time_step_s = 0.0",
            "time_step_s = 7.0e-6",
            "simulation.time_step_s",
        ),
    ];
    for (from, to, key) in cases {
        assert!(DEFAULT_TOML.contains(from), "{from}");
        let text = DEFAULT_TOML.replacen(from, to, 1);
        match Config::from_toml(&text, "impossible.toml") {
            Ok(_) => panic!("accepted {to}"),
            Err(e) => {
                let msg = format!("{e:#}");
                assert!(msg.contains(key), "{to}: {msg}");
            }
        }
    }
}

/// Machine names a control request cannot be addressed to: an unknown one is "no
/// simulator", an over-long or empty one is refused naming the flag; nothing runs.
#[test]
fn unknown_empty_and_over_long_machine_names_are_refused() {
    let px = format!("gwprops{}_", std::process::id());
    let long = "m".repeat(300);
    for (name, want) in [
        ("nosuch", "nosuch"),
        ("", "machine"),
        (long.as_str(), "machine"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_gearctl"))
            .args([
                "inject",
                "--machine",
                name,
                "--depth-mm",
                "1.0",
                "--timeout-s",
                "1",
            ])
            .env("GEARWATCH_IOX_PREFIX", &px)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name:?} accepted");
        assert!(err.contains(want), "{name:?}: {err}");
        assert!(!err.contains("panicked"), "{name:?}: {err}");
    }
    let _ = gearwatch::ipc::remove_leftovers(&px);
}
