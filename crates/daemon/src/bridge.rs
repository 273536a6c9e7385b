//! The fleet bridge daemon (`gearwatch-bridge`): a poller thread finds this host's
//! machines by iceoryx2 service discovery (every second, less often on a large host)
//! and every second asks their daemons for their status (kept-open clients, every
//! request out before any reply is awaited, so a hung daemon delays neither a record
//! nor another machine's state); the main loop sweeps
//! every watched machine ([`Watched`]) every 20 ms, putting its alarms and trend records
//! on Zenoh and publishing its state, answers status queries from the poller's latest
//! answers and control queries only when allowed; the machines named in
//! `forward_frames` have their frames forwarded, each on its own thread. Machines that
//! appear or vanish are picked up without a restart. SIGINT/SIGTERM stop it after the
//! current sweep, so every alarm read from shared memory has been put on Zenoh.
//!
//! Read-only by default: nothing arriving over Zenoh reaches a simulator or a detector
//! unless the bridge runs with `allow_control`, which it refuses to do unless every way
//! in is TLS with client certificates.

use super::{DaemonError, Signals, error_chain};
use gearwatch_config::Config;
use gearwatch_config::fleet::FleetConfig;
use gearwatch_fleet::frames::FrameForwarder;
use gearwatch_fleet::session::{self, Role};
use gearwatch_fleet::watched::{Answers, Clients, Watched, ask_all};
use gearwatch_fleet::{MachineKey, host_name};
use gearwatch_ipc as ipc;
use gearwatch_ipc::discovery;
use iceoryx2::prelude::{Node, ipc as iox};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::key_expr::KeyExpr;
use zenoh::query::{Query, Queryable};

/// What the bridge is started with (the command line); flags override `[fleet]`.
#[derive(Debug, Clone, Default)]
pub struct BridgeSettings {
    pub config: Option<PathBuf>,
    pub site: Option<String>,
    pub host: Option<String>,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub allow_control: bool,
    pub forward_frames: Vec<String>,
    /// `--iox-prefix` (see [`super::use_prefix`]).
    pub iox_prefix: Option<String>,
}

impl BridgeSettings {
    /// The `[fleet]` settings with the flags applied, checked.
    pub fn fleet(&self, cfg: &Config) -> Result<FleetConfig, DaemonError> {
        let mut f = cfg.fleet.clone();
        if let Some(s) = &self.site {
            f.site = s.clone();
        }
        if let Some(h) = &self.host {
            f.host = h.clone();
        }
        if !self.listen.is_empty() {
            f.listen = self.listen.clone();
        }
        if !self.connect.is_empty() {
            f.connect = self.connect.clone();
        }
        f.allow_control |= self.allow_control;
        f.forward_frames.extend(self.forward_frames.iter().cloned());
        f.validate()
            .map_err(|(k, r)| DaemonError::Invalid(format!("{k}: {r}")))?;
        if f.allow_control && !f.mutually_authenticated() {
            return Err(DaemonError::Invalid(
                "--allow-control needs every endpoint on tls/ and fleet.tls.enable_mtls = true \
                 (remote control only over mutually authenticated sessions)"
                    .into(),
            ));
        }
        Ok(f)
    }
}

/// How often local daemons are asked for their status, and local machines looked for
/// (the latter less often on a host with many machines: see [`DISCOVERY_SHARE`]).
const POLL_EVERY: Duration = Duration::from_secs(1);
/// The largest share of the poller's time that discovery may take.
const DISCOVERY_SHARE: f64 = 0.05;
/// Last level of the host's trend batch key, `gearwatch/<site>/<host>/trend-batch`.
pub const BATCH_LEAF: &str = "trend-batch";
/// Last level of the host's alarm batch key, `gearwatch/<site>/<host>/alarm-batch`.
pub const ALARM_BATCH_LEAF: &str = "alarm-batch";
/// Last level of the host's state batch key, `gearwatch/<site>/<host>/state-batch`.
pub const STATE_BATCH_LEAF: &str = "state-batch";
/// The most records in one batch message (a trend record is about 400 bytes).
pub const BATCH_RECORDS: usize = 200;
/// How often the loop sweeps the machines' alarm and trend services and the queries.
const PUMP_EVERY: Duration = Duration::from_millis(20);
/// Discoveries in a row without a simulator or detector before a machine is dropped.
const GONE_AFTER: u32 = 2;

