//! One machine a bridge watches: its alarms and trend records from iceoryx2 onto Zenoh,
//! its state from the detector's (and simulator's) status ([`ask_all`], on the bridge's
//! poller thread) published on change and every [`STATE_EVERY`], its liveliness token,
//! and the cached status that answers `.../status` queries without waiting on a daemon.

use super::records::{LastAlarm, StateRecord, TrendJson, stamp, stamped_text};
use super::{FleetError, MachineKey};
use gearwatch_detect::{State, StateChange};
use gearwatch_ipc::control::{ControlReply, ControlRequest, control_service, kind as control_kind};
use gearwatch_ipc::detector::{
    self, DetectorRequest, DetectorStatus, JsonMessage, alarm_subscriber,
};
use gearwatch_ipc::trend::{TrendRecord, trend_subscriber};
use gearwatch_ipc::{Asker, IpcError, Pending};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{Node, ipc};
use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

/// A state record goes out at least this often, so a fleet view that joins late, or
/// missed a change, has the state within this time.
pub const STATE_EVERY: Duration = Duration::from_secs(5);
/// How long a status request to a local daemon may take (a stopped daemon must not
/// hold the bridge up for longer).
pub const ASK_TIMEOUT: Duration = Duration::from_millis(200);

/// Record kinds, each with its own sequence per machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Alarm = 0,
    Trend = 1,
    State = 2,
}

/// Records as published in one sweep, for the host's batch keys.
#[derive(Debug, Default)]
pub struct Batched {
    pub trends: Vec<String>,
    pub alarms: Vec<String>,
}

/// Counts of what one machine's pump moved.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Moved {
    pub alarms: u64,
    pub trends: u64,
    pub states: u64,
}

/// One watched machine.
pub struct Watched {
    pub key: MachineKey,
    bridge_id: String,
    alarms: Option<Subscriber<ipc::Service, JsonMessage, ()>>,
    trend: Option<Subscriber<ipc::Service, TrendRecord, ()>>,
    publishers: [Publisher<'static>; 3],
    seq: [u64; 3],
    /// Alarms older than this came from the service's history (raised before this
    /// bridge watched): they set `last_alarm` but are not published again.
    watched_since: SystemTime,
    last_alarm: Option<LastAlarm>,
    state: Option<StateRecord>,
    state_put: Option<Instant>,
    /// The latest status of each daemon, as JSON (`null` when it did not answer).
    detector_status: serde_json::Value,
    simulator_status: serde_json::Value,
    _token: LivelinessToken,
}

impl Watched {
    /// Starts watching `key.machine`: declares its publishers and liveliness token and
    /// subscribes to its alarm and trend services.
    pub fn new(
        node: &Node<ipc::Service>,
        session: &zenoh::Session,
        key: MachineKey,
        bridge_id: &str,
    ) -> Result<Self, FleetError> {
        let publisher = |leaf: &str| {
            // A declared key expression has its routes resolved once, not per record
            // (with many machines, matching every record's key costs more than sending).
            let ke = session
                .declare_keyexpr(key.key(leaf))
                .wait()
                .map_err(|e| FleetError::zenoh(format!("declaring {}", key.key(leaf)), e))?;
            session
                .declare_publisher(ke)
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(|e| FleetError::zenoh(format!("declaring {}", key.key(leaf)), e))
        };
        let publishers = [
            publisher("alarm")?,
            publisher("trend")?,
            publisher("state")?,
        ];
        let token = session
            .liveliness()
            .declare_token(key.base())
            .wait()
            .map_err(|e| FleetError::zenoh(format!("liveliness token {}", key.base()), e))?;
        let mut w = Self {
            bridge_id: bridge_id.into(),
            alarms: None,
            trend: None,
            publishers,
            seq: [0; 3],
            watched_since: SystemTime::now(),
            last_alarm: None,
            state: None,
            state_put: None,
            detector_status: serde_json::Value::Null,
            simulator_status: serde_json::Value::Null,
            _token: token,
            key,
        };
        w.subscribe(node)?;
        Ok(w)
    }

    fn subscribe(&mut self, node: &Node<ipc::Service>) -> Result<(), IpcError> {
        if self.alarms.is_none() {
            self.alarms = Some(alarm_subscriber(node, &self.key.machine)?);
        }
        if self.trend.is_none() {
            self.trend = Some(trend_subscriber(node, &self.key.machine)?);
        }
        Ok(())
    }

    /// Stamps and publishes one record; returns it as published.
    fn put(&mut self, kind: Kind, v: serde_json::Value) -> Result<String, FleetError> {
        let i = kind as usize;
        self.seq[i] += 1;
        let text = stamp(v, &self.key, &self.bridge_id, self.seq[i]).to_string();
        self.publishers[i].put(text.as_str()).wait().map_err(|e| {
            FleetError::zenoh(
                format!("publishing on {}", self.publishers[i].key_expr()),
                e,
            )
        })?;
        Ok(text)
    }

