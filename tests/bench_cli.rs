//! `gearctl bench` end to end: a short run of both modes through both
//! transports, under its own iceoryx2 prefix (gearctl bench derives one per process from
//! GEARWATCH_IOX_PREFIX and its pid). Checks the JSON document's structure and that
//! every measured frame is accounted for (received or lost, at most 2 % lost), in order, over shared memory and the socket. No timing
//! is asserted: the figures come from `gearctl bench` itself (docs/performance.md).

mod common;

use serde_json::Value;

fn percentiles(p: &Value, what: &str) {
    for k in ["median_us", "p90_us", "p99_us", "p999_us", "max_us"] {
        let v = p[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{what}.{k} missing: {p}"));
        assert!(v.is_finite() && v >= 0.0, "{what}.{k} = {v}");
    }
    let (m, x) = (
        p["median_us"].as_f64().unwrap(),
        p["max_us"].as_f64().unwrap(),
    );
    assert!(m <= x, "{what}: median {m} above max {x}");
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn bench_reports_both_modes_and_transports_with_every_frame_in_order() {
    let frames = 1500u64;
    let prefix = common::procs::prefix();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args([
            "bench",
            "--frames",
            &frames.to_string(),
            "--interval-us",
            "500",
            "--json",
        ])
        .env("GEARWATCH_IOX_PREFIX", &prefix)
        .output()
        .expect("run gearctl bench");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).expect("one JSON object on stdout");
    assert!(doc["machine"]["cpu"].is_string());
    assert!(doc["machine"]["cores"].as_u64().unwrap_or(0) >= 1);
    let s = &doc["settings"];
    assert_eq!(s["frames"].as_u64(), Some(frames));
    assert_eq!(s["frame_samples"].as_u64(), Some(1024));
    assert_eq!(s["channels"].as_u64(), Some(4));
    assert_eq!(s["interval_us"].as_u64(), Some(500));
    for mode in ["busy", "event"] {
        let m = &doc["modes"][mode];
        assert!(m["ratio_median"].is_number(), "{mode}: {m}");
        for t in ["shm", "uds"] {
            let r = &m[t];
            let what = format!("{mode}.{t}");
            percentiles(&r["receive"], &format!("{what}.receive"));
            percentiles(&r["decision"], &format!("{what}.decision"));
            assert_eq!(r["sent"].as_u64(), Some(frames), "{what}: {r}");
            let (received, lost) = (r["received"].as_u64().unwrap(), r["lost"].as_u64().unwrap());
            assert_eq!(received + lost, frames, "{what}: every frame counted: {r}");
            // The detector's frame buffer holds 16 frames (8 ms at this interval), as in
            // production: a stall of the shared CI machine longer than that overwrites the
            // oldest frames, and the bench reports them as lost rather than hiding them.
            // A few such frames are tolerated; a systematic loss (a transport or
            // accounting fault) is not.
            assert!(lost <= frames / 50, "{what}: {lost} of {frames} lost: {r}");
            assert_eq!(r["out_of_order"].as_u64(), Some(0), "{what}: {r}");
            assert!(
                r["frames_per_s"].as_f64().unwrap_or(0.0) > 0.0,
                "{what}: {r}"
            );
            // Decision latency includes the receive.
            assert!(
                r["decision"]["median_us"].as_f64() >= r["receive"]["median_us"].as_f64(),
                "{what}: {r}"
            );
        }
    }
    // The anchors of busy mode: plain iceoryx2 and a plain socket, the frame's bytes,
    // every message counted; the ratios against them are reported.
    let a = &doc["anchors"];
    assert_eq!(a["mode"], "busy", "{a}");
    assert!(a["bytes"].as_u64().unwrap_or(0) > 4 * 1024 * 4, "{a}");
    for k in ["iceoryx2_raw", "uds_raw"] {
        let r = &a[k];
        percentiles(&r["receive"], k);
        assert_eq!(r["sent"].as_u64(), Some(frames), "{k}: {r}");
        let (received, lost) = (r["received"].as_u64().unwrap(), r["lost"].as_u64().unwrap());
        assert_eq!(received + lost, frames, "{k}: {r}");
        assert!(lost <= frames / 50, "{k}: {r}");
    }
    let o = &doc["modes"]["busy"]["overhead_vs_raw"];
    assert!(o["shm"].as_f64().unwrap_or(0.0) > 0.0, "{o}");
    assert!(o["uds"].as_f64().unwrap_or(0.0) > 0.0, "{o}");
    assert_eq!(doc["overhead_vs_raw"], o["shm"]);
    assert!(
        doc["modes"]["busy"]["raw_uds_over_shm"]
            .as_f64()
            .unwrap_or(0.0)
            > 0.0
    );
}

/// `gearctl bench --machines`: one detector watching several machines' 8-channel frames
/// at the real-time rate; every frame of every machine is accounted for and the
/// documented keys are there. (Whether a count passes depends on the machine, so it is
/// reported, not asserted; that every frame was received is asserted.)
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn bench_machines_accounts_for_every_machines_frames() {
    let prefix = common::procs::prefix();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args([
            "bench",
            "--machines",
            "2,4",
            "--channels",
            "8",
            "--step-seconds",
            "3",
            "--json",
        ])
        .env("GEARWATCH_IOX_PREFIX", &prefix)
        .output()
        .expect("run gearctl bench --machines");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).expect("one JSON object on stdout");
    let steps = doc["machines_sweep"].as_array().expect("machines_sweep");
    assert!(!steps.is_empty());
    for (s, n) in steps.iter().zip([2u64, 4]) {
        assert_eq!(s["machines"].as_u64(), Some(n), "{s}");
        assert_eq!(
            s["judged_channels"].as_u64(),
            Some(8 * n),
            "every channel judged: {s}"
        );
        assert_eq!(s["channels_per_frame"].as_u64(), Some(8), "{s}");
        let per = s["frames_per_machine"].as_u64().unwrap();
        assert_eq!(s["sent"].as_u64(), Some(per * n), "{s}");
        let (received, lost) = (s["received"].as_u64().unwrap(), s["lost"].as_u64().unwrap());
        assert_eq!(received + lost, per * n, "{s}");
        assert_eq!(lost, 0, "{s}");
        percentiles(&s["decision"], "decision");
        assert!(s["detector_cpu_share"].as_f64().unwrap_or(0.0) > 0.0, "{s}");
        assert_eq!(s["detector_stopped_cleanly"], true, "{s}");
    }
    if steps.iter().any(|s| s["pass"] == true) {
        assert!(doc["largest_passing"]["machines"].as_u64().unwrap_or(0) >= 2);
    }
}
