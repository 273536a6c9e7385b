//! What `gearctl fleet` reads: a snapshot of every machine on every reachable host
//! (liveliness tokens + status queries), or a [`Follower`] of state changes, alarms and
//! machines appearing or disappearing (from the hosts' alarm and state batch keys and
//! the liveliness tokens), with loss counted from the bridges' sequence numbers.

use super::records::{FleetEntry, LastAlarm, Stamp, StateRecord};
use super::session::{self, Role};
use super::{FleetError, MachineKey, ROOT};
use gearwatch_config::fleet::FleetConfig;
use gearwatch_detect::{State, StateChange};
use std::collections::BTreeMap;
use std::sync::mpsc;
use std::time::Duration;
use zenoh::Wait;
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::sample::{Sample, SampleKind};

/// Every machine the reachable bridges watch, sorted by site, host, machine. Endpoints
/// that are down are skipped (each is tried once); `wait` bounds each query.
pub fn snapshot(f: &FleetConfig, wait: Duration) -> Result<Vec<FleetEntry>, FleetError> {
    let s = session::open(f, Role::Viewer { retry: false })?;
    let mut alive = std::collections::BTreeSet::new();
    let tokens = s
        .liveliness()
        .get(format!("{ROOT}/*/*/*"))
        .timeout(wait)
        .wait()
        .map_err(|e| FleetError::zenoh("asking for the machines' liveliness tokens", e))?;
    while let Ok(reply) = tokens.recv() {
        if let Ok(sample) = reply.result()
            && let Some((k, leaf)) = MachineKey::from_key(sample.key_expr().as_str())
            && leaf.is_empty()
        {
            alive.insert(k);
        }
    }
    let replies = s
        .get(format!("{ROOT}/*/*/*/status"))
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(wait)
        .wait()
        .map_err(|e| FleetError::zenoh("querying the machines' status", e))?;
    let mut out: BTreeMap<MachineKey, FleetEntry> = BTreeMap::new();
    while let Ok(reply) = replies.recv() {
        let Ok(sample) = reply.result() else { continue };
        let Some((k, _)) = MachineKey::from_key(sample.key_expr().as_str()) else {
            continue;
        };
        let text = sample
            .payload()
            .try_to_string()
            .unwrap_or_default()
            .to_string();
        let state: Option<StateRecord> = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| serde_json::from_value(v["state"].clone()).ok());
        let reachable = alive.contains(&k);
        let e = match state {
            Some(st) => FleetEntry::of(&k, &st, reachable),
            None => unknown(&k, reachable, "the bridge has not polled this machine yet"),
        };
        out.insert(k, e);
    }
    for k in alive {
        out.entry(k.clone())
            .or_insert_with(|| unknown(&k, true, "no status answer"));
    }
    Ok(out.into_values().collect())
}

/// An entry for a machine whose state is not known.
fn unknown(k: &MachineKey, reachable: bool, why: &str) -> FleetEntry {
    FleetEntry {
        site: k.site.clone(),
        host: k.host.clone(),
        machine: k.machine.clone(),
        state: State::NotOk,
        since: None,
        estimated_depth_mm: None,
        last_alarm: None,
        reachable,
        reason: why.into(),
        event: None,
    }
}

/// What a follower listens to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Follow {
    /// State changes, alarms, reachability.
    Everything,
    /// Alarms only.
    Alarms,
}

enum Incoming {
    Live(Sample),
    /// One of a host's batch keys: `"alarm"` (`alarm-batch`) or `"state"` (`state-batch`).
    Batch(&'static str, Sample),
}

/// Follows the fleet as it changes.
pub struct Follower {
    rx: mpsc::Receiver<Incoming>,
    entries: BTreeMap<MachineKey, FleetEntry>,
    seqs: BTreeMap<(MachineKey, &'static str), Stamp>,
    /// Events taken from a batch and not handed out yet.
    pending: std::collections::VecDeque<(FleetEntry, Option<serde_json::Value>)>,
    /// Records missing from the bridges' sequences so far.
    pub lost: u64,
    // Kept last: the subscribers drop before their session.
    _subs: Vec<Box<dyn std::any::Any + Send>>,
    _session: zenoh::Session,
}

impl Follower {
    /// Opens a session that keeps trying the endpoints that are down, and subscribes:
    /// to the hosts' alarm and state batch keys (not the machines' own keys, whose
    /// per-message match against every declared key stalls a receiver of a large fleet),
    /// and to the machines' liveliness tokens.
    pub fn open(f: &FleetConfig, what: Follow) -> Result<Self, FleetError> {
        let s = session::open(f, Role::Viewer { retry: true })?;
        let (tx, rx) = mpsc::channel();
        let mut subs: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
        let sub = |leaf: &str, kind: &'static str| {
            let tx = tx.clone();
            s.declare_subscriber(format!("{ROOT}/*/*/{leaf}"))
                .callback(move |x| {
                    let _ = tx.send(Incoming::Batch(kind, x));
                })
                .wait()
                .map_err(|e| FleetError::zenoh(format!("subscribing to {leaf}"), e))
        };
        subs.push(Box::new(sub("alarm-batch", "alarm")?));
        if what == Follow::Everything {
            subs.push(Box::new(sub("state-batch", "state")?));
            let tx = tx.clone();
            let live = s
                .liveliness()
                .declare_subscriber(format!("{ROOT}/*/*/*"))
                .history(true)
                .callback(move |x| {
                    let _ = tx.send(Incoming::Live(x));
                })
                .wait()
                .map_err(|e| FleetError::zenoh("subscribing to liveliness", e))?;
            subs.push(Box::new(live));
        }
        Ok(Self {
            rx,
            entries: BTreeMap::new(),
            seqs: BTreeMap::new(),
            pending: Default::default(),
            lost: 0,
            _subs: subs,
            _session: s,
        })
    }

