//! Bad input to the running daemons, with the real binaries: a noise level out of range
//! (flag, config file, config reloaded by SIGHUP) is refused with a message naming the
//! value, and a SIGHUP with a bad config file leaves a running simulator up and
//! unchanged. Each test has its own iceoryx2 prefix; every process started is stopped.

mod common;

use common::procs::{prefix, sim, status_json as status, wait_exit};
use gearwatch::config::DEFAULT_TOML;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn config_with(tag: &str, from: &str, to: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gearwatch-badinput-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("gearbox.toml");
    assert!(DEFAULT_TOML.contains(from));
    std::fs::write(&p, DEFAULT_TOML.replacen(from, to, 1)).unwrap();
    p
}

#[test]
fn a_noise_level_out_of_range_is_refused_naming_the_value() {
    let px = prefix();
    let mut s = sim(&px, &["--noise-snr-db", "-7000", "--machine", "n1"]);
    let st = wait_exit(&mut s, Duration::from_secs(60)).expect("the simulator must refuse");
    assert!(!st.success());
    let log = s.log();
    assert!(log.contains("--noise-snr-db -7000"), "{log}");

    let cfg = config_with("start", "noise_snr_db = 20.0", "noise_snr_db = -7000.0");
    let mut s = sim(&px, &["--config", cfg.to_str().unwrap(), "--machine", "n2"]);
    let st = wait_exit(&mut s, Duration::from_secs(60)).expect("the simulator must refuse");
    assert!(!st.success());
    let log = s.log();
    assert!(
        log.contains("simulation.noise_snr_db") && log.contains("-7000"),
        "{log}"
    );
}

#[test]
fn sighup_with_a_bad_config_keeps_the_simulator_up_and_unchanged() {
    let px = prefix();
    let cfg = config_with("hup", "noise_snr_db = 20.0", "noise_snr_db = 20.0");
    let s = sim(
        &px,
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--machine",
            "hup",
            "--pace",
            "4",
            "--ideal",
        ],
    );
    let before = status(&px, "hup");
    for (text, named) in [
        (
            DEFAULT_TOML.replacen("noise_snr_db = 20.0", "noise_snr_db = -7000.0", 1),
            "simulation.noise_snr_db",
        ),
        ("[gears\n".to_string(), "invalid TOML"),
    ] {
        std::fs::write(&cfg, text).unwrap();
        // SAFETY: signalling our own child process.
        unsafe { libc::kill(s.0.id() as i32, libc::SIGHUP) };
        let t0 = Instant::now();
        while !s.log().contains(named) {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "no refusal logged:\n{}",
                s.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let after = status(&px, "hup");
        for k in ["noise_snr_db", "speed_rpm", "crack_state_id"] {
            assert_eq!(after[k], before[k], "{k} changed");
        }
        assert!(
            after["frames_published"].as_u64() > before["frames_published"].as_u64(),
            "still publishing"
        );
    }
    assert!(s.log().contains("config not reloaded"), "{}", s.log());
}
