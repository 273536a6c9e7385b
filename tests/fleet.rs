//! The fleet over Zenoh with the real binaries, two "hosts" on this machine
//! (two iceoryx2 prefixes, each with a simulator, a detector and a bridge on its own
//! loopback port; scouting off):
//! - `gearctl fleet --json` lists both hosts' machines with their states; a crack
//!   injected on host A shows as ALERT or DANGER; SIGKILL of host B's bridge marks its
//!   machine unreachable within 3 s in `gearctl fleet --follow`, and its restart brings
//!   it back; no record is missing from either bridge's sequences meanwhile; a machine
//!   started later is picked up and one stopped is dropped without a bridge restart.
//! - A detector on host B reading host A's frames through Zenoh raises the same alarm
//!   for an injected 3.2 mm crack as host A's own detector.
//!
//! Every process is stopped when the test ends (common::procs).

mod common;

use common::procs::{Proc, bridge, detector, free_port, gearctl_px, prefix, sim};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn fleet_json(endpoints: &[&str]) -> serde_json::Value {
    let mut args = vec!["fleet", "--json", "--timeout-s", "1"];
    for e in endpoints {
        args.extend(["--connect", e]);
    }
    let out = gearctl_px("unused_", &args);
    assert!(
        out.status.success(),
        "gearctl fleet: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("gearctl fleet --json prints one object")
}

/// The fleet entry of `machine`, if listed.
fn entry(v: &serde_json::Value, machine: &str) -> Option<serde_json::Value> {
    v["machines"]
        .as_array()?
        .iter()
        .find(|m| m["machine"] == machine)
        .cloned()
}

fn wait_fleet(
    endpoints: &[&str],
    within: Duration,
    what: &str,
    ok: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        let v = fleet_json(endpoints);
        if ok(&v) {
            return v;
        }
        assert!(t0.elapsed() < within, "no {what} within {within:?}: {v}");
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// First and last sequence number seen per (key and bridge start, kind).
type Seen = Arc<Mutex<BTreeMap<(String, String), (u64, u64)>>>;

/// Every record the bridges publish (alarm, trend, state), checked for gaps per
/// machine, kind and bridge start.
struct SeqCheck {
    seen: Seen,
    gaps: Arc<Mutex<Vec<String>>>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _session: zenoh::Session,
}

impl SeqCheck {
    fn start(endpoints: &[&str]) -> Self {
        let f = gearwatch::config::fleet::FleetConfig {
            connect: endpoints.iter().map(|e| e.to_string()).collect(),
            ..Default::default()
        };
        let s = gearwatch::fleet::session::open(
            &f,
            gearwatch::fleet::session::Role::Viewer { retry: true },
        )
        .unwrap();
        let seen: Seen = Arc::new(Mutex::new(BTreeMap::new()));
        let gaps = Arc::new(Mutex::new(Vec::new()));
        let mut subs = Vec::new();
        for leaf in ["alarm", "trend", "state"] {
            let (seen, gaps) = (Arc::clone(&seen), Arc::clone(&gaps));
            let sub = s
                .declare_subscriber(format!("gearwatch/*/*/*/{leaf}"))
                .callback(move |x| {
                    let v: serde_json::Value =
                        serde_json::from_slice(&x.payload().to_bytes()).unwrap();
                    let id = format!("{} {}", x.key_expr(), v["bridge_id"]);
                    let seq = v["bridge_seq"].as_u64().unwrap();
                    let mut m = seen.lock().unwrap();
                    let e = m
                        .entry((id.clone(), leaf.to_string()))
                        .or_insert((seq, seq));
                    if seq != e.1 + 1 && seq != e.0 {
                        gaps.lock()
                            .unwrap()
                            .push(format!("{id}: {} then {seq}", e.1));
                    }
                    e.1 = seq;
                })
                .wait()
                .unwrap();
            subs.push(sub);
        }
        Self {
            seen,
            gaps,
            _subs: subs,
            _session: s,
        }
    }

    /// Records seen per kind, summed over machines and bridge starts.
    fn counts(&self) -> BTreeMap<String, u64> {
        let mut out = BTreeMap::new();
        for ((_, kind), (first, last)) in self.seen.lock().unwrap().iter() {
            *out.entry(kind.clone()).or_insert(0) += last - first + 1;
        }
        out
    }
}

/// `gearctl fleet --follow --json`, its lines on a channel with their arrival time.
fn follower(endpoints: &[&str]) -> (Proc, mpsc::Receiver<(Instant, serde_json::Value)>) {
    let mut args = vec!["fleet", "--follow", "--json"];
    for e in endpoints {
        args.extend(["--connect", e]);
    }
    let log = std::env::temp_dir().join(format!("gearwatch-follow-{}.log", free_port()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_gearctl"))
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::from(std::fs::File::create(&log).unwrap()))
        .spawn()
        .unwrap();
    let out = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            let v: serde_json::Value = serde_json::from_str(&l)
                .unwrap_or_else(|e| panic!("follow line is not JSON ({e}): {l}"));
            if tx.send((Instant::now(), v)).is_err() {
                return;
            }
        }
    });
    (Proc(child, log), rx)
}

