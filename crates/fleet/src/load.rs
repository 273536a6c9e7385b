//! The fleet's scale test (`gearctl fleet-bench`): a load generator standing in for many
//! machines on one host, and the measuring fleet subscriber.
//!
//! The subscriber reads trend records and alarms from the hosts' batch keys
//! (`gearwatch/<site>/<host>/trend-batch` and `.../alarm-batch`, up to 200 records per
//! message), as a whole-fleet view should: per-machine keys cost the receiving Zenoh
//! session a match of every record's key against every machine's.
//!
//! The generator is what a bridge sees of a host's detectors: for each machine a
//! detector status server (so discovery finds it and status requests are answered), a
//! trend publisher sending one record per revolution at a fixed rate, and, on some
//! machines, an alarm publisher sending bursts. The records carry the generator's send
//! time (Unix ns) and a per-machine revolution counter +1 per record, so the subscriber
//! measures latency end to end and counts every record missing anywhere on the way
//! (iceoryx2, bridge, Zenoh).

use super::records::{TrendJson, unix_ns};
use super::session::{self, Role};
use super::{FleetError, ROOT};
use gearwatch_config::fleet::FleetConfig;
use gearwatch_detect::{EventKind, Indicators, Monitor, State, StateChange};
use gearwatch_ipc as ipc;
use gearwatch_ipc::IpcError;
use gearwatch_ipc::detector::{self, DetectorStatus, JsonMessage};
use gearwatch_ipc::trend::{TrendRecord, trend_publisher};
use iceoryx2::port::update_connections::UpdateConnections;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What the generator sends.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LoadSpec {
    pub machines: usize,
    /// Trend records per machine per second (revolutions per second).
    pub rate_hz: f64,
    /// Machines that also raise alarm bursts.
    pub alarm_machines: usize,
    /// Seconds between two bursts, and alarms per burst per machine.
    pub burst_every_s: f64,
    pub burst_len: usize,
}

/// The name of generated machine `i`.
pub fn machine_name(i: usize) -> String {
    format!("load{i:04}")
}

/// What the generator sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Sent {
    pub trend: u64,
    pub alarm: u64,
    pub status_replies: u64,
}

/// Runs the generator until `stop`; returns what it sent.
pub fn generate(spec: &LoadSpec, stop: &AtomicBool) -> Result<Sent, IpcError> {
    let node = ipc::node("gearwatch-detect-loadgen")?;
    let cfg = gearwatch_config::Config::embedded().detector;
    let mut servers = Vec::with_capacity(spec.machines);
    let mut trends = Vec::with_capacity(spec.machines);
    let mut alarms = Vec::new();
    let mut replies = Vec::with_capacity(spec.machines);
    for i in 0..spec.machines {
        let m = machine_name(i);
        servers.push(detector::server(&node, &m)?);
        trends.push(trend_publisher(&node, &m)?);
        if i < spec.alarm_machines {
            alarms.push((m.clone(), detector::alarm_publisher(&node, &m)?));
        }
        let status = DetectorStatus::fresh(Monitor::new(&m, cfg.clone()).status());
        replies.push(JsonMessage::of(true, &status)?);
    }
    let mut sent = Sent::default();
    let period = Duration::from_secs_f64(1.0 / spec.rate_hz);
    let t0 = Instant::now();
    let mut next = t0;
    let mut revolution = 0u64;
    let mut last_burst = t0;
    let mut last_served = t0;
    let ind = Indicators {
        z_fast: 1.0,
        z_slow: 1.0,
        ..Indicators::default()
    };
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now < next {
            std::thread::sleep((next - now).min(Duration::from_millis(2)));
        } else {
            next += period;
            revolution += 1;
            for p in &trends {
                let mut r =
                    TrendRecord::of(revolution, revolution, State::Ok, (1000.0, 50.0), &ind);
                r.unix_ns = unix_ns();
                p.send_copy(r)
                    .map_err(|e| IpcError::failed("sending a generated trend record", e))?;
                sent.trend += 1;
            }
        }
        // Status requests every 10 ms (well inside the bridge's 200 ms timeout), not at
        // every turn: the generator must not take the CPU the bridge is measured on.
        if last_served.elapsed() >= Duration::from_millis(10) {
            last_served = Instant::now();
            for (s, reply) in servers.iter().zip(&replies) {
                while let Ok(Some(req)) = s.receive() {
                    let _ = req.send_copy(*reply);
                    sent.status_replies += 1;
                }
            }
        }
        if spec.alarm_machines > 0 && last_burst.elapsed().as_secs_f64() >= spec.burst_every_s {
            last_burst = Instant::now();
            for (m, p) in &alarms {
                for k in 0..spec.burst_len {
                    let c = alarm_line(m, k);
                    p.send_copy(JsonMessage::of(true, &c)?)
                        .map_err(|e| IpcError::failed("sending a generated alarm", e))?;
                    sent.alarm += 1;
                }
                let _ = p.update_connections();
            }
        }
    }
    Ok(sent)
}

