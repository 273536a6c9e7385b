//! `gearctl bench`'s sequence of runs and its output: per mode, shared memory then the
//! Unix socket; the optional payload sweep; one JSON object (`machine`, `settings`,
//! `modes.{busy,event}.{shm,uds,ratio_median,overhead_vs_raw}`, `anchors`, `overhead_vs_raw`,
//! `payload_sweep`) or a short table with
//! the machine and the settings, so that a pasted result stands on its own.

use super::bench::{BenchArgs, Env, Run, Via, run_one};
use super::bench_raw::{Anchor, measure as measure_anchor};
use anyhow::Result;
use gearwatch::bench::stats::TransportResult;
use serde_json::{Value, json};

/// Frame sizes of the payload sweep (bytes): 1 KiB to 4 MiB, powers of 4.
const SWEEP_BYTES: [usize; 7] = [
    1 << 10,
    1 << 12,
    1 << 14,
    1 << 16,
    1 << 18,
    1 << 20,
    1 << 22,
];
/// Frames per size and transport in the sweep.
const SWEEP_FRAMES: u64 = 500;

pub(crate) fn machine() -> Value {
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    json!({
        "cpu": gearwatch::simd::cpu_model(),
        "cores": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "vector_features": gearwatch::simd::vector_features(),
        "kernel": kernel,
    })
}

fn ratio(shm: &TransportResult, uds: &TransportResult) -> f64 {
    if shm.receive.median_us > 0.0 {
        uds.receive.median_us / shm.receive.median_us
    } else {
        f64::NAN
    }
}

/// Runs everything asked for and prints the result.
/// `gearctl bench`: prepares the run, measures every mode and transport, reports.
pub fn run(a: BenchArgs) -> Result<()> {
    let mut p = super::bench::prepare(&a)?;
    let result = measure(&mut p.env, &a, p.frames);
    if p.temp && result.is_ok() {
        let _ = std::fs::remove_dir_all(&p.dir);
    }
    // The bench's own prefix: nothing of it runs once its children and node are gone.
    let prefix = gearwatch::ipc::prefix();
    drop(p);
    if let Some(prefix) = prefix {
        let _ = gearwatch::ipc::remove_leftovers(&prefix);
    }
    result
}

