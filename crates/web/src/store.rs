//! What the live view knows: every machine's latest view (state, since, severity, last
//! alarm, reachability), its bounded trend ([`crate::trend`]) and its recent alarms,
//! and the event hub the pages' Server-Sent Events streams read from. Both sources (this
//! host over iceoryx2, a fleet over Zenoh) feed it the fleet's record shapes: state
//! records, trend records and alarm lines.

use crate::metrics::Metrics;
use crate::trend::{Point, Trend};
use gearwatch_detect::State;
use gearwatch_fleet::MachineKey;
use gearwatch_fleet::records::{LastAlarm, StateRecord, TrendJson, unix_ns};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, MutexGuard};

/// Alarm lines kept per machine.
pub const ALARMS_KEPT: usize = 500;
/// Events an SSE client may have waiting before it is dropped (it reconnects and starts
/// from a fresh snapshot, so a slow page never holds the server's memory).
pub const CLIENT_QUEUE: usize = 8192;
/// A machine's depth estimate moving by less than this does not update the overview.
const DEPTH_STEP_MM: f64 = 0.05;
/// The overview hears about a machine's new severity at most this often (ms), unless
/// its state changed.
const VIEW_EVERY_MS: u64 = 2_000;

/// One machine on the overview (`/api/machines`): its state record (the fleet's shape,
/// flattened into the same JSON object) and what the view adds.
#[derive(Debug, Clone, Serialize)]
pub struct MachineView {
    /// `site/host/machine`: the machine's name in the API's paths.
    pub id: String,
    pub site: String,
    pub host: String,
    /// State, since, reason, severity, which daemons answer; `last_alarm` is the latest
    /// ALERT or DANGER the machine raised.
    #[serde(flatten)]
    pub record: StateRecord,
    /// A detector or bridge for it answers.
    pub reachable: bool,
    /// The latest trend record's speed, and decision over its threshold (ALERT at 1).
    pub speed_rpm: Option<f64>,
    pub sequential: Option<f64>,
    /// When this server last heard of the machine (ms since the Unix epoch).
    pub updated_unix_ms: u64,
}

impl MachineView {
    /// What the pages are sent a change of (besides the severity).
    fn shown(&self) -> (State, Option<String>, bool, bool, bool) {
        let r = &self.record;
        (
            r.state,
            r.since.clone(),
            self.reachable,
            r.detector,
            r.simulator,
        )
    }
}

/// A machine's place in the store.
struct Entry {
    view: MachineView,
    trend: Trend,
    alarms: VecDeque<serde_json::Value>,
    /// When the overview was last sent this machine (ms).
    sent_ms: u64,
    sent_depth: Option<f64>,
}

/// An SSE client: what it wants besides the overview's machine events.
struct Client {
    /// Trend points and alarms of this machine id.
    machine: Option<String>,
    tx: SyncSender<Arc<str>>,
}

#[derive(Default)]
struct Inner {
    machines: BTreeMap<MachineKey, Entry>,
    clients: Vec<Client>,
}

/// The store, shared by the sources, the HTTP workers and the metrics.
#[derive(Default)]
pub struct Store {
    inner: Mutex<Inner>,
    pub metrics: Metrics,
}

fn now_ms() -> u64 {
    unix_ns() / 1_000_000
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// One SSE message: `event: KIND` and the JSON as its data.
fn sse(kind: &str, data: &impl Serialize) -> Arc<str> {
    let json = serde_json::to_string(data).unwrap_or_else(|_| "null".into());
    format!("event: {kind}\ndata: {json}\n\n").into()
}

impl Inner {
    fn entry(&mut self, k: &MachineKey) -> &mut Entry {
        self.machines.entry(k.clone()).or_insert_with(|| Entry {
            view: MachineView {
                id: k.to_string(),
                site: k.site.clone(),
                host: k.host.clone(),
                record: StateRecord {
                    machine: k.machine.clone(),
                    state: State::NotOk,
                    since: None,
                    reason: "no state heard yet".into(),
                    estimated_depth_mm: None,
                    depth_range_mm: None,
                    last_alarm: None,
                    detector: false,
                    simulator: false,
                },
                reachable: true,
                speed_rpm: None,
                sequential: None,
                updated_unix_ms: now_ms(),
            },
            trend: Trend::default(),
            alarms: VecDeque::new(),
            sent_ms: 0,
            sent_depth: None,
        })
    }

    /// Sends `msg` to every client `to` accepts; drops those that are gone or full.
    fn broadcast(&mut self, msg: &Arc<str>, to: impl Fn(&Client) -> bool) {
        self.clients.retain(|c| {
            if !to(c) {
                return true;
            }
            match c.tx.try_send(Arc::clone(msg)) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) => {
                    tracing::warn!("an event stream fell {CLIENT_QUEUE} events behind: dropped (the page reconnects)");
                    false
                }
                Err(TrySendError::Disconnected(_)) => false,
            }
        });
    }

    /// Sends the machine's view to every client.
    fn send_view(&mut self, k: &MachineKey) {
        let Some(e) = self.machines.get_mut(k) else {
            return;
        };
        e.sent_ms = now_ms();
        e.sent_depth = e.view.record.estimated_depth_mm;
        let msg = sse("machine", &e.view);
        self.broadcast(&msg, |_| true);
    }
}

