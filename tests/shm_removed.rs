//! Shared memory removed underneath running daemons: with a simulator and a
//! detector running, the prefix's files in /dev/shm are deleted (what systemd's
//! `RemoveIPC=yes` or a cleanup script does). Both daemons notice within their 2 s
//! check, recreate their services in place and carry on: within 10 s `gearctl status`
//! answers for both, the detector counts new frames, and a crack injection is accepted
//! and applied. Isolated iceoryx2 prefix; every process is stopped when the test ends.

mod common;

use common::procs::{detector, gearctl_px, prefix, sim};
use std::time::{Duration, Instant};

/// `gearctl status --json` of machine m1, or `None` while it does not answer.
fn status(px: &str) -> Option<serde_json::Value> {
    let out = gearctl_px(
        px,
        &["status", "--machine", "m1", "--json", "--timeout-s", "1"],
    );
    if !out.status.success() {
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    (v["ok"] == true).then_some(v)
}

fn frames_processed(v: &serde_json::Value) -> Option<u64> {
    v["detector"]["frames_processed"].as_u64()
}

/// Deletes every file of prefix `px` in /dev/shm; how many.
fn remove_shm(px: &str) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir("/dev/shm").expect("/dev/shm").flatten() {
        if e.file_name().to_string_lossy().starts_with(px) && std::fs::remove_file(e.path()).is_ok()
        {
            n += 1;
        }
    }
    n
}

#[test]
fn daemons_recreate_services_removed_underneath_them() {
    let px = prefix();
    let mut s = sim(&px, &["--machine", "m1", "--pace", "4"]);
    let mut d = detector(&px, &["--machine", "m1"]);
    // Both up, the detector reading frames.
    let t0 = Instant::now();
    let before = loop {
        if let Some(n) = status(&px).as_ref().and_then(frames_processed)
            && n > 5
        {
            break n;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "daemons did not come up"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    let removed = remove_shm(&px);
    assert!(removed > 5, "only {removed} files of {px} in /dev/shm");
    let gone = Instant::now();

    // Within 10 s: both answer again and the detector counts frames it did not have.
    let back = loop {
        let v = status(&px);
        if let Some(n) = v.as_ref().and_then(frames_processed)
            && n > before + 10
        {
            break v.unwrap();
        }
        assert!(
            gone.elapsed() < Duration::from_secs(10),
            "not back within 10 s: {v:?}\nsimulator: {}\ndetector: {}",
            s.log(),
            d.log()
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    let took = gone.elapsed();
    assert!(back["detector"]["machine"] == "m1", "{back}");

    // Control is back: an injection is accepted and applied.
    let out = gearctl_px(&px, &["inject", "--machine", "m1", "--depth-mm", "1.0"]);
    assert!(
        out.status.success(),
        "inject after recreation: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = status(&px).expect("status after the injection");
    assert!(v["crack"].is_object(), "crack not applied: {v}");

    // Both said what happened, and neither exited.
    for (p, who) in [(&s, "simulator"), (&d, "detector")] {
        let log = p.log();
        assert!(
            log.contains("removed underneath") && log.contains("recreated"),
            "{who} log: {log}"
        );
    }
    assert!(s.0.try_wait().unwrap().is_none(), "simulator exited");
    assert!(d.0.try_wait().unwrap().is_none(), "detector exited");
    eprintln!("control and monitoring back {took:?} after the files were removed");
}
