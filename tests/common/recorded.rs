//! A simulated run written as a recording, for the tests of recorded data in
//! (`gearctl analyze`, `gearctl replay`): the offline plant (deviations, 26 dB noise,
//! seed 41) with the committed healthy baseline loaded and a 1.28 mm crack from
//! `onset_s` on, written as `gearctl record` writes a recording (time, both exact shaft
//! angles per sample, the measurement channel) plus a once-per-revolution tachometer
//! channel `tach_v` on the driving shaft.

use gearwatch::cli::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch::config::Config;
use gearwatch::detect::offline::{self, Run};
use gearwatch::detect::{State, StateChange};
use gearwatch::gear::CrackSpec;
use gearwatch::signal::key_phasor::KeyPhasor;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The healthy baseline at the embedded defaults (26 dB, seed 11).
pub const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/baseline-default-26db-seed11.json"
);
/// The recording's tachometer: a key on the driving shaft whose 0.05 rad edge to 5 V
/// starts at 0.3 rad.
pub const TACH: KeyPhasor = KeyPhasor::at(0.3);
/// The driving-shaft angle at which its pulse rises through 2.5 V (rad).
pub const TACH_AT: f64 = TACH.crossing_rad();

/// The run `recorded_run` records: the offline plant (26 dB, seed 41) with a 1.28 mm
/// crack from `onset_s` on, for `seconds`.
pub fn crack_run(seconds: f64, onset_s: f64) -> Run {
    Run {
        seconds,
        onset_s: Some(onset_s),
        crack: Some(CrackSpec::uniform(
            1.28e-3,
            DEFAULT_DIRECTION_DEG.to_radians(),
            DEFAULT_POSITION_DEG.to_radians(),
        )),
        snr_db: Some(26.0),
        seed: 41,
        ..Run::default()
    }
}

/// `seconds` of the run written to `path` (CSV); the alarm lines of the monitor that
/// watched it.
pub fn recorded_run(path: &Path, seconds: f64, onset_s: f64) -> Vec<StateChange> {
    let cfg = Config::embedded();
    let run = crack_run(seconds, onset_s);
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
                TACH.volts_at(b.angle[0][k])
            );
        }
    })
    .unwrap();
    std::fs::write(path, text).unwrap();
    o.changes
}

/// Driven-gear revolutions from `onset_s` to the first alarm line.
pub fn alert_delay(c: &[StateChange], onset_s: f64) -> f64 {
    let cfg = Config::embedded();
    let f2 = cfg.operating.speed_rpm / 60.0 * cfg.gears.driving.teeth as f64
        / cfg.gears.driven.teeth as f64;
    let fs = cfg.simulation.output_rate_hz;
    let first = c
        .iter()
        .find(|c| matches!(c.state, State::Alert | State::Danger))
        .unwrap_or_else(|| {
            panic!(
                "no alarm: {:?}",
                c.iter().map(|c| c.state).collect::<Vec<_>>()
            )
        });
    (first.sample_index as f64 / fs - onset_s) * f2
}

/// A detector for machine `m1` under `px` that judges with the committed baseline (a
/// copy in `dir`: the detector may save what it learns into its baseline file) and
/// writes its alarm log into `dir`; the process and the log's path.
pub fn detector_with_fixture(px: &str, dir: &Path) -> (super::procs::Proc, PathBuf) {
    detector_with_fixture_and(px, dir, &[])
}

/// [`detector_with_fixture`] with more arguments (`--config FILE`, ...).
#[allow(dead_code)]
pub fn detector_with_fixture_and(
    px: &str,
    dir: &Path,
    more: &[&str],
) -> (super::procs::Proc, PathBuf) {
    let log = dir.join("alarms.jsonl");
    let stored = dir.join("baseline.json");
    std::fs::copy(FIXTURE, &stored).unwrap();
    let mut args = vec![
        "--machine",
        "m1",
        "--alarm-log",
        log.to_str().unwrap(),
        "--baseline",
        stored.to_str().unwrap(),
    ];
    args.extend_from_slice(more);
    let det = super::procs::detector(px, &args);
    (det, log)
}

/// `gearctl replay FILE --machine MACHINE --pace 1` under `px`, running.
#[allow(dead_code)]
pub fn replay_into(px: &str, file: &Path, machine: &str) -> super::procs::Proc {
    super::procs::gearctl_child(
        px,
        &[
            "replay",
            file.to_str().unwrap(),
            "--machine",
            machine,
            "--pace",
            "1",
        ],
    )
}

/// The alarm log's lines.
pub fn alarm_lines(log: &Path) -> Vec<StateChange> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}