fn measure(env: &mut Env, a: &BenchArgs, frames: u64) -> Result<()> {
    if let Some(counts) = &a.machines {
        return machines(env, a, counts);
    }
    let modes: Vec<bool> = match a.mode {
        super::bench::ModeArg::Busy => vec![true],
        super::bench::ModeArg::Event => vec![false],
        super::bench::ModeArg::Both => vec![true, false],
    };
    let mut out_modes = serde_json::Map::new();
    let mut rss = serde_json::Map::new();
    let mut anchors = serde_json::Map::new();
    // The frame's bytes on the wire: header and payload, as the detector's transports
    // carry them.
    let frame_bytes =
        std::mem::size_of::<gearwatch::ipc::FrameHeader>() + a.frame_samples * a.channels * 4;
    for &busy in &modes {
        let name = if busy { "busy" } else { "event" };
        let mut t = Vec::new();
        let mut vias = vec![Via::Shm, Via::Uds];
        if a.zenoh {
            vias.push(Via::Zenoh);
        }
        for via in vias {
            // Busy mode: each detector run follows its transport's anchor at once, so
            // both see the machine as it is in that minute.
            let anchor = match via {
                Via::Shm if busy => Some((Anchor::Iceoryx2, "iceoryx2_raw")),
                Via::Uds if busy => Some((Anchor::Uds, "uds_raw")),
                _ => None,
            };
            if let Some((which, key)) = anchor {
                if !a.json {
                    eprintln!(
                        "anchor {key}: {frames} messages of {frame_bytes} B every {} µs…",
                        a.interval_us
                    );
                }
                let r = measure_anchor(env, which, frame_bytes, frames, a.interval_us, &a.cpus)?;
                anchors.insert(key.into(), serde_json::to_value(r)?);
            }
            if !a.json {
                eprintln!(
                    "{name} mode, {}: {frames} frames every {} µs…",
                    match via {
                        Via::Shm => "shared memory",
                        Via::Uds => "Unix socket",
                        Via::Zenoh => "bridge + Zenoh on loopback",
                    },
                    a.interval_us
                );
            }
            let m = run_one(
                env,
                &Run {
                    busy,
                    via,
                    frame_samples: a.frame_samples,
                    channels: a.channels,
                    frames,
                    transport_only: false,
                    judge_all: false,
                    a,
                },
            )?;
            rss.insert(
                format!("{name}_{}", via.key()),
                json!({"start": m.rss_kib[0], "end": m.rss_kib[1]}),
            );
            t.push(m.result);
        }
        let r = ratio(&t[0], &t[1]);
        let mut m = json!({"shm": t[0], "uds": t[1], "ratio_median": r});
        if busy {
            let raw = |k: &str| {
                anchors
                    .get(k)
                    .and_then(|v| v["receive"]["median_us"].as_f64())
            };
            let over = |x: f64, y: Option<f64>| y.filter(|&y| y > 0.0).map(|y| x / y);
            // gearwatch over the transport alone; the raw socket over gearwatch's shared memory.
            m["overhead_vs_raw"] = json!({
                "shm": over(t[0].receive.median_us, raw("iceoryx2_raw")),
                "uds": over(t[1].receive.median_us, raw("uds_raw")),
            });
            m["raw_uds_over_shm"] = over(
                raw("uds_raw").unwrap_or(f64::NAN),
                Some(t[0].receive.median_us),
            )
            .into();
        }
        if let Some(z) = t.get(2) {
            m["zenoh"] = serde_json::to_value(z)?;
            m["zenoh_ratio_median"] = ratio(&t[0], z).into();
        }
        out_modes.insert(name.into(), m);
    }
    let mut sweep = Vec::new();
    if a.payload_sweep {
        for &busy in &modes {
            for bytes in SWEEP_BYTES {
                let values = bytes / 4;
                let channels = a.channels.clamp(1, values);
                let samples = values / channels;
                let mut t = Vec::new();
                for via in [Via::Shm, Via::Uds] {
                    if !a.json {
                        eprintln!(
                            "payload sweep, {}: {} KiB, {}",
                            if busy { "busy" } else { "event" },
                            bytes / 1024,
                            via.key()
                        );
                    }
                    let m = run_one(
                        env,
                        &Run {
                            busy,
                            via,
                            frame_samples: samples,
                            channels,
                            frames: SWEEP_FRAMES.min(frames),
                            transport_only: true,
                            judge_all: false,
                            a,
                        },
                    )?;
                    t.push(m.result);
                }
                sweep.push(json!({
                    "mode": if busy { "busy" } else { "event" },
                    "bytes": channels * samples * 4,
                    "shm": {"receive": t[0].receive, "sent": t[0].sent, "received": t[0].received, "lost": t[0].lost},
                    "uds": {"receive": t[1].receive, "sent": t[1].sent, "received": t[1].received, "lost": t[1].lost},
                    "ratio_median": ratio(&t[0], &t[1]),
                }));
            }
        }
    }
    let settings = json!({
        "frames": frames,
        "frame_samples": a.frame_samples,
        "channels": a.channels,
        "frame_bytes": a.frame_samples * a.channels * 4,
        "interval_us": a.interval_us,
        "mode": format!("{:?}", a.mode).to_lowercase(),
        "seconds": a.seconds,
        "busy_cpus": {"publisher": a.cpus[0], "detector": a.cpus[1]},
        "payload_sweep": a.payload_sweep,
        "zenoh": a.zenoh,
        "config": a.config.as_ref().map(|p| p.display().to_string()),
    });
    let mut doc = json!({
        "machine": machine(),
        "settings": settings,
        "modes": Value::Object(out_modes),
        "detector_rss_kib": Value::Object(rss),
    });
    if !anchors.is_empty() {
        anchors.insert("mode".into(), "busy".into());
        anchors.insert("bytes".into(), frame_bytes.into());
        doc["anchors"] = Value::Object(anchors);
        doc["overhead_vs_raw"] = doc["modes"]["busy"]["overhead_vs_raw"]["shm"].clone();
    }
    if a.payload_sweep {
        doc["payload_sweep"] = Value::Array(sweep);
    }
    if a.json {
        println!("{doc}");
    } else {
        print_table(&doc);
    }
    Ok(())
}