impl Store {
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A worker that panicked while holding the lock left plain data behind: go on.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A machine's state record (a bridge's, or built from a local detector's status).
    /// A record whose `since` is older than the state already shown (an answer that
    /// crossed an alarm) does not take the state back.
    pub fn state(&self, k: &MachineKey, r: &StateRecord, reachable: bool) {
        self.metrics.state(k, r.state, r.detector, reachable);
        let mut g = self.lock();
        let e = g.entry(k);
        let v = &mut e.view;
        let before = v.shown();
        let stale = r.detector
            && matches!((&r.since, &v.record.since), (Some(a), Some(b)) if a < b)
            && r.state != v.record.state;
        let mut rec = r.clone();
        if stale {
            rec.state = v.record.state;
            rec.since = v.record.since.take();
            rec.reason = std::mem::take(&mut v.record.reason);
        }
        if rec.last_alarm.is_none() {
            rec.last_alarm = v.record.last_alarm.take();
        }
        v.record = rec;
        v.reachable = reachable;
        v.updated_unix_ms = now_ms();
        let after = v.shown();
        let depth_moved = match (e.sent_depth, v.record.estimated_depth_mm) {
            (Some(a), Some(b)) => (a - b).abs() >= DEPTH_STEP_MM,
            (a, b) => a.is_some() != b.is_some(),
        };
        let due = depth_moved && now_ms() >= e.sent_ms + VIEW_EVERY_MS;
        if before != after || due {
            g.send_view(k);
        }
    }

    /// A machine became reachable or unreachable (its bridge's liveliness token, or its
    /// daemons found or gone on this host).
    pub fn reachable(&self, k: &MachineKey, up: bool) {
        self.metrics.reachable(k, up);
        let mut g = self.lock();
        let e = g.entry(k);
        if e.view.reachable != up {
            e.view.reachable = up;
            e.view.updated_unix_ms = now_ms();
            g.send_view(k);
        }
    }

    /// One judged revolution.
    pub fn trend(&self, k: &MachineKey, r: &TrendJson) {
        self.metrics.trend(k, r);
        let mut p = Point::single(r.unix_ns / 1_000_000, r.state.as_str());
        p.speed_rpm = r.speed_rpm;
        p.load_nm = r.load_nm;
        p.sequential = r.sequential;
        p.z_matched_fast = r.z_matched_fast;
        p.z_matched_slow = r.z_matched_slow;
        p.z_fast = r.z_fast;
        p.z_slow = r.z_slow;
        p.residual_rms = r.residual_rms;
        p.residual_kurtosis = r.residual_kurtosis;
        p.depth_mm = r.estimated_depth_mm.unwrap_or(f64::NAN);
        let [lo, hi] = r.depth_range_mm.unwrap_or([f64::NAN; 2]);
        (p.depth_low_mm, p.depth_high_mm) = (lo, hi);
        let mut g = self.lock();
        let e = g.entry(k);
        e.trend.add(&p);
        e.view.speed_rpm = finite(r.speed_rpm);
        e.view.sequential = finite(r.sequential);
        e.view.updated_unix_ms = now_ms();
        // The page gets the record's bucket as it stands (the API's shape), which it
        // replaces while the bucket fills.
        let bucket = e.trend.latest().copied().unwrap_or(p);
        // Only a machine page wants trend points: no id built for a record when none is
        // open.
        if !g.clients.iter().any(|c| c.machine.is_some()) {
            return;
        }
        let id = k.to_string();
        if g.clients
            .iter()
            .any(|c| c.machine.as_deref() == Some(id.as_str()))
        {
            let msg = sse("trend", &serde_json::json!({"id": id, "point": bucket}));
            g.broadcast(&msg, |c| c.machine.as_deref() == Some(id.as_str()));
        }
    }

