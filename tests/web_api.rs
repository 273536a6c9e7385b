//! The live view's HTTP side, in process and without daemons: a view whose store the
//! test feeds with the fleet's record shapes (state records, trend records, alarm lines).
//! Checks the JSON API's shapes, the event stream (a snapshot first, then an ALERT as
//! soon as it is fed), errors for bad requests, acknowledgement refused without
//! `--allow-ack`, and `/metrics` read back by a Prometheus text-format parser.

use gearwatch::detect::{Indicators, State};
use gearwatch::fleet::MachineKey;
use gearwatch::fleet::records::{StateRecord, TrendJson};
use gearwatch::ipc::trend::TrendRecord;
use gearwatch::web::{Source, Web};
use std::io::{BufRead, BufReader, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

struct View {
    web: Option<Web>,
    stop: Arc<AtomicBool>,
}

impl View {
    fn start(allow_ack: bool) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let web = Web::start("127.0.0.1:0", Source::Fed, allow_ack, Arc::clone(&stop))
            .expect("the view starts on a free loopback port");
        View {
            web: Some(web),
            stop,
        }
    }
    fn web(&self) -> &Web {
        self.web.as_ref().unwrap()
    }
    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.web().addr)
    }
    fn get(&self, path: &str) -> (u16, String) {
        match ureq::get(&self.url(path)).call() {
            Ok(r) => (r.status(), r.into_string().unwrap()),
            Err(ureq::Error::Status(code, r)) => (code, r.into_string().unwrap()),
            Err(e) => panic!("GET {path}: {e}"),
        }
    }
    fn json(&self, path: &str) -> serde_json::Value {
        let (code, body) = self.get(path);
        assert_eq!(code, 200, "GET {path}: {body}");
        serde_json::from_str(&body).unwrap_or_else(|e| panic!("GET {path}: {e}: {body}"))
    }
}

impl Drop for View {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(w) = self.web.take() {
            w.join();
        }
    }
}

fn key(m: &str) -> MachineKey {
    MachineKey::parse(&format!("plant/host-a/{m}")).unwrap()
}

fn state(m: &str, s: State, since: &str) -> StateRecord {
    StateRecord {
        machine: m.into(),
        state: s,
        since: Some(since.into()),
        reason: "no crack indication".into(),
        estimated_depth_mm: None,
        depth_range_mm: None,
        last_alarm: None,
        detector: true,
        simulator: true,
    }
}

fn trend(m: &str, rev: u64, seq: f64) -> TrendJson {
    let ind = Indicators {
        sequential: seq,
        z_matched_fast: 2.0 * seq,
        residual_rms: 0.5,
        estimated_depth_mm: Some(1.3),
        depth_range_mm: Some([0.9, 1.8]),
        ..Indicators::default()
    };
    TrendJson::of(
        m,
        &TrendRecord::of(rev, rev, State::Ok, (1000.0, 50.0), &ind),
    )
    .unwrap()
}

