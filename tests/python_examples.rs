//! The Python examples (`examples/python`, iceoryx2's own bindings 0.10) against the real
//! daemons: `read_frames.py` reads a running simulator's frames; `publish_frames.py`
//! feeds a recording to `gearwatch-detect` at pace 8 with no sequence gap, and at pace 1
//! (with the committed baseline) the detector raises the watched run's ALERT within 5
//! revolutions (the recording of `common::recorded`: a 1.28 mm crack from 12 s of 20).
//!
//! The interpreter is `$GEARWATCH_PYTHON` (`.ci/run` makes a venv with
//! `examples/python/requirements.txt`), else `python3`; without the `iceoryx2` package
//! the test fails saying how to install it. Isolated iceoryx2 prefixes; every process is
//! stopped when the test ends.

mod common;

use common::procs::{detector, prefix, sim};
use common::recorded::{alarm_lines, alert_delay, detector_with_fixture, recorded_run};
use std::process::Command;
use std::time::Duration;

const EXAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python");
const ONSET_S: f64 = 12.0;

fn python() -> String {
    let py = std::env::var("GEARWATCH_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import iceoryx2"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "{py} cannot import iceoryx2: python3 -m venv target/pyenv && target/pyenv/bin/pip install -r examples/python/requirements.txt, then GEARWATCH_PYTHON=target/pyenv/bin/python"
    );
    py
}

fn run_py(px: &str, script: &str, args: &[&str]) -> std::process::Output {
    Command::new(python())
        .arg(format!("{EXAMPLES}/{script}"))
        .args(args)
        .env("GEARWATCH_IOX_PREFIX", px)
        .current_dir(EXAMPLES)
        .output()
        .expect("run python")
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_python_reader_reads_a_running_simulators_frames() {
    let px = prefix();
    let _s = sim(&px, &["--machine", "m1", "--pace", "4"]);
    let out = run_py(
        &px,
        "read_frames.py",
        &["--machine", "m1", "--frames", "20"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(lines.len(), 20, "{text}");
    // The embedded gearbox: 8 channels of 1024 samples at 10 kHz, about 1000 rpm.
    for l in &lines {
        assert!(l.contains("fs 10000 Hz") && l.contains("(8 x 1024)"), "{l}");
        let rpm: f64 = l
            .split("speed ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!((rpm - 1000.0).abs() < 10.0, "{l}");
    }
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_python_publisher_feeds_the_detector_without_a_gap_and_raises_its_alarm() {
    let dir = std::env::temp_dir().join(format!("gearwatch-pyex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.csv");
    let watched = recorded_run(&file, 20.0, ONSET_S);
    let f = file.to_str().unwrap();

    // Pace 8: every frame arrives (the detector logs each sequence gap it sees).
    let px = prefix();
    let det = detector(&px, &["--machine", "m1"]);
    let out = run_py(
        &px,
        "publish_frames.py",
        &[f, "--machine", "m1", "--pace", "8"],
    );
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::thread::sleep(Duration::from_millis(500));
    eprintln!("python publisher at pace 8: {}", said.trim());
    assert!(!det.log().contains("frames lost"), "{}", det.log());
    // Every whole frame of the 20 s recording (196 of 1024 samples at 10 kHz).
    assert!(said.contains("published 196 frames"), "{said}");
    drop(det);

    // Pace 1 with the committed baseline: the watched run's alarm.
    let px = prefix();
    let (det, log) = detector_with_fixture(&px, &dir);
    let out = run_py(
        &px,
        "publish_frames.py",
        &[f, "--machine", "m1", "--pace", "1"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::thread::sleep(Duration::from_secs(2));
    let lines = alarm_lines(&log);
    let (w, p) = (alert_delay(&watched, ONSET_S), alert_delay(&lines, ONSET_S));
    eprintln!(
        "ALERT after 1.28 mm: watched {w:.1} revolutions, fed by the python publisher {p:.1}"
    );
    assert!(
        (p - w).abs() <= 5.0 && p >= 0.0,
        "python-fed {p} against watched {w}: {}",
        det.log()
    );
    drop(det);
    let _ = std::fs::remove_dir_all(&dir);
}
