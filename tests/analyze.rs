//! Recorded data judged offline (`gearctl analyze`), against the detector that watched
//! the original run. The run is the offline plant (deviations, 26 dB noise, seed 41)
//! with the committed healthy baseline loaded, a 1.28 mm crack from 4 s on; it is
//! written as `gearctl record` writes a recording (time, both exact shaft angles per
//! sample, the measurement channel) plus a once-per-revolution tachometer channel on
//! the driving shaft. Checked:
//! - the recording with its angles gives the same alarm lines as the monitor that
//!   watched the run (same states, first ALERT within 5 revolutions);
//! - the angles rebuilt from the tachometer give no false alarm and an ALERT delay
//!   within 10 % (at least one revolution, the decision's step) of the exact angles';
//! - bad recordings are refused with the file and the row or channel named, and
//!   nothing on stdout.

use gearwatch::cli::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch::config::Config;
use gearwatch::detect::offline::{self, Run};
use gearwatch::detect::{EventKind, State, StateChange};
use gearwatch::gear::CrackSpec;
use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/baseline-default-26db-seed11.json"
);
const ONSET_S: f64 = 4.0;
/// The tachometer's pulse rises through 2.5 V at this driving-shaft angle (rad): the
/// key at 0.3 rad, its edge a ramp of 0.05 rad (about 5 samples) to 5 V.
const TACH_AT: f64 = 0.325;