#[test]
fn the_api_serves_machines_trends_and_alarms_in_their_documented_shapes() {
    let v = View::start(false);
    let s = &v.web().store;
    s.state(
        &key("gb1"),
        &state("gb1", State::Ok, "2026-12-23T10:00:00.000Z"),
        true,
    );
    s.state(
        &key("gb2"),
        &state("gb2", State::NotOk, "2026-12-23T10:00:00.000Z"),
        true,
    );
    for r in 0..20 {
        s.trend(&key("gb1"), &trend("gb1", r, 0.1 * r as f64));
    }
    s.alarm(
        &key("gb1"),
        serde_json::json!({"event": "state_change", "time": "2026-12-23T10:01:00.000Z",
            "machine": "gb1", "state": "ALERT", "previous_state": "OK", "reason": "crack indication"}),
    );

    let ms = v.json("/api/machines");
    let ms = ms.as_array().unwrap();
    assert_eq!(ms.len(), 2);
    let gb1 = ms.iter().find(|m| m["machine"] == "gb1").unwrap();
    for k in [
        "id",
        "site",
        "host",
        "machine",
        "state",
        "since",
        "reason",
        "estimated_depth_mm",
        "depth_range_mm",
        "last_alarm",
        "reachable",
        "detector",
        "simulator",
        "speed_rpm",
        "sequential",
        "updated_unix_ms",
    ] {
        assert!(gb1.get(k).is_some(), "machine view lacks {k}: {gb1}");
    }
    assert_eq!(gb1["id"], "plant/host-a/gb1");
    assert_eq!(gb1["state"], "ALERT");
    assert_eq!(gb1["last_alarm"]["state"], "ALERT");
    assert_eq!(gb1["speed_rpm"], 1000.0);

    // By full id and by a machine name only one host has.
    let one = v.json("/api/machines/plant/host-a/gb1");
    assert_eq!(one["id"], "plant/host-a/gb1");
    let t = v.json("/api/machines/gb1/trend?since=0");
    let t = t.as_array().unwrap();
    assert!(
        !t.is_empty() && t.len() <= 2,
        "20 records within a second or two: {t:?}"
    );
    let p = &t[t.len() - 1];
    for k in [
        "t_ms",
        "n",
        "state",
        "sequential",
        "z_matched_fast",
        "residual_rms",
        "depth_mm",
        "depth_low_mm",
        "depth_high_mm",
    ] {
        assert!(p.get(k).is_some(), "trend point lacks {k}: {p}");
    }
    let n: u64 = t.iter().map(|p| p["n"].as_u64().unwrap()).sum();
    assert_eq!(n, 20, "every record is in a bucket");
    assert!(p["rms"].is_null(), "a value never set is null, not 0: {p}");
    let a = v.json("/api/machines/gb1/alarms");
    assert_eq!(a.as_array().unwrap().len(), 1);
    assert_eq!(a[0]["reason"], "crack indication");

    // Bad requests say what was wrong.
    let (code, body) = v.get("/api/machines/nope/trend");
    assert_eq!(code, 404, "{body}");
    assert!(body.contains("nope"), "{body}");
    let (code, body) = v.get("/api/machines/gb1/trend?since=yesterday");
    assert_eq!(code, 400, "{body}");
    assert!(body.contains("since"), "{body}");
    let (code, _) = v.get("/nothing-here");
    assert_eq!(code, 404);
    // The page and its script come from the binary.
    let (code, html) = v.get("/");
    assert_eq!(code, 200);
    assert!(
        html.contains("/app.js") && !html.contains("http://") && !html.contains("https://"),
        "no external resources: {html}"
    );
    let (code, js) = v.get("/app.js");
    assert_eq!(code, 200);
    assert!(js.contains("EventSource"));
}

#[test]
fn acknowledging_from_the_page_is_refused_without_allow_ack() {
    let v = View::start(false);
    v.web().store.state(
        &key("gb1"),
        &state("gb1", State::Alert, "2026-12-23T10:00:00.000Z"),
        true,
    );
    assert_eq!(v.json("/api/info")["acknowledge"], false);
    let r = ureq::post(&v.url("/api/machines/gb1/ack")).call();
    match r {
        Err(ureq::Error::Status(403, resp)) => {
            let body = resp.into_string().unwrap();
            assert!(body.contains("--allow-ack"), "{body}");
        }
        other => panic!("expected 403, got {other:?}"),
    }
}

/// Reads SSE events (kind, data) from a raw stream until `want` accepts one or the time
/// runs out.
fn read_until(
    r: &mut BufReader<std::net::TcpStream>,
    within: Duration,
    mut want: impl FnMut(&str, &str) -> bool,
) -> Option<(String, String)> {
    let t0 = Instant::now();
    let (mut kind, mut data) = (String::new(), String::new());
    let mut line = String::new();
    while t0.elapsed() < within {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) => return None,
            Ok(_) => {}
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                continue;
            }
            Err(e) => panic!("reading the event stream: {e}"),
        }
        let l = line.trim_end();
        if let Some(k) = l.strip_prefix("event: ") {
            kind = k.into();
        } else if let Some(d) = l.strip_prefix("data: ") {
            data = d.into();
        } else if l.is_empty() && !kind.is_empty() {
            if want(&kind, &data) {
                return Some((kind, data));
            }
            kind.clear();
            data.clear();
        }
    }
    None
}

