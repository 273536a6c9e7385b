//! The alarm log on a device that cannot take it: the detector's
//! `--alarm-log` is a symlink to /dev/full (writes fail with ENOSPC, as on a full disk;
//! chmod would not stop root). The detector keeps monitoring, says so in its log and its
//! status at once, publishes the alarms anyway, and when the path leads to a writable
//! file again it writes the kept lines there, in order, whole. Isolated iceoryx2 prefix;
//! every process is stopped when the test ends.

mod common;

use common::procs::{detector, gearctl_child_to, gearctl_px, prefix, sim};
use std::time::{Duration, Instant};

fn status(px: &str) -> serde_json::Value {
    let out = gearctl_px(
        px,
        &["status", "--machine", "m1", "--json", "--timeout-s", "5"],
    );
    serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null)
}

fn wait<T>(within: Duration, what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(t0.elapsed() < within, "{what}: not within {within:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn json_lines(p: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l)
                .unwrap_or_else(|e| panic!("torn {l:?}: {e}"));
            l.to_string()
        })
        .collect()
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn alarms_wait_in_memory_while_the_log_cannot_be_written() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-disk-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (link, real, follow) = (
        dir.join("alarms.jsonl"),
        dir.join("real.jsonl"),
        dir.join("follow.jsonl"),
    );
    std::os::unix::fs::symlink("/dev/full", &link).unwrap();
    let mut det = detector(
        &px,
        &["--machine", "m1", "--alarm-log", link.to_str().unwrap()],
    );
    let _s = sim(&px, &["--machine", "m1", "--pace", "max"]);
    let _f = gearctl_child_to(
        &px,
        &["alarms", "--machine", "m1", "--follow", "--json"],
        &follow,
    );

    // Learning ends (NOT_OK -> OK): that line cannot be written.
    let v = wait(
        Duration::from_secs(240),
        "the log failure in the status",
        || {
            let v = status(&px);
            (v["detector"]["state"] == "OK" && v["detector"]["alarm_log_error"].is_string())
                .then_some(v)
        },
    );
    let err = v["detector"]["alarm_log_error"].as_str().unwrap();
    assert!(err.contains("alarms.jsonl"), "{err}");
    assert!(
        v["detector"]["alarm_lines_unwritten"].as_u64() >= Some(1),
        "{v}"
    );
    assert!(
        det.log().contains("cannot write the alarm log"),
        "{}",
        det.log()
    );
    // An alarm while the log is full: published, kept.
    let out = gearctl_px(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
    assert!(out.status.success());
    let published = wait(Duration::from_secs(60), "the alarm on the service", || {
        let l = json_lines(&follow);
        l.iter()
            .any(|x| x.contains("\"ALERT\"") || x.contains("\"DANGER\""))
            .then_some(l)
    });
    assert!(det.0.try_wait().unwrap().is_none(), "detector exited");

    // The path leads to a writable file again: the kept lines land there, in order.
    std::fs::remove_file(&link).unwrap();
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let written = wait(Duration::from_secs(10), "the kept lines written", || {
        let l = json_lines(&real);
        (l.len() >= published.len()).then_some(l)
    });
    assert_eq!(
        &written[..published.len()],
        &published[..],
        "order or content differs"
    );
    let v = status(&px);
    assert!(v["detector"]["alarm_log_error"].is_null(), "{v}");
    assert_eq!(
        v["detector"]["alarm_lines_unwritten"].as_u64(),
        Some(0),
        "{v}"
    );
    assert!(det.log().contains("can be written again"), "{}", det.log());
    eprintln!(
        "{} alarm lines kept while the log was full, written in order once it was not",
        published.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