    /// The next event (an entry with `event` set, and for alarms the alarm record's JSON),
    /// or `None` when nothing happened within `timeout`.
    pub fn next(&mut self, timeout: Duration) -> Option<(FleetEntry, Option<serde_json::Value>)> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if let Some(e) = self.pending.pop_front() {
                return Some(e);
            }
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.rx.recv_timeout(left).ok()? {
                Incoming::Live(sample) => {
                    if let Some(e) = self.live(&sample) {
                        return Some(e);
                    }
                }
                Incoming::Batch(kind, sample) => self.batch(kind, &sample),
            }
        }
    }

    fn entry(&mut self, k: &MachineKey) -> &mut FleetEntry {
        self.entries
            .entry(k.clone())
            .or_insert_with(|| unknown(k, true, "no state record yet"))
    }

    /// Counts records missing between two of one bridge's sequence numbers.
    fn sequence(&mut self, k: &MachineKey, kind: &'static str, v: &serde_json::Value) {
        let Ok(st) = serde_json::from_value::<Stamp>(v.clone()) else {
            return;
        };
        if let Some(prev) = self.seqs.get(&(k.clone(), kind))
            && prev.bridge_id == st.bridge_id
            && st.bridge_seq > prev.bridge_seq + 1
        {
            self.lost += st.bridge_seq - prev.bridge_seq - 1;
        }
        self.seqs.insert((k.clone(), kind), st);
    }

    /// A liveliness token that came or went.
    fn live(&mut self, sample: &Sample) -> Option<(FleetEntry, Option<serde_json::Value>)> {
        let (k, _) = MachineKey::from_key(sample.key_expr().as_str())?;
        let up = sample.kind() == SampleKind::Put;
        let e = self.entry(&k);
        if e.event.is_some() && e.reachable == up {
            return None;
        }
        e.reachable = up;
        let mut out = e.clone();
        out.event = Some(if up { "reachable" } else { "unreachable" }.into());
        e.event = out.event.clone();
        Some((out, None))
    }

    /// A host's batch of alarms or states: each record's event, in order, to `pending`.
    fn batch(&mut self, kind: &'static str, sample: &Sample) {
        let Ok(text) = sample.payload().try_to_string() else {
            return;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            return;
        };
        let records = match v {
            serde_json::Value::Object(mut m) => m.remove("records"),
            _ => None,
        };
        let Some(serde_json::Value::Array(records)) = records else {
            return;
        };
        for r in records {
            let k = MachineKey {
                site: r["site"].as_str().unwrap_or_default().into(),
                host: r["host"].as_str().unwrap_or_default().into(),
                machine: r["machine"].as_str().unwrap_or_default().into(),
            };
            if let Some(e) = self.take(k, kind, r) {
                self.pending.push_back(e);
            }
        }
    }

    /// One machine's alarm or state record: the event it makes, if any.
    fn take(
        &mut self,
        k: MachineKey,
        leaf_kind: &'static str,
        v: serde_json::Value,
    ) -> Option<(FleetEntry, Option<serde_json::Value>)> {
        self.sequence(&k, leaf_kind, &v);
        if leaf_kind == "alarm" {
            let c: StateChange = serde_json::from_value(v.clone()).ok()?;
            let e = self.entry(&k);
            e.reachable = true;
            e.state = c.state;
            e.since = Some(c.time.clone());
            e.estimated_depth_mm = c.estimated_depth_mm;
            e.reason = c.reason.clone();
            e.last_alarm = Some(LastAlarm {
                time: c.time,
                state: c.state,
                previous_state: c.previous_state,
                reason: c.reason,
            });
            let mut out = e.clone();
            out.event = Some("alarm".into());
            e.event = out.event.clone();
            return Some((out, Some(v)));
        }
        let st: StateRecord = serde_json::from_value(v).ok()?;
        let e = self.entry(&k);
        let changed = e.event.is_none() || e.state != st.state || e.since != st.since;
        let fresh = FleetEntry::of(&k, &st, true);
        *e = FleetEntry {
            event: e.event.clone(),
            ..fresh
        };
        if !changed {
            return None;
        }
        let mut out = e.clone();
        out.event = Some("state".into());
        e.event = out.event.clone();
        Some((out, None))
    }
}
