//! Two installations on one host: the iceoryx2 prefix is a CLI flag
//! (`--iox-prefix`) and a config key (`[ipc] prefix`) as well as
//! `GEARWATCH_IOX_PREFIX`; the flag overrides the key, which overrides the variable.
//! Two simulator + detector pairs serving the same machine name run side by side under
//! two prefixes and do not see each other. A bad prefix is refused, named. Every
//! process is stopped when the test ends.

mod common;

use common::procs::{detector, gearctl_px, prefix, sim};
use std::time::{Duration, Instant};

/// `gearctl [--iox-prefix P] status --machine m1 --json` with `GEARWATCH_IOX_PREFIX=env`,
/// once both daemons answer (30 s at most).
fn status(env: &str, flag: Option<&str>) -> serde_json::Value {
    let mut args = vec![];
    if let Some(p) = flag {
        args.extend(["--iox-prefix", p]);
    }
    args.extend(["status", "--machine", "m1", "--json", "--timeout-s", "2"]);
    let t0 = Instant::now();
    loop {
        let out = gearctl_px(env, &args);
        if out.status.success()
            && let Ok(v) = serde_json::from_slice::<serde_json::Value>(&out.stdout)
            && v["ok"] == true
            && v["detector"]["frames_processed"].as_u64().unwrap_or(0) > 0
        {
            return v;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no status under {flag:?} (env {env}): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn two_prefixes_side_by_side_do_not_meet() {
    let (decoy, a, b) = (prefix(), prefix(), prefix());
    // Installation A by flag (the variable names the decoy and is overridden).
    let _sa = sim(
        &decoy,
        &[
            "--iox-prefix",
            &a,
            "--machine",
            "m1",
            "--pace",
            "2",
            "--seed",
            "11",
        ],
    );
    let _da = detector(&decoy, &["--iox-prefix", &a, "--machine", "m1"]);
    // Installation B by config key (the variable again names the decoy).
    let dir = std::env::temp_dir().join(format!("gearwatch-prefix-{b}"));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("gearbox.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/gearbox.toml"))
        .unwrap();
    std::fs::write(&cfg, format!("{text}\n[ipc]\nprefix = \"{b}\"\n")).unwrap();
    let c = cfg.to_str().unwrap();
    let _sb = sim(
        &decoy,
        &[
            "--config",
            c,
            "--machine",
            "m1",
            "--pace",
            "2",
            "--seed",
            "22",
        ],
    );
    let _db = detector(&decoy, &["--config", c, "--machine", "m1"]);

    let va = status(&decoy, Some(&a));
    let vb = status(&b, None);
    // Two simulators for one machine name, both up: each serves its own prefix.
    assert_eq!(va["machine"], "m1");
    assert_eq!(vb["machine"], "m1");
    // A change under A is not seen under B.
    let out = gearctl_px(
        &decoy,
        &[
            "--iox-prefix",
            &a,
            "inject",
            "--machine",
            "m1",
            "--depth-mm",
            "1.5",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(status(&decoy, Some(&a))["crack"].is_object());
    assert!(status(&b, None)["crack"].is_null(), "B saw A's crack");
    // Nothing runs under the decoy.
    let out = gearctl_px(&decoy, &["machines"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("no gearwatch simulator or detector running"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_prefix_is_refused_and_named() {
    let px = prefix();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gearwatch-sim"))
        .args(["--iox-prefix", "a/b", "--pace", "max"])
        .env("GEARWATCH_IOX_PREFIX", &px)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--iox-prefix") && err.contains("a/b"),
        "{err}"
    );

    let dir = std::env::temp_dir().join(format!("gearwatch-badprefix-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("gearbox.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/gearbox.toml"))
        .unwrap();
    std::fs::write(&cfg, format!("{text}\n[ipc]\nprefix = \"\"\n")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gearwatch-detect"))
        .args(["--config", cfg.to_str().unwrap()])
        .env("GEARWATCH_IOX_PREFIX", &px)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("ipc.prefix"), "{err}");

    let out = gearctl_px(&px, &["--iox-prefix", "", "machines"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--iox-prefix"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