/// `--machines`: the channels-per-core sweep and its summary.
fn machines(env: &mut Env, a: &BenchArgs, counts: &[usize]) -> Result<()> {
    anyhow::ensure!(
        !counts.is_empty() && counts.iter().all(|&n| n > 0),
        "--machines: counts above 0, e.g. 100,200,400"
    );
    anyhow::ensure!(
        a.step_seconds.is_finite() && a.step_seconds > 0.0,
        "--step-seconds {}: must be > 0",
        a.step_seconds
    );
    let steps = super::bench_machines::sweep(env, a, counts)?;
    let best = steps.iter().filter(|s| s.pass).max_by_key(|s| s.machines);
    let doc = json!({
        "machine": machine(),
        "settings": {
            "frame_samples": a.frame_samples,
            "channels": a.channels,
            "step_seconds": a.step_seconds,
            "detector_cpu": a.cpus[1],
            "publisher_cpu": a.cpus[0],
            "transport": "shm",
            "mode": "event",
        },
        "machines_sweep": steps,
        "largest_passing": best.map(|s| json!({
            "machines": s.machines,
            "judged_channels": s.judged_channels,
            "channels_in_frames": s.machines * s.channels_per_frame,
            "detector_cpu_share": s.detector_cpu_share,
        })),
    });
    if a.json {
        println!("{doc}");
        return Ok(());
    }
    print_machine(&doc["machine"]);
    println!(
        "{:>8} {:>9} {:>8} {:>6} {:>6} {:>10} {:>10} {:>10} {:>7} {:>5}",
        "machines",
        "sent",
        "received",
        "lost",
        "late",
        "median µs",
        "p99.9 µs",
        "max µs",
        "core %",
        ""
    );
    for s in &steps {
        println!(
            "{:>8} {:>9} {:>8} {:>6} {:>6} {:>10.0} {:>10.0} {:>10.0} {:>7.1} {:>5}",
            s.machines,
            s.sent,
            s.received,
            s.lost,
            s.late,
            s.decision.median_us,
            s.decision.p999_us,
            s.decision.max_us,
            100.0 * s.detector_cpu_share,
            if s.pass { "pass" } else { "FAIL" }
        );
    }
    match best {
        Some(s) => println!(
            "one detector core judged {} channels ({} machines × {} judged, {} channels at {:.0} Hz in the frames) with no frame lost",
            s.judged_channels,
            s.machines,
            s.judged_channels / s.machines.max(1),
            s.machines * s.channels_per_frame,
            a.frame_samples as f64 / (s.frame_period_ms * 1e-3)
        ),
        None => println!("no count passed"),
    }
    Ok(())
}

fn f(v: &Value) -> String {
    v.as_f64().map_or("-".into(), |x| format!("{x:.1}"))
}

/// The machine line every table starts with, so a pasted result names its CPU.
fn print_machine(m: &Value) {
    println!(
        "machine: {} ({} cores, {}), Linux {}",
        m["cpu"].as_str().unwrap_or("?"),
        m["cores"],
        m["vector_features"].as_str().unwrap_or("?"),
        m["kernel"].as_str().unwrap_or("?")
    );
}

