//! The simulator daemon's core driven in-process (no iceoryx2, no child process): control
//! requests that fail, workers that fail or panic, reloads of bad files.

use super::*;
use crate::worker::WorkerError;
use gearwatch_config::DEFAULT_TOML;
use gearwatch_ipc::control::kind;
use gearwatch_model::gear::CrackSpec;
use gearwatch_model::rotor::SimError;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn settings() -> SimSettings {
    SimSettings {
        frame_samples: 256,
        ..SimSettings::default()
    }
}

/// A config file with `replace` replaced by `by`, in a fresh temporary directory.
fn config_file(tag: &str, replace: &str, by: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gearwatch-simcore-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("gearbox.toml");
    assert!(DEFAULT_TOML.contains(replace), "{replace}");
    std::fs::write(&p, DEFAULT_TOML.replacen(replace, by, 1)).unwrap();
    p
}

/// Polls until the change in preparation has been switched in; its reply.
fn wait_reply(core: &mut SimCore) -> ControlReply {
    let t0 = Instant::now();
    loop {
        if let Some(r) = core.poll() {
            return r;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no reply");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn reply(r: Requested) -> ControlReply {
    match r {
        Requested::Reply(r) => *r,
        Requested::Started => panic!("expected an immediate reply"),
    }
}

#[test]
fn rejected_requests_name_the_field_and_change_nothing() {
    let mut core = SimCore::new(settings()).unwrap();
    let before = core.state().clone();
    let mut bad_crack = ControlRequest::set_crack(&CrackSpec::paper_default(1e-3));
    bad_crack.depth_mm = -1.0;
    let cases = [
        (bad_crack, "depth"),
        (
            ControlRequest::with_value(kind::SET_SPEED, f64::INFINITY),
            "speed_rpm",
        ),
        (ControlRequest::with_value(kind::SET_LOAD, -5.0), "load_nm"),
        (
            ControlRequest::with_value(kind::SET_NOISE, -7000.0),
            "noise_snr_db",
        ),
        (ControlRequest::with_value(99, 0.0), "kind = 99"),
    ];
    for (req, field) in cases {
        let r = reply(core.request(&req));
        assert_eq!(r.ok, 0, "{req:?}");
        assert!(
            r.error_text().contains(field),
            "{field}: {}",
            r.error_text()
        );
        assert!(!core.busy(), "a rejected request starts nothing");
        assert_eq!(core.state(), &before);
    }
}

#[test]
fn a_change_is_prepared_then_switched_in_and_a_second_one_waits() {
    let mut core = SimCore::new(settings()).unwrap();
    let req = ControlRequest::set_crack(&CrackSpec::paper_default(2e-3));
    assert!(matches!(core.request(&req), Requested::Started));
    let busy = reply(core.request(&ControlRequest::with_value(kind::SET_SPEED, 1200.0)));
    assert!(
        busy.error_text().starts_with("busy"),
        "{}",
        busy.error_text()
    );
    core.next_frame();
    let r = wait_reply(&mut core);
    assert_eq!(r.ok, 1, "{}", r.error_text());
    assert_eq!((r.cracked, r.crack_state_id), (1, 1));
    assert_eq!(
        r.applies_from_sample, 256,
        "applies at the next frame boundary"
    );
    assert!((core.state().crack.unwrap().depth - 2e-3).abs() < 1e-12);
}

#[test]
fn a_failed_or_panicked_worker_leaves_the_machine_as_it_was() {
    let mut core = SimCore::new(settings()).unwrap();
    let before = core.state().clone();
    let e = core
        .finish(Err(WorkerError::Panicked("index out of range".into())), 0)
        .unwrap_err();
    assert!(
        e.contains("panicked") && e.contains("index out of range"),
        "{e}"
    );
    let e = core
        .finish(
            Err(WorkerError::Failed(SimError::Invalid("no table".into()))),
            0,
        )
        .unwrap_err();
    assert!(e.contains("no table"), "{e}");
    let bad_sigma = Prepared {
        change: Change::Noise(Some(20.0)),
        table: None,
        sigma: Some(Some(vec![f64::NAN; 8])),
    };
    assert!(core.finish(Ok(bad_sigma), 0).unwrap_err().contains("sigma"));
    assert_eq!(core.state(), &before);
}

#[test]
fn a_bad_noise_level_is_refused_at_start() {
    let s = SimSettings {
        noise_snr_db: Some(-7000.0),
        ..settings()
    };
    let e = SimCore::new(s).err().unwrap().to_string();
    assert!(e.contains("--noise-snr-db -7000"), "{e}");
    let s = SimSettings {
        config: Some(config_file(
            "start",
            "noise_snr_db = 20.0",
            "noise_snr_db = -7000.0",
        )),
        ..settings()
    };
    let e = SimCore::new(s).err().unwrap().to_string();
    assert!(
        e.contains("simulation.noise_snr_db") && e.contains("-7000"),
        "{e}"
    );
}

#[test]
fn a_reload_of_a_bad_file_changes_nothing() {
    let path = config_file("reload", "noise_snr_db = 20.0", "noise_snr_db = 20.0");
    let mut core = SimCore::new(SimSettings {
        config: Some(path.clone()),
        ..settings()
    })
    .unwrap();
    let (cfg, state) = (core.config().clone(), core.state().clone());
    for (text, named) in [
        ("[gears\n", "invalid TOML"),
        (
            &DEFAULT_TOML.replacen("noise_snr_db = 20.0", "noise_snr_db = -7000.0", 1)[..],
            "simulation.noise_snr_db",
        ),
    ] {
        std::fs::write(&path, text).unwrap();
        let e = core.reload().unwrap_err().to_string();
        assert!(e.contains(named) && e.contains("gearbox.toml"), "{e}");
        assert_eq!(core.config(), &cfg);
        assert_eq!(core.state(), &state);
        assert!(!core.busy());
    }
    // A good file with a new SNR queues one change, which is then applied.
    std::fs::write(
        &path,
        DEFAULT_TOML.replacen("noise_snr_db = 20.0", "noise_snr_db = 30.0", 1),
    )
    .unwrap();
    assert_eq!(core.reload().unwrap(), vec![Change::Noise(Some(30.0))]);
    core.poll();
    let t0 = Instant::now();
    while core.busy() || core.state().snr != Some(30.0) {
        core.poll();
        assert!(t0.elapsed() < Duration::from_secs(60), "reload not applied");
        std::thread::sleep(Duration::from_millis(5));
    }
}
