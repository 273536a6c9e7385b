//! Every channel of a machine judged on its own (`gearwatch-detect --channel all`, the
//! real binaries): each of the gearbox's channels learns its own baseline (saved to its
//! own file) and judges; the status (JSON and the operator's text) lists every channel
//! and leads with the one in the worst state; each channel's decision is set for its
//! share of the machine's false-alarm budget; an injected crack raises alarm lines
//! that name their channel. Isolated iceoryx2 prefix; every process is stopped when
//! the test ends.

mod common;

use common::json_lines as lines;
use common::procs::{detector, gearctl_px, prefix, sim, status_json, wait_exit, wait_status};
use gearwatch::config::Config;
use std::collections::BTreeSet;
use std::time::Duration;

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn every_channel_learns_judges_and_alarms_on_its_own() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-allch-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("alarms.jsonl");
    let base = dir.join("baseline.json");
    let names: BTreeSet<String> = Config::embedded().channel_names().into_iter().collect();
    assert!(names.len() > 1, "{names:?}");
    let mut det = detector(
        &px,
        &[
            "--machine",
            "m1",
            "--channel",
            "all",
            "--alarm-log",
            log.to_str().unwrap(),
            "--baseline",
            base.to_str().unwrap(),
        ],
    );
    let _s = sim(&px, &["--machine", "m1", "--pace", "max"]);
    let learnt = wait_status(
        &px,
        "m1",
        &det,
        "every channel judging with its own baseline",
        (Duration::from_secs(300), Duration::from_millis(500)),
        &|s| {
            let ch = s["detector"]["channels"].as_array();
            ch.is_some_and(|c| {
                c.len() == names.len()
                    && c.iter().all(|c| {
                        c["state"] == "OK" && c["baseline_origin_code"] == "learnt_this_run"
                    })
            })
        },
    );
    let d = &learnt["detector"];
    let listed: BTreeSet<String> = d["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["channel"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(listed, names, "{d}");
    assert!(names.contains(d["channel"].as_str().unwrap_or("")), "{d}");
    // The operator's status lists every channel.
    let out = gearctl_px(&px, &["status", "--machine", "m1"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!("{} channels judged", names.len())),
        "{text}"
    );
    for n in &names {
        assert!(text.contains(n.as_str()), "{n} not in the status: {text}");
    }
    // One false alarm per machine-year (the embedded default) shared by the channels.
    let per = d["false_alarm_rate"]["false_alarms_per_year"]
        .as_f64()
        .unwrap();
    assert!(
        (per - 1.0 / names.len() as f64).abs() < 1e-12,
        "each channel's design rate {per}: {d}"
    );
    // Each channel's baseline in its own file, none in the machine's.
    for n in &names {
        let f = dir.join(format!("baseline-{n}.json"));
        assert!(f.exists(), "no {}", f.display());
    }
    assert!(!base.exists());
    // Every channel went OK with a line naming it.
    let ok: BTreeSet<String> = lines(&log)
        .iter()
        .filter(|l| l["state"] == "OK")
        .filter_map(|l| l["channel"].as_str().map(str::to_string))
        .collect();
    assert_eq!(ok, names);

    let out = gearctl_px(&px, &["inject", "--machine", "m1", "--depth-mm", "3.2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let alarmed = wait_status(
        &px,
        "m1",
        &det,
        "an alarm after 3.2 mm",
        (Duration::from_secs(60), Duration::from_millis(300)),
        &|s| matches!(s["detector"]["state"].as_str(), Some("ALERT" | "DANGER")),
    );
    // The status leads with a channel in alarm, and names it.
    let d = &alarmed["detector"];
    let lead = d["channel"].as_str().unwrap();
    let row = d["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["channel"] == lead)
        .unwrap_or_else(|| panic!("{lead} not listed: {d}"));
    assert_eq!(row["state"], d["state"], "{d}");
    std::thread::sleep(Duration::from_secs(2));
    let alarms: Vec<_> = lines(&log)
        .into_iter()
        .filter(|l| l["state"] == "ALERT" || l["state"] == "DANGER")
        .collect();
    assert!(!alarms.is_empty());
    for a in &alarms {
        let ch = a["channel"].as_str().unwrap_or("");
        assert!(names.contains(ch), "an alarm line without its channel: {a}");
        assert_eq!(a["machine"], "m1", "{a}");
    }
    let st = status_json(&px, "m1");
    eprintln!(
        "channels in alarm after 3.2 mm: {} of {}",
        st["detector"]["channels"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["state"] == "ALERT" || c["state"] == "DANGER")
            .count(),
        names.len()
    );
    common::procs::signal(&det, libc::SIGTERM);
    let code = wait_exit(&mut det, Duration::from_secs(10)).expect("detector exits on SIGTERM");
    assert_eq!(code.code(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}