    /// One alarm line (a state change or an acknowledgement), as the detector logged it.
    /// A state change sets the machine's state at once: this is the path an ALERT takes
    /// to the pages.
    pub fn alarm(&self, k: &MachineKey, line: serde_json::Value) {
        let change = line.get("event").and_then(|e| e.as_str()) == Some("state_change");
        let state: Option<State> = line
            .get("state")
            .and_then(|s| serde_json::from_value(s.clone()).ok());
        let mut g = self.lock();
        let e = g.entry(k);
        e.alarms.push_back(line.clone());
        if e.alarms.len() > ALARMS_KEPT {
            e.alarms.pop_front();
        }
        let text = |key: &str| line.get(key).and_then(|v| v.as_str()).map(str::to_string);
        let mut new_state = None;
        if change && let Some(s) = state {
            let since = text("time");
            // The history a subscriber is handed on start can be older than the state
            // already shown.
            let older = matches!((&since, &e.view.record.since), (Some(a), Some(b)) if a < b);
            if !older {
                e.view.record.state = s;
                e.view.record.since = since.clone();
                e.view.record.reason = text("reason").unwrap_or_default();
                // The line's severity, so an ALERT shows its depth at once.
                if let Some(q) = line.get("estimated_depth_mm").and_then(|v| v.as_f64()) {
                    e.view.record.estimated_depth_mm = Some(q);
                    e.view.record.depth_range_mm = line
                        .get("depth_range_mm")
                        .and_then(|r| serde_json::from_value(r.clone()).ok());
                }
                new_state = Some(s);
            }
            if matches!(s, State::Alert | State::Danger) {
                let prev = line
                    .get("previous_state")
                    .and_then(|p| serde_json::from_value(p.clone()).ok())
                    .unwrap_or(State::NotOk);
                e.view.record.last_alarm = Some(LastAlarm {
                    time: since.unwrap_or_default(),
                    state: s,
                    previous_state: prev,
                    reason: text("reason").unwrap_or_default(),
                });
            }
        }
        e.view.updated_unix_ms = now_ms();
        let id = k.to_string();
        let msg = sse("alarm", &serde_json::json!({"id": id, "alarm": line}));
        g.broadcast(&msg, |c| c.machine.as_deref() == Some(id.as_str()));
        if change {
            g.send_view(k);
        }
        drop(g);
        if let Some(s) = new_state {
            self.metrics.state_only(k, s);
        }
    }

    /// Every machine's view, by id.
    pub fn machines(&self) -> Vec<MachineView> {
        self.lock()
            .machines
            .values()
            .map(|e| e.view.clone())
            .collect()
    }

    /// The key of machine `id`: `site/host/machine`, or a bare machine name that only
    /// one site and host has.
    pub fn resolve(&self, id: &str) -> Option<MachineKey> {
        let g = self.lock();
        if let Ok(k) = MachineKey::parse(id) {
            return g.machines.contains_key(&k).then_some(k);
        }
        let mut it = g.machines.keys().filter(|k| k.machine == id);
        match (it.next(), it.next()) {
            (Some(k), None) => Some(k.clone()),
            _ => None,
        }
    }

    /// A machine's trend since `since_ms`.
    pub fn trend_since(&self, k: &MachineKey, since_ms: u64) -> Vec<Point> {
        self.lock()
            .machines
            .get(k)
            .map(|e| e.trend.since(since_ms))
            .unwrap_or_default()
    }

