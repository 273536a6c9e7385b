//! Frames whose shaft angles come from two once-per-revolution key phasors (the frame
//! header's flag, format 2) judged by the daemon's frame path, against the same frames
//! with the simulator's exact angles. The run: the offline plant (deviations, 26 dB,
//! seed 41) judged with the committed healthy baseline, a 1.28 mm crack from 4 s on
//! (`common::recorded`'s run). Checked: the rebuilt angles at every frame equal the
//! exact ones to 1e-4 rad (modulo whole hunting cycles), and the two monitors, joined
//! at the same frame, give the same alarm lines (states, and instants within one
//! revolution, the decision's step).
//!
//! And with the angles rebuilt from the key phasors the first ALERT comes within 10 %
//! (at least one revolution, the decision's step) of the exact angles' delay, and
//! neither raises an alarm before the onset.

mod common;

use common::recorded::{FIXTURE, alert_delay, crack_run};
use gearwatch::config::Config;
use gearwatch::daemon::frame_path::FramePath;
use gearwatch::detect::baseline::Baseline;
use gearwatch::detect::offline;
use gearwatch::detect::reference::reference_for;
use gearwatch::detect::{Event, Monitor, State, StateChange};
use gearwatch::ipc::{FLAG_ANGLES_FROM_KEY_PHASORS, FORMAT_VERSION, FrameHeader};
use gearwatch::signal::key_phasor::KeyPhasor;
use std::f64::consts::TAU;

const ONSET_S: f64 = 4.0;
/// The key-phasor stream's first frame placed: the frame after the second pulses of
/// both phasors (frame 2 in this run; checked below). The exact-angle stream is joined
/// there too, so that both monitors start their judgement at the same revolution.
const JOIN: usize = 2;
/// The two shafts' keys (driving, driven), as `gearwatch-sim --key-phasors` sends them.
const KEYS: [KeyPhasor; 2] = [KeyPhasor::at(0.3), KeyPhasor::at(5.1)];

/// A frame's header and payload.
type Frame = (FrameHeader, Vec<f32>);

/// The run's frames twice: with exact angles, and with the angle fields NaN and the two
/// key phasors in two more channels. And the alarm lines of the monitor that watched it.
fn frames() -> (Vec<Frame>, Vec<Frame>, Baseline) {
    let cfg = Config::embedded();
    let run = crack_run(14.0, ONSET_S);
    let baseline: Baseline =
        serde_json::from_str(&std::fs::read_to_string(FIXTURE).unwrap()).unwrap();
    let (mut exact, mut keyed) = (Vec::new(), Vec::new());
    let measurement = cfg
        .channel_names()
        .iter()
        .position(|c| *c == cfg.simulation.measurement_channel)
        .unwrap();
    offline::run(&cfg.offline_setup(), &run, Some(&baseline), |_, f, b, _| {
        let nch = b.channels.len();
        let n = f.samples.len();
        let mut h = FrameHeader {
            version: FORMAT_VERSION,
            channels: nch as u32,
            samples: n as u32,
            measurement_channel: measurement as u32,
            sequence: f.sequence,
            first_sample: f.first_sample,
            sample_rate_hz: f.sample_rate_hz,
            speed_rpm: f.speed_rpm,
            load_nm: f.load_nm,
            angle_driving_rad: f.angle_driving_rad,
            angle_driven_rad: f.angle_driven_rad,
            ..Default::default()
        };
        let mut p: Vec<f32> = b.channels.iter().flatten().map(|v| *v as f32).collect();
        // The monitored channel as the monitor got it.
        p[measurement * n..(measurement + 1) * n].copy_from_slice(f.samples);
        exact.push((h, p.clone()));
        for (s, key) in KEYS.iter().enumerate() {
            p.extend(b.angle[s].iter().map(|a| key.volts_at(*a) as f32));
        }
        h.channels = nch as u32 + 2;
        h.flags = FLAG_ANGLES_FROM_KEY_PHASORS;
        h.tach_channel_driving = nch as u32;
        h.tach_channel_driven = nch as u32 + 1;
        h.tach_threshold = KEYS[0].threshold();
        h.tach_angle_driving_rad = KEYS[0].crossing_rad();
        h.tach_angle_driven_rad = KEYS[1].crossing_rad();
        (h.angle_driving_rad, h.angle_driven_rad) = (f64::NAN, f64::NAN);
        keyed.push((h, p));
    })
    .unwrap();
    (exact, keyed, baseline)
}