/// A generated alarm line (ALERT and OK in turn).
fn alarm_line(machine: &str, k: usize) -> StateChange {
    let (state, previous_state) = if k.is_multiple_of(2) {
        (State::Alert, State::Ok)
    } else {
        (State::Ok, State::Alert)
    };
    StateChange {
        time: gearwatch_ipc::wall_clock(0, 1.0),
        machine: machine.into(),
        channel: None,
        event: EventKind::StateChange,
        state,
        previous_state,
        reason: "generated by gearctl fleet-bench".into(),
        reason_code: match state {
            State::Alert => gearwatch_detect::ReasonCode::Alert,
            _ => gearwatch_detect::ReasonCode::NoCrackIndication,
        },
        sequence: k as u64,
        sample_index: 0,
        speed_rpm: 1000.0,
        load_nm: 50.0,
        estimated_depth_mm: None,
        depth_range_mm: None,
        stiffness_loss_pct: None,
        stiffness_loss_range_pct: None,
        indicators: Indicators::default(),
        thresholds: Default::default(),
    }
}

/// What the measuring subscriber saw in its window.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Seen {
    pub trend: u64,
    pub alarm: u64,
    /// Machines that sent at least one trend record.
    pub machines: usize,
    /// Records missing between two revolution numbers of a machine (lost anywhere).
    pub revolution_gaps: u64,
    /// Records missing between two of a bridge's sequence numbers (lost after it).
    pub sequence_gaps: u64,
    /// Latency generator send -> subscriber receive (ms): p50, p99, max.
    pub latency_ms: [f64; 3],
    /// The same, split at the bridge's publication of the batch (`sent_unix_ns`):
    /// generator send -> bridge publish (the wait in shared memory and the sweep), and
    /// bridge publish -> subscriber receive (Zenoh, TCP, the receiving session).
    pub to_bridge_publish_ms: [f64; 3],
    pub bridge_to_subscriber_ms: [f64; 3],
}

#[derive(Default)]
struct Tally {
    counting: bool,
    trend: u64,
    alarm: u64,
    last_rev: BTreeMap<String, u64>,
    last_seq: BTreeMap<(String, &'static str), (String, u64)>,
    revolution_gaps: u64,
    sequence_gaps: u64,
    latency: Option<hdrhistogram::Histogram<u64>>,
    to_bridge: Option<hdrhistogram::Histogram<u64>>,
    from_bridge: Option<hdrhistogram::Histogram<u64>>,
}

impl Tally {
    /// One trend record received at `at` (Unix ns), in a batch the bridge published at
    /// `published` (Unix ns, 0 when the batch does not say).
    fn record(&mut self, r: &serde_json::Value, at: u64, published: u64) {
        let Ok(j) = serde_json::from_value::<TrendJson>(r.clone()) else {
            return;
        };
        let machine_key = format!("{}/{}/{}", r["site"], r["host"], j.machine);
        self.sequence(&machine_key, "trend", r);
        let prev = self.last_rev.insert(machine_key, j.revolution);
        if !self.counting {
            return;
        }
        self.trend += 1;
        if let Some(p) = prev
            && j.revolution > p + 1
        {
            self.revolution_gaps += j.revolution - p - 1;
        }
        let us = |from: u64, to: u64| to.saturating_sub(from).max(1000) / 1000;
        if let Some(h) = &mut self.latency {
            let _ = h.record(us(j.unix_ns, at));
        }
        if published > 0 {
            if let Some(h) = &mut self.to_bridge {
                let _ = h.record(us(j.unix_ns, published));
            }
            if let Some(h) = &mut self.from_bridge {
                let _ = h.record(us(published, at));
            }
        }
    }