    /// A machine's recent alarm lines, oldest first.
    pub fn alarms(&self, k: &MachineKey) -> Vec<serde_json::Value> {
        self.lock()
            .machines
            .get(k)
            .map(|e| e.alarms.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// A new event stream: the snapshot of every machine first, then every change
    /// (and, for `machine`, its trend points and alarms).
    pub fn subscribe(&self, machine: Option<String>) -> Receiver<Arc<str>> {
        let (tx, rx) = sync_channel(CLIENT_QUEUE);
        let mut g = self.lock();
        let views: Vec<MachineView> = g.machines.values().map(|e| e.view.clone()).collect();
        let _ = tx.try_send(sse("snapshot", &views));
        g.clients.push(Client { machine, tx });
        rx
    }

    /// Event streams open.
    pub fn clients(&self) -> usize {
        self.lock().clients.len()
    }

    /// Trend buckets held over all machines (the store's memory is bounded by this).
    pub fn buckets(&self) -> usize {
        self.lock().machines.values().map(|e| e.trend.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(m: &str) -> MachineKey {
        MachineKey::parse(&format!("s/h/{m}")).unwrap()
    }

    fn change(time: &str, state: &str) -> serde_json::Value {
        serde_json::json!({"event": "state_change", "time": time, "state": state,
            "previous_state": "OK", "reason": "crack indication"})
    }

    #[test]
    fn an_alarm_sets_the_state_and_reaches_every_stream_at_once() {
        let s = Store::new();
        let k = key("gb1");
        let overview = s.subscribe(None);
        let page = s.subscribe(Some(k.to_string()));
        s.alarm(&k, change("2026-12-23T10:00:01.000Z", "ALERT"));
        let v = &s.machines()[0];
        assert_eq!(v.record.state, State::Alert);
        assert_eq!(v.record.last_alarm.as_ref().unwrap().state, State::Alert);
        let got: Vec<String> = overview.try_iter().map(|m| m.to_string()).collect();
        assert!(got[0].starts_with("event: snapshot"));
        assert!(
            got.iter()
                .any(|m| m.starts_with("event: machine") && m.contains("ALERT"))
        );
        let page: Vec<String> = page.try_iter().map(|m| m.to_string()).collect();
        assert!(page.iter().any(|m| m.starts_with("event: alarm")));
        // The machine's alarms go only to its page.
        assert!(!got.iter().any(|m| m.starts_with("event: alarm")));
    }

    #[test]
    fn an_answer_that_crossed_an_alarm_does_not_take_the_state_back() {
        let s = Store::new();
        let k = key("gb1");
        s.alarm(&k, change("2026-12-23T10:00:01.000Z", "ALERT"));
        let rec = |since: &str, state| StateRecord {
            machine: "gb1".into(),
            state,
            since: Some(since.into()),
            reason: "r".into(),
            estimated_depth_mm: Some(1.3),
            depth_range_mm: None,
            last_alarm: None,
            detector: true,
            simulator: true,
        };
        s.state(&k, &rec("2026-12-23T09:00:00.000Z", State::Ok), true);
        assert_eq!(s.machines()[0].record.state, State::Alert);
        assert_eq!(s.machines()[0].record.estimated_depth_mm, Some(1.3));
        s.state(&k, &rec("2026-12-23T10:05:00.000Z", State::Ok), true);
        assert_eq!(s.machines()[0].record.state, State::Ok);
        // An alarm from the history, older than what is shown, is listed, not applied.
        s.alarm(&k, change("2026-12-23T08:00:00.000Z", "DANGER"));
        assert_eq!(s.machines()[0].record.state, State::Ok);
        assert_eq!(s.alarms(&k).len(), 2);
    }

    #[test]
    fn a_bare_machine_name_resolves_only_when_it_is_unique() {
        let s = Store::new();
        s.reachable(&key("a"), true);
        s.reachable(&MachineKey::parse("s/other/a").unwrap(), true);
        s.reachable(&key("b"), true);
        assert_eq!(s.resolve("b"), Some(key("b")));
        assert_eq!(s.resolve("a"), None);
        assert_eq!(s.resolve("s/h/a"), Some(key("a")));
        assert_eq!(s.resolve("s/h/zz"), None);
    }

    #[test]
    fn a_stream_that_falls_behind_is_dropped_not_buffered_without_bound() {
        let s = Store::new();
        let _slow = s.subscribe(None);
        for i in 0..CLIENT_QUEUE + 10 {
            s.reachable(&key("m"), i % 2 == 0);
        }
        assert_eq!(s.clients(), 0);
    }
}