    /// Moves the alarms and trend records waiting in shared memory onto Zenoh; the
    /// records as published also go to `out` (for the host's batch keys).
    pub fn pump(&mut self, out: &mut Batched) -> Result<Moved, FleetError> {
        let mut moved = Moved::default();
        let mut alarms = Vec::new();
        if let Some(sub) = &self.alarms {
            while let Some(m) = sub
                .receive()
                .map_err(|e| IpcError::failed(format!("alarms of {}", self.key.machine), e))?
            {
                alarms.push(m.payload().text().to_string());
            }
        }
        for text in alarms {
            let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
                tracing::warn!(machine = %self.key, "an alarm that is not JSON skipped");
                continue;
            };
            let change: Option<StateChange> = serde_json::from_value(v.clone()).ok();
            let raised_before = change.as_ref().is_some_and(|c| {
                humantime::parse_rfc3339_weak(&c.time).is_ok_and(|t| t < self.watched_since)
            });
            if let Some(c) = &change {
                self.last_alarm = Some(LastAlarm {
                    time: c.time.clone(),
                    state: c.state,
                    previous_state: c.previous_state,
                    reason: c.reason.clone(),
                });
            }
            if !raised_before {
                out.alarms.push(self.put(Kind::Alarm, v)?);
                moved.alarms += 1;
            }
        }
        let mut records = Vec::new();
        if let Some(sub) = &self.trend {
            while let Some(r) = sub
                .receive()
                .map_err(|e| IpcError::failed(format!("trend of {}", self.key.machine), e))?
            {
                records.push(*r.payload());
            }
        }
        for r in records {
            if let Some(j) = TrendJson::of(&self.key.machine, &r) {
                // Serialised once, straight from the struct (no JSON tree per record).
                let i = Kind::Trend as usize;
                self.seq[i] += 1;
                let text = stamped_text(&j, &self.key, &self.bridge_id, self.seq[i]);
                self.publishers[i].put(text.as_str()).wait().map_err(|e| {
                    FleetError::zenoh(
                        format!("publishing on {}", self.publishers[i].key_expr()),
                        e,
                    )
                })?;
                out.trends.push(text);
                moved.trends += 1;
            }
        }
        Ok(moved)
    }

    /// Takes what [`ask_all`] found and publishes the state record when it changed or
    /// [`STATE_EVERY`] has passed; subscribes to services that appeared since (a
    /// detector started after the bridge). Returns the record as published, if it was
    /// (for the host's state batch).
    pub fn apply(
        &mut self,
        node: &Node<ipc::Service>,
        a: Answers,
    ) -> Result<Option<String>, FleetError> {
        if let Err(e) = self.subscribe(node) {
            tracing::debug!(machine = %self.key, "not subscribed yet: {e}");
        }
        let rec = state_record(&a, self.last_alarm.clone());
        self.simulator_status = a.simulator.unwrap_or(serde_json::Value::Null);
        self.detector_status = serde_json::to_value(&a.detector).unwrap_or_default();
        let changed = self.state.as_ref().is_none_or(|s| !s.same_state(&rec));
        let due = self.state_put.is_none_or(|t| t.elapsed() >= STATE_EVERY);
        self.state = Some(rec.clone());
        if changed || due {
            let text = self.put(Kind::State, serde_json::to_value(&rec).unwrap_or_default())?;
            self.state_put = Some(Instant::now());
            return Ok(Some(text));
        }
        Ok(None)
    }

    /// The answer to a status query: the state record and each daemon's latest status.
    pub fn status(&self) -> serde_json::Value {
        let v = serde_json::json!({
            "machine": self.key.machine,
            "state": self.state,
            "detector": self.detector_status,
            "simulator": self.simulator_status,
        });
        stamp(v, &self.key, &self.bridge_id, 0)
    }
}

/// The state record of a machine from what its daemons answered: the detector's state,
/// or NOT_OK when no detector answers.
pub fn state_record(a: &Answers, last_alarm: Option<LastAlarm>) -> StateRecord {
    let simulator = a.simulator_alive;
    match &a.detector {
        Some(d) => StateRecord {
            machine: a.machine.clone(),
            state: d.monitor.state,
            since: d.monitor.since.clone(),
            reason: d.monitor.reason.clone(),
            estimated_depth_mm: d.monitor.indicators.estimated_depth_mm,
            depth_range_mm: d.monitor.indicators.depth_range_mm,
            last_alarm,
            detector: true,
            simulator,
        },
        None => StateRecord {
            machine: a.machine.clone(),
            state: State::NotOk,
            since: None,
            reason: "no detector answers for this machine".into(),
            estimated_depth_mm: None,
            depth_range_mm: None,
            last_alarm,
            detector: false,
            simulator,
        },
    }
}