/// The bridge.
pub struct Bridge {
    fleet: FleetConfig,
    site: String,
    host: String,
    bridge_id: String,
    watched: BTreeMap<String, Watched>,
    missing: BTreeMap<String, u32>,
    /// What the poller thread found (discovery, the daemons' answers).
    polled: Option<mpsc::Receiver<Polled>>,
    status_q: Queryable<FifoChannelHandler<Query>>,
    control_q: Queryable<FifoChannelHandler<Query>>,
    /// `gearwatch/<site>/<host>/trend-batch`, `.../alarm-batch`, `.../state-batch`.
    batch: Batches,
    alarm_batch: Batches,
    state_batch: Batches,
    forwarders: Vec<JoinHandle<()>>,
    session: zenoh::Session,
    // Kept last: the ports in `watched` drop before their node.
    node: Node<iox::Service>,
}

impl Bridge {
    /// Loads the settings and opens the Zenoh session and the iceoryx2 node.
    pub fn new(s: &BridgeSettings) -> Result<Self, DaemonError> {
        let cfg = Config::load(s.config.as_deref())?;
        super::use_prefix(s.iox_prefix.as_deref(), &cfg)?;
        let fleet = s.fleet(&cfg)?;
        let host = host_name(&fleet.host);
        let session = session::open(&fleet, Role::Bridge)?;
        let node = ipc::node("gearwatch-bridge")?;
        let queryable = |leaf: &str| {
            let k = format!("{}/{}/{}/*/{leaf}", gearwatch_fleet::ROOT, fleet.site, host);
            session.declare_queryable(k.clone()).wait().map_err(|e| {
                DaemonError::from(gearwatch_fleet::FleetError::zenoh(
                    format!("queryable {k}"),
                    e,
                ))
            })
        };
        let (status_q, control_q) = (queryable("status")?, queryable("control")?);
        let batches = |leaf: &str| -> Result<Batches, DaemonError> {
            let k = format!("{}/{}/{host}/{leaf}", gearwatch_fleet::ROOT, fleet.site);
            let publisher = session
                .declare_publisher(k.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .map_err(|e| {
                    DaemonError::from(gearwatch_fleet::FleetError::zenoh(
                        format!("declaring {k}"),
                        e,
                    ))
                })?;
            Ok(Batches {
                publisher,
                seq: 0,
                site: fleet.site.clone(),
                host: host.clone(),
                bridge_id: session.zid().to_string(),
            })
        };
        let (batch, alarm_batch) = (batches(BATCH_LEAF)?, batches(ALARM_BATCH_LEAF)?);
        let state_batch = batches(STATE_BATCH_LEAF)?;
        tracing::info!(site = %fleet.site, host = %host, listen = ?fleet.listen, connect = ?fleet.connect, allow_control = fleet.allow_control, "bridge up");
        Ok(Self {
            bridge_id: session.zid().to_string(),
            site: fleet.site.clone(),
            host,
            fleet,
            watched: BTreeMap::new(),
            missing: BTreeMap::new(),
            polled: None,
            status_q,
            control_q,
            batch,
            alarm_batch,
            state_batch,
            forwarders: Vec::new(),
            session,
            node,
        })
    }

    fn key(&self, machine: &str) -> MachineKey {
        MachineKey {
            site: self.site.clone(),
            host: self.host.clone(),
            machine: machine.into(),
        }
    }

    /// Runs until a stop is requested.
    pub fn run(&mut self, signals: &Signals) -> Result<(), DaemonError> {
        self.start_forwarders(signals);
        let (tx, rx) = mpsc::channel();
        let stop = signals.clone();
        let poller = std::thread::Builder::new()
            .name("poller".into())
            .spawn(move || poll_loop(tx, stop))
            .map_err(|e| DaemonError::io("starting the poller thread", e))?;
        self.polled = Some(rx);
        while !signals.stopping() {
            // One sweep of every machine's services per PUMP_EVERY: a record waits at
            // most that long, and a bridge of many machines does not spin on them.
            let t = Instant::now();
            self.take_polled();
            self.pump();
            self.answer_status();
            self.answer_control();
            if let Some(left) = PUMP_EVERY.checked_sub(t.elapsed()) {
                std::thread::sleep(left);
            }
        }
        // What was read before the stop is out; the tokens go with the session.
        self.pump();
        for f in self.forwarders.drain(..) {
            let _ = f.join();
        }
        let _ = poller.join();
        tracing::info!("bridge stopped");
        Ok(())
    }

    /// Handles what the poller sent; true when there was anything.
    fn take_polled(&mut self) -> bool {
        let msgs: Vec<Polled> = match &self.polled {
            Some(rx) => rx.try_iter().collect(),
            None => return false,
        };
        let any = !msgs.is_empty();
        let mut states = Vec::new();
        for m in msgs {
            match m {
                Polled::Found(found) => self.discovered(&found),
                Polled::Answers(a) => {
                    if let Some(w) = self.watched.get_mut(&a.machine) {
                        let m = a.machine.clone();
                        match w.apply(&self.node, *a) {
                            Ok(Some(text)) => states.push(text),
                            Ok(None) => {}
                            Err(e) => tracing::error!(machine = %m, "state: {}", error_chain(&e)),
                        }
                    }
                }
            }
            if states.len() >= BATCH_RECORDS {
                self.state_batch.put(&mut states);
            }
        }
        self.state_batch.put(&mut states);
        any
    }

    /// Adds the machines that appeared, drops those whose daemons are gone.
    fn discovered(&mut self, found: &BTreeMap<String, discovery::Running>) {
        for m in found.keys() {
            self.missing.remove(m);
            if !self.watched.contains_key(m) {
                match Watched::new(&self.node, &self.session, self.key(m), &self.bridge_id) {
                    Ok(w) => {
                        tracing::info!(machine = %m, "watching");
                        self.watched.insert(m.clone(), w);
                    }
                    Err(e) => tracing::error!(machine = %m, "cannot watch: {}", error_chain(&e)),
                }
            }
        }
        let gone: Vec<String> = self
            .watched
            .keys()
            .filter(|m| !found.contains_key(*m))
            .cloned()
            .collect();
        for m in gone {
            let n = self.missing.entry(m.clone()).or_insert(0);
            *n += 1;
            if *n >= GONE_AFTER {
                tracing::info!(machine = %m, "no simulator or detector any more; not watched");
                self.watched.remove(&m);
                self.missing.remove(&m);
            }
        }
    }

    /// Moves alarms and trend records, each on its machine's key and, as the sweep
    /// goes, on the host's batch keys, [`BATCH_RECORDS`] at a time (a record read early
    /// in a sweep of many machines does not wait for the rest of it); true when anything
    /// moved.
    fn pump(&mut self) -> bool {
        let mut any = false;
        let mut out = gearwatch_fleet::watched::Batched::default();
        for (m, w) in &mut self.watched {
            match w.pump(&mut out) {
                Ok(n) => any |= n.alarms + n.trends > 0,
                Err(e) => tracing::error!(machine = %m, "{}", error_chain(&e)),
            }
            if out.trends.len() >= BATCH_RECORDS {
                self.batch.put(&mut out.trends);
            }
            if out.alarms.len() >= BATCH_RECORDS {
                self.alarm_batch.put(&mut out.alarms);
            }
        }
        self.batch.put(&mut out.trends);
        self.alarm_batch.put(&mut out.alarms);
        any
    }

    /// Answers status queries from the cache; true when there was one.
    fn answer_status(&mut self) -> bool {
        let mut any = false;
        while let Ok(Some(q)) = self.status_q.try_recv() {
            any = true;
            for w in self.watched.values() {
                let k = w.key.key("status");
                if intersects(&q, &k) {
                    let _ = q.reply(k, w.status().to_string()).wait();
                }
            }
        }
        any
    }

    /// Answers control queries: refused unless allowed; true when there was one.
    fn answer_control(&mut self) -> bool {
        let mut any = false;
        while let Ok(Some(q)) = self.control_q.try_recv() {
            any = true;
            if !self.fleet.allow_control {
                tracing::warn!(key = %q.key_expr(), "remote control refused: read-only bridge");
                let _ = q
                    .reply_err(
                        "control refused: this bridge is read-only (start it with --allow-control, \
                         which needs TLS with client certificates)",
                    )
                    .wait();
                continue;
            }
            let Some(w) = self
                .watched
                .values()
                .find(|w| intersects(&q, &w.key.key("control")))
            else {
                let _ = q
                    .reply_err("control refused: no such machine on this host")
                    .wait();
                continue;
            };
            let (key, machine) = (w.key.key("control"), w.key.machine.clone());
            let body = q
                .payload()
                .map(|p| p.try_to_string().map(|s| s.to_string()).unwrap_or_default())
                .unwrap_or_default();
            match gearwatch_fleet::control::apply(&self.node, &machine, &body) {
                Ok(v) => {
                    tracing::info!(machine = %machine, request = %body, "remote control applied");
                    let _ = q.reply(key, v.to_string()).wait();
                }
                Err(why) => {
                    tracing::warn!(machine = %machine, request = %body, "remote control refused: {why}");
                    let _ = q.reply_err(format!("control refused: {why}")).wait();
                }
            }
        }
        any
    }

    fn start_forwarders(&mut self, signals: &Signals) {
        for m in self.fleet.forward_frames.clone() {
            let (key, session, stop) = (self.key(&m), self.session.clone(), signals.clone());
            let t = std::thread::Builder::new()
                .name(format!("forward-{m}"))
                .spawn(move || forward(key, session, stop));
            match t {
                Ok(t) => self.forwarders.push(t),
                Err(e) => tracing::error!(machine = %m, "cannot start the frame forwarder: {e}"),
            }
        }
    }
}

/// One of the host's batch keys (`gearwatch/<site>/<host>/trend-batch`, `.../alarm-batch`,
/// `.../state-batch`): a sweep's (or a poll's) records of one kind, up to
/// [`BATCH_RECORDS`] per message, under the batch's own sequence number. A view of a whole fleet reads these: a Zenoh receiver pays a
/// match against every declared key for each message on a machine's own key, which at
/// 1000 machines stalled a subscriber of the machines' alarm keys for about 80 ms at
/// each burst of 200 alarms (`gearctl fleet-bench`).
struct Batches {
    publisher: zenoh::pubsub::Publisher<'static>,
    seq: u64,
    site: String,
    host: String,
    bridge_id: String,
}

impl Batches {
    /// Puts `batch` (JSON records) out as one message and empties it.
    fn put(&mut self, batch: &mut Vec<String>) {
        if batch.is_empty() {
            return;
        }
        self.seq += 1;
        // The records are JSON already: the batch is written around them.
        let head = serde_json::json!({
            "site": self.site,
            "host": self.host,
            "bridge_id": self.bridge_id,
            "bridge_seq": self.seq,
            "sent_unix_ns": gearwatch_fleet::records::unix_ns(),
        })
        .to_string();
        let text = format!(
            "{},\"records\":[{}]}}",
            &head[..head.len() - 1],
            batch.join(",")
        );
        batch.clear();
        if let Err(e) = self.publisher.put(text).wait() {
            tracing::error!("publishing on {}: {e}", self.publisher.key_expr());
        }
    }
}

/// What the poller thread sends the bridge's loop.
enum Polled {
    /// The machines running on this host.
    Found(BTreeMap<String, discovery::Running>),
    /// One machine's daemons' answers.
    Answers(Box<Answers>),
}

/// The poller's thread, off the loop that moves alarms (a stopped daemon's timeout
/// delays no record): the daemons' status once per [`POLL_EVERY`], discovery once per
/// [`POLL_EVERY`] or, on a host with many machines, less often. Discovery reads every
/// service's description and opens its shared memory (0.7-0.9 ms per machine measured
/// at 1000 machines on the AMD EPYC machine, `RUST_LOG=debug`), so it runs at most
/// [`DISCOVERY_SHARE`] of the poller's time: at least `1 / DISCOVERY_SHARE` times its
/// own duration apart.
fn poll_loop(tx: mpsc::Sender<Polled>, stop: Signals) {
    let node = match ipc::node("gearwatch-bridge-poll") {
        Ok(n) => n,
        Err(e) => {
            tracing::error!("poller: {}", error_chain(&e));
            return;
        }
    };
    let mut clients: BTreeMap<String, Clients> = BTreeMap::new();
    let mut alive: Vec<(String, bool)> = Vec::new();
    let mut next_discovery = Instant::now();
    while !stop.stopping() {
        let t = Instant::now();
        if t >= next_discovery {
            match discovery::running_machines() {
                Ok(found) => {
                    alive = found
                        .iter()
                        .map(|(m, r)| (m.clone(), !r.simulator_pids.is_empty()))
                        .collect();
                    if tx.send(Polled::Found(found)).is_err() {
                        return;
                    }
                    clients.retain(|m, _| alive.iter().any(|(a, _)| a == m));
                }
                Err(e) => tracing::error!("looking for local machines: {}", error_chain(&e)),
            }
            let took = t.elapsed();
            next_discovery = t + POLL_EVERY.max(took.div_f64(DISCOVERY_SHARE));
            tracing::debug!(
                machines = alive.len(),
                took_ms = took.as_secs_f64() * 1e3,
                "discovery"
            );
        }
        let round = Instant::now();
        let more = ask_all(&node, &mut clients, &alive, |a| {
            !stop.stopping() && tx.send(Polled::Answers(Box::new(a))).is_ok()
        });
        if !more {
            return;
        }
        tracing::debug!(
            machines = alive.len(),
            took_ms = round.elapsed().as_secs_f64() * 1e3,
            "status round"
        );
        while !stop.stopping() && t.elapsed() < POLL_EVERY {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// A forwarder's thread: frames of one machine onto Zenoh until the stop; a failure is
/// logged and the forwarder rebuilt after a pause.
fn forward(key: MachineKey, session: zenoh::Session, stop: Signals) {
    while !stop.stopping() {
        let run = || -> Result<(), DaemonError> {
            let node = ipc::node(&format!("gearwatch-bridge-fwd-{}", key.machine))?;
            let mut f = FrameForwarder::new(&node, &session, &key)?;
            tracing::info!(machine = %key, "forwarding frames on {}", key.key("frames"));
            while !stop.stopping() {
                f.pump(Duration::from_millis(100))?;
            }
            Ok(())
        };
        if let Err(e) = run() {
            tracing::error!(machine = %key, "frame forwarding: {}; again in 1 s", error_chain(&e));
            std::thread::sleep(Duration::from_secs(1));
        }
    }
}

/// Whether the query's key expression reaches `key`.
fn intersects(q: &Query, key: &str) -> bool {
    KeyExpr::try_from(key).is_ok_and(|k| q.key_expr().intersects(&k))
}

/// gearwatch-bridge's whole run: the bridge until SIGINT/SIGTERM.
pub fn run(settings: BridgeSettings, signals: &Signals) -> Result<(), DaemonError> {
    Bridge::new(&settings)?.run(signals)
}