fn print_table(doc: &Value) {
    let s = &doc["settings"];
    print_machine(&doc["machine"]);
    println!(
        "settings: {} frames of {} samples x {} channels ({} B) every {} µs; busy mode pins the publisher to CPU {} and the detector to CPU {}",
        s["frames"],
        s["frame_samples"],
        s["channels"],
        s["frame_bytes"],
        s["interval_us"],
        s["busy_cpus"]["publisher"],
        s["busy_cpus"]["detector"]
    );
    println!(
        "{:<6} {:<4} {:>26}   {:>26}   {:>9} {:>6} {:>5}",
        "mode", "via", "send->receive µs", "send->decision µs", "frames/s", "lost", "order"
    );
    println!(
        "{:<6} {:<4} {:>8} {:>8} {:>8}   {:>8} {:>8} {:>8}",
        "", "", "median", "p99.9", "max", "median", "p99.9", "max"
    );
    if let Some(modes) = doc["modes"].as_object() {
        for (mode, v) in modes {
            for t in ["shm", "uds", "zenoh"] {
                let r = &v[t];
                if r.is_null() {
                    continue;
                }
                println!(
                    "{:<6} {:<4} {:>8} {:>8} {:>8}   {:>8} {:>8} {:>8}   {:>9} {:>6} {:>5}",
                    mode,
                    t,
                    f(&r["receive"]["median_us"]),
                    f(&r["receive"]["p999_us"]),
                    f(&r["receive"]["max_us"]),
                    f(&r["decision"]["median_us"]),
                    f(&r["decision"]["p999_us"]),
                    f(&r["decision"]["max_us"]),
                    f(&r["frames_per_s"]),
                    r["lost"],
                    if r["out_of_order"] == 0 { "ok" } else { "BAD" }
                );
            }
            let d = &v["shm"]["decision_frames"];
            println!(
                "{:<6} decision frames over shm ({}): send->decision median {} µs, p99.9 {} µs; socket/shm receive median ratio {}",
                mode,
                d["decision"]["count"],
                f(&d["decision"]["median_us"]),
                f(&d["decision"]["p999_us"]),
                f(&v["ratio_median"])
            );
            if !v["zenoh"].is_null() {
                let z = &v["zenoh"];
                println!(
                    "{:<6} bridge + Zenoh: {} frames/s, {} bytes/s of payload, zenoh/shm receive median ratio {}",
                    mode,
                    f(&z["frames_per_s"]),
                    z["frames_per_s"].as_f64().map_or("-".into(), |fps| format!(
                        "{:.0}",
                        fps * doc["settings"]["frame_bytes"].as_f64().unwrap_or(0.0)
                    )),
                    f(&v["zenoh_ratio_median"])
                );
            }
            for t in ["shm", "uds"] {
                if let Some(pm) = v[t]["receive_median_per_minute_us"].as_array() {
                    let list: Vec<String> = pm.iter().map(f).collect();
                    println!(
                        "{mode:<6} {t} send->receive median per minute (µs): {}",
                        list.join(" ")
                    );
                }
            }
        }
    }
    let an = &doc["anchors"];
    if an.is_object() {
        let f2 = |v: &Value| v.as_f64().map_or("-".into(), |x| format!("{x:.2}"));
        println!(
            "anchors (busy, same pinning, {} B, no gearwatch code): send->receive median / p99.9 µs, lost",
            an["bytes"]
        );
        for k in ["iceoryx2_raw", "uds_raw"] {
            let r = &an[k];
            println!(
                "  {k:<13} {:>8} {:>8} {:>6}",
                f2(&r["receive"]["median_us"]),
                f(&r["receive"]["p999_us"]),
                r["lost"]
            );
        }
        let o = &doc["modes"]["busy"];
        println!(
            "  gearwatch over raw, receive medians: shm {}x (target <= 1.5), uds {}x; raw socket over gearwatch shm {}x (target >= 5)",
            f2(&o["overhead_vs_raw"]["shm"]),
            f2(&o["overhead_vs_raw"]["uds"]),
            f2(&o["raw_uds_over_shm"])
        );
    }
    if let Some(rss) = doc["detector_rss_kib"].as_object() {
        let list: Vec<String> = rss
            .iter()
            .map(|(k, v)| format!("{k} {}→{}", v["start"], v["end"]))
            .collect();
        println!(
            "detector resident memory (KiB, measuring start→end): {}",
            list.join(", ")
        );
    }
    if let Some(sw) = doc["payload_sweep"].as_array() {
        println!("payload sweep (send->receive median µs, detector receiving only):");
        println!(
            "{:<6} {:>9} {:>9} {:>9} {:>7}",
            "mode", "bytes", "shm", "uds", "ratio"
        );
        for e in sw {
            println!(
                "{:<6} {:>9} {:>9} {:>9} {:>7}",
                e["mode"].as_str().unwrap_or("?"),
                e["bytes"],
                f(&e["shm"]["receive"]["median_us"]),
                f(&e["uds"]["receive"]["median_us"]),
                f(&e["ratio_median"])
            );
        }
    }
}