/// The alarm lines of a daemon's frame path fed `frames` (the reference built when the
/// monitor asks, at the committed baseline's point, the baseline given with it).
fn judged(frames: &[Frame], baseline: &Baseline) -> Vec<StateChange> {
    judged_by(frames, baseline).0
}

/// [`judged`], and the frame path that judged them.
fn judged_by(frames: &[Frame], baseline: &Baseline) -> (Vec<StateChange>, FramePath) {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
    let mut path = FramePath::new(Monitor::new("m1", cfg.detector.clone()), None, teeth);
    let mut out = Vec::new();
    for (h, p) in frames {
        path.on_frame(h, p, 0);
        if path.monitor.wanted_reference().is_some() {
            // At the stored baseline's own point, as the daemon builds it when the
            // baseline serves (its template is of the residual against that reference).
            let at = (baseline.speed_rpm, baseline.load_nm);
            let r = reference_for(&gb, &cfg.detector, at, path.last_channel).unwrap();
            path.monitor.set_reference(r, Some(baseline.clone()));
        }
        for e in path.events.drain(..) {
            if let Event::Change(c) = e {
                out.push(*c);
            }
        }
    }
    (out, path)
}

fn alarms_before(c: &[StateChange], onset_s: f64) -> usize {
    let fs = Config::embedded().simulation.output_rate_hz;
    c.iter()
        .filter(|c| matches!(c.state, State::Alert | State::Danger))
        .filter(|c| (c.sample_index as f64) < onset_s * fs)
        .count()
}

#[test]
fn key_phasor_angles_judge_as_the_exact_ones() {
    use gearwatch::detect::tach_stream::KeyAngles;
    let (exact, keyed, baseline) = frames();
    // The angles themselves, and the first frame placed.
    let mut keys = KeyAngles::new([55, 75]);
    let (mut first, mut worst) = (None, 0.0_f64);
    for (h, p) in &keyed {
        let kf = h.key_frame(p, h.measurement_channel as usize).unwrap();
        keys.push(&kf, |f| {
            first.get_or_insert(f.sequence);
            let e = &exact[f.sequence as usize].0;
            for (a, b, turns) in [
                (f.angle_driving_rad, e.angle_driving_rad, 15.0),
                (f.angle_driven_rad, e.angle_driven_rad, 11.0),
            ] {
                let c = (b - a) / (TAU * turns);
                worst = worst.max((b - a - TAU * turns * c.round()).abs());
            }
        })
        .unwrap();
    }
    eprintln!("first frame placed {first:?}; worst angle error {worst:.2e} rad");
    assert_eq!(first, Some(JOIN as u64));
    assert!(worst < 1e-4, "worst angle error {worst:e} rad");

    let (e, k) = (judged(&exact[JOIN..], &baseline), judged(&keyed, &baseline));
    let lines = |c: &[StateChange]| {
        c.iter()
            .map(|c| (c.state, c.sample_index))
            .collect::<Vec<_>>()
    };
    eprintln!(
        "alarm lines (state, sample):\n  exact angles: {:?}\n  key phasors:  {:?}\n  first alarm after the onset (revolutions): {:.1} / {:.1}; alarms before it: {} / {}",
        lines(&e),
        lines(&k),
        alert_delay(&e, ONSET_S),
        alert_delay(&k, ONSET_S),
        alarms_before(&e, ONSET_S),
        alarms_before(&k, ONSET_S)
    );
    let (de, dk) = (alert_delay(&e, ONSET_S), alert_delay(&k, ONSET_S));
    assert_eq!(alarms_before(&e, ONSET_S), 0, "exact: {:?}", lines(&e));
    assert_eq!(
        alarms_before(&k, ONSET_S),
        0,
        "key phasors: {:?}",
        lines(&k)
    );
    assert!(
        (dk - de).abs() <= (0.1 * de).max(1.0),
        "key phasors {dk:.1} against exact angles {de:.1} revolutions"
    );
    let rev = Config::embedded().simulation.output_rate_hz * 60.0 / 1000.0 * 75.0 / 55.0;
    assert_eq!(e.len(), k.len(), "{:?} / {:?}", lines(&e), lines(&k));
    for (a, b) in e.iter().zip(&k) {
        assert_eq!(a.state, b.state, "{:?} / {:?}", lines(&e), lines(&k));
        assert!(
            (a.sample_index as f64 - b.sample_index as f64).abs() <= rev,
            "{:?} / {:?}",
            lines(&e),
            lines(&k)
        );
    }
}

