//! Recorded data judged offline (`gearctl analyze`), against the detector that watched
//! the original run (`common::recorded`: the offline plant with the committed baseline,
//! a 1.28 mm crack from 4 s on, written as `gearctl record` writes it, with a
//! tachometer channel). Checked:
//! - the recording with its angles gives the same alarm lines as the monitor that
//!   watched the run (same states, first ALERT within 5 revolutions);
//! - the angles rebuilt from the tachometer give no false alarm and an ALERT delay
//!   within 10 % (at least one revolution, the decision's step) of the exact angles';
//! - the same channel and tachometer written as a float WAV give the same ALERT delay
//!   (within 10 %) and no false alarm;
//! - bad recordings are refused with the file and the row or channel named, and
//!   nothing on stdout.

mod common;

use common::recorded::{FIXTURE, TACH_AT, alert_delay, recorded_run};
use gearwatch::detect::{EventKind, State, StateChange};
use std::path::PathBuf;
use std::process::Command;

const ONSET_S: f64 = 4.0;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearwatch-analyze-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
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

#[test]
fn a_recording_is_judged_as_the_run_it_came_from_with_exact_or_tachometer_angles() {
    let d = dir("roundtrip");
    let file = d.join("run.csv");
    let watched = recorded_run(&file, 12.0, ONSET_S);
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
        alert_delay(&watched, ONSET_S),
        alert_delay(&exact, ONSET_S),
        alert_delay(&tach, ONSET_S),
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
    // The same channel and tachometer as a float WAV (what a sound card or a DAQ front
    // end writes): no angles, no names, the rate in the header.
    let rec = gearwatch::recording::Recording::load(&file, None).unwrap();
    let m = gearwatch::config::Config::embedded()
        .simulation
        .measurement_channel;
    let (x, k) = (rec.channel(&m).unwrap(), rec.channel("tach_v").unwrap());
    let wav = d.join("run.wav");
    let mut w = hound::WavWriter::create(
        &wav,
        hound::WavSpec {
            channels: 2,
            sample_rate: rec.sample_rate_hz as u32,
            bits_per_sample: 32,
            sample_format: hound::SampleFormat::Float,
        },
    )
    .unwrap();
    for (a, b) in x.values.iter().zip(&k.values) {
        w.write_sample(*a as f32).unwrap();
        w.write_sample(*b as f32).unwrap();
    }
    w.finalize().unwrap();
    let from_wav = lines(&analyze(&[
        wav.to_str().unwrap(),
        "--baseline",
        FIXTURE,
        "--channel",
        "ch0",
        "--tach-channel",
        "ch1",
        "--tach-angle-deg",
        &tach_deg,
    ]));
    let v = alert_delay(&from_wav, ONSET_S);
    eprintln!("WAV with the tachometer: ALERT {v:.1} revolutions after the onset");
    let first = from_wav
        .iter()
        .position(|c| matches!(c.state, State::Alert | State::Danger))
        .expect("the WAV's crack is alarmed");
    assert!(
        from_wav[first].sample_index as f64 >= ONSET_S * 10_000.0,
        "WAV: a false alarm before the onset: {:?}",
        from_wav[first].reason
    );
    assert!(
        (v - t).abs() <= (0.1 * t).max(1.0),
        "WAV {v} against the CSV's tachometer angles {t} revolutions"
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
            "run.mp3",
            good.clone(),
            vec![],
            "unknown format: the name must end in .csv, .npy or .wav",
        ),
        ("run.wav", good.clone(), vec![], "not a WAV file"),
        (
            "scaled.csv",
            good.clone(),
            vec!["--full-scale-m-s2", "10"],
            "applies to WAV files only",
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