/// What a machine's daemons said when asked for their status.
#[derive(Debug, Clone)]
pub struct Answers {
    pub machine: String,
    /// A simulator node is alive for this machine (discovery's answer).
    pub simulator_alive: bool,
    pub detector: Option<DetectorStatus>,
    /// The simulator's status reply as JSON (`gearctl status --json`'s shape).
    pub simulator: Option<serde_json::Value>,
}

/// The poller's open clients of one machine's daemons (see [`ask_all`]).
#[derive(Default)]
pub struct Clients {
    detector: Option<Asker<DetectorRequest, JsonMessage>>,
    simulator: Option<Asker<ControlRequest, ControlReply>>,
}

/// A request to one daemon in a poll round: out, or settled (`None`: no reply, or the
/// request could not be sent).
enum Slot<Q: std::fmt::Debug + Copy + ZeroCopySend, R: std::fmt::Debug + Copy + ZeroCopySend> {
    Out(Pending<Q, R>),
    Settled(Option<R>),
}

impl<Q, R> Slot<Q, R>
where
    Q: std::fmt::Debug + Copy + ZeroCopySend,
    R: std::fmt::Debug + Copy + ZeroCopySend,
{
    /// Sends `req` on the kept client (opened first when there is none).
    fn send(
        client: &mut Option<Asker<Q, R>>,
        node: &Node<ipc::Service>,
        name: &str,
        req: Q,
    ) -> Self {
        if client.is_none() {
            *client = Asker::open(node, name).ok();
        }
        match client.as_ref().map(|c| c.send(req)) {
            Some(Ok(p)) => Slot::Out(p),
            _ => Slot::Settled(None),
        }
    }

    /// Takes the reply if it has come; true once settled.
    fn poll(&mut self) -> bool {
        if let Slot::Out(p) = self {
            match p.take() {
                Ok(None) => return false,
                Ok(r) => *self = Slot::Settled(r),
                Err(_) => *self = Slot::Settled(None),
            }
        }
        true
    }

    /// The reply, giving up on one still out.
    fn reply(self) -> Option<R> {
        match self {
            Slot::Settled(r) => r,
            Slot::Out(_) => None,
        }
    }
}

/// One machine's requests in a poll round.
struct Asking {
    machine: String,
    simulator_alive: bool,
    detector: Slot<DetectorRequest, JsonMessage>,
    simulator: Slot<ControlRequest, ControlReply>,
}

/// One poll of `machines` (name, whether a simulator is alive): asks every machine's
/// detector and (when alive) simulator for their status, all requests sent before any
/// reply is awaited, and hands each machine's [`Answers`] to `deliver` as soon as both
/// its replies are in, or at [`ASK_TIMEOUT`] after the sends for those still out. A
/// stopped daemon therefore delays only its own machine, by at most the timeout, once
/// per round. A client that failed or timed out is dropped and opened again at the
/// next round (the daemon may have restarted). Runs on the bridge's poller thread, so
/// no alarm waits for it. Returns false when `deliver` did (the bridge is stopping).
pub fn ask_all(
    node: &Node<ipc::Service>,
    clients: &mut BTreeMap<String, Clients>,
    machines: &[(String, bool)],
    mut deliver: impl FnMut(Answers) -> bool,
) -> bool {
    let status = ControlRequest {
        kind: control_kind::STATUS,
        ..Default::default()
    };
    let deadline = Instant::now() + ASK_TIMEOUT;
    let mut out: Vec<Asking> = Vec::with_capacity(machines.len());
    for (m, sim) in machines {
        let c = clients.entry(m.clone()).or_default();
        let detector = Slot::send(
            &mut c.detector,
            node,
            &detector::detector_service(m),
            DetectorRequest::default(),
        );
        let simulator = if *sim {
            Slot::send(&mut c.simulator, node, &control_service(m), status)
        } else {
            c.simulator = None;
            Slot::Settled(None)
        };
        out.push(Asking {
            machine: m.clone(),
            simulator_alive: *sim,
            detector,
            simulator,
        });
    }
    loop {
        let late = Instant::now() >= deadline;
        let mut i = 0;
        while i < out.len() {
            let a = &mut out[i];
            let settled = a.detector.poll() & a.simulator.poll();
            if !(settled || late) {
                i += 1;
                continue;
            }
            let a = out.swap_remove(i);
            let detector = a.detector.reply();
            let simulator = a.simulator.reply();
            if let Some(c) = clients.get_mut(&a.machine) {
                if detector.is_none() {
                    c.detector = None;
                }
                if simulator.is_none() {
                    c.simulator = None;
                }
            }
            let answers = Answers {
                detector: detector.and_then(|m| m.parse::<DetectorStatus>().ok()),
                simulator: simulator.map(|r| r.to_json(&a.machine)),
                machine: a.machine,
                simulator_alive: a.simulator_alive,
            };
            if !deliver(answers) {
                return false;
            }
        }
        if out.is_empty() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