/// The first follow event for `machine` with `event`, within `within`.
fn wait_event(
    rx: &mpsc::Receiver<(Instant, serde_json::Value)>,
    machine: &str,
    event: &str,
    within: Duration,
) -> (Instant, serde_json::Value) {
    let t0 = Instant::now();
    loop {
        let left = within.saturating_sub(t0.elapsed());
        let (at, v) = rx
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("no {event} event for {machine} within {within:?}"));
        if v["machine"] == machine && v["event"] == event {
            return (at, v);
        }
    }
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn two_hosts_in_one_fleet_view_with_alarms_loss_and_reconnection() {
    let (pa, pb) = (prefix(), prefix());
    let ea = format!("tcp/127.0.0.1:{}", free_port());
    let eb = format!("tcp/127.0.0.1:{}", free_port());
    let eps = [ea.as_str(), eb.as_str()];
    let _sa = sim(&pa, &["--machine", "a1", "--pace", "max"]);
    let _da = detector(&pa, &["--machine", "a1"]);
    let _sb = sim(&pb, &["--machine", "b1"]);
    let _db = detector(&pb, &["--machine", "b1"]);
    let _ba = bridge(&pa, &["--site", "t", "--host", "hostA", "--listen", &ea]);
    let b_args = ["--site", "t", "--host", "hostB", "--listen", eb.as_str()];
    let mut bb = bridge(&pb, &b_args);
    let check = SeqCheck::start(&eps);
    let (_follow, events) = follower(&eps);

    // Listed, and polled (an entry can be listed before its bridge has polled it).
    let v = wait_fleet(&eps, Duration::from_secs(30), "both machines", |v| {
        ["a1", "b1"]
            .iter()
            .all(|m| entry(v, m).is_some_and(|e| e["reachable"] == true))
    });
    for (m, host) in [("a1", "hostA"), ("b1", "hostB")] {
        let e = entry(&v, m).unwrap();
        assert_eq!(
            (e["site"].as_str(), e["host"].as_str()),
            (Some("t"), Some(host))
        );
        assert_eq!(e["reachable"], true, "{e}");
        let st = e["state"].as_str().unwrap();
        assert!(["OK", "ALERT", "DANGER", "NOT_OK"].contains(&st), "{e}");
        for k in ["since", "estimated_depth_mm", "last_alarm"] {
            assert!(e.get(k).is_some(), "{k} missing: {e}");
        }
    }

    // A machine that starts later is picked up, and one that stops is dropped, without
    // restarting the bridge.
    let a2 = sim(&pa, &["--machine", "a2"]);
    wait_fleet(&eps, Duration::from_secs(20), "a2 listed", |v| {
        entry(v, "a2").is_some()
    });
    drop(a2);
    let (_, e) = wait_event(&events, "a2", "unreachable", Duration::from_secs(20));
    assert_eq!(e["reachable"], false);

    // Host A learns its baseline, then a crack there shows in the fleet view.
    wait_fleet(&eps, Duration::from_secs(240), "a1 OK", |v| {
        entry(v, "a1").is_some_and(|e| e["state"] == "OK")
    });
    let out = gearctl_px(&pa, &["inject", "--machine", "a1", "--depth-mm", "3.2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = wait_fleet(&eps, Duration::from_secs(90), "a1 ALERT", |v| {
        entry(v, "a1").is_some_and(|e| e["state"] == "ALERT" || e["state"] == "DANGER")
    });
    let a1 = entry(&v, "a1").unwrap();
    assert!(a1["last_alarm"]["state"].is_string(), "{a1}");
    let (_, alarm) = wait_event(&events, "a1", "alarm", Duration::from_secs(30));
    assert_eq!(alarm["reachable"], true);

    // Host B's bridge dies: its machine is unreachable within 3 s, then back.
    let counts = check.counts();
    let gaps = check.gaps.lock().unwrap().clone();
    assert!(
        gaps.is_empty(),
        "records missing while both bridges ran: {gaps:?}"
    );
    assert!(counts.get("trend").copied().unwrap_or(0) > 0, "{counts:?}");
    assert!(counts.get("alarm").copied().unwrap_or(0) > 0, "{counts:?}");
    eprintln!("records seen while both bridges ran: {counts:?}");
    let killed = Instant::now();
    bb.0.kill().unwrap();
    let _ = bb.0.wait();
    let (at, e) = wait_event(&events, "b1", "unreachable", Duration::from_secs(10));
    let took = at.duration_since(killed);
    eprintln!("b1 unreachable {took:?} after its bridge was killed");
    assert!(took < Duration::from_secs(3), "unreachable after {took:?}");
    assert_eq!(e["reachable"], false);
    let _bb2 = bridge(&pb, &b_args);
    let (_, e) = wait_event(&events, "b1", "reachable", Duration::from_secs(15));
    assert_eq!(e["reachable"], true);
    wait_fleet(&eps, Duration::from_secs(15), "b1 listed again", |v| {
        entry(v, "b1").is_some()
    });
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_remote_detector_alarms_like_the_local_one() {
    let (pa, pb) = (prefix(), prefix());
    let ea = format!("tcp/127.0.0.1:{}", free_port());
    let dir = std::env::temp_dir().join(format!("gearwatch-remote-{pa}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (la, lb) = (dir.join("local.jsonl"), dir.join("remote.jsonl"));
    let _sa = sim(&pa, &["--machine", "a1", "--pace", "max"]);
    let _ba = bridge(
        &pa,
        &[
            "--site",
            "t",
            "--host",
            "hostA",
            "--listen",
            &ea,
            "--forward-frames",
            "a1",
        ],
    );
    let _local = detector(
        &pa,
        &["--machine", "a1", "--alarm-log", la.to_str().unwrap()],
    );
    let remote = detector(
        &pb,
        &[
            "--source",
            "zenoh",
            "--machine",
            "t/hostA/a1",
            "--connect",
            &ea,
            "--alarm-log",
            lb.to_str().unwrap(),
        ],
    );
    let lines = |p: &std::path::Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(p)
            .unwrap_or_default()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let has = |p: &std::path::Path, st: &[&str]| {
        lines(p)
            .into_iter()
            .find(|l| l["event"] == "state_change" && st.contains(&l["state"].as_str().unwrap()))
    };
    let t0 = Instant::now();
    while has(&la, &["OK"]).is_none() || has(&lb, &["OK"]).is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "both detectors OK: local {:?} remote {:?}; remote log {}",
            lines(&la),
            lines(&lb),
            remote.log()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let out = gearctl_px(&pa, &["inject", "--machine", "a1", "--depth-mm", "3.2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t0 = Instant::now();
    let alarm = ["ALERT", "DANGER"];
    let (local, rem) = loop {
        if let (Some(a), Some(b)) = (has(&la, &alarm), has(&lb, &alarm)) {
            break (a, b);
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "both detectors alarm: local {:?} remote {:?}",
            lines(&la),
            lines(&lb)
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    // The same alarm from the same frames: state, and the frame it was raised at.
    assert_eq!(local["state"], rem["state"], "{local} vs {rem}");
    let (fl, fr) = (
        local["sequence"].as_u64().unwrap(),
        rem["sequence"].as_u64().unwrap(),
    );
    assert!(
        fl.abs_diff(fr) <= 2,
        "raised at frame {fl} locally, {fr} remotely"
    );
    eprintln!(
        "local alarm at frame {fl}, remote at {fr}: {}",
        rem["reason"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