    fn sequence(&mut self, key: &str, kind: &'static str, v: &serde_json::Value) {
        let (Some(id), Some(seq)) = (v["bridge_id"].as_str(), v["bridge_seq"].as_u64()) else {
            return;
        };
        let k = (key.to_string(), kind);
        if let Some((pid, pseq)) = self.last_seq.get(&k)
            && pid == id
            && seq > pseq + 1
            && self.counting
        {
            self.sequence_gaps += seq - pseq - 1;
        }
        self.last_seq.insert(k, (id.to_string(), seq));
    }
}

/// The measuring fleet subscriber: every trend record and alarm through `f`'s endpoints.
pub struct Subscriber {
    tally: Arc<Mutex<Tally>>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _session: zenoh::Session,
}

impl Subscriber {
    pub fn open(f: &FleetConfig) -> Result<Self, FleetError> {
        let s = session::open(f, Role::Viewer { retry: true })?;
        let h = || hdrhistogram::Histogram::new_with_bounds(1, 600_000_000, 3).ok();
        let tally = Arc::new(Mutex::new(Tally {
            latency: h(),
            to_bridge: h(),
            from_bridge: h(),
            ..Tally::default()
        }));
        // Zenoh's receive thread only stamps the arrival and hands the bytes on; the
        // parsing and counting happen on a thread of their own, so that they do not
        // hold up the next message and count as network latency.
        let (tx, rx) = std::sync::mpsc::channel::<(&'static str, String, u64, Vec<u8>)>();
        let t = Arc::clone(&tally);
        std::thread::Builder::new()
            .name("fleet-bench-tally".into())
            .spawn(move || {
                for (kind, key, at, bytes) in rx {
                    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
                        continue;
                    };
                    let mut t = t.lock().unwrap_or_else(|p| p.into_inner());
                    t.sequence(&key, kind, &v);
                    if kind == "alarm" {
                        for r in v["records"].as_array().into_iter().flatten() {
                            let m = format!("{}/{}/{}", r["site"], r["host"], r["machine"]);
                            t.sequence(&m, "alarm", r);
                            if t.counting {
                                t.alarm += 1;
                            }
                        }
                        continue;
                    }
                    let published = v["sent_unix_ns"].as_u64().unwrap_or(0);
                    for r in v["records"].as_array().into_iter().flatten() {
                        t.record(r, at, published);
                    }
                }
            })
            .map_err(|e| FleetError::zenoh("starting the tally thread", e))?;
        let mut subs = Vec::new();
        // Trend records and alarms from the hosts' batch keys.
        for (pattern, kind) in [("*/*/trend-batch", "trend"), ("*/*/alarm-batch", "alarm")] {
            let tx = tx.clone();
            let sub = s
                .declare_subscriber(format!("{ROOT}/{pattern}"))
                .callback(move |x: zenoh::sample::Sample| {
                    let at = unix_ns();
                    let key = x.key_expr().as_str().to_string();
                    let _ = tx.send((kind, key, at, x.payload().to_bytes().into_owned()));
                })
                .wait()
                .map_err(|e| FleetError::zenoh(format!("subscribing to {pattern}"), e))?;
            subs.push(sub);
        }
        Ok(Self {
            tally,
            _subs: subs,
            _session: s,
        })
    }

    /// Machines heard from so far.
    pub fn machines(&self) -> usize {
        self.tally.lock().map_or(0, |t| t.last_rev.len())
    }

    /// Starts counting (after the warm-up).
    pub fn start_counting(&self) {
        if let Ok(mut t) = self.tally.lock() {
            t.counting = true;
        }
    }

    /// What was counted since [`Subscriber::start_counting`].
    pub fn seen(&self) -> Seen {
        let t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        let q = |h: &Option<hdrhistogram::Histogram<u64>>| {
            h.as_ref().map_or([f64::NAN; 3], |h| {
                [
                    h.value_at_quantile(0.5) as f64 / 1000.0,
                    h.value_at_quantile(0.99) as f64 / 1000.0,
                    h.max() as f64 / 1000.0,
                ]
            })
        };
        Seen {
            trend: t.trend,
            alarm: t.alarm,
            machines: t.last_rev.len(),
            revolution_gaps: t.revolution_gaps,
            sequence_gaps: t.sequence_gaps,
            latency_ms: q(&t.latency),
            to_bridge_publish_ms: q(&t.to_bridge),
            bridge_to_subscriber_ms: q(&t.from_bridge),
        }
    }
}