#[test]
fn the_event_stream_sends_a_snapshot_then_an_alert_the_moment_it_arrives() {
    let v = View::start(false);
    let s = &v.web().store;
    s.state(
        &key("gb1"),
        &state("gb1", State::Ok, "2026-12-23T10:00:00.000Z"),
        true,
    );
    let mut tcp = std::net::TcpStream::connect(v.web().addr).unwrap();
    tcp.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    write!(
        tcp,
        "GET /api/events?machine=plant/host-a/gb1 HTTP/1.1\r\nHost: x\r\n\r\n"
    )
    .unwrap();
    let mut r = BufReader::new(tcp);
    let (_, snap) = read_until(&mut r, Duration::from_secs(5), |k, _| k == "snapshot")
        .expect("a snapshot first");
    let snap: serde_json::Value = serde_json::from_str(&snap).unwrap();
    assert_eq!(snap[0]["state"], "OK");
    // A trend record reaches the machine's page.
    s.trend(&key("gb1"), &trend("gb1", 1, 0.4));
    let (_, tr) =
        read_until(&mut r, Duration::from_secs(5), |k, _| k == "trend").expect("a trend event");
    let tr: serde_json::Value = serde_json::from_str(&tr).unwrap();
    assert_eq!(tr["point"]["sequential"], 0.4);
    let t0 = Instant::now();
    s.alarm(
        &key("gb1"),
        serde_json::json!({"event": "state_change", "time": "2026-12-23T10:01:00.000Z",
            "state": "ALERT", "previous_state": "OK", "reason": "crack indication"}),
    );
    let got = read_until(&mut r, Duration::from_secs(5), |k, d| {
        k == "machine" && d.contains("\"ALERT\"")
    });
    assert!(got.is_some(), "the ALERT reached the stream");
    println!(
        "store to stream: {:.1} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
}

#[test]
fn metrics_parse_as_prometheus_text_with_a_series_per_machine() {
    let v = View::start(false);
    let s = &v.web().store;
    for m in ["gb1", "gb2"] {
        s.state(
            &key(m),
            &state(m, State::Ok, "2026-12-23T10:00:00.000Z"),
            true,
        );
        s.trend(&key(m), &trend(m, 1, 0.25));
        s.metrics.detector(
            &key(m),
            &gearwatch::web::metrics::DetectorFigures {
                frames_processed: 1000,
                frames_lost: 3,
                baseline_ready: true,
                baseline_learnt_unix_s: Some(
                    gearwatch::fleet::records::unix_ns() as f64 * 1e-9 - 3600.0,
                ),
                frame_to_decision_us: 150.0,
            },
        );
    }
    let (code, text) = v.get("/metrics");
    assert_eq!(code, 200);
    let lines = text.lines().map(|l| Ok(l.to_string()));
    let scrape = prometheus_parse::Scrape::parse(lines).expect("Prometheus text format");
    let find = |name: &str, m: &str, extra: Option<(&str, &str)>| -> f64 {
        let s = scrape
            .samples
            .iter()
            .find(|s| {
                s.metric == name
                    && s.labels.get("machine") == Some(m)
                    && extra.is_none_or(|(k, val)| s.labels.get(k) == Some(val))
            })
            .unwrap_or_else(|| panic!("{name} of {m} in {text}"));
        match s.value {
            prometheus_parse::Value::Gauge(x)
            | prometheus_parse::Value::Counter(x)
            | prometheus_parse::Value::Untyped(x) => x,
            ref other => panic!("{name}: {other:?}"),
        }
    };
    assert_eq!(
        find("gearwatch_machine_state", "gb1", Some(("state", "OK"))),
        1.0
    );
    assert_eq!(
        find("gearwatch_machine_state", "gb1", Some(("state", "ALERT"))),
        0.0
    );
    assert_eq!(
        find(
            "gearwatch_decision_statistic",
            "gb2",
            Some(("statistic", "sequential"))
        ),
        0.25
    );
    assert_eq!(find("gearwatch_frames_lost", "gb1", None), 3.0);
    assert_eq!(find("gearwatch_machine_reachable", "gb2", None), 1.0);
    let age = find("gearwatch_baseline_age_seconds", "gb1", None);
    assert!((3599.0..3700.0).contains(&age), "learnt an hour ago: {age}");
    assert!(
        scrape
            .samples
            .iter()
            .any(|s| s.metric.starts_with("gearwatch_frame_to_decision_seconds")),
        "the latency histogram: {text}"
    );
    assert!(
        scrape
            .samples
            .iter()
            .any(|s| s.metric == "gearwatch_web_resident_memory_bytes"),
        "{text}"
    );
}
