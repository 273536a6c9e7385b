//! A crack already present while the baselines are learnt, revealed by the baselines of
//! two loads (`detect::cross_load`): the default plant (its pitch, profile and runout
//! errors included) at 1000 rpm, learnt at 50 and at 80 N·m with independent noise at
//! 20 dB, healthy and with cracks present from the first revolution. Seeds are fixed.
//! The plant's errors are load-independent here (`load_profile_error_um = [0, 0]`), the
//! check's premise: with the default load-dependent profile deviation the healthy
//! baselines differ as much as a cracked pair's (docs/detector.md, "Known limits").

use gearwatch::cli::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch::config::Config;
use gearwatch::detect::cross_load::{self, CrossLoad, SUSPECT_Z};
use gearwatch::detect::offline::{self, Run};
use gearwatch::detect::reference::reference_for;
use gearwatch::gear::CrackSpec;

/// Learns at 50 and 80 N·m with the crack of `depth_mm` (0: healthy) present from the
/// start, and compares the two baselines.
fn learnt_at_two_loads(depth_mm: f64, noise_seed: u64) -> CrossLoad {
    let mut cfg = Config::embedded();
    cfg.plant.load_profile_error_um = [0.0; 2];
    let base = cfg.offline_setup();
    let crack = (depth_mm > 0.0).then(|| {
        CrackSpec::uniform(
            depth_mm * 1e-3,
            DEFAULT_DIRECTION_DEG.to_radians(),
            DEFAULT_POSITION_DEG.to_radians(),
        )
    });
    let mut baselines = Vec::new();
    let mut reference = None;
    for (k, load) in [50.0, 80.0].into_iter().enumerate() {
        let mut s = base.clone();
        s.gearbox.load_nm = load;
        let run = Run {
            seconds: offline::learning_seconds(&s),
            onset_s: crack.as_ref().map(|_| 0.0),
            crack,
            snr_db: Some(20.0),
            seed: noise_seed + k as u64,
            ..Run::default()
        };
        let (_, mon) = offline::run(&s, &run, None, |_, _, _, _| {}).expect("offline run");
        baselines.push(mon.baseline().cloned().expect("a baseline after learning"));
        if reference.is_none() {
            let ch = s
                .gearbox
                .measurement_channel()
                .expect("measurement channel");
            let point = (s.gearbox.speed_rpm, load);
            reference = Some(reference_for(&s.gearbox, &s.detector, point, ch).expect("reference"));
        }
    }
    let r = reference.expect("reference");
    cross_load::compare(&baselines[0], &baselines[1], &r).expect("comparable baselines")
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_crack_present_while_learning_shows_between_two_loads() {
    let healthy = learnt_at_two_loads(0.0, 21);
    let smaller = learnt_at_two_loads(1.28, 21);
    let cracked = learnt_at_two_loads(2.57, 21);
    println!("healthy: {healthy:?}\n1.28 mm: {smaller:?}\n2.57 mm: {cracked:?}");
    // The loads are the frames' readings (the plant's load fluctuates about its set point).
    for (got, want) in healthy.loads_nm.iter().zip([50.0, 80.0]) {
        assert!((got - want).abs() < 1.0, "loads {:?}", healthy.loads_nm);
    }
    // The evidence grows with the depth.
    assert!(healthy.z < smaller.z && smaller.z < cracked.z);
    assert!(
        !healthy.suspect(),
        "healthy gear taken for a crack: z {:.1} (setpoint {SUSPECT_Z})",
        healthy.z
    );
    assert!(
        cracked.suspect(),
        "2.57 mm crack present while learning not seen: z {:.1} (setpoint {SUSPECT_Z})",
        cracked.z
    );
    // The depth from the difference, scaled to the reference's load: the range holds
    // the truth, and nothing is estimated for the healthy gear.
    assert!(healthy.depth_range_mm.is_none());
    let [lo, hi] = cracked.depth_range_mm.expect("a range for the crack");
    assert!(
        lo <= 2.57 && 2.57 <= hi,
        "range {lo:.2}-{hi:.2} mm for 2.57 mm"
    );
}

/// The monitor past learning reads NOT_OK with the evidence once it is told its
/// baselines hold a crack's signature, ALERT when the evidence is strong and DANGER when
/// the lower end of its depth range passes the setpoint; evidence under the suspect
/// setpoint changes nothing. The records carry the evidence's depth.
#[test]
fn suspect_baselines_turn_no_crack_indication_into_not_ok_or_an_alarm() {
    use gearwatch::bench::steady::SteadyMonitor;
    use gearwatch::detect::cross_load::ALERT_Z;
    use gearwatch::detect::{Event, State};
    let cfg = Config::embedded();
    let danger_mm = cfg.detector.danger_depth_mm;
    let mut s = SteadyMonitor::new(&cfg, 1024).expect("steady state");
    for _ in 0..20 {
        s.frame();
    }
    assert_eq!(s.monitor.status().state, State::Ok);
    let mut out = Vec::new();
    let weak = CrossLoad {
        loads_nm: [50.0, 80.0],
        peak: 2.0,
        median: 0.1,
        spread: 0.4,
        z: SUSPECT_Z - 4.0,
        depth_mm: None,
        depth_range_mm: None,
    };
    s.monitor.set_suspect_baseline(Some(weak), &mut out);
    assert_eq!(s.monitor.status().state, State::Ok);
    assert!(out.is_empty(), "{out:?}");
    let changes = |out: &mut Vec<Event>| -> Vec<_> {
        out.drain(..)
            .filter_map(|e| match e {
                Event::Change(c) => Some(c),
                _ => None,
            })
            .collect()
    };
    // Between the two setpoints: NOT_OK with the reason and the depth range.
    let moderate = CrossLoad {
        z: (SUSPECT_Z + ALERT_Z) / 2.0,
        depth_mm: Some(1.2),
        depth_range_mm: Some([0.8, 2.7]),
        ..weak
    };
    s.monitor.set_suspect_baseline(Some(moderate), &mut out);
    let st = s.monitor.status();
    assert_eq!(st.state, State::NotOk);
    assert_eq!(
        st.reason_code,
        gearwatch::detect::ReasonCode::SuspectBaseline
    );
    assert!(
        st.reason.starts_with(&format!(
            "baseline suspect: the templates learnt at 50.0 and 80.0 N·m differ by a crack's signature (z {:.1}; suspect from {SUSPECT_Z}, ALERT from {ALERT_Z})",
            moderate.z
        )),
        "{}",
        st.reason
    );
    assert!(st.reason.contains("(0.80-2.70 mm deep)"), "{}", st.reason);
    let c = changes(&mut out);
    assert!(
        c.iter().any(|c| c.state == State::NotOk
            && c.estimated_depth_mm == Some(1.2)
            && c.depth_range_mm == Some([0.8, 2.7])),
        "a state change with the evidence's depth: {c:?}"
    );
    // Frames keep being judged; the evidence keeps the state, and its depth is reported.
    for _ in 0..20 {
        s.frame();
    }
    let st = s.monitor.status();
    assert_eq!(st.state, State::NotOk);
    assert_eq!(st.indicators.estimated_depth_mm, Some(1.2));
    // Strong evidence: ALERT; its record carries the depth.
    let strong = CrossLoad {
        z: 47.7,
        depth_mm: Some(2.6),
        depth_range_mm: Some([1.9, 4.1]),
        ..weak
    };
    s.monitor.set_suspect_baseline(Some(strong), &mut out);
    assert_eq!(s.monitor.status().state, State::Alert);
    let c = changes(&mut out);
    assert!(
        c.iter().any(|c| c.state == State::Alert
            && c.estimated_depth_mm == Some(2.6)
            && c.depth_range_mm == Some([1.9, 4.1])),
        "{c:?}"
    );
    // An acknowledgement does not clear it: the baselines still hold the crack.
    s.monitor.acknowledge(&mut out);
    for _ in 0..40 {
        s.frame();
    }
    assert_eq!(s.monitor.status().state, State::Alert);
    // Weaker evidence later (another pair of loads) does not replace it.
    s.monitor.set_suspect_baseline(Some(moderate), &mut out);
    assert_eq!(s.monitor.status().state, State::Alert);
    // A range whose lower end passes the DANGER setpoint: DANGER.
    let deep = CrossLoad {
        z: 80.0,
        depth_mm: Some(3.8),
        depth_range_mm: Some([danger_mm + 0.1, 5.5]),
        ..weak
    };
    s.monitor.set_suspect_baseline(Some(deep), &mut out);
    assert_eq!(s.monitor.status().state, State::Danger);
}