/// The real daemons: `gearwatch-sim --key-phasors` (angle fields NaN, two key channels)
/// into `gearwatch-detect` with the committed baseline. The detector judges the healthy
/// machine OK with no alarm for 20 s of signal, then raises ALERT on an injected 1.28 mm
/// crack. Isolated iceoryx2 prefix; every process is stopped when the test ends.
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_live_detector_judges_a_simulator_sending_key_phasors() {
    live(&["--key-phasors"]);
}

/// The same with `--key-phasors --one-key-phasor`: the driven shaft's key alone (the
/// header's one-key-phasor flag); the detector finds the hunting cycle's revolution
/// from the committed baseline's template before it judges.
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_live_detector_judges_a_simulator_sending_one_key_phasor() {
    live(&["--key-phasors", "--one-key-phasor"]);
}

/// The live run with the simulator's key-phasor flags `keys`.
fn live(keys: &[&str]) {
    use common::procs::{gearctl_px, prefix, sim, status_json, wait_status};
    use common::recorded::{alarm_lines, detector_with_fixture};
    use std::time::Duration;
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-keys-{px}-{}", keys.len()));
    std::fs::create_dir_all(&dir).unwrap();
    let (det, log) = detector_with_fixture(&px, &dir);
    // The fixture's noise: 26 dB, seed 11.
    let mut args = vec![
        "--machine",
        "m1",
        "--pace",
        "4",
        "--noise-snr-db",
        "26",
        "--seed",
        "11",
    ];
    args.extend_from_slice(keys);
    let _sim = sim(&px, &args);
    let wait_for = |what: &str, within: Duration, ok: &dyn Fn(&serde_json::Value) -> bool| {
        wait_status(
            &px,
            "m1",
            &det,
            what,
            (within, Duration::from_millis(200)),
            ok,
        )
    };
    let judging = |s: &serde_json::Value| s["detector"]["state"] == "OK";
    wait_for("m1 judged OK", Duration::from_secs(120), &judging);
    let revs = |s: &serde_json::Value| s["detector"]["revolutions"].as_u64().unwrap_or(0);
    let r0 = revs(&status_json(&px, "m1"));
    // 20 s of signal (5 s at pace 4), about 240 driven revolutions.
    wait_for("240 more revolutions", Duration::from_secs(60), &|s| {
        revs(s) >= r0 + 240
    });
    let healthy = alarm_lines(&log);
    assert!(
        healthy
            .iter()
            .all(|c| !matches!(c.state, State::Alert | State::Danger)),
        "an alarm on the healthy machine: {:?}",
        healthy
            .iter()
            .map(|c| (c.state, &c.reason))
            .collect::<Vec<_>>()
    );
    let out = gearctl_px(&px, &["inject", "--machine", "m1", "--depth-mm", "1.28"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    wait_for("ALERT after the crack", Duration::from_secs(60), &|s| {
        s["detector"]["state"] == "ALERT" || s["detector"]["state"] == "DANGER"
    });
    let lines = alarm_lines(&log);
    eprintln!(
        "key-phasor frames, live: {:?}",
        lines
            .iter()
            .map(|c| (c.state, &c.reason))
            .collect::<Vec<_>>()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The key-phasor frames with the driven shaft's key alone (the driving key's channel
/// dropped, the one-key-phasor flag set), and without the frames in `drop`.
fn one_key(keyed: &[Frame], drop: std::ops::Range<u64>) -> Vec<Frame> {
    use gearwatch::ipc::FLAG_ONE_KEY_PHASOR;
    keyed
        .iter()
        .filter(|(h, _)| !drop.contains(&h.sequence))
        .map(|(h, p)| {
            let (s, nch) = (h.samples as usize, h.channels as usize - 2);
            let mut p = p.clone();
            // The driving key's channel (nch) removed; the driven key moves to nch.
            p.drain(nch * s..(nch + 1) * s);
            let mut h = *h;
            h.channels = nch as u32 + 1;
            h.flags |= FLAG_ONE_KEY_PHASOR;
            h.tach_channel_driving = u32::MAX;
            h.tach_channel_driven = nch as u32;
            h.tach_angle_driving_rad = f64::NAN;
            (h, p)
        })
        .collect()
}

/// One key phasor, on the driven shaft: its pulse count cannot tell which revolution
/// of the hunting cycle (11 at 55/75) the gear is in, and starts again after a lost
/// frame. The monitor finds it by matching revolutions to the baseline's template
/// (`detect::hunting`): the offset it keeps is the true one (the exact angles' turns
/// less the rebuilt ones), after the stream's start and again after a gap; no alarm
/// before the onset; the first ALERT within 10 % (at least one revolution) of the exact
/// angles' on the same frames.
#[test]
fn one_key_phasor_finds_the_hunting_cycle_and_judges_as_the_exact_angles() {
    use gearwatch::detect::tach_stream::KeyAngles;
    let (exact, keyed, baseline) = frames();
    // A lost frame at 0.3 s (frame 3): the key's count starts again after it, and the
    // judgement resumes (the search, then the averages) well before the onset.
    let gap = 3..4;
    let one = one_key(&keyed, gap.clone());
    let cfg = Config::embedded();
    let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
    let hunting = 11;
    // The true offset after the gap: the exact driven turns less the rebuilt ones.
    let mut keys = KeyAngles::new(teeth);
    let mut turns = Vec::new();
    for (h, p) in &one {
        let kf = h.key_frame(p, h.measurement_channel as usize).unwrap();
        keys.push(&kf, |f| {
            assert!(!f.hunting_known);
            let e = &exact[f.sequence as usize].0;
            let k = ((e.angle_driven_rad - f.angle_driven_rad) / TAU).round();
            assert!(
                (e.angle_driven_rad - f.angle_driven_rad - TAU * k).abs() < 1e-4,
                "driven angle off by {} rad",
                e.angle_driven_rad - f.angle_driven_rad - TAU * k
            );
            // The driving angle: the driven one through the teeth, the mesh phase exact.
            let mesh = |a: f64| (a * teeth[0] as f64).rem_euclid(TAU);
            let d = (mesh(e.angle_driving_rad) - mesh(f.angle_driving_rad)).abs();
            assert!(d.min(TAU - d) < 2e-3, "mesh phase off by {d} rad");
            turns.push((f.sequence, (k as i64).rem_euclid(hunting)));
        })
        .unwrap();
    }
    let before: Vec<i64> = turns
        .iter()
        .filter(|t| t.0 < gap.start)
        .map(|t| t.1)
        .collect();
    let after: Vec<i64> = turns
        .iter()
        .filter(|t| t.0 >= gap.end)
        .map(|t| t.1)
        .collect();
    eprintln!(
        "true offsets: before the gap {:?}, after {:?}",
        before.first(),
        after.first()
    );
    assert!(before.windows(2).all(|w| w[0] == w[1]) && after.windows(2).all(|w| w[0] == w[1]));
    // The search after the gap has something to find (the count restarted elsewhere).
    assert_ne!(
        after[0], 0,
        "the count restarted at the true turn: nothing to find"
    );

    let exact_gap: Vec<Frame> = exact[JOIN..]
        .iter()
        .filter(|(h, _)| !gap.contains(&h.sequence))
        .cloned()
        .collect();
    let e = judged(&exact_gap, &baseline);
    let (k, path) = judged_by(&one, &baseline);
    let found = path.monitor.hunting_offset();
    if let Some(s) = path.monitor.hunting_search() {
        eprintln!(
            "hunting search: offset {}, misfit over the runner-up's {:.3}, {} revolutions",
            s.0, s.1, s.2
        );
        assert!(s.2 <= hunting as usize, "{s:?}");
    }
    let lines = |c: &[StateChange]| {
        c.iter()
            .map(|c| (c.state, c.sample_index))
            .collect::<Vec<_>>()
    };
    let (de, dk) = (alert_delay(&e, ONSET_S), alert_delay(&k, ONSET_S));
    eprintln!(
        "one key phasor: offset found {found:?} (true {}); first alarm after the onset {dk:.1} revolutions (exact angles {de:.1}); alarm lines {:?}",
        after[0],
        lines(&k)
    );
    assert_eq!(found, Some(after[0]));
    assert_eq!(alarms_before(&e, ONSET_S), 0, "exact: {:?}", lines(&e));
    assert_eq!(alarms_before(&k, ONSET_S), 0, "one key: {:?}", lines(&k));
    assert!(
        (dk - de).abs() <= (0.1 * de).max(1.0),
        "one key phasor {dk:.1} against exact angles {de:.1} revolutions"
    );
}
