//! This host's machines over iceoryx2: a poller thread finds them by service discovery
//! and asks their daemons for their status every second (as the fleet bridge does, with
//! the same kept-open clients and timeouts), and a pump thread moves their alarm lines
//! and trend records from shared memory into the [`Store`] (alarms every 100 ms, trends
//! every 300 ms), so an ALERT reaches the pages within a sweep of the detector raising it.

use crate::WebError;
use crate::metrics::DetectorFigures;
use crate::store::Store;
use gearwatch_fleet::MachineKey;
use gearwatch_fleet::records::TrendJson;
use gearwatch_fleet::watched::{Clients, ask_all, state_record};
use gearwatch_ipc::detector::{self, JsonMessage, alarm_subscriber};
use gearwatch_ipc::trend::{TrendRecord, trend_subscriber};
use gearwatch_ipc::{self as ipc, discovery};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ipc as iox;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often daemons are asked for their status and machines looked for.
const POLL_EVERY: Duration = Duration::from_secs(1);
/// How often the alarm services are swept: an ALERT reaches the pages within this (well
/// inside the view's 1 s target). A receive on an empty service is most of the view's
/// cost on a large host, so the trend services, whose records only feed the charts'
/// one-second buckets, are swept every [`TREND_EVERY`] sweeps.
const PUMP_EVERY: Duration = Duration::from_millis(100);
const TREND_EVERY: u32 = 3;
/// The largest share of the poller's time that service discovery may take: it parses
/// every service's description, which on a host with a thousand machines was most of
/// the view's CPU when done every second (`gearctl web-bench`); a new machine there
/// shows after a few discoveries' worth of seconds, on a small host within a second.
const DISCOVERY_SHARE: f64 = 0.02;
/// Discoveries in a row without a daemon before a machine shows as unreachable.
const GONE_AFTER: u32 = 2;

/// Where this host's machines sit in the store's keys.
#[derive(Debug, Clone)]
pub struct Place {
    pub site: String,
    pub host: String,
}

impl Place {
    pub fn key(&self, machine: &str) -> MachineKey {
        MachineKey {
            site: self.site.clone(),
            host: self.host.clone(),
            machine: machine.into(),
        }
    }
}

/// Starts the poller and the pump; they run until `stop` is set.
pub fn spawn(
    store: Arc<Store>,
    place: Place,
    stop: Arc<AtomicBool>,
) -> Result<Vec<JoinHandle<()>>, WebError> {
    let (tx, rx) = mpsc::channel::<BTreeSet<String>>();
    let (s1, p1, st1) = (Arc::clone(&store), place.clone(), Arc::clone(&stop));
    let poller = std::thread::Builder::new()
        .name("web-poller".into())
        .spawn(move || {
            if let Err(e) = poll_loop(&s1, &p1, &st1, &tx) {
                tracing::error!("this host's machines are not polled: {e}");
            }
        })
        .map_err(|e| WebError::Io("starting the poller thread".into(), e))?;
    let pump = std::thread::Builder::new()
        .name("web-pump".into())
        .spawn(move || {
            if let Err(e) = pump_loop(&store, &place, &stop, &rx) {
                tracing::error!("this host's alarms and trends are not read: {e}");
            }
        })
        .map_err(|e| WebError::Io("starting the pump thread".into(), e))?;
    Ok(vec![poller, pump])
}