fn key_phasor(driving: f64) -> f64 {
    let p = (driving - 0.3).rem_euclid(TAU);
    if p < 1.0 {
        5.0 * (p / 0.05).min(1.0)
    } else {
        0.0
    }
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearwatch-analyze-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The run written as a recording; the monitor's own alarm lines beside it.
fn recorded_run(path: &Path) -> Vec<StateChange> {
    let cfg = Config::embedded();
    let run = Run {
        seconds: 12.0,
        onset_s: Some(ONSET_S),
        crack: Some(CrackSpec::uniform(
            1.28e-3,
            DEFAULT_DIRECTION_DEG.to_radians(),
            DEFAULT_POSITION_DEG.to_radians(),
        )),
        snr_db: Some(26.0),
        seed: 41,
        ..Run::default()
    };
    let baseline = serde_json::from_str(&std::fs::read_to_string(FIXTURE).unwrap()).unwrap();
    let mut text = format!(
        "time_s,angle_driving_rad,angle_driven_rad,{}_m_s2,tach_v\n",
        cfg.simulation.measurement_channel
    );
    let (o, _) = offline::run(&cfg.offline_setup(), &run, Some(&baseline), |_, f, b, _| {
        for (k, x) in f.samples.iter().enumerate() {
            let _ = writeln!(
                text,
                "{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}",
                b.time[k],
                b.angle[0][k],
                b.angle[1][k],
                *x as f64,
                key_phasor(b.angle[0][k])
            );
        }
    })
    .unwrap();
    std::fs::write(path, text).unwrap();
    o.changes
}

fn analyze(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .arg("analyze")
        .args(args)
        .output()
        .expect("run gearctl")
}

fn lines(out: &std::process::Output) -> Vec<StateChange> {
    assert!(
        out.status.success(),
        "gearctl analyze: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}

fn states(c: &[StateChange]) -> Vec<State> {
    c.iter()
        .filter(|c| c.event == EventKind::StateChange)
        .map(|c| c.state)
        .collect()
}

/// Driven-gear revolutions from the onset to the first alarm line.
fn alert_delay(c: &[StateChange]) -> f64 {
    let cfg = Config::embedded();
    let f2 = cfg.operating.speed_rpm / 60.0 * cfg.gears.driving.teeth as f64
        / cfg.gears.driven.teeth as f64;
    let fs = cfg.simulation.output_rate_hz;
    let first = c
        .iter()
        .find(|c| matches!(c.state, State::Alert | State::Danger))
        .unwrap_or_else(|| panic!("no alarm: {:?}", states(c)));
    (first.sample_index as f64 / fs - ONSET_S) * f2
}

#[test]
fn a_recording_is_judged_as_the_run_it_came_from_with_exact_or_tachometer_angles() {
    let d = dir("roundtrip");
    let file = d.join("run.csv");
    let watched = recorded_run(&file);
    let f = file.to_str().unwrap();
    let exact = lines(&analyze(&[f, "--baseline", FIXTURE]));
    let tach_deg = format!("{}", TACH_AT.to_degrees());
    let tach = lines(&analyze(&[
        f,
        "--baseline",
        FIXTURE,
        "--tach-channel",
        "tach_v",
        "--tach-angle-deg",
        &tach_deg,
    ]));
    let (w, e, t) = (
        alert_delay(&watched),
        alert_delay(&exact),
        alert_delay(&tach),
    );
    eprintln!(
        "ALERT delay after 1.28 mm: watched {w:.1}, recorded angles {e:.1}, tachometer {t:.1} revolutions; states {:?} / {:?} / {:?}",
        states(&watched),
        states(&exact),
        states(&tach)
    );
    assert_eq!(states(&exact), states(&watched));
    assert!((e - w).abs() <= 5.0, "recorded {e} against watched {w}");
    for (name, c) in [("recorded", &exact), ("tachometer", &tach)] {
        let first_alarm = c
            .iter()
            .position(|c| matches!(c.state, State::Alert | State::Danger))
            .unwrap();
        assert!(
            c[first_alarm].sample_index as f64 >= ONSET_S * 10_000.0,
            "{name}: a false alarm before the onset: {:?}",
            c[first_alarm].reason
        );
    }
    assert!(
        (t - e).abs() <= (0.1 * e).max(1.0),
        "tachometer {t} against exact angles {e} revolutions"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_recordings_are_refused_by_file_and_row_or_channel() {
    let d = dir("bad");
    let header = "time_s,angle_driving_rad,angle_driven_rad,driven_node13_x_m_s2,tach_v\n";
    let row = |i: usize, x: &str| {
        format!(
            "{},{},{},{x},{}\n",
            i as f64 * 1e-4,
            i as f64 * 0.01,
            i as f64 * 0.0073,
            if i % 600 < 300 { 5.0 } else { 0.0 }
        )
    };
    let good: String = (0..3000).map(|i| row(i, "0.5")).collect();
    let cases: Vec<(&str, String, Vec<&str>, &str)> = vec![
        (
            "nan.csv",
            format!("{header}{}{}{good}", row(0, "0.5"), row(1, "NaN")),
            vec![],
            "row 3, column \"driven_node13_x_m_s2\": NaN is not a finite number",
        ),
        (
            "short.csv",
            format!("{header}{}0.0001,0.01\n", row(0, "1")),
            vec![],
            "row 3 has 2 fields, the header 5",
        ),
        (
            "time.csv",
            format!("{header}{}{}{}", row(0, "1"), row(2, "1"), row(1, "1")),
            vec![],
            "time_s does not rise at data row 3",
        ),
        (
            "flat-tach.csv",
            format!(
                "{header}{}",
                (0..3000)
                    .map(|i| row(i, "1").replace(",5\n", ",0\n"))
                    .collect::<String>()
            ),
            vec!["--tach-channel", "tach_v"],
            "tachometer channel \"tach_v\": 0 rising crossing(s)",
        ),
        (
            "plain.csv",
            "1.0,2.0\n3.0,4.0\n".to_string(),
            vec![],
            "no time_s column: give the sample rate (--sample-rate-hz)",
        ),
        (
            "run.wav",
            good.clone(),
            vec![],
            "unknown format: the name must end in .csv or .npy",
        ),
    ];
    for (name, text, extra, want) in cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let mut args = vec![p.to_str().unwrap()];
        args.extend(extra);
        let out = analyze(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name} accepted");
        assert!(
            err.contains(p.to_str().unwrap()) && err.contains(want),
            "{name}: {err}"
        );
        assert!(out.stdout.is_empty(), "{name}: printed {:?}", out.stdout);
    }
    let _ = std::fs::remove_dir_all(&d);
}