fn poll_loop(
    store: &Store,
    place: &Place,
    stop: &AtomicBool,
    tx: &mpsc::Sender<BTreeSet<String>>,
) -> Result<(), WebError> {
    let node = ipc::node("gearwatch-web-poll")?;
    let mut clients: BTreeMap<String, Clients> = BTreeMap::new();
    let mut missing: BTreeMap<String, u32> = BTreeMap::new();
    let mut found: BTreeMap<String, discovery::Running> = BTreeMap::new();
    let mut next_discovery = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let t0 = Instant::now();
        if t0 >= next_discovery {
            match discovery::running_machines() {
                Ok(f) => found = f,
                Err(e) => tracing::warn!("service discovery failed: {e}"),
            }
            // Listing every service of a large host is the poller's dearest step: at
            // most a share of its time, as in the bridge (which allows it more).
            next_discovery = t0 + POLL_EVERY.max(t0.elapsed().div_f64(DISCOVERY_SHARE));
            for (m, n) in missing.iter_mut() {
                if !found.contains_key(m) {
                    *n += 1;
                    if *n == GONE_AFTER {
                        store.reachable(&place.key(m), false);
                        clients.remove(m);
                    }
                }
            }
            for m in found.keys() {
                missing.insert(m.clone(), 0);
            }
            let _ = tx.send(found.keys().cloned().collect());
        }
        let machines: Vec<(String, bool)> = found
            .values()
            .map(|r| (r.machine.clone(), !r.simulator_pids.is_empty()))
            .collect();
        ask_all(&node, &mut clients, &machines, |a| {
            let key = place.key(&a.machine);
            if let Some(d) = &a.detector {
                store.metrics.detector(
                    &key,
                    &DetectorFigures {
                        frames_processed: d.monitor.frames_processed,
                        frames_lost: d.frames_lost,
                        baseline_ready: d.monitor.baseline_ready,
                        baseline_learnt_unix_s: d.baseline_learnt_unix_s,
                        frame_to_decision_us: d.frame_to_decision_us,
                    },
                );
            }
            store.state(&key, &state_record(&a, None), true);
            !stop.load(Ordering::Relaxed)
        });
        let left = POLL_EVERY.saturating_sub(t0.elapsed());
        let t_end = Instant::now() + left;
        while Instant::now() < t_end && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    Ok(())
}

/// One machine's alarm and trend subscribers (opened once its detector's services exist).
#[derive(Default)]
struct Ports {
    alarms: Option<Subscriber<iox::Service, JsonMessage, ()>>,
    trend: Option<Subscriber<iox::Service, TrendRecord, ()>>,
}

fn pump_loop(
    store: &Store,
    place: &Place,
    stop: &AtomicBool,
    rx: &mpsc::Receiver<BTreeSet<String>>,
) -> Result<(), WebError> {
    let node = ipc::node("gearwatch-web")?;
    let mut ports: BTreeMap<String, Ports> = BTreeMap::new();
    let mut sweep = 0u32;
    while !stop.load(Ordering::Relaxed) {
        sweep = sweep.wrapping_add(1);
        if let Some(list) = rx.try_iter().last() {
            ports.retain(|m, _| list.contains(m));
            for m in list {
                let p = ports.entry(m.clone()).or_default();
                if p.alarms.is_none() {
                    p.alarms = alarm_subscriber(&node, &m).ok();
                }
                if p.trend.is_none() {
                    p.trend = trend_subscriber(&node, &m).ok();
                }
            }
        }
        for (m, p) in &ports {
            let key = place.key(m);
            if let Some(sub) = &p.alarms {
                while let Ok(Some(msg)) = sub.receive() {
                    match serde_json::from_str(msg.payload().text()) {
                        Ok(v) => store.alarm(&key, v),
                        Err(_) => tracing::warn!(machine = %m, "an alarm that is not JSON skipped"),
                    }
                }
            }
            if let Some(sub) = &p.trend
                && sweep.is_multiple_of(TREND_EVERY)
            {
                while let Ok(Some(r)) = sub.receive() {
                    if let Some(j) = TrendJson::of(m, r.payload()) {
                        store.trend(&key, &j);
                    }
                }
            }
        }
        std::thread::sleep(PUMP_EVERY);
    }
    Ok(())
}

/// Acknowledges the latched alarms of a machine on this host (its detector's ACK
/// request); returns the detector's reply.
pub fn acknowledge(machine: &str) -> Result<serde_json::Value, WebError> {
    // One node per request: acknowledgements are rare, and a node is not shared
    // between threads.
    static NODE_LOCK: Mutex<()> = Mutex::new(());
    let _g = NODE_LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let node = ipc::node("gearwatch-web-ack")?;
    let req = detector::DetectorRequest {
        kind: detector::kind::ACK,
        reserved: 0,
    };
    let reply = detector::request(&node, machine, req, Duration::from_secs(2))?;
    let v: serde_json::Value = serde_json::from_str(reply.text())
        .unwrap_or_else(|_| serde_json::json!({"text": reply.text()}));
    if reply.ok == 0 {
        return Err(WebError::Refused(v.to_string()));
    }
    Ok(v)
}
